//! cdpr-rig's runtime: the processes' loops over iceoryx2 shared memory, around the model's
//! one tick of the plant side and of the controller side.
//!
//! `cli` holds what every binary does around its work (arguments, loading, Ctrl-C, exit),
//! `clock` the monotonic clock and absolute sleeps, `realtime` pinning, SCHED_FIFO and
//! locked memory, `plant` and `controller` the two loops of the timing contract
//! (docs/ipc.md), `injector` disturbance-proc's work, `convert` the crossing between the contract's samples and the model's types,
//! `misses` the attribution of deadline misses to stages,
//! `intervals` the interval logs of long runs, `report` what a run leaves behind (and reads it back), `launch` the one launcher of a rig
//! run. The maths
//! stays in `cdpr_model`; these modules only keep the clock and move its inputs and outputs.

#[cfg(test)]
mod boundary;
pub mod chaos;
pub mod cli;
pub mod clock;
pub mod controller;
pub mod convert;
pub mod heap;

/// The unit tests count their own heap (`heap::thread_net_bytes`).
#[cfg(test)]
#[global_allocator]
static HEAP: heap::Counting = heap::Counting;
pub mod host;
pub mod injector;
pub mod intervals;
pub mod launch;
pub mod misses;
pub mod plant;
pub mod polling;
pub mod realtime;
pub mod recording;
pub mod replay;
pub mod report;

/// How the plant paces the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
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

/// Why a rig process could not go on; each variant carries what a message needs.
#[derive(Debug, thiserror::Error)]
pub enum RigError {
    #[error(transparent)]
    Ipc(#[from] cdpr_ipc::IpcError),
    #[error("recording: {0}")]
    Record(cdpr_record::RecordError),
    #[error("the disturbance definition: {0}")]
    Definition(#[from] convert::DefinitionError),
    #[error("stopped before the first tick")]
    StoppedBeforeStart,
    #[error("no controller on {service}: start controller-proc with the same rig name (waited {waited_s} s)")]
    NoController { service: String, waited_s: f64 },
    #[error(
        "no disturbance definition on {service}: start disturbance-proc with the same rig name (waited {waited_s} s)"
    )]
    NoDisturbance { service: String, waited_s: f64 },
    #[error("lockstep: no tension for tick {tick} within {waited_s} s; is controller-proc running on rig {rig:?}?")]
    LockstepTimeout { tick: u64, waited_s: f64, rig: String },
    #[error("no state from plant-proc for {quiet_ms} ms: the plant stopped or died")]
    PlantGone { quiet_ms: u128 },
    #[error("no state on {service} for {quiet_ms} ms since the start: no plant-proc (or bridge) on this rig")]
    NoPlant { quiet_ms: u128, service: String },
    #[error("the {side}'s sensor cannot be built: {source}")]
    Sensor {
        side: &'static str,
        source: cdpr_model::sensing::EstimatorError,
    },
    #[error(transparent)]
    IntervalLog(#[from] intervals::IntervalError),
    #[error("cannot write {path}: {source}")]
    Write {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    #[error("cannot read {path}: {message}")]
    Read { path: std::path::PathBuf, message: String },
    /// What is in the slot refused to start (a bridge's drives do not match its drive file):
    /// bad input, exit code 2.
    #[error("{0}")]
    SlotRefused(String),
    /// What is in the slot could not start (the bus failed): exit code 1.
    #[error("{0}")]
    SlotFailed(String),
}
