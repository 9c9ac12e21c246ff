//! Fault scenarios on the rig (`scripts/fault-inject.sh`, `rig-proc faults`): each runs the
//! robust fuzzy PID with the paper's gains and disturbance (10 s by default; the fault at
//! 2-8 s, or at 4 s for the short ones and the process faults), plant and controller placed as
//! in the soak, with the defaults' control stack, a bumpless start and a plant that refuses
//! negative tensions; then the table per scenario (`tuner-proc fault-report`). docs/faults.md
//! has what each shows.

use super::{LaunchError, RigRun, Sink, last_cpu, run_dir, tool, write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// The scenarios, in the order `all` runs them.
pub const SCENARIOS: [&str; 8] = [
    "kill-controller",
    "stop-controller",
    "drop-5pct",
    "delay-3",
    "noise-1mm",
    "payload-20pct",
    "cable-slack",
    "nan-state",
];

/// Which plant the scenarios run on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PlantChoice {
    /// The paper's plant (the true state, ideal winches): each fault's effect stands alone.
    Paper,
    /// The realistic plant (encoders, winch lag, loop delay).
    Realistic,
}

/// The fault scenarios' command line (`rig-proc faults`).
#[derive(Debug, Clone, clap::Args)]
pub struct FaultsArgs {
    /// The run directory (default: runs/faults-<date>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Seconds per scenario, a whole number, at least 6.
    #[arg(long, default_value_t = 10)]
    pub duration: u32,
    /// The plant (default: paper, unless --config is given).
    #[arg(long, value_enum)]
    pub plant: Option<PlantChoice>,
    /// The runs' configuration (gains, controller, plant); the placement, the negative-tension
    /// rule, the bumpless start and --plant's setting are set on top of it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The scenarios (or `all`).
    #[arg(required = true, value_name = "SCENARIO")]
    pub scenarios: Vec<String>,
}

/// Why the scenarios could not run.
#[derive(Debug, thiserror::Error)]
pub enum FaultsError {
    #[error("{0}")]
    Launch(#[from] LaunchError),
    #[error("unknown scenario '{0}'; one of: {known} all", known = SCENARIOS.join(" "))]
    Scenario(String),
    #[error("--duration must be a whole number of seconds, at least 6 (not {0})")]
    Duration(u32),
    #[error("--config {}: no such file", .0.display())]
    NoConfig(PathBuf),
    #[error("the configuration was refused: {0}")]
    Config(String),
}

/// How the scenarios ended: the report's table, and what failed.
#[derive(Debug)]
pub struct FaultsEnd {
    pub dir: PathBuf,
    pub report: String,
    pub failed: Vec<String>,
}

impl FaultsArgs {
    /// The scenarios named, `all` expanded, each checked.
    pub fn wanted(&self) -> Result<Vec<&'static str>, FaultsError> {
        let mut wanted = Vec::new();
        for s in &self.scenarios {
            if s == "all" {
                wanted.extend(SCENARIOS);
            } else {
                let known = SCENARIOS
                    .iter()
                    .find(|k| *k == s)
                    .ok_or_else(|| FaultsError::Scenario(s.clone()))?;
                wanted.push(*known);
            }
        }
        Ok(wanted)
    }
}

/// disturbance-proc's `--fault` of a scenario (none for the process faults).
fn fault_of(name: &str) -> Option<&'static str> {
    Some(match name {
        "drop-5pct" => "kind=drop;start-s=2;duration-s=6;probability=0.05",
        "delay-3" => "kind=delay;start-s=2;duration-s=6;ticks=3",
        "noise-1mm" => "kind=noise;start-s=2;duration-s=6;sigma-m=0.001",
        "payload-20pct" => "kind=payload;start-s=2;duration-s=6;factor=1.2",
        "cable-slack" => "kind=slack;start-s=4;duration-s=0.1;cable=0",
        "nan-state" => "kind=nan;start-s=4;duration-s=0.05",
        _ => return None,
    })
}

/// The runs' configuration, every key: `tuner-proc print-config` with the scenarios' settings.
fn configuration(args: &FaultsArgs, bin_dir: &Path) -> Result<String, FaultsError> {
    let cpu = last_cpu();
    let mut a: Vec<String> = vec!["print-config".into()];
    if let Some(c) = &args.config {
        if !c.is_file() {
            return Err(FaultsError::NoConfig(c.clone()));
        }
        a.extend(["--config".into(), c.to_string_lossy().into_owned()]);
    }
    let plant = args.plant.or(args.config.is_none().then_some(PlantChoice::Paper));
    let mut sets = vec![
        format!("rig.plant-cpu={cpu}"),
        format!("rig.controller-cpu={cpu}"),
        "rig.fifo-priority=80".into(),
        "rig.lock-memory=true".into(),
        "rig.negative-tensions=refuse".into(),
        "controller.bumpless-start=true".into(),
    ];
    match plant {
        Some(PlantChoice::Paper) => sets.push("realism.setting=ideal".into()),
        Some(PlantChoice::Realistic) => sets.push("realism.setting=realistic".into()),
        None => {}
    }
    for s in sets {
        a.extend(["--set".into(), s]);
    }
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    let o = tool(&bin_dir.join("tuner-proc"), &a, &Sink::Capture, Duration::from_secs(60))?;
    if !o.status.success() {
        return Err(FaultsError::Config(
            String::from_utf8_lossy(&o.stderr).trim().to_string(),
        ));
    }
    Ok(String::from_utf8_lossy(&o.stdout).into_owned())
}

/// Runs one scenario into `dir/name`; the processes that did not exit 0.
fn scenario(
    name: &str,
    dir: &Path,
    config: &Path,
    duration: u32,
    bin_dir: &Path,
    interrupt: &AtomicBool,
) -> Result<Vec<String>, FaultsError> {
    let out = dir.join(name);
    std::fs::create_dir_all(&out).map_err(|source| LaunchError::Report {
        path: out.clone(),
        source,
    })?;
    let mut run = RigRun::new(format!("faults-{}-{name}", std::process::id()), &out);
    run.config = Some(config.to_path_buf());
    run.logs = Some(out.clone());
    run.limit = Duration::from_secs(u64::from(duration) + 120);
    run.plant_args = ["--duration", &duration.to_string(), "--trace"]
        .map(String::from)
        .to_vec();
    run.disturbance_args = vec!["--seed".into(), "1".into()];
    if let Some(f) = fault_of(name) {
        run.disturbance_args.extend(["--fault".into(), f.into()]);
    }
    let mut running = run.start(bin_dir)?;
    let mut actions = String::new();
    let at_4_s = || {
        let t0 = std::time::Instant::now();
        while t0.elapsed() < Duration::from_secs(4) && !interrupt.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(10));
        }
    };
    match name {
        "kill-controller" => {
            at_4_s();
            let pid = running.controller.pid();
            running.signal_controller(libc::SIGKILL, "controller-proc killed (SIGKILL)");
            actions += &format!("killed controller-proc {pid} (SIGKILL) at about 4 s\n");
            std::thread::sleep(Duration::from_millis(50));
            running.restart_controller()?;
            actions += &format!("started controller-proc {}\n", running.controller.pid());
        }
        "stop-controller" => {
            at_4_s();
            let pid = running.controller.pid();
            running.signal_controller(libc::SIGSTOP, "controller-proc stopped (SIGSTOP)");
            std::thread::sleep(Duration::from_millis(50));
            running.signal_controller(libc::SIGCONT, "controller-proc continued (SIGCONT)");
            actions += &format!("stopped controller-proc {pid} for 50 ms (SIGSTOP, SIGCONT) at about 4 s\n");
        }
        _ => {}
    }
    if !actions.is_empty() {
        write(&out.join("actions.log"), &actions)?;
    }
    let outputs = running.wait(Some(interrupt))?;
    Ok(super::job::failed(&outputs, "plant-proc"))
}

/// Runs the scenarios with the binaries of `bin_dir`, then the report.
pub fn run(args: &FaultsArgs, bin_dir: &Path, interrupt: &AtomicBool) -> Result<FaultsEnd, FaultsError> {
    let wanted = args.wanted()?;
    if args.duration < 6 {
        return Err(FaultsError::Duration(args.duration));
    }
    let config = configuration(args, bin_dir)?;
    let dir = run_dir(args.out.as_deref(), "faults-", "")?;
    let config_path = dir.join("rig.toml");
    write(&config_path, &config)?;
    let mut failed = Vec::new();
    for name in &wanted {
        if interrupt.load(Ordering::Relaxed) {
            break;
        }
        eprintln!("rig-proc faults: {name}");
        // A scenario that could not be run is said and counted; the others still run.
        let f = scenario(name, &dir, &config_path, args.duration, bin_dir, interrupt)
            .unwrap_or_else(|e| vec![e.to_string()]);
        if !f.is_empty() {
            eprintln!(
                "rig-proc faults: {name}: {}; logs in {}",
                f.join(", "),
                dir.join(name).display()
            );
        }
        failed.extend(f.into_iter().map(|f| format!("{name}: {f}")));
    }
    let d = dir.to_string_lossy().into_owned();
    let mut a = vec!["fault-report", d.as_str()];
    a.extend(wanted.iter().copied());
    let report = super::report(bin_dir, &a, &mut failed)?;
    Ok(FaultsEnd { dir, report, failed })
}
