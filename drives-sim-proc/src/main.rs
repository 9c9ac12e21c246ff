//! drives-sim-proc: four emulated CiA 402 winch drives on an EtherCAT segment at a network
//! interface (`scripts/rig.sh --plant ethercat-sim` gives it one end of a veth pair), in
//! front of the model's plant. It answers every frame as real SubDevices do, steps the plant
//! once per process-data frame, injects bus and drive faults on command (`--inject`), and at
//! the end prints its books as JSON.

use cdpr_drive_sim::faults::Injections;
use cdpr_drive_sim::segment::Segment;
use cdpr_drive_sim::serve::{self, Pace};
use cdpr_ethercat::drives::{DriveFile, EXAMPLE};
use cdpr_ethercat::pcap::Capture;
use cdpr_ethercat::socket::RawSocket;
use cdpr_rig::cli::{self, Failure, Loaded};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
struct SimArgs {
    /// The network interface the segment sits on.
    #[arg(long)]
    interface: String,
    /// The drive file the drives are built from (default: the built-in example,
    /// shared/ethercat/drives.toml).
    #[arg(long)]
    drives: Option<PathBuf>,
    /// `real-time`: the drives and the plant run on when frames stop; `frames`: one step per
    /// process-data frame only (lockstep runs).
    #[arg(long, default_value = "real-time", value_parser = ["real-time", "frames"])]
    pace: String,
    /// An injection, `WHEN:WHAT` (repeatable): WHEN is frame=N or t=S; WHAT is duplicate,
    /// late=MS, drop=MS, fault=POSITION[:CODE] or emergency=POSITION[:CODE].
    #[arg(long = "inject")]
    inject: Vec<String>,
    /// Write every frame in and out as pcap.
    #[arg(long)]
    capture: Option<PathBuf>,
    /// Write the books (JSON) to this file at the end (else to stdout).
    #[arg(long)]
    report: Option<PathBuf>,
    /// Put only the first N drives of the file on the bus (a bus with a drive missing).
    #[arg(long, value_name = "N")]
    only: Option<usize>,
    /// No drives: echo every frame straight back (the benchmark's bare ping-pong).
    #[arg(long)]
    echo: bool,
}

fn main() -> std::process::ExitCode {
    let about =
        "cdpr-rig emulated drives: four CiA 402 winch drives on an EtherCAT segment, in front of the model's plant";
    cli::rig_main("drives-sim-proc", about, run)
}

fn run(args: SimArgs, Loaded { scenario, rig, .. }: Loaded) -> Result<(), Failure> {
    // The drives are the hardware on the plant's side of the bus: the plant's CPU and policy.
    cli::realtime("drives-sim-proc", rig.plant_cpu, &rig);
    let file = match &args.drives {
        Some(p) => DriveFile::read(p),
        None => DriveFile::parse(EXAMPLE),
    }
    .map_err(|e| Failure::usage(e.to_string()))?;
    let mut file = file;
    if let Some(n) = args.only {
        file.drives.sort_by_key(|d| d.position);
        file.drives.truncate(n);
    }
    let injections = Injections::parse(&args.inject).map_err(|e| Failure::usage(e.to_string()))?;
    let pace = if args.pace == "frames" {
        Pace::Frames
    } else {
        Pace::RealTime
    };
    let socket = RawSocket::open(&args.interface).map_err(|e| Failure::usage(e.to_string()))?;
    if args.echo {
        let stop = cli::ctrl_c()?;
        let n = serve::echo(&socket, &stop).map_err(|e| Failure::runtime(e.to_string()))?;
        eprintln!("drives-sim-proc: echoed {n} frames");
        return Ok(());
    }
    let capture = match &args.capture {
        Some(p) => Some(
            Capture::create(p)
                .map_err(|e| Failure::usage(format!("cannot create the capture {}: {e}", p.display())))?,
        ),
        None => None,
    };
    let mut segment = Segment::new(&file, &scenario, injections).map_err(|e| Failure::runtime(e.to_string()))?;
    let stop = cli::ctrl_c()?;
    eprintln!("drives-sim-proc: 4 drives on {} ({} pace)", args.interface, args.pace);
    let (books, capture) = serve::serve(&mut segment, &socket, pace, scenario.dt_s, capture, &stop)
        .map_err(|e| Failure::runtime(e.to_string()))?;
    let captured = match capture {
        Some(c) => Some(c.finish().map_err(|e| Failure::runtime(format!("the capture: {e}")))?),
        None => None,
    };
    let drives: Vec<_> = segment
        .units
        .iter()
        .map(|u| {
            serde_json::json!({
                "name": u.drive.spec.name,
                "position": u.drive.spec.position,
                "al_state": format!("{:?}", u.esc.state()),
                "al_status_code": u.esc.status().1,
                "drive_state": u.drive.state().name(),
                "error_code": u.drive.error_code(),
                "max_torque_permille": u.drive.settings().0,
                "max_speed_rpm": u.drive.settings().1,
                "mode": u.drive.settings().2,
                "watchdog_trips": u.esc.books.watchdog_trips,
                "torques_over_limit": u.drive.over_limit,
                "refused_transitions": u.esc.books.refused_transitions,
                "unmapped_datagrams": u.esc.books.unmapped,
            })
        })
        .collect();
    let p = segment.plant().state.position_m;
    let report = serde_json::json!({
        "socket": books,
        "segment": segment.books,
        "injected": segment.injected().iter().map(|(w, i)| format!("{w:?} {i:?}")).collect::<Vec<_>>(),
        "drives": drives,
        "final_position_m": [p.x, p.y, p.z],
        "holds": segment.holds,
        "holds_lost": segment.holds_lost,
        "max_drop_m": segment.max_drop_m(),
        "nan_steps": segment.nan_steps,
        "captured_frames": captured,
    });
    let text = serde_json::to_string_pretty(&report).unwrap_or_default();
    match &args.report {
        Some(path) => std::fs::write(path, text + "\n")
            .map_err(|e| Failure::runtime(format!("cannot write {}: {e}", path.display())))?,
        None => println!("{text}"),
    }
    Ok(())
}
