//! The rig's latency against the machine's own limit (`scripts/profile-latency.sh`,
//! `rig-proc profile`), in five steps at the rig's period (1000 us) and priority (SCHED_FIFO
//! 80), the rig waiting on events (`rig.wait = "event"`, the default) on the last CPU and
//! polling (`"spin"`) on CPUs of its own:
//! 1. cyclictest alone, on the last CPU;
//! 2. the rig on events (the main job), plant-proc and controller-proc on the last CPU, with a
//!    second cyclictest on the same CPU one SCHED_FIFO step above it (so it never queues behind
//!    the rig): the machine's wake-up latency in the same minutes, which the comparison uses (a
//!    VM's host stalls come and go);
//! 3. the rig polling, plant-proc on the last CPU and controller-proc on the first (the config
//!    refuses two polling sides on one CPU; skipped on a machine of one CPU), without a
//!    cyclictest beside it (its wake-ups would preempt the poll);
//! 4. the bare iceoryx2 round trip on events (the `bare_roundtrip` example), pinned as in 2;
//! 5. the bare round trip with both ends polling (unpinned: its echo polls the whole run).
//!
//! Then `tuner-proc latency-report` puts the percentiles side by side (profile.json,
//! profile.txt, profile.png). cyclictest (rt-tests) and stress-ng are the script's to install.

use super::job::{self, JobArgs};
use super::{LaunchError, Process, Sink, last_cpu, placement_config, run_dir, tool, write};
use crate::Mode;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// The loop's period, microseconds.
const PERIOD_US: u64 = 1000;
/// The loop's SCHED_FIFO priority.
const PRIORITY: i32 = 80;

/// The profile's command line (`rig-proc profile`).
#[derive(Debug, Clone, clap::Args)]
pub struct ProfileArgs {
    /// Seconds of each step, a whole number.
    #[arg(long, default_value_t = 30)]
    pub duration: u64,
    /// A background load beside all three steps: stress-ng --cpu 2 --cpu-load 50.
    #[arg(long)]
    pub load: bool,
    /// The run directory (default: runs/profile-<date>, -load with --load).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Why the profile could not run.
#[derive(Debug, thiserror::Error)]
pub enum ProfileError {
    #[error("{0}")]
    Launch(#[from] LaunchError),
    #[error("{0}")]
    Rig(#[from] job::JobError),
    #[error("--duration must be a whole number of seconds, more than 0")]
    Duration,
    #[error("{what} failed ({how}): {stderr}")]
    Step { what: String, how: String, stderr: String },
    #[error("stopped with Ctrl-C")]
    Interrupted,
}

/// How the profile ended: the side-by-side report, and what failed.
#[derive(Debug)]
pub struct ProfileEnd {
    pub dir: PathBuf,
    pub report: String,
    pub failed: Vec<String>,
}

/// cyclictest's arguments for `loops` wake-ups at `priority` on `cpu`.
fn cyclictest(priority: i32, cpu: i32, loops: u64) -> Vec<String> {
    let (p, a, i, l) = (
        priority.to_string(),
        cpu.to_string(),
        PERIOD_US.to_string(),
        loops.to_string(),
    );
    ["-m", "-p", &p, "-a", &a, "-i", &i, "-l", &l, "-q", "-h", "20000"]
        .map(String::from)
        .to_vec()
}

/// Runs `program` with its standard output into `file`; an error names `what` if it fails.
fn step(program: &Path, args: &[String], file: &Path, what: &str, limit: Duration) -> Result<(), ProfileError> {
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    let sink = Sink::Files {
        stdout: file.to_path_buf(),
        stderr: file.with_extension("stderr"),
        echo: false,
    };
    let o = tool(program, &a, &sink, limit)?;
    let stderr = file.with_extension("stderr");
    if o.status.success() {
        if std::fs::metadata(&stderr).is_ok_and(|m| m.len() == 0) {
            let _ = std::fs::remove_file(&stderr);
        }
        return Ok(());
    }
    Err(ProfileError::Step {
        what: what.into(),
        how: super::process::ended(&o.status),
        stderr: std::fs::read_to_string(&stderr).unwrap_or_default(),
    })
}

/// Runs the three steps with the binaries of `bin_dir` (and `bin_dir/examples/bare_roundtrip`).
pub fn run(args: &ProfileArgs, bin_dir: &Path, interrupt: &AtomicBool) -> Result<ProfileEnd, ProfileError> {
    if args.duration == 0 {
        return Err(ProfileError::Duration);
    }
    let d = args.duration;
    let dir = run_dir(args.out.as_deref(), "profile-", if args.load { "-load" } else { "" })?;
    std::fs::create_dir_all(dir.join("rig")).map_err(|source| LaunchError::Report {
        path: dir.join("rig"),
        source,
    })?;
    let cpu = last_cpu();
    let mut settings =
        format!("period {PERIOD_US} us, SCHED_FIFO {PRIORITY}, CPU {cpu} (plant-proc and controller-proc), {d} s each");
    if args.load {
        settings += ", background load stress-ng --cpu 2 --cpu-load 50";
    }
    write(&dir.join("rig.toml"), &placement_config(cpu, cpu, PRIORITY))?;
    let _stress = if args.load {
        let timeout = format!("{}s", 5 * d + 120);
        let a = ["--cpu", "2", "--cpu-load", "50", "--timeout", &timeout, "--quiet"];
        let s = Process::start_program(Path::new("stress-ng"), "stress-ng", &a, &Sink::Discard)?;
        std::thread::sleep(Duration::from_secs(1));
        Some(s)
    } else {
        None
    };
    let limit = Duration::from_secs(d + 120);
    let loops = d * 1_000_000 / PERIOD_US;
    eprintln!("rig-proc profile: 1/5 cyclictest, {d} s ({settings})");
    step(
        Path::new("cyclictest"),
        &cyclictest(PRIORITY, cpu, loops),
        &dir.join("cyclictest.txt"),
        "cyclictest",
        limit,
    )?;
    if interrupt.load(Ordering::Relaxed) {
        return Err(ProfileError::Interrupted);
    }
    eprintln!("rig-proc profile: 2/5 the rig on events, {d} s");
    let during_args = cyclictest(PRIORITY + 1, cpu, (d + 3) * 1_000_000 / PERIOD_US);
    let during_file = dir.join("cyclictest-during.txt");
    let during = std::thread::spawn(move || {
        step(
            Path::new("cyclictest"),
            &during_args,
            &during_file,
            "cyclictest (during the rig)",
            limit,
        )
    });
    let rig = |dir: PathBuf, config: PathBuf| JobArgs {
        duration: Some(d as f64),
        mode: Mode::Realtime,
        out: Some(dir),
        config: Some(config),
        gains: None,
        rig: None,
        no_record: false,
        record_every: 1,
        live: None,
        limit_s: None,
        plant: job::PlantKind::Sim,
        drives: None,
        bus_capture: None,
        inject: Vec::new(),
    };
    let end = job::run(&rig(dir.join("rig"), dir.join("rig.toml")), bin_dir, interrupt)?;
    write(&dir.join("rig.txt"), &end.summary)?;
    during.join().map_err(|_| ProfileError::Step {
        what: "cyclictest (during the rig)".into(),
        how: "its thread panicked".into(),
        stderr: String::new(),
    })??;
    if interrupt.load(Ordering::Relaxed) {
        return Err(ProfileError::Interrupted);
    }
    let mut failed = end.failed;
    if cpu == 0 {
        eprintln!("rig-proc profile: 3/5 skipped: one CPU, and the rig polls only on CPUs of its own");
    } else {
        eprintln!("rig-proc profile: 3/5 the rig polling, {d} s");
        let config = dir.join("rig-spin.toml");
        write(&config, &(placement_config(cpu, 0, PRIORITY) + "wait = \"spin\"\n"))?;
        let end = job::run(&rig(dir.join("rig-spin"), config), bin_dir, interrupt)?;
        write(&dir.join("rig-spin.txt"), &end.summary)?;
        failed.extend(end.failed);
        if interrupt.load(Ordering::Relaxed) {
            return Err(ProfileError::Interrupted);
        }
    }
    eprintln!("rig-proc profile: 4/5 the bare iceoryx2 round trip on events, {d} s");
    let bare = bin_dir.join("examples/bare_roundtrip").to_string_lossy().into_owned();
    let hgrm = dir.join("bare.hgrm").to_string_lossy().into_owned();
    let (c, p) = (cpu.to_string(), PRIORITY.to_string());
    let a = [
        "-c",
        &c,
        "chrt",
        "-f",
        &p,
        &bare,
        &d.to_string(),
        &PERIOD_US.to_string(),
        &hgrm,
    ]
    .map(String::from);
    step(
        Path::new("taskset"),
        &a,
        &dir.join("bare.txt"),
        "the bare round trip",
        limit,
    )?;
    eprintln!("rig-proc profile: 5/5 the bare iceoryx2 round trip polling, {d} s");
    let hgrm = dir.join("bare-spin.hgrm").to_string_lossy().into_owned();
    let a = [&d.to_string(), &PERIOD_US.to_string(), &hgrm, "spin"].map(String::from);
    step(
        Path::new(&bare),
        &a,
        &dir.join("bare-spin.txt"),
        "the bare polling round trip",
        limit,
    )?;
    let dir_arg = dir.to_string_lossy().into_owned();
    let report = super::report(
        bin_dir,
        &["latency-report", &dir_arg, "--settings", &settings],
        &mut failed,
    )?;
    Ok(ProfileEnd { dir, report, failed })
}
