//! Dynamics of the point-mass end-effector (paper section 3, with the sign convention of the
//! design notes) and the fixed-step integrators.
//!
//! `m Pddot = -J^T T + m (0, 0, -g) + d - b Pdot - F_c sign(Pdot)`: cables pull towards their
//! anchors (`-J^T T`, `T >= 0` for a real cable), gravity, the external disturbance `d`, and
//! the model errors of paper section 5 (viscous `b` and Coulomb `F_c` friction; a mass or
//! gravity different from the controller's model is set by giving the plant other values).
//! Tensions are held over a step (zero-order hold); the cable directions follow the position
//! within the step. Semi-implicit Euler (`v += a dt`, then `p += v dt`) reproduces the paper;
//! RK4 is offered for finer integration. SI units.

use crate::kinematics::{Frame, Jacobian};
use crate::real::Real;
use crate::tension::cable_force;
use crate::{Vec3, Vec4};

/// The physical parameters of the simulated end-effector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantParams {
    pub mass_kg: f64,
    pub gravity_m_s2: f64,
    /// Viscous friction per axis, N s/m.
    pub viscous_n_s_m: Vec3,
    /// Coulomb friction per axis, N.
    pub coulomb_n: Vec3,
}

impl PlantParams {
    /// Whether any axis has friction (the paper's plant has none, and adds nothing for it).
    #[inline]
    pub fn has_friction(&self) -> bool {
        self.viscous_n_s_m != Vec3::zeros() || self.coulomb_n != Vec3::zeros()
    }

    /// The paper's end-effector: 5 kg, g = 9.81 m/s^2, no friction.
    pub fn paper() -> Self {
        Self {
            mass_kg: 5.0,
            gravity_m_s2: 9.81,
            viscous_n_s_m: Vec3::zeros(),
            coulomb_n: Vec3::zeros(),
        }
    }
}

impl Default for PlantParams {
    fn default() -> Self {
        Self::paper()
    }
}

/// How the plant is integrated over one step (`plant.integrator` in a configuration).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Integrator {
    /// `v += a dt`, then `p += v dt` (the paper's reading).
    #[default]
    SemiImplicitEuler,
    /// Classical fourth-order Runge-Kutta with the tensions held.
    Rk4,
}

/// Position and velocity of the end-effector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    pub position_m: Vec3,
    pub velocity_m_s: Vec3,
}

impl State {
    /// At rest at `position_m`.
    pub fn at_rest(position_m: Vec3) -> Self {
        Self {
            position_m,
            velocity_m_s: Vec3::zeros(),
        }
    }

    /// Both vectors finite.
    pub fn is_finite(&self) -> bool {
        self.position_m
            .iter()
            .chain(self.velocity_m_s.iter())
            .all(|v| v.is_finite())
    }
}

/// Why a step could not be taken.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PlantError {
    #[error("the end-effector reached an anchor at {position_m:?} m: cable directions undefined")]
    OnAnchor { position_m: Vec3 },
}

/// The simulated robot: frame, parameters and state.
#[derive(Debug, Clone, PartialEq)]
pub struct Plant {
    pub frame: Frame,
    pub params: PlantParams,
    pub integrator: Integrator,
    /// Integration steps per control step (1 reproduces the paper).
    pub substeps: u32,
    pub state: State,
}

impl Plant {
    pub fn new(frame: Frame, params: PlantParams, integrator: Integrator, substeps: u32, state: State) -> Self {
        Self {
            frame,
            params,
            integrator,
            substeps: substeps.max(1),
            state,
        }
    }

    /// The acceleration at position `p` and velocity `v` under tensions `t` and force `d`.
    #[inline]
    pub fn acceleration(
        &self,
        p: &Vec3,
        v: &Vec3,
        tensions_n: &Vec4,
        disturbance_n: &Vec3,
    ) -> Result<Vec3, PlantError> {
        let j = self.frame.jacobian(p).ok_or(PlantError::OnAnchor { position_m: *p })?;
        Ok(self.acceleration_from(&j, v, tensions_n, disturbance_n))
    }

    /// [`Plant::step`] given the Jacobian at the current position (computed by whoever already
    /// has it): the same result, one Jacobian fewer, for the default single Euler step.
    #[inline(always)]
    pub fn step_from(
        &mut self,
        jacobian_now: &Jacobian,
        tensions_n: &Vec4,
        disturbance_n: &Vec3,
        dt_s: f64,
    ) -> Result<(), PlantError> {
        if !one_euler_step(self.integrator, self.substeps) {
            return self.step(tensions_n, disturbance_n, dt_s);
        }
        let State {
            position_m: p,
            velocity_m_s: v,
        } = self.state;
        let a = self.acceleration_from(jacobian_now, &v, tensions_n, disturbance_n);
        self.state = State::after_euler(&p, &v, &a, dt_s);
        Ok(())
    }

    #[inline(always)]
    fn acceleration_from(&self, j: &Jacobian, v: &Vec3, tensions_n: &Vec4, disturbance_n: &Vec3) -> Vec3 {
        let pp = &self.params;
        let mut force = cable_force(j, tensions_n) + disturbance_n;
        if pp.has_friction() {
            for c in 0..3 {
                force[c] += friction(v[c], pp.viscous_n_s_m[c], pp.coulomb_n[c]);
            }
        }
        Vec3::from_fn(|c, _| acceleration(c, force[c], pp.mass_kg, pp.gravity_m_s2))
    }

    /// Advances the state by `dt_s` with tensions and disturbance held (zero-order hold).
    pub fn step(&mut self, tensions_n: &Vec4, disturbance_n: &Vec3, dt_s: f64) -> Result<(), PlantError> {
        let h = dt_s / f64::from(self.substeps);
        for _ in 0..self.substeps {
            let State {
                position_m: p,
                velocity_m_s: v,
            } = self.state;
            self.state = match self.integrator {
                Integrator::SemiImplicitEuler => {
                    let a = self.acceleration(&p, &v, tensions_n, disturbance_n)?;
                    State::after_euler(&p, &v, &a, h)
                }
                Integrator::Rk4 => {
                    let acc = |p: &Vec3, v: &Vec3| self.acceleration(p, v, tensions_n, disturbance_n);
                    let a1 = acc(&p, &v)?;
                    let (p2, v2) = (p + v * (h / 2.0), v + a1 * (h / 2.0));
                    let a2 = acc(&p2, &v2)?;
                    let (p3, v3) = (p + v2 * (h / 2.0), v + a2 * (h / 2.0));
                    let a3 = acc(&p3, &v3)?;
                    let (p4, v4) = (p + v3 * h, v + a3 * h);
                    let a4 = acc(&p4, &v4)?;
                    State {
                        position_m: p + (v + v2 * 2.0 + v3 * 2.0 + v4) * (h / 6.0),
                        velocity_m_s: v + (a1 + a2 * 2.0 + a3 * 2.0 + a4) * (h / 6.0),
                    }
                }
            };
        }
        Ok(())
    }
}

impl State {
    /// [`euler`] on every axis.
    #[inline(always)]
    fn after_euler(p: &Vec3, v: &Vec3, a: &Vec3, dt_s: f64) -> State {
        let (mut position_m, mut velocity_m_s) = (*p, *v);
        for c in 0..3 {
            (position_m[c], velocity_m_s[c]) = euler(p[c], v[c], a[c], dt_s);
        }
        State {
            position_m,
            velocity_m_s,
        }
    }
}

/// Axis `axis`'s acceleration: the `force` on the end-effector over its mass, less
/// `gravity_m_s2` on the z axis (2). In any number type: one episode, or four lanes (`batch`).
#[inline(always)]
pub(crate) fn acceleration<T: Real>(axis: usize, force_n: T, mass_kg: T, gravity_m_s2: f64) -> T {
    let g = if axis == 2 { gravity_m_s2 } else { 0.0 };
    force_n / mass_kg - T::splat(g)
}

/// Whether a plant of `integrator` and `substeps` takes one semi-implicit Euler step a tick
/// (what the lanes step in lanes, and [`Plant::step_from`] with the tick's Jacobian).
#[inline(always)]
pub(crate) fn one_euler_step(integrator: Integrator, substeps: u32) -> bool {
    integrator == Integrator::SemiImplicitEuler && substeps == 1
}

/// One axis of the semi-implicit Euler step over `dt_s`: the velocity first, then the position
/// with the new velocity; `(position, velocity)`.
#[inline(always)]
pub(crate) fn euler<T: Real>(p: T, v: T, a: T, dt_s: f64) -> (T, T) {
    let v1 = v + a * T::splat(dt_s);
    (p + v1 * T::splat(dt_s), v1)
}

/// One axis of the friction at velocity `v`: viscous `-b v` and Coulomb `-F_c sign(v)`, with
/// `sign(0) = 0` so that it vanishes at rest (and NaN for a NaN velocity). The scalar plant and
/// the lanes' Euler step (`batch`, lane by lane) both call it.
#[inline(always)]
pub(crate) fn friction<T: Real>(v: T, viscous_n_s_m: f64, coulomb_n: f64) -> T {
    -(T::splat(viscous_n_s_m) * v) - T::splat(coulomb_n) * v.signum_or_zero()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plant(integrator: Integrator) -> Plant {
        Plant::new(
            Frame::paper(),
            PlantParams::paper(),
            integrator,
            1,
            State::at_rest(Vec3::new(2.0, 2.0, 1.5)),
        )
    }

    #[test]
    fn with_no_tension_the_end_effector_falls_freely() {
        let dt = 1e-3;
        for integrator in [Integrator::SemiImplicitEuler, Integrator::Rk4] {
            let mut p = plant(integrator);
            for _ in 0..300 {
                p.step(&Vec4::zeros(), &Vec3::zeros(), dt).expect("no anchor");
            }
            let t: f64 = 0.3;
            let z = 1.5 - 0.5 * 9.81 * t * t;
            // Semi-implicit Euler is first order: z_n = z0 - g dt^2 n (n + 1) / 2.
            let tol = if integrator == Integrator::Rk4 {
                1e-12
            } else {
                0.5 * 9.81 * dt * t + 1e-12
            };
            assert!(
                (p.state.position_m.z - z).abs() <= tol,
                "{integrator:?}: z = {}",
                p.state.position_m.z
            );
            assert!((p.state.velocity_m_s.z + 9.81 * t).abs() < 1e-9);
            assert_eq!(p.state.position_m.x, 2.0);
        }
    }

    #[test]
    fn balanced_tensions_hold_the_end_effector_still() {
        let mut p = plant(Integrator::SemiImplicitEuler);
        let j = p.frame.jacobian(&p.state.position_m).expect("inside");
        let t = crate::tension::pseudo_inverse(&j, &Vec3::new(0.0, 0.0, 5.0 * 9.81)).expect("full rank");
        for _ in 0..1000 {
            p.step(&t.tensions_n, &Vec3::zeros(), 1e-3).expect("no anchor");
        }
        assert!((p.state.position_m - Vec3::new(2.0, 2.0, 1.5)).norm() < 1e-9);
    }

    #[test]
    fn stepping_from_a_given_jacobian_equals_stepping() {
        let mut a = plant(Integrator::SemiImplicitEuler);
        a.params.viscous_n_s_m = Vec3::repeat(0.3);
        a.state.velocity_m_s = Vec3::new(0.1, -0.2, 0.05);
        let mut b = a.clone();
        let t = Vec4::new(10.0, 12.0, 14.0, 9.0);
        let d = Vec3::new(1.0, 2.0, -1.0);
        for _ in 0..100 {
            let j = b.frame.jacobian(&b.state.position_m).expect("inside");
            a.step(&t, &d, 1e-3).expect("no anchor");
            b.step_from(&j, &t, &d, 1e-3).expect("no anchor");
        }
        assert_eq!(a.state, b.state);
    }

    #[test]
    fn viscous_friction_slows_a_moving_end_effector() {
        let mut p = plant(Integrator::SemiImplicitEuler);
        p.params.gravity_m_s2 = 0.0;
        p.params.viscous_n_s_m = Vec3::repeat(5.0);
        p.state.velocity_m_s = Vec3::new(1.0, 0.0, 0.0);
        for _ in 0..1000 {
            p.step(&Vec4::zeros(), &Vec3::zeros(), 1e-3).expect("no anchor");
        }
        // b/m = 1/s: after 1 s the speed is about e^-1.
        assert!((p.state.velocity_m_s.x - (-1.0f64).exp()).abs() < 1e-3);
    }
}
