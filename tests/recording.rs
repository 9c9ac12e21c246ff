//! Recordings of rig runs (plant-proc --record) read back, and replayed through the
//! controller (tuner-proc replay), each test on its own rig name.

use cdpr_record::channels::PER_TICK;
use cdpr_tests::{Proc, recorded_lockstep_run, report, run, stderr, stdout, unique_rig};
use std::path::Path;
use std::time::Duration;

const LONG: Duration = Duration::from_secs(90);

/// Replays `mcap` with `extra` arguments; (exit code, stdout).
fn replay(mcap: &Path, extra: &[&str]) -> (Option<i32>, String) {
    let mut args = vec!["replay", mcap.to_str().expect("utf-8")];
    args.extend(extra);
    let o = run("tuner-proc", &args);
    (o.status.code(), format!("{}{}", stdout(&o), stderr(&o)))
}

/// Every tick is on every per-tick channel once, and nothing was dropped.
fn assert_every_tick(mcap: &Path, ticks: u64) -> cdpr_record::reader::Reading {
    let reading = cdpr_record::reader::read(mcap).unwrap_or_else(|e| panic!("{e}"));
    for topic in PER_TICK {
        assert_eq!(reading.counts.get(topic).copied(), Some(ticks), "{topic}");
    }
    let ticks_seen: Vec<u64> = reading.inputs.iter().map(|i| i.tick).collect();
    assert_eq!(ticks_seen, (0..ticks).collect::<Vec<_>>());
    assert!(reading.end.is_some(), "the recording was finished");
    assert_eq!(reading.dropped, 0);
    reading
}

#[test]
fn a_recorded_lockstep_run_replays_identically_and_other_gains_show_where_they_differ() {
    let dir = tempfile::tempdir().expect("temp dir");
    let mcap = recorded_lockstep_run("replay", 3, dir.path());
    let reading = assert_every_tick(&mcap, 3000);
    assert_eq!(reading.answers.len(), 3000, "every tick answered in lockstep");
    let rec = report(dir.path()).recording.expect("the report tells the recording");
    assert_eq!((rec.ticks, rec.dropped), (3000, 0));

    let (code, out) = replay(&mcap, &[]);
    assert_eq!(code, Some(0), "{out}");
    assert!(out.contains("3000 compared, 0 differing"), "{out}");

    // One gain changed: the replay differs, and says from which tick.
    let gains = dir.path().join("gains.toml");
    std::fs::write(&gains, "kp = [2.5, 0.8393, 3.5]\n").expect("write");
    let (code, out) = replay(&mcap, &["--gains", gains.to_str().expect("utf-8"), "--json"]);
    assert_eq!(code, Some(1), "{out}");
    let json: serde_json::Value =
        serde_json::from_str(out.lines().next().expect("a line")).unwrap_or_else(|e| panic!("{e}: {out}"));
    let first = json["first_difference"]["tick"]
        .as_u64()
        .expect("a first differing tick");
    assert!(first < 100, "kp acts on the first error: {out}");
    assert!(json["differing"].as_u64().expect("count") > 2000, "{out}");
}

/// Waits until the plant of `rig` has published the state of tick `tick` (read from the
/// test's own iceoryx2 node; the state publisher never waits for a slow reader).
fn wait_for_tick(rig: &str, tick: u64) {
    use cdpr_ipc::samples::StateSample;
    use cdpr_ipc::services::{self, Topic};
    let node = services::node("test-recording").expect("node");
    let states = services::subscriber::<StateSample>(&node, rig, Topic::State).expect("state subscriber");
    let start = std::time::Instant::now();
    loop {
        while let Ok(Some(sample)) = states.receive() {
            if sample.payload().tick >= tick {
                return;
            }
        }
        assert!(start.elapsed() < LONG, "the rig never reached tick {tick}");
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn a_recorded_realtime_run_with_a_gains_push_replays_identically() {
    let dir = tempfile::tempdir().expect("temp dir");
    let rig = unique_rig("replay-rt");
    let mcap = dir.path().join("run.mcap");
    let gains = dir.path().join("gains.toml");
    std::fs::write(&gains, "ko = [90.0, 95.0, 85.0]\n").expect("write");
    let out = dir.path().to_str().expect("utf-8");
    let d = Proc::start("disturbance-proc", &["--rig", &rig]);
    let c = Proc::start("controller-proc", &["--rig", &rig]);
    let p = Proc::start(
        "plant-proc",
        &[
            "--rig",
            &rig,
            "--duration",
            "3",
            "--out",
            out,
            "--record",
            mcap.to_str().expect("utf-8"),
        ],
    );
    // Pushed once the run is ticking (not after a fixed sleep: on a loaded machine the
    // controller could take the push before the first tick, and no switch is recorded).
    wait_for_tick(&rig, 300);
    let push = run("tuner-proc", &["push", gains.to_str().expect("utf-8"), "--rig", &rig]);
    assert!(push.status.success(), "push: {}", stderr(&push));
    let (p, _c, _d) = (p.finish(LONG), c.finish(LONG), d.finish(LONG));
    assert!(p.status.success(), "{}", stderr(&p));
    let reading = assert_every_tick(&mcap, 3000);
    let versions: Vec<u64> = reading.gains.iter().map(|g| g.version).collect();
    assert_eq!(
        versions.len(),
        1,
        "the push is recorded once: {versions:?}; push: {}; plant: {}",
        stdout(&push),
        stderr(&p)
    );
    let (code, text) = replay(&mcap, &["--json"]);
    assert_eq!(code, Some(0), "{text}");
    let json: serde_json::Value = serde_json::from_str(text.lines().next().expect("a line")).expect("json");
    assert_eq!(json["differing"], 0, "{text}");
    assert_eq!(json["gains_switches"], 1, "{text}");
    // Ticks whose answer never reached the plant cannot be compared; the rest are all of them.
    let compared = json["compared"].as_u64().expect("compared");
    assert!(compared >= 2900, "{text}");
}

#[test]
fn recording_options_are_checked_before_the_run() {
    let dir = tempfile::tempdir().expect("temp dir");
    let existing = dir.path().join("taken.mcap");
    std::fs::write(&existing, "x").expect("write");
    let rig = unique_rig("record-bad");
    let o = run(
        "plant-proc",
        &[
            "--rig",
            &rig,
            "--record",
            existing.to_str().expect("utf-8"),
            "--out",
            dir.path().to_str().expect("utf-8"),
        ],
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("cannot create the recording"), "{}", stderr(&o));
    assert_eq!(
        std::fs::read(&existing).expect("read"),
        b"x",
        "an existing file is never overwritten"
    );
    let o = run("plant-proc", &["--rig", &rig, "--record-every", "0"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--record-every"), "{}", stderr(&o));
}
