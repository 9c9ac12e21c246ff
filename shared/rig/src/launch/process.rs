//! One started process: its output kept, discarded or written to log files as it comes, and
//! how it ended.

use super::LaunchError;
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Output, Stdio};
use std::time::Duration;

/// Where a process's output goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Sink {
    /// Kept, and handed back when the process ends.
    Capture,
    /// Discarded.
    Discard,
    /// Written to files as it comes; `echo`: standard error also to the launcher's (progress
    /// lines of long runs).
    Files {
        stdout: PathBuf,
        stderr: PathBuf,
        echo: bool,
    },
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
        let sink = if capture { Sink::Capture } else { Sink::Discard };
        Self::start_program(&bin_dir.join(name), name, args, &sink)
    }

    /// Starts the program at `path` (or found on the PATH) under `name`, its output to `sink`.
    pub fn start_program(path: &Path, name: &str, args: &[&str], sink: &Sink) -> Result<Process, LaunchError> {
        let start = |source| LaunchError::Start {
            path: path.to_path_buf(),
            source,
        };
        let file = |p: &Path| {
            std::fs::File::create(p).map_err(|source| LaunchError::Log {
                path: p.to_path_buf(),
                source,
            })
        };
        let (stdout, stderr, echo) = match sink {
            Sink::Capture => (Stdio::piped(), Stdio::piped(), false),
            Sink::Discard => (Stdio::null(), Stdio::null(), false),
            Sink::Files { stdout, stderr, echo } => {
                let err = if *echo { Stdio::piped() } else { file(stderr)?.into() };
                (file(stdout)?.into(), err, *echo)
            }
        };
        let mut child = Command::new(path)
            .args(args)
            .env(
                "IOX2_LOG_LEVEL",
                std::env::var("IOX2_LOG_LEVEL").unwrap_or_else(|_| "Error".into()),
            )
            .stdin(Stdio::null())
            .stdout(stdout)
            .stderr(stderr)
            .spawn()
            .map_err(start)?;
        // Echoed standard error: each line to the log file and to ours, as it comes.
        let tee = match (echo, sink, child.stderr.take()) {
            (true, Sink::Files { stderr, .. }, Some(pipe)) => {
                let mut log = file(stderr)?;
                Some(std::thread::spawn(move || {
                    for line in std::io::BufReader::new(pipe).lines().map_while(Result::ok) {
                        let _ = writeln!(log, "{line}");
                        eprintln!("{line}");
                    }
                }))
            }
            (_, _, pipe) => {
                child.stderr = pipe;
                None
            }
        };
        let pid = child.id() as i32;
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            // Reads the pipes to their end and reaps the child.
            let out = child.wait_with_output();
            if let Some(t) = tee {
                let _ = t.join();
            }
            let _ = tx.send(out);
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

    /// How it ended, once it has (`has_ended`).
    pub fn status(&self) -> Option<ExitStatus> {
        self.output.as_ref().and_then(|o| o.as_ref().ok()).map(|o| o.status)
    }

    /// Sends `signal` to this process only (nothing once it has ended or been waited for).
    /// Whether it ended is looked at first, so a pid whose child was reaped since is not
    /// signalled (the window left is the few instructions between the look and the kill).
    pub fn signal(&mut self, signal: i32) {
        if !self.has_ended() && self.ended.is_some() {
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

/// How a process ended, in words: "exit 0", "exit 2", "killed by signal 9 (SIGKILL)".
pub fn ended(status: &ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exit {c}"),
        (None, Some(s)) => format!("killed by signal {s} ({})", signal_name(s)),
        (None, None) => "ended in an unknown way".into(),
    }
}

fn signal_name(s: i32) -> &'static str {
    match s {
        libc::SIGKILL => "SIGKILL",
        libc::SIGTERM => "SIGTERM",
        libc::SIGINT => "SIGINT",
        libc::SIGHUP => "SIGHUP",
        libc::SIGSEGV => "SIGSEGV",
        libc::SIGABRT => "SIGABRT",
        libc::SIGBUS => "SIGBUS",
        libc::SIGPIPE => "SIGPIPE",
        _ => "another signal",
    }
}
