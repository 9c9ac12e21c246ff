//! The controllers, behind one trait: the fuzzy PID, the robust fuzzy PID (paper eq 27) and a
//! plain PID with gravity feed-forward as a baseline.
//!
//! A controller maps the tracking error `e = P_d - P` and its rate `edot = Pdot_d - Pdot`
//! (measured velocity, no numerical differentiation) to a desired task-space force `f` in
//! newtons; [`crate::tension`] turns `f` into cable tensions. Time enters only as the sample
//! period `dt_s`, so the same code runs offline, in the tuner and in controller-proc.
//!
//! The fuzzy PID (section 4, Fig. 2): `y = fuzzy(Kp e, Kd edot)`, and "the output of fuzzy
//! logic is summed with its scaled integration": `u = Ko (y + Ki integral(y dt))`. The integral
//! is of the fuzzy output `y`, not of the error (read as an integral of the error, the paper's
//! own gains make the y axis unstable), and it includes the current step (`I += y dt` first).

use crate::Vec3;
use crate::fuzzy::FuzzySystem;
use crate::gains::{Gains, PidGains};
use crate::real::Real;

/// What a controller sees at one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlInput {
    /// `P_d - P`, metres.
    pub error_m: Vec3,
    /// `Pdot_d - Pdot`, m/s.
    pub error_rate_m_s: Vec3,
}

/// A controller: error in, desired task-space force out.
pub trait Controller {
    /// The force for this step, newtons; `dt_s` is the sample period.
    fn force(&mut self, input: &ControlInput, dt_s: f64) -> Vec3;

    /// Forgets all internal state (integrators).
    fn reset(&mut self);

    /// Sets the internal state so that, for the error `input`, the next output is `hold_n`
    /// (e.g. the force that holds the end-effector against gravity): a bumpless start.
    /// Returns false where the controller has no state that can do this.
    fn preload(&mut self, input: &ControlInput, hold_n: &Vec3, dt_s: f64) -> bool;
}

/// Fig. 2's inputs to the inference, per axis: the error and its rate scaled, `(Kp e, Kd edot)`.
#[inline(always)]
pub(crate) fn fuzzy_inputs<T: Real>(kp: T, kd: T, e: T, edot: T) -> (T, T) {
    (kp * e, kd * edot)
}

/// Fig. 2 after the inference, per axis: the integral of the fuzzy output `y` takes this
/// step's first (`I += y dt`), then `u = Ko (y + Ki I)`. In any number type: one axis of one
/// episode, or of four lanes (`batch`).
#[inline(always)]
pub(crate) fn fuzzy_pid_output<T: Real>(y: T, integral_s: &mut T, ko: T, ki: T, dt_s: T) -> T {
    *integral_s = *integral_s + y * dt_s;
    ko * (y + ki * *integral_s)
}

/// The sliding variable of eq 27, `sigma = edot + c e`, per axis.
#[inline(always)]
pub(crate) fn sigma<T: Real>(c: T, e: T, edot: T) -> T {
    edot + c * e
}

/// The super-twisting law's integral part after a step of `dt_s` at `sigma`:
/// `w + sign(sigma) dt / time`, kept within +-1.
#[inline(always)]
pub(crate) fn next_twist<T: Real>(twist: T, sigma: T, dt_s: f64, time_s: f64) -> T {
    let step = sigma.sign_or_zero() * T::splat(dt_s) / T::splat(time_s);
    (twist + step).clamp(T::splat(-1.0), T::splat(1.0))
}

/// The `switching` law's integral part after a step of `dt_s` at the error `e` and its rate
/// `edot`: stepped by the super-twisting law, unchanged (zero) under the others.
#[inline(always)]
pub(crate) fn twist_after<T: Real>(switching: &Switching, twist: T, c: T, e: T, edot: T, dt_s: f64) -> T {
    match *switching {
        Switching::SuperTwisting { time_s, .. } => next_twist(twist, sigma(c, e, edot), dt_s, time_s),
        _ => twist,
    }
}

/// Eq 27's terms beyond the fuzzy PID, per axis: `Ks s(sigma) + m c edot`, with `s` the
/// `switching` law (`twist`: the super-twisting law's integral part, unused by the others).
#[inline(always)]
pub(crate) fn sliding_term<T: Real>(switching: &Switching, ks: T, c: T, e: T, edot: T, mass_kg: f64, twist: T) -> T {
    let c_edot = c * edot;
    let sigma = sigma(c, e, edot);
    let switched = match *switching {
        Switching::Sign => sigma.sign_or_zero(),
        Switching::BoundaryLayer { width_m_s } => (sigma / T::splat(width_m_s)).clamp(T::splat(-1.0), T::splat(1.0)),
        Switching::SuperTwisting { width_m_s, .. } => {
            sigma.sign_or_zero() * (sigma.abs() / T::splat(width_m_s)).sqrt() + twist
        }
    };
    ks * switched + c_edot * T::splat(mass_kg)
}

/// The fuzzy PID of the paper's Fig. 2.
#[derive(Debug, Clone, PartialEq)]
pub struct FuzzyPid {
    pub gains: Gains,
    fuzzy: FuzzySystem,
    /// Integral of the fuzzy output per axis, seconds.
    integral_s: Vec3,
}

impl FuzzyPid {
    pub fn new(gains: Gains, fuzzy: FuzzySystem) -> Self {
        Self {
            gains,
            fuzzy,
            integral_s: Vec3::zeros(),
        }
    }

    #[inline(always)]
    fn fuzzy_output(&self, input: &ControlInput) -> Vec3 {
        let g = &self.gains;
        let x: [(f64, f64); 3] =
            std::array::from_fn(|a| fuzzy_inputs(g.kp[a], g.kd[a], input.error_m[a], input.error_rate_m_s[a]));
        Vec3::from(self.fuzzy.infer3(x.map(|x| x.0), x.map(|x| x.1)))
    }

    /// The integral of the fuzzy output, per axis.
    pub fn integral_s(&self) -> Vec3 {
        self.integral_s
    }
}

impl Controller for FuzzyPid {
    #[inline(always)]
    fn force(&mut self, input: &ControlInput, dt_s: f64) -> Vec3 {
        let y = self.fuzzy_output(input);
        let g = &self.gains;
        let mut u = Vec3::zeros();
        for a in 0..3 {
            u[a] = fuzzy_pid_output(y[a], &mut self.integral_s[a], g.ko[a], g.ki[a], dt_s);
        }
        u
    }

    fn reset(&mut self) {
        self.integral_s = Vec3::zeros();
    }

    fn preload(&mut self, input: &ControlInput, hold_n: &Vec3, dt_s: f64) -> bool {
        // Solve Ko (y + Ki (I + y dt)) = hold for I: the next step adds y dt first.
        let y = self.fuzzy_output(input);
        let g = &self.gains;
        if g.ko.iter().chain(g.ki.iter()).any(|&v| v == 0.0) {
            return false;
        }
        self.integral_s = Vec3::from_fn(|a, _| (hold_n[a] / g.ko[a] - y[a]) / g.ki[a] - y[a] * dt_s);
        true
    }
}

/// The switching term of eq 27's sliding mode, `Ks s(sigma)`: the paper's sign, or one of the
/// usual remedies for its chattering.
///
/// With a lag between command and force (winches, a loop delay), a discontinuous `sign` makes
/// the tension jump by `2 Ks` whenever noise flips `sigma`'s sign: chattering. A boundary layer
/// trades it for a continuous law of gain `Ks / width` inside `|sigma| < width` (exact sliding
/// becomes ultimate boundedness within the layer); the super-twisting law is continuous and
/// keeps a finite-time convergence, its discontinuity moved into an integral.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Switching {
    /// `sign(sigma)`, the paper's.
    Sign,
    /// `sat(sigma / width)`: linear within `|sigma| < width_m_s`, the sign outside.
    BoundaryLayer { width_m_s: f64 },
    /// Super-twisting: `sqrt(|sigma| / width) sign(sigma) + w` with `dw/dt = sign(sigma) / time_s`
    /// and `|w| <= 1` (so that the integral part never asks more than `Ks`).
    SuperTwisting { width_m_s: f64, time_s: f64 },
}

impl Switching {
    /// The configuration's name of the law.
    pub fn name(&self) -> &'static str {
        match self {
            Switching::Sign => "sign",
            Switching::BoundaryLayer { .. } => "boundary-layer",
            Switching::SuperTwisting { .. } => "super-twisting",
        }
    }
}

/// The robust fuzzy PID (paper eq 27): the fuzzy PID as equivalent control plus a switching
/// term, `f = u_fuzzy + Ks sign(sigma) + m c edot` with `sigma = edot + c e` (`sign` or one of
/// the continuous laws of [`Switching`]).
#[derive(Debug, Clone, PartialEq)]
pub struct RobustFuzzyPid {
    pub inner: FuzzyPid,
    /// The mass the controller's model assumes, kg.
    pub model_mass_kg: f64,
    pub switching: Switching,
    /// The super-twisting law's integral part, per axis (dimensionless, within +-1).
    twist: Vec3,
}

impl RobustFuzzyPid {
    pub fn new(gains: Gains, fuzzy: FuzzySystem, model_mass_kg: f64, switching: Switching) -> Self {
        Self {
            inner: FuzzyPid::new(gains, fuzzy),
            model_mass_kg,
            switching,
            twist: Vec3::zeros(),
        }
    }

    #[inline(always)]
    fn sliding_terms(&self, input: &ControlInput) -> Vec3 {
        self.sliding_terms_with(input, &self.twist)
    }

    /// The super-twisting integral after a step of `dt_s` at `input` (unchanged otherwise).
    #[inline(always)]
    fn next_twist(&self, input: &ControlInput, dt_s: f64) -> Vec3 {
        let c = &self.inner.gains.c;
        Vec3::from_fn(|a, _| {
            twist_after(
                &self.switching,
                self.twist[a],
                c[a],
                input.error_m[a],
                input.error_rate_m_s[a],
                dt_s,
            )
        })
    }

    #[inline(always)]
    fn sliding_terms_with(&self, input: &ControlInput, twist: &Vec3) -> Vec3 {
        let g = &self.inner.gains;
        Vec3::from_fn(|a, _| {
            let (e, edot) = (input.error_m[a], input.error_rate_m_s[a]);
            sliding_term(&self.switching, g.ks[a], g.c[a], e, edot, self.model_mass_kg, twist[a])
        })
    }
}

impl Controller for RobustFuzzyPid {
    #[inline(always)]
    fn force(&mut self, input: &ControlInput, dt_s: f64) -> Vec3 {
        if let Switching::SuperTwisting { .. } = self.switching {
            self.twist = self.next_twist(input, dt_s);
        }
        self.inner.force(input, dt_s) + self.sliding_terms(input)
    }

    fn reset(&mut self) {
        self.inner.reset();
        self.twist = Vec3::zeros();
    }

    fn preload(&mut self, input: &ControlInput, hold_n: &Vec3, dt_s: f64) -> bool {
        // The next output's switching term, with the integral as that step will leave it.
        let rest = hold_n - self.sliding_terms_with(input, &self.next_twist(input, dt_s));
        self.inner.preload(input, &rest, dt_s)
    }
}

/// A plain PID on the error with gravity feed-forward `m g` upwards: the baseline.
#[derive(Debug, Clone, PartialEq)]
pub struct Pid {
    pub gains: PidGains,
    /// `m g` of the controller's model, newtons (upwards).
    pub gravity_feed_forward_n: f64,
    integral_m_s: Vec3,
}

impl Pid {
    pub fn new(gains: PidGains, model_mass_kg: f64, model_gravity_m_s2: f64) -> Self {
        Self {
            gains,
            gravity_feed_forward_n: model_mass_kg * model_gravity_m_s2,
            integral_m_s: Vec3::zeros(),
        }
    }

    fn without_integral(&self, input: &ControlInput) -> Vec3 {
        let g = &self.gains;
        g.kp.component_mul(&input.error_m)
            + g.kd.component_mul(&input.error_rate_m_s)
            + Vec3::new(0.0, 0.0, self.gravity_feed_forward_n)
    }
}

impl Controller for Pid {
    #[inline(always)]
    fn force(&mut self, input: &ControlInput, dt_s: f64) -> Vec3 {
        self.integral_m_s += input.error_m * dt_s;
        self.without_integral(input) + self.gains.ki.component_mul(&self.integral_m_s)
    }

    fn reset(&mut self) {
        self.integral_m_s = Vec3::zeros();
    }

    fn preload(&mut self, input: &ControlInput, hold_n: &Vec3, dt_s: f64) -> bool {
        let g = &self.gains;
        if g.ki.iter().any(|&v| v == 0.0) {
            return false;
        }
        let rest = hold_n - self.without_integral(input);
        self.integral_m_s = rest.component_div(&g.ki) - input.error_m * dt_s;
        true
    }
}

/// Which controller a configuration asks for, with everything it needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ControllerSpec {
    FuzzyPid {
        gains: Gains,
        fuzzy: FuzzySystem,
    },
    RobustFuzzyPid {
        gains: Gains,
        fuzzy: FuzzySystem,
        model_mass_kg: f64,
        switching: Switching,
    },
    Pid {
        gains: PidGains,
        model_mass_kg: f64,
        model_gravity_m_s2: f64,
    },
}

impl ControllerSpec {
    /// The same spec with the fuzzy gains replaced (the PID baseline keeps its own).
    pub fn with_gains(self, new: Gains) -> Self {
        match self {
            ControllerSpec::FuzzyPid { fuzzy, .. } => ControllerSpec::FuzzyPid { gains: new, fuzzy },
            ControllerSpec::RobustFuzzyPid {
                fuzzy,
                model_mass_kg,
                switching,
                ..
            } => ControllerSpec::RobustFuzzyPid {
                gains: new,
                fuzzy,
                model_mass_kg,
                switching,
            },
            pid @ ControllerSpec::Pid { .. } => pid,
        }
    }

    /// The same spec with the robust fuzzy PID's switching law replaced (the others have none).
    pub fn with_switching(self, law: Switching) -> Self {
        match self {
            ControllerSpec::RobustFuzzyPid {
                gains,
                fuzzy,
                model_mass_kg,
                ..
            } => ControllerSpec::RobustFuzzyPid {
                gains,
                fuzzy,
                model_mass_kg,
                switching: law,
            },
            other => other,
        }
    }

    /// The (robust) fuzzy PID's gains; `None` for the PID baseline, which has its own.
    pub fn fuzzy_gains(&self) -> Option<Gains> {
        match *self {
            ControllerSpec::FuzzyPid { gains, .. } | ControllerSpec::RobustFuzzyPid { gains, .. } => Some(gains),
            ControllerSpec::Pid { .. } => None,
        }
    }

    /// A short name for reports: `fuzzy-pid`, `robust-fuzzy-pid` or `pid`.
    pub fn name(&self) -> &'static str {
        match self {
            ControllerSpec::FuzzyPid { .. } => "fuzzy-pid",
            ControllerSpec::RobustFuzzyPid { .. } => "robust-fuzzy-pid",
            ControllerSpec::Pid { .. } => "pid",
        }
    }

    /// A fresh controller with zeroed state.
    pub fn build(&self) -> AnyController {
        match *self {
            ControllerSpec::FuzzyPid { gains, fuzzy } => AnyController::FuzzyPid(FuzzyPid::new(gains, fuzzy)),
            ControllerSpec::RobustFuzzyPid {
                gains,
                fuzzy,
                model_mass_kg,
                switching,
            } => AnyController::RobustFuzzyPid(RobustFuzzyPid::new(gains, fuzzy, model_mass_kg, switching)),
            ControllerSpec::Pid {
                gains,
                model_mass_kg,
                model_gravity_m_s2,
            } => AnyController::Pid(Pid::new(gains, model_mass_kg, model_gravity_m_s2)),
        }
    }
}

/// Any of the controllers, dispatched without a heap allocation.
#[derive(Debug, Clone, PartialEq)]
pub enum AnyController {
    FuzzyPid(FuzzyPid),
    RobustFuzzyPid(RobustFuzzyPid),
    Pid(Pid),
}

impl Controller for AnyController {
    #[inline(always)]
    fn force(&mut self, input: &ControlInput, dt_s: f64) -> Vec3 {
        match self {
            AnyController::FuzzyPid(c) => c.force(input, dt_s),
            AnyController::RobustFuzzyPid(c) => c.force(input, dt_s),
            AnyController::Pid(c) => c.force(input, dt_s),
        }
    }

    fn reset(&mut self) {
        match self {
            AnyController::FuzzyPid(c) => c.reset(),
            AnyController::RobustFuzzyPid(c) => c.reset(),
            AnyController::Pid(c) => c.reset(),
        }
    }

    fn preload(&mut self, input: &ControlInput, hold_n: &Vec3, dt_s: f64) -> bool {
        match self {
            AnyController::FuzzyPid(c) => c.preload(input, hold_n, dt_s),
            AnyController::RobustFuzzyPid(c) => c.preload(input, hold_n, dt_s),
            AnyController::Pid(c) => c.preload(input, hold_n, dt_s),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input(e: Vec3, edot: Vec3) -> ControlInput {
        ControlInput {
            error_m: e,
            error_rate_m_s: edot,
        }
    }

    #[test]
    fn fuzzy_pid_integrates_its_fuzzy_output_not_the_error() {
        let mut c = FuzzyPid::new(Gains::paper(), FuzzySystem::default());
        let i = input(Vec3::new(0.1, 0.0, 0.0), Vec3::zeros());
        let y = FuzzySystem::default().infer(Gains::paper().kp.x * 0.1, 0.0);
        c.force(&i, 1e-3);
        c.force(&i, 1e-3);
        assert!((c.integral_s().x - 2.0 * y * 1e-3).abs() < 1e-15);
    }

    #[test]
    fn fuzzy_pid_pushes_towards_the_desired_position() {
        let mut c = FuzzyPid::new(Gains::paper(), FuzzySystem::default());
        let f = c.force(&input(Vec3::new(0.2, -0.2, 0.1), Vec3::zeros()), 1e-3);
        assert!(f.x > 0.0 && f.y < 0.0 && f.z > 0.0, "f = {f:?}");
    }

    #[test]
    fn robust_adds_switching_and_sliding_terms_to_the_fuzzy_pid() {
        let g = Gains::paper();
        let i = input(Vec3::new(0.01, -0.02, 0.0), Vec3::new(0.0, 0.0, -0.1));
        let mut fuzzy = FuzzyPid::new(g, FuzzySystem::default());
        let mut robust = RobustFuzzyPid::new(g, FuzzySystem::default(), 5.0, Switching::Sign);
        let diff = robust.force(&i, 1e-3) - fuzzy.force(&i, 1e-3);
        // sigma = edot + c e = (c_x 0.01, -0.02 c_y, -0.1): signs +, -, -.
        let expected = Vec3::new(7.0, -7.0, -7.0 + 5.0 * g.c.z * -0.1);
        assert!((diff - expected).norm() < 1e-12, "diff = {diff:?}");
    }

    #[test]
    fn the_continuous_laws_are_the_sign_outside_their_layer_and_smooth_inside() {
        let g = Gains::paper();
        let law = |switching| RobustFuzzyPid::new(g, FuzzySystem::default(), 5.0, switching);
        let sign = law(Switching::Sign);
        let layer = law(Switching::BoundaryLayer { width_m_s: 0.05 });
        // sigma = edot + c e, e = 0: sigma = edot.
        let far = input(Vec3::zeros(), Vec3::new(0.2, -0.2, 0.0));
        assert_eq!(layer.sliding_terms(&far), sign.sliding_terms(&far), "outside the layer");
        let near = input(Vec3::zeros(), Vec3::new(0.01, -0.025, 0.0));
        let c_edot = g.c.component_mul(&near.error_rate_m_s) * 5.0;
        let inside = layer.sliding_terms(&near) - c_edot;
        assert!((inside.x - g.ks.x * 0.2).abs() < 1e-12, "{inside}");
        assert!((inside.y + g.ks.y * 0.5).abs() < 1e-12, "{inside}");
        assert_eq!(inside.z, 0.0);
        // A sign flip of a tiny sigma moves the paper's term by 2 Ks, the layer's by almost nothing.
        let (a, b) = (
            input(Vec3::zeros(), Vec3::repeat(1e-6)),
            input(Vec3::zeros(), Vec3::repeat(-1e-6)),
        );
        let jump = |c: &RobustFuzzyPid| (c.sliding_terms(&a) - c.sliding_terms(&b)).x.abs();
        assert!((jump(&sign) - 2.0 * g.ks.x).abs() < 1e-3);
        assert!(jump(&layer) < 1e-3);
    }

    #[test]
    fn super_twisting_integrates_the_sign_within_its_bound() {
        let g = Gains::paper();
        let mut st = RobustFuzzyPid::new(
            g,
            FuzzySystem::default(),
            5.0,
            Switching::SuperTwisting {
                width_m_s: 0.05,
                time_s: 0.1,
            },
        );
        let i = input(Vec3::zeros(), Vec3::new(0.0125, -0.0125, 0.0));
        // After 50 ms of a positive sigma the integral part is 0.5 (dt / time each step).
        for _ in 0..50 {
            st.force(&i, 1e-3);
        }
        assert!(
            (st.twist.x - 0.5).abs() < 1e-12 && (st.twist.y + 0.5).abs() < 1e-12,
            "{}",
            st.twist
        );
        assert_eq!(st.twist.z, 0.0);
        for _ in 0..200 {
            st.force(&i, 1e-3);
        }
        assert_eq!(st.twist.x, 1.0, "held at its bound");
        // The continuous part: sqrt(|sigma| / width) = 0.5, plus the integral 1.
        let c_edot = g.c.component_mul(&i.error_rate_m_s) * 5.0;
        let x = (st.sliding_terms(&i) - c_edot).x;
        assert!((x - g.ks.x * 1.5).abs() < 1e-12, "{x}");
        st.reset();
        assert_eq!(st.twist, Vec3::zeros());
    }

    #[test]
    fn zero_sliding_variable_adds_no_switching_force() {
        let g = Gains::paper();
        let i = input(Vec3::zeros(), Vec3::zeros());
        let mut robust = RobustFuzzyPid::new(g, FuzzySystem::default(), 5.0, Switching::Sign);
        assert!(robust.force(&i, 1e-3).norm() < 1e-12);
    }

    #[test]
    fn preload_makes_the_next_output_the_holding_force() {
        let hold = Vec3::new(0.0, 0.0, 5.0 * 9.81);
        let i = input(Vec3::new(1e-3, 0.0, -2e-3), Vec3::new(0.0, 0.25, 0.0));
        for spec in [
            ControllerSpec::FuzzyPid {
                gains: Gains::paper(),
                fuzzy: FuzzySystem::default(),
            },
            ControllerSpec::RobustFuzzyPid {
                gains: Gains::paper(),
                fuzzy: FuzzySystem::default(),
                model_mass_kg: 5.0,
                switching: Switching::Sign,
            },
            ControllerSpec::RobustFuzzyPid {
                gains: Gains::paper(),
                fuzzy: FuzzySystem::default(),
                model_mass_kg: 5.0,
                switching: Switching::BoundaryLayer { width_m_s: 0.05 },
            },
            ControllerSpec::RobustFuzzyPid {
                gains: Gains::paper(),
                fuzzy: FuzzySystem::default(),
                model_mass_kg: 5.0,
                switching: Switching::SuperTwisting {
                    width_m_s: 0.05,
                    time_s: 0.05,
                },
            },
            ControllerSpec::Pid {
                gains: PidGains::default(),
                model_mass_kg: 5.0,
                model_gravity_m_s2: 9.81,
            },
        ] {
            let mut c = spec.build();
            assert!(c.preload(&i, &hold, 1e-3));
            let f = c.force(&i, 1e-3);
            assert!((f - hold).norm() < 1e-9, "{}: first output {f:?}", spec.name());
        }
    }

    #[test]
    fn pid_holds_gravity_with_zero_error() {
        let mut c = Pid::new(PidGains::default(), 5.0, 9.81);
        let f = c.force(&input(Vec3::zeros(), Vec3::zeros()), 1e-3);
        assert_eq!(f, Vec3::new(0.0, 0.0, 5.0 * 9.81));
    }
}
