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

/// A started process, ended (by its pid) if the test ends before it does: the launcher's.
pub struct Proc(cdpr_rig::launch::Process);

impl Proc {
    pub fn start(name: &str, args: &[&str]) -> Proc {
        let dir = binary(name).parent().expect("target/<profile>").to_path_buf();
        Proc(cdpr_rig::launch::Process::start(&dir, name, args, true).expect("binary starts"))
    }

    /// Whether the process has ended (without waiting).
    pub fn has_ended(&mut self) -> bool {
        self.0.has_ended()
    }

    /// Sends a signal to this process only.
    pub fn signal(&mut self, sig: i32) {
        self.0.signal(sig);
    }

    /// Waits up to `limit` for the process to end; ends it by its pid and fails the test if
    /// it does not.
    pub fn finish(self, limit: std::time::Duration) -> Output {
        self.0.finish(limit).unwrap_or_else(|e| panic!("{e}"))
    }
}

/// A rig run of the real binaries on `rig`, writing into `out`, through the one launcher.
pub fn rig_run(rig: &str, out: &std::path::Path) -> cdpr_rig::launch::RigRun {
    cdpr_rig::launch::RigRun::new(rig, out)
}

/// Runs `run` with the workspace's binaries.
pub fn launch(run: &cdpr_rig::launch::RigRun) -> cdpr_rig::launch::Outputs {
    let dir = binary("plant-proc").parent().expect("target/<profile>").to_path_buf();
    run.run(&dir).unwrap_or_else(|e| panic!("{e}"))
}

/// The run directory's `report.json`, read back through its own type.
pub fn report(dir: &std::path::Path) -> cdpr_rig::report::RunReport {
    cdpr_rig::report::RunReport::read(dir).unwrap_or_else(|e| panic!("{e}"))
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

/// A lockstep rig run of `seconds` on a rig of its own (named after `test`), recorded into
/// `dir/run.mcap`; the plant must succeed. Returns the recording's path.
pub fn recorded_lockstep_run(test: &str, seconds: u32, dir: &std::path::Path) -> PathBuf {
    let mcap = dir.join("run.mcap");
    let mut r = rig_run(&unique_rig(test), dir);
    r.plant_args = vec![
        "--mode".into(),
        "lockstep".into(),
        "--duration".into(),
        seconds.to_string(),
        "--record".into(),
        mcap.to_string_lossy().into_owned(),
    ];
    r.limit = std::time::Duration::from_secs(120);
    let o = launch(&r);
    assert!(o.plant.status.success(), "{}", stderr(&o.plant));
    mcap
}
