//! Helpers shared by the cross-process tests: finding the real binaries and running them.

use std::path::PathBuf;
use std::process::{Command, Output};

/// The path of a workspace binary built beside this test executable (`target/<profile>/`).
///
/// Cargo does not build other packages' binaries for a test crate, so the test command
/// (`scripts/test.sh`) builds them first.
pub fn binary(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test> -> target/<profile>/<name>
    let dir = exe.parent().and_then(|d| d.parent()).expect("target/<profile>");
    let path = dir.join(name);
    assert!(
        path.exists(),
        "{} is missing: run `cargo build --workspace --bins` (scripts/test.sh does)",
        path.display()
    );
    path
}

/// Runs a workspace binary with arguments and waits for it.
pub fn run(name: &str, args: &[&str]) -> Output {
    Command::new(binary(name)).args(args).output().expect("binary starts")
}

/// Standard output as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A rig instance name no other test (or run) uses.
pub fn unique_rig(test: &str) -> String {
    use std::sync::atomic::{AtomicU32, Ordering};
    static N: AtomicU32 = AtomicU32::new(0);
    format!("t-{test}-{}-{}", std::process::id(), N.fetch_add(1, Ordering::Relaxed))
}

/// A started process, killed (by its pid) if the test ends before it does.
pub struct Proc {
    pub name: String,
    child: Option<std::process::Child>,
}

impl Proc {
    pub fn start(name: &str, args: &[&str]) -> Proc {
        let child = Command::new(binary(name))
            .args(args)
            .env("IOX2_LOG_LEVEL", "Error")
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("binary starts");
        Proc {
            name: name.to_string(),
            child: Some(child),
        }
    }

    pub fn pid(&self) -> i32 {
        self.child.as_ref().map_or(0, |c| c.id() as i32)
    }

    /// Sends a signal to this process only.
    pub fn signal(&self, sig: i32) {
        // SAFETY: kill(2) on the pid of a child we started and have not yet reaped.
        unsafe { libc::kill(self.pid(), sig) };
    }

    /// Waits up to `limit` for the process to end; kills it if it does not.
    pub fn finish(mut self, limit: std::time::Duration) -> Output {
        let mut child = self.child.take().expect("not finished yet");
        let start = std::time::Instant::now();
        while start.elapsed() < limit {
            if let Ok(Some(_)) = child.try_wait() {
                return child.wait_with_output().expect("output");
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        let _ = child.kill();
        let out = child.wait_with_output().expect("output");
        panic!(
            "{} did not end within {limit:?}; stderr: {}",
            self.name,
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// The rows of a run directory's `trace.csv` (plant-proc `--trace`), as numbers.
pub fn read_trace(dir: &std::path::Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(dir.join("trace.csv"))
        .expect("trace.csv")
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
        .collect()
}
