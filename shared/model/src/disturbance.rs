//! External forces on the end-effector: the `d` of `m Pddot = -J^T T + m g + d`.
//!
//! The paper's disturbance (section 7) is `d(t) = (4, 2, 4) sin(10 t)` N, "added to the tau
//! vector". Newtons, seconds.

use crate::Vec3;

/// An external force as a function of time.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Disturbance {
    /// No external force.
    #[default]
    None,
    /// `amplitude_n * sin(omega (t - start))` from `start_s` on, zero before.
    Sinusoid {
        amplitude_n: Vec3,
        omega_rad_s: f64,
        start_s: f64,
    },
}

impl Disturbance {
    /// The paper's `(4, 2, 4) sin(10 t)` N from t = 0.
    pub fn paper() -> Self {
        Disturbance::Sinusoid {
            amplitude_n: Vec3::new(4.0, 2.0, 4.0),
            omega_rad_s: 10.0,
            start_s: 0.0,
        }
    }

    /// The force at time `t_s`, newtons.
    #[inline]
    pub fn at(&self, t_s: f64) -> Vec3 {
        match *self {
            Disturbance::None => Vec3::zeros(),
            Disturbance::Sinusoid {
                amplitude_n,
                omega_rad_s,
                start_s,
            } => {
                if t_s < start_s {
                    Vec3::zeros()
                } else {
                    amplitude_n * (omega_rad_s * (t_s - start_s)).sin()
                }
            }
        }
    }

    /// Whether this is the no-force case.
    pub fn is_none(&self) -> bool {
        matches!(self, Disturbance::None)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_disturbance_peaks_at_its_amplitude() {
        let d = Disturbance::paper().at(std::f64::consts::PI / 20.0);
        assert!((d - Vec3::new(4.0, 2.0, 4.0)).norm() < 1e-12);
    }

    #[test]
    fn a_delayed_sinusoid_is_zero_before_its_start() {
        let d = Disturbance::Sinusoid {
            amplitude_n: Vec3::repeat(1.0),
            omega_rad_s: 10.0,
            start_s: 2.0,
        };
        assert_eq!(d.at(1.9), Vec3::zeros());
        assert!(d.at(2.1).norm() > 0.0);
    }
}
