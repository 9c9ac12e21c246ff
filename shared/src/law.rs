//! The control law controller-proc runs each tick: trajectory, controller and tension
//! distribution, from a measured state to cable tensions.
//!
//! At tick `k` (time `t_k`): `e = P_d(t_k) - P`, `edot = Pdot_d(t_k) - Pdot`, `f` from the
//! controller, then `T` from `f`. The offline episode, the tuner and controller-proc all call
//! [`ControlLaw::step`], which is what makes a lockstep rig run reproduce the offline one.

use crate::Vec3;
use crate::controller::{AnyController, ControlInput, Controller, ControllerSpec};
use crate::kinematics::{Frame, Jacobian};
use crate::tension::{self, TensionMethod, Tensions};
use crate::trajectory::{Trajectory, Waypoint};

/// One tick's command and what it was computed from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    pub desired: Waypoint,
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
}

/// Trajectory, controller and tension method together.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlLaw {
    pub frame: Frame,
    pub trajectory: Trajectory,
    pub controller: AnyController,
    pub tension: TensionMethod,
}

impl ControlLaw {
    pub fn new(frame: Frame, trajectory: Trajectory, spec: &ControllerSpec, tension: TensionMethod) -> Self {
        Self {
            frame,
            trajectory,
            controller: spec.build(),
            tension,
        }
    }

    #[inline(always)]
    fn input(desired: &Waypoint, position_m: &Vec3, velocity_m_s: &Vec3) -> Result<ControlInput, LawError> {
        if !position_m.iter().chain(velocity_m_s.iter()).all(|v| v.is_finite()) {
            return Err(LawError::NonFiniteState {
                position_m: *position_m,
                velocity_m_s: *velocity_m_s,
            });
        }
        Ok(ControlInput {
            error_m: desired.position_m - position_m,
            error_rate_m_s: desired.velocity_m_s - velocity_m_s,
        })
    }

    /// The command for the state measured at `t_s`; `dt_s` is the control period.
    #[inline(always)]
    pub fn step(&mut self, t_s: f64, position_m: &Vec3, velocity_m_s: &Vec3, dt_s: f64) -> Result<Command, LawError> {
        let desired = self.trajectory.at(t_s);
        self.step_towards(&desired, position_m, velocity_m_s, dt_s)
    }

    /// [`ControlLaw::step`] given the trajectory's waypoint at `t_s` (e.g. from a table made
    /// once for many runs): the same command.
    #[inline(always)]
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
        }
        .ok_or(LawError::Singular {
            position_m: *position_m,
        })?;
        Ok(Command {
            desired,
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
        let input = Self::input(&self.trajectory.at(t_s), position_m, velocity_m_s)?;
        Ok(self.controller.preload(&input, hold_n, dt_s))
    }
}
