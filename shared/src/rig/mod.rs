//! The hardware-in-the-loop rig: the processes' loops over iceoryx2 shared memory.
//!
//! `samples` holds the layouts that cross process boundaries (the hardware boundary: a bridge
//! to real winch drives speaks these), `services` their names and the one set of QoS settings
//! every process opens them with, `clock` the monotonic clock and absolute sleeps, `realtime`
//! pinning, SCHED_FIFO and locked memory, `plant` and `controller` the two loops of the
//! timing contract (docs/ipc.md), `misses` the attribution of deadline misses to stages,
//! `intervals` the interval logs of long runs, `safety` the plant's watchdog and safe state, `report` what a run leaves behind, `soak` the summary
//! of a long run. The maths stays in the
//! rest of the library; these modules only move its inputs and outputs.

pub mod clock;
pub mod controller;
pub mod intervals;
pub mod misses;
pub mod plant;
pub mod realtime;
pub mod report;
pub mod safety;
pub mod samples;
pub mod services;
pub mod soak;

/// How the plant paces the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Absolute-deadline ticks at the period; late tensions are deadline misses.
    Realtime,
    /// No sleeping: each tick steps as soon as its tension arrives (deterministic).
    Lockstep,
}

impl Mode {
    pub fn name(self) -> &'static str {
        match self {
            Mode::Realtime => "realtime",
            Mode::Lockstep => "lockstep",
        }
    }
}

/// Why a rig process could not go on.
#[derive(Debug, thiserror::Error)]
pub enum RigError {
    #[error("iceoryx2: {0}")]
    Ipc(String),
    #[error("{0}")]
    Timeout(String),
    #[error("cannot write {path}: {source}")]
    Write {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    #[error("{0}")]
    Peer(String),
}

impl RigError {
    pub(crate) fn ipc(what: &str, e: impl std::fmt::Debug) -> Self {
        RigError::Ipc(format!("{what}: {e:?}"))
    }
}
