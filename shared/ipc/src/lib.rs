//! cdpr-rig's IPC contract: the sample layouts that cross process boundaries and the iceoryx2
//! services they travel on, with the one set of settings every process opens them with.
//!
//! This is the hardware boundary: a bridge to real winch drives depends on this crate alone
//! (and iceoryx2), not on the model, the tuner or the configuration. `docs/ipc.md` documents
//! every field and the timing contract.

pub mod samples;
pub mod services;

/// An iceoryx2 operation that failed: what was being done, and iceoryx2's own words.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("iceoryx2: {what}: {detail}")]
pub struct IpcError {
    pub what: String,
    pub detail: String,
}

impl IpcError {
    pub fn new(what: &str, detail: impl std::fmt::Debug) -> Self {
        Self {
            what: what.to_string(),
            detail: format!("{detail:?}"),
        }
    }
}
