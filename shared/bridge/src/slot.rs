//! The plant loop's slot as a bus exchange ([`BusSlot`]): per tick one process-data exchange
//! with the drives, then the state sample from their encoders.
//!
//! - **sense(k)**: the outputs of the last decision (controlwords, target torques) are written
//!   into the process image, one exchange goes out and must come back within its deadline
//!   with the working counter of every drive (3 each) and every drive in OP; the inputs give
//!   each drive's statusword, position (unwrapped from its int32), torque and error code; the
//!   counts become cable lengths (the drive file's calibration) and a state sample with the
//!   encoders' lengths and `braked` unless the drives run the controller's tensions. The
//!   phases ([`crate::enable`]) decide the next exchange's outputs.
//! - **receive / actuate**: the rig's watchdog sorts the tensions, as the simulation's does;
//!   the accepted tensions become the next exchange's target torques, rounded to per mille of
//!   the rated torque and clamped to the file's limit (a non-finite one is sent as 0).
//!
//! The exchange's own time (queued to returned: ethercrab, the pump's send and receive, the
//! wire and the drives) is the `bus_exchange` stage of the latency books.

use crate::bus::Bus;
use crate::enable::{Cause, Decision, Enabler, Phase, Seen, Torque};
use crate::startup::{Group, Layout, Started};
use cdpr_ethercat::cia402::DriveState;
use cdpr_ethercat::drives::{Drive, DriveFile};
use cdpr_ipc::samples::DisturbanceSample;
use cdpr_model::fault::Schedule;
use cdpr_model::kinematics::Frame;
use cdpr_model::metrics::MetricsAccumulator;
use cdpr_model::plant_side::Receipt;
use cdpr_model::safety::Watchdog;
use cdpr_model::scenario::Scenario;
use cdpr_model::tick::{StateInput, TensionCommand};
use cdpr_model::trajectory::Path;
use cdpr_model::{Vec3, Vec4};
use cdpr_record::frame::BusRecord;
use cdpr_rig::plant::slot::{Actuated, Measured, Slot, SlotFailure, SlotReport};
use cdpr_rig::report::{BusReport, DriveReport, FaultReport, RunReport};
use std::time::{Duration, Instant};

/// The exchange's deadline: this share of the period in real time (a frame not back by then
/// is lost for the tick), [`LOCKSTEP_DEADLINE`] in lockstep. Each is shorter than ethercrab's
/// own frame timeout ([`crate::bus::STARTUP_PDU`], [`crate::bus::LOCKSTEP_PDU`]), after which
/// it would send the frame again (the start-up's retries): a cyclic exchange is never
/// repeated late. In lockstep the deadline is long: only a bus that does not answer loses a
/// tick, never a bridge kept waiting for the CPU.
pub const DEADLINE_SHARE: f64 = 0.8;
pub const LOCKSTEP_DEADLINE: Duration = Duration::from_millis(900);
/// Exchanges between two AL recovery requests for a drive out of OP.
pub const AL_RECOVERY_EVERY: u64 = 100;
/// How long the drives may take to be enabled before the run.
pub const ENABLE_WITHIN: Duration = Duration::from_secs(5);

/// The drives could not be enabled before the run.
#[derive(Debug, thiserror::Error)]
#[error("the drives could not be enabled: {why}; the drives: {states}")]
pub struct EnableError {
    pub why: String,
    pub states: String,
}

/// How long the end of a run waits for the brakes.
pub const END_WITHIN: Duration = Duration::from_secs(2);

/// An int32 encoder count unwrapped into an i64 (wrap-around at ±2^31 handled).
#[derive(Debug, Clone, Copy, Default)]
pub struct Unwrapped {
    last: Option<i32>,
    value: i64,
}

impl Unwrapped {
    pub fn push(&mut self, raw: i32) -> i64 {
        self.value = match self.last {
            None => i64::from(raw),
            Some(last) => self.value + i64::from(raw.wrapping_sub(last)),
        };
        self.last = Some(raw);
        self.value
    }
}

/// The bus slot's counters (the bus books without the drives').
#[derive(Debug, Clone, Copy, Default)]
struct Counts {
    exchanges: u64,
    lost: u64,
    wkc_mismatches: u64,
    not_op: u64,
    al_recoveries: u64,
    clamped: u64,
    not_finite: u64,
}

/// One drive's books.
#[derive(Debug, Clone, Copy, Default)]
struct DriveBooks {
    states: [u64; 9],
    last_error: u16,
    max_target: i16,
    max_actual: i16,
}

fn state_index(s: Option<DriveState>) -> usize {
    use DriveState::*;
    match s {
        Some(NotReadyToSwitchOn) => 0,
        Some(SwitchOnDisabled) => 1,
        Some(ReadyToSwitchOn) => 2,
        Some(SwitchedOn) => 3,
        Some(OperationEnabled) => 4,
        Some(QuickStopActive) => 5,
        Some(FaultReactionActive) => 6,
        Some(Fault) => 7,
        None => 8,
    }
}

const STATE_NAMES: [&str; 9] = [
    "not ready to switch on",
    "switch on disabled",
    "ready to switch on",
    "switched on",
    "operation enabled",
    "quick stop active",
    "fault reaction active",
    "fault",
    "no state (bad statusword)",
];

/// What a bus slot is made for.
pub struct Setup<'a> {
    pub file: &'a DriveFile,
    /// The robot (frame, mass, path, period) the drives carry.
    pub scenario: &'a Scenario,
    /// The rig's watchdog settings.
    pub safety: &'a cdpr_model::safety::SafetySettings,
    /// Real time (the exchange's deadline is a share of the period) or lockstep.
    pub realtime: bool,
    pub interface: &'a str,
    /// The pcap capture's path, for the report.
    pub capture: Option<String>,
}

/// The plant loop's slot over the bus.
pub struct BusSlot {
    bus: Option<Bus>,
    group: Option<Group>,
    /// The file's drives in bus order, and where their objects sit.
    drives: Vec<Drive>,
    layouts: Vec<Layout>,
    interface: String,
    capture: Option<String>,
    frame: Frame,
    dt_s: f64,
    trajectory: Path,
    weight_n: Vec3,
    deadline: Duration,
    expected_wkc: u16,
    enabler: Enabler,
    decision: Decision,
    watchdog: Watchdog,
    answered: Option<u64>,
    held: TensionCommand,
    /// The controller's tensions by cable, and the pre-load.
    command_n: Vec4,
    preload_n: Vec4,
    /// The target torques sent last, by bus position.
    sent: [i16; 4],
    actual: [i16; 4],
    seen: [Seen; 4],
    counts_unwrapped: [Unwrapped; 4],
    lengths_m: Vec4,
    last_lengths_m: Option<Vec4>,
    rates_m_s: Vec4,
    position_m: Vec3,
    velocity_m_s: Vec3,
    books: Counts,
    /// The last exchange: back at all, its working counter, its round trip (for the
    /// recording).
    last_exchange: (bool, u16, Option<u64>),
    /// It came back whole (the working counter expected, every drive in OP).
    last_ok: bool,
    drive_books: [DriveBooks; 4],
    histogram: hdrhistogram::Histogram<u64>,
    metrics: MetricsAccumulator,
    after_start: MetricsAccumulator,
    after_start_s: f64,
    tick: u64,
    last_recovery: u64,
    /// The bus thread's counters and the capture's frames, kept when the bus is closed.
    closed: Option<(crate::txrx::TxRxCounts, Option<u64>)>,
    /// The phase changes before the run's first tick (numbered by exchange, not by tick).
    events_before_run: usize,
    /// What the start-up had to say (attempts a drive's reply broke).
    start_warnings: Vec<String>,
}

impl BusSlot {
    /// The slot over the drives `started` on `bus`, as `setup` says.
    pub fn new(bus: Bus, started: Started, setup: &Setup) -> Result<Self, EnableError> {
        let Setup {
            file,
            scenario,
            safety,
            realtime,
            interface,
            capture,
        } = setup;
        let realtime = *realtime;
        let n = started.drives.len();
        let dt = scenario.dt_s;
        let start = scenario.initial.position_m;
        let weight_n = scenario.weight_n();
        let preload_n = hold_tensions(&scenario.frame, &start, &weight_n).unwrap_or_else(Vec4::zeros);
        let preload_ticks = (file.bus.preload_ms * 1e-3 / dt).round() as u64;
        let mut slot = BusSlot {
            bus: Some(bus),
            group: Some(started.group),
            drives: started.drives,
            layouts: started.layouts,
            interface: interface.to_string(),
            capture: capture.clone(),
            frame: scenario.frame,
            dt_s: dt,
            trajectory: scenario.trajectory,
            weight_n,
            deadline: if realtime {
                Duration::from_secs_f64(dt * DEADLINE_SHARE)
            } else {
                LOCKSTEP_DEADLINE
            },
            expected_wkc: 3 * n as u16,
            enabler: Enabler::new(
                n,
                preload_ticks,
                (file.bus.watchdog_ms * 1e-3 / dt).round() as u32,
                file.bus.on_fault,
            ),
            decision: Decision {
                controlwords: [0; 4],
                torque: Torque::Preload,
                braked: true,
            },
            watchdog: Watchdog::new(safety, dt),
            answered: None,
            held: TensionCommand {
                tick: 0,
                ok: true,
                stamped: true,
                tensions_n: preload_n,
                force_n: weight_n,
                force_error_n: 0.0,
                gains_version: 0,
                estimated_m: (start, Vec3::zeros()),
            },
            command_n: preload_n,
            preload_n,
            sent: [0; 4],
            actual: [0; 4],
            seen: [Seen {
                statusword: 0,
                error_code: 0,
            }; 4],
            counts_unwrapped: [Unwrapped::default(); 4],
            last_exchange: (false, 0, None),
            last_ok: false,
            lengths_m: scenario.frame.cable_lengths(&start),
            last_lengths_m: None,
            rates_m_s: Vec4::zeros(),
            position_m: start,
            velocity_m_s: Vec3::zeros(),
            books: Counts::default(),
            drive_books: [DriveBooks::default(); 4],
            histogram: cdpr_latency::histogram(),
            metrics: MetricsAccumulator::new(dt),
            after_start: MetricsAccumulator::new(dt),
            after_start_s: scenario.trajectory.ease_in_s + cdpr_model::activity::SETTLING_S,
            tick: 0,
            last_recovery: 0,
            closed: None,
            events_before_run: 0,
            start_warnings: started.warnings,
        };
        slot.enable()?;
        Ok(slot)
    }

    /// Before the run's first tick: the drives enabled on their pre-load, their brakes open,
    /// one exchange per period, so that tick 0 starts where a simulation starts (the cables
    /// holding the weight). Within [`ENABLE_WITHIN`], else the drive that did not follow.
    fn enable(&mut self) -> Result<(), EnableError> {
        let period = Duration::from_secs_f64(self.dt_s);
        let began = Instant::now();
        let mut next = began;
        let mut k = 0;
        loop {
            let ok = self.exchange();
            self.update_position();
            self.decision = self.enabler.step(k, &self.seen, ok, false);
            k += 1;
            match self.enabler.phase() {
                Phase::Running => {
                    self.events_before_run = self.enabler.events.len();
                    return Ok(());
                }
                Phase::Holding { cause, .. } | Phase::Ended { cause } => {
                    return Err(EnableError {
                        why: cause.to_string(),
                        states: self.states_text(),
                    });
                }
                _ => {}
            }
            if began.elapsed() > ENABLE_WITHIN {
                return Err(EnableError {
                    why: format!("not every drive reached \"operation enabled\" within {ENABLE_WITHIN:?}"),
                    states: self.states_text(),
                });
            }
            next += period;
            std::thread::sleep(next.saturating_duration_since(Instant::now()));
        }
    }

    fn states_text(&self) -> String {
        self.drives
            .iter()
            .zip(&self.seen)
            .map(|(d, s)| {
                let state = DriveState::from_statusword(s.statusword).map_or("no state", DriveState::name);
                format!(
                    "{}: {state} (statusword {:#06x}, error {:#06x})",
                    d.name, s.statusword, s.error_code
                )
            })
            .collect::<Vec<_>>()
            .join("; ")
    }

    /// The encoders' position (forward kinematics from the last one) and rates.
    fn update_position(&mut self) {
        if let Some(p) = self.frame.forward_kinematics(&self.lengths_m, &self.position_m) {
            self.velocity_m_s = (p - self.position_m) / self.dt_s;
            self.position_m = p;
        }
        self.rates_m_s = match self.last_lengths_m {
            Some(last) => (self.lengths_m - last) / self.dt_s,
            None => Vec4::zeros(),
        };
        self.last_lengths_m = Some(self.lengths_m);
        // The pre-load follows the platform while the drives are not on the controller's
        // tensions (held, starting, pre-loading): a running tick needs no pseudo-inverse.
        if self.decision.torque != Torque::Command
            && let Some(p) = hold_tensions(&self.frame, &self.position_m, &self.weight_n)
        {
            self.preload_n = p;
        }
    }

    /// One process-data exchange with the outputs of the last decision; updates what the
    /// drives show. `true` when it came back whole with every drive in OP.
    fn exchange(&mut self) -> bool {
        let (Some(bus), Some(group)) = (self.bus.as_mut(), self.group.as_ref()) else {
            return false;
        };
        let main = bus.main;
        for (i, sd) in group.iter(main).enumerate().take(4) {
            let (d, l) = (&self.drives[i], &self.layouts[i]);
            let torque = match self.decision.torque {
                Torque::Preload => self.preload_n[d.cable],
                Torque::Command => self.command_n[d.cable],
                Torque::Hold => f64::NAN,
            };
            let pm = if torque.is_nan() && self.decision.torque == Torque::Hold {
                self.sent[i]
            } else {
                if !torque.is_finite() {
                    self.books.not_finite += 1;
                }
                if torque.is_finite() && torque.abs() > d.max_tension_n() {
                    self.books.clamped += 1;
                }
                d.torque_permille(torque)
            };
            self.sent[i] = pm;
            let b = &mut self.drive_books[i];
            b.max_target = b.max_target.max(pm.saturating_abs());
            let mut out = sd.outputs_raw_mut();
            put(&mut out, l.controlword, &self.decision.controlwords[i].to_le_bytes());
            put(&mut out, l.target_torque, &pm.to_le_bytes());
            if let Some(at) = l.max_torque {
                put(&mut out, at, &d.max_torque_permille.to_le_bytes());
            }
            if let Some(at) = l.mode {
                put(&mut out, at, &[cdpr_ethercat::cia402::MODE_CST as u8]);
            }
        }
        self.books.exchanges += 1;
        let began = Instant::now();
        let deadline = began + self.deadline;
        let result = bus.txrx.run_until(group.tx_rx(main), deadline);
        let round_trip_ns = (began.elapsed().as_nanos() as u64).clamp(1, cdpr_latency::MAX_TRACKABLE_NS);
        self.histogram.saturating_record(round_trip_ns);
        let response = match result {
            Some(Ok(r)) => r,
            _ => {
                self.books.lost += 1;
                self.last_exchange = (false, 0, None);
                return false;
            }
        };
        self.last_exchange = (true, response.working_counter, Some(round_trip_ns));
        let mut ok = true;
        if response.working_counter != self.expected_wkc {
            self.books.wkc_mismatches += 1;
            ok = false;
        }
        if !response.all_op() {
            self.books.not_op += 1;
            ok = false;
        }
        if response.working_counter == 0 {
            return false;
        }
        for (i, sd) in group.iter(main).enumerate().take(4) {
            let l = &self.layouts[i];
            let input = sd.inputs_raw();
            let u16_at = |at: usize| input.get(at..at + 2).map_or(0, |b| u16::from_le_bytes([b[0], b[1]]));
            let statusword = u16_at(l.statusword);
            let error_code = l.error_code.map_or(0, u16_at);
            let raw = input
                .get(l.position..l.position + 4)
                .map_or(0, |b| i32::from_le_bytes([b[0], b[1], b[2], b[3]]));
            let torque = l.torque.map_or(0, |at| u16_at(at) as i16);
            drop(input);
            self.seen[i] = Seen { statusword, error_code };
            self.actual[i] = torque;
            let count = self.counts_unwrapped[i].push(raw);
            let d = &self.drives[i];
            self.lengths_m[d.cable] = d.length_m(count);
            let state = DriveState::from_statusword(statusword);
            let b = &mut self.drive_books[i];
            b.states[state_index(state)] += 1;
            b.max_actual = b.max_actual.max(torque.saturating_abs());
            if error_code != 0 {
                b.last_error = error_code;
            }
        }
        ok
    }

    /// Asks every drive not in OP to go back (with the error acknowledged), now and then.
    fn recover_al(&mut self) {
        if self.tick < self.last_recovery + AL_RECOVERY_EVERY {
            return;
        }
        self.last_recovery = self.tick;
        let (Some(bus), Some(group)) = (self.bus.as_mut(), self.group.as_ref()) else {
            return;
        };
        for sd in group.iter(bus.main) {
            let deadline = Instant::now() + Duration::from_millis(20);
            let _ = bus.txrx.run_until(sd.register_write(0x0120u16, 0x0018u16), deadline);
        }
        self.books.al_recoveries += 1;
    }

    fn bus_report(&self) -> BusReport {
        let (counts, captured) = match (&self.bus, self.closed) {
            (Some(b), _) => (b.txrx.counts(), None),
            (None, Some(c)) => c,
            (None, None) => Default::default(),
        };
        let drives = self
            .drives
            .iter()
            .zip(&self.drive_books)
            .map(|(d, b)| DriveReport {
                name: d.name.clone(),
                position: d.position,
                cable: d.cable,
                states: STATE_NAMES
                    .iter()
                    .zip(b.states)
                    .filter(|(_, n)| *n > 0)
                    .map(|(s, n)| (s.to_string(), n))
                    .collect(),
                faults: self.enabler.faults.iter().filter(|f| f.1 == d.position).count() as u64,
                last_error_code: b.last_error,
                max_target_permille: b.max_target,
                max_actual_permille: b.max_actual,
            })
            .collect();
        BusReport {
            interface: self.interface.clone(),
            exchanges: self.books.exchanges,
            lost_exchanges: self.books.lost,
            wkc_mismatches: self.books.wkc_mismatches,
            expected_wkc: self.expected_wkc,
            not_op: self.books.not_op,
            frames_sent: counts.sent,
            frames_returned: counts.received,
            stray_replies: counts.stray,
            frames_ignored: counts.ignored,
            send_errors: counts.send_errors,
            al_recoveries: self.books.al_recoveries,
            torques_clamped: self.books.clamped,
            torques_not_finite: self.books.not_finite,
            drives,
            phases: self
                .enabler
                .events
                .iter()
                .enumerate()
                .map(|(i, e)| {
                    let when = if i < self.events_before_run {
                        "before the run, exchange"
                    } else {
                        "tick"
                    };
                    format!("{when} {}: {}", e.tick, phase_text(&e.phase))
                })
                .collect(),
            faults: self.fault_lines(),
            capture: self.capture.clone(),
            captured_frames: captured,
        }
    }

    fn fault_lines(&self) -> Vec<String> {
        self.enabler
            .faults
            .iter()
            .map(|(tick, position, code)| {
                let name = self.drives.get(*position).map_or("?", |d| d.name.as_str());
                format!("tick {tick}: drive {name} (position {position}) fault, error code {code:#06x}")
            })
            .collect()
    }

    /// The drives' state as the bridge last saw it (tests, the end of a run).
    pub fn phase(&self) -> Phase {
        self.enabler.phase()
    }
}

fn phase_text(p: &Phase) -> String {
    match p {
        Phase::Starting => "starting (drives to switched on, brakes closed)".into(),
        Phase::Preloading { .. } => "pre-loading (enabled on the static tensions, brakes opening)".into(),
        Phase::Running => "running the controller's tensions".into(),
        Phase::Holding { cause, .. } => format!("holding on the brakes: {cause}"),
        Phase::Ended { cause } => format!("held for good: {cause}"),
    }
}

fn put(out: &mut [u8], at: usize, bytes: &[u8]) {
    if let Some(dst) = out.get_mut(at..at + bytes.len()) {
        dst.copy_from_slice(bytes);
    }
}

/// The tensions that hold the weight at `p` (the pre-load).
pub fn hold_tensions(frame: &Frame, p: &Vec3, weight_n: &Vec3) -> Option<Vec4> {
    frame
        .jacobian(p)
        .and_then(|j| cdpr_model::tension::pseudo_inverse(&j, weight_n))
        .map(|t| t.tensions_n)
}

impl Slot for BusSlot {
    fn sense(&mut self, k: u64) -> Measured {
        self.tick = k;
        let ok = self.exchange();
        self.last_ok = ok;
        if !ok && self.books.not_op > 0 {
            self.recover_al();
        }
        self.update_position();
        self.decision = self.enabler.step(k, &self.seen, ok, self.watchdog.braked());
        Measured {
            state: StateInput {
                tick: k,
                t_s: k as f64 * self.dt_s,
                period_s: self.dt_s,
                braked: self.decision.braked,
                exact: false,
                position_m: self.position_m,
                velocity_m_s: self.velocity_m_s,
                lengths_m: self.lengths_m,
            },
            cable_lengths_m: self.lengths_m.into(),
            cable_rates_m_s: self.rates_m_s.into(),
        }
    }

    fn receive(&mut self, k: u64, command: &TensionCommand) -> Receipt {
        match cdpr_model::plant_side::sort(k, command, &mut self.watchdog, self.answered) {
            Err(r) => r,
            Ok(()) => {
                self.answered = Some(k);
                Receipt::Accepted
            }
        }
    }

    fn actuate(&mut self, k: u64, command: Option<TensionCommand>, excused: bool) -> Actuated {
        let t_s = k as f64 * self.dt_s;
        self.watchdog.tick(k, t_s, command.is_some(), excused);
        if let Some(c) = command {
            self.command_n = c.tensions_n;
            self.held = c;
        }
        let reference = self.trajectory.at(t_s).position_m;
        let error = reference - self.position_m;
        self.metrics.push(t_s, &error);
        if t_s >= self.after_start_s {
            self.after_start.push(t_s, &error);
        }
        // The torques sent in this tick's exchange, which an enabled drive applies during the
        // tick (its 0x6077 confirms them an exchange later: the bus books' torques read back).
        let mut applied = [0.0; 4];
        for (i, d) in self.drives.iter().enumerate() {
            let enabled = DriveState::from_statusword(self.seen[i].statusword) == Some(DriveState::OperationEnabled);
            applied[d.cable] = if enabled {
                d.tension_n(self.sent[i]).max(0.0)
            } else {
                0.0
            };
        }
        let failed = match self.enabler.phase() {
            Phase::Ended { cause } if cause != Cause::Stop => Some(SlotFailure::Drives(match cause {
                Cause::DriveFault { .. } => "a drive faulted and the drive file says on_fault = \"end\"",
                Cause::Bus => "the bus failed and the drive file says on_fault = \"end\"",
                Cause::Watchdog => "the rig's watchdog braked and the drive file says on_fault = \"end\"",
                Cause::Stop => "the run ended",
            })),
            _ => None,
        };
        Actuated {
            position_m: self.position_m.into(),
            velocity_m_s: self.velocity_m_s.into(),
            reference_m: reference.into(),
            applied_n: applied,
            force_n: self.held.force_n.into(),
            gains_version: self.held.gains_version,
            faults: 0,
            failed,
        }
    }

    fn define(&mut self, _definition: &DisturbanceSample) -> bool {
        // A bridge has no simulated disturbance: the real (or emulated) world brings its own.
        true
    }

    fn dropped(&self) -> u64 {
        0
    }

    fn final_state(&self) -> ([f64; 3], [f64; 3]) {
        (self.position_m.into(), self.velocity_m_s.into())
    }

    fn end(&mut self) {
        // Quick stop, then wait until every brake holds, one exchange per period.
        self.enabler.stop(self.tick);
        let began = Instant::now();
        let period = Duration::from_secs_f64(self.dt_s);
        let mut held_for = 0;
        while began.elapsed() < END_WITHIN && held_for < 3 {
            self.decision = self.enabler.step(self.tick, &self.seen, true, true);
            let ok = self.exchange();
            held_for = if ok && self.enabler.all_held(&self.seen) {
                held_for + 1
            } else {
                0
            };
            std::thread::sleep(period);
        }
        if held_for < 3 {
            eprintln!(
                "bridge-proc: warning: not every drive showed its brake holding within {END_WITHIN:?} of the end"
            );
        }
        if let (Some(bus), Some(group)) = (self.bus.as_mut(), self.group.take()) {
            let main = bus.main;
            let _ = bus.txrx.run_until(
                async move {
                    let g = group.into_safe_op(main).await?;
                    let g = g.into_pre_op(main).await?;
                    g.into_init(main).await.map(|_| ())
                },
                Instant::now() + END_WITHIN,
            );
        }
        if let Some(bus) = self.bus.take() {
            let counts = bus.txrx.counts();
            let captured = match bus.txrx.finish() {
                Some(Ok(n)) => Some(n),
                Some(Err(e)) => {
                    eprintln!("bridge-proc: warning: the bus capture is incomplete: {e}");
                    None
                }
                None => None,
            };
            self.closed = Some((counts, captured));
        }
    }

    fn bus_record(&self, k: u64) -> Option<BusRecord> {
        let (returned, working_counter, round_trip_ns) = self.last_exchange;
        let n = self.drives.len().min(4);
        let counts = self.bus.as_ref().map(|b| b.txrx.counts()).unwrap_or_default();
        let mut states = [""; 4];
        for (s, seen) in states.iter_mut().zip(&self.seen).take(n) {
            *s = DriveState::from_statusword(seen.statusword).map_or(STATE_NAMES[8], DriveState::name);
        }
        Some(BusRecord {
            tick: k,
            t_s: k as f64 * self.dt_s,
            exchanged: self.last_ok,
            returned,
            working_counter,
            expected_working_counter: self.expected_wkc,
            round_trip_ns,
            exchanges: self.books.exchanges,
            lost_exchanges: self.books.lost,
            wkc_mismatches: self.books.wkc_mismatches,
            not_op: self.books.not_op,
            stray_replies: counts.stray,
            phase: self.enabler.phase().name(),
            drives: n as u8,
            states,
            statusword: self.seen.map(|s| s.statusword),
            error_code: self.seen.map(|s| s.error_code),
            target_permille: self.sent,
            actual_permille: self.actual,
            position_counts: self.counts_unwrapped.map(|u| u.value),
        })
    }

    fn report(&self, ticks: u64, received: u64, lost: u64) -> SlotReport {
        let mut faults = FaultReport::new(&Schedule::default());
        faults.finish(&self.watchdog, ticks, received, lost, 0);
        SlotReport {
            tracking: RunReport::tracking(&self.metrics.finish()),
            tracking_after_start: RunReport::tracking(&self.after_start.finish()),
            tension: Default::default(),
            activity: Default::default(),
            estimate: Default::default(),
            faults,
            bus: Some(self.bus_report()),
            bus_histogram: Some(self.histogram.clone()),
            warnings: self.start_warnings.iter().cloned().chain(self.fault_lines()).collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_encoder_count_is_unwrapped_across_the_int32_limit() {
        let mut u = Unwrapped::default();
        assert_eq!(u.push(i32::MAX - 1), i64::from(i32::MAX) - 1);
        assert_eq!(u.push(i32::MIN + 1), i64::from(i32::MAX) + 2);
        assert_eq!(u.push(i32::MAX), i64::from(i32::MAX));
        let mut down = Unwrapped::default();
        down.push(5);
        assert_eq!(down.push(-3), -3);
    }
}
