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
//!
//! docs/recording.md lists the channels and their fields.

pub mod channels;
pub mod frame;
pub mod live;
pub mod reader;
pub mod writer;

/// Why a recording could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("cannot create the recording {path}: {detail}")]
    Create { path: String, detail: String },
    #[error("cannot start the live view on {address}: {detail}")]
    Live { address: String, detail: String },
    #[error("writing the recording: {0}")]
    Write(String),
    #[error("cannot read the recording {path}: {detail}")]
    Read { path: String, detail: String },
}
