//! The one launcher of a rig run: disturbance-proc and controller-proc started on a rig name,
//! then plant-proc (which waits for them), all three waited for within a limit, and ended by
//! their pids if they do not end by themselves. `tune --in-the-loop` and the cross-process
//! tests run the rig through it; the run's report is read back with [`RunReport::read`].
//!
//! [`RunReport::read`]: crate::report::RunReport::read

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

/// Why a launch failed.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    #[error("cannot start {}: {source}", path.display())]
    Start { path: PathBuf, source: std::io::Error },
    #[error("{name} did not end within {limit:?} (ended by its pid); stderr: {stderr}")]
    Hung {
        name: String,
        limit: Duration,
        stderr: String,
    },
    #[error("waiting for {name}: {source}")]
    Wait { name: String, source: std::io::Error },
}

/// A started process, ended by its pid if it is dropped before it ended. Its output is read
/// by a thread of its own as it comes (a child writing more than a pipe holds never blocks).
#[derive(Debug)]
pub struct Process {
    pub name: String,
    pid: i32,
    /// The waiting thread's answer: the child's exit and output (`None` once received).
    ended: Option<std::sync::mpsc::Receiver<std::io::Result<Output>>>,
    /// That answer, where `has_ended` received it before `finish`.
    output: Option<std::io::Result<Output>>,
}

impl Process {
    /// Starts `bin_dir/name` with `args`; `capture`: keep its output (else it is discarded).
    pub fn start(bin_dir: &Path, name: &str, args: &[&str], capture: bool) -> Result<Process, LaunchError> {
        let path = bin_dir.join(name);
        let out = || if capture { Stdio::piped() } else { Stdio::null() };
        let child = Command::new(&path)
            .args(args)
            .env("IOX2_LOG_LEVEL", "Error")
            .stdin(Stdio::null())
            .stdout(out())
            .stderr(out())
            .spawn()
            .map_err(|source| LaunchError::Start { path, source })?;
        let pid = child.id() as i32;
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            // Reads both pipes to their end and reaps the child.
            let _ = tx.send(child.wait_with_output());
        });
        Ok(Process {
            name: name.to_string(),
            pid,
            ended: Some(rx),
            output: None,
        })
    }

    pub fn pid(&self) -> i32 {
        self.pid
    }

    /// Whether the process has ended (its output is kept for `finish`); does not wait.
    pub fn has_ended(&mut self) -> bool {
        if let Some(ended) = &self.ended
            && let Ok(out) = ended.try_recv()
        {
            (self.output, self.ended) = (Some(out), None);
        }
        self.output.is_some()
    }

    /// Sends `signal` to this process only (nothing once it has ended or been waited for).
    pub fn signal(&self, signal: i32) {
        if self.ended.is_some() {
            // SAFETY: kill(2) on the pid of a child we started; it is reaped only by our
            // waiting thread, and `ended` is taken once that thread's answer is received.
            unsafe { libc::kill(self.pid, signal) };
        }
    }

    /// Waits up to `limit` for the process to end; ends it by its pid if it does not.
    pub fn finish(mut self, limit: Duration) -> Result<Output, LaunchError> {
        let name = self.name.clone();
        let wait = |source| LaunchError::Wait {
            name: name.clone(),
            source,
        };
        if let Some(out) = self.output.take() {
            return out.map_err(wait);
        }
        let Some(ended) = self.ended.take() else {
            return Err(LaunchError::Wait {
                name: self.name.clone(),
                source: std::io::Error::other("already finished"),
            });
        };
        match ended.recv_timeout(limit) {
            Ok(out) => out.map_err(wait),
            Err(_) => {
                // SAFETY: as in `signal`: our child, not reaped before its thread answers.
                unsafe { libc::kill(self.pid, libc::SIGKILL) };
                let out = ended
                    .recv()
                    .map_err(|e| wait(std::io::Error::other(e)))?
                    .map_err(wait)?;
                Err(LaunchError::Hung {
                    name,
                    limit,
                    stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
                })
            }
        }
    }
}

impl Drop for Process {
    fn drop(&mut self) {
        if let Some(ended) = self.ended.take() {
            // SAFETY: as in `signal`.
            unsafe { libc::kill(self.pid, libc::SIGKILL) };
            let _ = ended.recv();
        }
    }
}

/// One rig run: the three processes on `rig`, the plant writing into `out`.
#[derive(Debug, Clone)]
pub struct RigRun {
    pub rig: String,
    pub out: PathBuf,
    /// Given to all three processes.
    pub config: Option<PathBuf>,
    /// Given to controller-proc and plant-proc.
    pub gains: Option<PathBuf>,
    pub plant_args: Vec<String>,
    pub controller_args: Vec<String>,
    pub disturbance_args: Vec<String>,
    /// Keep the processes' output (else it is discarded).
    pub capture: bool,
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

impl RigRun {
    pub fn new(rig: impl Into<String>, out: impl Into<PathBuf>) -> Self {
        Self {
            rig: rig.into(),
            out: out.into(),
            config: None,
            gains: None,
            plant_args: Vec::new(),
            controller_args: Vec::new(),
            disturbance_args: Vec::new(),
            capture: true,
            limit: Duration::from_secs(90),
        }
    }

    /// Runs the three processes of `bin_dir` and waits for them.
    pub fn run(&self, bin_dir: &Path) -> Result<Outputs, LaunchError> {
        let mut common = vec!["--rig".to_string(), self.rig.clone()];
        if let Some(c) = &self.config {
            common.extend(["--config".into(), c.to_string_lossy().into_owned()]);
        }
        let mut with_gains = common.clone();
        if let Some(g) = &self.gains {
            with_gains.extend(["--gains".into(), g.to_string_lossy().into_owned()]);
        }
        let args = |base: &[String], extra: &[String]| -> Vec<String> { base.iter().chain(extra).cloned().collect() };
        let start = |name: &str, a: Vec<String>| {
            let a: Vec<&str> = a.iter().map(String::as_str).collect();
            Process::start(bin_dir, name, &a, self.capture)
        };
        let d = start("disturbance-proc", args(&common, &self.disturbance_args))?;
        let c = start("controller-proc", args(&with_gains, &self.controller_args))?;
        let mut plant = args(&with_gains, &["--out".into(), self.out.to_string_lossy().into_owned()]);
        plant.extend(self.plant_args.iter().cloned());
        let plant = start("plant-proc", plant)?.finish(self.limit);
        if !plant.as_ref().is_ok_and(|o| o.status.success()) {
            // A plant that failed may not have told its peers: Ctrl-C ends them cleanly.
            c.signal(libc::SIGINT);
            d.signal(libc::SIGINT);
        }
        // The peers end with the plant's run (or its stop request); past the limit, by pid.
        let controller = c.finish(self.limit);
        let disturbance = d.finish(self.limit);
        Ok(Outputs {
            plant: plant?,
            controller: controller?,
            disturbance: disturbance?,
        })
    }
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
        let out = done.finish(Duration::from_secs(1)).expect("the kept output");
        assert_eq!((out.status.code(), out.stdout.as_slice()), (Some(3), &b"out\n"[..]));
        // Dropped while running: ended by its pid, not waited for 5 s.
        let t0 = std::time::Instant::now();
        drop(running);
        assert!(t0.elapsed() < Duration::from_secs(4));
    }
}
