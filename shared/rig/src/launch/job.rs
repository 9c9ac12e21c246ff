//! The main job: one rig run of the three processes into a run directory, watched to its end
//! (Ctrl-C, a failed process), its summary printed. `scripts/rig.sh` builds, then runs
//! `rig-proc run`, which runs this.

use super::ethercat::{Segment, SegmentOptions};
use super::{LaunchError, RigRun};
use crate::Mode;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Duration;

/// The main job's command line (`rig-proc run`).
#[derive(Debug, Clone, clap::Args)]
pub struct JobArgs {
    /// Run length in seconds (default: the configuration's simulation.duration-s).
    #[arg(long)]
    pub duration: Option<f64>,
    #[arg(long, value_enum, default_value = "realtime")]
    pub mode: Mode,
    /// The run directory (default: runs/<date>-<mode>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The configuration, given to all three processes (default: the built-in one).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// A gains file, given to controller-proc and plant-proc.
    #[arg(long)]
    pub gains: Option<PathBuf>,
    /// The rig's name (its services' prefix; default: rig-<pid>).
    #[arg(long)]
    pub rig: Option<String>,
    /// Do not record the run into DIR/run.mcap.
    #[arg(long)]
    pub no_record: bool,
    /// Keep every N-th tick on the recording's per-tick channels.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub record_every: u64,
    /// Serve the recording live to Foxglove on 127.0.0.1:PORT.
    #[arg(long, value_name = "PORT")]
    pub live: Option<u16>,
    /// How long the run may take before its processes are ended by their pids, seconds
    /// (default: --duration and two minutes; without --duration, a day).
    #[arg(long)]
    pub limit_s: Option<f64>,
    /// What is in the plant loop's slot: `sim`, the simulated robot (plant-proc); or
    /// `ethercat-sim`, bridge-proc over EtherCAT to emulated CiA 402 drives on a veth pair in
    /// a network namespace of its own (needs root: docs/ethercat.md).
    #[arg(long, value_enum, default_value = "sim")]
    pub plant: PlantKind,
    /// The drive file (--plant ethercat-sim; default: the built-in one).
    #[arg(long, value_name = "FILE.toml")]
    pub drives: Option<PathBuf>,
    /// Write every bus frame as pcap, as the bridge sees them (--plant ethercat-sim).
    #[arg(long, value_name = "FILE.pcap")]
    pub bus_capture: Option<PathBuf>,
    /// An injection into the emulated drives, WHEN:WHAT (repeatable; --plant ethercat-sim):
    /// WHEN is frame=N or t=S, WHAT is duplicate, late=MS, drop=MS, fault=POSITION[:CODE] or
    /// emergency=POSITION[:CODE].
    #[arg(long = "inject", value_name = "WHEN:WHAT")]
    pub inject: Vec<String>,
}

/// What is in the plant loop's slot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PlantKind {
    /// The simulated robot (plant-proc).
    Sim,
    /// bridge-proc over EtherCAT to emulated drives (drives-sim-proc) on a veth pair.
    EthercatSim,
}

/// The longest run that gets a trace and a picture, seconds (a trace row per tick, about
/// 140 bytes: 600 s is 84 MB).
pub const PICTURE_UP_TO_S: f64 = 600.0;

/// How the main job ended.
#[derive(Debug)]
pub struct JobEnd {
    pub dir: PathBuf,
    /// What plant-proc printed (the summary).
    pub summary: String,
    /// The processes that did not exit 0, with how they ended.
    pub failed: Vec<String>,
}

/// Why the main job could not run.
#[derive(Debug, thiserror::Error)]
pub enum JobError {
    #[error("{0}")]
    Launch(#[from] LaunchError),
    #[error("cannot make the run directory {}: {source}", path.display())]
    RunDir { path: PathBuf, source: std::io::Error },
    #[error("--duration = {0}: must be a positive number of seconds")]
    Duration(f64),
    #[error("--limit-s = {0}: must be a positive number of seconds")]
    Limit(f64),
    #[error("{0}")]
    Segment(#[from] super::ethercat::SegmentError),
    #[error("{0} is only for --plant ethercat-sim")]
    NotABus(&'static str),
}

impl JobError {
    /// Bad input (the command line, missing privileges): exit code 2.
    pub fn is_usage(&self) -> bool {
        matches!(
            self,
            JobError::Duration(_)
                | JobError::Limit(_)
                | JobError::NotABus(_)
                | JobError::Segment(super::ethercat::SegmentError::Capabilities(_))
        )
    }
}

impl JobArgs {
    /// The rig run these arguments ask for, into `dir`.
    pub fn rig_run(&self, dir: &Path) -> Result<RigRun, JobError> {
        let mut run = RigRun::new(
            self.rig
                .clone()
                .unwrap_or_else(|| format!("rig-{}", std::process::id())),
            dir,
        );
        run.config.clone_from(&self.config);
        run.gains.clone_from(&self.gains);
        run.logs = Some(dir.to_path_buf());
        run.plant_args = vec!["--mode".into(), self.mode.name().into()];
        if let Some(d) = self.duration {
            if !(d.is_finite() && d > 0.0) {
                return Err(JobError::Duration(d));
            }
            run.plant_args.extend(["--duration".into(), d.to_string()]);
        }
        if !self.no_record {
            run.plant_args.extend([
                "--record".into(),
                dir.join("run.mcap").to_string_lossy().into_owned(),
                "--record-every".into(),
                self.record_every.to_string(),
            ]);
        }
        if let Some(port) = self.live {
            run.plant_args.extend(["--live".into(), port.to_string()]);
        }
        // The trace feeds the run's picture (run.png); it is held in memory to the run's end,
        // so a long run goes without (the soak has its interval logs).
        if self.duration.is_none_or(|d| d <= PICTURE_UP_TO_S) {
            run.plant_args.push("--trace".into());
        }
        run.echo_plant = self.live.is_some();
        run.limit = match self.limit_s {
            Some(l) if l.is_finite() && l > 0.0 => Duration::from_secs_f64(l),
            Some(l) => return Err(JobError::Limit(l)),
            None => Duration::from_secs_f64(self.duration.map_or(86_400.0, |d| d + 120.0)),
        };
        Ok(run)
    }

    /// The run directory: `--out`, or runs/<date>-<mode>.
    pub fn dir(&self) -> PathBuf {
        self.out
            .clone()
            .unwrap_or_else(|| PathBuf::from(format!("runs/{}-{}", local_stamp(), self.mode.name())))
    }
}

/// Runs the main job with the binaries of `bin_dir`; `interrupt`: the launcher's Ctrl-C.
pub fn run(args: &JobArgs, bin_dir: &Path, interrupt: &AtomicBool) -> Result<JobEnd, JobError> {
    let dir = args.dir();
    std::fs::create_dir_all(&dir).map_err(|source| JobError::RunDir {
        path: dir.clone(),
        source,
    })?;
    let mut run = args.rig_run(&dir)?;
    let segment = match args.plant {
        PlantKind::Sim => {
            if args.drives.is_some() || args.bus_capture.is_some() || !args.inject.is_empty() {
                return Err(JobError::NotABus("--drives, --bus-capture and --inject are"));
            }
            None
        }
        PlantKind::EthercatSim => {
            let opts = SegmentOptions {
                drives: args.drives.clone(),
                frames_pace: args.mode == Mode::Lockstep,
                inject: args.inject.clone(),
                capture: None,
                only: None,
                echo: false,
            };
            let segment = Segment::create(&run.rig, bin_dir, &run.common(), &opts, &dir)?;
            run.plant_program = "bridge-proc".into();
            run.plant_args.extend(["--interface".into(), segment.interface.clone()]);
            if let Some(d) = &args.drives {
                run.plant_args
                    .extend(["--drives".into(), d.to_string_lossy().into_owned()]);
            }
            if let Some(c) = &args.bus_capture {
                run.plant_args
                    .extend(["--bus-capture".into(), c.to_string_lossy().into_owned()]);
            }
            Some(segment)
        }
    };
    let outputs = run.start(bin_dir)?.wait(Some(interrupt));
    let mut failed = match &outputs {
        Ok(o) => failed(o, &run.plant_program),
        Err(_) => Vec::new(),
    };
    if let Some(segment) = segment {
        match segment.finish(Duration::from_secs(5)) {
            Ok(ended) if ended == "exit 0" => {}
            Ok(ended) => failed.push(format!("drives-sim-proc {ended}")),
            Err(e) => failed.push(format!("drives-sim-proc: {e}")),
        }
    }
    outputs?;
    let summary = std::fs::read_to_string(dir.join("summary.txt")).unwrap_or_default();
    Ok(JobEnd { dir, summary, failed })
}

/// The processes of a run that did not exit 0, with how they ended (`plant`: the plant
/// loop's binary).
pub fn failed(outputs: &super::Outputs, plant: &str) -> Vec<String> {
    [
        (plant, &outputs.plant),
        ("controller-proc", &outputs.controller),
        ("disturbance-proc", &outputs.disturbance),
    ]
    .into_iter()
    .filter(|(_, o)| !o.status.success())
    .map(|(n, o)| format!("{n} {}", super::process::ended(&o.status)))
    .collect()
}

/// The local date and time as YYYYmmdd-HHMMSS (run directories' names).
pub fn local_stamp() -> String {
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as libc::time_t;
    // SAFETY: localtime_r writes into the zeroed tm we own; strftime writes at most the
    // buffer's length and returns how much it wrote.
    unsafe {
        let mut tm: libc::tm = std::mem::zeroed();
        if libc::localtime_r(&now, &mut tm).is_null() {
            return now.to_string();
        }
        let mut buf = [0u8; 32];
        let n = libc::strftime(buf.as_mut_ptr().cast(), buf.len(), c"%Y%m%d-%H%M%S".as_ptr(), &tm);
        String::from_utf8_lossy(&buf[..n]).into_owned()
    }
}
