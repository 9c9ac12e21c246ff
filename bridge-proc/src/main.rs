//! bridge-proc: the rig's plant loop with an EtherCAT bus exchange in its slot instead of the
//! simulation. It owns the 1 kHz clock as plant-proc does, brings four CiA 402 drives on a
//! named interface to OP (checked against the drive file), enables them on their pre-load,
//! turns their encoder counts into the state sample and the controller's tensions into target
//! torques, brakes on every fault, link loss and stop, and writes the run's report with the
//! bus books (docs/ethercat.md).

use cdpr_bridge::bus::{self, Bus};
use cdpr_bridge::slot::{BusSlot, Setup};
use cdpr_bridge::startup;
use cdpr_ethercat::drives::{DriveFile, EXAMPLE};
use cdpr_rig::RigError;
use cdpr_rig::cli::{self, Failure, Loaded};
use cdpr_rig::plant::{self, PlantArgs, SlotMaker};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
struct BridgeArgs {
    #[command(flatten)]
    plant: PlantArgs,
    /// The network interface the drives are on.
    #[arg(long)]
    interface: String,
    /// The drive file (default: the built-in one of the emulated drives,
    /// shared/ethercat/drives.toml).
    #[arg(long)]
    drives: Option<PathBuf>,
    /// Write every bus frame as pcap (Wireshark, tshark).
    #[arg(long, value_name = "FILE.pcap")]
    bus_capture: Option<PathBuf>,
}

/// Counted, so that `--heap-log` can show the heap staying flat over hours.
#[global_allocator]
static HEAP: cdpr_rig::heap::Counting = cdpr_rig::heap::Counting;

fn main() -> std::process::ExitCode {
    let about = "cdpr-rig bridge: the plant loop over EtherCAT CiA 402 drives, owner of the 1 kHz clock";
    cli::rig_main("bridge-proc", about, run)
}

fn run(args: BridgeArgs, loaded: Loaded) -> Result<(), Failure> {
    let file = match &args.drives {
        Some(p) => DriveFile::read(p),
        None => DriveFile::parse(EXAMPLE),
    }
    .map_err(|e| Failure::usage(e.to_string()))?;
    if let Some(missing) = cdpr_ethercat::socket::missing_capabilities() {
        return Err(Failure::usage(format!(
            "the bus needs {missing} (run as root, or give the binary the capabilities: setcap cap_net_raw,cap_net_admin+ep)"
        )));
    }
    cli::realtime("bridge-proc", loaded.rig.plant_cpu, &loaded.rig);
    let stop = cli::ctrl_c()?;
    let safety = loaded.rig.safety();
    let (opts, scenario) = args.plant.options(loaded)?;
    let realtime = opts.mode == cdpr_rig::Mode::Realtime;
    let pdu = if realtime { bus::STARTUP_PDU } else { bus::LOCKSTEP_PDU };
    let mut bus =
        Bus::open(&args.interface, args.bus_capture.as_deref(), pdu).map_err(|e| Failure::usage(e.to_string()))?;
    let interface = args.interface.clone();
    let capture = args.bus_capture.as_ref().map(|p| p.display().to_string());
    let run = plant::run(
        &opts,
        &stop,
        SlotMaker {
            accepts: |_| true,
            make: |_| {
                let started = startup::start(&mut bus, &file, &interface, &stop).map_err(|e| {
                    if e.is_usage() {
                        RigError::SlotRefused(e.to_string())
                    } else {
                        RigError::SlotFailed(e.to_string())
                    }
                })?;
                eprintln!(
                    "bridge-proc: {} drives in OP on {interface}: {}",
                    started.drives.len(),
                    started
                        .drives
                        .iter()
                        .map(|d| d.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                );
                let setup = Setup {
                    file: &file,
                    scenario: &scenario,
                    safety: &safety,
                    realtime,
                    interface: &interface,
                    capture,
                };
                BusSlot::new(bus, started, &setup).map_err(|e| RigError::SlotFailed(e.to_string()))
            },
        },
    )?;
    run.write(&args.plant.out, opts.period_s, opts.trace)?;
    if args.plant.json {
        println!("{}", run.report.to_json());
    } else {
        print!("{}", run.report.table());
        println!("run directory: {}", args.plant.out.display());
    }
    if let Some(e) = run
        .report
        .warnings
        .iter()
        .find(|w| w.contains("the drives were stopped"))
    {
        return Err(Failure::runtime(e.clone()));
    }
    Ok(())
}
