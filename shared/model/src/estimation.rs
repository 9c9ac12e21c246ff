//! How far the controller's state estimate was from the truth: the plant side compares the
//! position and velocity each accepted command was computed from (`TensionCommand`'s estimate)
//! with the true state of that tick. Zero where the controller is shown the true state.
//! Counted after a settling time (the first second, as the tension activity), metres and m/s.

use crate::Vec3;

/// The `estimate` section of the books.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct EstimateError {
    /// Counted from this time on, seconds.
    pub from_s: f64,
    /// Ticks counted (each with a command computed for it).
    pub samples: u64,
    /// RMS of the velocity error's norm, m/s.
    pub velocity_rmse_m_s: f64,
    /// The largest velocity error's norm, m/s.
    pub velocity_max_m_s: f64,
    /// RMS of the position error's norm, metres.
    pub position_rmse_m: f64,
}

impl EstimateError {
    /// No error at all: the controller was shown the true state.
    pub fn is_exact(&self) -> bool {
        self.velocity_max_m_s == 0.0 && self.position_rmse_m == 0.0
    }

    /// One line for a summary.
    pub fn line(&self) -> String {
        format!(
            "state estimate after {} s: velocity error {:.2} mm/s RMS, {:.2} mm/s at most; position error {:.3} mm RMS ({} ticks)",
            self.from_s,
            self.velocity_rmse_m_s * 1e3,
            self.velocity_max_m_s * 1e3,
            self.position_rmse_m * 1e3,
            self.samples
        )
    }
}

/// Accumulates [`EstimateError`], tick by tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimateAccumulator {
    from_s: f64,
    samples: u64,
    velocity_sq: f64,
    velocity_max: f64,
    position_sq: f64,
}

impl EstimateAccumulator {
    pub fn new(from_s: f64) -> Self {
        Self {
            from_s,
            samples: 0,
            velocity_sq: 0.0,
            velocity_max: 0.0,
            position_sq: 0.0,
        }
    }

    /// The tick at `t_s`: the estimate a command was computed from against the true state. A
    /// NaN estimate (a controller that wrote none) is not counted.
    #[inline(always)]
    pub fn push(&mut self, t_s: f64, estimated: (&Vec3, &Vec3), truth: (&Vec3, &Vec3)) {
        let dv = (estimated.1 - truth.1).norm_squared();
        let dp = (estimated.0 - truth.0).norm_squared();
        if t_s >= self.from_s && (dv + dp).is_finite() {
            self.samples += 1;
            self.velocity_sq += dv;
            self.position_sq += dp;
            self.velocity_max = self.velocity_max.max(dv);
        }
    }

    pub fn finish(&self) -> EstimateError {
        let n = self.samples.max(1) as f64;
        EstimateError {
            from_s: self.from_s,
            samples: self.samples,
            velocity_rmse_m_s: (self.velocity_sq / n).sqrt(),
            velocity_max_m_s: self.velocity_max.sqrt(),
            position_rmse_m: (self.position_sq / n).sqrt(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_estimate_error_is_the_rms_and_largest_norm_after_the_settling_time() {
        let mut a = EstimateAccumulator::new(1.0);
        let zero = Vec3::zeros();
        // Before 1 s, a large error that must not count; after it, 3-4-5 and 0 alternately.
        a.push(0.5, (&zero, &Vec3::new(9.0, 0.0, 0.0)), (&zero, &zero));
        a.push(
            1.0,
            (&Vec3::new(0.0, 0.0, 2.0), &Vec3::new(3.0, 4.0, 0.0)),
            (&zero, &zero),
        );
        a.push(1.001, (&zero, &zero), (&zero, &zero));
        a.push(1.002, (&Vec3::repeat(f64::NAN), &zero), (&zero, &zero));
        let e = a.finish();
        assert_eq!(e.samples, 2);
        assert!((e.velocity_rmse_m_s - (25.0f64 / 2.0).sqrt()).abs() < 1e-12, "{e:?}");
        assert_eq!(e.velocity_max_m_s, 5.0);
        assert!((e.position_rmse_m - 2.0f64.sqrt()).abs() < 1e-12);
    }
}
