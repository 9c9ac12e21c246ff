//! The `[realism]` section: how far the plant and the sensing are from the paper's ideal ones.

use crate::check::*;
use cdpr_model::realism::{MAX_DELAY_TICKS, Realism, Sensing};
use serde::{Deserialize, Serialize};

/// `realism.setting`: the preset the `[realism]` fields start from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RealismSetting {
    /// The paper's plant: cables push, ideal winches, the true state, no delay.
    Ideal,
    /// Pull-only cables, 0.1 mm encoders with 0.05 mm of noise, 5 ms winch lag at most
    /// 20 kN/s, a one-tick delay (`cdpr_model::realism::Realism::realistic`). The default: a rig's
    /// results should mean something for a real robot.
    #[default]
    Realistic,
}

/// `realism.sensing`: what the controller is shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SensingName {
    /// The true position and velocity.
    Truth,
    /// Cable-length encoders, forward kinematics and a filtered difference.
    Encoders,
}

/// The `[realism]` section: how far the plant and the sensing are from the paper's ideal ones.
/// `setting` picks a preset; each field given overrides it.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RealismSection {
    pub setting: RealismSetting,
    /// Cables only pull: a negative command leaves the cable slack.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pull_only: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sensing: Option<SensingName>,
    /// One encoder count, metres (0: exact lengths).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub encoder_resolution_m: Option<f64>,
    /// Standard deviation of the noise on each measured length, metres.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub length_noise_m: Option<f64>,
    /// Cut-off of the velocity estimate's low-pass, hertz.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub velocity_cutoff_hz: Option<f64>,
    /// Time constant of each winch's tension, seconds (0: none).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub actuator_lag_s: Option<f64>,
    /// Largest rate of change of a winch's tension, N/s (inf: none).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tension_rate_n_s: Option<f64>,
    /// Ticks from a state to the application of the tension computed from it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub delay_ticks: Option<u32>,
    /// The winches' tension step, newtons (0: none; a CiA 402 drive's per mille of its rated
    /// torque, through gear and drum).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tension_quantum_n: Option<f64>,
    /// The plant's mass over `plant.mass-kg` (a payload the controller's model does not know).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub payload_factor: Option<f64>,
    /// Seed of the sensor noise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
}

impl RealismSection {
    /// The checked realism.
    pub fn validate(&self) -> Result<Realism, ConfigError> {
        let mut r = match self.setting {
            RealismSetting::Ideal => Realism::IDEAL,
            RealismSetting::Realistic => Realism::realistic(),
        };
        let (mut resolution_m, mut noise_m, mut cutoff_hz) = match r.sensing {
            Sensing::Encoders {
                resolution_m,
                noise_m,
                velocity_cutoff_hz,
            } => (resolution_m, noise_m, velocity_cutoff_hz),
            Sensing::Truth => (1e-4, 0.0, cdpr_model::sensing::DEFAULT_VELOCITY_CUTOFF_HZ),
        };
        let mut encoders = matches!(r.sensing, Sensing::Encoders { .. });
        if let Some(v) = self.pull_only {
            r.pull_only = v;
        }
        if let Some(v) = self.sensing {
            encoders = v == SensingName::Encoders;
        }
        if let Some(v) = self.encoder_resolution_m {
            resolution_m = non_negative("realism.encoder-resolution-m", v)?;
        }
        if let Some(v) = self.length_noise_m {
            noise_m = non_negative("realism.length-noise-m", v)?;
        }
        if let Some(v) = self.velocity_cutoff_hz {
            cutoff_hz = positive("realism.velocity-cutoff-hz", v)?;
        }
        r.sensing = if encoders {
            Sensing::Encoders {
                resolution_m,
                noise_m,
                velocity_cutoff_hz: cutoff_hz,
            }
        } else {
            Sensing::Truth
        };
        if let Some(v) = self.actuator_lag_s {
            r.actuator_lag_s = non_negative("realism.actuator-lag-s", v)?;
        }
        if let Some(v) = self.tension_rate_n_s {
            if v.is_nan() || v <= 0.0 {
                return Err(ConfigError::invalid(
                    "realism.tension-rate-n-s",
                    v,
                    "must be positive (inf: no limit)",
                ));
            }
            r.tension_rate_n_s = v;
        }
        if let Some(v) = self.delay_ticks {
            if v > MAX_DELAY_TICKS {
                return Err(ConfigError::invalid(
                    "realism.delay-ticks",
                    v,
                    format!("must be at most {MAX_DELAY_TICKS}"),
                ));
            }
            r.delay_ticks = v;
        }
        if let Some(v) = self.payload_factor {
            r.payload_factor = positive("realism.payload-factor", v)?;
        }
        if let Some(v) = self.tension_quantum_n {
            r.tension_quantum_n = non_negative("realism.tension-quantum-n", v)?;
        }
        if let Some(v) = self.seed {
            r.seed = v;
        }
        Ok(r)
    }
}
