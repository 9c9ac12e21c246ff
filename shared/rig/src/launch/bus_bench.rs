//! The bus benchmark (`rig-proc bus-bench`, `scripts/bus-bench.sh`): what the EtherCAT bridge
//! costs, in figures from one run on one machine (a benchmark, not a test).
//!
//! 1. **A bare raw-socket ping-pong** on a veth pair like the bridge's: a one-datagram frame
//!    sent at 1 kHz from this process, echoed by drives-sim-proc `--echo` in its namespace;
//!    the round trip of each.
//! 2. **The bridge's bus exchange** on such a pair (`--plant ethercat-sim`, real time): queued
//!    to returned through ethercrab, the bus thread, four emulated ESCs and their drives.
//! 3. **Sensor to actuator**, the bridge's beside plant-proc's, on the same settings.

use super::ethercat::{Segment, SegmentOptions};
use super::job::{self, JobArgs, PlantKind};
use crate::Mode;
use cdpr_ethercat::frame::{Command, FrameBuilder, station};
use cdpr_ethercat::socket::RawSocket;
use cdpr_latency::Percentiles;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// `rig-proc bus-bench`'s command line.
#[derive(Debug, Clone, clap::Args)]
pub struct BusBenchArgs {
    /// Frames of the ping-pong, and seconds of each rig run.
    #[arg(long, default_value_t = 10_000)]
    pub frames: u64,
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
    /// The configuration of both rig runs (real-time settings: CPUs, SCHED_FIFO).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Where the runs and bench.json go (default: runs/<date>-bus-bench).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Why the benchmark could not run.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error("{0}")]
    Segment(#[from] super::ethercat::SegmentError),
    #[error("{0}")]
    Job(#[from] job::JobError),
    #[error("the ping-pong: {0}")]
    Ping(String),
    #[error("cannot write {path}: {source}")]
    Write { path: PathBuf, source: std::io::Error },
    #[error("{run} run: {failed}")]
    Failed { run: &'static str, failed: String },
    #[error("stopped (Ctrl-C)")]
    Interrupted,
}

/// What the benchmark measured.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BusBench {
    pub ping_pong_us: Percentiles,
    pub ping_pong_lost: u64,
    pub bus_exchange_us: Percentiles,
    pub bridge_sensor_to_actuator_us: Percentiles,
    pub plant_sensor_to_actuator_us: Percentiles,
    pub dir: PathBuf,
}

impl BusBench {
    pub fn table(&self) -> String {
        let row = |name: &str, p: &Percentiles| {
            format!(
                "{name:<38} {:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>8}\n",
                p.p50, p.p90, p.p99, p.p999, p.max, p.count
            )
        };
        let mut s = format!(
            "{:<38} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8}\n",
            "(us)", "p50", "p90", "p99", "p99.9", "max", "count"
        );
        s += &row("raw-socket ping-pong over veth", &self.ping_pong_us);
        s += &row("bridge: bus exchange (ethercrab, 4 ESCs)", &self.bus_exchange_us);
        s += &row("bridge: sensor to actuator", &self.bridge_sensor_to_actuator_us);
        s += &row("plant-proc: sensor to actuator", &self.plant_sensor_to_actuator_us);
        s += &format!(
            "ping-pong frames lost: {}; runs and bench.json in {}\n",
            self.ping_pong_lost,
            self.dir.display()
        );
        s
    }
}

/// Runs the benchmark with the binaries of `bin_dir`.
pub fn run(args: &BusBenchArgs, bin_dir: &Path, interrupt: &AtomicBool) -> Result<BusBench, BenchError> {
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("runs/{}-bus-bench", job::local_stamp())));
    let write_err = |path: &Path, source| BenchError::Write {
        path: path.to_path_buf(),
        source,
    };
    std::fs::create_dir_all(&dir).map_err(|e| write_err(&dir, e))?;
    let rig = format!("bus-bench-{}", std::process::id());
    let echo = SegmentOptions {
        echo: true,
        ..SegmentOptions::default()
    };
    let segment = Segment::create(&rig, bin_dir, &["--rig".into(), rig.clone()], &echo, &dir)?;
    let ping = ping_pong(&segment.interface, args.frames, interrupt);
    let _ = segment.finish(Duration::from_secs(5));
    let (ping_pong_us, ping_pong_lost) = ping?;
    let rig_run = |plant: PlantKind, name: &'static str| -> Result<crate::report::RunReport, BenchError> {
        if interrupt.load(Ordering::Relaxed) {
            return Err(BenchError::Interrupted);
        }
        let out = dir.join(name);
        let a = JobArgs {
            duration: Some(args.seconds),
            mode: Mode::Realtime,
            out: Some(out.clone()),
            config: args.config.clone(),
            gains: None,
            rig: Some(format!("{rig}-{name}")),
            no_record: true,
            record_every: 1,
            live: None,
            limit_s: None,
            plant,
            drives: None,
            bus_capture: None,
            inject: Vec::new(),
        };
        let end = job::run(&a, bin_dir, interrupt)?;
        if !end.failed.is_empty() {
            return Err(BenchError::Failed {
                run: name,
                failed: end.failed.join(", "),
            });
        }
        crate::report::RunReport::read(&out).map_err(|e| BenchError::Failed {
            run: name,
            failed: e.to_string(),
        })
    };
    let bridge = rig_run(PlantKind::EthercatSim, "bridge")?;
    let plant = rig_run(PlantKind::Sim, "plant")?;
    let stage = |r: &crate::report::RunReport, s: &str| r.latency_us.get(s).copied().unwrap_or_default();
    let bench = BusBench {
        ping_pong_us,
        ping_pong_lost,
        bus_exchange_us: stage(&bridge, crate::report::BUS_EXCHANGE),
        bridge_sensor_to_actuator_us: stage(&bridge, "sensor_to_actuator"),
        plant_sensor_to_actuator_us: stage(&plant, "sensor_to_actuator"),
        dir: dir.clone(),
    };
    let path = dir.join("bench.json");
    let json = serde_json::to_string_pretty(&bench).unwrap_or_default();
    std::fs::write(&path, json + "\n").map_err(|e| write_err(&path, e))?;
    Ok(bench)
}

/// `frames` one-datagram frames at 1 kHz on `interface`, each waited for (10 ms at most):
/// the round trips' percentiles and the frames that never came back.
fn ping_pong(interface: &str, frames: u64, interrupt: &AtomicBool) -> Result<(Percentiles, u64), BenchError> {
    let socket = RawSocket::open(interface).map_err(|e| BenchError::Ping(e.to_string()))?;
    let mut h = cdpr_latency::histogram();
    let mut lost = 0;
    let mut buf = [0u8; 1600];
    // The echo may take a moment to start.
    std::thread::sleep(Duration::from_millis(200));
    let period = Duration::from_millis(1);
    let mut next = Instant::now();
    for i in 0..frames {
        if interrupt.load(Ordering::Relaxed) {
            return Err(BenchError::Interrupted);
        }
        let frame = FrameBuilder::new([0x10; 6])
            .push(Command::Brd, i as u8, station(0, 0x0130), &[0, 0])
            .build();
        let sent = Instant::now();
        socket.send(&frame).map_err(|e| BenchError::Ping(e.to_string()))?;
        let mut back = false;
        while sent.elapsed() < Duration::from_millis(10) {
            match socket.recv(&mut buf, Duration::from_millis(10)) {
                Ok(Some(n)) if n == frame.len() && buf[6] == 0x12 && buf[17] == i as u8 => {
                    back = true;
                    break;
                }
                Ok(_) => {}
                Err(e) => return Err(BenchError::Ping(e.to_string())),
            }
        }
        if back {
            h.saturating_record((sent.elapsed().as_nanos() as u64).max(1));
        } else {
            lost += 1;
        }
        next += period;
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
    Ok((cdpr_latency::percentiles(&h), lost))
}
