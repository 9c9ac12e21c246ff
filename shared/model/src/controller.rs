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

/// `sign(x)` with `sign(0) = 0` (Rust's `signum` gives 1 for +0).
#[inline]
fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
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
        let x1 = g.kp.component_mul(&input.error_m);
        let x2 = g.kd.component_mul(&input.error_rate_m_s);
        Vec3::from(self.fuzzy.infer3(x1.into(), x2.into()))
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
        self.integral_s += y * dt_s;
        let g = &self.gains;
        g.ko.component_mul(&(y + g.ki.component_mul(&self.integral_s)))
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

/// The robust fuzzy PID (paper eq 27): the fuzzy PID as equivalent control plus a switching
/// term, `f = u_fuzzy + Ks sign(sigma) + m c edot` with `sigma = edot + c e`.
#[derive(Debug, Clone, PartialEq)]
pub struct RobustFuzzyPid {
    pub inner: FuzzyPid,
    /// The mass the controller's model assumes, kg.
    pub model_mass_kg: f64,
}

impl RobustFuzzyPid {
    pub fn new(gains: Gains, fuzzy: FuzzySystem, model_mass_kg: f64) -> Self {
        Self {
            inner: FuzzyPid::new(gains, fuzzy),
            model_mass_kg,
        }
    }

    #[inline(always)]
    fn sliding_terms(&self, input: &ControlInput) -> Vec3 {
        let g = &self.inner.gains;
        let c_edot = g.c.component_mul(&input.error_rate_m_s);
        let sigma = input.error_rate_m_s + g.c.component_mul(&input.error_m);
        g.ks.component_mul(&sigma.map(sign)) + c_edot * self.model_mass_kg
    }
}

impl Controller for RobustFuzzyPid {
    #[inline(always)]
    fn force(&mut self, input: &ControlInput, dt_s: f64) -> Vec3 {
        self.inner.force(input, dt_s) + self.sliding_terms(input)
    }

    fn reset(&mut self) {
        self.inner.reset();
    }

    fn preload(&mut self, input: &ControlInput, hold_n: &Vec3, dt_s: f64) -> bool {
        let rest = hold_n - self.sliding_terms(input);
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
                fuzzy, model_mass_kg, ..
            } => ControllerSpec::RobustFuzzyPid {
                gains: new,
                fuzzy,
                model_mass_kg,
            },
            pid @ ControllerSpec::Pid { .. } => pid,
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
            } => AnyController::RobustFuzzyPid(RobustFuzzyPid::new(gains, fuzzy, model_mass_kg)),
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
        let mut robust = RobustFuzzyPid::new(g, FuzzySystem::default(), 5.0);
        let diff = robust.force(&i, 1e-3) - fuzzy.force(&i, 1e-3);
        // sigma = edot + c e = (c_x 0.01, -0.02 c_y, -0.1): signs +, -, -.
        let expected = Vec3::new(7.0, -7.0, -7.0 + 5.0 * g.c.z * -0.1);
        assert!((diff - expected).norm() < 1e-12, "diff = {diff:?}");
    }

    #[test]
    fn zero_sliding_variable_adds_no_switching_force() {
        let g = Gains::paper();
        let i = input(Vec3::zeros(), Vec3::zeros());
        let mut robust = RobustFuzzyPid::new(g, FuzzySystem::default(), 5.0);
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
