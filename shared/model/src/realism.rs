//! The realistic setting: what separates the paper's ideal plant from a robot on real cables.
//!
//! The paper's plant (section 2) lets a cable push, applies the commanded tension at once, and
//! shows the controller the exact position with no delay. [`Realism`] adds, each optional:
//! - cables that only pull: a negative commanded tension leaves its cable slack (zero force),
//!   and the step is counted;
//! - winches that are not ideal torque sources: a first-order lag of each cable's tension
//!   (time constant `actuator_lag_s`) and a rate limit (`tension_rate_n_s`, N/s);
//! - winch-side sensing: the controller reads four cable-length encoders (quantised, with
//!   optional Gaussian noise on each length) and estimates position by forward kinematics and
//!   velocity by a filtered difference ([`crate::sensing`]) instead of seeing the true state;
//! - the loop's delay: the tension computed from the state of tick k is applied from tick
//!   k + `delay_ticks` (the rig's one tick: its tensions come back during the tick after the
//!   state was taken);
//! - a payload the controller's model does not know: the plant's mass is `payload_factor`
//!   times the configured one.
//!
//! [`Realism::IDEAL`] is the paper's plant; the same code runs in the offline episode and the
//! tuner. Newtons, metres, seconds.

use crate::kinematics::Frame;
use crate::real::Real;
use crate::sensing::{Encoders, EstimatorError, PositionEstimator};
use crate::{Vec3, Vec4};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// What the controller is shown of the end-effector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Sensing {
    /// The true position and velocity (the paper's).
    Truth,
    /// Four cable-length encoders: counts of `resolution_m`, Gaussian noise of `noise_m` on
    /// each length before counting, velocity through a `velocity_cutoff_hz` low-pass.
    Encoders {
        resolution_m: f64,
        noise_m: f64,
        velocity_cutoff_hz: f64,
    },
}

/// Longest loop delay modelled, ticks.
pub const MAX_DELAY_TICKS: u32 = 16;

/// How far from the paper's ideal plant a run is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Realism {
    /// Cables only pull (a negative command leaves the cable slack).
    pub pull_only: bool,
    pub sensing: Sensing,
    /// Time constant of each winch's tension, seconds (0: none).
    pub actuator_lag_s: f64,
    /// Largest rate of change of a winch's tension, N/s (infinite: none).
    pub tension_rate_n_s: f64,
    /// Ticks from the state a tension was computed from to its application (0: the paper's).
    pub delay_ticks: u32,
    /// The winches' tension step, newtons (0: none): a drive takes its torque in steps (per
    /// mille of its rated torque over CiA 402), so each commanded tension is rounded to it.
    pub tension_quantum_n: f64,
    /// The plant's mass over the configured (the controller's model) mass.
    pub payload_factor: f64,
    /// Seed of the sensor noise.
    pub seed: u64,
}

impl Realism {
    /// The paper's plant.
    pub const IDEAL: Realism = Realism {
        pull_only: false,
        sensing: Sensing::Truth,
        actuator_lag_s: 0.0,
        tension_rate_n_s: f64::INFINITY,
        delay_ticks: 0,
        tension_quantum_n: 0.0,
        payload_factor: 1.0,
        seed: 0,
    };

    /// A plant like a real one: pull-only cables, 0.1 mm encoders reading lengths with 0.05 mm
    /// of noise (cable stretch, drum runout) through a 50 Hz velocity filter, 5 ms winch lag
    /// limited to 20 kN/s (the full 150 N in 7.5 ms, slower than a servo winch's torque loop),
    /// and the rig's one-tick delay. (At 2 kN/s, the first preset (commit 4f8448b), the paper's gains
    /// diverge: the rate limit turns the sliding term's chattering through the encoder noise
    /// into phase lag; from 5 kN/s up they track with 1.7 mm RMSE.)
    pub fn realistic() -> Self {
        Realism {
            pull_only: true,
            sensing: Sensing::Encoders {
                resolution_m: 1e-4,
                noise_m: 5e-5,
                velocity_cutoff_hz: crate::sensing::DEFAULT_VELOCITY_CUTOFF_HZ,
            },
            actuator_lag_s: 5e-3,
            tension_rate_n_s: 20_000.0,
            delay_ticks: 1,
            tension_quantum_n: 0.0,
            payload_factor: 1.0,
            seed: 0,
        }
    }

    /// Realisation `i` of this realism, for tuning that must hold on more than one robot: the
    /// sensor noise seeded with `seed + i`, and a payload drawn uniformly within +-20% of this
    /// one's (seeded too, so realisation `i` is always the same).
    pub fn realisation(&self, i: u32) -> Self {
        use rand::Rng;
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ 0x5EED_0000_0000 ^ u64::from(i));
        Realism {
            seed: self.seed.wrapping_add(u64::from(i)),
            payload_factor: self.payload_factor * rng.random_range(0.8..=1.2),
            ..*self
        }
    }

    /// Whether the plant applies the commanded tensions as they are: no delay, lag, rate limit,
    /// steps or pull-only cables.
    pub(crate) fn actuates_ideally(&self) -> bool {
        !self.pull_only
            && self.actuator_lag_s == 0.0
            && self.tension_rate_n_s == f64::INFINITY
            && self.delay_ticks == 0
            && self.tension_quantum_n == 0.0
    }

    /// The share of the remaining gap a winch's tension closes per tick of `dt_s`:
    /// `1 - exp(-dt / lag)` (1: no lag).
    pub fn lag_share(&self, dt_s: f64) -> f64 {
        if self.actuator_lag_s > 0.0 {
            1.0 - (-dt_s / self.actuator_lag_s).exp()
        } else {
            1.0
        }
    }

    /// Whether this is the paper's plant (the ideal cables, the true state, no delay).
    pub fn is_ideal(&self) -> bool {
        *self == Self::IDEAL
    }
}

impl Default for Realism {
    fn default() -> Self {
        Self::IDEAL
    }
}

/// The four winches: the tensions they produce for the commanded ones.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Winches {
    /// Share of the remaining gap the tension closes per tick: `1 - exp(-dt / lag)`.
    pub(crate) alpha: f64,
    /// Largest change per tick, newtons.
    pub(crate) max_step_n: f64,
    pub(crate) pull_only: bool,
    pub(crate) tensions_n: Vec4,
}

/// The encoders' noise of seed `seed`: zero-mean, `noise_m` standard deviation, drawn from
/// ChaCha8 seeded with it; `None` without noise. The sensor, the reference's tables and the
/// lanes (`batch`) all draw from this.
pub(crate) fn noise_source(seed: u64, noise_m: f64) -> Option<(Normal<f64>, ChaCha8Rng)> {
    Normal::new(0.0, noise_m)
        .ok()
        .filter(|_| noise_m > 0.0)
        .map(|n| (n, ChaCha8Rng::seed_from_u64(seed)))
}

/// A commanded tension `t_n` as winches that take their tension in steps of `quantum_n` take
/// it (the nearest step; as it is without steps, `quantum_n` 0). The plant side and the lanes
/// (`batch`) both round so.
#[inline(always)]
pub(crate) fn quantised(t_n: f64, quantum_n: f64) -> f64 {
    if quantum_n > 0.0 {
        (t_n / quantum_n).round() * quantum_n
    } else {
        t_n
    }
}

impl Winches {
    /// Winches holding `initial_n`, stepped every `dt_s`.
    pub fn new(realism: &Realism, dt_s: f64, initial_n: Vec4) -> Self {
        let alpha = realism.lag_share(dt_s);
        let initial_n = if realism.pull_only {
            initial_n.map(|v| v.max(0.0))
        } else {
            initial_n
        };
        Self {
            alpha,
            max_step_n: realism.tension_rate_n_s * dt_s,
            pull_only: realism.pull_only,
            tensions_n: initial_n,
        }
    }

    /// One tick with `commanded_n`: the tensions the cables carry during it, and whether a
    /// cable was commanded to push (left slack instead) under pull-only cables.
    #[inline]
    pub fn step(&mut self, commanded_n: &Vec4) -> (Vec4, bool) {
        let slack = self.pull_only && commanded_n.iter().any(|&v| v < 0.0);
        for i in 0..4 {
            self.tensions_n[i] = winch_step(
                self.tensions_n[i],
                commanded_n[i],
                self.pull_only,
                self.alpha,
                self.max_step_n,
            );
        }
        (self.tensions_n, slack)
    }
}

/// One winch over one tick: from the tension `now_n` towards `commanded_n` (at least 0 with
/// `pull_only`) through the first-order lag of share `alpha`, by at most `max_step_n`.
#[inline(always)]
pub(crate) fn winch_step(now_n: f64, commanded_n: f64, pull_only: bool, alpha: f64, max_step_n: f64) -> f64 {
    let target = if pull_only { commanded_n.max(0.0) } else { commanded_n };
    // Without a lag the target is taken exactly (not `now + (target - now)`).
    let wanted = if alpha == 1.0 {
        target
    } else {
        now_n + alpha * (target - now_n)
    };
    if (wanted - now_n).abs() <= max_step_n {
        wanted
    } else {
        now_n + max_step_n.copysign(wanted - now_n)
    }
}

/// The loop's delay: commands go in each tick and come out `delay_ticks` later. Of the
/// tensions (the plant's, `Vec4`), of the forces (the Kalman filter's force model, `Vec3`),
/// and of a group's lanes (`batch`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DelayLine<T = Vec4> {
    ring: [T; MAX_DELAY_TICKS as usize + 1],
    delay: usize,
    k: usize,
}

impl<T: Copy> DelayLine<T> {
    /// A delay of `delay_ticks` (at most [`MAX_DELAY_TICKS`]) whose first outputs are `hold`.
    pub fn new(delay_ticks: u32, hold: T) -> Self {
        Self {
            ring: [hold; MAX_DELAY_TICKS as usize + 1],
            delay: delay_ticks.min(MAX_DELAY_TICKS) as usize,
            k: 0,
        }
    }

    /// Every command in flight replaced by `hold` (what comes out next, and after it).
    pub(crate) fn fill(&mut self, hold: T) {
        self.ring = [hold; MAX_DELAY_TICKS as usize + 1];
    }

    /// Puts this tick's command in and takes out the one to apply now.
    #[inline]
    pub fn push(&mut self, command: T) -> T {
        *self.push_ref(&command)
    }

    /// [`DelayLine::push`] by reference (a group's lanes are kilobytes).
    #[inline(always)]
    pub(crate) fn push_ref<'a>(&'a mut self, command: &'a T) -> &'a T {
        if self.delay == 0 {
            return command;
        }
        let n = self.ring.len();
        self.ring[self.k % n] = *command;
        let out = &self.ring[(self.k + n - self.delay) % n];
        self.k += 1;
        out
    }
}

/// One tick of a first-order lag of share `share` (1: none) from `now` towards `target`.
#[inline(always)]
pub(crate) fn lag_step<T: Real>(now: T, target: T, share: f64) -> T {
    now + (target - now) * T::splat(share)
}

/// What the controller is shown, tick by tick.
#[derive(Debug, Clone)]
pub struct Sensor {
    frame: Frame,
    encoders: Encoders,
    noise: Option<(Normal<f64>, ChaCha8Rng)>,
    estimator: Option<PositionEstimator>,
    last: (Vec3, Vec3),
    /// What the Kalman filter's prediction assumes the commanded forces do.
    force_model: Option<ForceModel>,
}

/// The controller's model of how its commanded force reaches the end-effector: through the
/// loop's delay and the winches' lag (the configured realism), onto the model's mass with
/// gravity. The Kalman filter predicts with it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ForceModel {
    pub(crate) inv_mass: f64,
    pub(crate) gravity_m_s2: Vec3,
    delay: DelayLine<Vec3>,
    /// `1 - exp(-h / lag)`: the share of the step the lagged force takes per tick (1: no lag).
    pub(crate) lag_share: f64,
    pub(crate) force_n: Vec3,
}

impl ForceModel {
    /// The force model of `realism` for a controller's model of `mass_kg` holding `weight_n`,
    /// stepped every `dt_s`: the weight held through the delay and the lag at the start.
    pub(crate) fn new(realism: &Realism, mass_kg: f64, weight_n: Vec3, dt_s: f64) -> Self {
        ForceModel {
            inv_mass: 1.0 / mass_kg,
            gravity_m_s2: -weight_n / mass_kg,
            delay: DelayLine::new(realism.delay_ticks, weight_n),
            lag_share: realism.lag_share(dt_s),
            force_n: weight_n,
        }
    }

    /// The acceleration over the coming period after `commanded_n` was commanded.
    #[inline]
    fn accel(&mut self, commanded_n: &Vec3) -> Vec3 {
        let reaching = self.delay.push(*commanded_n);
        Vec3::from_fn(|a, _| {
            self.force_n[a] = lag_step(self.force_n[a], reaching[a], self.lag_share);
            model_accel(self.force_n[a], self.inv_mass, self.gravity_m_s2[a])
        })
    }
}

/// One axis of the force model's acceleration: the lagged force over the model's mass
/// (`inv_mass`), plus the model's gravity on that axis.
#[inline(always)]
pub(crate) fn model_accel<T: Real>(force_n: T, inv_mass: f64, gravity_m_s2: f64) -> T {
    force_n * T::splat(inv_mass) + T::splat(gravity_m_s2)
}

impl Sensor {
    /// The sensor of `realism` for an end-effector starting at `position_m` at rest.
    pub fn new(realism: &Realism, frame: Frame, position_m: Vec3, dt_s: f64) -> Result<Self, EstimatorError> {
        let (encoders, noise, estimator) = match realism.sensing {
            Sensing::Truth => return Ok(Self::truth(frame, position_m)),
            Sensing::Encoders {
                resolution_m,
                noise_m,
                velocity_cutoff_hz,
            } => (
                Encoders { resolution_m },
                noise_source(realism.seed, noise_m),
                Some(PositionEstimator::new(frame, position_m, dt_s, velocity_cutoff_hz)?),
            ),
        };
        Ok(Self {
            frame,
            encoders,
            noise,
            estimator,
            last: (position_m, Vec3::zeros()),
            force_model: None,
        })
    }

    /// This sensor with its velocity from a Kalman filter (an encoder sensor; a truth sensor is
    /// left as it is). The prediction uses the commands ([`Sensor::commanded`]) through the
    /// delay and the winch lag of `realism`, on a model of mass `mass_kg` under `weight_n`,
    /// starting from the force that holds it.
    pub fn with_kalman(
        mut self,
        accel_noise_m_s2: f64,
        realism: &Realism,
        mass_kg: f64,
        weight_n: Vec3,
        dt_s: f64,
    ) -> Result<Self, EstimatorError> {
        let Sensing::Encoders {
            resolution_m, noise_m, ..
        } = realism.sensing
        else {
            return Ok(self);
        };
        let settings = crate::sensing::KalmanSettings {
            accel_noise_m_s2,
            position_noise_m: crate::sensing::KalmanSettings::position_noise_for(resolution_m, noise_m),
        };
        if let Some(e) = self.estimator.take() {
            self.estimator = Some(e.with_kalman(settings)?);
        }
        self.force_model = Some(ForceModel::new(realism, mass_kg, weight_n, dt_s));
        Ok(self)
    }

    /// The force the controller commanded this tick (the Kalman filter predicts the next
    /// state with it; nothing otherwise).
    #[inline]
    pub fn commanded(&mut self, force_n: &Vec3) {
        if let (Some(m), Some(e)) = (self.force_model.as_mut(), self.estimator.as_mut()) {
            e.predict(&m.accel(force_n));
        }
    }

    /// The paper's sensor: the true state.
    pub fn truth(frame: Frame, position_m: Vec3) -> Self {
        Self {
            frame,
            encoders: Encoders::default(),
            noise: None,
            estimator: None,
            last: (position_m, Vec3::zeros()),
            force_model: None,
        }
    }

    /// The encoders' reading of the true cable lengths for the end-effector at `position_m`.
    #[inline]
    pub fn read(&mut self, position_m: &Vec3) -> Vec4 {
        let mut lengths = self.frame.cable_lengths(position_m);
        if let Some((normal, rng)) = &mut self.noise {
            for l in lengths.iter_mut() {
                *l += normal.sample(rng);
            }
        }
        self.encoders.quantise(&lengths)
    }

    /// Whether the controller estimates the state from the encoders (else it sees the truth).
    pub fn uses_encoders(&self) -> bool {
        self.estimator.is_some()
    }

    /// The controller's side: position and velocity estimated from the encoders' `lengths_m`
    /// (the last estimate when the fit fails). Only for an encoder sensor.
    #[inline]
    pub fn estimate(&mut self, lengths_m: &Vec4) -> (Vec3, Vec3) {
        if let Some(seen) = self.estimator.as_mut().and_then(|e| e.update(lengths_m)) {
            self.last = seen;
        }
        self.last
    }

    /// Prepares a join ahead of its tick (see [`PositionEstimator::prepare_join`]).
    pub fn prepare_join(&mut self) {
        if let Some(e) = self.estimator.as_mut() {
            e.prepare_join();
        }
    }

    /// A controller that joined a moving plant starts commanding `force_n`: the Kalman filter
    /// (if any) goes on from its estimate with a settled covariance, its bias emptied, and its
    /// model's force `force_n` (as if that had been commanded all along).
    pub fn join_at(&mut self, force_n: &Vec3) {
        if let (Some(m), Some(e)) = (self.force_model.as_mut(), self.estimator.as_mut()) {
            let _ = e.take_bias_m_s2();
            m.delay.fill(*force_n);
            m.force_n = *force_n;
        }
    }

    /// `n` samples that never came (lost in transit, or refused): the encoders' next
    /// difference spans them.
    #[inline]
    pub fn missed(&mut self, n: u64) {
        if let Some(e) = self.estimator.as_mut() {
            e.missed(n);
        }
    }

    /// Starts the estimate again from `position_m` at rest (a controller joining a running
    /// plant).
    pub fn restart(&mut self, position_m: Vec3) {
        if let Some(e) = self.estimator.as_mut()
            && e.reset(position_m).is_ok()
        {
            self.last = (position_m, Vec3::zeros());
            if let Some(m) = self.force_model.as_mut() {
                // A joining controller's first command holds the weight.
                let weight_n = -m.gravity_m_s2 / m.inv_mass;
                m.delay.fill(weight_n);
                m.force_n = weight_n;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ideal_winches_apply_the_command_at_once_even_a_negative_one() {
        let mut w = Winches::new(&Realism::IDEAL, 1e-3, Vec4::repeat(10.0));
        let cmd = Vec4::new(30.0, -5.0, 12.0, 0.5);
        assert_eq!(w.step(&cmd), (cmd, false));
    }

    #[test]
    fn pull_only_cables_go_slack_instead_of_pushing_and_say_so() {
        let r = Realism {
            pull_only: true,
            ..Realism::IDEAL
        };
        let mut w = Winches::new(&r, 1e-3, Vec4::repeat(10.0));
        let (t, slack) = w.step(&Vec4::new(30.0, -5.0, 12.0, 0.5));
        assert!(slack);
        assert_eq!(t, Vec4::new(30.0, 0.0, 12.0, 0.5));
        assert!(!w.step(&Vec4::repeat(1.0)).1);
    }

    #[test]
    fn a_lagging_winch_reaches_63_percent_of_a_step_after_one_time_constant() {
        let r = Realism {
            actuator_lag_s: 0.01,
            ..Realism::IDEAL
        };
        let mut w = Winches::new(&r, 1e-3, Vec4::zeros());
        let mut t = Vec4::zeros();
        for _ in 0..10 {
            t = w.step(&Vec4::repeat(100.0)).0;
        }
        assert!((t[0] - 100.0 * (1.0 - (-1.0f64).exp())).abs() < 1e-9, "{t:?}");
    }

    #[test]
    fn a_rate_limited_winch_changes_by_at_most_its_rate() {
        let r = Realism {
            tension_rate_n_s: 2000.0,
            ..Realism::IDEAL
        };
        let mut w = Winches::new(&r, 1e-3, Vec4::zeros());
        assert_eq!(
            w.step(&Vec4::new(100.0, -100.0, 1.0, 0.0)).0,
            Vec4::new(2.0, -2.0, 1.0, 0.0)
        );
    }

    #[test]
    fn a_delay_line_hands_each_command_on_after_its_ticks() {
        let hold = Vec4::repeat(-1.0);
        let mut d = DelayLine::new(3, hold);
        let outs: Vec<f64> = (0..6).map(|k| d.push(Vec4::repeat(k as f64))[0]).collect();
        assert_eq!(outs, [-1.0, -1.0, -1.0, 0.0, 1.0, 2.0]);
        let mut none = DelayLine::new(0, hold);
        assert_eq!(none.push(Vec4::repeat(5.0)), Vec4::repeat(5.0));
    }

    #[test]
    fn the_truth_sensor_shows_the_state_and_encoders_show_it_to_a_fraction_of_a_millimetre() {
        let frame = Frame::paper();
        let p = Vec3::new(2.6, 2.0, 1.5);
        let v = Vec3::new(0.0, 0.25, 0.0);
        let mut truth = Sensor::new(&Realism::IDEAL, frame, p, 1e-3).expect("sensor");
        // The controller side passes the state of a sensor without encoders through as shown.
        assert!(!truth.uses_encoders());
        assert_eq!(truth.read(&p), frame.cable_lengths(&p), "exact lengths, no noise");
        let counts = Realism {
            sensing: Sensing::Encoders {
                resolution_m: 1e-4,
                noise_m: 0.0,
                velocity_cutoff_hz: 50.0,
            },
            ..Realism::realistic()
        };
        let mut enc = Sensor::new(&counts, frame, p, 1e-3).expect("sensor");
        let mut seen = (p, v);
        for k in 0..200 {
            let pk = p + v * (k as f64 * 1e-3);
            let lengths = enc.read(&pk);
            seen = enc.estimate(&lengths);
            assert!((seen.0 - pk).norm() < 2e-4, "tick {k}: {:?} vs {pk:?}", seen.0);
        }
        assert!((seen.1 - v).norm() < 0.05, "velocity {:?}", seen.1);
    }

    #[test]
    fn realisations_repeat_and_keep_their_payload_within_20_percent() {
        let r = Realism::realistic();
        assert_eq!(r.realisation(3), r.realisation(3));
        let payloads: Vec<f64> = (0..20).map(|i| r.realisation(i).payload_factor).collect();
        assert!(payloads.iter().all(|p| (0.8..=1.2).contains(p)), "{payloads:?}");
        assert!(payloads.iter().any(|&p| p < 0.95) && payloads.iter().any(|&p| p > 1.05));
        assert_ne!(r.realisation(0).seed, r.realisation(1).seed);
    }

    #[test]
    fn sensor_noise_repeats_for_a_seed_and_differs_between_seeds() {
        let frame = Frame::paper();
        let p = Vec3::new(2.0, 2.0, 1.5);
        let noisy = |seed| Realism {
            sensing: Sensing::Encoders {
                resolution_m: 0.0,
                noise_m: 1e-3,
                velocity_cutoff_hz: 50.0,
            },
            seed,
            ..Realism::IDEAL
        };
        let reading = |seed| Sensor::new(&noisy(seed), frame, p, 1e-3).expect("sensor").read(&p);
        assert_eq!(reading(1), reading(1));
        assert_ne!(reading(1), reading(2));
        assert!((reading(1) - frame.cable_lengths(&p)).norm() > 0.0);
    }
}
