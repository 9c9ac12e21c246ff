//! The episode runner: a scenario in, metrics (and optionally the time series) out, no I/O.
//!
//! One step k (`t_k = k dt`, k = 0 .. steps-1), as in the paper's experiment (design notes):
//! the control law computes the tensions from the state at `t_k`, the error is recorded, then
//! the plant integrates one step with those tensions and `d(t_k)` held.

use crate::controller::ControllerSpec;
use crate::disturbance::Disturbance;
use crate::dynamics::{Integrator, Plant, PlantParams, State};
use crate::kinematics::Frame;
use crate::law::{ControlLaw, LawError};
use crate::metrics::{Metrics, MetricsAccumulator};
use crate::tension::TensionMethod;
use crate::trajectory::Trajectory;
use crate::{Vec3, Vec4};

/// Everything one run needs: robot, plant, path, start, disturbance and controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scenario {
    pub frame: Frame,
    pub plant: PlantParams,
    pub integrator: Integrator,
    pub plant_substeps: u32,
    /// Control period, seconds.
    pub dt_s: f64,
    /// Control steps in the run.
    pub steps: u64,
    pub trajectory: Trajectory,
    pub initial: State,
    pub disturbance: Disturbance,
    pub controller: ControllerSpec,
    pub tension: TensionMethod,
    /// A run whose error norm exceeds this has diverged and stops, metres.
    pub divergence_limit_m: f64,
}

impl Scenario {
    /// Run length, seconds.
    pub fn duration_s(&self) -> f64 {
        self.steps as f64 * self.dt_s
    }

    /// The plant this scenario starts with.
    pub fn plant(&self) -> Plant {
        Plant::new(
            self.frame,
            self.plant,
            self.integrator,
            self.plant_substeps,
            self.initial,
        )
    }

    /// The control law this scenario runs.
    pub fn law(&self) -> ControlLaw {
        ControlLaw::new(self.frame, self.trajectory, &self.controller, self.tension)
    }
}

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
}

/// What a run produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// Over the steps that ran.
    pub metrics: Metrics,
    /// Steps in which any commanded tension was negative.
    pub negative_tension_steps: u64,
    pub steps_run: u64,
    pub diverged: Option<Divergence>,
}

/// Runs `scenario` from its initial state, recording each step into `sink`.
pub fn run(scenario: &Scenario, sink: &mut impl StepSink) -> Outcome {
    run_with(scenario, &mut scenario.law(), sink)
}

/// Runs `scenario` with a given control law (e.g. one whose controller was preloaded).
pub fn run_with(scenario: &Scenario, law: &mut ControlLaw, sink: &mut impl StepSink) -> Outcome {
    let dt = scenario.dt_s;
    let mut plant = scenario.plant();
    let mut acc = MetricsAccumulator::new(dt);
    let mut negative = 0;
    let mut diverged = None;
    let limit2 = scenario.divergence_limit_m * scenario.divergence_limit_m;
    let mut k = 0;
    while k < scenario.steps {
        let t = k as f64 * dt;
        let State {
            position_m,
            velocity_m_s,
        } = plant.state;
        let cmd = match law.step(t, &position_m, &velocity_m_s, dt) {
            Ok(c) => c,
            Err(error) => {
                diverged = Some(Divergence::Law { t_s: t, error });
                break;
            }
        };
        acc.push(t, &cmd.error_m);
        negative += u64::from(cmd.tensions.any_negative);
        sink.record(&StepRecord {
            t_s: t,
            desired_m: cmd.desired.position_m,
            position_m,
            error_m: cmd.error_m,
            force_n: cmd.force_n,
            tensions_n: cmd.tensions.tensions_n,
        });
        let e2 = cmd.error_m.norm_squared();
        if e2 > limit2 {
            diverged = Some(Divergence::ErrorLimit {
                t_s: t,
                error_m: e2.sqrt(),
            });
            k += 1;
            break;
        }
        if plant
            .step(&cmd.tensions.tensions_n, &scenario.disturbance.at(t), dt)
            .is_err()
        {
            diverged = Some(Divergence::Plant { t_s: t });
            k += 1;
            break;
        }
        k += 1;
    }
    Outcome {
        metrics: acc.finish(),
        negative_tension_steps: negative,
        steps_run: k,
        diverged,
    }
}
