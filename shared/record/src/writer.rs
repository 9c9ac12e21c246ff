//! The recorder's writer: entries in, JSON messages out, onto an MCAP file and, when asked,
//! the live Foxglove WebSocket server (both sinks of one foxglove context, so the file and the
//! live view get the same messages). It runs on the recorder's thread; nothing here is meant
//! for the 1 kHz loop.

use crate::RecordError;
use crate::channels::{self, AnswerMessage, BusMessage, GainsMessage, TickMessages};
use crate::frame::Entry;
use crate::live::FrontDoor;
use foxglove::{Context, McapWriteOptions, McapWriterHandle, PartialMetadata, RawChannel, WebSocketServerHandle};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Where a recording goes and how much of the run it keeps.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordOptions {
    /// The MCAP file (None: no file).
    pub path: Option<PathBuf>,
    /// Serve the channels live on 127.0.0.1 at this port (0: any free port).
    pub live_port: Option<u16>,
    /// Keep every this many ticks on the per-tick channels (1: every tick); events always.
    pub every: u64,
}

/// What the recording says about the run (the MCAP metadata record [`channels::RUN_METADATA`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RunInfo {
    pub rig: String,
    pub mode: String,
    pub period_s: f64,
    /// The scenario the plant ran, as a configuration file (TOML).
    pub config: String,
}

/// What was written, per channel.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Written {
    pub messages: BTreeMap<&'static str, u64>,
    /// The first write error, if any (the rest of the run is then not written).
    pub error: Option<String>,
}

pub struct Writer {
    /// The context both sinks belong to (its own, so two recordings never cross).
    _context: Arc<Context>,
    file: Option<(PathBuf, McapWriterHandle<BufWriter<File>>)>,
    /// The SDK's server (on a port of its own) and the front door clients connect to.
    live: Option<(WebSocketServerHandle, FrontDoor)>,
    channels: BTreeMap<&'static str, Arc<RawChannel>>,
    every: u64,
    /// Log times: the wall clock at the start plus the tick's simulated time, so that
    /// Foxglove shows the run at its date and the ticks evenly spaced, in lockstep too.
    start_unix_ns: u64,
    period_ns: u64,
    buffer: Vec<u8>,
    written: Written,
    /// The last gains version recorded (a push can reach the recorder twice: as history and
    /// as it is sent).
    last_gains: Option<u64>,
    /// The last tick written (events are logged at its time, on the ticks' time line).
    last_tick: u64,
}

/// Records without chunks: every message goes to the file as it comes, so the writer holds
/// nothing that grows with the run (a chunked writer keeps an index entry per chunk for the
/// summary, and its chunk's buffers rise and fall with the chunk), and a writer killed loses
/// only what its 8 KiB file buffer held. The price is no compression: a soak's recording (every
/// 100th tick) takes about 64 MB an hour, a full-rate one about 6.5 GB (docs/recording.md).
/// Readers scan a file without chunk indexes from start to end.
fn write_options() -> McapWriteOptions {
    McapWriteOptions::new().use_chunks(false)
}

/// The live server on a free port of 127.0.0.1, behind the front door on `port`.
fn open_live(
    context: &Arc<Context>,
    run: &RunInfo,
    port: u16,
) -> Result<(WebSocketServerHandle, FrontDoor), RecordError> {
    let address = format!("127.0.0.1:{port}");

    let server = context
        .websocket_server()
        .name(format!("cdpr-rig {}", run.rig))
        .bind("127.0.0.1", 0)
        .start_blocking()
        .map_err(|source| RecordError::LiveServer { source })?;
    let inner = SocketAddr::from(([127, 0, 0, 1], server.port()));
    let door = FrontDoor::open(SocketAddr::from(([127, 0, 0, 1], port)), inner)
        .map_err(|source| RecordError::Live { address, source })?;
    Ok((server, door))
}

impl Writer {
    /// Opens the file (it must not exist yet) and the live server, and declares every channel.
    pub fn open(options: &RecordOptions, run: &RunInfo) -> Result<Writer, RecordError> {
        let context = Context::new();
        let file = match &options.path {
            Some(path) => {
                let create = |source| RecordError::Create {
                    path: path.clone(),
                    source,
                };
                if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                    std::fs::create_dir_all(dir).map_err(|source| RecordError::Directory {
                        path: dir.to_path_buf(),
                        source,
                    })?;
                }
                let handle = context
                    .mcap_writer_with_options(write_options())
                    .create_new_buffered_file(path)
                    .map_err(create)?;
                let mut meta = BTreeMap::new();
                meta.insert("rig".to_string(), run.rig.clone());
                meta.insert("mode".to_string(), run.mode.clone());
                meta.insert("period_s".to_string(), format!("{:?}", run.period_s));
                meta.insert("record_every".to_string(), options.every.to_string());
                meta.insert("config".to_string(), run.config.clone());
                handle.write_metadata(channels::RUN_METADATA, meta).map_err(create)?;
                Some((path.clone(), handle))
            }
            None => None,
        };
        let live = match options.live_port {
            Some(port) => Some(open_live(&context, run, port)?),
            None => None,
        };
        let mut declared = BTreeMap::new();
        for topic in channels::ALL {
            let (name, schema) = channels::schema(topic).expect("every channel has a schema");
            let channel = context
                .channel_builder(topic)
                .message_encoding("json")
                .schema(foxglove::Schema::new(name, "jsonschema", schema.into_bytes()))
                .build_raw()
                .map_err(|source| RecordError::Declare { topic, source })?;
            declared.insert(topic, channel);
        }
        Ok(Writer {
            _context: context,
            file,
            live,
            channels: declared,
            every: options.every.max(1),
            start_unix_ns: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_nanos() as u64),
            period_ns: (run.period_s * 1e9).round() as u64,
            buffer: Vec::with_capacity(1024),
            written: Written::default(),
            last_gains: None,
            last_tick: 0,
        })
    }

    /// The live server's port, when there is one.
    pub fn live_port(&self) -> Option<u16> {
        self.live.as_ref().map(|(_, door)| door.port())
    }

    /// Writes one entry's messages.
    pub fn write(&mut self, entry: &Entry) {
        match entry {
            Entry::Tick(r) => {
                let tick = r.shown.tick;
                self.last_tick = tick;
                if tick % self.every != 0 {
                    return;
                }
                let at = self.time_of(tick);
                let m = TickMessages::of(r);
                self.log(channels::STATE, &m.state, at);
                self.log(channels::TENSION, &m.tension, at);
                self.log(channels::LATENCY, &m.latency, at);
                self.log(channels::SAFETY, &m.safety, at);
                self.log(channels::CONTROLLER_INPUT, &m.input, at);
                if let Some((live, _)) = &self.live {
                    live.broadcast_time(at);
                }
            }
            Entry::Bus(b) => {
                if b.tick % self.every != 0 {
                    return;
                }
                let at = self.time_of(b.tick);
                self.log(channels::BUS, &BusMessage::of(b), at);
            }
            Entry::Late(t) => {
                let at = self.time_of(t.tick);
                self.log(channels::LATE_TENSION, &AnswerMessage::of(t), at);
            }
            Entry::Gains(g) => {
                if self.last_gains.replace(g.version) == Some(g.version) {
                    return;
                }
                // On the ticks' time line: when the recorder saw it, the tick it had reached.
                let at = self.time_of(self.last_tick);
                self.log(channels::GAINS, &GainsMessage::of(g), at);
            }
        }
    }

    fn time_of(&self, tick: u64) -> u64 {
        self.start_unix_ns + tick * self.period_ns
    }

    fn log<T: Serialize>(&mut self, topic: &'static str, message: &T, at: u64) {
        let Some(channel) = self.channels.get(topic) else {
            return;
        };
        if !channel.has_sinks() {
            return;
        }
        self.buffer.clear();
        if let Err(e) = serde_json::to_writer(&mut self.buffer, message) {
            self.written.error.get_or_insert_with(|| format!("{topic}: {e}"));
            return;
        }
        channel.log_with_meta(&self.buffer, PartialMetadata::with_log_time(at));
        *self.written.messages.entry(topic).or_default() += 1;
    }

    /// Ends the recording: the closing metadata (`dropped`: entries the queue had no room for,
    /// `ticks`), then the file's summary, flushed to the disk.
    pub fn finish(self, dropped: u64, ticks: u64) -> Result<Written, RecordError> {
        if let Some((live, door)) = self.live {
            live.stop().wait_blocking();
            drop(door);
        }
        if let Some((path, handle)) = self.file {
            let fail = |source| RecordError::Finish {
                path: path.clone(),
                source,
            };
            let flush = |source| RecordError::Flush {
                path: path.clone(),
                source,
            };
            let mut meta = BTreeMap::new();
            meta.insert("dropped".to_string(), dropped.to_string());
            meta.insert("ticks".to_string(), ticks.to_string());
            for (topic, n) in &self.written.messages {
                meta.insert(format!("messages {topic}"), n.to_string());
            }
            handle.write_metadata(channels::END_METADATA, meta).map_err(fail)?;
            let file = handle.close().map_err(fail)?;
            let file = file.into_inner().map_err(|e| flush(e.into_error()))?;
            file.sync_all().map_err(flush)?;
        }
        Ok(self.written)
    }

    /// The file being written, if any.
    pub fn path(&self) -> Option<&Path> {
        self.file.as_ref().map(|(p, _)| p.as_path())
    }
}
