//! tuner-proc as a user runs it: the paper's reproduction, evaluation and bad input.

use cdpr_tests::{run, stderr, stdout};
use serde_json::Value;

fn json(args: &[&str]) -> Value {
    let o = run("tuner-proc", args);
    assert!(o.status.success(), "tuner-proc {args:?} failed: {}", stderr(&o));
    serde_json::from_str(&stdout(&o)).expect("valid JSON")
}

fn case<'a>(v: &'a Value, name: &str) -> &'a Value {
    v["cases"]
        .as_array()
        .expect("cases")
        .iter()
        .find(|c| c["name"] == name)
        .expect(name)
}

fn f(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} is not a number in {v}"))
}

#[test]
fn reproduce_matches_the_paper_mae_and_its_robustness_claims() {
    let v = json(&["reproduce", "--json"]);
    let paper_mae = [
        ("fuzzy_pid", 0.0028),
        ("fuzzy_pid_disturbed", 0.0043),
        ("robust_fuzzy_pid", 0.0025),
        ("robust_fuzzy_pid_disturbed", 0.0026),
    ];
    for (name, mae) in paper_mae {
        let ours = f(case(&v, name), "mae_m");
        assert!((ours - mae).abs() <= 0.15 * mae, "{name}: MAE {ours} vs paper {mae}");
    }
    let rmse = |n| f(case(&v, n), "rmse_m");
    assert!(
        rmse("fuzzy_pid_disturbed") >= 3.0 * rmse("fuzzy_pid"),
        "the disturbance must degrade the fuzzy PID"
    );
    assert!(
        rmse("robust_fuzzy_pid_disturbed") < 1.5 * rmse("robust_fuzzy_pid"),
        "the robust controller must barely notice it"
    );
    assert!(rmse("robust_fuzzy_pid_disturbed") < rmse("fuzzy_pid_disturbed"));
}

#[test]
fn evaluate_runs_the_realistic_defaults_and_the_papers_setup_is_reproduces_robust_disturbed_case() {
    let dir = tempfile::tempdir().expect("temp dir");
    let paper = dir.path().join("paper.toml");
    let printed = run("tuner-proc", &["print-config", "--paper"]);
    assert!(printed.status.success(), "{}", stderr(&printed));
    std::fs::write(&paper, stdout(&printed)).expect("write");
    let on_paper = json(&["evaluate", "--json", "--config", paper.to_str().expect("utf-8")]);
    let r = json(&["reproduce", "--json"]);
    assert_eq!(f(&on_paper, "itae"), f(case(&r, "robust_fuzzy_pid_disturbed"), "itae"));
    // Without a configuration: the realistic plant, on which no cable is ever asked to push.
    let defaults = json(&["evaluate", "--json"]);
    assert_eq!(defaults["tension"]["negative_applied"], 0, "{}", defaults["tension"]);
    assert_eq!(defaults["tension"]["slack_steps"], 0, "{}", defaults["tension"]);
    assert_eq!(defaults["negative_tension_steps"], 0);
    assert_ne!(
        f(&defaults, "itae"),
        f(&on_paper, "itae"),
        "the defaults are not the paper's plant"
    );
    assert!(
        f(&defaults, "mae_m") < 0.02,
        "the paper's gains track on it: {defaults}"
    );
    assert_eq!(defaults["per_axis"]["mae_m"].as_array().map(Vec::len), Some(3));
}

#[test]
fn a_bad_config_field_is_named_with_exit_code_2() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, "[gains]\nko = [80.0, -1.0, 79.0]\n").expect("write");
    let o = run("tuner-proc", &["evaluate", "--config", path.to_str().expect("utf-8")]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(err.contains("gains.ko[1]") && err.contains("-1"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

/// The workspace check before a run: `evaluate`, `tune`, `reproduce` and the rig's processes
/// refuse a start or a path the cables cannot hold, with exit code 2, naming the first point.
#[test]
fn a_path_outside_the_workspace_is_refused_with_exit_code_2_by_every_tool() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("far.toml");
    std::fs::write(&path, "[trajectory]\nradius-m = 2.0\n").expect("write");
    let cfg = path.to_str().expect("utf-8");
    for (bin, args) in [
        ("tuner-proc", vec!["evaluate", "--config", cfg]),
        (
            "tuner-proc",
            vec!["tune", "--config", cfg, "--agents", "2", "--iterations", "1"],
        ),
        ("tuner-proc", vec!["reproduce", "--config", cfg]),
        (
            "plant-proc",
            vec!["--config", cfg, "--rig", "t-workspace-never-started"],
        ),
        (
            "controller-proc",
            vec!["--config", cfg, "--rig", "t-workspace-never-started"],
        ),
    ] {
        let o = run(bin, &args);
        assert_eq!(o.status.code(), Some(2), "{bin} {args:?}: {}", stderr(&o));
        let err = stderr(&o);
        assert!(
            // 1.53 s past the edge of the paper's circle, behind by half the 2 s ease-in.
            err.contains("the path at t = 5.53 s") && err.contains("outside the workspace"),
            "{bin}: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn a_gains_file_changes_the_result() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("gains.toml");
    std::fs::write(&path, "ks = [0.0, 0.0, 0.0]\nc = [0.001, 0.001, 0.001]\n").expect("write");
    let with = json(&["evaluate", "--json", "--gains", path.to_str().expect("utf-8")]);
    let without = json(&["evaluate", "--json"]);
    assert!(
        f(&with, "rmse_m") > f(&without, "rmse_m"),
        "switching off the sliding term must hurt under disturbance"
    );
}

#[test]
fn evaluate_writes_the_time_series_and_the_figures() {
    let dir = tempfile::tempdir().expect("temp dir");
    let csv = dir.path().join("run.csv");
    let plots = dir.path().join("plots");
    let o = run(
        "tuner-proc",
        &[
            "evaluate",
            "--csv",
            csv.to_str().expect("utf-8"),
            "--plot",
            plots.to_str().expect("utf-8"),
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&csv).expect("csv written");
    assert_eq!(text.lines().count(), 20_001, "header and one line per step");
    for png in ["path.png", "errors.png", "tensions.png"] {
        let bytes = std::fs::read(plots.join(png)).expect(png);
        assert!(bytes.starts_with(b"\x89PNG"), "{png} is not a PNG");
    }
}

#[test]
fn the_printed_default_config_is_accepted_as_a_config() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("default.toml");
    let o = run("tuner-proc", &["print-config"]);
    std::fs::write(&path, &o.stdout).expect("write");
    let from_file = json(&["evaluate", "--json", "--config", path.to_str().expect("utf-8")]);
    let default = json(&["evaluate", "--json"]);
    assert_eq!(from_file["itae"], default["itae"]);
}

fn tune(dir: &std::path::Path, name: &str, extra: &[&str]) -> (Value, String) {
    let out = dir.join(name);
    let out_s = out.to_str().expect("utf-8");
    let mut args = vec!["tune", "--json", "--agents", "8", "--iterations", "4", "--out", out_s];
    args.extend_from_slice(extra);
    let v = json(&args);
    (v, std::fs::read_to_string(&out).expect("gains file written"))
}

#[test]
fn tuning_repeats_exactly_for_a_seed_whatever_the_thread_count() {
    let dir = tempfile::tempdir().expect("temp dir");
    let (a, file_a) = tune(dir.path(), "a.toml", &["--seed", "5", "--threads", "1"]);
    let (_, file_b) = tune(dir.path(), "b.toml", &["--seed", "5", "--threads", "2"]);
    let (_, file_c) = tune(dir.path(), "c.toml", &["--seed", "6", "--threads", "2"]);
    assert_eq!(file_a, file_b, "one seed, one result");
    assert_ne!(file_a, file_c, "another seed, another search");
    // Runs cut short give what running them all to the end gives.
    let (full, file_d) = tune(dir.path(), "d.toml", &["--seed", "5", "--threads", "2", "--full-runs"]);
    assert_eq!(file_a, file_d, "cutting runs short changes nothing");
    assert!(a["phase1"]["cut_short"].as_u64() > Some(0), "{a}");
    assert_eq!(full["phase1"]["cut_short"], 0);
    assert_eq!(
        std::fs::read_to_string(dir.path().join("a.convergence.csv")).expect("curve"),
        std::fs::read_to_string(dir.path().join("d.convergence.csv")).expect("curve")
    );
    assert_eq!(a["phase1"]["evaluations"], 32);
    assert_eq!(a["phase2"]["evaluations"], 32);
    assert_eq!(a["gains"]["kp"].as_array().map(Vec::len), Some(3));
    assert_eq!(a["gains"]["ks"][0], 7.0);
    for ext in ["convergence.csv", "convergence.png"] {
        assert!(dir.path().join(format!("a.{ext}")).exists(), "{ext} written");
    }
}

#[test]
fn a_tuning_whose_output_is_no_terminal_reports_its_progress_in_lines() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("p.toml");
    let args = [
        "tune",
        "--phase",
        "2",
        "--agents",
        "4",
        "--iterations",
        "20",
        "--out",
        out.to_str().expect("utf-8"),
    ];
    let o = run("tuner-proc", &args);
    assert!(o.status.success(), "{}", stderr(&o));
    let lines: Vec<String> = stderr(&o)
        .lines()
        .filter(|l| l.starts_with("phase 2 (sliding slope c): iteration "))
        .map(str::to_owned)
        .collect();
    // A line per tenth of the phase: iterations 2, 4, ..., 20.
    assert_eq!(lines.len(), 10, "{lines:?}");
    assert!(lines[9].contains("iteration 20/20, best "), "{lines:?}");
    assert!(lines[9].contains("80 evaluations"), "{lines:?}");
}

#[test]
fn a_comparison_whose_output_is_no_terminal_reports_each_run_in_a_line() {
    let args = [
        "compare",
        "--phase",
        "2",
        "--seeds",
        "2",
        "--agents",
        "4",
        "--iterations",
        "3",
    ];
    let o = run("tuner-proc", &args);
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    let lines: Vec<&str> = err.lines().filter(|l| l.contains(": best ")).collect();
    // The faithful and the greedy DA, PSO and DE, two seeds each, in order.
    assert_eq!(lines.len(), 8, "{lines:?}");
    assert!(
        lines[0].starts_with("DA (faithful), seed 0: best ") && lines[0].contains("(run 1/8,"),
        "{lines:?}"
    );
    assert!(
        lines[7].starts_with("DE, seed 1: best ") && lines[7].contains("(run 8/8,"),
        "{lines:?}"
    );
}

#[test]
fn tuned_gains_are_read_back_by_evaluate_and_beat_the_paper_on_their_objective() {
    let dir = tempfile::tempdir().expect("temp dir");
    let (v, _) = tune(dir.path(), "g.toml", &["--phase", "2"]);
    let path = dir.path().join("g.toml");
    let cfg = dir.path().join("undisturbed.toml");
    std::fs::write(&cfg, "[disturbance]\nkind = \"none\"\n").expect("write");
    let tuned = json(&[
        "evaluate",
        "--json",
        "--config",
        cfg.to_str().expect("utf-8"),
        "--gains",
        path.to_str().expect("utf-8"),
    ]);
    let paper = json(&["evaluate", "--json", "--config", cfg.to_str().expect("utf-8")]);
    // Phase 2 minimises the ITAE of the undisturbed robust fuzzy PID: what evaluate now runs.
    assert!((f(&tuned, "itae") - f(&v["phase2"], "best")).abs() < 1e-12);
    assert!(f(&tuned, "itae") <= f(&paper, "itae"));
}

#[test]
fn bad_tuning_arguments_are_refused_with_exit_code_2() {
    for args in [
        &["tune", "--agents", "0"][..],
        &["tune", "--phase", "3"],
        &["tune", "--negative-tension-penalty", "-1"],
    ] {
        let o = run("tuner-proc", args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(!stderr(&o).contains("panicked"));
    }
}

#[test]
fn tuning_in_the_loop_scores_candidates_as_the_offline_simulation_does() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("loop.toml");
    let v = json(&[
        "tune",
        "--in-the-loop",
        "--phase",
        "2",
        "--agents",
        "2",
        "--iterations",
        "1",
        "--json",
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    assert_eq!(v["phase2"]["evaluations"], 2);
    // The lockstep rig's ITAE of the best candidate is the offline ITAE of the same gains.
    let cfg = dir.path().join("undisturbed.toml");
    std::fs::write(&cfg, "[disturbance]\nkind = \"none\"\n").expect("write");
    let offline = json(&[
        "evaluate",
        "--json",
        "--config",
        cfg.to_str().expect("utf-8"),
        "--gains",
        out.to_str().expect("utf-8"),
    ]);
    let (rig, off) = (f(&v["phase2"], "best"), f(&offline, "itae"));
    assert!(((rig - off) / off).abs() < 1e-9, "in the loop {rig}, offline {off}");
    assert!(
        dir.path()
            .join("loop.in-the-loop.phase2")
            .join("run-1")
            .join("report.json")
            .exists()
    );
}

/// A cyclictest histogram with every sample at `us` microseconds.
fn cyclictest_at(us: usize, samples: u64) -> String {
    let mut text = String::from("# Histogram\n");
    for v in 0..2000 {
        text += &format!("{v:06} {:06}\n", if v == us { samples } else { 0 });
    }
    text + &format!("# Total: {samples:09}\n# Max Latencies: {us:05}\n# Histogram Overflows: 00000\n")
}

#[test]
fn the_latency_report_holds_the_rig_against_cyclictest_taken_during_its_run() {
    use cdpr_latency::{Stage, StageHistograms};
    let dir = tempfile::tempdir().expect("temp dir");
    let d = dir.path();
    std::fs::create_dir_all(d.join("rig")).expect("rig dir");
    // Alone, the machine looked slow (1000 us); during the rig it woke in 40 us.
    std::fs::write(d.join("cyclictest.txt"), cyclictest_at(1000, 500)).expect("write");
    std::fs::write(d.join("cyclictest-during.txt"), cyclictest_at(40, 500)).expect("write");
    let mut h = StageHistograms::new();
    for _ in 0..500 {
        for s in Stage::ALL {
            h.record(s, 100_000);
        }
    }
    for s in Stage::ALL {
        let file = std::fs::File::create(d.join("rig").join(format!("{}.hgrm", s.name()))).expect("hgrm");
        h.write_hgrm(s, file).expect("write hgrm");
    }
    let bare = std::fs::File::create(d.join("bare.hgrm")).expect("bare");
    h.write_hgrm(Stage::RoundTrip, bare).expect("write bare");
    // A profile of before the polling steps: the event runs alone.
    let o = run("tuner-proc", &["latency-report", d.to_str().expect("utf-8")]);
    assert!(o.status.success(), "{}", stderr(&o));
    let p: Value = serde_json::from_str(&std::fs::read_to_string(d.join("profile.json")).expect("json")).expect("json");
    assert!(p.get("rig_polling_us").is_none() && p.get("bare_polling_round_trip_us").is_none());
    // With them: the polling rig's stages at 8 us, the bare polling round trip at 4 us, beside.
    std::fs::create_dir_all(d.join("rig-spin")).expect("rig-spin dir");
    let (mut fast, mut floor) = (StageHistograms::new(), StageHistograms::new());
    for _ in 0..500 {
        for s in Stage::ALL {
            fast.record(s, 8_000);
        }
        floor.record(Stage::RoundTrip, 4_000);
    }
    for s in Stage::ALL {
        let file = std::fs::File::create(d.join("rig-spin").join(format!("{}.hgrm", s.name()))).expect("hgrm");
        fast.write_hgrm(s, file).expect("write hgrm");
    }
    std::fs::write(
        d.join("rig-spin/report.json"),
        r#"{"ticks": 500, "lost_samples": 0, "deadline_misses": 2, "cpu_s": {"plant-proc": 1.5, "controller-proc": 0.25}, "steal": {"steal_ms": 12.0}}"#,
    )
    .expect("report");
    let bare_spin = std::fs::File::create(d.join("bare-spin.hgrm")).expect("bare spin");
    floor.write_hgrm(Stage::RoundTrip, bare_spin).expect("write bare spin");
    let o = run("tuner-proc", &["latency-report", d.to_str().expect("utf-8")]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("rig polling: 500 ticks, 0 lost, 2 misses; CPU time controller-proc 0.25 s, plant-proc 1.50 s; host steal 12 ms"),
        "{out}"
    );
    let p: Value = serde_json::from_str(&std::fs::read_to_string(d.join("profile.json")).expect("json")).expect("json");
    assert!(
        (f(&p["rig_polling_us"]["sensor_to_actuator"], "p50") - 8.0).abs() < 0.1,
        "{p}"
    );
    assert!((f(&p["bare_polling_round_trip_us"], "p50") - 4.0).abs() < 0.1, "{p}");
    assert_eq!(p["rig_polling_books"]["cpu_s"]["plant-proc"], 1.5);
    assert!(
        (f(&p["rig_us"]["sensor_to_actuator"], "p50") - 100.0).abs() < 1.0,
        "the event run's own"
    );
    assert_eq!(f(&p["cyclictest_us"], "p99"), 1000.0);
    assert_eq!(f(&p["cyclictest_during_rig_us"], "p99"), 40.0);
    let added = f(&p["rig_minus_cyclictest_us"], "p99");
    assert!(
        (added - 60.0).abs() < 1.0,
        "100 us of the rig minus 40 us during it: {added}"
    );
    assert!(d.join("profile.png").exists());
    // Without the during-run histogram the report names the missing file.
    std::fs::remove_file(d.join("cyclictest-during.txt")).expect("rm");
    let o = run("tuner-proc", &["latency-report", d.to_str().expect("utf-8")]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("cyclictest-during.txt"), "{}", stderr(&o));
}

/// Today's outputs, pinned byte for byte (issue 33: the tick written once must give them
/// again): `tuner-proc reproduce --json`, and the gains file and convergence curves of
/// `tuner-proc tune` on the paper's setup with seed 7 and the paper's full budget. A change of
/// arithmetic that is meant re-pins them in a commit of its own (`CDPR_BLESS=1 cargo nextest
/// run --test tuner_cli pinned` rewrites tests/golden/).
#[test]
fn reproduce_and_the_paper_s_tuning_of_seed_7_give_the_pinned_outputs_byte_for_byte() {
    let check = pinned;
    let o = run("tuner-proc", &["reproduce", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    check("reproduce.json", &o.stdout);

    let dir = tempfile::tempdir().expect("temp dir");
    let paper = dir.path().join("paper.toml");
    let printed = run("tuner-proc", &["print-config", "--paper"]);
    assert!(printed.status.success(), "{}", stderr(&printed));
    std::fs::write(&paper, &printed.stdout).expect("paper.toml");
    let out = dir.path().join("gains.toml");
    let (paper_arg, out_arg) = (paper.to_str().expect("utf-8"), out.to_str().expect("utf-8"));
    let o = run(
        "tuner-proc",
        &["tune", "--config", paper_arg, "--seed", "7", "--out", out_arg],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    check("tune-paper-seed-7.toml", &std::fs::read(&out).expect("the gains file"));
    let curves = dir.path().join("gains.convergence.csv");
    check(
        "tune-paper-seed-7.convergence.csv",
        &std::fs::read(curves).expect("the curves"),
    );
}

/// `bytes` against the pinned tests/golden/`name` (`CDPR_BLESS=1`: written there instead).
fn pinned(name: &str, now: &[u8]) {
    let golden = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("golden");
    let file = golden.join(name);
    if std::env::var_os("CDPR_BLESS").is_some() {
        std::fs::create_dir_all(&golden).expect("tests/golden");
        std::fs::write(&file, now).expect("the golden file");
        return;
    }
    let pinned = std::fs::read(&file).unwrap_or_else(|e| panic!("{}: {e} (CDPR_BLESS=1 writes it)", file.display()));
    assert!(
        pinned == now,
        "{name} differs from the pinned one:\nnow:\n{}\npinned:\n{}",
        String::from_utf8_lossy(now),
        String::from_utf8_lossy(&pinned)
    );
}

/// `tuner-proc evaluate --json` on the paper's setting and on the defaults (the realistic
/// plant), pinned byte for byte: the Python module's `cdpr.evaluate` is held to the same files
/// (python/cdpr/tests/test_evaluate.py), so the two agree to the last bit.
#[test]
fn evaluate_s_json_on_the_paper_s_setting_and_the_defaults_is_pinned_byte_for_byte() {
    let dir = tempfile::tempdir().expect("temp dir");
    let paper = dir.path().join("paper.toml");
    let printed = run("tuner-proc", &["print-config", "--paper"]);
    assert!(printed.status.success(), "{}", stderr(&printed));
    std::fs::write(&paper, &printed.stdout).expect("paper.toml");
    let o = run(
        "tuner-proc",
        &["evaluate", "--json", "--config", paper.to_str().expect("utf-8")],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    pinned("evaluate-paper.json", &o.stdout);
    let o = run("tuner-proc", &["evaluate", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    pinned("evaluate-defaults.json", &o.stdout);
}
