//! The plant side of one tick, with no clock and no transport: what plant-proc does between
//! its clock and its samples, and what the offline episode and the tuner run in-process.
//!
//! Each tick k (time `t_k = k dt`):
//! 1. [`PlantSide::sense`]: the injected faults of the tick are looked up (a payload fault
//!    changes the simulated mass, sensor faults what the controller is shown), and the state is
//!    read as the controller will see it (the true state, or the encoders' cable lengths);
//! 2. [`PlantSide::receive`], for each tension command that arrives: the watchdog checks its
//!    values, a drop fault may discard it, and it is sorted as this tick's, early or late;
//! 3. [`PlantSide::step`]: a delay fault hands on an older command; the last good command is
//!    held; the watchdog brakes the plant after too long without one and releases it after a
//!    run of good ones; the error against the path is booked (metrics, recovery); the loop's
//!    delay and the winches turn the command into applied tensions, actuator faults and the
//!    negative-tension policy act on them; then the plant is held by its brakes or integrated
//!    with the disturbance of the tick.
//!
//! The time-dependent inputs (the path's position and the disturbance at `t_k`) come in as
//! values, so a tuner computes them once per scenario (`episode::Reference`).
//!
//! The lane tick (batch.rs) repeats the tick's arithmetic for the tuner, operation for operation, in SIMD
//! lanes: a change to what a tick computes must be made there too (its tests compare the two
//! bit for bit).

use crate::activity::{Activity, ActivityAccumulator};
use crate::dynamics::{Plant, PlantError};
use crate::estimation::{EstimateAccumulator, EstimateError};
use crate::fault::{DELAY_MAX_TICKS, Fault, Injector, MAX_FAULTS, Schedule};
use crate::kinematics::{Frame, Jacobian};
use crate::metrics::{Metrics, MetricsAccumulator};
use crate::realism::{self, DelayLine, Sensor, Winches};
use crate::recovery::Recovery;
use crate::safety::{NegativeTensions, Refusal, SafetySettings, Watchdog};
use crate::scenario::Scenario;
use crate::sensing::EstimatorError;
use crate::tension::{TensionBooks, Tensions};
use crate::tick::{StateInput, TensionCommand};
use crate::{Vec3, Vec4};

/// Tension commands kept for a delay fault, by `tick % DELAY_RING`.
const DELAY_RING: usize = DELAY_MAX_TICKS as usize + 1;

/// The time-dependent inputs of tick k.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickInputs {
    /// The path's position at `t_k`, which the error is measured against, metres.
    pub desired_m: Vec3,
    /// The external disturbance at `t_k` (faults' forces are added by the plant side), newtons.
    pub disturbance_n: Vec3,
}

/// Where a tension command that arrived during tick k belongs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Receipt {
    /// Tick k's own, valid: to be applied.
    Accepted,
    /// Refused by the watchdog (counted by reason).
    Refused(Refusal),
    /// Tick k's own, valid, but discarded by a drop fault.
    Dropped,
    /// For a tick not yet published: no controller can answer a state it has not seen.
    Early,
    /// A valid answer to an earlier tick: too late to apply.
    Late,
}

/// Where a command that arrived during tick k belongs, before anything is applied: `Ok` for
/// tick k's own valid first answer (accepted, or dropped by a fault: the caller's to say),
/// else its receipt (early, refused by the watchdog, late, or a second answer: counted).
/// `answered`: the last tick whose answer was taken. Every plant side sorts them so (the
/// simulation's, a bridge's).
#[inline(always)]
pub fn sort(k: u64, command: &TensionCommand, watchdog: &mut Watchdog, answered: Option<u64>) -> Result<(), Receipt> {
    if command.tick > k {
        Err(Receipt::Early)
    } else if let Err(r) = watchdog.check(command) {
        Err(Receipt::Refused(r))
    } else if command.tick < k {
        Err(Receipt::Late)
    } else if answered == Some(k) {
        // The first answer to a tick counts; another cannot replace it.
        watchdog.count(Refusal::Repeated);
        Err(Receipt::Refused(Refusal::Repeated))
    } else {
        Ok(())
    }
}

/// What tick k did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickOutcome {
    /// `P_d - P` at `t_k` (the true error, whatever the controller was shown), metres.
    pub error_m: Vec3,
    /// Its squared norm, m^2.
    pub error2_m2: f64,
    /// The tensions the cables carried during the tick, newtons.
    pub applied_n: Vec4,
    /// The plant was held by its brakes for the step.
    pub braked: bool,
    /// The plant could not be integrated (the end-effector on an anchor); the run ends.
    pub failed: Option<PlantError>,
}

/// The plant side's books of a run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantBooks {
    /// What the applied and commanded tensions did (counted while not braked).
    pub tension: TensionBooks,
    /// Steps whose commanded tensions had a negative one (counted while not braked).
    pub commanded_negative_steps: u64,
    /// Commands a drop fault discarded.
    pub dropped: u64,
    /// Commands a delay fault held back.
    pub delayed: u64,
    /// Steps in which a negative tension was applied as a slack cable by the negative-tension
    /// policy (`rig.negative-tensions = "slack"`).
    pub policy_slack_steps: u64,
    /// Steps in which a non-finite tension reached the integrator.
    pub nan_applied: u64,
    /// The largest squared error norm of the run, m^2.
    pub max_error2_m2: f64,
}

impl PlantBooks {
    /// The largest error norm of the run, metres.
    pub fn max_error_m(&self) -> f64 {
        self.max_error2_m2.sqrt()
    }
}

/// The loop's delay and the winches of a plant that is not the paper's ideal one.
#[derive(Debug, Clone)]
struct Actuation {
    delay: DelayLine,
    winches: Winches,
    /// The tension step commands are rounded to (0: none).
    quantum_n: f64,
}

/// The plant side of the loop (see the module's text).
#[derive(Debug, Clone)]
pub struct PlantSide {
    frame: Frame,
    dt_s: f64,
    tension_max_n: f64,
    plant: Plant,
    /// The plant's own mass (with the realism's payload); a payload fault scales it.
    mass_kg: f64,
    sensor: Sensor,
    publish_lengths: bool,
    /// The tick's encoder lengths (zero unless the controller reads encoders or the lengths are
    /// published), metres, and cable rates (zero unless published), m/s.
    lengths_m: Vec4,
    rates_m_s: Vec4,
    last_lengths: Option<Vec4>,
    /// `None`: the paper's ideal cables (applied as commanded, at once).
    actuation: Option<Actuation>,
    injector: Injector,
    /// Some fault is active in the current tick.
    faulty: bool,
    t_s: f64,
    delayed: [Option<TensionCommand>; DELAY_RING],
    watchdog: Watchdog,
    slack_negative: bool,
    held: TensionCommand,
    /// The last tick whose answer was taken (accepted or dropped).
    answered: Option<u64>,
    books: PlantBooks,
    metrics: MetricsAccumulator,
    /// The metrics after the start: from [`crate::activity::SETTLING_S`] past the ease-in on.
    after_start: MetricsAccumulator,
    after_start_s: f64,
    activity: ActivityAccumulator,
    /// The controller's estimate against the truth.
    estimate: EstimateAccumulator,
    recovery: Recovery,
}

impl PlantSide {
    /// The plant of `scenario` from its initial state, protected by `safety`, with the faults
    /// of `schedule`. Until the first command, the cables hold the weight (what a winch brake
    /// would do).
    pub fn new(scenario: &Scenario, safety: &SafetySettings, schedule: &Schedule) -> Result<Self, EstimatorError> {
        let plant = scenario.plant();
        let start = plant.state.position_m;
        let weight_n = scenario.weight_n();
        let hold_n = scenario.hold_at_start_n();
        let r = &scenario.realism;
        Ok(Self {
            frame: scenario.frame,
            dt_s: scenario.dt_s,
            tension_max_n: scenario.tension_max_n,
            mass_kg: plant.params.mass_kg,
            plant,
            sensor: Sensor::new(r, scenario.frame, start, scenario.dt_s)?,
            publish_lengths: false,
            lengths_m: Vec4::zeros(),
            rates_m_s: Vec4::zeros(),
            last_lengths: None,
            actuation: (!r.actuates_ideally()).then(|| {
                // Winches that take their tension in steps hold the weight in steps too.
                let held_n = scenario.winches_hold_at_start_n();
                Actuation {
                    delay: DelayLine::new(r.delay_ticks, held_n),
                    winches: Winches::new(r, scenario.dt_s, held_n),
                    quantum_n: r.tension_quantum_n,
                }
            }),
            injector: Injector::new(schedule),
            faulty: false,
            t_s: 0.0,
            delayed: [None; DELAY_RING],
            watchdog: Watchdog::new(safety, scenario.dt_s),
            slack_negative: safety.negative_tensions == NegativeTensions::Slack,
            held: TensionCommand {
                tick: 0,
                ok: true,
                stamped: true,
                tensions_n: hold_n,
                force_n: weight_n,
                force_error_n: 0.0,
                gains_version: 0,
                estimated_m: (scenario.initial.position_m, scenario.initial.velocity_m_s),
            },
            answered: None,
            books: PlantBooks::default(),
            metrics: MetricsAccumulator::new(scenario.dt_s),
            after_start: MetricsAccumulator::new(scenario.dt_s),
            after_start_s: scenario.trajectory.ease_in_s + crate::activity::SETTLING_S,
            activity: ActivityAccumulator::new(scenario.dt_s, crate::activity::SETTLING_S),
            estimate: EstimateAccumulator::new(crate::activity::SETTLING_S),
            recovery: Recovery::new(schedule),
        })
    }

    /// This plant side with the cable lengths and rates read every tick, whatever the
    /// controller uses (what plant-proc publishes).
    pub fn publishing_lengths(mut self) -> Self {
        self.publish_lengths = true;
        self
    }

    /// New faults from the next tick on (a definition that arrived mid-run); the recovery
    /// books keep the ends of the first schedule.
    pub fn redefine_faults(&mut self, seed: u64, faults: &[Option<Fault>; MAX_FAULTS]) {
        self.injector = Injector::from_slots(seed, faults);
    }

    /// Step 1 of tick k: the tick's faults, and what the controller is shown.
    #[inline(always)]
    pub fn sense(&mut self, k: u64) -> StateInput {
        let t_s = k as f64 * self.dt_s;
        self.t_s = t_s;
        let st = &self.plant.state;
        let (position_m, velocity_m_s) = (st.position_m, st.velocity_m_s);
        self.faulty = self.injector.any_active(t_s);
        let (seen_p, seen_v) = if self.faulty {
            self.plant.params.mass_kg = self.mass_kg * self.injector.mass_factor(t_s);
            self.injector.sensed(t_s, position_m, velocity_m_s)
        } else {
            self.plant.params.mass_kg = self.mass_kg;
            (position_m, velocity_m_s)
        };
        let encoders = self.sensor.uses_encoders();
        if encoders || self.publish_lengths {
            // Sensor faults act on what the controller reads: the encoders' lengths when it
            // reads them, else the position and velocity.
            let lengths_m = self.sensor.read(if encoders { &seen_p } else { &position_m });
            if self.publish_lengths {
                self.rates_m_s = match self.last_lengths {
                    // Encoders give rates as their counts' differences.
                    Some(last) if encoders => (lengths_m - last) / self.dt_s,
                    _ => self
                        .frame
                        .cable_rates(&position_m, &velocity_m_s)
                        .unwrap_or_else(Vec4::zeros),
                };
                self.last_lengths = Some(lengths_m);
            }
            self.lengths_m = lengths_m;
        }
        StateInput {
            tick: k,
            t_s,
            period_s: self.dt_s,
            braked: self.watchdog.braked(),
            position_m: seen_p,
            velocity_m_s: seen_v,
            lengths_m: self.lengths_m,
            exact: !self.faulty && !encoders,
        }
    }

    /// Step 2 of tick k, for each command that arrives: where it belongs.
    #[inline(always)]
    pub fn receive(&mut self, k: u64, command: &TensionCommand) -> Receipt {
        if let Err(r) = sort(k, command, &mut self.watchdog, self.answered) {
            r
        } else if self.faulty && self.injector.drops_tension(self.t_s) {
            self.answered = Some(k);
            self.books.dropped += 1;
            Receipt::Dropped
        } else {
            self.answered = Some(k);
            Receipt::Accepted
        }
    }

    /// Step 3 of tick k with the command [`PlantSide::receive`] accepted for it (`None`: none
    /// came, or none in time). `excused`: the plant itself was too late for the tick to be held
    /// against the controller (the watchdog does not count it). `jacobian_at_truth`: the cable
    /// Jacobian at the true position, if the caller has it (the offline controller's, when it
    /// was shown the exact state), which saves computing it again.
    #[inline(never)]
    pub fn step(
        &mut self,
        k: u64,
        accepted: Option<TensionCommand>,
        excused: bool,
        inputs: &TickInputs,
        jacobian_at_truth: Option<&Jacobian>,
    ) -> TickOutcome {
        let t_s = self.t_s;
        let applied = match if self.faulty { self.injector.delay_ticks(t_s) } else { 0 } {
            0 => accepted,
            delay => {
                // A delay fault hands on the command of `delay` ticks ago instead of this one.
                self.delayed[k as usize % DELAY_RING] = accepted;
                self.books.delayed += u64::from(accepted.is_some());
                k.checked_sub(u64::from(delay))
                    .and_then(|old| self.delayed[old as usize % DELAY_RING].filter(|t| t.tick == old))
            }
        };
        let (commanded, force_error_n, force_n) = match &applied {
            Some(t) => (t.tensions_n, t.force_error_n, t.force_n),
            None => (self.held.tensions_n, self.held.force_error_n, self.held.force_n),
        };
        let was_braked = self.watchdog.braked();
        let braked = self.watchdog.tick(k, t_s, applied.is_some(), excused);

        let position_m = self.plant.state.position_m;
        if let Some(c) = accepted.as_ref().filter(|c| c.ok) {
            let (p, v) = &c.estimated_m;
            self.estimate
                .push(t_s, (p, v), (&position_m, &self.plant.state.velocity_m_s));
        }
        let error_m = inputs.desired_m - position_m;
        self.metrics.push(t_s, &error_m);
        if t_s >= self.after_start_s {
            self.after_start.push(t_s, &error_m);
        }
        let error2_m2 = error_m.norm_squared();
        self.books.max_error2_m2 = self.books.max_error2_m2.max(error2_m2);
        self.recovery.tick(t_s, error2_m2);

        let (modelled, slack) = match &mut self.actuation {
            None => (commanded, false),
            Some(a) if a.quantum_n > 0.0 => {
                let q = a.quantum_n;
                a.winches
                    .step(&a.delay.push(commanded.map(|t| realism::quantised(t, q))))
            }
            Some(a) => a.winches.step(&a.delay.push(commanded)),
        };
        let mut applied_n = if self.faulty {
            self.injector.actuated(t_s, modelled)
        } else {
            modelled
        };
        if self.slack_negative && applied_n.iter().any(|&v| v < 0.0) {
            // A cable cannot push: it goes slack.
            applied_n = applied_n.map(|v| v.max(0.0));
            self.books.policy_slack_steps += 1;
        }
        self.activity.push(t_s, &commanded, &applied_n, &force_n);
        let mut failed = None;
        if braked {
            // The brakes hold the cable lengths: the end-effector stands still.
            self.plant.state.velocity_m_s = Vec3::zeros();
        } else {
            if was_braked {
                self.recovery.fault_ended(t_s, error2_m2);
            }
            let any_negative = crate::tension::lowest(&commanded.into()) < 0.0;
            self.books.commanded_negative_steps += u64::from(any_negative);
            let tensions = Tensions {
                tensions_n: commanded,
                any_negative,
                force_error_n,
            };
            self.books
                .tension
                .count(&tensions, self.tension_max_n, &applied_n, slack);
            // `v * 0` is NaN exactly for a value that is not finite: one sum tells for all four.
            self.books.nan_applied += u64::from((applied_n * 0.0).sum().is_nan());
            let mut d = inputs.disturbance_n;
            if self.faulty {
                d += self.injector.force_n(t_s);
            }
            let stepped = match jacobian_at_truth {
                Some(j) => self.plant.step_from(j, &applied_n, &d, self.dt_s),
                None => self.plant.step(&applied_n, &d, self.dt_s),
            };
            failed = stepped.err();
        }
        if let Some(t) = applied {
            self.held = t;
        }
        TickOutcome {
            error_m,
            error2_m2,
            applied_n,
            braked,
            failed,
        }
    }

    /// The encoders' cable lengths of the tick (zero unless the controller reads encoders or
    /// the lengths are published), metres.
    pub fn lengths_m(&self) -> &Vec4 {
        &self.lengths_m
    }

    /// The cable rates of the tick (zero unless published), m/s.
    pub fn rates_m_s(&self) -> &Vec4 {
        &self.rates_m_s
    }

    /// The command the plant holds: the last good one.
    pub fn held(&self) -> &TensionCommand {
        &self.held
    }

    /// The plant (its state, its parameters).
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The fault kinds acting in the current tick (bit i: [`crate::fault::KINDS`]`[i]`).
    pub fn active_faults(&self) -> u16 {
        if self.faulty {
            self.injector.active_kinds(self.t_s)
        } else {
            0
        }
    }

    pub fn braked(&self) -> bool {
        self.watchdog.braked()
    }

    pub fn books(&self) -> &PlantBooks {
        &self.books
    }

    pub fn watchdog(&self) -> &Watchdog {
        &self.watchdog
    }

    /// The tracking metrics over the ticks stepped so far.
    /// The controller's estimate against the truth so far (`crate::estimation`).
    pub fn estimate(&self) -> EstimateError {
        self.estimate.finish()
    }

    /// The tension activity so far (`crate::activity`).
    pub fn activity(&self) -> Activity {
        self.activity.finish()
    }

    /// The metrics after the start (see [`PlantSide::after_start_s`]).
    pub fn metrics_after_start(&self) -> Metrics {
        self.after_start.finish()
    }

    /// From when the metrics after the start count: 1 s past the ease-in.
    pub fn after_start_s(&self) -> f64 {
        self.after_start_s
    }

    pub fn metrics(&self) -> Metrics {
        self.metrics.finish()
    }

    /// The longest recovery from a fault (to `end_s` for one never recovered from), and
    /// whether every fault was recovered from.
    pub fn recovery(&self, end_s: f64) -> (Option<f64>, bool) {
        self.recovery.finish(end_s)
    }
}

#[cfg(test)]
mod tests {
    //! The fault kinds, the watchdog and the way back, through the pure tick: the plant side and
    //! the controller side joined by a `link` that delivers (or loses) each command, as the
    //! rig's transport does, in microseconds instead of process runs.

    use super::*;
    use crate::controller_side::ControllerSide;
    use crate::episode;
    use crate::fault::FaultKind;
    use crate::recovery::RECOVERED_BELOW_M;

    /// A run of `ticks` through both sides; `link(k, command)` is what reaches the plant.
    struct Run {
        plant: PlantSide,
        controller: ControllerSide,
        sensed: Vec<StateInput>,
        outcomes: Vec<TickOutcome>,
        /// The command each tick held.
        held: Vec<TensionCommand>,
        commands: Vec<TensionCommand>,
    }

    fn drive(
        s: &Scenario,
        safety: &SafetySettings,
        faults: &[Fault],
        ticks: u64,
        mut link: impl FnMut(u64, TensionCommand) -> Option<TensionCommand>,
    ) -> Run {
        let schedule = Schedule {
            seed: 5,
            faults: faults.to_vec(),
        };
        let mut r = Run {
            plant: PlantSide::new(s, safety, &schedule).expect("plant side"),
            controller: ControllerSide::new(s).expect("controller side"),
            sensed: Vec::new(),
            outcomes: Vec::new(),
            held: Vec::new(),
            commands: Vec::new(),
        };
        for k in 0..ticks {
            let sensed = r.plant.sense(k);
            let answer = r.controller.step(&sensed, None);
            let version = r.controller.answered_with();
            let command = match answer {
                Ok(c) => TensionCommand::answering(k, &c, version, r.controller.computed_from()),
                Err(_) => TensionCommand {
                    tick: k,
                    ok: false,
                    stamped: true,
                    tensions_n: Vec4::zeros(),
                    force_n: Vec3::zeros(),
                    force_error_n: 0.0,
                    gains_version: version,
                    estimated_m: (Vec3::repeat(f64::NAN), Vec3::repeat(f64::NAN)),
                },
            };
            r.commands.push(command);
            let accepted = link(k, command).filter(|c| r.plant.receive(k, c) == Receipt::Accepted);
            let inputs = TickInputs {
                desired_m: s.trajectory.at(sensed.t_s).position_m,
                disturbance_n: s.disturbance.at(sensed.t_s),
            };
            r.outcomes.push(r.plant.step(k, accepted, false, &inputs, None));
            r.held.push(*r.plant.held());
            r.sensed.push(sensed);
        }
        r
    }

    fn fault(kind: FaultKind, start_s: f64, duration_s: f64) -> Fault {
        Fault {
            kind,
            start_s,
            duration_s,
        }
    }

    fn all(_: u64, c: TensionCommand) -> Option<TensionCommand> {
        Some(c)
    }

    #[test]
    fn the_offline_episode_is_the_pure_tick_driven_without_transport() {
        for s in [Scenario::paper(), Scenario::paper().realistic()] {
            let r = drive(&s, &SafetySettings::UNGUARDED, &[], s.steps, all);
            let o = episode::run(&s, &mut ());
            assert_eq!(r.plant.metrics(), o.metrics, "the episode's metrics, bit for bit");
            assert_eq!(r.plant.books().tension, o.tension);
        }
    }

    #[test]
    fn a_controller_gone_for_100_ms_brakes_the_plant_after_20_ms_and_the_way_back_recovers() {
        let mut s = Scenario::paper().realistic();
        s.steps = 8000;
        // Past the ease-in, where the path moves at full speed.
        let gone = 3000..3100;
        let safety = SafetySettings::default();
        let r = drive(&s, &safety, &[], s.steps, |k, c| (!gone.contains(&k)).then_some(c));
        let w = r.plant.watchdog();
        assert_eq!(w.entry_count, 1, "{:?}", w.entries);
        // Twenty quiet ticks (3000..=3019) brake the plant; ten good ones (3100..=3109) free it.
        assert_eq!(w.entries[0].tick, 3019);
        assert_eq!(w.entries[0].left_tick, Some(3109));
        assert!(r.outcomes[3019..3109].iter().all(|o| o.braked));
        assert!(!r.outcomes[3018].braked && !r.outcomes[3109].braked);
        // The brakes hold the end-effector still while the path moves on.
        assert!(r.sensed[3020..3110].iter().all(|x| x.braked));
        let at = |k: usize| s.trajectory.at(k as f64 * s.dt_s).position_m - r.outcomes[k].error_m;
        for k in 3020..3109 {
            assert!((at(k) - at(3020)).norm() < 1e-12, "tick {k}: {:?}", at(k) - at(3020));
        }
        assert!((r.outcomes[3108].error_m - r.outcomes[3020].error_m).norm() > 0.02);
        // The controller saw the brakes and planned its way back: under 5 mm within 2 s.
        let (recovery_s, recovered) = r.plant.recovery(s.duration_s());
        assert!(recovered && recovery_s.expect("a fault ended") < 2.0, "{recovery_s:?}");
        let back = r.outcomes[3109..]
            .iter()
            .position(|o| o.error2_m2.sqrt() <= RECOVERED_BELOW_M);
        assert!(back.is_some_and(|n| n < 2000), "{back:?}");
    }

    #[test]
    fn without_the_way_back_the_recovery_after_the_same_brake_is_slower() {
        let mut planned = Scenario::paper().realistic();
        planned.steps = 8000;
        let mut stepped = planned;
        stepped.rejoin_s = 0.0;
        let gone = 1700..2200;
        let recovery = |s: &Scenario| {
            let r = drive(s, &SafetySettings::default(), &[], s.steps, |k, c| {
                (!gone.contains(&k)).then_some(c)
            });
            r.plant.recovery(s.duration_s()).0.expect("a fault ended")
        };
        let (a, b) = (recovery(&planned), recovery(&stepped));
        assert!(a < 2.0 && b > a, "way back {a} s, stepping back {b} s");
    }

    #[test]
    fn each_fault_kind_acts_on_what_it_names_and_only_in_its_window() {
        let mut s = Scenario::paper();
        s.steps = 400;
        let window = (0.1, 0.1);
        let (from, to) = (100usize, 200usize);
        let clean = drive(&s, &SafetySettings::UNGUARDED, &[], s.steps, all);
        let run = |kind: FaultKind| {
            drive(
                &s,
                &SafetySettings::UNGUARDED,
                &[fault(kind, window.0, window.1)],
                s.steps,
                all,
            )
        };
        let same_before = |r: &Run| r.outcomes[..from] == clean.outcomes[..from];

        // Forces on the end-effector: the motion changes from the window on.
        for kind in [
            FaultKind::Step {
                force_n: Vec3::new(0.0, 0.0, 20.0),
            },
            FaultKind::Impulse {
                force_n: Vec3::new(30.0, 0.0, 0.0),
            },
            FaultKind::Sinusoid {
                amplitude_n: Vec3::new(0.0, 10.0, 0.0),
                omega_rad_s: 30.0,
            },
            FaultKind::Payload { factor: 2.0 },
        ] {
            let r = run(kind);
            assert!(same_before(&r), "{kind:?}");
            assert_ne!(
                r.outcomes[from + 2].error_m,
                clean.outcomes[from + 2].error_m,
                "{kind:?}"
            );
        }
        let half = drive(
            &s,
            &SafetySettings::UNGUARDED,
            &[fault(FaultKind::Payload { factor: 2.0 }, 0.1, 0.1)],
            150,
            all,
        );
        assert_eq!(
            half.plant.plant().params.mass_kg,
            2.0 * s.plant.mass_kg,
            "the payload fault's mass"
        );
        assert_eq!(
            run(FaultKind::Payload { factor: 2.0 }).plant.plant().params.mass_kg,
            s.plant.mass_kg
        );

        // Sensor faults change what the controller is shown, not the truth at that tick.
        let r = run(FaultKind::Bias {
            bias_m: Vec3::new(0.01, 0.0, 0.0),
        });
        assert!(same_before(&r));
        let shown = r.sensed[from].position_m - (-r.outcomes[from].error_m + s.trajectory.at(0.1).position_m);
        assert!((shown - Vec3::new(0.01, 0.0, 0.0)).norm() < 1e-12, "{shown:?}");
        assert!(r.sensed[to].exact && !r.sensed[from].exact);
        let r = run(FaultKind::Stuck);
        assert!(
            r.sensed[from..to]
                .iter()
                .all(|x| x.position_m == r.sensed[from].position_m)
        );
        let r = run(FaultKind::Noise { sigma_m: 1e-3 });
        assert_ne!(r.sensed[from].position_m, clean.sensed[from].position_m);
        assert_eq!(r.sensed[from - 1], clean.sensed[from - 1]);
        // A NaN state gets no command: refused by the watchdog, and after 20 ms the brakes.
        let r = drive(
            &s,
            &SafetySettings::default(),
            &[fault(FaultKind::Nan, 0.1, 0.1)],
            s.steps,
            all,
        );
        assert!(r.commands[from..to].iter().all(|c| !c.ok));
        assert_eq!(r.plant.watchdog().refusals.no_command, (to - from) as u64);
        assert_eq!(r.plant.watchdog().entries[0].tick, from as u64 + 19);
        assert_eq!(r.plant.books().nan_applied, 0, "nothing non-finite reaches the plant");

        // Link faults: drops lose the command, a delay hands on an older one.
        let r = run(FaultKind::Drop { probability: 1.0 });
        assert_eq!(r.plant.books().dropped, (to - from) as u64);
        assert!(r.held[from..to].iter().all(|h| *h == r.commands[from - 1]));
        let r = run(FaultKind::Delay { ticks: 3 });
        assert_eq!(r.plant.books().delayed, (to - from) as u64);
        for k in from + 3..to {
            assert_eq!(r.held[k], r.commands[k - 3], "tick {k}");
        }

        // Actuator faults: one cable slack, or capped.
        let r = run(FaultKind::Slack { cable: 2 });
        assert!(r.outcomes[from..to].iter().all(|o| o.applied_n[2] == 0.0));
        assert!(r.outcomes[to].applied_n[2] != 0.0);
        let r = run(FaultKind::Limit { cable: 0, max_n: 5.0 });
        assert!(r.outcomes[from..to].iter().all(|o| o.applied_n[0] <= 5.0));
        assert!(
            r.commands[from..to].iter().any(|c| c.tensions_n[0] > 5.0),
            "the cap bites"
        );
    }

    #[test]
    fn refused_and_late_commands_are_sorted_and_a_negative_policy_slackens_cables() {
        let s = Scenario::paper();
        let safety = SafetySettings {
            negative_tensions: NegativeTensions::Slack,
            ..SafetySettings::default()
        };
        let mut p = PlantSide::new(&s, &safety, &Schedule::default()).expect("plant side");
        let _ = p.sense(0);
        let mut c = TensionCommand {
            tick: 0,
            ok: true,
            stamped: true,
            tensions_n: Vec4::new(10.0, -3.0, 12.0, 9.0),
            force_n: Vec3::zeros(),
            force_error_n: 0.0,
            gains_version: 0,
            estimated_m: (Vec3::zeros(), Vec3::zeros()),
        };
        assert_eq!(p.receive(0, &c), Receipt::Accepted);
        assert_eq!(p.receive(0, &TensionCommand { tick: 1, ..c }), Receipt::Early);
        assert_eq!(
            p.receive(
                0,
                &TensionCommand {
                    tensions_n: Vec4::repeat(2000.0),
                    ..c
                }
            ),
            Receipt::Refused(Refusal::OverLimit)
        );
        let inputs = TickInputs {
            desired_m: s.initial.position_m,
            disturbance_n: Vec3::zeros(),
        };
        let out = p.step(0, Some(c), false, &inputs, None);
        assert_eq!(out.applied_n, Vec4::new(10.0, 0.0, 12.0, 9.0));
        assert_eq!(p.books().policy_slack_steps, 1);
        let _ = p.sense(1);
        c.tensions_n = Vec4::repeat(10.0);
        assert_eq!(p.receive(1, &c), Receipt::Late, "tick 0's answer during tick 1");
    }
}
