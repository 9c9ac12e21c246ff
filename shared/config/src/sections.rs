//! The sections that describe the robot, the run and the controller: `[robot]`, `[plant]`,
//! `[simulation]`, `[trajectory]`, `[initial-state]`, `[disturbance]`, `[controller]`, `[pid]`
//! and `[fuzzy]`, with the validation of each part.

use crate::check::*;
use cdpr_model::Vec3;
use cdpr_model::disturbance::Disturbance;
use cdpr_model::dynamics::{Integrator, PlantParams, State};
use cdpr_model::fuzzy::{FuzzySpec, LABELS, SETS};
use cdpr_model::gains::PidGains;
use cdpr_model::kinematics::Frame;
use cdpr_model::tension::{self, TensionMethod};
use cdpr_model::trajectory::{Path, Trajectory};
use serde::{Deserialize, Serialize};

/// The `[robot]` section: the frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RobotSection {
    /// Pulley positions A1..A4, metres.
    pub anchors_m: [[f64; 3]; 4],
}

impl Default for RobotSection {
    fn default() -> Self {
        Self {
            anchors_m: Frame::paper().anchors_m.map(|a| a.into()),
        }
    }
}

/// The `[plant]` section: the simulated end-effector (set it apart from `[controller]`'s model
/// to create the mass and gravity mismatch of paper section 5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct PlantSection {
    pub mass_kg: f64,
    pub gravity_m_s2: f64,
    pub viscous_n_s_m: [f64; 3],
    pub coulomb_n: [f64; 3],
    pub integrator: Integrator,
    /// Integration steps per control step.
    pub substeps: u32,
}

impl Default for PlantSection {
    fn default() -> Self {
        let p = PlantParams::paper();
        Self {
            mass_kg: p.mass_kg,
            gravity_m_s2: p.gravity_m_s2,
            viscous_n_s_m: [0.0; 3],
            coulomb_n: [0.0; 3],
            integrator: Integrator::SemiImplicitEuler,
            substeps: 1,
        }
    }
}

/// The `[simulation]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct SimulationSection {
    /// Control period, seconds.
    pub dt_s: f64,
    pub duration_s: f64,
    /// Error norm past which a run counts as diverged and stops, metres.
    pub divergence_limit_m: f64,
}

impl Default for SimulationSection {
    fn default() -> Self {
        Self {
            dt_s: 1e-3,
            duration_s: 20.0,
            divergence_limit_m: 2.0,
        }
    }
}

/// Trajectory kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TrajectoryKind {
    #[default]
    Circle,
    PointToPoint,
    Helix,
}

/// The `[trajectory]` section; each kind reads the keys it needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct TrajectorySection {
    pub kind: TrajectoryKind,
    /// circle, helix.
    pub centre_m: [f64; 3],
    pub radius_m: f64,
    pub period_s: f64,
    /// helix: rise per second.
    pub rise_m_s: f64,
    /// point-to-point.
    pub from_m: [f64; 3],
    pub to_m: [f64; 3],
    pub move_duration_s: f64,
    /// Seconds over which the path speed ramps up from rest (`cdpr_model::trajectory::Path`);
    /// 0: the paper's start, a velocity step.
    pub ease_in_s: f64,
}

impl Default for TrajectorySection {
    fn default() -> Self {
        Self {
            kind: TrajectoryKind::Circle,
            centre_m: [1.8, 2.0, 1.5],
            radius_m: 0.8,
            period_s: 20.0,
            rise_m_s: 0.02,
            from_m: [2.6, 2.0, 1.5],
            to_m: [1.8, 2.4, 1.2],
            move_duration_s: 5.0,
            ease_in_s: 2.0,
        }
    }
}

/// The `[initial-state]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct InitialStateSection {
    pub position_m: [f64; 3],
    pub velocity_m_s: [f64; 3],
}

impl Default for InitialStateSection {
    fn default() -> Self {
        Self {
            position_m: [2.6, 2.0, 1.5],
            velocity_m_s: [0.0; 3],
        }
    }
}

/// Disturbance kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DisturbanceKind {
    None,
    #[default]
    Sinusoid,
}

/// The `[disturbance]` section: the external force `d` on the end-effector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct DisturbanceSection {
    pub kind: DisturbanceKind,
    pub amplitude_n: [f64; 3],
    pub omega_rad_s: f64,
    pub start_s: f64,
}

impl Default for DisturbanceSection {
    fn default() -> Self {
        Self {
            kind: DisturbanceKind::Sinusoid,
            amplitude_n: [4.0, 2.0, 4.0],
            omega_rad_s: 10.0,
            start_s: 0.0,
        }
    }
}

/// Controller kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    FuzzyPid,
    #[default]
    RobustFuzzyPid,
    Pid,
}

/// Tension method names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TensionName {
    /// The paper's `pinv(-J^T) f`, which asks cables to push at times.
    PseudoInverse,
    /// Tensions within [tension-min-n, tension-max-n] (the null-space distribution), as real
    /// cables only pull.
    Feasible,
    /// The same at the middle of the null-space coefficient's feasible interval.
    FeasibleMidpoint,
    /// Feasible tensions that each winch reaches within one tick from the last command
    /// (`tension-rate-n-s`): the default.
    #[default]
    RateLimited,
}

/// Switching law names (eq 27's switching term, `cdpr_model::controller::Switching`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SwitchingName {
    /// The paper's `Ks sign(sigma)`.
    Sign,
    /// `Ks sat(sigma / switching-width-m-s)`: the default.
    #[default]
    BoundaryLayer,
    /// The super-twisting law (`switching-width-m-s`, `twisting-s`).
    SuperTwisting,
}

/// Velocity estimator names (`cdpr_model::sensing::EstimatorKind`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EstimatorName {
    /// The filtered difference of position fits.
    Difference,
    /// A Kalman filter driven by the controller's own commands: the default.
    #[default]
    Kalman,
}

/// The `[controller]` section: which controller, and the model it assumes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct ControllerSection {
    pub kind: ControllerKind,
    pub model_mass_kg: f64,
    pub model_gravity_m_s2: f64,
    pub tension: TensionName,
    /// Bounds of the feasible distribution, newtons.
    pub tension_min_n: f64,
    pub tension_max_n: f64,
    /// The winches' largest rate of change of tension that the rate-limited distribution
    /// plans with, N/s.
    pub tension_rate_n_s: f64,
    /// Start with the integrator set so that the first command holds the end-effector's
    /// weight (false: the paper's start from a zero integrator, whose first commands ask
    /// cables to push).
    pub bumpless_start: bool,
    /// Seconds the way back to the path takes after the brakes held the end-effector or the
    /// controller started into a running plant (see `cdpr_model::rejoin`; 0: step back onto it).
    pub rejoin_s: f64,
    /// The robust fuzzy PID's switching term: "sign" (the paper's), "boundary-layer" or
    /// "super-twisting".
    pub switching: SwitchingName,
    /// The boundary layer's (and the super-twisting law's) width in sigma, m/s.
    pub switching_width_m_s: f64,
    /// The super-twisting integral's time to reach Ks, seconds.
    pub twisting_s: f64,
    /// How a controller reading encoders estimates the velocity: "difference" or "kalman".
    pub estimator: EstimatorName,
    /// The Kalman filter's unknown acceleration (disturbance, mass error), m/s^2.
    pub kalman_accel_noise_m_s2: f64,
}

impl Default for ControllerSection {
    fn default() -> Self {
        Self {
            kind: ControllerKind::RobustFuzzyPid,
            model_mass_kg: 5.0,
            model_gravity_m_s2: 9.81,
            tension: TensionName::RateLimited,
            tension_min_n: 1.0,
            tension_max_n: 150.0,
            tension_rate_n_s: 20_000.0,
            bumpless_start: true,
            rejoin_s: 1.0,
            switching: SwitchingName::BoundaryLayer,
            switching_width_m_s: 0.01,
            twisting_s: 0.05,
            estimator: EstimatorName::Kalman,
            kalman_accel_noise_m_s2: 0.25,
        }
    }
}

/// The `[pid]` section: gains of the PID baseline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct PidSection {
    pub kp: [f64; 3],
    pub ki: [f64; 3],
    pub kd: [f64; 3],
}

impl Default for PidSection {
    fn default() -> Self {
        let g = PidGains::default();
        Self {
            kp: g.kp.into(),
            ki: g.ki.into(),
            kd: g.kd.into(),
        }
    }
}

/// The `[fuzzy]` section: memberships, singletons and the rule table by label.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct FuzzySection {
    pub means: [f64; SETS],
    pub sigma: f64,
    pub singletons: [f64; SETS],
    /// Rows: error set NL..PL; columns: error-rate set NL..PL; entries: output labels.
    pub rules: [[String; SETS]; SETS],
}

impl Default for FuzzySection {
    fn default() -> Self {
        let p = FuzzySpec::paper();
        Self {
            means: p.means,
            sigma: p.sigma,
            singletons: p.singletons,
            rules: p.rules.map(|row| row.map(|r| LABELS[r].to_string())),
        }
    }
}

impl RobotSection {
    /// The frame: four finite anchors, no two within a micrometre of each other.
    pub(crate) fn validate(&self) -> Result<Frame, ConfigError> {
        let mut anchors = [Vec3::zeros(); 4];
        for (i, a) in self.anchors_m.iter().enumerate() {
            anchors[i] = vec3_finite(&format!("robot.anchors-m[{i}]"), a)?;
        }
        for i in 0..4 {
            for j in i + 1..4 {
                if (anchors[i] - anchors[j]).norm() < 1e-6 {
                    return Err(ConfigError::invalid(
                        format!("robot.anchors-m[{j}]"),
                        fmt3(&self.anchors_m[j]),
                        format!("coincides with anchor {i}"),
                    ));
                }
            }
        }
        Ok(Frame { anchors_m: anchors })
    }
}

impl PlantSection {
    /// The plant's parameters; the substeps must be 1 to 1000 (the scenario takes them and the
    /// integrator as they are).
    pub(crate) fn validate(&self) -> Result<PlantParams, ConfigError> {
        let plant = PlantParams {
            mass_kg: positive("plant.mass-kg", self.mass_kg)?,
            gravity_m_s2: non_negative("plant.gravity-m-s2", self.gravity_m_s2)?,
            viscous_n_s_m: vec3_non_negative("plant.viscous-n-s-m", &self.viscous_n_s_m)?,
            coulomb_n: vec3_non_negative("plant.coulomb-n", &self.coulomb_n)?,
        };
        if !(1..=1000).contains(&self.substeps) {
            return Err(ConfigError::invalid(
                "plant.substeps",
                self.substeps,
                "must be between 1 and 1000",
            ));
        }
        Ok(plant)
    }
}

/// What the `[simulation]` section validates to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Simulation {
    /// Control period, seconds.
    pub(crate) dt_s: f64,
    /// Control steps in the run (1 to 1e9).
    pub(crate) steps: u64,
    pub(crate) divergence_limit_m: f64,
}

impl SimulationSection {
    /// The period (at most 0.1 s), the number of steps the duration gives, the divergence limit.
    pub(crate) fn validate(&self) -> Result<Simulation, ConfigError> {
        let dt_s = positive("simulation.dt-s", self.dt_s)?;
        if dt_s > 0.1 {
            return Err(ConfigError::invalid("simulation.dt-s", dt_s, "must be at most 0.1 s"));
        }
        let duration_s = positive("simulation.duration-s", self.duration_s)?;
        let steps = (duration_s / dt_s).round();
        if !(1.0..=1e9).contains(&steps) {
            return Err(ConfigError::invalid(
                "simulation.duration-s",
                duration_s,
                format!("gives {steps} steps of {dt_s} s; must be 1 to 1e9"),
            ));
        }
        Ok(Simulation {
            dt_s,
            steps: steps as u64,
            divergence_limit_m: positive("simulation.divergence-limit-m", self.divergence_limit_m)?,
        })
    }
}

impl TrajectorySection {
    pub(crate) fn validate(&self) -> Result<Path, ConfigError> {
        let shape = match self.kind {
            TrajectoryKind::Circle => Trajectory::Circle {
                centre_m: vec3_finite("trajectory.centre-m", &self.centre_m)?,
                radius_m: non_negative("trajectory.radius-m", self.radius_m)?,
                period_s: positive("trajectory.period-s", self.period_s)?,
            },
            TrajectoryKind::Helix => Trajectory::Helix {
                centre_m: vec3_finite("trajectory.centre-m", &self.centre_m)?,
                radius_m: non_negative("trajectory.radius-m", self.radius_m)?,
                period_s: positive("trajectory.period-s", self.period_s)?,
                rise_m_s: finite("trajectory.rise-m-s", self.rise_m_s)?,
            },
            TrajectoryKind::PointToPoint => Trajectory::PointToPoint {
                from_m: vec3_finite("trajectory.from-m", &self.from_m)?,
                to_m: vec3_finite("trajectory.to-m", &self.to_m)?,
                duration_s: positive("trajectory.move-duration-s", self.move_duration_s)?,
            },
        };
        Ok(Path {
            shape,
            ease_in_s: non_negative("trajectory.ease-in-s", self.ease_in_s)?,
        })
    }
}

impl InitialStateSection {
    /// The start, which must lie where the cables of `frame` span space (off the anchors and
    /// their plane).
    pub(crate) fn validate(&self, frame: &Frame) -> Result<State, ConfigError> {
        let initial = State {
            position_m: vec3_finite("initial-state.position-m", &self.position_m)?,
            velocity_m_s: vec3_finite("initial-state.velocity-m-s", &self.velocity_m_s)?,
        };
        let j = frame.jacobian(&initial.position_m);
        if j.and_then(|j| tension::pseudo_inverse(&j, &Vec3::zeros())).is_none() {
            return Err(ConfigError::invalid(
                "initial-state.position-m",
                fmt3(&self.position_m),
                "lies on an anchor or in the anchor plane",
            ));
        }
        Ok(initial)
    }
}

impl DisturbanceSection {
    pub(crate) fn validate(&self) -> Result<Disturbance, ConfigError> {
        Ok(match self.kind {
            DisturbanceKind::None => Disturbance::None,
            DisturbanceKind::Sinusoid => Disturbance::Sinusoid {
                amplitude_n: vec3_finite("disturbance.amplitude-n", &self.amplitude_n)?,
                omega_rad_s: finite("disturbance.omega-rad-s", self.omega_rad_s)?,
                start_s: non_negative("disturbance.start-s", self.start_s)?,
            },
        })
    }
}

impl ControllerSection {
    /// The tension distribution, its bounds checked where it has them (the rate-limited one
    /// steps at most `tension_rate_n_s` per control period `dt_s`).
    pub(crate) fn tension_method(&self, tension_rate_n_s: f64, dt_s: f64) -> Result<TensionMethod, ConfigError> {
        Ok(match self.tension {
            TensionName::PseudoInverse => TensionMethod::PseudoInverse,
            TensionName::Feasible | TensionName::FeasibleMidpoint | TensionName::RateLimited => {
                let min_n = non_negative("controller.tension-min-n", self.tension_min_n)?;
                let max_n = positive("controller.tension-max-n", self.tension_max_n)?;
                if max_n <= min_n {
                    return Err(ConfigError::invalid(
                        "controller.tension-max-n",
                        max_n,
                        "must be above controller.tension-min-n",
                    ));
                }
                match self.tension {
                    TensionName::Feasible => TensionMethod::Feasible { min_n, max_n },
                    TensionName::FeasibleMidpoint => TensionMethod::FeasibleMidpoint { min_n, max_n },
                    _ => TensionMethod::RateLimited {
                        min_n,
                        max_n,
                        max_step_n: tension_rate_n_s * dt_s,
                    },
                }
            }
        })
    }
}

impl FuzzySection {
    pub(crate) fn validate(&self) -> Result<FuzzySpec, ConfigError> {
        for (i, &m) in self.means.iter().enumerate() {
            finite(&format!("fuzzy.means[{i}]"), m)?;
            if i > 0 && m <= self.means[i - 1] {
                return Err(ConfigError::invalid(
                    format!("fuzzy.means[{i}]"),
                    m,
                    "means must increase from NL to PL",
                ));
            }
        }
        let sigma = positive("fuzzy.sigma", self.sigma)?;
        if sigma < 1e-3 {
            return Err(ConfigError::invalid(
                "fuzzy.sigma",
                sigma,
                "must be at least 0.001 (memberships underflow)",
            ));
        }
        for (i, &s) in self.singletons.iter().enumerate() {
            finite(&format!("fuzzy.singletons[{i}]"), s)?;
        }
        let mut rules = [[0; SETS]; SETS];
        for (i, row) in self.rules.iter().enumerate() {
            for (j, label) in row.iter().enumerate() {
                rules[i][j] = LABELS.iter().position(|l| l == label).ok_or_else(|| {
                    ConfigError::invalid(
                        format!("fuzzy.rules[{i}][{j}]"),
                        format!("{label:?}"),
                        format!("must be one of {}", LABELS.join(", ")),
                    )
                })?;
            }
        }
        Ok(FuzzySpec {
            means: self.means,
            sigma,
            singletons: self.singletons,
            rules,
        })
    }
}
