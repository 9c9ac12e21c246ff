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

    /// The six vectors' names, in the order of [`Gains::named`] (and of a file's keys).
    pub const NAMES: [&'static str; 6] = ["kp", "ki", "kd", "ko", "c", "ks"];

    /// Named gain vectors, for messages and files.
    pub fn named(&self) -> [(&'static str, Vec3); 6] {
        let v = [self.kp, self.ki, self.kd, self.ko, self.c, self.ks];
        std::array::from_fn(|i| (Self::NAMES[i], v[i]))
    }
}

/// Why a set of gains was refused: which vector, which axis, the value, and what it broke.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum GainError {
    /// No controller may run with it.
    #[error("{name}[{axis}] = {value}: must be zero or positive, and finite")]
    Invalid {
        name: &'static str,
        axis: usize,
        value: f64,
    },
    /// Outside the range a running controller accepts from a push.
    #[error("{name}[{axis}] = {value}: outside the safe envelope [{min}, {max}] (gains-envelope.{name})")]
    OutsideEnvelope {
        name: &'static str,
        axis: usize,
        value: f64,
        min: f64,
        max: f64,
    },
}

impl GainError {
    /// The vector and axis of the refused value.
    pub fn at(&self) -> (&'static str, usize) {
        match *self {
            GainError::Invalid { name, axis, .. } | GainError::OutsideEnvelope { name, axis, .. } => (name, axis),
        }
    }

    /// The refused value.
    pub fn value(&self) -> f64 {
        match *self {
            GainError::Invalid { value, .. } | GainError::OutsideEnvelope { value, .. } => value,
        }
    }
}

/// The range, inclusive, of each gain that a running controller accepts from a push, per
/// vector in the order of [`Gains::named`]. By default the tuner's search bounds, so that any
/// gains the tuner can find are accepted and a typing error of a factor of a thousand is not.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Envelope {
    pub ranges: [(f64, f64); 6],
}

impl Envelope {
    /// The tuner's bounds for the fuzzy PID gains kp, ki, kd and ko (phase 1).
    pub const FUZZY_GAINS: (f64, f64) = (0.1, 100.0);
    /// The tuner's bounds for the sliding-surface slope c (phase 2).
    pub const SLIDING_SLOPE: (f64, f64) = (0.001, 10.0);
    /// The switching gain Ks, which the tuner does not search: up to 50 N (the paper's 7 N
    /// sevenfold), a third of the default largest tension.
    pub const SWITCHING_GAIN: (f64, f64) = (0.0, 50.0);

    /// The tuner's bounds (see [`Envelope`]).
    pub const fn tuner() -> Self {
        let f = Self::FUZZY_GAINS;
        Self {
            ranges: [f, f, f, f, Self::SLIDING_SLOPE, Self::SWITCHING_GAIN],
        }
    }

    /// `gains` checked ([`Gains::check`]) and within the envelope.
    pub fn check(&self, gains: &Gains) -> Result<(), GainError> {
        gains.check()?;
        for ((name, v), (min, max)) in gains.named().into_iter().zip(self.ranges) {
            for (axis, &value) in v.iter().enumerate() {
                if !(min..=max).contains(&value) {
                    return Err(GainError::OutsideEnvelope {
                        name,
                        axis,
                        value,
                        min,
                        max,
                    });
                }
            }
        }
        Ok(())
    }
}

impl Default for Envelope {
    fn default() -> Self {
        Self::tuner()
    }
}

impl Gains {
    /// The one check of gains, wherever they come from (a file, a push, the tuner): every value
    /// finite and not negative.
    pub fn check(&self) -> Result<(), GainError> {
        for (name, v) in self.named() {
            for (axis, &value) in v.iter().enumerate() {
                if !(value.is_finite() && value >= 0.0) {
                    return Err(GainError::Invalid { name, axis, value });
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
            Err(GainError::Invalid {
                name: "kd",
                axis: 1,
                value: -1.0
            })
        );
        g.kd.y = 1.0;
        g.ks.z = f64::NAN;
        assert_eq!(g.check().map_err(|e| e.at()), Err(("ks", 2)));
    }

    #[test]
    fn the_envelope_refuses_gains_outside_the_tuners_bounds_by_vector_axis_and_range() {
        let envelope = Envelope::tuner();
        assert_eq!(envelope.check(&Gains::paper()), Ok(()));
        let mut g = Gains::paper();
        g.ko.z = 790.69;
        let e = envelope.check(&g).expect_err("ten times the tuner's bound");
        assert_eq!(
            e,
            GainError::OutsideEnvelope {
                name: "ko",
                axis: 2,
                value: 790.69,
                min: 0.1,
                max: 100.0
            }
        );
        assert!(e.to_string().contains("gains-envelope.ko"), "{e}");
        // The bounds themselves are inside; an invalid value is refused as invalid first.
        g.ko.z = 100.0;
        g.c.x = 0.001;
        assert_eq!(envelope.check(&g), Ok(()));
        g.ks.y = f64::NAN;
        assert!(matches!(
            envelope.check(&g),
            Err(GainError::Invalid {
                name: "ks",
                axis: 1,
                ..
            })
        ));
    }

    #[test]
    fn fuzzy_vector_round_trips() {
        let g = Gains::paper();
        let v = g.fuzzy_vector();
        assert_eq!(v[4], g.ki.y);
        assert_eq!(Gains::default().with_fuzzy_vector(&v), g);
    }
}
