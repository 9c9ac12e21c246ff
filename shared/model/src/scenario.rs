//! The scenario: everything one run needs (robot, plant, path, start, disturbance, controller,
//! tension distribution, realism), as the paper ran it (section 7, Table 3) or in the realistic
//! setting, and what follows from it alone (its plant, its control law, its weight). SI units.
//!
//! The episode runner, both sides of the tick and the batched lanes take a scenario; it knows
//! none of them.

use crate::controller::ControllerSpec;
use crate::disturbance::Disturbance;
use crate::dynamics::{Integrator, Plant, PlantParams, State};
use crate::kinematics::Frame;
use crate::law::ControlLaw;
use crate::realism::Realism;
use crate::tension::TensionMethod;
use crate::trajectory::Path;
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
    /// The path the controller follows (its shape and ease-in).
    pub trajectory: Path,
    pub initial: State,
    pub disturbance: Disturbance,
    pub controller: ControllerSpec,
    pub tension: TensionMethod,
    /// A run whose error norm exceeds this has diverged and stops, metres.
    pub divergence_limit_m: f64,
    /// The controller starts holding the weight instead of from a zero integrator.
    pub bumpless_start: bool,
    /// Seconds the controller's way back to the path takes after a brake or a late start
    /// (see `cdpr_model::rejoin`; 0: step back onto the path).
    pub rejoin_s: f64,
    /// How far the plant and the sensing are from the paper's ideal ones.
    pub realism: Realism,
    /// Commanded tensions at this count as saturated (`controller.tension-max-n`), newtons.
    pub tension_max_n: f64,
    /// How an encoder controller estimates the velocity.
    pub estimator: crate::sensing::EstimatorKind,
    /// The gains a running controller accepts from a push.
    pub gains_envelope: crate::gains::Envelope,
}

impl Scenario {
    /// The paper's experiment (section 7) as its Table 3 was run: the robust fuzzy PID with the
    /// paper's gains and fuzzy system on the ideal plant, the circle from rest at
    /// (2.6, 2.0, 1.5) m, the paper's disturbance, 20 s at 1 kHz, the pseudo-inverse
    /// distribution. `cdpr_config::ConfigFile::paper()` validates to this (a test holds them
    /// together).
    pub fn paper() -> Self {
        let plant = PlantParams::paper();
        Scenario {
            frame: Frame::paper(),
            plant,
            integrator: Integrator::SemiImplicitEuler,
            plant_substeps: 1,
            dt_s: 1e-3,
            steps: 20_000,
            trajectory: Path::paper(),
            initial: State {
                position_m: Vec3::new(2.6, 2.0, 1.5),
                velocity_m_s: Vec3::zeros(),
            },
            disturbance: Disturbance::paper(),
            controller: ControllerSpec::RobustFuzzyPid {
                gains: crate::gains::Gains::paper(),
                fuzzy: crate::fuzzy::FuzzySystem::default(),
                model_mass_kg: plant.mass_kg,
                switching: crate::controller::Switching::Sign,
            },
            tension: TensionMethod::PseudoInverse,
            divergence_limit_m: 2.0,
            bumpless_start: false,
            rejoin_s: 0.0,
            realism: Realism::IDEAL,
            tension_max_n: 150.0,
            estimator: crate::sensing::EstimatorKind::Difference,
            gains_envelope: crate::gains::Envelope::tuner(),
        }
    }

    /// This scenario in the realistic setting, the rig's default (`cdpr_config`'s defaults
    /// validate to `Scenario::paper().realistic()`): the realistic plant, and a control stack
    /// that real winches can follow (docs/winches.md):
    /// - feasible tensions in [1, 150] N that each winch reaches within a tick at 20 kN/s;
    /// - a Kalman filter for the state (0.25 m/s^2 of unknown acceleration);
    /// - eq 27's switching term in a boundary layer 0.01 m/s wide;
    /// - the path speed eased in from rest over 2 s;
    /// - a bumpless start and a 1 s way back to the path after a brake.
    pub fn realistic(&self) -> Scenario {
        Scenario {
            realism: Realism::realistic(),
            tension: TensionMethod::RateLimited {
                min_n: 1.0,
                max_n: 150.0,
                max_step_n: 20_000.0 * self.dt_s,
            },
            estimator: crate::sensing::EstimatorKind::Kalman { accel_noise_m_s2: 0.25 },
            controller: self
                .controller
                .with_switching(crate::controller::Switching::BoundaryLayer { width_m_s: 0.01 }),
            trajectory: Path {
                ease_in_s: 2.0,
                ..self.trajectory
            },
            bumpless_start: true,
            rejoin_s: 1.0,
            ..*self
        }
    }

    /// Run length, seconds.
    pub fn duration_s(&self) -> f64 {
        self.steps as f64 * self.dt_s
    }

    /// The square of the divergence limit, m^2: a run whose squared tracking error exceeds it
    /// has diverged (the episode and the lanes compare so).
    pub fn divergence_limit2_m2(&self) -> f64 {
        self.divergence_limit_m * self.divergence_limit_m
    }

    /// The plant's mass with the realism's payload, kg.
    pub fn plant_mass_kg(&self) -> f64 {
        self.plant.mass_kg * self.realism.payload_factor
    }

    /// The plant this scenario starts with (carrying the realism's payload).
    pub fn plant(&self) -> Plant {
        let params = PlantParams {
            mass_kg: self.plant_mass_kg(),
            ..self.plant
        };
        Plant::new(self.frame, params, self.integrator, self.plant_substeps, self.initial)
    }

    /// This scenario on the paper's plant, as its Table 3 was run: the ideal plant, the
    /// pseudo-inverse distribution, a start from a zero integrator and no planned way back
    /// after a brake. The controller's switching law, estimator and the path's ease-in stay
    /// as configured ([`Scenario::as_in_the_paper`] resets them too).
    pub fn on_papers_plant(&self) -> Scenario {
        Scenario {
            realism: Realism::IDEAL,
            tension: TensionMethod::PseudoInverse,
            bumpless_start: false,
            rejoin_s: 0.0,
            ..*self
        }
    }

    /// This scenario run exactly as the paper's Table 3 was: [`Scenario::on_papers_plant`]
    /// with eq 27's `sign`, the filtered-difference estimator and the circle's velocity step
    /// at the start (`cdpr_config::ConfigFile::paper` validates to `Scenario::paper()`, which
    /// this leaves unchanged).
    pub fn as_in_the_paper(&self) -> Scenario {
        Scenario {
            controller: self.controller.with_switching(crate::controller::Switching::Sign),
            estimator: crate::sensing::EstimatorKind::Difference,
            trajectory: Path {
                ease_in_s: 0.0,
                ..self.trajectory
            },
            ..self.on_papers_plant()
        }
    }

    /// The control law this scenario runs, preloaded for its initial state if it starts
    /// bumplessly.
    pub fn law(&self) -> ControlLaw {
        let mut law = ControlLaw::new(self.frame, self.trajectory, &self.controller, self.tension);
        law.rejoin_s = self.rejoin_s;
        if self.bumpless_start {
            let State {
                position_m,
                velocity_m_s,
            } = self.initial;
            // A state the law cannot use simply starts from zero; the run then reports it.
            let _ = law.preload(0.0, &position_m, &velocity_m_s, &self.weight_n(), self.dt_s);
        }
        law
    }

    /// The end-effector's weight as a force holding it up, newtons.
    /// The mass the controller's model assumes (the plant's for the fuzzy PID), kg.
    pub fn controller_mass_kg(&self) -> f64 {
        match self.controller {
            ControllerSpec::RobustFuzzyPid { model_mass_kg, .. } | ControllerSpec::Pid { model_mass_kg, .. } => {
                model_mass_kg
            }
            ControllerSpec::FuzzyPid { .. } => self.plant.mass_kg,
        }
    }

    pub fn weight_n(&self) -> Vec3 {
        Vec3::new(0.0, 0.0, self.plant.mass_kg * self.plant.gravity_m_s2)
    }

    /// The tensions that hold the weight at the start, the pseudo-inverse's (zeros where the
    /// start is on an anchor): what the cables carry until the first command.
    pub(crate) fn hold_at_start_n(&self) -> Vec4 {
        self.frame
            .jacobian(&self.initial.position_m)
            .and_then(|j| crate::tension::pseudo_inverse(&j, &self.weight_n()))
            .map_or(Vec4::zeros(), |t| t.tensions_n)
    }

    /// [`Scenario::hold_at_start_n`] as the winches hold it: in their steps, where they take
    /// their tension in steps.
    pub(crate) fn winches_hold_at_start_n(&self) -> Vec4 {
        self.hold_at_start_n()
            .map(|t| crate::realism::quantised(t, self.realism.tension_quantum_n))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_realistic_defaults_run_as_in_the_paper_are_the_papers_scenario() {
        assert_eq!(Scenario::paper().realistic().as_in_the_paper(), Scenario::paper());
        assert_eq!(Scenario::paper().as_in_the_paper(), Scenario::paper());
    }
}
