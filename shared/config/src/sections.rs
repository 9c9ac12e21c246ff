//! The sections that describe the robot, the run and the controller: `[robot]`, `[plant]`,
//! `[simulation]`, `[trajectory]`, `[initial-state]`, `[disturbance]`, `[controller]`, `[pid]`
//! and `[fuzzy]`, with the validation of each part.

use crate::check::*;
use cdpr_model::dynamics::{Integrator, PlantParams};
use cdpr_model::fuzzy::{FuzzySpec, LABELS, SETS};
use cdpr_model::gains::PidGains;
use cdpr_model::kinematics::Frame;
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
