//! One started process: its output kept, discarded or written to log files as it comes, how
//! it ended and the CPU time it used.

use super::LaunchError;
use std::io::{BufRead, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::time::Duration;

/// The waiting thread's answer: the child's exit and output, and the CPU time it used
/// (user and system, all its threads, seconds; None where it could not be read).
type Ended = (std::io::Result<Output>, Option<f64>);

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
    /// The waiting thread's answer (`None` once received).
    ended: Option<std::sync::mpsc::Receiver<Ended>>,
    /// Its exit and output, where `has_ended` received them before `finish`.
    output: Option<std::io::Result<Output>>,
    /// Its CPU time, seconds, once it ended.
    cpu_s: Option<f64>,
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
            let ended = reap(child);
            if let Some(t) = tee {
                let _ = t.join();
            }
            let _ = tx.send(ended);
        });
        Ok(Process {
            name: name.to_string(),
            pid,
            ended: Some(rx),
            output: None,
            cpu_s: None,
        })
    }

    pub fn pid(&self) -> i32 {
        self.pid
    }

    /// Whether the process has ended (its output is kept for `finish`); does not wait.
    pub fn has_ended(&mut self) -> bool {
        if let Some(ended) = &self.ended
            && let Ok((out, cpu_s)) = ended.try_recv()
        {
            (self.output, self.cpu_s, self.ended) = (Some(out), cpu_s, None);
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
    pub fn finish(self, limit: Duration) -> Result<Output, LaunchError> {
        self.finish_timed(limit).0
    }

    /// As [`Process::finish`], with the CPU time the process used (user and system, all its
    /// threads, seconds), where it could be read.
    pub fn finish_timed(mut self, limit: Duration) -> (Result<Output, LaunchError>, Option<f64>) {
        let name = self.name.clone();
        let wait = |source| LaunchError::Wait {
            name: name.clone(),
            source,
        };
        if let Some(out) = self.output.take() {
            return (out.map_err(wait), self.cpu_s);
        }
        let Some(ended) = self.ended.take() else {
            let e = LaunchError::Wait {
                name: self.name.clone(),
                source: std::io::Error::other("already finished"),
            };
            return (Err(e), None);
        };
        match ended.recv_timeout(limit) {
            Ok((out, cpu_s)) => (out.map_err(wait), cpu_s),
            Err(_) => {
                // SAFETY: as in `signal`: our child, not reaped before its thread answers.
                unsafe { libc::kill(self.pid, libc::SIGKILL) };
                let (out, cpu_s) = match ended.recv() {
                    Ok(ended) => ended,
                    Err(e) => return (Err(wait(std::io::Error::other(e))), None),
                };
                let hung = out.map_err(wait).and_then(|out| {
                    Err(LaunchError::Hung {
                        name: name.clone(),
                        limit,
                        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
                    })
                });
                (hung, cpu_s)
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

/// Reads the child's pipes to their end and reaps it with `wait4`, which also gives the CPU
/// time it and all its threads used.
fn reap(mut child: Child) -> Ended {
    fn drain(pipe: Option<impl Read + Send + 'static>) -> Option<std::thread::JoinHandle<Vec<u8>>> {
        pipe.map(|mut p| {
            std::thread::spawn(move || {
                let mut bytes = Vec::new();
                let _ = p.read_to_end(&mut bytes);
                bytes
            })
        })
    }
    let (stdout, stderr) = (drain(child.stdout.take()), drain(child.stderr.take()));
    let pid = child.id() as i32;
    let mut status = 0;
    // SAFETY: an all-zero rusage is a valid value of the plain C struct.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let reaped = loop {
        // SAFETY: wait4 on the pid of our own child, which nothing else reaps (std's `Child`
        // is only dropped after this, and dropping it neither waits nor kills).
        if unsafe { libc::wait4(pid, &mut status, 0, &mut usage) } == pid {
            break Ok(());
        }
        let e = std::io::Error::last_os_error();
        if e.kind() != std::io::ErrorKind::Interrupted {
            break Err(e);
        }
    };
    drop(child);
    let join =
        |t: Option<std::thread::JoinHandle<Vec<u8>>>| t.map(|t| t.join().unwrap_or_default()).unwrap_or_default();
    let (stdout, stderr) = (join(stdout), join(stderr));
    let seconds = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    match reaped {
        Ok(()) => {
            use std::os::unix::process::ExitStatusExt;
            let output = Output {
                status: ExitStatus::from_raw(status),
                stdout,
                stderr,
            };
            (Ok(output), Some(seconds(usage.ru_utime) + seconds(usage.ru_stime)))
        }
        Err(e) => (Err(e), None),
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
