//! The controller side of one tick, with no clock and no transport: what controller-proc does
//! with each state sample, and what the offline episode and the tuner run in-process.
//!
//! For each state (tick k): gaps in the tick numbers are counted as states missed; the state
//! is taken as shown (the true state) or estimated from the encoders' cable lengths (an
//! unreadable length is no state: no command follows); a controller that starts into a running
//! plant joins it bumplessly (its integrator set so that the first command holds the weight)
//! and plans a way back to the path (`crate::rejoin`); while the plant is braked the
//! integrator holds the weight, so the release is bumpless; the control law computes the
//! command; after the tick, gains offered meanwhile take over bumplessly (the integrator reset
//! so that the new gains give, at this state, the force the old ones gave).
//!
//! Events are counted in [`ControllerEvents`], values only: nothing here formats or allocates.
//!
//! The lane tick (batch.rs) repeats the tick's arithmetic for the tuner, operation for operation, in SIMD
//! lanes: a change to what a tick computes must be made there too (its tests compare the two
//! bit for bit).

use crate::admission::{RefusalCounts, StateRefusal, StateRules};
use crate::controller::ControllerSpec;
use crate::gains::{Envelope, GainError, Gains};
use crate::law::{Command, ControlLaw, LawError};
use crate::realism::Sensor;
use crate::scenario::Scenario;
use crate::sensing::{EstimatorError, EstimatorKind};
use crate::tick::StateInput;
use crate::trajectory::Waypoint;
use crate::{Vec3, Vec4};

/// Missed ticks the estimator predicts across (a longer gap is a restart in all but name).
const MAX_PREDICTED_GAP: u64 = 1000;

/// Ticks a controller that joins a moving, unbraked plant estimates before its first command
/// (answered with no command meanwhile): its velocity and the force acting are learnt from
/// the encoders first, so the first command continues the last one. Well within the plant's
/// watchdog (20 ticks at the defaults), which a restart's own gap shares.
pub const JOIN_ESTIMATE_TICKS: u32 = 12;

/// Why pushed gains were refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum GainsRefusal {
    #[error("version 0: it names the configured gains, a push needs a version of its own")]
    VersionZero,
    #[error("version {version}: not newer than version {newest}, already taken (versions increase)")]
    NotNewer { version: u64, newest: u64 },
    #[error(transparent)]
    Values(#[from] GainError),
}

/// How a controller joined a running plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Join {
    pub tick: u64,
    /// Its integrator was set to hold the weight (else it started from zero).
    pub bumpless: bool,
}

/// What the controller side did, counted.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControllerEvents {
    pub commands: u64,
    pub no_command: u64,
    pub states_missed: u64,
    pub gains_applied: u64,
    pub gains_rejected: u64,
    /// The last rejected gains: their version and why (the first bad value, or the version).
    pub last_rejected: Option<(u64, GainsRefusal)>,
    /// The last gains applied: their version and the tick after which they took over.
    pub last_applied: Option<(u64, u64)>,
    /// States refused for a `period_s` other than the controller's period.
    pub wrong_period: u64,
    /// Gain switches the controller could not make bumpless (a zero ki or ko).
    pub switches_not_bumpless: u64,
    /// The join into a running plant, if this controller started into one.
    pub joined: Option<Join>,
    /// Ticks the join spent estimating before its first command (no command in them).
    pub join_estimate_ticks: u64,
    /// States refused by [`ControllerSide::admit`] (or the wire's decoding), by rule
    /// (`crate::admission::RULES`), and the first refusal of each rule with its tick.
    pub refused: RefusalCounts,
    pub first_refused: [Option<(u64, StateRefusal)>; crate::admission::RULES.len()],
}

/// The controller side of the loop (see the module's text).
#[derive(Debug, Clone)]
pub struct ControllerSide {
    law: ControlLaw,
    spec: ControllerSpec,
    sensor: Sensor,
    initial_m: Vec3,
    weight_n: Vec3,
    /// The period the controller's gains and integrator are for, seconds.
    period_s: f64,
    /// Whether a usable (finite) state has been commanded from: until then each state may be
    /// this controller's start, a join if the plant is already running.
    started: bool,
    last_tick: Option<u64>,
    gains_version: u64,
    /// The newest version taken (in use or pending): a push must be newer.
    newest_version: u64,
    /// The gains version the last command was computed with.
    answered_with: u64,
    pending: Option<(u64, Gains)>,
    /// What offered gains must lie within.
    envelope: Envelope,
    /// Where pending gains take over: the last commanded tick's state and force.
    swap_at: Option<SwapPoint>,
    events: ControllerEvents,
    /// The position and velocity the last command was computed from.
    computed_from: (Vec3, Vec3),
    /// The last force commanded (the weight before the first).
    last_force_n: Vec3,
    /// What a state from another process must be to be taken.
    rules: StateRules,
    /// Ticks a join into a moving plant estimates before it commands.
    join_estimate_ticks: u32,
    /// Ticks of the join's estimate still to go (0: none under way).
    estimating: u32,
    /// The join's estimate ended with the last state: this one joins.
    estimating_done: bool,
    /// The controller's model of the mass, kg.
    mass_kg: f64,
}

/// The tick after which pending gains take over, and what the bumpless switch starts from.
#[derive(Debug, Clone, Copy)]
struct SwapPoint {
    tick: u64,
    t_s: f64,
    period_s: f64,
    position_m: Vec3,
    velocity_m_s: Vec3,
    force_n: Vec3,
}

impl ControllerSide {
    /// The controller of `scenario`, its estimator (if it reads encoders) started at the
    /// scenario's initial position, its integrator preloaded if the scenario starts bumplessly.
    pub fn new(scenario: &Scenario) -> Result<Self, EstimatorError> {
        let initial_m = scenario.initial.position_m;
        Ok(Self {
            law: scenario.law(),
            spec: scenario.controller,
            sensor: {
                let sensor = Sensor::new(&scenario.realism, scenario.frame, initial_m, scenario.dt_s)?;
                match scenario.estimator {
                    EstimatorKind::Difference => sensor,
                    EstimatorKind::Kalman { accel_noise_m_s2 } => sensor.with_kalman(
                        accel_noise_m_s2,
                        &scenario.realism,
                        scenario.controller_mass_kg(),
                        scenario.weight_n(),
                        scenario.dt_s,
                    )?,
                }
            },
            initial_m,
            weight_n: scenario.weight_n(),
            period_s: scenario.dt_s,
            started: false,
            last_tick: None,
            gains_version: 0,
            newest_version: 0,
            answered_with: 0,
            pending: None,
            envelope: scenario.gains_envelope,
            swap_at: None,
            events: ControllerEvents::default(),
            computed_from: (initial_m, Vec3::zeros()),
            last_force_n: scenario.weight_n(),
            rules: StateRules::new(
                &scenario.frame,
                scenario.dt_s,
                matches!(scenario.realism.sensing, crate::realism::Sensing::Encoders { .. }),
            ),
            join_estimate_ticks: JOIN_ESTIMATE_TICKS,
            estimating: 0,
            estimating_done: false,
            mass_kg: scenario.controller_mass_kg(),
        })
    }

    /// A join into a moving plant estimates `ticks` before it commands (0: it commands at once
    /// from a velocity of zero and the weight, as before the estimate existed; the figures in
    /// docs/ipc.md compare the two).
    pub fn with_join_estimate(mut self, ticks: u32) -> Self {
        self.join_estimate_ticks = ticks;
        self
    }

    /// Whether a state from another process may be taken ([`crate::admission`]): a refused
    /// one is counted and must not be stepped, so that the controller goes on as if it had
    /// been lost in transit. Only the events change.
    #[inline]
    pub fn admit(&mut self, state: &StateInput) -> Result<(), StateRefusal> {
        let checked = self.rules.check(state, self.last_tick);
        if let Err(r) = checked {
            self.refuse(state.tick, r);
        }
        checked
    }

    /// Counts a state refused at the wire (by `tick`), as [`ControllerSide::admit`] does.
    #[inline]
    pub fn refuse(&mut self, tick: u64, refusal: StateRefusal) {
        let rule = refusal.rule();
        self.events.refused[rule] += 1;
        self.events.no_command += 1;
        self.events.first_refused[rule].get_or_insert((tick, refusal));
    }

    /// The rules [`ControllerSide::admit`] holds states to.
    pub fn rules(&self) -> &StateRules {
        &self.rules
    }

    /// These rules instead (the mutation check switches single rules off).
    pub fn with_rules(mut self, rules: StateRules) -> Self {
        self.rules = rules;
        self
    }

    /// The command for `state`, or why there is none; `path`: the path's waypoint at the
    /// state's time, if the caller has it (a table made once per scenario), else it is
    /// computed. [`ControllerSide::answered_with`] tells the gains version it was computed with.
    #[inline(always)]
    pub fn step(&mut self, state: &StateInput, path: Option<&Waypoint>) -> Result<Command, LawError> {
        if self.swap_at.is_some() {
            // A driver that did not end the last tick: the switch happens now, before this
            // command, as it would have after the last one.
            self.end_tick();
        }
        if let Some(last) = self.last_tick
            && state.tick > last + 1
        {
            let missed = state.tick - last - 1;
            self.events.states_missed += missed;
            // The plant held the last command through the ticks we never saw: the estimator's
            // prediction (a Kalman filter's) spans them too, the first second of them at most.
            for _ in 0..missed.min(MAX_PREDICTED_GAP) {
                self.sensor.commanded(&self.last_force_n);
            }
            // The encoders' next difference spans the ticks not seen.
            self.sensor.missed(missed);
        }
        if (state.period_s - self.period_s).abs() > 1e-9 * self.period_s {
            // Gains and integrator are for one period: a state at another gets no command.
            self.events.wrong_period += 1;
            self.events.no_command += 1;
            // The plant holds the last command: the estimator's prediction goes on.
            self.sensor.commanded(&self.last_force_n);
            self.last_tick = Some(state.tick);
            self.answered_with = self.gains_version;
            return Err(LawError::WrongPeriod {
                period_s: state.period_s,
                expected_s: self.period_s,
            });
        }
        let into_running = !self.started && state.tick > 0;
        self.last_tick = Some(state.tick);
        let (p, v) = self.seen(state, into_running);
        // A join starts from the first usable (finite) state, so a bad first sample does not
        // cost the bumpless start or the way back. Once started, the law checks each state.
        let mut joining = false;
        if !self.started {
            let usable = p.iter().chain(v.iter()).all(|x| x.is_finite());
            self.started = usable;
            if into_running && usable {
                // Into a moving plant, the estimator learns the velocity and the force acting
                // before the first command; a braked one stands still: it joins at once.
                let moving = !state.braked && self.sensor.uses_encoders();
                self.estimating = if moving { self.join_estimate_ticks } else { 0 };
                joining = self.estimating == 0;
            }
        }
        let mut estimated = false;
        if self.estimating > 0 {
            if state.braked {
                // Braked meanwhile: it stands still, the join needs no more estimate.
                self.estimating = 0;
            } else {
                return self.estimate_before_joining(p, v);
            }
            joining = true;
        } else if self.estimating_done {
            self.estimating_done = false;
            joining = true;
            estimated = !state.braked;
        }
        if state.braked || joining {
            // The force to start from: what acts now (learnt while estimating), else the weight.
            let hold_n = if estimated {
                // What the path asks for here: the weight and the mass times the path's
                // acceleration. The force that acts (the last controller's, which the plant
                // holds) is not in the samples; twelve encoder fits give its acceleration only
                // to metres per second squared, worse than this prior (docs/ipc.md, "Joining").
                let path_n = self.weight_n + self.law.trajectory.at(state.t_s).acceleration_m_s2 * self.mass_kg;
                self.sensor.join_at(&path_n);
                self.last_force_n = path_n;
                path_n
            } else {
                self.weight_n
            };
            // By value: references would keep the state in memory.
            self.hold_and_rejoin(state.tick, state.t_s, state.period_s, p, v, hold_n, joining);
        }
        let command = self.law.step_on(state.t_s, path, &p, &v, state.period_s);
        self.answered_with = self.gains_version;
        self.computed_from = (p, v);
        if let Ok(cmd) = &command {
            self.last_force_n = cmd.force_n;
        }
        // The estimator's prediction of the next state (a Kalman filter; nothing otherwise):
        // with no command the plant holds the last one.
        self.sensor.commanded(&self.last_force_n);
        match &command {
            Ok(cmd) => {
                self.events.commands += 1;
                if self.pending.is_some() {
                    self.swap_at = Some(SwapPoint {
                        tick: state.tick,
                        t_s: state.t_s,
                        period_s: state.period_s,
                        position_m: p,
                        velocity_m_s: v,
                        force_n: cmd.force_n,
                    });
                }
            }
            Err(_) => self.events.no_command += 1,
        }
        command
    }

    /// A tick of the join's estimate: the estimator took the state, no command follows (the
    /// plant holds the last one, as it does for a lost tick).
    #[cold]
    fn estimate_before_joining(&mut self, p: Vec3, v: Vec3) -> Result<Command, LawError> {
        if self.estimating == self.join_estimate_ticks {
            // The first tick of the estimate (no command follows): the join's own tick, which
            // does, then only copies the filter's settled covariance.
            self.sensor.prepare_join();
        }
        self.estimating -= 1;
        self.estimating_done = self.estimating == 0;
        self.events.join_estimate_ticks += 1;
        self.events.no_command += 1;
        self.sensor.commanded(&self.last_force_n);
        self.answered_with = self.gains_version;
        self.computed_from = (p, v);
        Err(LawError::Joining {
            ticks_left: self.estimating,
        })
    }

    /// Held by the brakes, or joining a running plant: plan the way back and hold `hold_n`.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn hold_and_rejoin(&mut self, tick: u64, t_s: f64, period_s: f64, p: Vec3, v: Vec3, hold_n: Vec3, joining: bool) {
        // Held off the path (or starting into a running plant, wherever it is): plan the
        // way back from here rather than step onto the path, which has moved on.
        self.law.rejoin(t_s, &p);
        // The brakes hold the plant: integrating the growing error would wind the
        // controller up; hold the weight instead, so the release is bumpless. A join
        // begins the same way: its first command holds the weight of the model.
        let bumpless = matches!(self.law.preload(t_s, &p, &v, &hold_n, period_s), Ok(true));
        if joining {
            self.events.joined = Some(Join { tick, bumpless });
        }
    }

    /// The position and velocity the controller goes by.
    #[inline(always)]
    fn seen(&mut self, state: &StateInput, into_running: bool) -> (Vec3, Vec3) {
        if !self.sensor.uses_encoders() {
            return (state.position_m, state.velocity_m_s);
        }
        self.estimate(state.lengths_m, into_running)
    }

    /// The state estimated from the encoders' lengths.
    #[inline(always)]
    fn estimate(&mut self, lengths_m: Vec4, into_running: bool) -> (Vec3, Vec3) {
        if into_running {
            self.sensor.restart(self.initial_m);
        }
        let seen = self.sensor.estimate(&lengths_m);
        if lengths_m.iter().all(|l| l.is_finite()) {
            seen
        } else {
            // An unreadable encoder sample is no state: nothing is commanded from it (the
            // plant's watchdog decides what follows), rather than commanding from the last fit.
            // The estimator counted the miss, so its next velocity spans the gap.
            (Vec3::repeat(f64::NAN), Vec3::repeat(f64::NAN))
        }
    }

    /// New gains of `version`, to take over after the next tick that gives a command. Refused
    /// (and counted), with the reason: version 0 (the configured gains' own), a version not
    /// newer than the newest taken (a repeat, or one from the past), gains that fail
    /// [`Gains::check`] or lie outside the scenario's envelope. A refusal changes nothing else.
    pub fn offer_gains(&mut self, version: u64, gains: Gains) -> Result<(), GainsRefusal> {
        let checked = if version == 0 {
            Err(GainsRefusal::VersionZero)
        } else if version <= self.newest_version {
            Err(GainsRefusal::NotNewer {
                version,
                newest: self.newest_version,
            })
        } else {
            self.envelope.check(&gains).map_err(GainsRefusal::Values)
        };
        match checked {
            Ok(()) => {
                self.newest_version = version;
                self.pending = Some((version, gains));
                Ok(())
            }
            Err(e) => {
                self.events.gains_rejected += 1;
                self.events.last_rejected = Some((version, e));
                Err(e)
            }
        }
    }

    /// Ends the tick: gains offered meanwhile take over now, starting from the force just
    /// commanded (the integrator set so that the new gains give it at that state). A process
    /// calls it after publishing the tick's command, so the switch costs that command no time;
    /// [`ControllerSide::step`] does it first otherwise.
    pub fn end_tick(&mut self) {
        if let Some(at) = self.swap_at.take() {
            self.switch_gains(&at);
        }
    }

    #[cold]
    fn switch_gains(&mut self, at: &SwapPoint) {
        let Some((version, gains)) = self.pending.take() else {
            return;
        };
        self.spec = self.spec.with_gains(gains);
        self.law.controller = self.spec.build();
        let bumpless = self
            .law
            .preload(at.t_s, &at.position_m, &at.velocity_m_s, &at.force_n, at.period_s);
        if !matches!(bumpless, Ok(true)) {
            self.events.switches_not_bumpless += 1;
        }
        self.gains_version = version;
        self.events.gains_applied += 1;
        self.events.last_applied = Some((version, at.tick));
    }

    pub fn events(&self) -> &ControllerEvents {
        &self.events
    }

    /// The gains version the last command was computed with.
    pub fn answered_with(&self) -> u64 {
        self.answered_with
    }

    /// The position and velocity the last command was computed from: the estimate when the
    /// controller reads encoders, else the state it was shown.
    pub fn computed_from(&self) -> (Vec3, Vec3) {
        self.computed_from
    }

    /// The control law (its controller, trajectory and tension method).
    pub fn law(&self) -> &ControlLaw {
        &self.law
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state_at(tick: u64, period_s: f64, s: &Scenario) -> StateInput {
        StateInput {
            tick,
            t_s: tick as f64 * s.dt_s,
            period_s,
            braked: false,
            position_m: s.initial.position_m,
            velocity_m_s: Vec3::zeros(),
            lengths_m: Vec4::zeros(),
            exact: false,
        }
    }

    #[test]
    fn a_push_of_version_0_or_of_a_version_not_newer_is_refused_and_changes_nothing() {
        let s = Scenario::paper();
        let mut c = ControllerSide::new(&s).expect("controller side");
        let g = s.controller.fuzzy_gains().expect("the paper's fuzzy gains");
        assert_eq!(c.offer_gains(0, g), Err(GainsRefusal::VersionZero));
        assert_eq!(c.offer_gains(5, g), Ok(()));
        assert_eq!(
            c.offer_gains(5, g),
            Err(GainsRefusal::NotNewer { version: 5, newest: 5 })
        );
        assert_eq!(
            c.offer_gains(4, g),
            Err(GainsRefusal::NotNewer { version: 4, newest: 5 })
        );
        assert_eq!(c.offer_gains(0, g), Err(GainsRefusal::VersionZero));
        assert!(c.step(&state_at(0, s.dt_s, &s), None).is_ok());
        c.end_tick();
        assert_eq!((c.events().gains_applied, c.events().gains_rejected), (1, 4));
        assert_eq!(c.events().last_applied, Some((5, 0)));
    }

    #[test]
    fn a_state_at_another_period_gets_no_command_and_is_counted() {
        let s = Scenario::paper();
        let mut c = ControllerSide::new(&s).expect("controller side");
        assert!(c.step(&state_at(0, s.dt_s, &s), None).is_ok());
        let e = c.step(&state_at(1, 2e-3, &s), None).expect_err("wrong period");
        assert_eq!(
            e,
            LawError::WrongPeriod {
                period_s: 2e-3,
                expected_s: 1e-3
            }
        );
        assert!(e.to_string().contains("period_s = 0.002 s"), "{e}");
        assert!(c.step(&state_at(2, s.dt_s, &s), None).is_ok());
        let ev = c.events();
        assert_eq!(
            (ev.wrong_period, ev.no_command, ev.commands, ev.states_missed),
            (1, 1, 2, 0)
        );
    }

    /// What a restart while moving did to the commanded tensions and the error.
    #[derive(Debug)]
    struct RestartFigures {
        /// The largest tick-to-tick change of the held command in the new controller's first
        /// 200 ms (the largest cable's), newtons.
        largest_change_n: f64,
        /// The RMS of that change over the run before the restart (from 3 s on), newtons.
        normal_rms_change_n: f64,
        /// The largest error from 3 s to the restart, and after it, metres.
        largest_error_before_m: f64,
        largest_error_after_m: f64,
    }

    /// The realistic plant run with one controller until `restart_s`, none for `gap` ticks
    /// (the plant holds the last command), then a new controller that joins with
    /// `estimate_ticks` of estimate, to 2 s after.
    fn restart_while_moving(estimate_ticks: u32, restart_s: f64, gap: u64) -> RestartFigures {
        use crate::fault::Schedule;
        use crate::plant_side::{PlantSide, Receipt, TickInputs};
        use crate::safety::SafetySettings;
        use crate::tick::TensionCommand;
        let s = Scenario::paper().realistic();
        let mut plant = PlantSide::new(&s, &SafetySettings::default(), &Schedule::default()).expect("plant side");
        let mut first = ControllerSide::new(&s).expect("controller side");
        let mut second: Option<ControllerSide> = None;
        let restart = (restart_s / s.dt_s) as u64;
        let (settled, end) = ((3.0 / s.dt_s) as u64, restart + (2.0 / s.dt_s) as u64);
        let mut held = *plant.held();
        let (mut changes2, mut n) = (0.0, 0u64);
        let mut figures = RestartFigures {
            largest_change_n: 0.0,
            normal_rms_change_n: 0.0,
            largest_error_before_m: 0.0,
            largest_error_after_m: 0.0,
        };
        for k in 0..end {
            let shown = plant.sense(k);
            let side = if k <= restart || estimate_ticks == u32::MAX {
                Some(&mut first)
            } else if k >= restart + gap {
                Some(second.get_or_insert_with(|| {
                    ControllerSide::new(&s)
                        .expect("controller side")
                        .with_join_estimate(estimate_ticks)
                }))
            } else {
                None
            };
            let command = side.and_then(|c| {
                let cmd = c.step(&shown, None).ok()?;
                let version = c.answered_with();
                c.end_tick();
                Some(TensionCommand::answering(k, &cmd, version, c.computed_from()))
            });
            let accepted = command.filter(|c| plant.receive(k, c) == Receipt::Accepted);
            let inputs = TickInputs {
                desired_m: s.trajectory.at(shown.t_s).position_m,
                disturbance_n: s.disturbance.at(shown.t_s),
            };
            let out = plant.step(k, accepted, false, &inputs, None);
            assert!(!out.braked, "tick {k}: the restart must stay within the watchdog");
            let change = (plant.held().tensions_n - held.tensions_n).abs().max();
            held = *plant.held();
            let error = out.error2_m2.sqrt();
            if (settled..=restart).contains(&k) {
                changes2 += change * change;
                n += 1;
                figures.largest_error_before_m = figures.largest_error_before_m.max(error);
            } else if k > restart {
                figures.largest_error_after_m = figures.largest_error_after_m.max(error);
                if k < restart + gap + (0.2 / s.dt_s) as u64 {
                    figures.largest_change_n = figures.largest_change_n.max(change);
                }
            }
        }
        figures.normal_rms_change_n = (changes2 / n as f64).sqrt();
        figures
    }

    /// A controller restarted while the platform moves (the old one gone for 5 ticks) learns
    /// the velocity before it commands, and starts from the force the path asks for: its
    /// largest tension step in the first 200 ms is less than half, and its largest error less
    /// than, those of a controller that commands at once from a velocity of zero and the weight.
    #[test]
    fn a_controller_restarted_while_moving_continues_the_last_command() {
        for restart_s in [4.0, 5.5, 7.25] {
            let with = restart_while_moving(JOIN_ESTIMATE_TICKS, restart_s, 5);
            let none = restart_while_moving(u32::MAX, restart_s, 5);
            eprintln!("no restart: {none:?}");
            let without = restart_while_moving(0, restart_s, 5);
            eprintln!("restart at {restart_s} s: with the estimate {with:?}\n  without {without:?}");
            // The goal (a change of at most 2x the normal RMS, 0.8 N, and the error
            // under its largest before) is not reached: see docs/ipc.md, "Joining". What holds:
            // the estimate halves the step and lowers the error.
            assert!(
                with.largest_change_n < 0.5 * without.largest_change_n,
                "{with:?} {without:?}"
            );
            assert!(
                with.largest_error_after_m < without.largest_error_after_m,
                "{with:?} {without:?}"
            );
            assert!(none.largest_change_n < with.largest_change_n, "{none:?}");
        }
    }
}
