//! A soak run (`scripts/soak.sh`, `rig-proc soak`): the rig for a long time on the two cores
//! with the paper's disturbance, placed as measured best (docs/soak-and-profiling.md), with
//! interval logs, each process's resident memory every 10 s, the running gains pushed again
//! once a minute, optionally a background load; at the end the soak's report
//! (`tuner-proc soak-report`).

use super::{LaunchError, RigRun, Sink, last_cpu, placement_config, run_dir, tool, write};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Duration;

/// Where the soak places plant-proc and controller-proc.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Placement {
    /// Both on the last CPU, SCHED_FIFO 80, memory locked.
    SameCpu,
    /// plant-proc on CPU 0, controller-proc on the last, SCHED_FIFO 80, memory locked.
    Split,
    /// All unpinned, normal scheduling.
    None,
}

/// The soak's command line (`rig-proc soak`).
#[derive(Debug, Clone, clap::Args)]
pub struct SoakArgs {
    /// Seconds (hours work: the plant keeps histograms and interval logs, no per-tick data).
    #[arg(long, default_value_t = 600.0)]
    pub duration: f64,
    /// A background load beside the rig: stress-ng --cpu 2 --cpu-load 50.
    #[arg(long)]
    pub load: bool,
    /// The run directory (default: runs/soak-<date>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The rig's name (default: soak-<pid>).
    #[arg(long)]
    pub rig: Option<String>,
    #[arg(long, value_enum, default_value = "same-cpu")]
    pub placement: Placement,
    /// Record every N-th tick into DIR/run.mcap (0: no recording).
    #[arg(long, value_name = "N", default_value_t = 100)]
    pub record_every: u64,
    /// The chaos soak: disturbance-proc injects the plan's random faults, and the launcher kills,
    /// stops and restarts controller-proc and disturbance-proc at random (the plan of --seed,
    /// printed at the start and written to DIR/chaos-plan.txt); the verdict in DIR/chaos.txt.
    #[arg(long)]
    pub chaos: bool,
    /// The chaos plan's seed (the same seed and duration give the same plan).
    #[arg(long, default_value_t = 1, requires = "chaos")]
    pub seed: u64,
}

/// Why the soak could not run.
#[derive(Debug, thiserror::Error)]
pub enum SoakError {
    #[error("{0}")]
    Launch(#[from] LaunchError),
    #[error("--duration = {0}: must be a positive number of seconds")]
    Duration(f64),
    #[error("tuner-proc print-config failed: {0}")]
    Gains(String),
    #[error("--chaos needs the recording (--record-every N, N > 0): its verdict reads it")]
    ChaosUnrecorded,
}

/// How the soak ended: its summary and report, and the processes that did not exit 0.
#[derive(Debug)]
pub struct SoakEnd {
    pub dir: PathBuf,
    pub summary: String,
    pub report: String,
    pub failed: Vec<String>,
}

/// Resident memory of each process every this many seconds (DIR/rss.csv).
const RSS_EVERY_S: u64 = 10;
/// The running gains pushed again every this many seconds, from this second on.
const PUSH_EVERY_S: u64 = 60;
const PUSH_AT_S: u64 = 5;

impl Placement {
    /// The plant's and the controller's CPU and priority, and the text the report prints.
    fn settings(self) -> (i32, i32, i32, String) {
        let last = last_cpu();
        match self {
            Placement::SameCpu => (
                last,
                last,
                80,
                format!(
                    "plant-proc and controller-proc on CPU {last}, SCHED_FIFO 80, memory locked; disturbance-proc and tuner unpinned"
                ),
            ),
            Placement::Split => (
                0,
                last,
                80,
                format!(
                    "plant-proc on CPU 0, controller-proc on CPU {last}, SCHED_FIFO 80, memory locked; disturbance-proc and tuner unpinned"
                ),
            ),
            Placement::None => (-1, -1, 0, "all processes unpinned, normal scheduling".into()),
        }
    }
}

/// The `[gains]` section of `tuner-proc print-config`: the gains the soak pushes again.
fn running_gains(bin_dir: &Path) -> Result<String, SoakError> {
    let o = tool(
        &bin_dir.join("tuner-proc"),
        &["print-config"],
        &Sink::Capture,
        Duration::from_secs(60),
    )?;
    if !o.status.success() {
        return Err(SoakError::Gains(String::from_utf8_lossy(&o.stderr).into_owned()));
    }
    let text = String::from_utf8_lossy(&o.stdout);
    let mut on = false;
    let mut gains = String::new();
    for line in text.lines() {
        if line.starts_with('[') {
            on = line == "[gains]";
        } else if on {
            gains += line;
            gains.push('\n');
        }
    }
    Ok(gains)
}

/// VmRSS of `pid` in KiB, if it still runs.
fn rss_kib(pid: i32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Runs the soak with the binaries of `bin_dir`; `interrupt`: the launcher's Ctrl-C (the
/// report is still written).
pub fn run(args: &SoakArgs, bin_dir: &Path, interrupt: &AtomicBool) -> Result<SoakEnd, SoakError> {
    if !(args.duration.is_finite() && args.duration > 0.0) {
        return Err(SoakError::Duration(args.duration));
    }
    let dir = run_dir(args.out.as_deref(), "soak-", "")?;
    let (pcpu, ccpu, prio, mut text) = args.placement.settings();
    if args.load {
        text += "; background load: stress-ng --cpu 2 --cpu-load 50";
    }
    write(&dir.join("rig.toml"), &placement_config(pcpu, ccpu, prio))?;
    let gains = dir.join("gains.toml");
    write(&gains, &running_gains(bin_dir)?)?;
    let chaos = if args.chaos {
        if args.record_every == 0 {
            return Err(SoakError::ChaosUnrecorded);
        }
        let scenario = cdpr_config::load_scenario(Some(&dir.join("rig.toml")), Some(&gains))
            .map_err(|e| SoakError::Gains(e.to_string()))?;
        let plan = crate::chaos::Plan::new(args.seed, args.duration, scenario.rejoin_s);
        let text = plan.text();
        eprint!("{text}");
        write(&dir.join("chaos-plan.txt"), &text)?;
        Some((plan, scenario.rejoin_s))
    } else {
        None
    };
    let stress = if args.load {
        let timeout = format!("{}s", args.duration as u64 + 60);
        let a = ["--cpu", "2", "--cpu-load", "50", "--timeout", &timeout, "--quiet"];
        Some(super::Process::start_program(
            Path::new("stress-ng"),
            "stress-ng",
            &a,
            &Sink::Discard,
        )?)
    } else {
        None
    };
    let rig = args
        .rig
        .clone()
        .unwrap_or_else(|| format!("soak-{}", std::process::id()));
    let mut run = RigRun::new(rig.clone(), &dir);
    run.config = Some(dir.join("rig.toml"));
    run.logs = Some(dir.clone());
    run.echo_plant = true;
    run.limit = Duration::from_secs_f64(args.duration + 300.0);
    run.plant_args = ["--duration", &args.duration.to_string(), "--intervals", "10"]
        .map(String::from)
        .to_vec();
    // Each process's heap (its counting allocator) and resident memory, from inside it.
    let heap_log = |process: &str| {
        vec![
            "--heap-log".to_string(),
            dir.join(format!("heap-{process}.csv")).to_string_lossy().into_owned(),
        ]
    };
    run.plant_args.extend(heap_log("plant-proc"));
    if !args.chaos {
        // A chaos soak restarts these two: their heaps start again.
        run.controller_args.extend(heap_log("controller-proc"));
        run.disturbance_args.extend(heap_log("disturbance-proc"));
    }
    if chaos.is_some() {
        let d = args.duration.to_string();
        run.disturbance_args
            .extend(["--chaos", &args.seed.to_string(), "--chaos-duration", &d].map(String::from));
    }
    if args.record_every > 0 {
        let mcap = dir.join("run.mcap").to_string_lossy().into_owned();
        run.plant_args.extend([
            "--record".into(),
            mcap,
            "--record-every".into(),
            args.record_every.to_string(),
        ]);
    }
    // Both written as they come, so a soak cut short keeps what it had.
    let create = |name: &str| {
        let path = dir.join(name);
        std::fs::File::create(&path).map_err(|source| LaunchError::Report { path, source })
    };
    let (mut rss, mut pushes) = (create("rss.csv")?, create("tuner.log")?);
    let _ = writeln!(rss, "t_s,process,rss_kib");
    let (mut next_rss, mut next_push) = (0, PUSH_AT_S);
    let tuner = bin_dir.join("tuner-proc");
    let gains_arg = gains.to_string_lossy().into_owned();
    let mut supervisor = chaos
        .as_ref()
        .map(|(plan, _)| super::chaos::Supervisor::new(plan.clone()));
    let mut running = run.start(bin_dir)?;
    running.supervised = supervisor.is_some();
    let outputs = running.wait_watching(Some(interrupt), |r, t_s| {
        if let Some(s) = supervisor.as_mut() {
            s.tick(r, t_s);
        }
        let s = t_s as u64;
        if s >= next_rss {
            for p in [&r.plant, &r.controller, &r.disturbance] {
                if let Some(kib) = rss_kib(p.pid()) {
                    let _ = writeln!(rss, "{next_rss},{},{kib}", p.name);
                }
            }
            next_rss += RSS_EVERY_S;
        }
        // A chaos soak pushes no gains: a push waits for its answer, which a stopped controller
        // does not give, and the supervisor's next event would wait with it.
        if s >= next_push && chaos.is_none() {
            let a = ["push", gains_arg.as_str(), "--rig", rig.as_str()];
            let _ = match tool(&tuner, &a, &Sink::Capture, Duration::from_secs(30)) {
                Ok(o) if o.status.success() => pushes.write_all(&o.stdout).and_then(|()| pushes.write_all(&o.stderr)),
                Ok(o) => pushes
                    .write_all(&o.stderr)
                    .and_then(|()| writeln!(pushes, "push at {next_push} s failed")),
                Err(e) => writeln!(pushes, "push at {next_push} s failed: {e}"),
            };
            next_push += PUSH_EVERY_S;
        }
    })?;
    drop(stress);
    let mut failed = super::job::failed(&outputs, "plant-proc");
    let summary = std::fs::read_to_string(dir.join("summary.txt")).unwrap_or_default();
    let plants_report = std::fs::read_to_string(dir.join("report.json")).is_ok_and(|t| t.contains("\"ticks\""));
    let report = if plants_report {
        let d = dir.to_string_lossy().into_owned();
        super::report(bin_dir, &["soak-report", &d, "--placement", &text], &mut failed)?
    } else {
        String::new()
    };
    let chaos = match (chaos, supervisor) {
        (Some((plan, rejoin_s)), Some(s)) => {
            let v = super::chaos::verdict(&dir, &plan, rejoin_s, args.record_every, &s);
            let text = format!(
                "chaos soak, seed {}, {} s: {}\n{}\n",
                args.seed,
                args.duration,
                if v.failures.is_empty() { "passed" } else { "FAILED" },
                v.lines.join("\n")
            );
            write(&dir.join("chaos.txt"), &text)?;
            failed.extend(v.failures.iter().map(|f| format!("chaos: {f}")));
            text
        }
        _ => String::new(),
    };
    Ok(SoakEnd {
        dir,
        summary,
        report: report + &chaos,
        failed,
    })
}
