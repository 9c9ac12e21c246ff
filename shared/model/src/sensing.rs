//! Winch-side sensing: what the controller knows of the end-effector when all it reads is the
//! four cable-length encoders.
//!
//! [`Encoders`] round each length to a whole number of counts; [`PositionEstimator`] turns
//! those lengths back into a position by forward kinematics ([`Frame::forward_kinematics`],
//! the inverse of paper eq 2), warm-started from its last estimate, and into a velocity by
//! low-pass filtering the finite difference of successive positions. Metres, seconds, m/s.
//!
//! Where the fit is good enough: with 0.1 mm counts (at most 0.05 mm off per cable) the position
//! is within 0.2 mm of the truth for x, y in [0.5, 3.5] m and z in [0.3, 2.2] m in the paper's
//! frame, worst case over every rounding, not only on average. Higher up the cables flatten and
//! a length error moves the fit vertically by `length / (3 m - z)` times itself: above the frame
//! centre that factor passes 4, so 0.05 mm per cable becomes more than 0.2 mm, from z = 2.27 m.
//! The paper's circle (z = 1.5 m) is well inside.

use crate::kinematics::Frame;
use crate::real::Real;
use crate::{Vec3, Vec4};
use std::f64::consts::PI;

/// The velocity filter's cut-off when nothing else is asked for. At 1 kHz it lags by 3.2 ms, and
/// 0.1 mm counts leave about 13 mm/s RMS (36 mm/s at worst) of noise on the paper's circle.
pub const DEFAULT_VELOCITY_CUTOFF_HZ: f64 = 50.0;

/// The four winch encoders: each reads its cable's length rounded to the nearest count.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Encoders {
    /// One count, metres; zero reads lengths exactly.
    pub resolution_m: f64,
}

impl Encoders {
    /// The lengths as the encoders read them, metres.
    pub fn quantise(&self, lengths_m: &Vec4) -> Vec4 {
        if self.resolution_m == 0.0 {
            return *lengths_m;
        }
        lengths_m.map(|l| count(l, self.resolution_m))
    }
}

/// A length as an encoder of one count `resolution_m` (not zero) reads it: the nearest count.
#[inline(always)]
pub(crate) fn count(length_m: f64, resolution_m: f64) -> f64 {
    (length_m / resolution_m).round() * resolution_m
}

/// The time since the last fit, `missed` updates without one before this one, seconds.
#[inline(always)]
pub(crate) fn elapsed_s(missed: u32, dt_s: f64) -> f64 {
    (f64::from(missed) + 1.0) * dt_s
}

/// The filtered difference's velocity after a fit `fit_m`, `elapsed_s` after the last fit
/// `last_m`: the low-pass of share `alpha` moved towards the raw difference.
#[inline(always)]
pub(crate) fn filtered_velocity(velocity_m_s: f64, fit_m: f64, last_m: f64, elapsed_s: f64, alpha: f64) -> f64 {
    let raw_m_s = (fit_m - last_m) / elapsed_s;
    velocity_m_s + (raw_m_s - velocity_m_s) * alpha
}

/// The Kalman prediction of one axis's state `x` (position, velocity, bias) over a period `h`
/// with the acceleration `u`: `F x + (h^2 u / 2, h u, 0)`, `F x` summed column by column as
/// nalgebra multiplies.
#[inline(always)]
pub(crate) fn predict_axis<T: Real>(f: &nalgebra::Matrix3<f64>, x: [T; 3], h: f64, u: T) -> [T; 3] {
    let fx = |r: usize| T::splat(f[(r, 0)]) * x[0] + T::splat(f[(r, 1)]) * x[1] + T::splat(f[(r, 2)]) * x[2];
    [
        fx(0) + T::splat(0.5 * h * h) * u,
        fx(1) + T::splat(h) * u,
        fx(2) + T::splat(0.0),
    ]
}

/// The Kalman correction of one axis's state `x` (position, velocity, bias) by a position fit
/// `z_m`, with the `gain` of [`Kalman::gain`].
#[inline(always)]
pub(crate) fn correct_axis(x: &mut [f64; 3], gain: &[f64; 3], z_m: f64) {
    let innovation = z_m - x[0];
    for r in 0..3 {
        x[r] += gain[r] * innovation;
    }
}

/// How the controller estimates the velocity from the encoders (a scenario's choice).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EstimatorKind {
    /// A first-order low-pass of the finite difference of position fits (the realism's
    /// `velocity_cutoff_hz`).
    Difference,
    /// A Kalman filter per axis on (position, velocity), driven by the acceleration its own
    /// commands give ([`Kalman`]), with `accel_noise_m_s2` of acceleration it does not know.
    Kalman { accel_noise_m_s2: f64 },
}

/// The Kalman filter's noise model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KalmanSettings {
    /// Standard deviation of the acceleration the model does not know (disturbance, mass
    /// error, the winches' rate limit), m/s^2.
    pub accel_noise_m_s2: f64,
    /// Standard deviation of a position fit, m (from the encoders' resolution and noise).
    pub position_noise_m: f64,
}

impl KalmanSettings {
    /// The position noise of a fit from lengths with counts of `resolution_m` and Gaussian
    /// noise `noise_m`: per length `sqrt(noise^2 + resolution^2 / 12)` (rounding is uniform
    /// within a count), times 1.5 for the geometry (a fit moves by about that much per metre
    /// of length error around the paper's circle; see the module's text).
    pub fn position_noise_for(resolution_m: f64, noise_m: f64) -> f64 {
        1.5 * (noise_m * noise_m + resolution_m * resolution_m / 12.0).sqrt()
    }
}

/// How fast the Kalman filter lets its acceleration bias wander, m/s^2 per sqrt(s): a payload
/// or a steady disturbance is learnt in about a second.
pub const BIAS_RANDOM_WALK: f64 = 0.5;

/// A Kalman filter per axis on the state (position, velocity, acceleration bias). Its input is
/// the acceleration the commanded force gives: `p' = p + v h + (a + b) h^2 / 2`,
/// `v' = v + (a + b) h`, `b' = b`. The bias absorbs what the model gets steadily wrong (a
/// payload, so a weight the model's mass does not hold; a slow disturbance); the process noise
/// is a white acceleration of [`KalmanSettings::accel_noise_m_s2`] and a random walk of the
/// bias ([`BIAS_RANDOM_WALK`]); the measurement is the position fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kalman {
    settings: KalmanSettings,
    h: f64,
    /// Per axis: (position, velocity, bias).
    x: [nalgebra::Vector3<f64>; 3],
    /// The covariance of each axis's `x`: the same for every axis (they start alike and are
    /// stepped alike, whatever the measurements), so it is kept once.
    p: nalgebra::Matrix3<f64>,
    f: nalgebra::Matrix3<f64>,
    q: nalgebra::Matrix3<f64>,
}

impl Kalman {
    pub fn new(settings: KalmanSettings, h: f64, position_m: Vec3) -> Self {
        use nalgebra::{Matrix3, Vector3};
        let f = Matrix3::new(1.0, h, 0.5 * h * h, 0.0, 1.0, h, 0.0, 0.0, 1.0);
        let g = Vector3::new(0.5 * h * h, h, 0.0);
        let qa = settings.accel_noise_m_s2.powi(2);
        let mut q = g * g.transpose() * qa;
        q[(2, 2)] += BIAS_RANDOM_WALK.powi(2) * h;
        let mut k = Kalman {
            settings,
            h,
            x: [Vector3::zeros(); 3],
            p: Matrix3::zeros(),
            f,
            q,
        };
        k.reset(position_m);
        k
    }

    /// At `position_m` at rest, as sure of the position as a fit is, of the velocity to
    /// 0.1 m/s and of the bias to 2 m/s^2.
    pub fn reset(&mut self, position_m: Vec3) {
        let r = self.settings.position_noise_m;
        for a in 0..3 {
            self.x[a] = nalgebra::Vector3::new(position_m[a], 0.0, 0.0);
        }
        self.p = nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(r * r, 0.01, 4.0));
    }

    /// One period with the acceleration `accel_m_s2`.
    #[inline]
    pub fn predict(&mut self, accel_m_s2: &Vec3) {
        let h = self.h;
        for a in 0..3 {
            self.x[a] = predict_axis(&self.f, self.x[a].into(), h, accel_m_s2[a]).into();
        }
        self.predict_covariance();
    }

    /// The covariance's part of [`Kalman::predict`].
    #[inline]
    pub(crate) fn predict_covariance(&mut self) {
        self.p = self.f * self.p * self.f.transpose() + self.q;
    }

    /// The position fit `z_m` taken in.
    #[inline]
    pub fn correct(&mut self, z_m: &Vec3) {
        let gain = self.gain();
        for a in 0..3 {
            let mut x = self.x[a].into();
            correct_axis(&mut x, &gain.into(), z_m[a]);
            self.x[a] = x.into();
        }
        self.correct_covariance(&gain);
    }

    /// The covariance's part of [`Kalman::correct`], with the gain it applied.
    #[inline]
    pub(crate) fn correct_covariance(&mut self, gain: &nalgebra::Vector3<f64>) {
        self.p -= gain * self.p.row(0);
    }

    /// The gain the next correction applies to each axis's (position, velocity, bias). The
    /// covariance, and so the gain, does not depend on the measurements: filters started and
    /// stepped alike share it (the batched episode computes it once for all its lanes).
    #[inline]
    pub(crate) fn gain(&self) -> nalgebra::Vector3<f64> {
        self.p.column(0) / (self.p[(0, 0)] + self.settings.position_noise_m.powi(2))
    }

    /// The state transition over one period.
    pub(crate) fn transition(&self) -> &nalgebra::Matrix3<f64> {
        &self.f
    }

    pub fn position_m(&self) -> Vec3 {
        Vec3::new(self.x[0][0], self.x[1][0], self.x[2][0])
    }

    pub fn velocity_m_s(&self) -> Vec3 {
        Vec3::new(self.x[0][1], self.x[1][1], self.x[2][1])
    }

    /// The acceleration the model is learnt to get wrong, per axis, m/s^2.
    pub fn bias_m_s2(&self) -> Vec3 {
        Vec3::new(self.x[0][2], self.x[1][2], self.x[2][2])
    }

    /// The covariance a filter running this long settles to (its own, propagated as the
    /// corrections and predictions of 10 s of ticks would): what a filter that joined a moving
    /// plant goes on with once it has its first estimate, so that it weighs new fits as a
    /// filter that has been running does rather than as one that knows nothing yet.
    pub fn settle(&mut self) {
        self.p = self.settled_covariance();
    }

    /// The covariance [`Kalman::settle`] sets: 10 s of ticks of the recursion (10,000 rounds
    /// of 3x3 products at 1 kHz, about a millisecond: a joining controller computes it on a
    /// tick that gives no command, [`PositionEstimator::prepare_join`]).
    pub fn settled_covariance(&self) -> nalgebra::Matrix3<f64> {
        let mut k = *self;
        for _ in 0..((10.0 / self.h) as usize).min(100_000) {
            let gain = k.gain();
            k.correct_covariance(&gain);
            k.predict_covariance();
        }
        k.p
    }

    /// Takes the learnt bias out of the state (it is zero afterwards) and returns it: the
    /// model's force is to carry it from now on, m/s^2.
    pub fn take_bias_m_s2(&mut self) -> Vec3 {
        let b = self.bias_m_s2();
        for a in 0..3 {
            self.x[a][2] = 0.0;
        }
        b
    }

    /// The filter's own standard deviation of its velocity, per axis, m/s.
    pub fn velocity_sigma_m_s(&self) -> Vec3 {
        Vec3::repeat(self.p[(1, 1)].sqrt())
    }
}

/// Why a [`PositionEstimator`] could not be built or reset.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum EstimatorError {
    #[error("sample period {dt_s} s: must be finite and positive")]
    BadPeriod { dt_s: f64 },
    #[error("velocity cut-off {cutoff_hz} Hz: must be finite and positive")]
    BadCutoff { cutoff_hz: f64 },
    #[error("position {position_m:?} m is not finite")]
    NonFinitePosition { position_m: Vec3 },
    #[error("Kalman noise {accel_noise_m_s2} m/s^2, {position_noise_m} m: must be finite and positive")]
    BadKalman {
        accel_noise_m_s2: f64,
        position_noise_m: f64,
    },
}

/// Position and velocity from cable lengths, one update per sample period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionEstimator {
    frame: Frame,
    dt_s: f64,
    /// How much of a new raw velocity the filter takes: `1 - exp(-2 pi f_c dt)`, the exact
    /// discretisation of a first-order lag, so the cut-off holds at any sample rate.
    alpha: f64,
    position_m: Vec3,
    velocity_m_s: Vec3,
    /// `None` until the first fit after [`PositionEstimator::new`] or a reset (the position is a
    /// guess then, not something to difference against); otherwise the number of failed
    /// updates since the last fit, so that the next difference spans the time it really took.
    missed_since_fit: Option<u32>,
    /// The Kalman filter, when it estimates the velocity (else the filtered difference).
    kalman: Option<Kalman>,
    /// Its settled covariance, computed ahead of a join ([`PositionEstimator::prepare_join`]).
    settled: Option<nalgebra::Matrix3<f64>>,
}

impl PositionEstimator {
    /// An estimator that starts its first fit from `initial_position_m` and reports velocity
    /// through a first-order low-pass at `velocity_cutoff_hz` (see
    /// [`DEFAULT_VELOCITY_CUTOFF_HZ`]); `dt_s` is the sample period.
    pub fn new(
        frame: Frame,
        initial_position_m: Vec3,
        dt_s: f64,
        velocity_cutoff_hz: f64,
    ) -> Result<Self, EstimatorError> {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(EstimatorError::BadPeriod { dt_s });
        }
        if !(velocity_cutoff_hz.is_finite() && velocity_cutoff_hz > 0.0) {
            return Err(EstimatorError::BadCutoff {
                cutoff_hz: velocity_cutoff_hz,
            });
        }
        let mut estimator = Self {
            frame,
            dt_s,
            alpha: Self::filter_share(velocity_cutoff_hz, dt_s),
            position_m: Vec3::zeros(),
            velocity_m_s: Vec3::zeros(),
            missed_since_fit: None,
            kalman: None,
            settled: None,
        };
        estimator.reset(initial_position_m)?;
        Ok(estimator)
    }

    /// How much of a new raw velocity the filter at `velocity_cutoff_hz` takes per sample.
    pub(crate) fn filter_share(velocity_cutoff_hz: f64, dt_s: f64) -> f64 {
        1.0 - (-2.0 * PI * velocity_cutoff_hz * dt_s).exp()
    }

    /// This estimator with its velocity from a Kalman filter instead of the filtered difference.
    pub fn with_kalman(mut self, settings: KalmanSettings) -> Result<Self, EstimatorError> {
        let ok = |v: f64| v.is_finite() && v > 0.0;
        if !(ok(settings.accel_noise_m_s2) && ok(settings.position_noise_m)) {
            return Err(EstimatorError::BadKalman {
                accel_noise_m_s2: settings.accel_noise_m_s2,
                position_noise_m: settings.position_noise_m,
            });
        }
        self.kalman = Some(Kalman::new(settings, self.dt_s, self.position_m));
        Ok(self)
    }

    /// Whether the velocity comes from the Kalman filter.
    pub fn uses_kalman(&self) -> bool {
        self.kalman.is_some()
    }

    /// The Kalman filter's prediction over the coming period with the acceleration the
    /// commanded force gives (nothing for the filtered difference).
    #[inline]
    pub fn predict(&mut self, accel_m_s2: &Vec3) {
        if let Some(k) = self.kalman.as_mut() {
            k.predict(accel_m_s2);
        }
    }

    /// Starts again from `position_m` at rest, as when the controller (re)joins: the next fit
    /// starts there, and the velocity waits for a second fit to difference against.
    pub fn reset(&mut self, position_m: Vec3) -> Result<(), EstimatorError> {
        if !position_m.iter().all(|v| v.is_finite()) {
            return Err(EstimatorError::NonFinitePosition { position_m });
        }
        self.position_m = position_m;
        self.velocity_m_s = Vec3::zeros();
        self.missed_since_fit = None;
        if let Some(k) = self.kalman.as_mut() {
            k.reset(position_m);
        }
        Ok(())
    }

    /// Takes one sample of the four cable lengths (metres) and returns the new position (m) and
    /// velocity (m/s). `None` when forward kinematics fails (lengths not finite, or no
    /// convergence): the last estimate is then kept, and the next difference spans the gap.
    pub fn update(&mut self, lengths_m: &Vec4) -> Option<(Vec3, Vec3)> {
        let Some(p) = self.frame.forward_kinematics(lengths_m, &self.position_m) else {
            if let Some(missed) = self.missed_since_fit.as_mut() {
                *missed = missed.saturating_add(1);
            }
            return None;
        };
        if let Some(k) = self.kalman.as_mut() {
            if self.missed_since_fit.is_none() {
                // The first fit after a start or a restart: the position was a guess, so the
                // filter starts from the fit at rest (else it would average the guess in and
                // read the jump as a velocity).
                k.reset(p);
                self.position_m = p;
                self.velocity_m_s = Vec3::zeros();
                self.missed_since_fit = Some(0);
                return Some((p, Vec3::zeros()));
            }
            // The fit corrects the prediction; the warm start stays the fit itself.
            k.correct(&p);
            self.position_m = p;
            self.velocity_m_s = k.velocity_m_s();
            self.missed_since_fit = Some(0);
            return Some((k.position_m(), self.velocity_m_s));
        }
        if let Some(missed) = self.missed_since_fit {
            let elapsed_s = elapsed_s(missed, self.dt_s);
            for c in 0..3 {
                self.velocity_m_s[c] =
                    filtered_velocity(self.velocity_m_s[c], p[c], self.position_m[c], elapsed_s, self.alpha);
            }
        }
        self.position_m = p;
        self.missed_since_fit = Some(0);
        Some((p, self.velocity_m_s))
    }

    /// The Kalman filter's learnt bias, taken out of it (see [`Kalman::take_bias_m_s2`]); `None`
    /// for the filtered difference.
    pub fn take_bias_m_s2(&mut self) -> Option<Vec3> {
        let settled = self.settled.take();
        self.kalman.as_mut().map(|k| {
            match settled {
                Some(p) => k.p = p,
                None => k.settle(),
            }
            k.take_bias_m_s2()
        })
    }

    /// Computes the Kalman filter's settled covariance ahead of a join (see
    /// [`Kalman::settled_covariance`]), so that the join's own tick only copies it.
    pub fn prepare_join(&mut self) {
        self.settled = self.kalman.as_ref().map(Kalman::settled_covariance);
    }

    /// `n` samples that never came: the next difference spans them as it spans failed fits.
    #[inline]
    pub fn missed(&mut self, n: u64) {
        if let Some(missed) = self.missed_since_fit.as_mut() {
            *missed = missed.saturating_add(u32::try_from(n).unwrap_or(u32::MAX));
        }
    }

    /// The last position estimate, metres (the start of the next fit).
    pub fn position_m(&self) -> Vec3 {
        self.position_m
    }

    /// The last velocity estimate, m/s.
    pub fn velocity_m_s(&self) -> Vec3 {
        self.velocity_m_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::FK_MAX_ITERATIONS;
    use crate::trajectory::Trajectory;
    use proptest::prelude::*;

    const DT_S: f64 = 1e-3;
    /// The encoders the tests read with: 0.1 mm counts.
    const ENCODERS: Encoders = Encoders { resolution_m: 1e-4 };
    /// What the module promises for 0.1 mm counts inside the sensing workspace.
    const QUANTISED_BOUND_M: f64 = 2e-4;
    /// What forward kinematics promises from exact lengths (kinematics' tests).
    const EXACT_BOUND_M: f64 = 1e-9;

    /// x, y in [0.5, 3.5] m and z in [0.3, 2.2] m: where 0.1 mm counts give 0.2 mm (module docs).
    fn sensing_workspace_point() -> impl Strategy<Value = Vec3> {
        (0.5..=3.5f64, 0.5..=3.5f64, 0.3..=2.2f64).prop_map(|(x, y, z)| Vec3::new(x, y, z))
    }

    /// An offset of at most 5 cm.
    fn within_5_cm() -> impl Strategy<Value = Vec3> {
        (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64).prop_map(|(x, y, z)| {
            let d = Vec3::new(x, y, z);
            0.05 * if d.norm() > 1.0 { d / d.norm() } else { d }
        })
    }

    fn estimator_at(p: Vec3) -> PositionEstimator {
        PositionEstimator::new(Frame::paper(), p, DT_S, DEFAULT_VELOCITY_CUTOFF_HZ).expect("valid settings")
    }

    /// The worst velocity error a position error of at most `e_max_m` can cause after the filter
    /// has settled. The error is `(alpha/dt) (e_k - alpha sum_n (1-alpha)^(n-1) e_(k-n))`
    /// (the filtered difference, summed by parts), whose two terms are each at most `e_max`.
    fn velocity_bound_m_s(e_max_m: f64) -> f64 {
        let alpha = 1.0 - (-2.0 * PI * DEFAULT_VELOCITY_CUTOFF_HZ * DT_S).exp();
        2.0 * alpha * e_max_m / DT_S
    }

    #[test]
    fn on_the_circle_the_kalman_velocity_stays_within_its_own_noise_bound_and_beats_the_difference() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let f = Frame::paper();
        let path = Trajectory::paper();
        let noise_m = 5e-5;
        let settings = KalmanSettings {
            accel_noise_m_s2: 2.0,
            position_noise_m: KalmanSettings::position_noise_for(ENCODERS.resolution_m, noise_m),
        };
        let start = path.at(0.0);
        let mut kalman = estimator_at(start.position_m).with_kalman(settings).expect("valid");
        let mut difference = estimator_at(start.position_m);
        let normal = Normal::new(0.0, noise_m).expect("normal");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let (mut sq_k, mut sq_d, mut n) = (0.0, 0.0, 0.0);
        let mut sigma = Vec3::zeros();
        for k in 0..5000 {
            let t = k as f64 * DT_S;
            let w = path.at(t);
            let lengths = f.cable_lengths(&w.position_m).map(|l| l + normal.sample(&mut rng));
            let read = ENCODERS.quantise(&lengths);
            let (_, v_k) = kalman.update(&read).expect("fits");
            let (_, v_d) = difference.update(&read).expect("fits");
            // The model's input: the path's own acceleration over the coming period.
            kalman.predict(&path.at(t + 0.5 * DT_S).acceleration_m_s2);
            if t >= 1.0 {
                sq_k += (v_k - w.velocity_m_s).norm_squared();
                sq_d += (v_d - w.velocity_m_s).norm_squared();
                n += 1.0;
                sigma = kalman.kalman.as_ref().expect("kalman").velocity_sigma_m_s();
            }
        }
        let (rms_k, rms_d) = ((sq_k / n).sqrt(), (sq_d / n).sqrt());
        // The filter's steady-state covariance bounds its error (the model knows the true
        // acceleration, so its assumed 2 m/s^2 of unknown acceleration is a margin).
        let bound = sigma.norm();
        assert!(rms_k < bound, "Kalman RMS {rms_k} m/s over its own sigma {bound} m/s");
        assert!(
            rms_k < 0.5 * rms_d,
            "Kalman {rms_k} m/s against the difference's {rms_d} m/s"
        );
    }

    #[test]
    fn a_kalman_filter_restarted_away_from_the_end_effector_starts_from_its_first_fit() {
        let f = Frame::paper();
        let settings = KalmanSettings {
            accel_noise_m_s2: 2.0,
            position_noise_m: KalmanSettings::position_noise_for(ENCODERS.resolution_m, 5e-5),
        };
        // A controller joining a running plant restarts at the configured start, 0.8 m away.
        let mut e = estimator_at(Vec3::new(2.6, 2.0, 1.5))
            .with_kalman(settings)
            .expect("valid");
        let there = Vec3::new(1.8, 2.8, 1.5);
        let (p, v) = e.update(&f.cable_lengths(&there)).expect("fits");
        assert!((p - there).norm() < 1e-6 && v == Vec3::zeros(), "{p} {v}");
        for _ in 0..50 {
            e.predict(&Vec3::zeros());
            let (p, v) = e.update(&f.cable_lengths(&there)).expect("fits");
            assert!((p - there).norm() < 1e-6 && v.norm() < 1e-3, "{p} {v}");
        }
    }

    #[test]
    fn encoders_round_each_length_to_the_nearest_count() {
        let read = ENCODERS.quantise(&Vec4::new(1.23456, 1.23454, 2.0, 0.000_049));
        let want = Vec4::new(1.2346, 1.2345, 2.0, 0.0);
        assert!((read - want).amax() < 1e-12, "{read}");
    }

    #[test]
    fn encoders_with_zero_resolution_read_exactly() {
        let l = Vec4::new(1.23456789, 2.0, 2.71, 0.1);
        assert_eq!(Encoders { resolution_m: 0.0 }.quantise(&l), l);
    }

    #[test]
    fn the_worst_rounding_anywhere_in_the_sensing_workspace_moves_the_fit_less_than_0_2_mm() {
        // Rounding puts each length anywhere within half a count; the fit is (to first order)
        // linear in the length errors, so the worst case is at a corner of that box.
        let f = Frame::paper();
        let n = 13;
        let at = |lo: f64, hi: f64, i: usize| lo + (hi - lo) * i as f64 / (n - 1) as f64;
        let mut worst_m: f64 = 0.0;
        for (i, j, k) in (0..n).flat_map(|i| (0..n).flat_map(move |j| (0..n).map(move |k| (i, j, k)))) {
            let p = Vec3::new(at(0.5, 3.5, i), at(0.5, 3.5, j), at(0.3, 2.2, k));
            let l = f.cable_lengths(&p);
            for corner in 0..16 {
                let e = Vec4::from_fn(|c, _| if corner >> c & 1 == 1 { 0.5 } else { -0.5 }) * ENCODERS.resolution_m;
                let estimate = f.forward_kinematics(&(l + e), &p).expect("converges");
                worst_m = worst_m.max((estimate - p).norm());
            }
        }
        assert!(worst_m < QUANTISED_BOUND_M, "worst {worst_m} m");
    }

    #[test]
    fn above_the_sensing_workspace_0_1_mm_counts_can_move_the_fit_more_than_0_2_mm() {
        let f = Frame::paper();
        let worst_m = (0..1000)
            .map(|i| {
                let p = Vec3::new(2.0, 2.0, 2.49 + 1e-5 * f64::from(i));
                let estimate = f.forward_kinematics(&ENCODERS.quantise(&f.cable_lengths(&p)), &p);
                (estimate.expect("converges") - p).norm()
            })
            .fold(0.0, f64::max);
        assert!(worst_m > QUANTISED_BOUND_M, "worst {worst_m} m");
    }

    #[test]
    fn the_estimated_velocity_converges_to_a_constant_velocity() {
        let f = Frame::paper();
        let (start_m, v_m_s) = (Vec3::new(1.0, 1.5, 1.0), Vec3::new(0.15, 0.15, 0.1));
        let mut estimator = estimator_at(start_m);
        // The difference of two fits is off by at most 2 nm over 1 ms, and the filter (unit DC
        // gain, positive impulse response) cannot make that worse; 0.1 s is 27 time constants.
        for k in 1..=1100 {
            let p = start_m + v_m_s * (f64::from(k) * DT_S);
            let (_, v) = estimator.update(&f.cable_lengths(&p)).expect("converges");
            if k > 100 {
                assert!((v - v_m_s).norm() < 2.0 * EXACT_BOUND_M / DT_S, "step {k}: {v}");
            }
        }
    }

    #[test]
    fn with_0_1_mm_counts_the_velocity_error_stays_within_what_quantisation_explains() {
        let f = Frame::paper();
        let (start_m, v_m_s) = (Vec3::new(1.0, 1.5, 1.0), Vec3::new(0.15, 0.15, 0.1));
        let mut estimator = estimator_at(start_m);
        let mut sum_m_s = Vec3::zeros();
        let window = 1000;
        for k in 1..=100 + window {
            let p = start_m + v_m_s * (f64::from(k) * DT_S);
            let (_, v) = estimator
                .update(&ENCODERS.quantise(&f.cable_lengths(&p)))
                .expect("converges");
            if k > 100 {
                assert!(
                    (v - v_m_s).norm() < velocity_bound_m_s(QUANTISED_BOUND_M),
                    "step {k}: {v}"
                );
                sum_m_s += v;
            }
        }
        // Over a window of N samples the raw differences telescope, (e_last - e_first) / (N dt),
        // and the filter adds (v_last - v_first) / (alpha N): at most 6 e_max / (N dt) in all.
        let mean_error_m_s = (sum_m_s / f64::from(window) - v_m_s).norm();
        assert!(
            mean_error_m_s < 6.0 * QUANTISED_BOUND_M / (f64::from(window) * DT_S),
            "{mean_error_m_s}"
        );
    }

    #[test]
    fn the_warm_start_tracks_the_paper_circle_within_0_2_mm_with_0_1_mm_counts() {
        let (f, circle) = (Frame::paper(), Trajectory::paper());
        let mut estimator = estimator_at(circle.at(0.0).position_m);
        // A first-order low-pass lags a ramp by (1 - alpha) dt / alpha (2.7 ms at 50 Hz) and the
        // backward difference by dt / 2 more: 3.2 ms of the circle's v^2 / r = 0.08 m/s^2.
        let lag_m_s = 0.08 * 3.2e-3;
        for k in 1..=20_000 {
            let truth = circle.at(f64::from(k) * DT_S);
            let (p, v) = estimator
                .update(&ENCODERS.quantise(&f.cable_lengths(&truth.position_m)))
                .expect("converges");
            assert!((p - truth.position_m).norm() < QUANTISED_BOUND_M, "step {k}: {p}");
            if k > 100 {
                let error_m_s = (v - truth.velocity_m_s).norm();
                assert!(
                    error_m_s < velocity_bound_m_s(QUANTISED_BOUND_M) + lag_m_s,
                    "step {k}: {v}"
                );
            }
        }
    }

    #[test]
    fn warm_started_at_1_khz_on_the_paper_circle_forward_kinematics_takes_two_steps() {
        let (f, circle) = (Frame::paper(), Trajectory::paper());
        for encoders in [Encoders::default(), ENCODERS] {
            let mut estimate_m = circle.at(0.0).position_m;
            for k in 1..=20_000 {
                let lengths_m = encoders.quantise(&f.cable_lengths(&circle.at(f64::from(k) * DT_S).position_m));
                let (p, steps) = f.forward_kinematics_steps(&lengths_m, &estimate_m).expect("converges");
                assert!(steps <= 2, "step {k} took {steps} of {FK_MAX_ITERATIONS}");
                estimate_m = p;
            }
        }
    }

    #[test]
    fn non_finite_lengths_give_none_and_leave_the_estimate_unchanged() {
        let f = Frame::paper();
        let mut estimator = estimator_at(Vec3::new(1.0, 1.5, 1.0));
        for k in 1..=10 {
            let p = Vec3::new(1.0, 1.5, 1.0) + Vec3::new(0.2, 0.0, 0.0) * (f64::from(k) * DT_S);
            estimator.update(&f.cable_lengths(&p)).expect("converges");
        }
        let before = estimator;
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert_eq!(estimator.update(&Vec4::new(3.0, bad, 3.0, 3.0)), None);
            assert_eq!(estimator.position_m(), before.position_m());
            assert_eq!(estimator.velocity_m_s(), before.velocity_m_s());
        }
    }

    #[test]
    fn a_missed_sample_does_not_disturb_the_velocity() {
        let f = Frame::paper();
        let (start_m, v_m_s) = (Vec3::new(1.0, 1.5, 1.0), Vec3::new(0.15, 0.15, 0.1));
        let mut estimator = estimator_at(start_m);
        for k in 1..=200 {
            let p = start_m + v_m_s * (f64::from(k) * DT_S);
            if k == 150 {
                assert_eq!(estimator.update(&Vec4::repeat(f64::NAN)), None);
                continue;
            }
            let (_, v) = estimator.update(&f.cable_lengths(&p)).expect("converges");
            if k > 100 {
                assert!((v - v_m_s).norm() < 2.0 * EXACT_BOUND_M / DT_S, "step {k}: {v}");
            }
        }
    }

    #[test]
    fn the_first_update_after_a_reset_does_not_difference_against_the_guess() {
        let f = Frame::paper();
        let (start_m, v_m_s) = (Vec3::new(1.0, 1.5, 1.0), Vec3::new(0.15, 0.15, 0.1));
        let mut estimator = estimator_at(start_m);
        for k in 1..=50 {
            estimator.update(&f.cable_lengths(&(start_m + v_m_s * (f64::from(k) * DT_S))));
        }
        assert!(estimator.velocity_m_s().norm() > 0.1);
        let p = Vec3::new(2.0, 2.0, 1.5);
        estimator.reset(p + Vec3::new(0.01, 0.0, 0.0)).expect("finite");
        let (estimate_m, v) = estimator.update(&f.cable_lengths(&p)).expect("converges");
        assert!((estimate_m - p).norm() < EXACT_BOUND_M);
        assert_eq!(v, Vec3::zeros(), "a 1 cm guess would have read as 10 m/s");
    }

    #[test]
    fn a_non_finite_reset_is_refused_and_changes_nothing() {
        let mut estimator = estimator_at(Vec3::new(2.0, 2.0, 1.5));
        let e = estimator.reset(Vec3::new(f64::NAN, 2.0, 1.5)).expect_err("not finite");
        assert!(matches!(e, EstimatorError::NonFinitePosition { .. }), "{e}");
        assert!(e.to_string().contains("NaN"), "{e}");
        assert_eq!(estimator, estimator_at(Vec3::new(2.0, 2.0, 1.5)));
    }

    #[test]
    fn an_estimator_with_a_bad_period_or_cut_off_is_refused_with_the_value() {
        let (f, p) = (Frame::paper(), Vec3::new(2.0, 2.0, 1.5));
        for dt_s in [0.0, -1e-3, f64::NAN] {
            let e = PositionEstimator::new(f, p, dt_s, 50.0).expect_err("bad period");
            assert!(matches!(e, EstimatorError::BadPeriod { .. }), "{e}");
            assert!(e.to_string().contains(&dt_s.to_string()), "{e}");
        }
        for cutoff_hz in [0.0, f64::INFINITY] {
            let e = PositionEstimator::new(f, p, DT_S, cutoff_hz).expect_err("bad cut-off");
            assert!(e.to_string().contains(&cutoff_hz.to_string()), "{e}");
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            rng_seed: proptest::test_runner::RngSeed::Fixed(0x7365_6e73),
            ..ProptestConfig::default()
        })]

        #[test]
        fn forward_kinematics_from_lengths_read_to_0_1_mm_is_within_0_2_mm_over_the_sensing_workspace(
            p in sensing_workspace_point(),
            offset in within_5_cm(),
        ) {
            let f = Frame::paper();
            let estimate = f.forward_kinematics(&ENCODERS.quantise(&f.cable_lengths(&p)), &(p + offset));
            let estimate = estimate.expect("converges");
            prop_assert!((estimate - p).norm() < QUANTISED_BOUND_M, "{p} estimated as {estimate}");
        }
    }
}
