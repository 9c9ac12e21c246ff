//! Recordings of rig runs, in MCAP (ROS 2's bag format, which Foxglove and Rerun open).
//!
//! - [`frame`]: what the plant's loop hands the recorder each tick ([`frame::Entry`]), plain
//!   copies of what it already holds, so the loop only pushes them into a preallocated queue.
//! - [`channels`]: the recording's channels, their JSON messages and the JSON Schemas that let
//!   Foxglove plot every number as it is.
//! - [`writer`]: turns entries into messages on an MCAP file and, if asked, the live Foxglove
//!   WebSocket server; it runs on a thread of its own, never on the loop.
//! - [`live`]: the live view's front door, which serves both names of the Foxglove protocol.
//! - [`reader`]: reads a recording back (replay, tests).
//! - [`recover`]: closes a recording whose writer was killed, after its last complete record.
//!
//! docs/recording.md lists the channels and their fields.

use std::path::PathBuf;

pub mod channels;
pub mod frame;
pub mod live;
pub mod reader;
pub mod recover;
pub mod writer;

/// Why a recording could not be written or read: one variant per operation, its cause kept.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("cannot make the directory {} for the recording: {source}", path.display())]
    Directory { path: PathBuf, source: std::io::Error },
    #[error("cannot create the recording {}: {source}", path.display())]
    Create {
        path: PathBuf,
        source: foxglove::FoxgloveError,
    },
    #[error("cannot finish the recording {}: {source}", path.display())]
    Finish {
        path: PathBuf,
        source: foxglove::FoxgloveError,
    },
    #[error("cannot write the recording {} to the disk: {source}", path.display())]
    Flush { path: PathBuf, source: std::io::Error },
    #[error("cannot start the live view's server: {source}")]
    LiveServer { source: foxglove::FoxgloveError },
    #[error("cannot open the live view on {address}: {source}")]
    Live { address: String, source: std::io::Error },
    #[error("cannot declare the channel {topic}: {source}")]
    Declare {
        topic: &'static str,
        source: foxglove::FoxgloveError,
    },
    #[error("cannot start the recorder's thread: {source}")]
    Thread { source: std::io::Error },
    #[error("the recorder's thread {0}")]
    ThreadEnded(&'static str),
    #[error("cannot read the recording {}: {source}", path.display())]
    Open { path: PathBuf, source: std::io::Error },
    #[error("the recording {} is not MCAP as written here: {source}", path.display())]
    Mcap { path: PathBuf, source: mcap::McapError },
    #[error("the recording {}: {what}", path.display())]
    Content { path: PathBuf, what: String },
}

/// The bytes of the recording at `path`.
fn read_file(path: &std::path::Path) -> Result<Vec<u8>, RecordError> {
    std::fs::read(path).map_err(|source| RecordError::Open {
        path: path.to_path_buf(),
        source,
    })
}
