//! Controller gains: the fuzzy PID's four per-axis gains and the sliding-mode terms.
//!
//! These are what the tuner optimises, what a gains file holds and what can be pushed to a
//! running controller. All gains are diagonal (one value per axis x, y, z).

use crate::Vec3;

/// The gains of the robust fuzzy PID (paper eq 27); the fuzzy PID uses `kp, ki, kd, ko`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// Scales the error into the fuzzy system's first input, 1/m.
    pub kp: Vec3,
    /// Scales the integral of the fuzzy output, 1/s.
    pub ki: Vec3,
    /// Scales the error rate into the fuzzy system's second input, s/m.
    pub kd: Vec3,
    /// Output gain, newtons.
    pub ko: Vec3,
    /// Sliding-surface slope, `sigma = edot + c e`, 1/s.
    pub c: Vec3,
    /// Switching gain, newtons.
    pub ks: Vec3,
}

impl Gains {
    /// The paper's gains (section 7): phase-1 fuzzy PID gains, phase-2 `c`, and `Ks = 7 N`.
    pub fn paper() -> Self {
        Self {
            kp: Vec3::new(2.3813, 0.8393, 3.500),
            ki: Vec3::new(39.4577, 36.7564, 77.0781),
            kd: Vec3::new(1.5320, 1.750, 6.0350),
            ko: Vec3::new(80.7500, 88.0161, 79.0690),
            c: Vec3::new(1.4356, 0.7418, 0.4811),
            ks: Vec3::new(7.0, 7.0, 7.0),
        }
    }

    /// The twelve fuzzy PID gains in tuning order: kp, ki, kd, ko, each x, y, z.
    pub fn fuzzy_vector(&self) -> [f64; 12] {
        let mut v = [0.0; 12];
        for (k, g) in [self.kp, self.ki, self.kd, self.ko].iter().enumerate() {
            v[3 * k..3 * k + 3].copy_from_slice(g.as_slice());
        }
        v
    }

    /// These gains with the twelve fuzzy PID gains replaced (order of [`Gains::fuzzy_vector`]).
    pub fn with_fuzzy_vector(mut self, v: &[f64; 12]) -> Self {
        self.kp = Vec3::new(v[0], v[1], v[2]);
        self.ki = Vec3::new(v[3], v[4], v[5]);
        self.kd = Vec3::new(v[6], v[7], v[8]);
        self.ko = Vec3::new(v[9], v[10], v[11]);
        self
    }

    /// Named gain vectors, for messages and files.
    pub fn named(&self) -> [(&'static str, Vec3); 6] {
        [
            ("kp", self.kp),
            ("ki", self.ki),
            ("kd", self.kd),
            ("ko", self.ko),
            ("c", self.c),
            ("ks", self.ks),
        ]
    }
}

/// A gain no controller may run with: which vector, which axis, and the value.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("{name}[{axis}] = {value}: must be zero or positive, and finite")]
pub struct GainError {
    pub name: &'static str,
    pub axis: usize,
    pub value: f64,
}

impl Gains {
    /// The one check of gains, wherever they come from (a file, a push, the tuner): every value
    /// finite and not negative.
    pub fn check(&self) -> Result<(), GainError> {
        for (name, v) in self.named() {
            for (axis, &value) in v.iter().enumerate() {
                if !(value.is_finite() && value >= 0.0) {
                    return Err(GainError { name, axis, value });
                }
            }
        }
        Ok(())
    }
}

impl Default for Gains {
    fn default() -> Self {
        Self::paper()
    }
}

/// Gains of the plain PID baseline with gravity feed-forward.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidGains {
    /// N/m.
    pub kp: Vec3,
    /// N/(m s).
    pub ki: Vec3,
    /// N s/m.
    pub kd: Vec3,
}

impl Default for PidGains {
    /// A well-damped baseline for the paper's 5 kg end-effector (about 9 rad/s, damping 0.9).
    fn default() -> Self {
        Self {
            kp: Vec3::repeat(400.0),
            ki: Vec3::repeat(200.0),
            kd: Vec3::repeat(80.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gains_that_are_negative_or_not_finite_are_named_by_vector_and_axis() {
        assert_eq!(Gains::paper().check(), Ok(()));
        let mut g = Gains::paper();
        g.kd.y = -1.0;
        assert_eq!(
            g.check(),
            Err(GainError {
                name: "kd",
                axis: 1,
                value: -1.0
            })
        );
        g.kd.y = 1.0;
        g.ks.z = f64::NAN;
        assert_eq!(g.check().map_err(|e| (e.name, e.axis)), Err(("ks", 2)));
    }

    #[test]
    fn fuzzy_vector_round_trips() {
        let g = Gains::paper();
        let v = g.fuzzy_vector();
        assert_eq!(v[4], g.ki.y);
        assert_eq!(Gains::default().with_fuzzy_vector(&v), g);
    }
}
