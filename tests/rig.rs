//! The rig's processes started as a user would, each test on its own rig name.

use cdpr_model::tension::TensionBooks;
use cdpr_tests::{Proc, launch, report, rig_run, run, stderr, stdout, unique_rig};
use serde_json::Value;
use std::path::Path;
use std::time::Duration;

const LONG: Duration = Duration::from_secs(60);

fn f(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("{key} not a number in {v}"))
}

/// The three processes on `rig` (all with `config` if given), the plant with `plant_args`,
/// through the one launcher; waits for the three.
fn run_rig(
    rig: &str,
    config: Option<&str>,
    out: &Path,
    plant_args: &[&str],
) -> (std::process::Output, std::process::Output, std::process::Output) {
    let mut r = rig_run(rig, out);
    r.config = config.map(Into::into);
    r.plant_args = plant_args.iter().map(|a| a.to_string()).collect();
    r.limit = LONG;
    let o = launch(&r);
    (o.plant, o.controller, o.disturbance)
}

/// The tension books of `evaluate --json`'s output.
fn books(e: &Value) -> TensionBooks {
    serde_json::from_value(e["tension"].clone()).expect("tension books")
}

/// On the defaults (the realistic plant, encoder noise included): the rig's processes run
/// what `evaluate` runs offline, and no cable is ever made to push.
#[test]
fn lockstep_reproduces_the_offline_evaluation() {
    let dir = tempfile::tempdir().expect("temp dir");
    let rig = unique_rig("lockstep");
    let (p, c, d) = run_rig(&rig, None, dir.path(), &["--mode", "lockstep"]);
    for (name, o) in [("plant", &p), ("controller", &c), ("disturbance", &d)] {
        assert!(o.status.success(), "{name} failed: {}", stderr(o));
    }
    let r = report(dir.path());
    assert_eq!(r.ticks, 20_000);
    assert_eq!(r.lost_samples, 0);
    let offline = run("tuner-proc", &["evaluate", "--json"]);
    let e: Value = serde_json::from_str(&stdout(&offline)).expect("json");
    let t = &r.tracking;
    for (key, rig_v) in [("itae", t.itae), ("rmse_m", t.rmse_m), ("mae_m", t.mae_m)] {
        let off_v = f(&e, key);
        assert!(
            ((rig_v - off_v) / off_v).abs() < 1e-9,
            "{key}: rig {rig_v} vs offline {off_v}"
        );
    }
    assert_eq!(r.tension, books(&e), "the same tension books");
    assert_eq!(r.tension.negative_applied, 0, "{:?}", r.tension);
    assert_eq!(r.faults.negative_tension_applied, 0);
}

/// The polling wait (`rig.wait = "spin"`) changes how the processes wait, nothing else: in
/// lockstep the run is still the offline evaluation's; in real time every tick opens one
/// window at the plant and one at the controller, each caught or fallen back, their cost and
/// the host's steal time in the report.
#[test]
fn the_polling_wait_changes_nothing_in_lockstep_and_accounts_for_every_window_in_real_time() {
    let dir = tempfile::tempdir().expect("temp dir");
    let cfg = dir.path().join("spin.toml");
    std::fs::write(&cfg, "[simulation]\nduration-s = 2.0\n[rig]\nwait = \"spin\"\n").expect("config");
    let cfg = cfg.to_str().expect("utf-8");
    let lock = dir.path().join("lockstep");
    let (p, c, d) = run_rig(&unique_rig("spinlock"), Some(cfg), &lock, &["--mode", "lockstep"]);
    for (name, o) in [("plant", &p), ("controller", &c), ("disturbance", &d)] {
        assert!(o.status.success(), "{name} failed: {}", stderr(o));
    }
    let r = report(&lock);
    assert_eq!((r.ticks, r.lost_samples), (2000, 0));
    let offline = run("tuner-proc", &["evaluate", "--json", "--config", cfg]);
    let e: Value = serde_json::from_str(&stdout(&offline)).expect("json");
    assert_eq!(
        r.tracking.itae,
        f(&e, "itae"),
        "lockstep with polling is the offline run"
    );
    assert_eq!(r.tension, books(&e));

    let rt = dir.path().join("realtime");
    let (p, c, d) = run_rig(&unique_rig("spinrt"), Some(cfg), &rt, &[]);
    for (name, o) in [("plant", &p), ("controller", &c), ("disturbance", &d)] {
        assert!(o.status.success(), "{name} failed: {}", stderr(o));
    }
    let r = report(&rt);
    let polling = r.polling.as_ref().expect("the plant's polling books");
    assert_eq!(polling.windows, r.ticks, "one window a tick");
    assert_eq!(polling.caught + polling.fell_back, polling.windows);
    assert!(polling.polling_ms > 0.0 && polling.share_percent < 100.0, "{polling:?}");
    assert!(r.steal.is_some(), "the host's steal time");
    assert!(
        r.table().contains("tension polling (rig.wait = \"spin\")"),
        "{}",
        r.table()
    );
    // The controller's books: at most a window (or an early state) per state after the first,
    // the end-of-run state included, so at most one a tick (fewer when two came together),
    // each window caught or fallen back.
    let line = stderr(&c)
        .lines()
        .find(|l| l.contains("state polling"))
        .unwrap_or_else(|| panic!("no polling line: {}", stderr(&c)))
        .to_string();
    let count = |what: &str| -> u64 {
        let at = line.find(what).unwrap_or_else(|| panic!("{what} in {line}"));
        line[..at]
            .split_whitespace()
            .last()
            .and_then(|n| n.parse().ok())
            .expect("a count")
    };
    let (windows, caught, early, fell) = (
        count(" windows"),
        count(" caught"),
        count(" came before"),
        count(" fell back"),
    );
    assert_eq!(caught + fell, windows, "{line}");
    assert!(windows > 0 && windows + early <= r.ticks, "{line}");
}

/// The realistic setting (encoders, winch lag and rate limit, the loop delay, pull-only
/// cables), with the defaults' stack (the Kalman estimator, a boundary layer, the ease-in,
/// rate-limited tensions) but no length noise, runs the same library code in the rig's
/// processes as offline: lockstep reproduces `evaluate` with it too, tension books, activity
/// and the estimate's error included.
#[test]
fn lockstep_reproduces_the_offline_evaluation_in_the_realistic_setting() {
    let dir = tempfile::tempdir().expect("temp dir");
    let rig = unique_rig("lockreal");
    let cfg = dir.path().join("real.toml");
    // Without length noise, so that the run differs from the defaults' by more than the noise.
    std::fs::write(
        &cfg,
        "[simulation]\nduration-s = 5.0\n[realism]\nsetting = \"realistic\"\nlength-noise-m = 0.0\n",
    )
    .expect("config");
    let cfg = cfg.to_str().expect("utf-8");
    let (p, c, d) = run_rig(&rig, Some(cfg), dir.path(), &["--mode", "lockstep"]);
    for (name, o) in [("plant", &p), ("controller", &c), ("disturbance", &d)] {
        assert!(o.status.success(), "{name} failed: {}", stderr(o));
    }
    let r = report(dir.path());
    assert_eq!(r.ticks, 5000);
    let offline = run("tuner-proc", &["evaluate", "--json", "--config", cfg]);
    let e: Value = serde_json::from_str(&stdout(&offline)).expect("json");
    let defaults = run("tuner-proc", &["evaluate", "--json"]);
    let defaults: Value = serde_json::from_str(&stdout(&defaults)).expect("json");
    assert_ne!(e["itae"], defaults["itae"], "the configuration changes the run");
    let t = &r.tracking;
    for (key, rig_v) in [("itae", t.itae), ("rmse_m", t.rmse_m), ("mae_m", t.mae_m)] {
        let off_v = f(&e, key);
        assert!(
            ((rig_v - off_v) / off_v).abs() < 1e-9,
            "{key}: rig {rig_v} vs offline {off_v}"
        );
    }
    assert_eq!(r.tension.negative_applied, 0, "{:?}", r.tension);
    let e_books = books(&e);
    let counts = |b: &TensionBooks| (b.negative_applied, b.slack_steps, b.saturated_steps, b.infeasible_steps);
    assert_eq!(counts(&r.tension), counts(&e_books), "{:?} vs {e_books:?}", r.tension);
    let activity: cdpr_model::activity::Activity = serde_json::from_value(e["activity"].clone()).expect("activity");
    let (rig_a, off_a) = (
        r.activity.applied.max_total_variation_n_s(),
        activity.applied.max_total_variation_n_s(),
    );
    assert!(
        ((rig_a - off_a) / off_a).abs() < 1e-9,
        "applied activity: rig {rig_a} vs offline {off_a}"
    );
    assert!(
        off_a < 500.0,
        "the Kalman filter and the layer keep the tensions calm: {off_a} N/s"
    );
    let estimate: cdpr_model::estimation::EstimateError =
        serde_json::from_value(e["estimate"].clone()).expect("the estimate's books");
    let (rig_v, off_v) = (r.estimate.velocity_rmse_m_s, estimate.velocity_rmse_m_s);
    assert!(off_v > 0.0 && estimate.samples == 4000, "{estimate:?}");
    assert!(
        ((rig_v - off_v) / off_v).abs() < 1e-9,
        "velocity error: rig {rig_v} vs offline {off_v}"
    );
}

#[test]
fn a_realtime_run_accounts_for_every_tick_and_writes_its_histograms() {
    let dir = tempfile::tempdir().expect("temp dir");
    let rig = unique_rig("realtime");
    let (p, c, d) = run_rig(&rig, None, dir.path(), &["--duration", "2"]);
    assert!(p.status.success(), "plant: {}", stderr(&p));
    assert!(
        c.status.success() && d.status.success(),
        "{} {}",
        stderr(&c),
        stderr(&d)
    );
    let r = report(dir.path());
    assert_eq!(r.mode, "realtime");
    assert_eq!(r.ticks, 2000);
    assert_eq!(r.lost_samples, 0, "{r:?}");
    let lat = &r.latency_us;
    for stage in [
        "plant_wakeup",
        "state_transport",
        "controller_compute",
        "tension_transport",
        "round_trip",
        "sensor_to_actuator",
    ] {
        let l = &lat[stage];
        assert!(l.count > 0, "{stage}");
        assert!(l.p50 <= l.p99 && l.p99 <= l.max, "{stage}: {l:?}");
        let hgrm = std::fs::read_to_string(dir.path().join(format!("{stage}.hgrm"))).expect("hgrm");
        assert!(hgrm.contains("Percentile"), "{stage}.hgrm");
    }
    // Every tick's tension arrived on time or late (and was counted): nothing vanished.
    assert_eq!(lat["sensor_to_actuator"].count, 2000);
    assert!(
        stdout(&p).contains("sensor_to_actuator"),
        "the summary table is printed"
    );
}

#[test]
fn a_run_with_interval_logs_attributes_every_miss_and_the_soak_report_reads_it() {
    let dir = tempfile::tempdir().expect("temp dir");
    let rig = unique_rig("intervals");
    // A 300 us budget on a shared VM: some misses are likely, all must be attributed.
    let cfg = dir.path().join("rig.toml");
    std::fs::write(&cfg, "[rig]\nbudget-us = 300.0\n").expect("config");
    let cfg = cfg.to_str().expect("utf-8");
    let (p, c, d) = run_rig(&rig, Some(cfg), dir.path(), &["--duration", "3", "--intervals", "1"]);
    let out = dir.path().to_str().expect("utf-8");
    assert!(
        p.status.success() && c.status.success() && d.status.success(),
        "{}",
        stderr(&p)
    );
    assert!(stderr(&p).contains("3000 ticks"), "progress lines: {}", stderr(&p));
    let r = report(dir.path());
    let by_cause: u64 = r.misses_by_cause.values().sum();
    assert_eq!(by_cause, r.deadline_misses, "{r:?}");
    let misses_csv = std::fs::read_to_string(dir.path().join("misses.csv")).expect("misses.csv");
    assert_eq!(misses_csv.lines().count() as u64, by_cause + 1, "one line per miss");
    let csv = std::fs::read_to_string(dir.path().join("intervals.csv")).expect("intervals.csv");
    let last = csv.lines().last().expect("a line");
    assert_eq!(
        last.split(',').nth(2),
        Some("3000"),
        "the last interval ends at the last tick"
    );
    assert!(csv.lines().count() >= 4, "three 1 s intervals and the header: {csv}");
    for stage in ["sensor_to_actuator", "timer_wakeup"] {
        let hlog = std::fs::read_to_string(dir.path().join(format!("{stage}.hlog"))).expect("hlog");
        assert!(
            hlog.contains(&format!("Tag={stage},")),
            "{stage}.hlog has tagged intervals"
        );
    }
    std::fs::write(
        dir.path().join("rss.csv"),
        "t_s,process,rss_kib\n0,plant-proc,1000\n2,plant-proc,1000\n",
    )
    .expect("rss");
    let s = run("tuner-proc", &["soak-report", out, "--placement", "test"]);
    assert!(s.status.success(), "{}", stderr(&s));
    let soak: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("soak.json")).expect("soak.json")).expect("json");
    assert_eq!(soak["ticks"], 3000);
    assert_eq!(soak["rss_growth_kib"]["plant-proc"], 0);
    assert_eq!(soak["deadline_misses"], r.deadline_misses);
    for png in ["latency_over_time.png", "memory.png"] {
        assert!(
            std::fs::metadata(dir.path().join(png)).expect(png).len() > 1000,
            "{png}"
        );
    }
}

#[test]
fn ctrl_c_in_the_controller_stops_the_whole_rig_cleanly() {
    let dir = tempfile::tempdir().expect("temp dir");
    let rig = unique_rig("ctrlc");
    let d = Proc::start("disturbance-proc", &["--rig", &rig]);
    let mut c = Proc::start("controller-proc", &["--rig", &rig]);
    let p = Proc::start(
        "plant-proc",
        &[
            "--rig",
            &rig,
            "--duration",
            "60",
            "--out",
            dir.path().to_str().expect("utf-8"),
        ],
    );
    std::thread::sleep(Duration::from_millis(1500));
    c.signal(libc::SIGINT);
    let (c, p, d) = (c.finish(LONG), p.finish(LONG), d.finish(LONG));
    assert!(c.status.success(), "controller: {}", stderr(&c));
    assert!(p.status.success(), "plant: {}", stderr(&p));
    assert!(d.status.success(), "disturbance: {}", stderr(&d));
    let r = report(dir.path());
    assert!(r.stopped_early);
    assert!(r.ticks < 60_000);
}

#[test]
fn a_plant_without_a_controller_says_what_is_missing() {
    let dir = tempfile::tempdir().expect("temp dir");
    let rig = unique_rig("alone");
    let cfg = dir.path().join("quick.toml");
    std::fs::write(&cfg, "[rig]\nstartup-timeout-s = 0.5\n").expect("write");
    let p = Proc::start(
        "plant-proc",
        &[
            "--rig",
            &rig,
            "--config",
            cfg.to_str().expect("utf-8"),
            "--no-disturbance-proc",
        ],
    )
    .finish(LONG);
    assert_eq!(p.status.code(), Some(1));
    assert!(stderr(&p).contains("no controller"), "{}", stderr(&p));
}

#[test]
fn live_gains_take_effect_without_a_jump_and_gains_outside_the_envelope_are_refused_to_the_pusher() {
    let dir = tempfile::tempdir().expect("temp dir");
    let rig = unique_rig("gains");
    let gains = dir.path().join("gains.toml");
    // Half again the paper's output gains: switched naively, the z force would jump by about
    // half the weight (25 N). The fuzzy PID, without the sliding term's chattering, shows it.
    std::fs::write(&gains, "ko = [121.125, 132.02415, 118.6035]\n").expect("write");
    let cfg = dir.path().join("fuzzy.toml");
    // On the ideal plant (the true state): the encoders' noise would make the force change by
    // tens of newtons from tick to tick and hide a jump of the switch's size.
    std::fs::write(
        &cfg,
        // Half again the paper's ko is beyond the tuner's bound: the envelope is widened.
        "[controller]\nkind = \"fuzzy-pid\"\n[realism]\nsetting = \"ideal\"\n[gains-envelope]\nko = [0.1, 200.0]\n",
    )
    .expect("write");
    let cfg = cfg.to_str().expect("utf-8");
    let d = Proc::start("disturbance-proc", &["--rig", &rig, "--config", cfg]);
    let c = Proc::start("controller-proc", &["--rig", &rig, "--config", cfg]);
    let p = Proc::start(
        "plant-proc",
        &[
            "--rig",
            &rig,
            "--config",
            cfg,
            "--duration",
            "3",
            "--trace",
            "--out",
            dir.path().to_str().expect("utf-8"),
        ],
    );
    std::thread::sleep(Duration::from_millis(1200));
    let push = run(
        "tuner-proc",
        &["push", gains.to_str().expect("utf-8"), "--rig", &rig, "--config", cfg],
    );
    assert!(push.status.success(), "push: {}", stderr(&push));
    // Beyond the configured envelope: refused by the running controller, and the pusher hears why.
    let wild = dir.path().join("wild.toml");
    std::fs::write(&wild, "ko = [121.125, 132.02415, 1186.035]\n").expect("write");
    let refused = run(
        "tuner-proc",
        &["push", wild.to_str().expect("utf-8"), "--rig", &rig, "--config", cfg],
    );
    assert_eq!(refused.status.code(), Some(2), "push: {}", stderr(&refused));
    assert!(
        stderr(&refused).contains("refused")
            && stderr(&refused).contains("ko[2] = 1186.035: outside the safe envelope [0.1, 200]"),
        "{}",
        stderr(&refused)
    );
    let (p, c, _d) = (p.finish(LONG), c.finish(LONG), d.finish(LONG));
    assert!(p.status.success(), "{}", stderr(&p));
    assert!(stderr(&c).contains("1 gains pushes rejected"), "{}", stderr(&c));
    let trace = std::fs::read_to_string(dir.path().join("trace.csv")).expect("trace");
    let rows: Vec<Vec<f64>> = trace
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
        .collect();
    let switch = rows
        .iter()
        .position(|r| r[11] != 0.0)
        .expect("the new gains were applied");
    assert!(switch > 0);
    let (before, after) = (&rows[switch - 1], &rows[switch]);
    let step = |a: &[f64], b: &[f64]| ((a[4] - b[4]).powi(2) + (a[5] - b[5]).powi(2) + (a[6] - b[6]).powi(2)).sqrt();
    let jump = step(after, before);
    // The largest tick-to-tick change elsewhere in the second half second before the switch.
    let usual = rows[switch.saturating_sub(500)..switch]
        .windows(2)
        .map(|w| step(&w[1], &w[0]))
        .fold(0.0, f64::max);
    assert!(
        jump < 2.0 && jump <= 3.0 * usual.max(0.1),
        "force jumped by {jump} N at the switch (tick {}); usual step {usual} N",
        after[0]
    );
    // And the new gains do act: the output gain is half again as large.
    assert!(rows[switch..].iter().all(|r| r[11] == after[11]));
}

#[test]
fn an_independent_plant_side_drives_the_unchanged_controller() {
    use cdpr_ipc::samples::{STATE_END, StateSample, TensionSample};
    use cdpr_ipc::services::{self, Topic};
    use cdpr_model::Vec3;
    use iceoryx2::prelude::PortFactory;
    let rig = unique_rig("bridge");
    let c = Proc::start("controller-proc", &["--rig", &rig]);
    // A minimal "bridge to real winches": its own loop, its own node, the documented samples.
    let node = services::node("test-bridge").expect("node");
    let state_pub = services::publisher::<StateSample>(&node, &rig, Topic::State).expect("state publisher");
    let notifier = services::notifier(&node, &rig, Topic::State).expect("notifier");
    let tension_sub = services::subscriber::<TensionSample>(&node, &rig, Topic::Tension).expect("tension subscriber");
    let tension_service = services::pubsub::<TensionSample>(&node, &rig, Topic::Tension).expect("service");
    let start = std::time::Instant::now();
    while tension_service.dynamic_config().number_of_publishers() == 0 {
        assert!(start.elapsed() < Duration::from_secs(10), "controller never connected");
        std::thread::sleep(Duration::from_millis(5));
    }
    use iceoryx2::port::update_connections::UpdateConnections;
    state_pub.update_connections().expect("connect");
    // The defaults: the controller estimates the state from the winches' cable lengths, which
    // the bridge publishes as a drive's encoders would; the same library code is the reference.
    let scenario = cdpr_config::ConfigFile::default().validate().expect("defaults");
    assert!(
        cdpr_model::realism::Sensor::new(&scenario.realism, scenario.frame, scenario.initial.position_m, 1e-3)
            .expect("sensor")
            .uses_encoders(),
        "the default controller reads encoders"
    );
    // The controller side of the library, estimator (the Kalman filter) and all.
    let mut reference = cdpr_model::controller_side::ControllerSide::new(&scenario).expect("controller side");
    let states = [
        (Vec3::new(2.6, 2.0, 1.5), Vec3::zeros()),
        (Vec3::new(2.59, 2.01, 1.49), Vec3::new(0.0, 0.2, -0.01)),
        (Vec3::new(2.58, 2.03, 1.5), Vec3::new(-0.01, 0.25, 0.0)),
    ];
    for (k, (p, v)) in states.iter().enumerate() {
        let sample = StateSample {
            tick: k as u64,
            scheduled_ns: 0,
            sent_ns: 0,
            flags: 0,
            t_s: k as f64 * 1e-3,
            period_s: 1e-3,
            position_m: (*p).into(),
            velocity_m_s: (*v).into(),
            cable_lengths_m: scenario.frame.cable_lengths(p).into(),
            cable_rates_m_s: scenario.frame.cable_rates(p, v).expect("rates").into(),
        };
        state_pub.send_copy(sample).expect("send");
        notifier.notify().expect("notify");
        let t = loop {
            if let Some(t) = tension_sub.receive().expect("receive") {
                break *t.payload();
            }
            assert!(start.elapsed() < Duration::from_secs(20), "no tension for tick {k}");
            std::thread::sleep(Duration::from_micros(100));
        };
        let expected = reference
            .step(&cdpr_rig::convert::state_input(&sample).expect("a valid state"), None)
            .expect("a command");
        reference.end_tick();
        assert_eq!(t.tick, k as u64);
        assert_eq!(t.tensions_n, <[f64; 4]>::from(expected.tensions.tensions_n), "tick {k}");
    }
    let end = StateSample {
        tick: 3,
        scheduled_ns: 0,
        sent_ns: 0,
        flags: STATE_END,
        t_s: 0.003,
        period_s: 1e-3,
        position_m: [2.6, 2.0, 1.5],
        velocity_m_s: [0.0; 3],
        cable_lengths_m: [0.0; 4],
        cable_rates_m_s: [0.0; 4],
    };
    state_pub.send_copy(end).expect("send end");
    notifier.notify().expect("notify");
    let out = c.finish(LONG);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stderr(&out).contains("3 commands"), "{}", stderr(&out));
}

/// Real winches must never take commands from two controllers: a second plant-proc or
/// controller-proc on a running rig's name is refused at once, naming the rig, and the running
/// rig goes on as if nothing happened. The second ones are started when the first plant and
/// controller hold their publishers and before the rig ticks (the plant waits for
/// disturbance-proc), so the check does not race the run whatever the machine's load. Then
/// in lockstep: a minute of simulated time, every state answered once by the one controller
/// (a second one answering would make late answers, none in lockstep) and the offline
/// evaluation's tracking to 1e-9.
#[test]
fn a_second_plant_or_controller_on_a_running_rig_is_refused_and_the_rig_is_unharmed() {
    use cdpr_ipc::samples::{StateSample, TensionSample};
    use cdpr_ipc::services::{self, Topic};
    use iceoryx2::prelude::PortFactory;
    let dir = tempfile::tempdir().expect("temp dir");
    let rig = unique_rig("second");
    let cfg = dir.path().join("long.toml");
    // Time enough for the second ones before the plant gives up waiting for disturbance-proc.
    std::fs::write(
        &cfg,
        "[simulation]\nduration-s = 60.0\n[rig]\nstartup-timeout-s = 120.0\n",
    )
    .expect("config");
    let cfg = cfg.to_str().expect("utf-8");
    let out = dir.path().join("run");
    let out = out.to_str().expect("utf-8");
    let mut c = Proc::start("controller-proc", &["--rig", &rig, "--config", cfg]);
    let mut p = Proc::start(
        "plant-proc",
        &["--rig", &rig, "--config", cfg, "--out", out, "--mode", "lockstep"],
    );
    let node = services::node("test-second").expect("node");
    let states = services::pubsub::<StateSample>(&node, &rig, Topic::State).expect("state service");
    let tensions = services::pubsub::<TensionSample>(&node, &rig, Topic::Tension).expect("tension service");
    let start = std::time::Instant::now();
    while states.dynamic_config().number_of_publishers() == 0 || tensions.dynamic_config().number_of_publishers() == 0 {
        assert!(start.elapsed() < LONG, "the first plant and controller never came up");
        std::thread::sleep(Duration::from_millis(5));
    }
    let second_plant = run("plant-proc", &["--rig", &rig, "--config", cfg, "--out", out]);
    // A stale limit, so that a second controller let in by mistake ends too.
    let second_controller = run(
        "controller-proc",
        &["--rig", &rig, "--config", cfg, "--stale-exit-ms", "3000"],
    );
    assert!(
        !p.has_ended() && !c.has_ended(),
        "the first ones run when both have been refused"
    );
    for (who, o) in [("plant", &second_plant), ("controller", &second_controller)] {
        assert_eq!(o.status.code(), Some(1), "second {who}: {}", stderr(o));
        assert!(
            stderr(o).contains(&format!("rig {rig:?} already has")),
            "second {who}: {}",
            stderr(o)
        );
    }
    let d = Proc::start("disturbance-proc", &["--rig", &rig, "--config", cfg]);
    let (p, c, d) = (p.finish(LONG), c.finish(LONG), d.finish(LONG));
    assert!(p.status.success(), "plant: {}", stderr(&p));
    assert!(
        stderr(&c).contains("60000 commands"),
        "every state answered once: {}",
        stderr(&c)
    );
    assert!(d.status.success(), "{}", stderr(&d));
    let r = report(dir.path().join("run").as_path());
    assert_eq!(
        (r.ticks, r.lost_samples, r.rejected_tensions, r.late_tensions),
        (60_000, 0, 0, 0)
    );
    let offline: Value =
        serde_json::from_str(&stdout(&run("tuner-proc", &["evaluate", "--json", "--config", cfg]))).expect("json");
    for (key, rig_v) in [("itae", r.tracking.itae), ("rmse_m", r.tracking.rmse_m)] {
        let off_v = f(&offline, key);
        assert!(
            ((rig_v - off_v) / off_v).abs() < 1e-9,
            "{key}: rig {rig_v} against offline {off_v}"
        );
    }
}
