//! plant-proc's loop: the clock and the transport around the model's plant side
//! (`cdpr_model::plant_side`, the same tick the offline episode runs). It owns the clock,
//! publishes the state, waits for that tick's tension until the budget, hands what arrived to
//! the plant side (which holds the last good tension on a miss, brakes, integrates, applies the
//! disturbance and the faults defined by disturbance-proc), and keeps the transport's books
//! (latency per stage, misses, losses). docs/ipc.md states the timing contract this implements.

use crate::clock::{monotonic_ns, wait_readable_until_ns, wait_until_ns};
use crate::convert;
use crate::intervals::{IntervalLog, Totals};
use crate::latency::{Stage, StageHistograms};
use crate::misses::{Miss, MissBook};
use crate::report::{FaultReport, RunReport};
use crate::{Mode, RigError};
use cdpr_config::{LatePlant, RigSection};
use cdpr_ipc::samples::{DisturbanceSample, STATE_BRAKED, STATE_END, StateSample, TENSION_OK, TensionSample};
use cdpr_ipc::services::{self, Service, StopLine, Topic};
use cdpr_model::disturbance::Disturbance;
use cdpr_model::fault::Schedule;
use cdpr_model::plant_side::{PlantSide, Receipt, TickInputs};
use cdpr_model::scenario::Scenario;
use cdpr_model::tick::{StateInput, TensionCommand};
use cdpr_record::frame::{Entry, TickRecord};
use cdpr_record::writer::{RecordOptions, RunInfo};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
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
    /// Record the run (an MCAP file and/or the live view).
    pub record: Option<(RecordOptions, RunInfo)>,
}

/// plant-proc's own command-line arguments (beside [`crate::cli::RigArgs`]).
#[derive(Debug, Clone, clap::Args)]
pub struct PlantArgs {
    #[arg(long, value_enum, default_value = "realtime")]
    pub mode: Mode,
    /// Run length in seconds (default: simulation.duration-s).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Run directory for report.json and the .hgrm files.
    #[arg(long, default_value = "runs/latest")]
    pub out: std::path::PathBuf,
    /// Do not wait for disturbance-proc before the first tick.
    #[arg(long)]
    pub no_disturbance_proc: bool,
    /// Also write trace.csv (tick, position, force, tensions, gains version).
    #[arg(long)]
    pub trace: bool,
    /// Also write interval logs every this many seconds into the run directory (one .hlog per
    /// stage, intervals.csv) and print a progress line per interval (for long runs).
    #[arg(long, value_name = "SECONDS")]
    pub intervals: Option<f64>,
    /// Print the report as JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Record the run into this MCAP file (which must not exist): every tick's true and
    /// estimated state, reference, error, tensions, latencies, faults (docs/recording.md).
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<std::path::PathBuf>,
    /// Keep every N-th tick on the recording's per-tick channels (for long soaks).
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub record_every: u64,
    /// Serve the recording's channels live over the Foxglove WebSocket on 127.0.0.1:PORT
    /// (0: any free port, said at the start).
    #[arg(long, value_name = "PORT")]
    pub live: Option<u16>,
}

impl PlantArgs {
    /// What plant-proc runs with these arguments.
    pub fn options(&self, loaded: crate::cli::Loaded) -> Result<PlantOptions, crate::cli::Failure> {
        let crate::cli::Loaded { scenario, rig, config } = loaded;
        if self.record_every == 0 {
            return Err(crate::cli::Failure::usage("--record-every = 0: must be at least 1"));
        }
        let record = if self.record.is_some() || self.live.is_some() {
            let config = config
                .to_toml()
                .map_err(|e| crate::cli::Failure::runtime(e.to_string()))?;
            Some((
                RecordOptions {
                    path: self.record.clone(),
                    live_port: self.live,
                    every: self.record_every,
                },
                RunInfo {
                    rig: rig.name.clone(),
                    mode: self.mode.name().to_string(),
                    period_s: scenario.dt_s,
                    config,
                },
            ))
        } else {
            None
        };
        Ok(PlantOptions {
            record,
            ticks: crate::cli::ticks(self.duration, &scenario)?,
            intervals: self
                .intervals
                .map(|s| IntervalOptions::every(s, &self.out))
                .transpose()?,
            scenario,
            rig,
            mode: self.mode,
            wait_for_disturbance: !self.no_disturbance_proc,
            trace: self.trace,
        })
    }
}

/// Interval logging of a long run (see `rig::intervals`).
#[derive(Debug, Clone)]
pub struct IntervalOptions {
    pub dir: std::path::PathBuf,
    pub seconds: f64,
    /// Print a progress line per interval.
    pub progress: bool,
}

impl IntervalOptions {
    /// Interval logs every `seconds` (at least 0.01 s) into `dir`, with progress lines.
    pub fn every(seconds: f64, dir: &std::path::Path) -> Result<Self, crate::cli::Failure> {
        if !(seconds.is_finite() && seconds >= 0.01) {
            return Err(crate::cli::Failure::usage(format!(
                "--intervals = {seconds}: must be at least 0.01 s"
            )));
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            seconds,
            progress: true,
        })
    }
}

/// Misses logged tick by tick (more are counted, not logged).
pub const MISS_LOG_CAPACITY: usize = 100_000;

/// How long the plant waits, after its last tick, for answers still in flight. A controller
/// the machine stalled (a VM's vCPU taken away for several ms) answers its backlog when it
/// runs again: those ticks are late, not lost. A tick unanswered by then is lost. The wait
/// ends as soon as every tick is accounted for.
pub const DRAIN_NS: u64 = 250_000_000;

/// The run's histograms, the current interval's when interval logs are kept, and the current
/// tick's values (for the recording).
struct StageBooks {
    all: StageHistograms,
    interval: Option<IntervalLog>,
    tick: [Option<i64>; 7],
}

impl StageBooks {
    /// The current tick's `stage`.
    #[inline]
    fn record(&mut self, stage: Stage, ns: i64) {
        self.tick[stage as usize] = Some(ns);
        self.record_earlier(stage, ns);
    }

    /// An earlier tick's `stage` (a late answer).
    #[inline]
    fn record_earlier(&mut self, stage: Stage, ns: i64) {
        self.all.record(stage, ns);
        if let Some(log) = &mut self.interval {
            log.record(stage, ns);
        }
    }
}

impl PlantRun {
    /// Writes the run directory: report.json, one .hgrm per stage, misses.csv, and trace.csv
    /// if `trace` (even a run without ticks gets its header).
    pub fn write(&self, dir: &std::path::Path, dt_s: f64, trace: bool) -> Result<(), RigError> {
        self.report.write(dir, &self.histograms)?;
        crate::report::write_misses(dir, &self.misses, dt_s)?;
        if trace {
            crate::report::write_trace(dir, &self.trace)?;
        }
        Ok(())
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

/// The plant's ends of the rig's services.
struct Ports {
    state_pub: Publisher<Service, StateSample, ()>,
    state_notifier: Notifier<Service>,
    tension_sub: Subscriber<Service, TensionSample, ()>,
    tension_listener: Listener<Service>,
    disturbance_sub: Subscriber<Service, DisturbanceSample, ()>,
    stop_line: StopLine,
    /// Whether a controller is there: someone publishes tensions and subscribes to states.
    controller_present: Box<dyn Fn() -> bool>,
}

impl Ports {
    fn open(rig: &str) -> Result<(Node<Service>, Self), RigError> {
        let node = services::node("plant")?;
        let state_service = services::pubsub::<StateSample>(&node, rig, Topic::State)?;
        let tension_service = services::pubsub::<TensionSample>(&node, rig, Topic::Tension)?;
        let ports = Ports {
            state_pub: services::publisher::<StateSample>(&node, rig, Topic::State)?,
            state_notifier: services::notifier(&node, rig, Topic::State)?,
            tension_sub: services::subscriber::<TensionSample>(&node, rig, Topic::Tension)?,
            tension_listener: services::listener(&node, rig, Topic::Tension)?,
            disturbance_sub: services::subscriber::<DisturbanceSample>(&node, rig, Topic::Disturbance)?,
            stop_line: StopLine::open(&node, rig)?,
            controller_present: Box::new(move || {
                tension_service.dynamic_config().number_of_publishers() > 0
                    && state_service.dynamic_config().number_of_subscribers() > 0
            }),
        };
        Ok((node, ports))
    }

    fn send(&self, sample: StateSample) -> Result<(), RigError> {
        self.state_pub
            .send_copy(sample)
            .map_err(|e| RigError::ipc("sending state", e))?;
        self.state_notifier
            .notify()
            .map_err(|e| RigError::ipc("notifying state", e))?;
        Ok(())
    }
}

/// Waits for a controller (and the disturbance definition) before the first tick counts.
fn wait_for_peers(
    opts: &PlantOptions,
    ports: &Ports,
    stop: &AtomicBool,
    warnings: &mut Vec<String>,
) -> Result<(Disturbance, Schedule), RigError> {
    let rig = opts.rig.name.as_str();
    let mut definition = None;
    let give_up = monotonic_ns() + (opts.rig.startup_timeout_s * 1e9) as u64;
    loop {
        if stop.load(Ordering::Relaxed) || ports.stop_line.requested() {
            return Err(RigError::StoppedBeforeStart);
        }
        while let Ok(Some(d)) = ports.disturbance_sub.receive() {
            match (convert::disturbance(d.payload()), convert::schedule(d.payload())) {
                (Some(v), Some(f)) => definition = Some((v, f)),
                _ => warnings.push("refused a malformed disturbance definition".into()),
            }
        }
        let controller = (ports.controller_present)();
        if controller && (definition.is_some() || !opts.wait_for_disturbance) {
            break;
        }
        if monotonic_ns() > give_up {
            let waited_s = opts.rig.startup_timeout_s;
            return Err(if controller {
                RigError::NoDisturbance {
                    service: Topic::Disturbance.name(rig),
                    waited_s,
                }
            } else {
                RigError::NoController {
                    service: Topic::Tension.name(rig),
                    waited_s,
                }
            });
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    ports
        .state_pub
        .update_connections()
        .map_err(|e| RigError::ipc("connecting the state publisher", e))?;
    Ok(definition.unwrap_or((Disturbance::None, Schedule::default())))
}

/// The tick's own tension, as it arrived.
#[derive(Clone, Copy)]
struct Arrived {
    sample: TensionSample,
    command: TensionCommand,
    arrival_ns: u64,
}

/// The loop in progress: the plant side, the ports, the clock and the transport's books.
struct PlantLoop<'a> {
    opts: &'a PlantOptions,
    ports: Ports,
    tension_fd: i32,
    side: PlantSide,
    disturbance: Disturbance,
    /// The schedule the run started with (the report lists it).
    schedule: Schedule,
    /// Ticks, misses, late, rejected and states missed, as the interval logs report them.
    n: Totals,
    on_time: u64,
    late_applied: u64,
    malformed_definitions: u64,
    book: MissBook,
    histograms: StageBooks,
    trace: Vec<TraceRow>,
    /// The recorder's queue, when the run is recorded.
    tap: Option<crate::recording::Tap>,
    warnings: Vec<String>,
    t0: u64,
    period_ns: u64,
    budget_ns: u64,
    spin_ns: u64,
    lockstep_wait_ns: u64,
}

impl PlantLoop<'_> {
    /// One tick k; `Ok(false)` when the run cannot go on (the plant could not be integrated).
    fn tick(&mut self, k: u64) -> Result<bool, RigError> {
        self.take_definitions();
        self.histograms.tick = [None; 7];
        let scheduled = self.wake(k);
        let sensed = self.side.sense(k);
        let (sent, shown) = self.publish(&sensed, scheduled)?;
        let realtime = self.opts.mode == Mode::Realtime;
        let plant_late = realtime && sent > scheduled + self.budget_ns;
        let wait_when_late = self.opts.rig.late_plant == LatePlant::Wait;
        // Wait for this tick's tension until the budget (lockstep: until the timeout). A tick
        // the plant itself published past the budget (the machine stalled it) waits one budget
        // from its publication under `rig.late-plant = "wait"`: the simulated world pauses.
        let wait_until = match self.opts.mode {
            Mode::Realtime if plant_late && wait_when_late => sent + self.budget_ns,
            Mode::Realtime => scheduled + self.budget_ns,
            Mode::Lockstep => sent + self.lockstep_wait_ns,
        };
        let (got, answered) = self.await_tension(k, wait_until);
        self.book_arrival(k, scheduled, sent, plant_late, got, answered)?;
        let t_s = sensed.t_s;
        let inputs = TickInputs {
            desired_m: self.opts.scenario.trajectory.at(t_s).position_m,
            disturbance_n: self.disturbance.at(t_s),
        };
        let command = got.map(|g| g.command);
        // The trace gives the position the tick started from, with the tick's own tensions.
        let start = self.side.plant().state;
        let position_m = start.position_m;
        // A late tick that waited had its chance: only one that held is excused.
        let out = self.side.step(k, command, plant_late && !wait_when_late, &inputs, None);
        if let Some(tap) = &mut self.tap {
            tap.push(Entry::Tick(TickRecord {
                position_m: position_m.into(),
                velocity_m_s: start.velocity_m_s.into(),
                reference_m: inputs.desired_m.into(),
                shown,
                answer: got.map(|g| g.sample),
                applied_n: out.applied_n.into(),
                latency_ns: self.histograms.tick,
                deadline_miss: realtime && (got.is_none() || plant_late),
                deadline_misses: self.n.misses,
                braked: sensed.braked,
                faults: self.side.active_faults(),
            }));
        }
        if self.opts.trace {
            self.trace.push(TraceRow {
                tick: k,
                position_m: position_m.into(),
                force_n: self.side.held().force_n.into(),
                tensions_n: out.applied_n.into(),
                gains_version: self.side.held().gains_version,
                on_time: got.is_some() && !plant_late,
                applied: got.is_some(),
                published_after_us: sent.saturating_sub(scheduled) as f64 * 1e-3,
            });
        }
        self.n.ticks = k + 1;
        if let Some(e) = out.failed {
            self.warnings.push(format!("tick {k}: {e}; run stopped"));
            return Ok(false);
        }
        if let Some(log) = &mut self.histograms.interval {
            log.tick(monotonic_ns(), self.n);
        }
        Ok(true)
    }

    /// A definition that arrived mid-run applies from this tick, decoded without allocating.
    fn take_definitions(&mut self) {
        while let Ok(Some(d)) = self.ports.disturbance_sub.receive() {
            match (convert::disturbance(d.payload()), convert::fault_slots(d.payload())) {
                (Some(v), Some((seed, faults))) => {
                    self.disturbance = v;
                    self.side.redefine_faults(seed, &faults);
                }
                _ => self.malformed_definitions += 1,
            }
        }
    }

    /// Sleeps until tick k's schedule (realtime) and records the wake-up: the tick's schedule.
    fn wake(&mut self, k: u64) -> u64 {
        let scheduled = match self.opts.mode {
            Mode::Realtime => {
                let at = self.t0 + k * self.period_ns;
                let woke = wait_until_ns(at, self.spin_ns);
                let slept_until = at.saturating_sub(self.spin_ns);
                self.histograms
                    .record(Stage::TimerWakeup, woke as i64 - slept_until as i64);
                at
            }
            Mode::Lockstep => monotonic_ns(),
        };
        let woke = monotonic_ns();
        self.histograms
            .record(Stage::PlantWakeup, woke as i64 - scheduled as i64);
        scheduled
    }

    /// Publishes what the controller is shown of the tick; returns when it was sent, and the
    /// sample.
    fn publish(&mut self, s: &StateInput, scheduled: u64) -> Result<(u64, StateSample), RigError> {
        let sent = monotonic_ns();
        let sample = StateSample {
            tick: s.tick,
            scheduled_ns: scheduled,
            sent_ns: sent,
            flags: if s.braked { STATE_BRAKED } else { 0 },
            t_s: s.t_s,
            period_s: self.opts.scenario.dt_s,
            position_m: s.position_m.into(),
            velocity_m_s: s.velocity_m_s.into(),
            cable_lengths_m: (*self.side.lengths_m()).into(),
            cable_rates_m_s: (*self.side.rates_m_s()).into(),
        };
        self.ports.send(sample)?;
        Ok((sent, sample))
    }

    /// Takes tension samples until tick k's arrives (applied, refused or dropped: answered) or
    /// `wait_until` passes; the tick's own valid one is returned.
    fn await_tension(&mut self, k: u64, wait_until: u64) -> (Option<Arrived>, bool) {
        let mut got = None;
        let mut answered = false;
        loop {
            while let Ok(Some(ts)) = self.ports.tension_sub.receive() {
                let t = *ts.payload();
                let arrival_ns = monotonic_ns();
                self.n.states_missed = self.n.states_missed.max(t.states_missed);
                answered |= t.tick == k;
                let command = convert::command(&t);
                match self.side.receive(k, &command) {
                    Receipt::Accepted => {
                        got = Some(Arrived {
                            sample: t,
                            command,
                            arrival_ns,
                        })
                    }
                    Receipt::Dropped => {}
                    Receipt::Early | Receipt::Refused(_) => self.n.rejected += 1,
                    Receipt::Late => self.book_late(t, arrival_ns),
                }
            }
            if answered || monotonic_ns() >= wait_until {
                return (got, answered);
            }
            self.wait_for_tensions(wait_until);
        }
    }

    /// Sleeps until the controller's notification of a tension sample, or until `until_ns` to
    /// the microsecond (see `clock`: the listener's own timed wait sleeps whole jiffies).
    fn wait_for_tensions(&mut self, until_ns: u64) {
        if wait_readable_until_ns(self.tension_fd, until_ns) {
            let _ = self.ports.tension_listener.try_wait(|_| {});
        }
    }

    /// A late answer to an earlier tick, during the run or drained after it: counted late,
    /// its sensor-to-actuator latency measured from its own tick's schedule, its miss
    /// attributed, and recorded.
    fn book_late(&mut self, t: TensionSample, arrival_ns: u64) {
        self.n.late += 1;
        let its_schedule = self.t0 + t.tick * self.period_ns;
        self.histograms
            .record_earlier(Stage::SensorToActuator, arrival_ns as i64 - its_schedule as i64);
        self.book.answered(t.tick, t.received_ns, t.sent_ns, arrival_ns);
        if let Some(tap) = &mut self.tap {
            tap.push(Entry::Late(t));
        }
    }

    /// The transport's books of tick k: stage latencies, misses, the lockstep timeout.
    fn book_arrival(
        &mut self,
        k: u64,
        scheduled: u64,
        sent: u64,
        plant_late: bool,
        got: Option<Arrived>,
        answered: bool,
    ) -> Result<(), RigError> {
        let lockstep = self.opts.mode == Mode::Lockstep;
        match got {
            Some(Arrived {
                sample: t, arrival_ns, ..
            }) => {
                if plant_late {
                    // Applied, but past its deadline: a miss of the plant's own wake-up.
                    self.n.misses += 1;
                    self.n.late += 1;
                    self.late_applied += 1;
                    self.book.missed(k, scheduled, sent, self.budget_ns);
                } else {
                    self.on_time += 1;
                }
                let h = &mut self.histograms;
                h.record(Stage::StateTransport, t.received_ns as i64 - sent as i64);
                h.record(Stage::ControllerCompute, t.sent_ns as i64 - t.received_ns as i64);
                h.record(Stage::TensionTransport, arrival_ns as i64 - t.sent_ns as i64);
                h.record(Stage::RoundTrip, arrival_ns as i64 - sent as i64);
                h.record(Stage::SensorToActuator, arrival_ns as i64 - scheduled as i64);
            }
            None if lockstep && !answered => {
                return Err(RigError::LockstepTimeout {
                    tick: k,
                    waited_s: self.opts.rig.lockstep_timeout_s,
                    rig: self.opts.rig.name.clone(),
                });
            }
            None if lockstep => {}
            None => {
                self.n.misses += 1;
                self.book.missed(k, scheduled, sent, self.budget_ns);
            }
        }
        Ok(())
    }

    /// Ends the run: tells the peers, lets late tensions still in flight arrive (so their
    /// misses are attributed), and writes the books into the report.
    fn finish(mut self, stopped_early: bool) -> Result<(PlantRun, Option<crate::recording::Tap>), RigError> {
        let dt = self.opts.scenario.dt_s;
        let state = self.side.plant().state;
        // Tell the controller (and disturbance-proc) that the run is over.
        let _ = self.ports.send(StateSample {
            tick: self.n.ticks,
            scheduled_ns: 0,
            sent_ns: monotonic_ns(),
            flags: STATE_END,
            t_s: self.n.ticks as f64 * dt,
            period_s: dt,
            position_m: state.position_m.into(),
            velocity_m_s: state.velocity_m_s.into(),
            cable_lengths_m: [0.0; 4],
            cable_rates_m_s: [0.0; 4],
        });
        if stopped_early {
            self.ports.stop_line.request();
        }
        let drain_until = monotonic_ns() + DRAIN_NS;
        // Answers without tensions (a controller with no command) that came in the drain:
        // not applied, not booked, but answers all the same.
        let mut answered_without = 0;
        loop {
            while let Ok(Some(ts)) = self.ports.tension_sub.receive() {
                let t = *ts.payload();
                if t.tick >= self.n.ticks {
                    continue;
                }
                if t.status == TENSION_OK {
                    self.book_late(t, monotonic_ns());
                } else {
                    answered_without += 1;
                }
            }
            let now = monotonic_ns();
            if !self.awaiting_answers(answered_without) || now >= drain_until {
                break;
            }
            // A peer that forgets to notify is read every millisecond all the same.
            self.wait_for_tensions(drain_until.min(now + 1_000_000));
        }
        self.book.close();
        if let Some(log) = self.histograms.interval.take() {
            log.finish(monotonic_ns(), self.n)?;
        }
        let report = self.report(stopped_early);
        let run = PlantRun {
            report,
            histograms: self.histograms.all,
            trace: self.trace,
            misses: self.book.log().to_vec(),
        };
        Ok((run, self.tap))
    }

    /// Whether some tick may still be answered: neither applied, late, refused, dropped nor
    /// among the `answered_without` a tension.
    fn awaiting_answers(&self, answered_without: u64) -> bool {
        let books = self.side.books();
        self.on_time + self.n.late + self.n.rejected + books.dropped + answered_without < self.n.ticks
    }

    fn report(&mut self, stopped_early: bool) -> RunReport {
        let n = self.n;
        let books = *self.side.books();
        // A state the controller never saw is a tick whose tension never came: counted once.
        let received = self.on_time + n.late;
        let lost = n.ticks.saturating_sub(received + books.dropped);
        let mut faults = FaultReport::new(&self.schedule);
        faults.dropped = books.dropped;
        faults.delayed = books.delayed;
        faults.malformed_definitions = self.malformed_definitions;
        faults.slack_steps = books.policy_slack_steps;
        faults.max_error_m = books.max_error_m();
        faults.nan_applied = books.nan_applied;
        faults.finish(
            self.side.watchdog(),
            n.ticks,
            received,
            lost + books.dropped,
            books.tension.negative_applied,
        );
        (faults.recovery_s, faults.recovered) = self.side.recovery(n.ticks as f64 * self.opts.scenario.dt_s);
        RunReport {
            mode: self.opts.mode.name().to_string(),
            period_us: self.opts.scenario.dt_s * 1e6,
            budget_us: self.opts.rig.budget_us,
            ticks: n.ticks,
            lost_samples: lost,
            deadline_misses: n.misses,
            misses_by_cause: self
                .book
                .by_cause()
                .into_iter()
                .map(|(c, n)| (c.to_string(), n))
                .collect(),
            late_tensions: n.late,
            late_applied: self.late_applied,
            rejected_tensions: n.rejected,
            stopped_early,
            latency_us: RunReport::latency(&self.histograms.all),
            tracking: RunReport::tracking(&self.side.metrics()),
            tracking_after_start: RunReport::tracking(&self.side.metrics_after_start()),
            negative_tension_steps: books.tension.negative_applied,
            tension: books.tension,
            activity: self.side.activity(),
            estimate: self.side.estimate(),
            faults,
            warnings: std::mem::take(&mut self.warnings),
            recording: None,
        }
    }
}

/// Runs the plant until `ticks` are done, `stop` is set, or another process asks to stop.
pub fn run(opts: &PlantOptions, stop: &AtomicBool) -> Result<PlantRun, RigError> {
    let (_node, ports) = Ports::open(&opts.rig.name)?;
    // SAFETY: the descriptor is only polled, never closed, and only while the listener (which
    // owns it and never changes it) lives: as long as the loop that holds both.
    let tension_fd = unsafe { ports.tension_listener.file_descriptor().native_handle() };
    let warnings = Vec::new();
    // The recorder (and the live view) start before the peers, so a viewer can connect first.
    let (tap, recorder) = match &opts.record {
        Some((options, info)) => {
            let (tap, recorder) = crate::recording::start(options, info.clone())?;
            if let Some(port) = recorder.live_port {
                eprintln!("plant-proc: live view on ws://127.0.0.1:{port} (Foxglove: open connection)");
            }
            (Some(tap), Some(recorder))
        }
        None => (None, None),
    };
    let ran = run_loop(opts, stop, ports, tension_fd, warnings, tap);
    let Some(recorder) = recorder else {
        return ran.map(|(run, _)| run);
    };
    // The recording is finished whatever the run's end, so what was recorded is kept.
    let (mut run, tap) = match ran {
        Ok(r) => r,
        Err(e) => {
            recorder.abandon();
            return Err(e);
        }
    };
    let Some(tap) = tap else {
        return Ok(run);
    };
    match recorder.finish(tap) {
        Ok(summary) => run.report.recording = Some(summary.report()),
        Err(e) => run.report.warnings.push(format!("the recording is incomplete: {e}")),
    }
    Ok(run)
}

/// The loop of [`run`], from the wait for the peers to the run's end; the recorder's queue
/// comes back with the run.
fn run_loop(
    opts: &PlantOptions,
    stop: &AtomicBool,
    ports: Ports,
    tension_fd: i32,
    mut warnings: Vec<String>,
    tap: Option<crate::recording::Tap>,
) -> Result<(PlantRun, Option<crate::recording::Tap>), RigError> {
    let (disturbance, schedule) = wait_for_peers(opts, &ports, stop, &mut warnings)?;
    let s = &opts.scenario;
    let side = PlantSide::new(s, &opts.rig.safety(), &schedule)
        .map_err(|source| RigError::Sensor { side: "plant", source })?
        .publishing_lengths();
    let period_ns = (s.dt_s * 1e9).round() as u64;
    let t0 = monotonic_ns() + 2 * period_ns;
    let mut l = PlantLoop {
        opts,
        ports,
        tension_fd,
        side,
        disturbance,
        schedule,
        n: Totals::default(),
        on_time: 0,
        late_applied: 0,
        malformed_definitions: 0,
        book: MissBook::new(if opts.mode == Mode::Realtime {
            MISS_LOG_CAPACITY
        } else {
            0
        }),
        histograms: StageBooks {
            tick: [None; 7],
            all: StageHistograms::new(),
            interval: match &opts.intervals {
                Some(i) => Some(IntervalLog::start(&i.dir, i.seconds, i.progress, t0)?),
                None => None,
            },
        },
        trace: Vec::with_capacity(if opts.trace { opts.ticks as usize } else { 0 }),
        tap,
        warnings,
        t0,
        period_ns,
        budget_ns: (opts.rig.budget_us * 1e3).round() as u64,
        spin_ns: (opts.rig.spin_us * 1e3).round() as u64,
        lockstep_wait_ns: (opts.rig.lockstep_timeout_s * 1e9) as u64,
    };
    let mut stopped_early = false;
    for k in 0..opts.ticks {
        if stop.load(Ordering::Relaxed) || l.ports.stop_line.requested() {
            stopped_early = true;
            break;
        }
        if !l.tick(k)? {
            stopped_early = true;
            break;
        }
    }
    l.finish(stopped_early)
}
