//! The boundary from Python (python/, on PyPI's iceoryx2 0.10) and the recording read by
//! libraries nobody here wrote (PyPI's mcap, a websockets client speaking Foxglove's
//! protocol, and Foxglove's own npm client), in the venv that scripts/python-env.sh makes and
//! the npm packages that scripts/node-env.sh installs (the test command does both first).

use cdpr_tests::{Proc, launch, recorded_lockstep_run, report, rig_run, stderr, stdout, unique_rig};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;
use std::time::Duration;

const LONG: Duration = Duration::from_secs(120);

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("repo")
        .to_path_buf()
}

/// The program an environment script of scripts/ sets up and prints (quick when it is there).
fn set_up(script: &str) -> PathBuf {
    let o = Command::new(repo().join(script))
        .output()
        .unwrap_or_else(|e| panic!("{script} starts: {e}"));
    assert!(o.status.success(), "{script}: {}", stderr(&o));
    PathBuf::from(stdout(&o).trim())
}

/// The venv's python (made once per test binary).
fn python() -> &'static Path {
    static PY: OnceLock<PathBuf> = OnceLock::new();
    PY.get_or_init(|| set_up("scripts/python-env.sh"))
}

/// Runs a python script of the repository with `args` and waits for it.
fn py(script: &str, args: &[&str]) -> Output {
    Command::new(python())
        .arg(repo().join(script))
        .args(args)
        .env("IOX2_LOG_LEVEL", "Error")
        .output()
        .expect("python starts")
}

/// A python script of the repository started in the background, ended by its pid if the test
/// ends first.
struct PyProc(std::process::Child);

impl PyProc {
    fn start(script: &str, args: &[&str]) -> PyProc {
        let child = Command::new(python())
            .arg(repo().join(script))
            .args(args)
            .env("IOX2_LOG_LEVEL", "Error")
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("python starts");
        PyProc(child)
    }

    fn finish(mut self, limit: Duration) -> Output {
        let start = std::time::Instant::now();
        while self.0.try_wait().expect("wait").is_none() {
            if start.elapsed() > limit {
                let _ = self.0.kill();
                panic!("python did not end within {limit:?}");
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let child = std::mem::replace(&mut self.0, Command::new("true").spawn().expect("true"));
        child.wait_with_output().expect("output")
    }
}

impl Drop for PyProc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn the_python_layouts_are_the_tables_of_docs_ipc_md() {
    let o = Command::new(python())
        .args(["-m", "unittest", "discover", "-s"])
        .arg(repo().join("python/tests"))
        .arg("-t")
        .arg(repo().join("python"))
        .output()
        .expect("python starts");
    assert!(o.status.success(), "{}{}", stdout(&o), stderr(&o));
    assert!(stderr(&o).contains("OK"), "{}", stderr(&o));
}

#[test]
fn the_python_plant_side_drives_the_unchanged_controller_for_3000_lockstep_ticks() {
    let rig = unique_rig("py-plant");
    let c = Proc::start("controller-proc", &["--rig", &rig]);
    let p = py("python/examples/plant_side.py", &["--rig", &rig, "--ticks", "3000"]);
    let c = c.finish(LONG);
    assert!(p.status.success(), "{}{}", stdout(&p), stderr(&p));
    // Every answer checked by the script: tick echo, status, finite tensions within 1-150 N.
    assert!(
        stdout(&p).contains("3000/3000 ticks answered, 0 failed checks"),
        "{}",
        stdout(&p)
    );
    assert!(c.status.success(), "{}", stderr(&c));
    assert!(
        stderr(&c).contains("3000 commands, 0 without a command"),
        "{}",
        stderr(&c)
    );
}

#[test]
fn a_python_observer_watches_a_running_rig_and_cannot_disturb_it() {
    let dir = tempfile::tempdir().expect("temp dir");
    let rig = unique_rig("py-observer");
    let observer = PyProc::start(
        "python/examples/observer.py",
        &["--rig", &rig, "--count", "1000", "--every", "0", "--timeout-s", "60"],
    );
    let mut r = rig_run(&rig, dir.path());
    r.plant_args = ["--duration", "3"].map(String::from).to_vec();
    r.limit = LONG;
    let o = launch(&r);
    assert!(o.plant.status.success(), "{}", stderr(&o.plant));
    let seen = observer.finish(LONG);
    assert!(seen.status.success(), "{}{}", stdout(&seen), stderr(&seen));
    let rep = report(dir.path());
    assert_eq!(rep.lost_samples, 0);
    assert_eq!(rep.rejected_tensions, 0, "the observer sent nothing");
}

#[test]
fn an_independent_reader_finds_all_20000_ticks_of_a_20_s_recording() {
    let dir = tempfile::tempdir().expect("temp dir");
    let mcap = recorded_lockstep_run("py-mcap", 20, dir.path());
    let check = py(
        "python/tools/check_mcap.py",
        &[mcap.to_str().expect("utf-8"), "--ticks", "20000"],
    );
    assert!(check.status.success(), "{}{}", stdout(&check), stderr(&check));
    let counts: serde_json::Value = serde_json::from_str(stdout(&check).trim()).expect("json summary");
    for topic in cdpr_record::channels::PER_TICK {
        assert_eq!(counts[topic], 20000, "{topic}: {counts}");
    }
}

/// A free port a moment ago (the live server binds it at once).
fn free_port() -> String {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port()
        .to_string()
}

/// Node, with the npm packages of tests/node installed (once per test binary).
fn node() -> &'static Path {
    static NODE: OnceLock<PathBuf> = OnceLock::new();
    NODE.get_or_init(|| set_up("scripts/node-env.sh"))
}

/// A 6 s rig run served live on a port of its own while `client` (given the port) connects:
/// the client must take 500 messages of /state and of /tension, and say how many it had.
fn live_view_received_by(test: &str, client: impl FnOnce(&str) -> Output) {
    let dir = tempfile::tempdir().expect("temp dir");
    let port = free_port();
    let mut r = rig_run(&unique_rig(test), dir.path());
    r.plant_args = ["--duration", "6", "--live", &port].map(String::from).to_vec();
    r.limit = LONG;
    let rig = std::thread::spawn(move || launch(&r));
    let client = client(&port);
    let o = rig.join().expect("the rig's thread");
    assert!(o.plant.status.success(), "{}", stderr(&o.plant));
    assert!(client.status.success(), "{}{}", stdout(&client), stderr(&client));
    // "/state N (ticks a..b), /tension M (...)": each at least 500 (one topic gets more while
    // the client waits for the other's last).
    let summary = stdout(&client);
    for topic in ["/state", "/tension"] {
        let n: u64 = summary
            .split(&format!("{topic} "))
            .nth(1)
            .and_then(|rest| rest.split(' ').next())
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("no count for {topic} in {summary}"));
        assert!(n >= 500, "{topic}: {n} messages: {summary}");
    }
}

const CLIENT_ARGS: [&str; 7] = [
    "--topics",
    "/state",
    "/tension",
    "--messages",
    "500",
    "--timeout-s",
    "30",
];

#[test]
fn a_foxglove_protocol_client_receives_the_live_view_during_a_run() {
    live_view_received_by("py-live", |port| {
        let mut args = vec!["--port", port];
        args.extend(CLIENT_ARGS);
        py("python/tools/foxglove_client.py", &args)
    });
}

/// Foxglove's own npm client offers only the protocol's original name, foxglove.websocket.v1,
/// which the SDK's server alone refuses with HTTP 400 (`cdpr_record::live`).
#[test]
fn foxgloves_npm_client_offering_the_original_subprotocol_receives_the_live_view() {
    live_view_received_by("npm-live", |port| {
        let o = Command::new(node())
            .arg(repo().join("tests/node/foxglove-client.mjs"))
            .args(["--port", port])
            .args(CLIENT_ARGS)
            .output()
            .expect("node starts");
        assert!(
            stdout(&o).contains("(foxglove.websocket.v1)"),
            "the original name negotiated: {}{}",
            stdout(&o),
            stderr(&o)
        );
        o
    });
}
