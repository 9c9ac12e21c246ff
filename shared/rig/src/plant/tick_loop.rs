//! The plant loop's ticks: the clock and the transport around what sits in the slot. Each
//! tick it lets the slot prepare (a simulation takes its measurement ahead of the schedule),
//! wakes at its schedule, has the slot measure, publishes the state, waits for that
//! tick's tension until the budget, hands what arrived to the slot (which sorts it, holds the
//! last good tension on a miss, brakes and actuates), and keeps the transport's books (latency
//! per stage, misses, losses). docs/ipc.md states the timing contract this implements.

use super::ports::Ports;
use super::slot::{Measured, Slot};
use super::{PlantOptions, PlantRun};
use crate::clock::{monotonic_ns, wait_readable_until_ns, wait_until_ns};
use crate::convert;
use crate::intervals::{IntervalLog, Totals};
use crate::misses::MissBook;
use crate::polling::PollBooks;
use crate::recording::Tap;
use crate::report::{PollReport, RunReport, TraceRow};
use crate::{Mode, RigError};
use cdpr_config::{LatePlant, Wait};
use cdpr_ipc::samples::{STATE_BRAKED, STATE_END, StateSample, TENSION_OK, TensionSample};
use cdpr_latency::{Stage, StageHistograms};
use cdpr_model::plant_side::Receipt;
use cdpr_model::tick::TensionCommand;
use cdpr_record::frame::{Entry, TickRecord};
use std::sync::atomic::{AtomicBool, Ordering};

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

/// The tick's own tension, as it arrived.
#[derive(Clone, Copy)]
struct Arrived {
    sample: TensionSample,
    command: TensionCommand,
    arrival_ns: u64,
}

/// The loop in progress: what is in the slot, the ports, the clock and the transport's books.
pub(super) struct PlantLoop<'a, S: Slot> {
    opts: &'a PlantOptions,
    ports: Ports,
    tension_fd: i32,
    slot: S,
    /// Ticks, misses, late, rejected and states missed, as the interval logs report them.
    n: Totals,
    on_time: u64,
    late_applied: u64,
    malformed_definitions: u64,
    /// Definitions not newer than the one in use (`seq` not greater), ignored.
    stale_definitions: u64,
    /// The `seq` of the definition in use.
    definition_seq: Option<u64>,
    book: MissBook,
    histograms: StageBooks,
    trace: Vec<TraceRow>,
    /// The recorder's queue, when the run is recorded.
    tap: Option<Tap>,
    warnings: Vec<String>,
    t0: u64,
    period_ns: u64,
    budget_ns: u64,
    spin_ns: u64,
    lockstep_wait_ns: u64,
    /// `rig.wait = "spin"`: how long the plant polls for its tension after sending the state,
    /// ns (None: it waits on the event).
    poll_ns: Option<u64>,
    polls: PollBooks,
    /// The last tension was caught by polling: its notification is drained after the tick.
    drain: bool,
    /// The machine's CPU times at the run's start (the steal time's first reading).
    cpu_start: Option<crate::host::CpuTimes>,
}

impl<'a, S: Slot> PlantLoop<'a, S> {
    /// The loop of a run that starts two periods from now; `tension_fd` is the tension
    /// listener's descriptor (polled, never closed).
    pub fn new(
        opts: &'a PlantOptions,
        ports: Ports,
        tension_fd: i32,
        slot: S,
        tap: Option<Tap>,
        warnings: Vec<String>,
        definition_seq: Option<u64>,
    ) -> Result<Self, RigError> {
        let period_ns = (opts.period_s * 1e9).round() as u64;
        let t0 = monotonic_ns() + 2 * period_ns;
        Ok(PlantLoop {
            opts,
            ports,
            tension_fd,
            slot,
            n: Totals::default(),
            on_time: 0,
            late_applied: 0,
            malformed_definitions: 0,
            stale_definitions: 0,
            definition_seq,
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
            budget_ns: (opts.rig.budget_us(opts.period_s) * 1e3).round() as u64,
            spin_ns: (opts.rig.spin_us(opts.period_s) * 1e3).round() as u64,
            lockstep_wait_ns: (opts.rig.lockstep_timeout_s * 1e9) as u64,
            poll_ns: (opts.rig.wait == Wait::Spin).then(|| (opts.rig.poll_us(opts.period_s) * 1e3).round() as u64),
            polls: PollBooks::default(),
            drain: false,
            cpu_start: crate::host::CpuTimes::now(),
        })
    }

    /// Ticks until the run's length, `stop`, a stop request of another process or the slot's
    /// failure; then ends the run.
    pub fn run(mut self, stop: &AtomicBool) -> Result<(PlantRun, Option<Tap>), RigError> {
        let mut stopped_early = false;
        for k in 0..self.opts.ticks {
            if stop.load(Ordering::Relaxed) || self.ports.stop_line.requested() {
                stopped_early = true;
                break;
            }
            if !self.tick(k)? {
                stopped_early = true;
                break;
            }
        }
        self.finish(stopped_early)
    }

    /// One tick k; `Ok(false)` when the run cannot go on (the slot failed).
    fn tick(&mut self, k: u64) -> Result<bool, RigError> {
        self.take_definitions()?;
        self.histograms.tick = [None; 7];
        self.slot.prepare(k);
        let scheduled = self.wake(k);
        let measured = self.slot.sense(k);
        let (sent, shown) = self.publish(&measured, scheduled)?;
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
        let (got, answered) = self.await_tension(k, sent, wait_until)?;
        self.book_arrival(k, scheduled, sent, plant_late, got, answered)?;
        let command = got.map(|g| g.command);
        // A late tick that waited had its chance: only one that held is excused.
        let out = self.slot.actuate(k, command, plant_late && !wait_when_late);
        if let Some(tap) = &mut self.tap {
            tap.push(Entry::Tick(TickRecord {
                position_m: out.position_m,
                velocity_m_s: out.velocity_m_s,
                reference_m: out.reference_m,
                shown,
                answer: got.map(|g| g.sample),
                applied_n: out.applied_n,
                latency_ns: self.histograms.tick,
                deadline_miss: realtime && (got.is_none() || plant_late),
                deadline_misses: self.n.misses,
                braked: measured.state.braked,
                faults: out.faults,
            }));
            if let Some(b) = self.slot.bus_record(k) {
                tap.push(Entry::Bus(b));
            }
        }
        if self.opts.trace {
            self.trace.push(TraceRow {
                tick: k,
                position_m: out.position_m,
                reference_m: out.reference_m,
                force_n: out.force_n,
                tensions_n: out.applied_n,
                gains_version: out.gains_version,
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
        if std::mem::take(&mut self.drain) {
            // Off the path: the tick's tension is applied.
            let _ = self.ports.tension_listener.try_wait(|_| {});
        }
        Ok(true)
    }

    /// A definition that arrived mid-run applies from this tick.
    fn take_definitions(&mut self) -> Result<(), RigError> {
        while let Some(d) = self.ports.next_definition() {
            if self.definition_seq.is_some_and(|seq| d.seq <= seq) {
                // A repeat (the history delivered again) or one from the past.
                self.stale_definitions += 1;
            } else if self.slot.define(&d) {
                self.definition_seq = Some(d.seq);
            } else {
                self.malformed_definitions += 1;
            }
        }
        Ok(())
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
    fn publish(&mut self, m: &Measured, scheduled: u64) -> Result<(u64, StateSample), RigError> {
        let s = &m.state;
        let sent = monotonic_ns();
        let sample = StateSample {
            tick: s.tick,
            scheduled_ns: scheduled,
            sent_ns: sent,
            flags: if s.braked { STATE_BRAKED } else { 0 },
            t_s: s.t_s,
            period_s: self.opts.period_s,
            position_m: s.position_m.into(),
            velocity_m_s: s.velocity_m_s.into(),
            cable_lengths_m: m.cable_lengths_m,
            cable_rates_m_s: m.cable_rates_m_s,
        };
        match self.poll_ns {
            // Polling: the notification waits for the poll's end (`await_tension`).
            Some(_) => self.ports.send_quietly(sample)?,
            None => self.ports.send(sample)?,
        }
        Ok((sent, sample))
    }

    /// Takes tension samples until tick k's arrives (applied, refused or dropped: answered) or
    /// `wait_until` passes; the tick's own valid one is returned.
    fn await_tension(&mut self, k: u64, sent: u64, wait_until: u64) -> Result<(Option<Arrived>, bool), RigError> {
        let mut got = None;
        let mut answered = false;
        // Polling first, for at most `rig.poll-us`; the state's notification only if the
        // tension did not come in it (a polling controller had the state without it, one
        // asleep on the event is woken now), then the event, as without polling.
        if let Some(poll_ns) = self.poll_ns {
            let ports = &self.ports;
            self.drain = self.polls.poll_until((sent + poll_ns).min(wait_until), || {
                ports.tension_sub.has_samples().unwrap_or(true)
            });
            if !self.drain {
                self.ports.notify_state()?;
            }
        }
        loop {
            while let Some(t) = self.ports.next_tension() {
                let arrival_ns = monotonic_ns();
                self.n.states_missed = self.n.states_missed.max(t.states_missed);
                answered |= t.tick == k;
                let command = convert::command(&t, k, sent);
                match self.slot.receive(k, &command) {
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
                return Ok((got, answered));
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
    fn finish(mut self, stopped_early: bool) -> Result<(PlantRun, Option<Tap>), RigError> {
        let dt = self.opts.period_s;
        self.slot.end();
        let (position_m, velocity_m_s) = self.slot.final_state();
        // Tell the controller (and disturbance-proc) that the run is over.
        let _ = self.ports.send(StateSample {
            tick: self.n.ticks,
            scheduled_ns: 0,
            sent_ns: monotonic_ns(),
            flags: STATE_END,
            t_s: self.n.ticks as f64 * dt,
            period_s: dt,
            position_m,
            velocity_m_s,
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
            while let Some(t) = self.ports.next_tension() {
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
        let (report, bus_histogram) = self.report(stopped_early);
        let run = PlantRun {
            report,
            bus_histogram,
            histograms: self.histograms.all,
            trace: self.trace,
            misses: self.book.log().to_vec(),
        };
        Ok((run, self.tap))
    }

    /// Whether some tick may still be answered: neither applied, late, refused, dropped nor
    /// among the `answered_without` a tension.
    fn awaiting_answers(&self, answered_without: u64) -> bool {
        self.on_time + self.n.late + self.n.rejected + self.slot.dropped() + answered_without < self.n.ticks
    }

    fn report(&mut self, stopped_early: bool) -> (RunReport, Option<hdrhistogram::Histogram<u64>>) {
        let n = self.n;
        // A state the controller never saw is a tick whose tension never came: counted once.
        let received = self.on_time + n.late;
        let lost = n.ticks.saturating_sub(received + self.slot.dropped());
        let mut own = self.slot.report(n.ticks, received, lost);
        if let Some(w) = self.ports.receive_errors.warning() {
            self.warnings.push(w);
        }
        self.warnings.append(&mut own.warnings);
        own.faults.malformed_definitions = self.malformed_definitions;
        let mut latency_us = RunReport::latency(&self.histograms.all);
        if let Some(h) = &own.bus_histogram {
            latency_us.insert(crate::report::BUS_EXCHANGE.to_string(), cdpr_latency::percentiles(h));
        }
        own.faults.stale_definitions = self.stale_definitions;
        let report = RunReport {
            mode: self.opts.mode.name().to_string(),
            period_us: self.opts.period_s * 1e6,
            budget_us: self.opts.rig.budget_us(self.opts.period_s),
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
            latency_us,
            tracking: own.tracking,
            tracking_after_start: own.tracking_after_start,
            negative_tension_steps: own.tension.negative_applied,
            tension: own.tension,
            activity: own.activity,
            estimate: own.estimate,
            faults: own.faults,
            warnings: std::mem::take(&mut self.warnings),
            recording: None,
            launch: None,
            bus: own.bus,
            polling: self
                .poll_ns
                .map(|_| PollReport::of(&self.polls, self.n.ticks * self.period_ns)),
            steal: self
                .cpu_start
                .zip(crate::host::CpuTimes::now())
                .map(|(a, b)| crate::host::StealReport::between(a, b)),
            cpu_s: None,
        };
        (report, own.bus_histogram)
    }
}
