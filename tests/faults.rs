//! Faults injected through disturbance-proc, and the plant's protection, with the real
//! processes (each test on its own rig name). Lockstep runs make the checks exact.

use cdpr_rig::report::RunReport;
use cdpr_tests::{Proc, launch, read_trace, report, rig_run, run, stderr, unique_rig};
use std::path::Path;
use std::time::Duration;

const LONG: Duration = Duration::from_secs(90);

/// The protective setting: the controller distributes feasible tensions (1-150 N) and starts
/// holding the weight, and the plant refuses any negative tension, as a real winch would (the
/// plant itself is the paper's: `[realism]` is left ideal).
const RIG: &str =
    "[rig]\nnegative-tensions = \"refuse\"\n[controller]\ntension = \"feasible\"\nbumpless-start = true\n";

/// [`RIG`] on the paper's ideal plant, whose winches apply each command as it comes: the
/// link's faults (a held or a delayed sample) then show in the applied tensions exactly, not
/// blurred by the realistic winches' lag.
const IDEAL_WINCHES: &str = "[rig]\nnegative-tensions = \"refuse\"\n[controller]\ntension = \"feasible\"\nbumpless-start = true\n[realism]\nsetting = \"ideal\"\n";

struct Run {
    report: RunReport,
    trace: Vec<Vec<f64>>,
}

/// A rig run of `seconds` with `faults` (`--fault` values) and extra plant arguments.
fn rig(test: &str, dir: &Path, seconds: &str, faults: &[&str], plant_args: &[&str]) -> Run {
    rig_with(RIG, test, dir, seconds, faults, plant_args)
}

/// [`rig`] with another configuration text.
fn rig_with(config: &str, test: &str, dir: &Path, seconds: &str, faults: &[&str], plant_args: &[&str]) -> Run {
    let rig = unique_rig(test);
    let cfg = dir.join("rig.toml");
    std::fs::write(&cfg, config).expect("config");
    let cfg = cfg.to_str().expect("utf-8");
    let mut r = rig_run(&rig, dir);
    r.config = Some(cfg.into());
    r.disturbance_args = ["--seed", "1"].map(String::from).to_vec();
    for f in faults {
        r.disturbance_args.extend(["--fault".to_string(), f.to_string()]);
    }
    r.plant_args = ["--duration", seconds, "--trace"].map(String::from).to_vec();
    r.plant_args.extend(plant_args.iter().map(|a| a.to_string()));
    r.limit = LONG;
    let o = launch(&r);
    let (p, c, d) = (o.plant, o.controller, o.disturbance);
    assert!(p.status.success(), "plant: {}", stderr(&p));
    assert!(c.status.success(), "controller: {}", stderr(&c));
    assert!(d.status.success(), "disturbance: {}", stderr(&d));
    Run {
        report: report(dir),
        trace: read_trace(dir),
    }
}

/// The three processes of a real-time rig run of `seconds` in the protective setting and the
/// soak's placement, started for a test that then acts on them.
struct Realtime {
    disturbance: Proc,
    controller: Proc,
    plant: Proc,
    rig: String,
    cfg: String,
}

fn start_realtime(test: &str, dir: &Path, seconds: &str, trace: bool) -> Realtime {
    let rig = unique_rig(test);
    let cfg = dir.join("rig.toml");
    // The soak's placement (scripts/soak.sh, fault-inject.sh): plant and controller on the
    // last CPU at SCHED_FIFO 80 where permitted (a refusal is a warning), so that a stall of
    // the machine stalls both and is not a controller outage the watchdog brakes for.
    let cpu = std::thread::available_parallelism().map_or(0, |n| n.get() - 1);
    let placed = RIG.replacen(
        "[rig]\n",
        &format!("[rig]\nplant-cpu = {cpu}\ncontroller-cpu = {cpu}\nfifo-priority = 80\n"),
        1,
    );
    std::fs::write(&cfg, placed).expect("config");
    let cfg = cfg.to_str().expect("utf-8").to_string();
    let out = dir.to_str().expect("utf-8");
    let disturbance = Proc::start("disturbance-proc", &["--rig", &rig, "--config", &cfg]);
    let controller = Proc::start("controller-proc", &["--rig", &rig, "--config", &cfg]);
    let mut pargs = vec!["--rig", &rig, "--config", &cfg, "--duration", seconds, "--out", out];
    if trace {
        pargs.push("--trace");
    }
    let plant = Proc::start("plant-proc", &pargs);
    Realtime {
        disturbance,
        controller,
        plant,
        rig,
        cfg,
    }
}

fn accounted(r: &RunReport) {
    let sent = r.faults.ticks_sent;
    assert_eq!(
        sent,
        r.faults.ticks_received + r.faults.ticks_lost_counted,
        "every tick accounted for: {:?}",
        r.faults
    );
    assert_eq!(sent, r.ticks);
    assert_eq!(r.faults.nan_applied, 0, "no NaN reached the integrator");
    assert_eq!(r.faults.negative_tension_applied, 0, "no negative tension applied");
}

#[test]
fn nan_state_never_reaches_the_integrator_and_the_watchdog_brakes_after_20_ms_not_before() {
    let dir = tempfile::tempdir().expect("temp dir");
    let r = rig(
        "nan",
        dir.path(),
        "2",
        &["kind=nan;start-s=1.0;duration-s=0.05"],
        &["--mode", "lockstep"],
    )
    .report;
    accounted(&r);
    // The controller has no command for the 50 NaN ticks 1000-1049; the plant refuses them.
    assert_eq!(r.faults.refused.no_command, 50, "{:?}", r.faults);
    assert_eq!(r.faults.safe_state_entries, 1);
    let entry = &r.faults.safe_state[0];
    assert_eq!(entry.tick, 1019, "20 ticks (20 ms) without a valid tension: {entry:?}");
    assert_eq!(entry.left_tick, Some(1059), "released after 10 valid ticks");
    assert!(entry.cause.contains("no command"), "{entry:?}");
}

#[test]
fn dropped_tensions_are_counted_held_over_and_tracking_survives() {
    let dir = tempfile::tempdir().expect("temp dir");
    let run = rig_with(
        IDEAL_WINCHES,
        "drop",
        dir.path(),
        "3",
        &["kind=drop;start-s=0.5;duration-s=2;probability=0.05"],
        &["--mode", "lockstep"],
    );
    let r = &run.report;
    accounted(r);
    let dropped = r.faults.dropped;
    assert!((60..=140).contains(&dropped), "5% of 2000 ticks: {dropped}");
    assert!(r.tracking.mae_m < 0.010, "{:?}", r.tracking);
    // A dropped tick holds the previous tensions.
    let held = run.trace.windows(2).filter(|w| w[1][7..11] == w[0][7..11]).count();
    assert!(held as u64 >= dropped, "held {held}, dropped {dropped}");
}

#[test]
fn delayed_tensions_arrive_three_ticks_late() {
    let dir = tempfile::tempdir().expect("temp dir");
    let baseline = tempfile::tempdir().expect("temp dir");
    let faulty = rig_with(
        IDEAL_WINCHES,
        "delay",
        dir.path(),
        "2",
        &["kind=delay;start-s=0.5;duration-s=1;ticks=3"],
        &["--mode", "lockstep"],
    );
    accounted(&faulty.report);
    assert_eq!(faulty.report.faults.delayed, 1000);
    let plain = rig_with(
        IDEAL_WINCHES,
        "delay-base",
        baseline.path(),
        "2",
        &[],
        &["--mode", "lockstep"],
    );
    // The runs are identical up to tick 500, where the delay starts: ticks 500-502 hold the
    // tensions of tick 499, and tick 503 applies those computed for tick 500.
    let k = 500;
    assert_eq!(
        faulty.trace[k - 1][7..11],
        plain.trace[k - 1][7..11],
        "same before the fault"
    );
    for held in k..k + 3 {
        assert_eq!(
            faulty.trace[held][7..11],
            plain.trace[k - 1][7..11],
            "tick {held} holds"
        );
    }
    assert_eq!(faulty.trace[k + 3][7..11], plain.trace[k][7..11], "three ticks late");
    assert_ne!(
        faulty.trace[k + 10][1..4],
        plain.trace[k + 10][1..4],
        "the delay changes the motion"
    );
}

#[test]
fn a_slack_cable_applies_zero_tension_and_the_end_effector_recovers() {
    let dir = tempfile::tempdir().expect("temp dir");
    let run = rig(
        "slack",
        dir.path(),
        "3",
        &["kind=slack;start-s=1.0;duration-s=0.1;cable=0"],
        &["--mode", "lockstep"],
    );
    accounted(&run.report);
    for row in &run.trace[1000..1100] {
        assert_eq!(row[7], 0.0, "cable 0 slack at tick {}", row[0]);
    }
    assert!(
        run.trace[999][7] > 0.0 && run.trace[1100][7] > 0.0,
        "pulling outside the window"
    );
    let rec = run.report.faults.recovery_s.expect("a fault ended");
    assert!(rec < 2.0, "back under 5 mm within 2 s of the fault's end: {rec}");
}

#[test]
fn payload_noise_bias_and_force_faults_change_the_run_and_stay_bounded() {
    for (name, fault) in [
        ("payload", "kind=payload;start-s=0.5;factor=1.2"),
        ("noise", "kind=noise;start-s=0.5;sigma-m=0.001"),
        ("bias", "kind=bias;start-s=0.5;bias-m=[0.001, 0.0, 0.0]"),
        ("step", "kind=step;start-s=0.5;duration-s=0.5;force-n=[5.0, 0.0, 0.0]"),
        (
            "impulse",
            "kind=impulse;start-s=0.5;duration-s=0.01;force-n=[0.0, 0.0, 50.0]",
        ),
        ("stuck", "kind=stuck;start-s=0.5;duration-s=0.01"),
    ] {
        let dir = tempfile::tempdir().expect("temp dir");
        let base = tempfile::tempdir().expect("temp dir");
        let faulty = rig(name, dir.path(), "1.5", &[fault], &["--mode", "lockstep"]);
        let plain = rig(
            &format!("{name}-base"),
            base.path(),
            "1.5",
            &[],
            &["--mode", "lockstep"],
        );
        accounted(&faulty.report);
        assert_eq!(
            faulty.trace[499][1..4],
            plain.trace[499][1..4],
            "{name}: same before the fault"
        );
        assert_ne!(
            faulty.trace[1499][1..4],
            plain.trace[1499][1..4],
            "{name}: the fault acted"
        );
        assert!(
            faulty.report.tracking.mae_m < 0.02,
            "{name}: {:?}",
            faulty.report.tracking
        );
    }
}

/// With winch encoders the controller reads the cable lengths, so a sensor fault must act on
/// them: a 1 cm bias moves the run, NaN lengths are no state (nothing is commanded from them).
#[test]
fn with_encoders_sensor_faults_reach_the_controller_through_the_lengths() {
    let config = format!("{RIG}[realism]\nsensing = \"encoders\"\n");
    let run = |name: &str, faults: &[&str]| {
        let dir = tempfile::tempdir().expect("temp dir");
        rig_with(&config, name, dir.path(), "1.5", faults, &["--mode", "lockstep"])
    };
    let plain = run("enc-base", &[]);
    let biased = run("enc-bias", &["kind=bias;start-s=0.5;bias-m=[0.01, 0.0, 0.0]"]);
    let nan = run("enc-nan", &["kind=nan;start-s=0.5;duration-s=0.01"]);
    for r in [&plain, &biased, &nan] {
        accounted(&r.report);
    }
    assert_eq!(biased.trace[499][1..4], plain.trace[499][1..4], "same before the fault");
    // The controller thinks it is 1 cm off in x and moves the end-effector back by about that.
    let shift = biased.trace[1499][1] - plain.trace[1499][1];
    assert!(shift < -0.005, "the bias reached the controller: x moved by {shift} m");
    assert_eq!(nan.report.faults.nan_applied, 0);
    // Each of the 10 unreadable samples is no state: no command from it, as for a NaN state
    // with the true-state sensing; 10 ms is under the watchdog's 20 ms, so no brake.
    assert_eq!(
        nan.report.faults.refused.no_command, 10,
        "no command from NaN lengths: {:?}",
        nan.report.faults
    );
    assert_eq!(nan.report.faults.safe_state_entries, 0);
}

#[test]
fn a_limited_cable_never_pulls_harder_than_its_limit() {
    let dir = tempfile::tempdir().expect("temp dir");
    let run = rig(
        "limit",
        dir.path(),
        "1.5",
        &["kind=limit;start-s=0.5;duration-s=0.2;cable=1;max-n=11.0"],
        &["--mode", "lockstep"],
    );
    accounted(&run.report);
    let window = &run.trace[500..700];
    assert!(window.iter().all(|row| row[8] <= 11.0), "cable 1 capped at 11 N");
    assert!(window.iter().any(|row| row[8] == 11.0), "the cap was reached");
}

#[test]
fn a_killed_controller_restarted_rejoins_the_running_plant_and_the_error_recovers() {
    let dir = tempfile::tempdir().expect("temp dir");
    let Realtime {
        disturbance: d,
        controller: mut c,
        plant: p,
        rig,
        cfg,
    } = start_realtime("kill", dir.path(), "10", false);
    std::thread::sleep(Duration::from_millis(2000));
    c.signal(libc::SIGKILL);
    let killed = c.finish(LONG);
    assert!(!killed.status.success());
    std::thread::sleep(Duration::from_millis(50));
    let c2 = Proc::start("controller-proc", &["--rig", &rig, "--config", &cfg]);
    let (p, c2, d) = (p.finish(LONG), c2.finish(LONG), d.finish(LONG));
    assert!(p.status.success(), "plant: {}", stderr(&p));
    assert!(c2.status.success(), "restarted controller: {}", stderr(&c2));
    assert!(stderr(&c2).contains("bumpless start"), "{}", stderr(&c2));
    assert!(d.status.success());
    let r = report(dir.path());
    accounted(&r);
    assert!(
        r.faults.safe_state_entries >= 1,
        "the watchdog braked while no controller ran"
    );
    // The restarted controller plans its way back to the path (controller.rejoin-s = 1 s)
    // instead of stepping onto it: back under 5 mm within 2 s of the brakes' release.
    assert!(r.faults.recovered, "{:?}", r.faults);
    let rec = r.faults.recovery_s.expect("a fault ended");
    eprintln!("recovery after the restart: {rec:.3} s; faults: {:?}", r.faults);
    assert!(rec > 0.0, "the error left 5 mm and came back: {:?}", r.faults);
    assert!(rec < 2.0, "back under 5 mm within 2 s of the release: {:?}", r.faults);
}

/// A plant-proc stalled by the machine (here: SIGSTOP for 100 ms) is the simulated world
/// pausing: its catch-up ticks each wait for their own tension and apply it (rig.late-plant =
/// "wait"), so the stall counts as misses of the plant's wake-up, not as a controller outage.
#[test]
fn a_stalled_plant_catches_up_with_closed_loop_ticks_not_held_tensions() {
    let dir = tempfile::tempdir().expect("temp dir");
    let Realtime {
        disturbance: d,
        controller: c,
        plant: mut p,
        ..
    } = start_realtime("stall", dir.path(), "4", true);
    std::thread::sleep(Duration::from_millis(2000));
    p.signal(libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(100));
    p.signal(libc::SIGCONT);
    let (p, c, d) = (p.finish(LONG), c.finish(LONG), d.finish(LONG));
    assert!(p.status.success(), "plant: {}", stderr(&p));
    assert!(c.status.success() && d.status.success());
    let r = report(dir.path());
    accounted(&r);
    let trace = read_trace(dir.path());
    // Columns: 12 on_time, 13 applied, 14 published_after_us.
    let stalled: Vec<&Vec<f64>> = trace.iter().filter(|row| row[14] > 50_000.0).collect();
    assert!(
        stalled.len() >= 40,
        "the stall made ticks late: {} of them",
        stalled.len()
    );
    let applied = stalled.iter().filter(|row| row[13] == 1.0).count();
    assert!(
        applied * 10 >= stalled.len() * 9,
        "the late ticks applied their own tensions: {applied} of {}",
        stalled.len()
    );
    assert!(stalled.iter().all(|row| row[12] == 0.0), "a late tick is not on time");
    assert!(r.late_applied >= applied as u64);
    assert!(r.misses_by_cause.get("plant_wakeup").copied().unwrap_or(0) >= stalled.len() as u64);
}

/// A controller-proc the machine stalls (here: SIGSTOP for 15 ms in every 20, to the run's
/// end) answers its backlog when it runs again: its ticks are late, none is lost, not even
/// those of the run's last milliseconds, whose answers the plant waits for after its last
/// tick (plant::DRAIN_NS). With a wait of one budget (0.5 ms) after the run, as before, the
/// run most often ended with the controller stopped and its last ticks counted lost.
/// A stop longer than the controller's 64 states of buffer would lose states for real: the
/// longest is measured and said.
#[test]
fn a_controller_stalled_to_the_end_of_the_run_is_late_but_loses_no_tick() {
    let dir = tempfile::tempdir().expect("temp dir");
    let Realtime {
        disturbance: d,
        controller: mut c,
        plant: mut p,
        ..
    } = start_realtime("cstall", dir.path(), "1", false);
    let (mut stalls, mut longest) = (0, Duration::ZERO);
    while !p.has_ended() {
        let stopped = std::time::Instant::now();
        c.signal(libc::SIGSTOP);
        std::thread::sleep(Duration::from_millis(15));
        c.signal(libc::SIGCONT);
        (stalls, longest) = (stalls + 1, longest.max(stopped.elapsed()));
        std::thread::sleep(Duration::from_millis(5));
    }
    let (p, c, d) = (p.finish(LONG), c.finish(LONG), d.finish(LONG));
    assert!(p.status.success(), "plant: {}", stderr(&p));
    assert!(c.status.success(), "controller: {}", stderr(&c));
    assert!(d.status.success(), "disturbance: {}", stderr(&d));
    let r = report(dir.path());
    accounted(&r);
    assert_eq!(r.ticks, 1000);
    assert_eq!(
        r.lost_samples, 0,
        "after {stalls} stalls, the longest {longest:?}: {r:?}"
    );
    assert!(r.late_tensions >= 100, "the stalls made answers late: {r:?}");
    assert_eq!(
        r.latency_us["sensor_to_actuator"].count, 1000,
        "every tick's answer came"
    );
}

#[test]
fn a_killed_plant_is_noticed_by_the_controller_within_its_stale_time() {
    let dir = tempfile::tempdir().expect("temp dir");
    let rig = unique_rig("plantkill");
    let out = dir.path().to_str().expect("utf-8");
    let mut d = Proc::start("disturbance-proc", &["--rig", &rig]);
    // Counted from the start too: long enough for the plant to start on a loaded machine.
    let c = Proc::start("controller-proc", &["--rig", &rig, "--stale-exit-ms", "2000"]);
    let mut p = Proc::start("plant-proc", &["--rig", &rig, "--duration", "30", "--out", out]);
    std::thread::sleep(Duration::from_millis(1500));
    p.signal(libc::SIGKILL);
    let _ = p.finish(LONG);
    let started = std::time::Instant::now();
    let c = c.finish(LONG);
    assert!(
        started.elapsed() < Duration::from_secs(5),
        "noticed in {:?}",
        started.elapsed()
    );
    assert!(!c.status.success());
    assert!(
        stderr(&c).contains("no state from plant-proc for 2000 ms"),
        "{}",
        stderr(&c)
    );
    d.signal(libc::SIGINT);
    let _ = d.finish(LONG);
}

#[test]
fn a_controller_whose_plant_never_comes_exits_within_its_stale_time() {
    let rig = unique_rig("noplant");
    let started = std::time::Instant::now();
    let c = Proc::start("controller-proc", &["--rig", &rig, "--stale-exit-ms", "300"]).finish(LONG);
    assert_eq!(c.status.code(), Some(1), "{}", stderr(&c));
    assert!(
        stderr(&c).contains("for 300 ms since the start: no plant-proc"),
        "{}",
        stderr(&c)
    );
    assert!(started.elapsed() < Duration::from_secs(30), "{:?}", started.elapsed());
}

#[test]
fn a_bad_fault_is_refused_by_name_with_exit_code_2() {
    let dir = tempfile::tempdir().expect("temp dir");
    let file = dir.path().join("faults.toml");
    std::fs::write(&file, "[[fault]]\nkind = \"drop\"\nstart-s = 1.0\nprobability = 1.5\n").expect("write");
    let o = run("disturbance-proc", &["--faults", file.to_str().expect("utf-8")]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("fault[0].probability = 1.5"), "{}", stderr(&o));
    let o = run("disturbance-proc", &["--fault", "kind=wobble;start-s=1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("kind = \"wobble\": unknown"), "{}", stderr(&o));
    let o = run("disturbance-proc", &["--fault", "kind=drop;start-s"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("not key=value"), "{}", stderr(&o));
}
