//! plant-proc's loop: owns the clock, publishes the state, waits for that tick's tension until
//! the budget, holds the last good tension on a miss, integrates, applies the disturbance
//! defined by disturbance-proc, and keeps the books (latency per stage, misses, losses,
//! tracking). docs/ipc.md states the timing contract this implements.

use crate::clock::{monotonic_ns, wait_readable_until_ns, wait_until_ns};
use crate::convert;
use crate::intervals::{IntervalLog, Totals};
use crate::latency::{Stage, StageHistograms};
use crate::misses::{Miss, MissBook};
use crate::report::FaultReport;
use crate::report::RunReport;
use crate::{Mode, RigError};
use cdpr_config::RigSection;
use cdpr_ipc::samples::{DisturbanceSample, STATE_BRAKED, STATE_END, StateSample, TENSION_OK, TensionSample};
use cdpr_ipc::services::{self, StopLine, Topic};
use cdpr_model::disturbance::Disturbance;
use cdpr_model::episode::Scenario;
use cdpr_model::fault::{Injector, Schedule};
use cdpr_model::metrics::MetricsAccumulator;
use cdpr_model::realism::{DelayLine, Sensor, Winches};
use cdpr_model::safety::Watchdog;
use cdpr_model::tension::{self, TensionBooks, Tensions};
use cdpr_model::{Vec3, Vec4};
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// What plant-proc runs.
#[derive(Debug, Clone)]
pub struct PlantOptions {
    pub scenario: Scenario,
    pub rig: RigSection,
    pub mode: Mode,
    pub ticks: u64,
    /// Wait for disturbance-proc's definition before the first tick (else: no disturbance
    /// until one arrives).
    pub wait_for_disturbance: bool,
    /// Keep a per-tick trace (preallocated; written after the run).
    pub trace: bool,
    /// Write interval logs (long runs).
    pub intervals: Option<IntervalOptions>,
}

/// Interval logging of a long run (see `rig::intervals`).
#[derive(Debug, Clone)]
pub struct IntervalOptions {
    pub dir: std::path::PathBuf,
    pub seconds: f64,
    /// Print a progress line per interval.
    pub progress: bool,
}

/// Misses logged tick by tick (more are counted, not logged).
pub const MISS_LOG_CAPACITY: usize = 100_000;

/// The run's histograms, and the current interval's when interval logs are kept.
struct Recorder {
    all: StageHistograms,
    interval: Option<IntervalLog>,
}

impl Recorder {
    #[inline]
    fn record(&mut self, stage: Stage, ns: i64) {
        self.all.record(stage, ns);
        if let Some(log) = &mut self.interval {
            log.record(stage, ns);
        }
    }
}

/// One tick of the trace.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceRow {
    pub tick: u64,
    pub position_m: [f64; 3],
    pub force_n: [f64; 3],
    /// The tensions the winches applied in the tick (after actuator faults).
    pub tensions_n: [f64; 4],
    pub gains_version: u64,
    /// The tick's tension arrived within its budget.
    pub on_time: bool,
    /// The tick's own tension was applied (on time, or late while the plant caught up).
    pub applied: bool,
    /// The state's publication after the tick's schedule, microseconds (the plant's lateness).
    pub published_after_us: f64,
}

/// A finished run.
#[derive(Debug)]
pub struct PlantRun {
    pub report: RunReport,
    pub histograms: StageHistograms,
    pub trace: Vec<TraceRow>,
    /// The deadline misses with their causes, in the order they were attributed.
    pub misses: Vec<Miss>,
}

/// Error above which the end-effector counts as not (yet) recovered from a fault, metres.
pub const RECOVERED_BELOW_M: f64 = 5e-3;

/// The time back under [`RECOVERED_BELOW_M`] after each fault's end (a fault window's end, or
/// the brakes' release): the longest is reported.
struct Recovery {
    /// Ends of the scheduled fault windows, in order.
    ends: Vec<f64>,
    next: usize,
    /// The end still waiting for the error to come back under the limit.
    pending: Option<f64>,
    longest: Option<f64>,
}

impl Recovery {
    fn new(schedule: &Schedule) -> Self {
        let mut ends: Vec<f64> = schedule
            .faults
            .iter()
            .map(|f| f.start_s + f.duration_s)
            .filter(|e| e.is_finite())
            .collect();
        ends.sort_by(f64::total_cmp);
        Self {
            ends,
            next: 0,
            pending: None,
            longest: None,
        }
    }

    /// A fault ended at `t_s`, with the error `e` then.
    fn event(&mut self, t_s: f64, e: f64) {
        self.longest = Some(self.longest.unwrap_or(0.0));
        if e > RECOVERED_BELOW_M && self.pending.is_none() {
            self.pending = Some(t_s);
        }
    }

    /// Tick at `t_s` with the error `e`.
    fn tick(&mut self, t_s: f64, e: f64) {
        while self.next < self.ends.len() && self.ends[self.next] <= t_s {
            self.next += 1;
            self.event(t_s, e);
        }
        if let Some(end) = self.pending
            && e <= RECOVERED_BELOW_M
        {
            self.longest = Some(self.longest.unwrap_or(0.0).max(t_s - end));
            self.pending = None;
        }
    }

    /// The longest recovery (to the run's end `end_s` for one that never came), and whether
    /// every fault was recovered from.
    fn finish(&self, end_s: f64) -> (Option<f64>, bool) {
        match self.pending {
            Some(since) => (Some(self.longest.unwrap_or(0.0).max(end_s - since)), false),
            None => (self.longest, true),
        }
    }
}

/// Tension samples kept for a delay fault, by `tick % DELAY_RING`.
const DELAY_RING: usize = cdpr_model::fault::DELAY_MAX_TICKS as usize + 1;

/// Runs the plant until `ticks` are done, `stop` is set, or another process asks to stop.
pub fn run(opts: &PlantOptions, stop: &AtomicBool) -> Result<PlantRun, RigError> {
    let rig = opts.rig.name.as_str();
    let s = &opts.scenario;
    let node = services::node("plant")?;
    let state_service = services::pubsub::<StateSample>(&node, rig, Topic::State)?;
    let tension_service = services::pubsub::<TensionSample>(&node, rig, Topic::Tension)?;
    let state_pub = services::publisher::<StateSample>(&node, rig, Topic::State)?;
    let state_notifier = services::notifier(&node, rig, Topic::State)?;
    let tension_sub = services::subscriber::<TensionSample>(&node, rig, Topic::Tension)?;
    let tension_listener = services::listener(&node, rig, Topic::Tension)?;
    // SAFETY: the descriptor is only polled, never closed, and only while `tension_listener`
    // (which owns it and never changes it) lives: to the end of this function.
    let tension_fd = unsafe { tension_listener.file_descriptor().native_handle() };
    let disturbance_sub = services::subscriber::<DisturbanceSample>(&node, rig, Topic::Disturbance)?;
    let stop_line = StopLine::open(&node, rig)?;
    let mut warnings = Vec::new();
    // Ticks, misses, late, rejected and states missed, as the interval logs report them.
    let mut n = Totals::default();

    // Wait for a controller (and the disturbance definition) before the first tick counts.
    let mut disturbance = Disturbance::None;
    let mut schedule = Schedule::default();
    let mut have_disturbance = false;
    let give_up = monotonic_ns() + (opts.rig.startup_timeout_s * 1e9) as u64;
    loop {
        if stop.load(Ordering::Relaxed) || stop_line.requested() {
            return Err(RigError::Peer("stopped before the first tick".into()));
        }
        while let Ok(Some(d)) = disturbance_sub.receive() {
            match (convert::disturbance(d.payload()), convert::schedule(d.payload())) {
                (Some(v), Some(f)) => (disturbance, schedule, have_disturbance) = (v, f, true),
                _ => warnings.push("refused a malformed disturbance definition".into()),
            }
        }
        let controller = tension_service.dynamic_config().number_of_publishers() > 0
            && state_service.dynamic_config().number_of_subscribers() > 0;
        if controller && (have_disturbance || !opts.wait_for_disturbance) {
            break;
        }
        if monotonic_ns() > give_up {
            let missing = if controller {
                format!(
                    "no disturbance definition on {}: start disturbance-proc with the same rig name",
                    Topic::Disturbance.name(rig)
                )
            } else {
                format!(
                    "no controller on {}: start controller-proc with the same rig name",
                    Topic::Tension.name(rig)
                )
            };
            return Err(RigError::Timeout(format!(
                "{missing} (waited {} s)",
                opts.rig.startup_timeout_s
            )));
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    state_pub
        .update_connections()
        .map_err(|e| RigError::ipc("connecting the state publisher", e))?;

    let dt = s.dt_s;
    let period_ns = (dt * 1e9).round() as u64;
    let budget_ns = (opts.rig.budget_us * 1e3).round() as u64;
    let spin_ns = (opts.rig.spin_us * 1e3).round() as u64;
    let lockstep_wait_ns = (opts.rig.lockstep_timeout_s * 1e9) as u64;
    let mut plant = s.plant();
    let mut book = MissBook::new(if opts.mode == Mode::Realtime {
        MISS_LOG_CAPACITY
    } else {
        0
    });
    let mut metrics = MetricsAccumulator::new(dt);
    let mut trace = Vec::with_capacity(if opts.trace { opts.ticks as usize } else { 0 });
    // Until the first tension arrives, hold the weight (what a winch brake would do).
    let hold_n = s.weight_n();
    let mut tensions = s
        .frame
        .jacobian(&plant.state.position_m)
        .and_then(|j| tension::pseudo_inverse(&j, &hold_n))
        .map_or(Vec4::zeros(), |t| t.tensions_n);
    let mut force = hold_n;
    // The realism (realism.*): the encoders the plant publishes, the loop's delay and the
    // winches' own dynamics, the same code as the offline episode's.
    let mut sensor = Sensor::new(&s.realism, s.frame, plant.state.position_m, dt)
        .unwrap_or_else(|_| Sensor::truth(s.frame, plant.state.position_m));
    let mut loop_delay = DelayLine::new(s.realism.delay_ticks, tensions);
    let mut winch_model = Winches::new(&s.realism, dt, tensions);
    let mut books = TensionBooks::default();
    let mut force_error_n = 0.0;
    let mut last_lengths: Option<Vec4> = None;
    let mut gains_version = 0;
    let (mut on_time, mut negative) = (0u64, 0u64);
    let mut injector = Injector::new(&schedule);
    let mut watchdog = Watchdog::new(&opts.rig.safety(), dt);
    let mut delayed: [Option<TensionSample>; DELAY_RING] = [None; DELAY_RING];
    // The plant's own mass (with the realism's payload); a payload fault scales it.
    let mass_kg = plant.params.mass_kg;
    let slack_negative = opts.rig.negative_tensions == cdpr_config::NegativeTensions::Slack;
    let wait_when_late = opts.rig.late_plant == cdpr_config::LatePlant::Wait;
    let mut late_applied = 0u64;
    let mut faults = FaultReport::new(&schedule);
    let mut recovery = Recovery::new(&schedule);
    let mut stopped_early = false;
    let t0 = monotonic_ns() + 2 * period_ns;
    let mut histograms = Recorder {
        all: StageHistograms::new(),
        interval: match &opts.intervals {
            Some(i) => Some(IntervalLog::start(&i.dir, i.seconds, i.progress, t0)?),
            None => None,
        },
    };

    for k in 0..opts.ticks {
        if stop.load(Ordering::Relaxed) || stop_line.requested() {
            stopped_early = true;
            break;
        }
        while let Ok(Some(d)) = disturbance_sub.receive() {
            match (convert::disturbance(d.payload()), convert::schedule(d.payload())) {
                (Some(v), Some(f)) => (disturbance, injector) = (v, Injector::new(&f)),
                _ => faults.malformed_definitions += 1,
            }
        }
        let scheduled = match opts.mode {
            Mode::Realtime => {
                let at = t0 + k * period_ns;
                let woke = wait_until_ns(at, spin_ns);
                histograms.record(Stage::TimerWakeup, woke as i64 - at.saturating_sub(spin_ns) as i64);
                at
            }
            Mode::Lockstep => monotonic_ns(),
        };
        let woke = monotonic_ns();
        histograms.record(Stage::PlantWakeup, woke as i64 - scheduled as i64);

        let st = plant.state;
        let t_s = k as f64 * dt;
        let faulty = injector.any_active(t_s);
        plant.params.mass_kg = if faulty {
            mass_kg * injector.mass_factor(t_s)
        } else {
            mass_kg
        };
        let (seen_p, seen_v) = if faulty {
            injector.sensed(t_s, st.position_m, st.velocity_m_s)
        } else {
            (st.position_m, st.velocity_m_s)
        };
        // Sensor faults act on what the controller reads: the encoders' lengths when it reads
        // them, else the position and velocity.
        let lengths = sensor.read(if sensor.uses_encoders() {
            &seen_p
        } else {
            &st.position_m
        });
        let rates = match last_lengths {
            // Encoders give rates as their counts' differences.
            Some(last) if sensor.uses_encoders() => (lengths - last) / dt,
            _ => s
                .frame
                .cable_rates(&st.position_m, &st.velocity_m_s)
                .unwrap_or_else(Vec4::zeros),
        };
        last_lengths = Some(lengths);
        let sent = monotonic_ns();
        let sample = StateSample {
            tick: k,
            scheduled_ns: scheduled,
            sent_ns: sent,
            flags: if watchdog.braked() { STATE_BRAKED } else { 0 },
            t_s,
            period_s: dt,
            position_m: seen_p.into(),
            velocity_m_s: seen_v.into(),
            cable_lengths_m: lengths.into(),
            cable_rates_m_s: rates.into(),
        };
        state_pub
            .send_copy(sample)
            .map_err(|e| RigError::ipc("sending state", e))?;
        state_notifier
            .notify()
            .map_err(|e| RigError::ipc("notifying state", e))?;

        // Wait for this tick's tension until the budget (lockstep: until the timeout). A tick
        // the plant itself published past the budget (the machine stalled it) waits one budget
        // from its publication under `rig.late-plant = "wait"`: the simulated world pauses.
        let plant_late = opts.mode == Mode::Realtime && sent > scheduled + budget_ns;
        let wait_until = match opts.mode {
            Mode::Realtime if plant_late && wait_when_late => sent + budget_ns,
            Mode::Realtime => scheduled + budget_ns,
            Mode::Lockstep => sent + lockstep_wait_ns,
        };
        let mut got: Option<(TensionSample, u64)> = None;
        // A sample for this tick arrived (applied, refused or dropped by a fault).
        let mut answered = false;
        loop {
            while let Ok(Some(ts)) = tension_sub.receive() {
                let t = *ts.payload();
                let arrival = monotonic_ns();
                n.states_missed = n.states_missed.max(t.states_missed);
                answered |= t.tick == k;
                if t.tick > k || watchdog.check(&convert::command(&t)).is_err() {
                    n.rejected += 1;
                } else if t.tick == k {
                    if faulty && injector.drops_tension(t_s) {
                        faults.dropped += 1;
                    } else {
                        got = Some((t, arrival));
                    }
                } else {
                    // A late answer to an earlier tick: measured from its own schedule, not applied.
                    n.late += 1;
                    let its_schedule = t0 + t.tick * period_ns;
                    histograms.record(Stage::SensorToActuator, arrival as i64 - its_schedule as i64);
                    book.answered(t.tick, t.received_ns, t.sent_ns, arrival);
                }
            }
            let now = monotonic_ns();
            if answered || now >= wait_until {
                break;
            }
            // Wakes on the controller's notification, or at the deadline to the microsecond
            // (see `clock`: the listener's own timed wait sleeps whole jiffies).
            if wait_readable_until_ns(tension_fd, wait_until) {
                let _ = tension_listener.try_wait(|_| {});
            }
        }
        match got {
            Some((t, arrival)) => {
                if plant_late {
                    // Applied, but past its deadline: a miss of the plant's own wake-up.
                    n.misses += 1;
                    n.late += 1;
                    late_applied += 1;
                    book.missed(k, scheduled, sent, budget_ns);
                } else {
                    on_time += 1;
                }
                histograms.record(Stage::StateTransport, t.received_ns as i64 - sent as i64);
                histograms.record(Stage::ControllerCompute, t.sent_ns as i64 - t.received_ns as i64);
                histograms.record(Stage::TensionTransport, arrival as i64 - t.sent_ns as i64);
                histograms.record(Stage::RoundTrip, arrival as i64 - sent as i64);
                histograms.record(Stage::SensorToActuator, arrival as i64 - scheduled as i64);
            }
            None if opts.mode == Mode::Lockstep && !answered => {
                return Err(RigError::Timeout(format!(
                    "lockstep: no tension for tick {k} within {} s; is controller-proc running on rig {rig:?}?",
                    opts.rig.lockstep_timeout_s
                )));
            }
            None if opts.mode == Mode::Lockstep => {}
            None => {
                n.misses += 1;
                book.missed(k, scheduled, sent, budget_ns);
            }
        }
        // A delay fault hands on the sample of `delay` ticks ago instead of this one.
        let delay = if faulty { injector.delay_ticks(t_s) } else { 0 };
        let applied = if delay == 0 {
            got.map(|g| g.0)
        } else {
            delayed[k as usize % DELAY_RING] = got.map(|g| g.0);
            faults.delayed += u64::from(got.is_some());
            k.checked_sub(u64::from(delay))
                .and_then(|old| delayed[old as usize % DELAY_RING].filter(|t| t.tick == old))
        };
        if let Some(t) = applied {
            tensions = Vec4::from(t.tensions_n);
            force = Vec3::from(t.force_n);
            force_error_n = t.force_error_n;
            gains_version = t.gains_version;
        }
        let was_braked = watchdog.braked();
        // A late tick that waited had its chance: only one that held is excused.
        let braked = watchdog.tick(k, t_s, applied.is_some(), plant_late && !wait_when_late);

        let error = s.trajectory.at(t_s).position_m - st.position_m;
        metrics.push(t_s, &error);
        let e = error.norm();
        faults.max_error_m = faults.max_error_m.max(e);
        recovery.tick(t_s, e);
        let (modelled, slack) = winch_model.step(&loop_delay.push(tensions));
        let mut winches = if faulty {
            injector.actuated(t_s, modelled)
        } else {
            modelled
        };
        if slack_negative && winches.iter().any(|&v| v < 0.0) {
            // A cable cannot push: it goes slack.
            winches = winches.map(|v| v.max(0.0));
            faults.slack_steps += 1;
        }
        if opts.trace {
            trace.push(TraceRow {
                tick: k,
                position_m: st.position_m.into(),
                force_n: force.into(),
                tensions_n: winches.into(),
                gains_version,
                on_time: got.is_some() && !plant_late,
                applied: got.is_some(),
                published_after_us: sent.saturating_sub(scheduled) as f64 * 1e-3,
            });
        }
        if braked {
            // The brakes hold the cable lengths: the end-effector stands still.
            plant.state.velocity_m_s = Vec3::zeros();
        } else {
            if was_braked {
                recovery.event(t_s, e);
            }
            negative += u64::from(winches.iter().any(|&v| v < 0.0));
            let commanded = Tensions {
                tensions_n: tensions,
                any_negative: tensions.iter().any(|&v| v < 0.0),
                force_error_n,
            };
            books.count(&commanded, s.tension_max_n, &winches, slack);
            faults.nan_applied += u64::from(!winches.iter().all(|v| v.is_finite()));
            let mut d = disturbance.at(t_s);
            if faulty {
                d += injector.force_n(t_s);
            }
            if let Err(e) = plant.step(&winches, &d, dt) {
                warnings.push(format!("tick {k}: {e}; run stopped"));
                n.ticks = k + 1;
                stopped_early = true;
                break;
            }
        }
        n.ticks = k + 1;
        if let Some(log) = &mut histograms.interval {
            log.tick(monotonic_ns(), n);
        }
    }
    // Tell the controller (and disturbance-proc) that the run is over.
    let end = StateSample {
        tick: n.ticks,
        scheduled_ns: 0,
        sent_ns: monotonic_ns(),
        flags: STATE_END,
        t_s: n.ticks as f64 * dt,
        period_s: dt,
        position_m: plant.state.position_m.into(),
        velocity_m_s: plant.state.velocity_m_s.into(),
        cable_lengths_m: [0.0; 4],
        cable_rates_m_s: [0.0; 4],
    };
    let _ = state_pub.send_copy(end);
    let _ = state_notifier.notify();
    if stopped_early {
        stop_line.request();
    }

    // Late tensions still in flight get a moment to arrive, so their misses are attributed.
    let drain_until = monotonic_ns() + budget_ns;
    while monotonic_ns() < drain_until && on_time + n.late < n.ticks {
        while let Ok(Some(ts)) = tension_sub.receive() {
            let t = *ts.payload();
            if t.status == TENSION_OK && t.tick < n.ticks {
                n.late += 1;
                book.answered(t.tick, t.received_ns, t.sent_ns, monotonic_ns());
            }
        }
        std::thread::sleep(Duration::from_micros(100));
    }
    book.close();
    // A state the controller never saw is a tick whose tension never came: counted once, here.
    let lost = n.ticks.saturating_sub(on_time + n.late + faults.dropped);
    faults.finish(&watchdog, n.ticks, on_time + n.late, lost + faults.dropped, negative);
    (faults.recovery_s, faults.recovered) = recovery.finish(n.ticks as f64 * dt);
    if let Some(log) = histograms.interval.take() {
        log.finish(monotonic_ns(), n)?;
    }
    let histograms = histograms.all;
    let report = RunReport {
        mode: opts.mode.name(),
        period_us: dt * 1e6,
        budget_us: opts.rig.budget_us,
        ticks: n.ticks,
        lost_samples: lost,
        deadline_misses: n.misses,
        misses_by_cause: book.by_cause(),
        late_tensions: n.late,
        late_applied,
        rejected_tensions: n.rejected,
        stopped_early,
        latency_us: RunReport::latency(&histograms),
        tracking: RunReport::tracking(&metrics.finish()),
        negative_tension_steps: negative,
        tension: books,
        faults,
        warnings,
    };
    Ok(PlantRun {
        report,
        histograms,
        trace,
        misses: book.log().to_vec(),
    })
}
