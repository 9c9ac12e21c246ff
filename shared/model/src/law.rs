//! The control law controller-proc runs each tick: trajectory, controller and tension
//! distribution, from a measured state to cable tensions.
//!
//! At tick `k` (time `t_k`): `e = P_d(t_k) - P`, `edot = Pdot_d(t_k) - Pdot`, `f` from the
//! controller, then `T` from `f`. The offline episode, the tuner and controller-proc all call
//! [`ControlLaw::step`], which is what makes a lockstep rig run reproduce the offline one.

use crate::controller::{AnyController, ControlInput, Controller, ControllerSpec};
use crate::kinematics::{Frame, Jacobian};
use crate::real::Real;
use crate::rejoin::Rejoin;
use crate::tension::{self, TensionMethod, Tensions};
use crate::trajectory::{Path, Waypoint};
use crate::{Vec3, Vec4};

/// One tick's command and what it was computed from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// The reference position the command steers to (the path, or the way back), metres.
    pub desired_m: Vec3,
    /// `P_d - P`, metres.
    pub error_m: Vec3,
    /// The controller's task-space force, newtons.
    pub force_n: Vec3,
    pub tensions: Tensions,
    /// The cable Jacobian at the measured position.
    pub jacobian: Jacobian,
}

/// Why no command could be computed from a state.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum LawError {
    #[error("state is not finite: position {position_m:?} m, velocity {velocity_m_s:?} m/s")]
    NonFiniteState { position_m: Vec3, velocity_m_s: Vec3 },
    #[error("no tension distribution at {position_m:?} m: the cable Jacobian has lost rank")]
    Singular { position_m: Vec3 },
    #[error("period_s = {period_s} s: the controller runs at a period of {expected_s} s")]
    WrongPeriod { period_s: f64, expected_s: f64 },
    /// A controller that joined a moving plant estimates for a few ticks before it commands.
    #[error("joining a moving plant: estimating, {ticks_left} ticks before the first command")]
    Joining { ticks_left: u32 },
}

/// Trajectory, controller and tension method together.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlLaw {
    pub frame: Frame,
    pub trajectory: Path,
    pub controller: AnyController,
    pub tension: TensionMethod,
    /// Seconds a way back to the path takes after [`ControlLaw::rejoin`] (0: the reference
    /// steps straight back onto the path, as in the paper).
    pub rejoin_s: f64,
    rejoin: Option<Rejoin>,
    /// The tensions of the last command (what a rate-limited distribution starts from).
    last_tensions_n: Option<Vec4>,
}

impl ControlLaw {
    pub fn new(frame: Frame, trajectory: Path, spec: &ControllerSpec, tension: TensionMethod) -> Self {
        Self {
            frame,
            trajectory,
            controller: spec.build(),
            tension,
            rejoin_s: 0.0,
            rejoin: None,
            last_tensions_n: None,
        }
    }

    /// The reference at `t_s`: the path, or the way back to it after a rejoin.
    #[inline(always)]
    fn desired(&mut self, t_s: f64) -> Waypoint {
        let path = self.trajectory.at(t_s);
        self.desired_on(t_s, path)
    }

    /// The reference at `t_s` given the path's waypoint there.
    #[inline(always)]
    fn desired_on(&mut self, t_s: f64, path: Waypoint) -> Waypoint {
        match self.rejoin {
            Some(r) if t_s < r.end_s() => r.reference(t_s, &path),
            Some(_) => {
                self.rejoin = None;
                path
            }
            None => path,
        }
    }

    /// Plans the way back to the path from the position measured at `t_s` (the end-effector
    /// was held off it, or this controller starts into a running plant): see
    /// [`crate::rejoin`]. A position that is not finite plans nothing and keeps the way planned
    /// before.
    pub fn rejoin(&mut self, t_s: f64, position_m: &Vec3) {
        if position_m.iter().all(|v| v.is_finite()) {
            self.rejoin = Rejoin::new(t_s, self.rejoin_s, &self.trajectory.at(t_s), position_m);
        }
    }

    #[inline(always)]
    fn input(desired: &Waypoint, position_m: &Vec3, velocity_m_s: &Vec3) -> Result<ControlInput, LawError> {
        if !usable(&(*position_m).into(), &(*velocity_m_s).into()) {
            return Err(LawError::NonFiniteState {
                position_m: *position_m,
                velocity_m_s: *velocity_m_s,
            });
        }
        Ok(ControlInput {
            error_m: Vec3::from_fn(|c, _| tracking_error(desired.position_m[c], position_m[c])),
            error_rate_m_s: Vec3::from_fn(|c, _| tracking_error(desired.velocity_m_s[c], velocity_m_s[c])),
        })
    }

    /// The command for the state measured at `t_s`; `dt_s` is the control period.
    #[inline(always)]
    pub fn step(&mut self, t_s: f64, position_m: &Vec3, velocity_m_s: &Vec3, dt_s: f64) -> Result<Command, LawError> {
        let desired = self.desired(t_s);
        self.step_towards(&desired, position_m, velocity_m_s, dt_s)
    }

    /// [`ControlLaw::step`] given the path's waypoint at `t_s` when the caller has it (from a
    /// table made once for many runs): the same command, the way back after a rejoin included.
    #[inline(always)]
    pub fn step_on(
        &mut self,
        t_s: f64,
        path: Option<&Waypoint>,
        position_m: &Vec3,
        velocity_m_s: &Vec3,
        dt_s: f64,
    ) -> Result<Command, LawError> {
        let path = match path {
            Some(w) => *w,
            None => self.trajectory.at(t_s),
        };
        let desired = self.desired_on(t_s, path);
        self.step_towards(&desired, position_m, velocity_m_s, dt_s)
    }

    /// The command towards the reference `desired` (no way back applied): what
    /// [`ControlLaw::step`] computes once the reference is known.
    #[inline(never)]
    pub fn step_towards(
        &mut self,
        desired: &Waypoint,
        position_m: &Vec3,
        velocity_m_s: &Vec3,
        dt_s: f64,
    ) -> Result<Command, LawError> {
        let desired = *desired;
        let input = Self::input(&desired, position_m, velocity_m_s)?;
        let j = self.frame.jacobian(position_m).ok_or(LawError::Singular {
            position_m: *position_m,
        })?;
        let force_n = self.controller.force(&input, dt_s);
        let tensions = match self.tension {
            TensionMethod::PseudoInverse => tension::pseudo_inverse(&j, &force_n),
            TensionMethod::Feasible { min_n, max_n } => tension::feasible(&j, &force_n, min_n, max_n),
            TensionMethod::FeasibleMidpoint { min_n, max_n } => tension::feasible_midpoint(&j, &force_n, min_n, max_n),
            TensionMethod::RateLimited {
                min_n,
                max_n,
                max_step_n,
            } => tension::rate_limited(&j, &force_n, min_n, max_n, max_step_n, self.last_tensions_n.as_ref()),
        }
        .ok_or(LawError::Singular {
            position_m: *position_m,
        })?;
        self.last_tensions_n = Some(tensions.tensions_n);
        Ok(Command {
            desired_m: desired.position_m,
            error_m: input.error_m,
            force_n,
            tensions,
            jacobian: j,
        })
    }

    /// Prepares the controller so that its first command at this state is `hold_n`
    /// (a bumpless start); false where the controller cannot.
    pub fn preload(
        &mut self,
        t_s: f64,
        position_m: &Vec3,
        velocity_m_s: &Vec3,
        hold_n: &Vec3,
        dt_s: f64,
    ) -> Result<bool, LawError> {
        let desired = self.desired(t_s);
        let input = Self::input(&desired, position_m, velocity_m_s)?;
        Ok(self.controller.preload(&input, hold_n, dt_s))
    }
}

/// Whether the law can act on a state: its position and velocity finite. In any number type:
/// the scalar law, or four lanes (`batch`).
#[inline(always)]
pub(crate) fn usable<T: Real>(position_m: &[T; 3], velocity_m_s: &[T; 3]) -> T::Mask {
    let (p, v) = (position_m, velocity_m_s);
    (p[0].is_finite() & p[1].is_finite() & p[2].is_finite()) & (v[0].is_finite() & v[1].is_finite() & v[2].is_finite())
}

/// An axis's tracking error: where the path is less where the state is, `desired - measured`
/// (of a position or of a velocity). In any number type.
#[inline(always)]
pub(crate) fn tracking_error<T: Real>(desired: f64, measured: T) -> T {
    T::splat(desired) - measured
}

#[cfg(test)]
mod tests {
    use crate::Vec3;
    use crate::realism::Realism;
    use crate::scenario::Scenario;

    /// The run of `scenario`'s law with the plant braked (held still, the controller preloaded
    /// to hold the weight and rejoining, as controller-proc does) from `brake_s` for
    /// `outage_s`: the time from the release until the error against the path is back under
    /// 5 mm, and the largest error from the brake on.
    fn after_a_brake(scenario: &Scenario, brake_s: f64, outage_s: f64) -> (f64, f64) {
        let s = scenario;
        let mut law = s.law();
        let mut plant = s.plant();
        let (brake, release) = ((brake_s / s.dt_s) as u64, ((brake_s + outage_s) / s.dt_s) as u64);
        let mut largest_m = 0.0f64;
        for k in 0..s.steps {
            let t = k as f64 * s.dt_s;
            let (p, v) = (plant.state.position_m, plant.state.velocity_m_s);
            let e = (s.trajectory.at(t).position_m - p).norm();
            if k >= brake {
                largest_m = largest_m.max(e);
            }
            if k > release && e <= 5e-3 {
                return (t - release as f64 * s.dt_s, largest_m);
            }
            if (brake..release).contains(&k) {
                law.rejoin(t, &p);
                law.preload(t, &p, &v, &s.weight_n(), s.dt_s).expect("finite state");
                plant.state.velocity_m_s = Vec3::zeros();
                continue;
            }
            let cmd = law.step(t, &p, &v, s.dt_s).expect("a command");
            plant
                .step(&cmd.tensions.tensions_n, &s.disturbance.at(t), s.dt_s)
                .expect("plant steps");
        }
        (f64::INFINITY, largest_m)
    }

    #[test]
    fn after_a_brake_the_way_back_brings_the_error_under_5_mm_within_2_s_where_a_step_does_not() {
        // The defaults' law (feasible tensions, bumpless start) on a plant without the realistic
        // winches and sensing, which this loop does not model.
        let mut s = Scenario::paper().realistic();
        s.realism = Realism::IDEAL;
        s.steps = 12_000;
        // Held for 0.1 s and for 0.5 s: the path moves on 25 mm and 125 mm meanwhile.
        for brake_s in [1.0, 1.7, 3.1, 4.0, 6.2, 8.5] {
            for outage_s in [0.1, 0.5] {
                s.rejoin_s = 1.0;
                let (planned, planned_m) = after_a_brake(&s, brake_s, outage_s);
                s.rejoin_s = 0.0;
                let (stepped, stepped_m) = after_a_brake(&s, brake_s, outage_s);
                let at = format!("brake at {brake_s} s for {outage_s} s");
                eprintln!(
                    "{at}: {planned:.3} s and {:.1} mm with a way back, {stepped:.3} s and {:.1} mm stepping back",
                    planned_m * 1e3,
                    stepped_m * 1e3
                );
                assert!(planned < 2.0, "{at}: {planned} s with a way back");
                assert!(stepped > planned, "{at}: {stepped} s stepping back");
                // The way back costs hardly a larger error than stepping onto the path.
                assert!(
                    planned_m <= 1.05 * stepped_m,
                    "{at}: {planned_m} m against {stepped_m} m"
                );
            }
        }
    }
}
