//! Tracking metrics (paper eq 37 and section 7): ITAE, RMSE and MAE.
//!
//! On the error `e = P_d - P` sampled at each control step `t_k` (rectangle rule):
//! ITAE per axis is `sum t_k |e_a(t_k)| dt` and overall the Euclidean norm of the three
//! (the paper's `||ITAE||`); RMSE and MAE are the root mean square and the maximum of the
//! error norm `|e(t_k)|`, and per axis of `|e_a(t_k)|`. Metres, seconds.

use crate::Vec3;

/// Per-axis values (x, y, z).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AxisMetrics {
    pub itae: [f64; 3],
    pub rmse_m: [f64; 3],
    pub mae_m: [f64; 3],
}

/// The metrics of one run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Metrics {
    /// Norm of the per-axis ITAE, m s^2.
    pub itae: f64,
    /// RMS of the error norm, metres.
    pub rmse_m: f64,
    /// Maximum of the error norm, metres.
    pub mae_m: f64,
    pub per_axis: AxisMetrics,
    /// Number of samples the metrics are taken over.
    pub samples: u64,
}

/// Accumulates the metrics sample by sample, without allocating.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MetricsAccumulator {
    dt_s: f64,
    samples: u64,
    itae: Vec3,
    sum_sq_norm: f64,
    /// Squared, so a step needs no square root.
    max_sq_norm: f64,
    sum_sq_axis: Vec3,
    max_abs_axis: Vec3,
}

impl MetricsAccumulator {
    /// An empty accumulator for samples `dt_s` apart.
    pub fn new(dt_s: f64) -> Self {
        Self {
            dt_s,
            samples: 0,
            itae: Vec3::zeros(),
            sum_sq_norm: 0.0,
            max_sq_norm: 0.0,
            sum_sq_axis: Vec3::zeros(),
            max_abs_axis: Vec3::zeros(),
        }
    }

    /// Adds the error `e_m` sampled at time `t_s`.
    #[inline(always)]
    pub fn push(&mut self, t_s: f64, e_m: &Vec3) {
        let abs = e_m.abs();
        let weight = t_s * self.dt_s;
        for c in 0..3 {
            self.itae[c] = itae_step(self.itae[c], e_m[c], weight);
        }
        let sq = e_m.component_mul(e_m);
        let sq_norm = squared_norm(&(*e_m).into());
        self.sum_sq_norm += sq_norm;
        self.max_sq_norm = self.max_sq_norm.max(sq_norm);
        self.sum_sq_axis += sq;
        self.max_abs_axis = self.max_abs_axis.sup(&abs);
        self.samples += 1;
    }

    /// The metrics so far (zeros before the first sample).
    pub fn finish(&self) -> Metrics {
        let n = self.samples.max(1) as f64;
        let rms_axis = (self.sum_sq_axis / n).map(f64::sqrt);
        let (itae, rmse_m, mae_m) = norms(&self.itae.into(), self.sum_sq_norm, self.max_sq_norm, self.samples);
        Metrics {
            itae,
            rmse_m,
            mae_m,
            per_axis: AxisMetrics {
                itae: self.itae.into(),
                rmse_m: rms_axis.into(),
                mae_m: self.max_abs_axis.into(),
            },
            samples: self.samples,
        }
    }
}

/// The `q` quantile (0 to 1) of `sorted` (ascending, not empty), interpolated linearly
/// between the two nearest values: `q = 0.5` is the median, the mean of the middle two for an
/// even count.
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    let pos = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

/// One axis of the ITAE's sum: the error's magnitude weighted by its time (`weight`: the
/// sample's time times the period). The episode's books and the lanes' (`batch`) both add so.
#[inline(always)]
pub(crate) fn itae_step(itae: f64, e_m: f64, weight: f64) -> f64 {
    itae + e_m.abs() * weight
}

/// The run's three figures from its books: the ITAE's norm over the axes' sums `itae`, the RMS
/// of the error's norm from the sum of its squares `sum_sq` over `samples` (at least one), the
/// largest norm from the largest square `max_sq`; `(itae, rmse_m, mae_m)`. The episode's books
/// and the lanes' both finish so.
#[inline(always)]
pub(crate) fn norms(itae: &[f64; 3], sum_sq: f64, max_sq: f64, samples: u64) -> (f64, f64, f64) {
    (
        squared_norm(itae).sqrt(),
        (sum_sq / samples.max(1) as f64).sqrt(),
        max_sq.sqrt(),
    )
}

/// The squared norm of an error, summed from the first axis (as `sum` of the squares does).
#[inline(always)]
pub(crate) fn squared_norm(e_m: &[f64; 3]) -> f64 {
    e_m[0] * e_m[0] + e_m[1] * e_m[1] + e_m[2] * e_m[2]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate_between_the_nearest_values() {
        assert_eq!(quantile(&[1.0, 2.0, 3.0], 0.5), 2.0);
        assert_eq!(quantile(&[1.0, 2.0, 3.0, 10.0], 0.5), 2.5);
        assert_eq!(quantile(&[1.0, 2.0, 3.0, 5.0, 9.0], 0.25), 2.0);
        assert_eq!(quantile(&[1.0, 2.0, 3.0, 5.0, 9.0], 0.75), 5.0);
        assert_eq!(quantile(&[4.0, 8.0], 0.25), 5.0);
        assert_eq!(quantile(&[7.0], 0.9), 7.0);
        assert_eq!(quantile(&[1.0, 2.0], 1.5), 2.0, "q is clamped to [0, 1]");
    }

    #[test]
    fn a_constant_error_gives_known_metrics() {
        // e = (3, 0, 4) mm for 1000 samples 1 ms apart: |e| = 5 mm everywhere.
        let mut acc = MetricsAccumulator::new(1e-3);
        for k in 0..1000 {
            acc.push(k as f64 * 1e-3, &Vec3::new(3e-3, 0.0, 4e-3));
        }
        let m = acc.finish();
        assert!((m.rmse_m - 5e-3).abs() < 1e-15);
        assert!((m.mae_m - 5e-3).abs() < 1e-15);
        // ITAE_x = 3e-3 * sum_k t_k dt = 3e-3 * dt^2 * (0 + ... + 999) = 3e-3 * 0.4995.
        let t_sum = 1e-6 * 999.0 * 1000.0 / 2.0;
        assert!((m.per_axis.itae[0] - 3e-3 * t_sum).abs() < 1e-15);
        assert!((m.itae - 5e-3 * t_sum).abs() < 1e-15);
        assert_eq!(m.per_axis.rmse_m[1], 0.0);
        assert_eq!(m.samples, 1000);
    }

    #[test]
    fn a_sine_error_has_rms_amplitude_over_root_two_and_max_amplitude() {
        let mut acc = MetricsAccumulator::new(1e-3);
        let n = 20_000;
        for k in 0..n {
            let t = k as f64 * 1e-3;
            acc.push(t, &Vec3::new(0.0, 2e-3 * (std::f64::consts::PI * t).sin(), 0.0));
        }
        let m = acc.finish();
        assert!((m.rmse_m - 2e-3 / 2f64.sqrt()).abs() < 1e-9);
        assert!((m.mae_m - 2e-3).abs() < 1e-9);
        assert_eq!(m.per_axis.mae_m[0], 0.0);
    }

    #[test]
    fn the_largest_error_sets_the_mae_whatever_its_sign() {
        let mut acc = MetricsAccumulator::new(1e-3);
        acc.push(0.0, &Vec3::new(-0.01, 0.0, 0.0));
        acc.push(0.001, &Vec3::new(0.002, 0.0, 0.0));
        let m = acc.finish();
        assert_eq!(m.mae_m, 0.01);
        assert_eq!(m.per_axis.mae_m[0], 0.01);
    }
}
