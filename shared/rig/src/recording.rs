//! plant-proc's recorder: the loop pushes a copy of each tick ([`Entry`]) into a preallocated
//! wait-free queue ([`Tap::push`]: no allocation, no lock, no system call; in real time, when
//! the queue is full the entry is counted as dropped, the loop never waits), and a thread of
//! its own turns the entries into the recording's messages (`cdpr_record::writer`): the MCAP
//! file and the live Foxglove view. In real time the thread runs as SCHED_IDLE on any CPU (it
//! neither inherits the loop's pinning and priority nor competes with the loops: they preempt
//! it at once). A lockstep run has no deadline: there the thread keeps the plant process's own
//! scheduling (its CPU and priority, if `[rig]` set them) and the loop waits for room in a full
//! queue, so nothing is lost however busy the machine is (a writer that died is the
//! exception: its entries are then counted as dropped).
//! The thread wakes every 20 ms to write what queued up, and also records the gains pushes
//! seen on the rig's gains topic. Those are watched by a thread of ordinary scheduling
//! ([`GainsWatch`]): a push's sample goes with its publisher, and `tuner-proc push` stays only
//! 250 ms after the controller applied it, which a SCHED_IDLE writer on a busy machine can
//! sleep through.

use crate::RigError;
use cdpr_ipc::samples::GainsSample;
use cdpr_ipc::services::{self, Topic};
use cdpr_record::frame::Entry;
use cdpr_record::writer::{RecordOptions, RunInfo, Writer, Written};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::Duration;

/// How often the writer looks at the queue when it found it empty.
const WAKE_EVERY: Duration = Duration::from_millis(20);

/// Entries the queue holds: about 8 s of ticks at 1 kHz, far more than the writer lags.
pub const QUEUE_ENTRIES: usize = 8192;

/// The loop's end of the queue.
pub struct Tap {
    producer: rtrb::Producer<Entry>,
    dropped: Arc<AtomicU64>,
    /// Wait for room instead of dropping (a lockstep run).
    lossless: bool,
    /// Only every this many ticks is recorded: the others are not queued at all, so that a
    /// writer kept from the CPU (it runs SCHED_IDLE) has the queue's 8,192 entries for
    /// 8,192 recorded ticks, not 8 s.
    every: u64,
}

impl Tap {
    /// Hands `entry` to the recorder. When the queue is full: in real time the entry is
    /// counted as dropped; in lockstep the loop sleeps until the writer made room.
    #[inline]
    pub fn push(&mut self, entry: Entry) {
        let tick = match &entry {
            Entry::Tick(r) => Some(r.shown.tick),
            Entry::Bus(b) => Some(b.tick),
            Entry::Late(_) | Entry::Gains(_) => None,
        };
        if tick.is_some_and(|t| t % self.every != 0) {
            return;
        }
        let mut entry = entry;
        loop {
            match self.producer.push(entry) {
                Ok(()) => return,
                // A writer that is gone never makes room: count the entry as dropped instead.
                Err(rtrb::PushError::Full(back)) if self.lossless && !self.producer.is_abandoned() => {
                    entry = back;
                    std::thread::sleep(std::time::Duration::from_millis(1));
                }
                Err(_) => {
                    self.dropped.fetch_add(1, Ordering::Relaxed);
                    return;
                }
            }
        }
    }
}

/// The recorder's thread.
pub struct Recorder {
    thread: JoinHandle<Result<(Written, u64), RigError>>,
    dropped: Arc<AtomicU64>,
    /// The live server's port, if it serves.
    pub live_port: Option<u16>,
    pub path: Option<PathBuf>,
}

/// What a recording kept.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordSummary {
    pub path: Option<PathBuf>,
    pub written: Written,
    /// Entries the queue had no room for.
    pub dropped: u64,
    pub ticks: u64,
}

/// Starts the recorder: the file is created (and the live server bound) before this returns,
/// so a bad path or a taken port is said before the run starts.
pub fn start(options: &RecordOptions, run: RunInfo) -> Result<(Tap, Recorder), RigError> {
    let (producer, mut consumer) = rtrb::RingBuffer::new(QUEUE_ENTRIES);
    let dropped = Arc::new(AtomicU64::new(0));
    let (ready_tx, ready_rx) = std::sync::mpsc::sync_channel(1);
    let opts = options.clone();
    // Started from the plant's thread, before the writer makes itself SCHED_IDLE: an unprivileged
    // thread cannot leave SCHED_IDLE again.
    let mut watch = GainsWatch::start(run.rig.clone());
    let gone = dropped.clone();
    let lossless = run.mode == crate::Mode::Lockstep.name();
    let thread = std::thread::Builder::new()
        .name("recorder".into())
        .spawn(move || {
            if !lossless {
                crate::realtime::background_thread();
            }
            let mut writer = match Writer::open(&opts, &run) {
                Ok(w) => {
                    let _ = ready_tx.send(Ok(w.live_port()));
                    w
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                    return Ok((Written::default(), 0));
                }
            };
            let mut ticks = 0;
            loop {
                let mut any = false;
                while let Ok(entry) = consumer.pop() {
                    any = true;
                    if matches!(entry, Entry::Tick(_)) {
                        ticks += 1;
                    }
                    writer.write(&entry);
                }
                for g in watch.pushes.try_iter() {
                    writer.write(&Entry::Gains(g));
                }
                if consumer.is_abandoned() && consumer.is_empty() {
                    break;
                }
                if !any {
                    std::thread::sleep(WAKE_EVERY);
                }
            }
            watch.stop();
            for g in watch.pushes.try_iter() {
                writer.write(&Entry::Gains(g));
            }
            let written = writer
                .finish(gone.load(Ordering::Relaxed), ticks)
                .map_err(RigError::Record)?;
            Ok((written, ticks))
        })
        .map_err(|source| RigError::Record(cdpr_record::RecordError::Thread { source }))?;
    let live_port = match ready_rx.recv() {
        Ok(Ok(port)) => port,
        Ok(Err(e)) => {
            let _ = thread.join();
            return Err(RigError::Record(e));
        }
        Err(_) => {
            return Err(RigError::Record(cdpr_record::RecordError::ThreadEnded(
                "ended before it started",
            )));
        }
    };
    Ok((
        Tap {
            producer,
            dropped: dropped.clone(),
            lossless,
            every: options.every.max(1),
        },
        Recorder {
            thread,
            dropped,
            live_port,
            path: options.path.clone(),
        },
    ))
}

/// The gains pushes seen on the rig's gains topic (history 1: also a push made before the
/// run), watched from a thread of ordinary scheduling that wakes every [`WAKE_EVERY`]. Where the
/// topic cannot be opened the pushes are not recorded, and the run says so on stderr. Dropped
/// (the writer ending early, or panicking), it stops the watcher, whose node goes with it.
struct GainsWatch {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    /// What the watcher took, in order.
    pushes: mpsc::Receiver<GainsSample>,
}

impl GainsWatch {
    fn start(rig: String) -> GainsWatch {
        let stop = Arc::new(AtomicBool::new(false));
        let (tx, pushes) = mpsc::channel();
        let told = stop.clone();
        let thread = std::thread::Builder::new()
            .name("recorder-gains".into())
            .spawn(move || {
                if let Err(e) = crate::realtime::ordinary_thread() {
                    eprintln!("plant-proc: the recording's gains watcher keeps its thread's scheduling: {e}");
                }
                let subscribed = services::node("recorder")
                    .and_then(|node| services::subscriber::<GainsSample>(&node, &rig, Topic::Gains).map(|s| (node, s)));
                let (_node, gains) = match subscribed {
                    Ok(ports) => ports,
                    Err(e) => {
                        eprintln!("plant-proc: the recording will not hold gains pushes: {e}");
                        return;
                    }
                };
                let pass = || loop {
                    match gains.receive() {
                        Ok(Some(g)) if tx.send(*g.payload()).is_ok() => {}
                        Ok(_) => return,
                        Err(e) => {
                            eprintln!("plant-proc: the recording's gains watcher cannot receive: {e:?}");
                            return;
                        }
                    }
                };
                while !told.load(Ordering::Relaxed) {
                    pass();
                    std::thread::sleep(WAKE_EVERY);
                }
                // What came during the last sleep.
                pass();
            })
            .map_err(|e| eprintln!("plant-proc: the recording will not hold gains pushes: cannot start a thread: {e}"))
            .ok();
        GainsWatch { stop, thread, pushes }
    }

    /// Stops the watcher and waits for it; what it took last is still in `pushes`.
    fn stop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

impl Drop for GainsWatch {
    fn drop(&mut self) {
        self.stop();
    }
}

impl RecordSummary {
    /// The recording's part of `report.json`.
    pub fn report(&self) -> crate::report::RecordingReport {
        crate::report::RecordingReport {
            path: self.path.as_ref().map(|p| p.display().to_string()),
            ticks: self.ticks,
            messages: self.written.messages.iter().map(|(k, v)| (k.to_string(), *v)).collect(),
            dropped: self.dropped,
            error: self.written.error.clone(),
        }
    }
}

impl Recorder {
    /// Lets the thread finish what it has (its queue's producer is gone with the loop) and
    /// waits for it: a run that failed keeps what was recorded.
    pub fn abandon(self) {
        let _ = self.thread.join();
    }

    /// Ends the recording once `tap` is given back: the thread writes what is queued, then the
    /// file's summary.
    pub fn finish(self, tap: Tap) -> Result<RecordSummary, RigError> {
        drop(tap);
        let (written, ticks) = self
            .thread
            .join()
            .map_err(|_| RigError::Record(cdpr_record::RecordError::ThreadEnded("panicked")))??;
        Ok(RecordSummary {
            path: self.path,
            written,
            dropped: self.dropped.load(Ordering::Relaxed),
            ticks,
        })
    }
}
