//! The launcher (rig-proc run, behind scripts/rig.sh): a run whose process is killed still
//! leaves a report.json that says what was cut.

use cdpr_tests::{Proc, stderr, stdout, unique_rig};
use std::time::{Duration, Instant};

const LONG: Duration = Duration::from_secs(120);

/// The pid the launcher wrote for `name` into the run directory's pids.txt (waits for it).
fn pid_of(dir: &std::path::Path, name: &str) -> i32 {
    let t0 = Instant::now();
    loop {
        if let Ok(text) = std::fs::read_to_string(dir.join("pids.txt"))
            && let Some(pid) = text
                .lines()
                .find_map(|l| l.strip_prefix(&format!("{name} ")))
                .and_then(|p| p.trim().parse().ok())
        {
            return pid;
        }
        assert!(t0.elapsed() < LONG, "no pid of {name} in pids.txt");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn report_json_says_what_was_cut_when_any_process_of_a_run_is_killed() {
    for victim in ["plant-proc", "controller-proc", "disturbance-proc"] {
        let dir = tempfile::tempdir().expect("temp dir");
        let out = dir.path().to_str().expect("utf-8");
        let rig = unique_rig("launch-kill");
        let launcher = Proc::start(
            "rig-proc",
            &["run", "--rig", &rig, "--duration", "30", "--no-record", "--out", out],
        );
        let pid = pid_of(dir.path(), victim);
        // Into the run: the plant waits for its peers, then ticks.
        std::thread::sleep(Duration::from_millis(1500));
        // SAFETY: kill(2) on a pid the launcher (our child) started and named; it is its child
        // and stays unreaped until the launcher waits for it.
        assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0, "{victim} {pid} runs");
        let o = launcher.finish(LONG);
        assert_eq!(o.status.code(), Some(1), "{victim}: {}{}", stdout(&o), stderr(&o));
        let text = std::fs::read_to_string(dir.path().join("report.json"))
            .unwrap_or_else(|e| panic!("{victim}: no report.json: {e}; {}", stderr(&o)));
        let report: serde_json::Value = serde_json::from_str(&text).expect("json");
        let launch = &report["launch"];
        assert_eq!(launch["complete"], false, "{victim}: {launch}");
        let cut = launch["cut"].as_array().expect("cut").iter().filter_map(|c| c.as_str());
        let said = format!("{victim} (pid {pid}) killed by signal 9 (SIGKILL)");
        assert!(cut.clone().any(|c| c == said), "{victim}: {launch}");
        if victim == "plant-proc" {
            // Nothing of the plant's: the launcher wrote the report, and says so.
            assert_eq!(report["complete"], false, "{report}");
            assert!(report["ticks"].is_null(), "{report}");
        } else {
            // The plant was stopped, wrote its report, and the launcher added how all ended.
            assert_eq!(report["stopped_early"], true, "{victim}: {report}");
            assert!(report["ticks"].as_u64().is_some_and(|t| t > 0), "{victim}: {report}");
            let actions = launch["actions"].to_string();
            assert!(actions.contains(&format!("{victim} killed by signal 9")), "{actions}");
        }
        assert!(
            stderr(&o).contains(&format!("{victim} killed by signal 9 (SIGKILL)")),
            "the launcher says it too: {}",
            stderr(&o)
        );
    }
}

/// SIGINT (Ctrl-C) and SIGTERM (what service managers and `timeout` send) to the launcher.
#[test]
fn ctrl_c_or_sigterm_to_the_launcher_stops_all_three_and_the_report_says_so() {
    for signal in [libc::SIGINT, libc::SIGTERM] {
        let dir = tempfile::tempdir().expect("temp dir");
        let out = dir.path().to_str().expect("utf-8");
        let rig = unique_rig("launch-int");
        let mut launcher = Proc::start(
            "rig-proc",
            &["run", "--rig", &rig, "--duration", "30", "--no-record", "--out", out],
        );
        let plant = pid_of(dir.path(), "plant-proc");
        std::thread::sleep(Duration::from_millis(1500));
        launcher.signal(signal);
        let o = launcher.finish(LONG);
        assert_eq!(
            o.status.code(),
            Some(0),
            "signal {signal}: {}{}",
            stdout(&o),
            stderr(&o)
        );
        let text = std::fs::read_to_string(dir.path().join("report.json")).expect("report.json");
        let report: serde_json::Value = serde_json::from_str(&text).expect("json");
        assert_eq!(report["stopped_early"], true, "{report}");
        let launch = &report["launch"];
        assert!(
            launch["actions"].to_string().contains("stopped (Ctrl-C or SIGTERM)"),
            "{launch}"
        );
        let ends = launch["processes"].as_array().expect("processes");
        assert_eq!(ends.len(), 3, "{launch}");
        assert!(ends.iter().all(|p| p["ended"] == "exit 0"), "{launch}");
        assert!(ends.iter().any(|p| p["pid"] == plant), "{launch}");
        // SAFETY: kill(2) with signal 0 only asks whether the pid still exists.
        assert_ne!(unsafe { libc::kill(plant, 0) }, 0, "plant-proc {plant} still runs");
    }
}

/// A run that ends well: report.json says how much CPU time each process used, and has no
/// `launch` (nothing was cut).
#[test]
fn a_complete_run_reports_each_process_s_cpu_time() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().to_str().expect("utf-8");
    let rig = unique_rig("launch-cpu");
    let began = Instant::now();
    let o = cdpr_tests::run(
        "rig-proc",
        &["run", "--rig", &rig, "--duration", "2", "--no-record", "--out", out],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(dir.path().join("report.json")).expect("report.json");
    let report: serde_json::Value = serde_json::from_str(&text).expect("json");
    assert!(report.get("launch").is_none(), "nothing cut: {report}");
    assert_eq!(report["ticks"], 2000, "{report}");
    let cpu = report["cpu_s"].as_object().expect("cpu_s");
    let names: Vec<&str> = cpu.keys().map(String::as_str).collect();
    assert_eq!(names, ["controller-proc", "disturbance-proc", "plant-proc"], "{report}");
    // The plant busy-waits the last rig.spin-us (200 us) before each of its 2,000 ticks: 0.4 s
    // of CPU when it has the CPU all along, and some of it however busy the machine is; never
    // more than the machine's two CPUs over the run.
    let plant = cpu["plant-proc"].as_f64().expect("a number");
    let wall = began.elapsed().as_secs_f64();
    assert!(plant > 0.05 && plant < 2.0 * wall, "{plant} s of CPU in {wall} s");
    assert!(cpu.values().all(|v| v.as_f64().is_some_and(|s| s >= 0.0)), "{report}");
}

#[test]
fn the_launcher_refuses_an_unknown_fault_scenario_by_name() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().to_str().expect("utf-8");
    let o = cdpr_tests::run("rig-proc", &["faults", "--out", out, "drop-5pct", "unplug-everything"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("unknown scenario 'unplug-everything'"),
        "{}",
        stderr(&o)
    );
    assert!(!dir.path().join("drop-5pct").exists(), "nothing ran");
}

/// What a run's directory holds after its end: the plant's own report (ticks counted) and a
/// recording that Foxglove's mcap crate opens (magic at both ends, summary readable) and whose
/// messages it reads to the end.
fn report_and_recording(dir: &std::path::Path, what: &str) -> (serde_json::Value, usize) {
    let text =
        std::fs::read_to_string(dir.join("report.json")).unwrap_or_else(|e| panic!("{what}: no report.json: {e}"));
    let report: serde_json::Value = serde_json::from_str(&text).expect("json");
    let bytes = std::fs::read(dir.join("run.mcap")).unwrap_or_else(|e| panic!("{what}: no run.mcap: {e}"));
    mcap::read::Summary::read(&bytes).unwrap_or_else(|e| panic!("{what}: mcap's summary reader: {e}"));
    let messages = mcap::MessageStream::new(&bytes)
        .unwrap_or_else(|e| panic!("{what}: mcap's reader: {e}"))
        .map(|m| m.map(|_| ()))
        .collect::<Result<Vec<()>, _>>()
        .unwrap_or_else(|e| panic!("{what}: mcap's reader, to the end: {e}"));
    (report, messages.len())
}

/// SIGTERM (service managers, `timeout`) and SIGHUP (a closed terminal) end any process of a
/// running rig as Ctrl-C does: the rig stops, the plant writes its report and closes the
/// recording, which a standard MCAP reader opens whole.
#[test]
fn sigterm_or_sighup_to_any_process_leaves_a_report_and_a_readable_recording() {
    let cases = [
        ("plant-proc", libc::SIGTERM),
        ("controller-proc", libc::SIGTERM),
        ("disturbance-proc", libc::SIGTERM),
        ("plant-proc", libc::SIGHUP),
        ("controller-proc", libc::SIGHUP),
    ];
    for (victim, signal) in cases {
        let what = format!("{victim} signal {signal}");
        let dir = tempfile::tempdir().expect("temp dir");
        let out = dir.path().to_str().expect("utf-8");
        let rig = unique_rig("launch-term");
        let launcher = Proc::start("rig-proc", &["run", "--rig", &rig, "--duration", "30", "--out", out]);
        let pid = pid_of(dir.path(), victim);
        std::thread::sleep(Duration::from_millis(1500));
        // SAFETY: kill(2) on a pid the launcher (our child) started and named; it is its child
        // and stays unreaped until the launcher waits for it.
        assert_eq!(unsafe { libc::kill(pid, signal) }, 0, "{what}: {pid} runs");
        let o = launcher.finish(LONG);
        let (report, messages) = report_and_recording(dir.path(), &what);
        assert_eq!(report["stopped_early"], true, "{what}: {report}");
        assert!(report["ticks"].as_u64().is_some_and(|t| t > 0), "{what}: {report}");
        assert!(messages > 0, "{what}: an empty recording");
        let reading = cdpr_record::reader::read(&dir.path().join("run.mcap")).expect("our reader");
        assert!(
            reading.end.is_some(),
            "{what}: the plant closed the recording; {}",
            stderr(&o)
        );
        if victim == "plant-proc" {
            assert!(
                reading.inputs.len() as u64 == report["ticks"].as_u64().unwrap_or(0),
                "{what}: every tick recorded ({} of {}): {}",
                reading.inputs.len(),
                report["ticks"],
                stderr(&o)
            );
        }
    }
}

/// A plant-proc killed outright (SIGKILL) cannot close its recording: the launcher closes it
/// after its last complete record, says so in the report, and a standard reader opens it.
#[test]
fn a_recording_cut_by_sigkill_is_closed_by_the_launcher_and_opens_in_a_standard_reader() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().to_str().expect("utf-8");
    let rig = unique_rig("launch-cut");
    let launcher = Proc::start("rig-proc", &["run", "--rig", &rig, "--duration", "30", "--out", out]);
    let pid = pid_of(dir.path(), "plant-proc");
    // Long enough for some thousand messages.
    std::thread::sleep(Duration::from_millis(6000));
    // SAFETY: as above.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0, "plant-proc {pid} runs");
    let o = launcher.finish(LONG);
    let (report, messages) = report_and_recording(dir.path(), "plant-proc SIGKILL");
    let actions = report["launch"]["actions"].to_string();
    assert!(
        actions.contains("run.mcap left open by plant-proc: closed after its last complete record"),
        "{actions}; {}",
        stderr(&o)
    );
    assert!(messages > 1000, "{messages} messages kept of about 6 s of ticks");
    let reading = cdpr_record::reader::read(&dir.path().join("run.mcap")).expect("our reader");
    assert!(reading.end.is_none(), "the plant never wrote its closing record");
    let ticks: Vec<u64> = reading.inputs.iter().map(|i| i.tick).collect();
    assert!(
        ticks.windows(2).all(|w| w[1] == w[0] + 1),
        "the kept ticks are a prefix, in order"
    );
}

/// The chaos soak of a fixed seed for two minutes: the supervisor kills, stops and restarts the
/// controller and disturbance-proc as its plan says, disturbance-proc injects the plan's faults,
/// and the verdict holds (every tick accounted for, no NaN or negative tension applied, every
/// brake released and the error back under 5 mm within rejoin-s + 1 s, the recording whole).
#[test]
fn a_two_minute_chaos_soak_of_a_fixed_seed_passes_its_verdict() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().to_str().expect("utf-8");
    let rig = unique_rig("chaos");
    let args = [
        "soak",
        "--chaos",
        "--seed",
        "7",
        "--duration",
        "120",
        "--placement",
        "none",
        "--rig",
        &rig,
        "--out",
        out,
    ];
    let o = Proc::start("rig-proc", &args).finish(Duration::from_secs(600));
    let verdict = std::fs::read_to_string(dir.path().join("chaos.txt")).unwrap_or_default();
    assert!(
        o.status.success() && verdict.starts_with("chaos soak, seed 7, 120 s: passed"),
        "{verdict}\n{}",
        stderr(&o)
    );
    let plan = std::fs::read_to_string(dir.path().join("chaos-plan.txt")).expect("the plan is kept");
    let events = plan.lines().filter(|l| l.contains("event at")).count();
    assert!(events >= 3, "{plan}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("report.json")).expect("report")).expect("json");
    let actions = report["launch"]["actions"].to_string();
    assert!(actions.matches("chaos: ").count() >= events, "{actions}");
}
