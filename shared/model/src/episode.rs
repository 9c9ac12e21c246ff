//! The episode runner: a scenario (`crate::scenario`) in, metrics (and optionally the time
//! series) out, no I/O.
//!
//! One step k (`t_k = k dt`, k = 0 .. steps-1), as in the paper's experiment (design notes):
//! the control law computes the tensions from the state at `t_k`, the error is recorded, then
//! the plant integrates one step with those tensions and `d(t_k)` held.

use crate::controller_side::ControllerSide;
use crate::disturbance::Disturbance;
use crate::fault::Schedule;
use crate::law::LawError;
use crate::metrics::{Metrics, MetricsAccumulator};
use crate::plant_side::{PlantSide, Receipt, TickInputs};
use crate::safety::SafetySettings;
use crate::scenario::Scenario;
use crate::sensing::EstimatorError;
use crate::tension::TensionBooks;
use crate::tick::TensionCommand;
use crate::trajectory::{Path, Waypoint};
use crate::{Vec3, Vec4};

/// One recorded step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepRecord {
    pub t_s: f64,
    pub desired_m: Vec3,
    pub position_m: Vec3,
    pub error_m: Vec3,
    pub force_n: Vec3,
    pub tensions_n: Vec4,
}

/// Where the runner puts each step; `()` keeps nothing.
pub trait StepSink {
    fn record(&mut self, step: &StepRecord);
}

impl StepSink for () {
    #[inline]
    fn record(&mut self, _: &StepRecord) {}
}

impl StepSink for Vec<StepRecord> {
    fn record(&mut self, step: &StepRecord) {
        self.push(*step);
    }
}

/// Why a run stopped early.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Divergence {
    /// The error norm passed the scenario's limit.
    ErrorLimit { t_s: f64, error_m: f64 },
    /// The control law could not compute a command (non-finite state, lost rank).
    Law { t_s: f64, error: LawError },
    /// The plant could not be integrated (end-effector on an anchor).
    Plant { t_s: f64 },
    /// The scenario's sensor or estimator could not be built (validation refuses such a
    /// scenario); nothing ran.
    Unusable { error: EstimatorError },
}

impl std::fmt::Display for Divergence {
    /// Why a run stopped early, in words.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Divergence::ErrorLimit { t_s, error_m } => {
                write!(f, "error {error_m:.3} m passed the divergence limit at t = {t_s:.3} s")
            }
            Divergence::Law { t_s, error } => write!(f, "control law failed at t = {t_s:.3} s: {error}"),
            Divergence::Plant { t_s } => write!(f, "the end-effector reached an anchor at t = {t_s:.3} s"),
            Divergence::Unusable { error } => write!(f, "the scenario's sensor cannot be built: {error}"),
        }
    }
}

/// What a run produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// Over the steps that ran.
    pub metrics: Metrics,
    /// Over the steps after the start (1 s past the ease-in), the start's error left out.
    pub after_start: Metrics,
    /// Steps in which any commanded tension was negative.
    pub negative_tension_steps: u64,
    /// What the tensions did (applied negative, slack, saturated, infeasible).
    pub tension: TensionBooks,
    /// How much the tensions and the force moved from tick to tick.
    pub activity: crate::activity::Activity,
    /// How far the controller's state estimate was from the truth.
    pub estimate: crate::estimation::EstimateError,
    pub steps_run: u64,
    pub diverged: Option<Divergence>,
}

/// What a tuner scores of a run (`cdpr_tuner`'s objective): the tracking metrics and the
/// books its penalties count. The batched episodes (batch.rs) give exactly this.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Over the steps that ran, as [`Metrics`].
    pub itae: f64,
    pub rmse_m: f64,
    pub mae_m: f64,
    /// Steps in which any commanded tension was negative.
    pub negative_tension_steps: u64,
    /// Steps in which a commanded tension reached the upper limit.
    pub saturated_steps: u64,
    /// The busiest cable's commanded total variation per second after the settling time, N/s.
    pub commanded_activity_n_s: f64,
    pub steps_run: u64,
    pub diverged: bool,
}

impl Summary {
    /// Every bit of every field, in the order of the struct (`==` on floats takes -0 for +0
    /// and never a NaN for itself: two runs are the same run when these are equal).
    pub fn bits(&self) -> [u64; 8] {
        [
            self.itae.to_bits(),
            self.rmse_m.to_bits(),
            self.mae_m.to_bits(),
            self.negative_tension_steps,
            self.saturated_steps,
            self.commanded_activity_n_s.to_bits(),
            self.steps_run,
            u64::from(self.diverged),
        ]
    }
}

impl Outcome {
    /// What a tuner scores of this run.
    pub fn summary(&self) -> Summary {
        Summary {
            itae: self.metrics.itae,
            rmse_m: self.metrics.rmse_m,
            mae_m: self.metrics.mae_m,
            negative_tension_steps: self.negative_tension_steps,
            saturated_steps: self.tension.saturated_steps,
            commanded_activity_n_s: self.activity.commanded.max_total_variation_n_s(),
            steps_run: self.steps_run,
            diverged: self.diverged.is_some(),
        }
    }

    fn unusable(error: EstimatorError) -> Self {
        Outcome {
            metrics: MetricsAccumulator::new(1.0).finish(),
            after_start: MetricsAccumulator::new(1.0).finish(),
            negative_tension_steps: 0,
            tension: TensionBooks::default(),
            activity: crate::activity::Activity::default(),
            estimate: crate::estimation::EstimateError::default(),
            steps_run: 0,
            diverged: Some(Divergence::Unusable { error }),
        }
    }
}

/// Runs `scenario` from its initial state, recording each step into `sink`.
pub fn run(scenario: &Scenario, sink: &mut impl StepSink) -> Outcome {
    match Runner::new(scenario, &Inputs::Live) {
        Ok(mut runner) => {
            while runner.advance(sink) {}
            runner.outcome()
        }
        Err(error) => Outcome::unusable(error),
    }
}

/// An episode that the caller steps (the Python module's `cdpr.Episode`): [`run`], a step at a
/// time, the scenario owned, its inputs computed at each step. Stepped to its end it has
/// exactly [`run`]'s outcome.
pub struct Episode {
    runner: Result<Runner<'static>, EstimatorError>,
}

impl Episode {
    /// `scenario` at its initial state, before its first step.
    pub fn new(scenario: &Scenario) -> Self {
        Self {
            runner: Runner::new(scenario, &Inputs::Live),
        }
    }

    /// Runs up to `steps` more steps, recording each into `sink`; the steps run (fewer once
    /// the run is over: all its steps done, or diverged).
    pub fn advance(&mut self, steps: u64, sink: &mut impl StepSink) -> u64 {
        let Ok(runner) = self.runner.as_mut() else {
            return 0;
        };
        // A step that ends the run (diverged) ran too: the steps are counted as the runner's.
        let before = runner.k;
        while runner.k - before < steps && runner.advance(sink) {}
        runner.k - before
    }

    /// The steps run so far.
    pub fn steps_run(&self) -> u64 {
        self.runner.as_ref().map_or(0, |r| r.k)
    }

    /// Whether the run is over (every step run, diverged, or unusable).
    pub fn is_over(&self) -> bool {
        self.runner
            .as_ref()
            .map_or(true, |r| r.k >= r.scenario.steps || r.diverged.is_some())
    }

    /// The books of the steps run so far (the outcome, once [`Episode::is_over`]).
    pub fn outcome(&self) -> Outcome {
        match &self.runner {
            Ok(runner) => runner.outcome(),
            Err(error) => Outcome::unusable(*error),
        }
    }
}

/// The time-dependent inputs of a run, step by step: the desired waypoint and the disturbance
/// at each `t_k`. They depend only on the trajectory, the disturbance, the period and the
/// number of steps, so a tuner that runs thousands of candidates on one scenario computes
/// them once; a run fed from the table computes exactly what [`run`] computes.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    trajectory: Path,
    disturbance: Disturbance,
    dt_s: f64,
    steps: Vec<(Waypoint, Vec3)>,
    /// The encoders' noise of some realisations, drawn once ([`Reference::with_noise`]).
    noise: Vec<NoiseTrack>,
}

/// The noise a realisation's encoders add, tick by tick, drawn as `realism::Sensor` draws it.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct NoiseTrack {
    pub(crate) seed: u64,
    pub(crate) noise_m: f64,
    /// Per tick, per cable, metres.
    pub(crate) draws: Vec<[f64; 4]>,
}

impl Reference {
    /// The table for `scenario`'s steps.
    pub fn new(scenario: &Scenario) -> Self {
        let steps = (0..scenario.steps)
            .map(|k| {
                let t = k as f64 * scenario.dt_s;
                (scenario.trajectory.at(t), scenario.disturbance.at(t))
            })
            .collect();
        Self {
            trajectory: scenario.trajectory,
            disturbance: scenario.disturbance,
            dt_s: scenario.dt_s,
            steps,
            noise: Vec::new(),
        }
    }

    /// This table with the encoders' noise of each of `realisms` drawn for its steps, so that
    /// the batched episodes (batch.rs) read it instead of drawing it again for every
    /// candidate. The draws are the sensor's own: the same generator, seed and order.
    pub fn with_noise(mut self, realisms: &[crate::realism::Realism]) -> Self {
        use rand_distr::Distribution;
        for r in realisms {
            let crate::realism::Sensing::Encoders { noise_m, .. } = r.sensing else {
                continue;
            };
            if self.noise_for(r.seed, noise_m).is_some() {
                continue;
            }
            let Some((normal, mut rng)) = crate::realism::noise_source(r.seed, noise_m) else {
                continue;
            };
            let draws = (0..self.steps.len())
                .map(|_| std::array::from_fn(|_| normal.sample(&mut rng)))
                .collect();
            self.noise.push(NoiseTrack {
                seed: r.seed,
                noise_m,
                draws,
            });
        }
        self
    }

    /// The noise drawn for the encoders of seed `seed` and noise `noise_m`, if drawn.
    pub(crate) fn noise_for(&self, seed: u64, noise_m: f64) -> Option<&[[f64; 4]]> {
        self.noise
            .iter()
            .find(|t| t.seed == seed && t.noise_m == noise_m)
            .map(|t| t.draws.as_slice())
    }

    /// The waypoint and the disturbance of each step.
    pub(crate) fn steps(&self) -> &[(Waypoint, Vec3)] {
        &self.steps
    }

    /// Whether this table holds `scenario`'s inputs.
    pub fn fits(&self, scenario: &Scenario) -> bool {
        self.trajectory == scenario.trajectory
            && self.disturbance == scenario.disturbance
            && self.dt_s == scenario.dt_s
            && self.steps.len() as u64 == scenario.steps
    }
}

/// Where a run takes its waypoints and disturbances from.
enum Inputs<'a> {
    /// Computed at each step.
    Live,
    /// Read from a table that [`Reference::fits`] the scenario.
    Table(&'a [(Waypoint, Vec3)]),
}

/// Runs `scenario` with its waypoints and disturbances read from `reference` (computed live if
/// the table does not fit the scenario): exactly what [`run`] gives, without recomputing the
/// inputs that every run of the scenario shares.
pub fn run_from(scenario: &Scenario, reference: &Reference) -> Outcome {
    let inputs = if reference.fits(scenario) {
        Inputs::Table(&reference.steps)
    } else {
        Inputs::Live
    };
    match Runner::new(scenario, &inputs) {
        Ok(mut runner) => {
            while runner.advance(&mut ()) {}
            runner.outcome()
        }
        Err(error) => Outcome::unusable(error),
    }
}

/// One episode in progress: the plant side and the controller side of the one tick that the
/// rig's processes also run (`plant_side`, `controller_side`), joined without transport, and
/// the step to run next.
struct Runner<'a> {
    scenario: Scenario,
    inputs: &'a Inputs<'a>,
    plant: PlantSide,
    controller: ControllerSide,
    diverged: Option<Divergence>,
    limit2: f64,
    k: u64,
}

impl<'a> Runner<'a> {
    fn new(scenario: &Scenario, inputs: &'a Inputs<'a>) -> Result<Self, EstimatorError> {
        Ok(Self {
            scenario: *scenario,
            inputs,
            // Nothing the law asks for is refused offline: the paper's plant applies it.
            plant: PlantSide::new(scenario, &SafetySettings::UNGUARDED, &Schedule::default())?,
            controller: ControllerSide::new(scenario)?,
            diverged: None,
            limit2: scenario.divergence_limit2_m2(),
            k: 0,
        })
    }

    /// Runs step k; false once the run is over (all steps done, or diverged).
    #[inline(always)]
    fn advance(&mut self, sink: &mut impl StepSink) -> bool {
        if self.k >= self.scenario.steps || self.diverged.is_some() {
            return false;
        }
        let k = self.k;
        let dt = self.scenario.dt_s;
        let (path, disturbance_n) = match self.inputs {
            Inputs::Live => {
                let t = k as f64 * dt;
                (self.scenario.trajectory.at(t), self.scenario.disturbance.at(t))
            }
            Inputs::Table(steps) => steps[k as usize],
        };
        let position_m = self.plant.plant().state.position_m;
        let sensed = self.plant.sense(k);
        let command = self.controller.step(&sensed, Some(&path));
        let cmd = match &command {
            Ok(c) => c,
            Err(error) => {
                self.diverged = Some(Divergence::Law {
                    t_s: sensed.t_s,
                    error: *error,
                });
                return false;
            }
        };
        let command =
            TensionCommand::answering(k, cmd, self.controller.answered_with(), self.controller.computed_from());
        let accepted = (self.plant.receive(k, &command) == Receipt::Accepted).then_some(command);
        let inputs = TickInputs {
            desired_m: path.position_m,
            disturbance_n,
        };
        // The law's Jacobian is at the position it was shown: the true one when shown exactly.
        let jacobian = sensed.exact.then_some(&cmd.jacobian);
        let out = self.plant.step(k, accepted, false, &inputs, jacobian);
        sink.record(&StepRecord {
            t_s: sensed.t_s,
            desired_m: cmd.desired_m,
            position_m,
            error_m: out.error_m,
            force_n: cmd.force_n,
            tensions_n: out.applied_n,
        });
        self.k += 1;
        if out.error2_m2 > self.limit2 {
            self.diverged = Some(Divergence::ErrorLimit {
                t_s: sensed.t_s,
                error_m: out.error2_m2.sqrt(),
            });
            return false;
        }
        if out.failed.is_some() {
            self.diverged = Some(Divergence::Plant { t_s: sensed.t_s });
            return false;
        }
        true
    }

    fn outcome(&self) -> Outcome {
        let books = self.plant.books();
        Outcome {
            metrics: self.plant.metrics(),
            after_start: self.plant.metrics_after_start(),
            negative_tension_steps: books.commanded_negative_steps,
            tension: books.tension,
            activity: self.plant.activity(),
            estimate: self.plant.estimate(),
            steps_run: self.k,
            diverged: self.diverged,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::realism::Realism;
    use crate::tension::TensionMethod;

    /// The paper's setup (the defaults are the realistic one).
    fn base() -> Scenario {
        Scenario::paper()
    }

    #[test]
    fn the_books_after_the_start_leave_the_starts_error_out() {
        // The paper's velocity step makes the start's error the run's largest.
        let mut stepped = Scenario::paper().realistic();
        stepped.trajectory.ease_in_s = 0.0;
        let o = run(&stepped, &mut ());
        assert!(
            o.after_start.mae_m < 0.6 * o.metrics.mae_m,
            "{:?} vs {:?}",
            o.after_start,
            o.metrics
        );
        assert!(o.after_start.rmse_m > 0.0 && o.after_start.rmse_m < o.metrics.rmse_m);
        // With an ease-in the count starts later, 1 s past it.
        let mut eased = Scenario::paper().realistic();
        eased.trajectory.ease_in_s = 2.0;
        let e = run(&eased, &mut ());
        assert!(
            e.metrics.mae_m < 0.5 * o.metrics.mae_m,
            "the ease-in takes the step out: {:?}",
            e.metrics
        );
    }

    #[test]
    fn an_episode_stepped_in_pieces_ends_as_the_whole_run() {
        let mut realistic = Scenario::paper().realistic();
        realistic.steps = 1500;
        let mut diverging = base();
        diverging.divergence_limit_m = 0.002;
        for s in [base(), realistic, diverging] {
            let mut whole = Vec::new();
            let expected = run(&s, &mut whole);
            let mut episode = Episode::new(&s);
            let mut pieces = Vec::new();
            let mut ran = 0;
            for n in [1, 7, 500, u64::MAX] {
                ran += episode.advance(n, &mut pieces);
                assert_eq!(episode.steps_run(), ran);
            }
            assert!(episode.is_over());
            assert_eq!(episode.advance(3, &mut pieces), 0);
            assert_eq!(episode.outcome(), expected);
            assert_eq!(pieces, whole);
        }
    }

    #[test]
    fn runs_from_a_table_equal_live_runs() {
        let s = base();
        // Stopped early: the paper's run has errors of a few millimetres.
        let mut diverging = s;
        diverging.divergence_limit_m = 0.002;
        let mut other_path = s;
        other_path.trajectory.shape = crate::trajectory::Trajectory::PointToPoint {
            from_m: s.initial.position_m,
            to_m: Vec3::new(2.0, 2.2, 1.2),
            duration_s: 5.0,
        };
        let reference = Reference::new(&s);
        assert!(reference.fits(&diverging) && !reference.fits(&other_path));
        let outcomes = [s, diverging, other_path].map(|scenario| {
            let outcome = run_from(&scenario, &reference);
            assert_eq!(outcome, run(&scenario, &mut ()));
            outcome
        });
        assert!(
            outcomes[1].diverged.is_some() && outcomes[1].steps_run < outcomes[0].steps_run,
            "{outcomes:?}"
        );
    }

    #[test]
    fn pull_only_cables_never_apply_a_negative_tension_and_count_the_slack_steps() {
        // The paper's start asks cables to push (its integrator starts at zero).
        let ideal = run(&base(), &mut ());
        assert!(ideal.tension.negative_applied > 0, "{:?}", ideal.tension);
        let mut s = base();
        s.realism.pull_only = true;
        let mut steps = Vec::new();
        let o = run(&s, &mut steps);
        assert_eq!(o.tension.negative_applied, 0, "{:?}", o.tension);
        assert!(o.tension.slack_steps > 0);
        assert!(steps.iter().all(|r| r.tensions_n.iter().all(|&t| t >= 0.0)));
    }

    #[test]
    fn the_realistic_plant_changes_the_run_and_repeats_for_a_seed() {
        let mut s = base();
        s.realism = Realism::realistic();
        s.tension = TensionMethod::Feasible {
            min_n: 1.0,
            max_n: 150.0,
        };
        s.bumpless_start = true;
        let a = run(&s, &mut ());
        assert_eq!(a, run(&s, &mut ()), "the same seed, the same run");
        assert_ne!(a.metrics, run(&base(), &mut ()).metrics);
        let mut other = s;
        other.realism.seed = 99;
        assert_ne!(a.metrics, run(&other, &mut ()).metrics, "another noise seed");
        let reference = Reference::new(&s);
        assert_eq!(run_from(&s, &reference), a, "a table-fed realistic run is the live one");
    }

    #[test]
    fn a_delay_of_one_tick_applies_each_tension_one_step_later() {
        let mut s = base();
        s.realism.delay_ticks = 1;
        s.steps = 50;
        let (mut ideal, mut delayed) = (Vec::new(), Vec::new());
        run(&base(), &mut ideal);
        run(&s, &mut delayed);
        // The first step of each run is computed from the same state: the delayed run applies
        // the weight-holding tensions instead, and the computed one a tick later.
        let mut law = s.law();
        let first = law
            .step(0.0, &s.initial.position_m, &s.initial.velocity_m_s, s.dt_s)
            .expect("command");
        assert_eq!(ideal[0].tensions_n, first.tensions.tensions_n);
        assert_ne!(delayed[0].tensions_n, first.tensions.tensions_n);
        assert_eq!(delayed[1].tensions_n, first.tensions.tensions_n);
    }
}
