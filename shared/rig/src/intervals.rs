//! Interval logs for long runs. Every interval (10 s in a soak) the plant's loop hands the
//! histograms of the interval just ended to a writer thread, which appends them to one
//! HdrHistogram interval log (`<stage>.hlog`, nanoseconds) per stage, adds a line to
//! `intervals.csv` and prints a progress line. The hand-over swaps preallocated histograms
//! through bounded channels without waiting: the 1 kHz path never allocates, blocks or writes.
//! If the writer has not returned the spare set yet, the loop keeps recording into the current
//! one, and that interval simply lasts longer (its true start and length are logged).

use super::RigError;
use cdpr_latency::{CSV_STAGES, Stage, StageHistograms};
use hdrhistogram::serialization::interval_log::IntervalLogWriterError;
use hdrhistogram::serialization::interval_log::{IntervalLogWriter, IntervalLogWriterBuilder, Tag};
use hdrhistogram::serialization::{V2DeflateSerializeError, V2DeflateSerializer};
use std::cell::Cell;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::thread::JoinHandle;
use std::time::{Duration, SystemTime};

/// Running totals of the loop, as of an interval's end.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Totals {
    pub ticks: u64,
    pub misses: u64,
    pub late: u64,
    pub rejected: u64,
    /// State samples the controller reports it never saw.
    pub states_missed: u64,
}

struct Interval {
    start_ns: u64,
    end_ns: u64,
    totals: Totals,
    histograms: Box<StageHistograms>,
}

/// The loop's side of the interval log.
pub struct IntervalLog {
    current: Box<StageHistograms>,
    to_writer: SyncSender<Interval>,
    from_writer: Receiver<Box<StageHistograms>>,
    writer: Option<JoinHandle<Result<(), IntervalError>>>,
    interval_ns: u64,
    started_ns: u64,
}

/// Why the interval logs could not be written.
#[derive(Debug, thiserror::Error)]
pub enum IntervalError {
    #[error("cannot start the interval logs' thread: {source}")]
    Thread { source: std::io::Error },
    #[error("the interval logs' thread panicked")]
    Panicked,
    #[error("cannot write {}: {source}", path.display())]
    Write { path: PathBuf, source: std::io::Error },
    #[error("cannot write an interval into {}: {source:?}", path.display())]
    Interval {
        path: PathBuf,
        source: IntervalLogWriterError<V2DeflateSerializeError>,
    },
}

impl IntervalLog {
    /// Opens the logs in `dir` (created if missing) and starts the writer thread; `progress`
    /// prints a line to stderr per interval. `now_ns` is the run's start (CLOCK_MONOTONIC).
    pub fn start(dir: &Path, interval_s: f64, progress: bool, now_ns: u64) -> Result<Self, RigError> {
        let io = |path: &Path, source| RigError::Write {
            path: path.to_path_buf(),
            source,
        };
        std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
        let mut files = Vec::new();
        for stage in Stage::ALL {
            let path = dir.join(format!("{}.hlog", stage.name()));
            files.push(BufWriter::new(File::create(&path).map_err(|e| io(&path, e))?));
        }
        let csv_path = dir.join("intervals.csv");
        let csv = BufWriter::new(File::create(&csv_path).map_err(|e| io(&csv_path, e))?);
        let (to_writer, from_loop) = sync_channel::<Interval>(1);
        let (to_loop, from_writer) = sync_channel::<Box<StageHistograms>>(1);
        // The spare set the loop swaps in at the first interval's end.
        let _ = to_loop.send(Box::new(StageHistograms::new()));
        let dir = dir.to_path_buf();
        let writer = std::thread::Builder::new()
            .name("interval-log".into())
            .spawn(move || write_intervals(dir, files, csv, from_loop, to_loop, now_ns, progress))
            .map_err(|source| IntervalError::Thread { source })?;
        Ok(Self {
            current: Box::new(StageHistograms::new()),
            to_writer,
            from_writer,
            writer: Some(writer),
            interval_ns: (interval_s * 1e9).round().max(1.0) as u64,
            started_ns: now_ns,
        })
    }

    /// Records `ns` for `stage` in the current interval. Never allocates.
    #[inline]
    pub fn record(&mut self, stage: Stage, ns: i64) {
        self.current.record(stage, ns);
    }

    /// Called once per tick: at an interval's end, hands the interval to the writer if the
    /// spare set is back (no waiting either way).
    #[inline]
    pub fn tick(&mut self, now_ns: u64, totals: Totals) {
        if now_ns.saturating_sub(self.started_ns) < self.interval_ns {
            return;
        }
        if let Ok(spare) = self.from_writer.try_recv() {
            let full = std::mem::replace(&mut self.current, spare);
            let interval = Interval {
                start_ns: self.started_ns,
                end_ns: now_ns,
                totals,
                histograms: full,
            };
            match self.to_writer.try_send(interval) {
                Ok(()) => self.started_ns = now_ns,
                // Cannot happen while the spare came back (the writer holds at most one),
                // but if it does, keep the interval's data: record on into it.
                Err(TrySendError::Full(i) | TrySendError::Disconnected(i)) => self.current = i.histograms,
            }
        }
    }

    /// Writes the last (partial) interval and waits for the writer to finish.
    pub fn finish(mut self, now_ns: u64, totals: Totals) -> Result<(), RigError> {
        let last = Interval {
            start_ns: self.started_ns,
            end_ns: now_ns.max(self.started_ns + 1),
            totals,
            histograms: std::mem::replace(&mut self.current, Box::new(StageHistograms::new())),
        };
        let _ = self.to_writer.send(last);
        self.close()
    }

    fn close(&mut self) -> Result<(), RigError> {
        // Closing the channel ends the writer's loop.
        let (dead, _) = sync_channel(0);
        drop(std::mem::replace(&mut self.to_writer, dead));
        match self.writer.take().map(JoinHandle::join) {
            Some(Ok(Ok(()))) | None => Ok(()),
            Some(Ok(Err(e))) => Err(e.into()),
            Some(Err(_)) => Err(IntervalError::Panicked.into()),
        }
    }
}

impl Drop for IntervalLog {
    fn drop(&mut self) {
        let _ = self.close();
    }
}

/// A log file that discards what is written while `discard` is set: the warm-up's interval
/// goes through the log writer like any other, but not into the file.
struct Gate<'a, W> {
    inner: W,
    discard: &'a Cell<bool>,
}

impl<W: Write> Write for Gate<'_, W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.discard.get() {
            Ok(buf.len())
        } else {
            self.inner.write(buf)
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// The histograms no real interval's encoding exceeds: every bucket counted (a real interval
/// leaves most empty, and the format writes a run of empty buckets as one number), each count
/// as long as an interval's ever is (2^39..2^40: 17 years of ticks at 1 kHz) and random, so
/// that deflate finds nothing to shorten.
fn worst_case() -> StageHistograms {
    use rand::{Rng, SeedableRng};
    let mut full = StageHistograms::new();
    let buckets: Vec<u64> = full
        .histogram(Stage::SensorToActuator)
        .iter_all()
        .map(|v| v.value_iterated_to())
        .collect();
    let mut random = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    for stage in Stage::ALL {
        for &v in &buckets {
            full.record_n(stage, v, random.random_range(1u64 << 39..1 << 40));
        }
    }
    full
}

type Log<'a, 'g, W> = IntervalLogWriter<'a, 'a, Gate<'g, W>, V2DeflateSerializer>;

/// One interval log per stage over `files`, warmed: every buffer that keeps the largest size it
/// was asked for (the serializer's two, the log writer's bytes and its base64 text) has written
/// [`worst_case`] once, into nothing, so the heap stays the same for the whole run instead of
/// stepping up whenever an interval's tail is longer than any before (the writer's buffers
/// held 19 KiB more after an hour's soak, in five steps, when only the serializers were warmed).
fn begin_logs<'a, 'g, W: Write>(
    gates: &'a mut [Gate<'g, W>],
    serializers: &'a mut [V2DeflateSerializer],
    discard: &Cell<bool>,
    now: SystemTime,
) -> Result<Vec<Log<'a, 'g, W>>, (Stage, std::io::Error)> {
    let mut logs = Vec::new();
    for ((gate, serializer), stage) in gates.iter_mut().zip(serializers.iter_mut()).zip(Stage::ALL) {
        let log = IntervalLogWriterBuilder::new()
            .add_comment(&format!("cdpr-rig plant-proc: {}, nanoseconds", stage.name()))
            .with_start_time(now)
            .with_base_time(now)
            .with_max_value_divisor(1e3)
            .begin_log_with(gate, serializer)
            .map_err(|e| (stage, e))?;
        logs.push(log);
    }
    let worst = worst_case();
    discard.set(true);
    for (log, stage) in logs.iter_mut().zip(Stage::ALL) {
        // Into nothing: an error here is the serializer's, and the first real interval says it.
        let _ = log.write_histogram(
            worst.histogram(stage),
            Duration::ZERO,
            Duration::ZERO,
            Tag::new(stage.name()),
        );
    }
    discard.set(false);
    Ok(logs)
}

fn write_intervals(
    dir: PathBuf,
    mut files: Vec<BufWriter<File>>,
    mut csv: BufWriter<File>,
    from_loop: Receiver<Interval>,
    to_loop: SyncSender<Box<StageHistograms>>,
    run_start_ns: u64,
    progress: bool,
) -> Result<(), IntervalError> {
    let csv_path = dir.join("intervals.csv");
    let hlog = |stage: Stage| dir.join(format!("{}.hlog", stage.name()));
    let write = |path: &Path| {
        let path = path.to_path_buf();
        move |source| IntervalError::Write { path, source }
    };
    let now = SystemTime::now();
    let discard = Cell::new(false);
    let mut gates: Vec<Gate<&mut BufWriter<File>>> = files
        .iter_mut()
        .map(|inner| Gate {
            inner,
            discard: &discard,
        })
        .collect();
    let mut serializers: Vec<V2DeflateSerializer> = Stage::ALL.iter().map(|_| V2DeflateSerializer::new()).collect();
    let mut logs =
        begin_logs(&mut gates, &mut serializers, &discard, now).map_err(|(stage, e)| write(&hlog(stage))(e))?;
    let mut header = "start_s,end_s,ticks,misses,late,rejected,states_missed".to_string();
    for stage in CSV_STAGES {
        let n = stage.name();
        header += &format!(",{n}_p50_us,{n}_p99_us,{n}_max_us");
    }
    writeln!(csv, "{header}").map_err(write(&csv_path))?;
    let mut previous = Totals::default();
    while let Ok(mut interval) = from_loop.recv() {
        let start = Duration::from_nanos(interval.start_ns - run_start_ns);
        let length = Duration::from_nanos(interval.end_ns - interval.start_ns);
        for (log, stage) in logs.iter_mut().zip(Stage::ALL) {
            log.write_histogram(
                interval.histograms.histogram(stage),
                start,
                length,
                Tag::new(stage.name()),
            )
            .map_err(|source| IntervalError::Interval {
                path: hlog(stage),
                source,
            })?;
        }
        let t = interval.totals;
        let mut line = format!(
            "{:.3},{:.3},{},{},{},{},{}",
            start.as_secs_f64(),
            (start + length).as_secs_f64(),
            t.ticks,
            t.misses,
            t.late,
            t.rejected,
            t.states_missed
        );
        for stage in CSV_STAGES {
            let p = interval.histograms.percentiles(stage);
            line += &format!(",{:.1},{:.1},{:.1}", p.p50, p.p99, p.max);
        }
        writeln!(csv, "{line}").map_err(write(&csv_path))?;
        csv.flush().map_err(write(&csv_path))?;
        if progress {
            let s2a = interval.histograms.percentiles(Stage::SensorToActuator);
            eprintln!(
                "plant-proc: {:>7.0} s: {} ticks, misses {} (+{}), sensor-to-actuator p99 {:.0} us, max {:.0} us (last {:.0} s)",
                (start + length).as_secs_f64(),
                t.ticks,
                t.misses,
                t.misses - previous.misses,
                s2a.p99,
                s2a.max,
                length.as_secs_f64()
            );
        }
        previous = t;
        interval.histograms.reset();
        // The loop may have gone; then there is no one to hand the spare to.
        let _ = to_loop.try_send(interval.histograms);
    }
    drop(logs);
    drop(gates);
    for (f, stage) in files.iter_mut().zip(Stage::ALL) {
        f.flush().map_err(write(&hlog(stage)))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use hdrhistogram::serialization::Deserializer;
    use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};

    #[test]
    fn intervals_are_written_as_hlog_and_csv_and_hold_every_value() {
        let dir = tempfile::tempdir().expect("temp dir");
        let mut log = IntervalLog::start(dir.path(), 1e-3, false, 0).expect("start");
        let mut now = 0;
        for tick in 0..50u64 {
            now += 100_000; // 0.1 ms per tick: an interval every ten
            log.record(Stage::RoundTrip, 1_000 * (tick as i64 + 1));
            log.tick(
                now,
                Totals {
                    ticks: tick + 1,
                    ..Totals::default()
                },
            );
            // Give the writer time to hand the spare back, as 10 s would.
            std::thread::sleep(Duration::from_millis(2));
        }
        log.finish(now + 1, Totals::default()).expect("finish");

        let text = std::fs::read(dir.path().join("round_trip.hlog")).expect("hlog");
        let mut total = 0;
        let mut intervals = 0;
        let mut de = Deserializer::new();
        for entry in IntervalLogIterator::new(&text) {
            if let Ok(LogEntry::Interval(i)) = entry {
                let bytes = base64::Engine::decode(&base64::engine::general_purpose::STANDARD, i.encoded_histogram())
                    .expect("base64");
                let h: hdrhistogram::Histogram<u64> = de.deserialize(&mut &bytes[..]).expect("histogram");
                total += h.len();
                intervals += 1;
            }
        }
        assert_eq!(total, 50, "every recorded value is in some interval");
        assert!(intervals >= 3, "{intervals} intervals");
        let csv = std::fs::read_to_string(dir.path().join("intervals.csv")).expect("csv");
        assert_eq!(csv.lines().count(), intervals + 1, "{csv}");
        assert!(csv.starts_with("start_s,end_s,ticks,misses"));
    }

    /// A sink that only counts the bytes it is given.
    struct Count(usize);

    impl Write for Count {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            self.0 += buf.len();
            Ok(buf.len())
        }

        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    /// Intervals each with a longer tail than the last, and one with every bucket counted:
    /// written after a quiet first interval, none of them leaves the log writers holding more
    /// heap (on this thread) than they held after it, and the warm-up itself reaches no file.
    #[test]
    fn warmed_logs_hold_the_same_heap_whatever_the_intervals_hold() {
        use rand::{Rng, SeedableRng};
        let mut random = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let quiet = {
            let mut h = StageHistograms::new();
            for stage in Stage::ALL {
                h.record_n(stage, 150_000, 10_000);
            }
            h
        };
        let mut tails: Vec<StageHistograms> = (1..=6)
            .map(|k| {
                let mut h = StageHistograms::new();
                for stage in Stage::ALL {
                    for _ in 0..10_000 {
                        // Up to 10^(3 + k) ns: the longest tail ends at 1000 s (kept at 60 s).
                        let exponent = random.random_range(3.0..3.0 + k as f64);
                        h.record(stage, 10f64.powf(exponent) as i64);
                    }
                }
                h
            })
            .collect();
        tails.push(worst_case());

        let discard = Cell::new(false);
        let mut gates: Vec<Gate<Count>> = Stage::ALL
            .iter()
            .map(|_| Gate {
                inner: Count(0),
                discard: &discard,
            })
            .collect();
        let mut serializers: Vec<V2DeflateSerializer> = Stage::ALL.iter().map(|_| V2DeflateSerializer::new()).collect();
        let mut logs = begin_logs(&mut gates, &mut serializers, &discard, SystemTime::now()).expect("logs");
        let write = |logs: &mut Vec<Log<Count>>, h: &StageHistograms| {
            for (log, stage) in logs.iter_mut().zip(Stage::ALL) {
                log.write_histogram(
                    h.histogram(stage),
                    Duration::from_secs(1),
                    Duration::from_secs(10),
                    Tag::new(stage.name()),
                )
                .expect("written");
            }
        };
        write(&mut logs, &quiet);
        let kept = crate::heap::thread_net_bytes();
        for h in &tails {
            write(&mut logs, h);
            assert_eq!(crate::heap::thread_net_bytes(), kept, "the log writers' buffers grew");
        }
        drop(logs);
        // Header, the quiet interval and the seven others: far less than eight worst cases
        // (what the warm-up would add).
        let written: usize = gates.iter().map(|g| g.inner.0).sum();
        let mut alone: Vec<Gate<Count>> = Stage::ALL
            .iter()
            .map(|_| Gate {
                inner: Count(0),
                discard: &discard,
            })
            .collect();
        let mut fresh: Vec<V2DeflateSerializer> = Stage::ALL.iter().map(|_| V2DeflateSerializer::new()).collect();
        let now = SystemTime::now();
        let logs = begin_logs(&mut alone, &mut fresh, &discard, now).expect("logs");
        drop(logs);
        let header: usize = alone.iter().map(|g| g.inner.0).sum();
        // What the same logs begin with, unwarmed.
        let plain: usize = Stage::ALL
            .iter()
            .map(|stage| {
                let (mut sink, mut serializer) = (Count(0), V2DeflateSerializer::new());
                let log = IntervalLogWriterBuilder::new()
                    .add_comment(&format!("cdpr-rig plant-proc: {}, nanoseconds", stage.name()))
                    .with_start_time(now)
                    .with_base_time(now)
                    .with_max_value_divisor(1e3)
                    .begin_log_with(&mut sink, &mut serializer)
                    .expect("log");
                drop(log);
                sink.0
            })
            .sum();
        assert_eq!(header, plain, "the warm-up reached the files");
        assert!(written > header, "{written}");
    }
}
