//! The two messages of one tick between the plant side and the controller side: the state the
//! controller is shown, and the tension command it answers with. The rig's samples
//! (`cdpr_ipc`) carry the same over shared memory; `cdpr_rig::convert` crosses between them.

use crate::{Vec3, Vec4};

/// One state as the controller receives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateInput {
    pub tick: u64,
    /// Simulated time of the tick, seconds.
    pub t_s: f64,
    /// The control period, seconds.
    pub period_s: f64,
    /// The plant is held by its brakes.
    pub braked: bool,
    /// What is shown is the true state, bit for bit (no encoders, no sensor fault): the plant
    /// side's own knowledge, false for a state that came over the wire.
    pub exact: bool,
    pub position_m: Vec3,
    pub velocity_m_s: Vec3,
    /// The encoders' cable lengths (read only by an encoder controller), metres.
    pub lengths_m: Vec4,
}

/// A tension command as the plant side receives it: from controller-proc's sample, or from the
/// controller side of the offline episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TensionCommand {
    /// The tick of the state it answers.
    pub tick: u64,
    /// The controller computed tensions (false: it had no command for that state).
    pub ok: bool,
    /// Its time stamps are in order and echo the state it answers: the wire's check
    /// (`cdpr_rig::convert::command`); true in-process.
    pub stamped: bool,
    pub tensions_n: Vec4,
    /// The task-space force the tensions were computed from, newtons.
    pub force_n: Vec3,
    /// How far the tensions' force is from `force_n`, newtons.
    pub force_error_n: f64,
    /// The gains version in use (0: the configured gains).
    pub gains_version: u64,
    /// The position and velocity the command was computed from (the controller's estimate,
    /// or the state it was shown), metres and m/s.
    pub estimated_m: (Vec3, Vec3),
}

impl TensionCommand {
    /// The in-process answer to tick `tick`: the law's command `cmd`, computed with gains
    /// `gains_version` from `estimated_m` (what the offline episode and the tests hand the
    /// plant side; over the wire, `cdpr_rig::convert::command` makes it from a sample).
    pub fn answering(tick: u64, cmd: &crate::law::Command, gains_version: u64, estimated_m: (Vec3, Vec3)) -> Self {
        Self {
            tick,
            ok: true,
            stamped: true,
            tensions_n: cmd.tensions.tensions_n,
            force_n: cmd.force_n,
            force_error_n: cmd.tensions.force_error_n,
            gains_version,
            estimated_m,
        }
    }
}
