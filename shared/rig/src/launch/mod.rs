//! The one launcher of the rig: every script, the tuner in the loop and the cross-process
//! tests start the rig's processes through it.
//!
//! - [`process`]: one started process, its output kept, discarded or logged, ended by its pid;
//! - this module: one rig run ([`RigRun`]): disturbance-proc and controller-proc started on a
//!   rig name, then plant-proc (which waits for them); supervised while it runs ([`Running`]):
//!   a peer that fails stops the plant (so it writes its report), Ctrl-C stops all three, a
//!   process past its limit is ended by its pid; afterwards, how each process ended goes into
//!   `report.json` (`launch`), and the launcher writes `report.json` itself when the plant
//!   died without one;
//! - [`job`], [`soak`], [`faults`], [`profile`]: the main job and the other scripts' runs
//!   (`rig-proc run`, `soak`, `faults`, `profile`).
//!
//! The run's report is read back with [`RunReport::read`].
//!
//! [`RunReport::read`]: crate::report::RunReport::read

pub mod bus_bench;
pub mod chaos;
pub mod ethercat;
pub mod faults;
pub mod job;
pub mod process;
pub mod profile;
pub mod soak;

pub use process::{Process, Sink};

use crate::report::{LaunchReport, ProcessEnd};
use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Why a launch failed.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    #[error("cannot start {}: {source}", path.display())]
    Start { path: PathBuf, source: std::io::Error },
    #[error("cannot write the log {}: {source}", path.display())]
    Log { path: PathBuf, source: std::io::Error },
    #[error("{name} did not end within {limit:?} (ended by its pid); stderr: {stderr}")]
    Hung {
        name: String,
        limit: Duration,
        stderr: String,
    },
    #[error("waiting for {name}: {source}")]
    Wait { name: String, source: std::io::Error },
    #[error("cannot write {}: {source}", path.display())]
    Report { path: PathBuf, source: std::io::Error },
    #[error("cannot read {}: {detail}", path.display())]
    ReadReport { path: PathBuf, detail: String },
}

/// How long the peers may take to end after the plant ended (its end-of-run sample stops
/// them) before they are asked with Ctrl-C.
const PEERS_END_WITHIN: Duration = Duration::from_secs(5);
/// How often a running rig is looked at.
const POLL: Duration = Duration::from_millis(10);

/// One rig run: the three processes on `rig`, the plant writing into `out`.
#[derive(Debug, Clone)]
pub struct RigRun {
    pub rig: String,
    pub out: PathBuf,
    /// Given to all three processes.
    pub config: Option<PathBuf>,
    /// Given to controller-proc and plant-proc.
    pub gains: Option<PathBuf>,
    /// The plant loop's binary: plant-proc, or bridge-proc for a run through a bus.
    pub plant_program: String,
    pub plant_args: Vec<String>,
    pub controller_args: Vec<String>,
    pub disturbance_args: Vec<String>,
    /// Keep the processes' output (else it is discarded); [`RigRun::logs`] overrides it.
    pub capture: bool,
    /// Write each process's output into this directory instead: `plant.log`,
    /// `controller.log`, `disturbance.log` (standard error) and the plant's `summary.txt`.
    pub logs: Option<PathBuf>,
    /// Echo the plant's standard error (progress lines) while it runs.
    pub echo_plant: bool,
    /// How long each process may take.
    pub limit: Duration,
}

/// What the three processes printed, and how they ended.
#[derive(Debug)]
pub struct Outputs {
    pub plant: Output,
    pub controller: Output,
    pub disturbance: Output,
}

/// The three processes of a started run.
#[derive(Debug)]
pub struct Running {
    pub plant: Process,
    pub controller: Process,
    pub disturbance: Process,
    run: RigRun,
    bin_dir: PathBuf,
    started: Instant,
    /// What the launcher did to the run (a peer's failure, Ctrl-C), in words.
    actions: Vec<String>,
    /// Processes that ended before the run was over, by the launcher's hand or not.
    replaced: Vec<ProcessEnd>,
    /// The launcher's supervisor kills and restarts peers (the chaos soak): a peer that ended
    /// is not a failure of the run.
    pub supervised: bool,
}

impl RigRun {
    pub fn new(rig: impl Into<String>, out: impl Into<PathBuf>) -> Self {
        Self {
            rig: rig.into(),
            out: out.into(),
            config: None,
            gains: None,
            plant_program: "plant-proc".into(),
            plant_args: Vec::new(),
            controller_args: Vec::new(),
            disturbance_args: Vec::new(),
            capture: true,
            logs: None,
            echo_plant: false,
            limit: Duration::from_secs(90),
        }
    }

    /// The arguments every process of the run gets (the rig's name, the configuration).
    pub fn common(&self) -> Vec<String> {
        let mut common = vec!["--rig".to_string(), self.rig.clone()];
        if let Some(c) = &self.config {
            common.extend(["--config".into(), c.to_string_lossy().into_owned()]);
        }
        common
    }

    fn with_gains(&self) -> Vec<String> {
        let mut args = self.common();
        if let Some(g) = &self.gains {
            args.extend(["--gains".into(), g.to_string_lossy().into_owned()]);
        }
        args
    }

    fn sink(&self, short: &str, stdout: Option<&str>, echo: bool) -> Sink {
        match &self.logs {
            Some(dir) => Sink::Files {
                stdout: stdout.map_or_else(|| PathBuf::from("/dev/null"), |s| dir.join(s)),
                stderr: dir.join(format!("{short}.log")),
                echo,
            },
            None if self.capture => Sink::Capture,
            None => Sink::Discard,
        }
    }

    fn start_one(&self, bin_dir: &Path, name: &str, args: Vec<String>, sink: &Sink) -> Result<Process, LaunchError> {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        Process::start_program(&bin_dir.join(name), name, &a, sink)
    }

    /// Starts controller-proc (again, for a restart), with the run's arguments.
    fn start_controller(&self, bin_dir: &Path, restart: usize) -> Result<Process, LaunchError> {
        let mut sink = self.sink("controller", None, false);
        restart_log(&mut sink, restart);
        let args = self
            .with_gains()
            .into_iter()
            .chain(self.controller_args.clone())
            .collect();
        self.start_one(bin_dir, "controller-proc", args, &sink)
    }

    /// Starts the three processes of `bin_dir`: disturbance-proc and controller-proc first,
    /// then plant-proc (which waits for them). A `report.json` left in the run directory by an
    /// earlier run is removed first, so the one there afterwards is this run's.
    pub fn start(&self, bin_dir: &Path) -> Result<Running, LaunchError> {
        let old = self.out.join("report.json");
        if old.exists() {
            std::fs::remove_file(&old).map_err(|source| LaunchError::Report { path: old, source })?;
        }
        let d_args = self.common().into_iter().chain(self.disturbance_args.clone()).collect();
        let disturbance = self.start_one(
            bin_dir,
            "disturbance-proc",
            d_args,
            &self.sink("disturbance", None, false),
        )?;
        let controller = self.start_controller(bin_dir, 0)?;
        let mut plant = self.with_gains();
        plant.extend(["--out".into(), self.out.to_string_lossy().into_owned()]);
        plant.extend(self.plant_args.iter().cloned());
        let plant = self.start_one(
            bin_dir,
            &self.plant_program,
            plant,
            &self.sink("plant", Some("summary.txt"), self.echo_plant),
        )?;
        if let Some(dir) = &self.logs {
            let pids = format!(
                "disturbance-proc {}\ncontroller-proc {}\n{} {}\n",
                disturbance.pid(),
                controller.pid(),
                self.plant_program,
                plant.pid()
            );
            let path = dir.join("pids.txt");
            std::fs::write(&path, pids).map_err(|source| LaunchError::Report { path, source })?;
        }
        Ok(Running {
            plant,
            controller,
            disturbance,
            run: self.clone(),
            bin_dir: bin_dir.to_path_buf(),
            started: Instant::now(),
            actions: Vec::new(),
            replaced: Vec::new(),
            supervised: false,
        })
    }

    /// Runs the three processes of `bin_dir` and waits for them.
    pub fn run(&self, bin_dir: &Path) -> Result<Outputs, LaunchError> {
        self.start(bin_dir)?.wait(None)
    }
}

impl Running {
    /// Seconds since the start.
    pub fn elapsed_s(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    /// Ends controller-proc with `signal` (the scenario's fault), and says so in the report.
    pub fn signal_controller(&mut self, signal: i32, what: &str) {
        self.controller.signal(signal);
        self.actions.push(format!("{what} at {:.2} s", self.elapsed_s()));
    }

    /// Says what the launcher did, for the report (`launch.actions`), with the time.
    pub fn act(&mut self, what: &str) {
        self.actions.push(format!("{what} at {:.2} s", self.elapsed_s()));
    }

    /// A new disturbance-proc in place of one that ended (its end is kept for the report).
    pub fn restart_disturbance(&mut self) -> Result<(), LaunchError> {
        let mut sink = self.run.sink("disturbance", None, false);
        restart_log(
            &mut sink,
            1 + self.replaced.iter().filter(|p| p.name == "disturbance-proc").count(),
        );
        let args = self
            .run
            .common()
            .into_iter()
            .chain(self.run.disturbance_args.clone())
            .collect();
        let new = self.run.start_one(&self.bin_dir, "disturbance-proc", args, &sink)?;
        let old = std::mem::replace(&mut self.disturbance, new);
        let (pid, name) = (old.pid(), old.name.clone());
        let (out, cpu_s) = old.finish_timed(self.run.limit);
        self.replaced.push(ProcessEnd {
            name,
            pid,
            ended: process::ended(&out?.status),
            cpu_s,
        });
        self.act(&format!("disturbance-proc restarted (pid {})", self.disturbance.pid()));
        Ok(())
    }

    /// A new controller-proc in place of one that ended (its end is kept for the report).
    pub fn restart_controller(&mut self) -> Result<(), LaunchError> {
        let n = 1 + self.replaced.iter().filter(|p| p.name == "controller-proc").count();
        let new = self.run.start_controller(&self.bin_dir, n)?;
        let old = std::mem::replace(&mut self.controller, new);
        let pid = old.pid();
        let name = old.name.clone();
        let (out, cpu_s) = old.finish_timed(self.run.limit);
        self.replaced.push(ProcessEnd {
            name,
            pid,
            ended: process::ended(&out?.status),
            cpu_s,
        });
        self.actions.push(format!(
            "controller-proc restarted (pid {}) at {:.2} s",
            self.controller.pid(),
            self.elapsed_s()
        ));
        Ok(())
    }

    /// Waits for the run to end, watching it: a peer that fails stops the plant with Ctrl-C
    /// (it then writes its report, cut short), `interrupt` set (the launcher's Ctrl-C) stops
    /// all three, and a process past the run's limit is ended by its pid. Afterwards,
    /// `report.json` says how much CPU time each process used, and how each ended when one did
    /// not end well.
    pub fn wait(self, interrupt: Option<&AtomicBool>) -> Result<Outputs, LaunchError> {
        self.wait_watching(interrupt, |_, _| {})
    }

    /// [`Running::wait`], calling `watch` with the run and its seconds since the start every
    /// few milliseconds while the plant runs (a soak's samples of memory, its gains pushes).
    pub fn wait_watching(
        mut self,
        interrupt: Option<&AtomicBool>,
        mut watch: impl FnMut(&mut Running, f64),
    ) -> Result<Outputs, LaunchError> {
        let limit = self.run.limit;
        let mut interrupted = false;
        let mut peer_failed = false;
        while !self.plant.has_ended() {
            if !interrupted && interrupt.is_some_and(|i| i.load(Ordering::Relaxed)) {
                interrupted = true;
                self.actions
                    .push(format!("stopped (Ctrl-C or SIGTERM) at {:.2} s", self.elapsed_s()));
                for p in [&mut self.plant, &mut self.controller, &mut self.disturbance] {
                    p.signal(libc::SIGINT);
                }
            }
            if !peer_failed && !self.supervised {
                for peer in [&mut self.controller, &mut self.disturbance] {
                    if peer.has_ended() && !peer.status().is_some_and(|s| s.success()) {
                        peer_failed = true;
                        let how = peer.status().map_or("ended".into(), |s| process::ended(&s));
                        self.actions.push(format!(
                            "{} {how} at {:.2} s; plant-proc stopped with Ctrl-C",
                            peer.name,
                            self.started.elapsed().as_secs_f64()
                        ));
                        self.plant.signal(libc::SIGINT);
                    }
                }
            }
            if self.started.elapsed() > limit {
                break;
            }
            let t = self.elapsed_s();
            watch(&mut self, t);
            std::thread::sleep(POLL);
        }
        let Running {
            plant,
            mut controller,
            mut disturbance,
            run,
            started,
            mut actions,
            mut replaced,
            ..
        } = self;
        let pids = [plant.pid(), controller.pid(), disturbance.pid()];
        let (plant, plant_cpu) = plant.finish_timed(Duration::from_millis(100));
        if !plant.as_ref().is_ok_and(|o| o.status.success()) {
            // A plant that failed may not have told its peers: Ctrl-C ends them cleanly.
            controller.signal(libc::SIGINT);
            disturbance.signal(libc::SIGINT);
            // Nor closed its recording: closed here up to its last complete chunk.
            actions.extend(close_recordings(&run.out));
        }
        let (controller, controller_cpu) = end_peer(controller, limit);
        let (disturbance, disturbance_cpu) = end_peer(disturbance, limit);
        let how = |r: &Result<Output, LaunchError>| match r {
            Ok(o) => process::ended(&o.status),
            Err(e) => e.to_string(),
        };
        let mut processes: Vec<ProcessEnd> = [
            (run.plant_program.as_str(), &plant, plant_cpu),
            ("controller-proc", &controller, controller_cpu),
            ("disturbance-proc", &disturbance, disturbance_cpu),
        ]
        .into_iter()
        .zip(pids)
        .map(|((name, r, cpu_s), pid)| ProcessEnd {
            name: name.into(),
            pid,
            ended: how(r),
            cpu_s,
        })
        .collect();
        processes.append(&mut replaced);
        let report = LaunchReport::of(processes, std::mem::take(&mut actions), started.elapsed().as_secs_f64());
        note(&report, &run.out.join("report.json"))?;
        Ok(Outputs {
            plant: plant?,
            controller: controller?,
            disturbance: disturbance?,
        })
    }
}

/// A restarted process logs beside the first one: `<name>.restarted.log`, then
/// `<name>.restarted-2.log` and on (`restart` 0: the first start, its own log).
fn restart_log(sink: &mut Sink, restart: usize) {
    if let Sink::Files { stderr, .. } = sink {
        match restart {
            0 => {}
            1 => *stderr = stderr.with_extension("restarted.log"),
            n => *stderr = stderr.with_extension(format!("restarted-{n}.log")),
        }
    }
}

/// The recordings in `dir` that their writer left open, closed after their last complete
/// record (`cdpr_record::recover`); what was done, for the report.
fn close_recordings(dir: &Path) -> Vec<String> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut said = Vec::new();
    for path in entries.flatten().map(|e| e.path()) {
        if path.extension().is_none_or(|e| e != "mcap") {
            continue;
        }
        let name = path.file_name().unwrap_or_default().to_string_lossy().into_owned();
        match cdpr_record::recover::recover(&path) {
            Ok(cdpr_record::recover::Recovery::Complete) => {}
            Ok(cdpr_record::recover::Recovery::Closed { kept, length, .. }) => said.push(format!(
                "{name} left open by plant-proc: closed after its last complete record ({kept} of {length} bytes kept)"
            )),
            Err(e) => said.push(format!("{name} could not be closed: {e}")),
        }
    }
    said
}

/// Puts each process's CPU time into the plant's `report.json` (`cpu_s`), and `launch` when a
/// process did not end well (or the launcher stepped in); writes `report.json` itself when the
/// plant left none and the run was cut: what ended how, and what was cut.
fn note(launch: &LaunchReport, path: &Path) -> Result<(), LaunchError> {
    if launch.complete && !path.exists() {
        return Ok(());
    }
    let mut report = if path.exists() {
        let text = std::fs::read_to_string(path).map_err(|e| LaunchError::ReadReport {
            path: path.to_path_buf(),
            detail: e.to_string(),
        })?;
        serde_json::from_str::<serde_json::Value>(&text).map_err(|e| LaunchError::ReadReport {
            path: path.to_path_buf(),
            detail: e.to_string(),
        })?
    } else {
        serde_json::json!({
            "complete": false,
            "cut": "plant-proc wrote no report: this one is the launcher's, with how each process ended",
        })
    };
    // Each process's CPU time (a restarted one's summed over its runs).
    let mut cpu_s = std::collections::BTreeMap::<String, f64>::new();
    for p in &launch.processes {
        if let Some(s) = p.cpu_s {
            *cpu_s.entry(p.name.clone()).or_default() += s;
        }
    }
    report["cpu_s"] = serde_json::json!(cpu_s);
    if !launch.complete {
        report["launch"] = serde_json::to_value(launch).map_err(|e| LaunchError::ReadReport {
            path: path.to_path_buf(),
            detail: e.to_string(),
        })?;
    }
    let text = serde_json::to_string_pretty(&report).map_err(|e| LaunchError::ReadReport {
        path: path.to_path_buf(),
        detail: e.to_string(),
    })?;
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|source| LaunchError::Report {
            path: dir.to_path_buf(),
            source,
        })?;
    }
    std::fs::write(path, text + "\n").map_err(|source| LaunchError::Report {
        path: path.to_path_buf(),
        source,
    })
}

/// Runs a tool (`program`: a path, or a name found on the PATH) to its end, within `limit`.
pub fn tool(program: &Path, args: &[&str], sink: &Sink, limit: Duration) -> Result<Output, LaunchError> {
    let name = program
        .file_name()
        .map_or_else(|| program.display().to_string(), |n| n.to_string_lossy().into_owned());
    Process::start_program(program, &name, args, sink)?.finish(limit)
}

/// Runs one of tuner-proc's reports (`args`: its subcommand and arguments) on a finished run:
/// its standard error passed on, its standard output returned; a report that fails is added
/// to `failed`.
pub fn report(bin_dir: &Path, args: &[&str], failed: &mut Vec<String>) -> Result<String, LaunchError> {
    let o = tool(
        &bin_dir.join("tuner-proc"),
        args,
        &Sink::Capture,
        Duration::from_secs(300),
    )?;
    if !o.status.success() {
        failed.push(format!(
            "tuner-proc {} {}",
            args.first().copied().unwrap_or(""),
            process::ended(&o.status)
        ));
    }
    eprint!("{}", String::from_utf8_lossy(&o.stderr));
    Ok(String::from_utf8_lossy(&o.stdout).into_owned())
}

/// A run directory under runs/ named `prefix-<local date and time>suffix`, or `out`; made.
pub fn run_dir(out: Option<&Path>, prefix: &str, suffix: &str) -> Result<PathBuf, LaunchError> {
    let dir = out.map_or_else(
        || PathBuf::from(format!("runs/{prefix}{}{suffix}", job::local_stamp())),
        Path::to_path_buf,
    );
    std::fs::create_dir_all(&dir).map_err(|source| LaunchError::Report {
        path: dir.clone(),
        source,
    })?;
    Ok(dir)
}

/// Writes `text` into `path`.
pub fn write(path: &Path, text: &str) -> Result<(), LaunchError> {
    std::fs::write(path, text).map_err(|source| LaunchError::Report {
        path: path.to_path_buf(),
        source,
    })
}

/// A `[rig]` section with this placement and locked memory (the soak's and the profile's).
pub fn placement_config(plant_cpu: i32, controller_cpu: i32, fifo_priority: i32) -> String {
    format!(
        "[rig]\nplant-cpu = {plant_cpu}\ncontroller-cpu = {controller_cpu}\nfifo-priority = {fifo_priority}\nlock-memory = true\n"
    )
}

/// The machine's last CPU (where the soak and the profile place the loop).
pub fn last_cpu() -> i32 {
    // SAFETY: sysconf has no preconditions.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    (n.max(1) - 1) as i32
}

/// A peer after the plant ended: given [`PEERS_END_WITHIN`] to end with the run, then asked
/// with Ctrl-C, then ended by its pid past `limit`; with the CPU time it used.
fn end_peer(mut p: Process, limit: Duration) -> (Result<Output, LaunchError>, Option<f64>) {
    let t0 = Instant::now();
    while !p.has_ended() && t0.elapsed() < PEERS_END_WITHIN {
        std::thread::sleep(POLL);
    }
    p.signal(libc::SIGINT);
    p.finish_timed(limit)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn has_ended_does_not_wait_and_keeps_the_output_for_finish() {
        let mut running = Process::start(Path::new("/bin"), "sleep", &["5"], true).expect("sleep");
        assert!(!running.has_ended(), "sleep 5 still runs");
        let mut done = Process::start(Path::new("/bin"), "sh", &["-c", "echo out; exit 3"], true).expect("sh");
        let t0 = std::time::Instant::now();
        while !done.has_ended() {
            assert!(t0.elapsed() < Duration::from_secs(30), "sh -c never ended");
            std::thread::sleep(Duration::from_millis(5));
        }
        assert!(done.has_ended(), "still ended when asked again");
        assert_eq!(done.status().and_then(|s| s.code()), Some(3));
        let out = done.finish(Duration::from_secs(1)).expect("the kept output");
        assert_eq!((out.status.code(), out.stdout.as_slice()), (Some(3), &b"out\n"[..]));
        // Dropped while running: ended by its pid, not waited for 5 s.
        let t0 = std::time::Instant::now();
        drop(running);
        assert!(t0.elapsed() < Duration::from_secs(4));
    }

    #[test]
    fn a_process_s_cpu_time_is_what_it_used_not_how_long_it_ran() {
        let t0 = std::time::Instant::now();
        let busy = Process::start(
            Path::new("/bin"),
            "sh",
            &["-c", "i=0; while [ $i -lt 400000 ]; do i=$((i+1)); done"],
            false,
        )
        .expect("sh");
        let (out, busy_cpu) = busy.finish_timed(Duration::from_secs(120));
        let wall = t0.elapsed().as_secs_f64();
        assert!(out.expect("ends").status.success());
        let busy_cpu = busy_cpu.expect("the busy loop's CPU time");
        // It computed all along; it may have waited for a CPU on a loaded machine.
        assert!(
            busy_cpu > 0.2 * wall && busy_cpu <= wall + 0.05,
            "{busy_cpu} s of CPU in {wall} s"
        );
        let (out, idle_cpu) = Process::start(Path::new("/bin"), "sleep", &["0.5"], true)
            .expect("sleep")
            .finish_timed(Duration::from_secs(30));
        assert!(out.expect("ends").status.success());
        let idle_cpu = idle_cpu.expect("sleep's CPU time");
        assert!(idle_cpu < 0.1, "sleep 0.5 used {idle_cpu} s of CPU");
    }

    #[test]
    fn a_logged_process_writes_its_files_and_says_how_it_ended() {
        let dir = tempfile::tempdir().expect("temp dir");
        let sink = Sink::Files {
            stdout: dir.path().join("o.txt"),
            stderr: dir.path().join("e.log"),
            echo: true,
        };
        let p = Process::start_program(
            Path::new("/bin/sh"),
            "sh",
            &["-c", "echo out; echo err >&2; kill -9 $$"],
            &sink,
        )
        .expect("sh");
        let out = p.finish(Duration::from_secs(30)).expect("ends");
        assert_eq!(process::ended(&out.status), "killed by signal 9 (SIGKILL)");
        assert_eq!(
            std::fs::read_to_string(dir.path().join("o.txt")).expect("o.txt"),
            "out\n"
        );
        assert_eq!(
            std::fs::read_to_string(dir.path().join("e.log")).expect("e.log"),
            "err\n"
        );
    }
}
