//! plant-proc's command line (beside [`crate::cli::RigArgs`]) and what it makes of it.

use super::PlantOptions;
use crate::Mode;
use crate::cli::{Failure, Loaded};
use cdpr_model::scenario::Scenario;
use cdpr_record::writer::{RecordOptions, RunInfo};

/// plant-proc's own command-line arguments (beside [`crate::cli::RigArgs`]).
#[derive(Debug, Clone, clap::Args)]
pub struct PlantArgs {
    #[arg(long, value_enum, default_value = "realtime")]
    pub mode: Mode,
    /// Run length in seconds (default: simulation.duration-s).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Run directory for report.json and the .hgrm files.
    #[arg(long, default_value = "runs/latest")]
    pub out: std::path::PathBuf,
    /// Do not wait for disturbance-proc before the first tick.
    #[arg(long)]
    pub no_disturbance_proc: bool,
    /// Also write trace.csv (tick, position, force, tensions, gains version).
    #[arg(long)]
    pub trace: bool,
    /// Also write interval logs every this many seconds into the run directory (one .hlog per
    /// stage, intervals.csv) and print a progress line per interval (for long runs).
    #[arg(long, value_name = "SECONDS")]
    pub intervals: Option<f64>,
    /// Print the report as JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Record the run into this MCAP file (which must not exist): every tick's true and
    /// estimated state, reference, error, tensions, latencies, faults (docs/recording.md).
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<std::path::PathBuf>,
    /// Keep every N-th tick on the recording's per-tick channels (for long soaks).
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub record_every: u64,
    /// Serve the recording's channels live over the Foxglove WebSocket on 127.0.0.1:PORT
    /// (0: any free port, said at the start).
    #[arg(long, value_name = "PORT")]
    pub live: Option<u16>,
}

impl PlantArgs {
    /// What plant-proc runs with these arguments: the loop's options, and the scenario the
    /// simulation in its slot runs.
    pub fn options(&self, loaded: Loaded) -> Result<(PlantOptions, Scenario), Failure> {
        let Loaded { scenario, rig, config } = loaded;
        if self.record_every == 0 {
            return Err(Failure::usage("--record-every = 0: must be at least 1"));
        }
        let record = if self.record.is_some() || self.live.is_some() {
            let config = config.to_toml().map_err(|e| Failure::runtime(e.to_string()))?;
            Some((
                RecordOptions {
                    path: self.record.clone(),
                    live_port: self.live,
                    every: self.record_every,
                },
                RunInfo {
                    rig: rig.name.clone(),
                    mode: self.mode.name().to_string(),
                    period_s: scenario.dt_s,
                    config,
                },
            ))
        } else {
            None
        };
        let options = PlantOptions {
            record,
            ticks: crate::cli::ticks(self.duration, &scenario)?,
            intervals: self
                .intervals
                .map(|s| IntervalOptions::every(s, &self.out))
                .transpose()?,
            period_s: scenario.dt_s,
            rig,
            mode: self.mode,
            wait_for_disturbance: !self.no_disturbance_proc,
            trace: self.trace,
        };
        Ok((options, scenario))
    }
}

/// Interval logging of a long run (see `rig::intervals`).
#[derive(Debug, Clone)]
pub struct IntervalOptions {
    pub dir: std::path::PathBuf,
    pub seconds: f64,
    /// Print a progress line per interval.
    pub progress: bool,
}

impl IntervalOptions {
    /// Interval logs every `seconds` (at least 0.01 s) into `dir`, with progress lines.
    pub fn every(seconds: f64, dir: &std::path::Path) -> Result<Self, Failure> {
        if !(seconds.is_finite() && seconds >= 0.01) {
            return Err(Failure::usage(format!(
                "--intervals = {seconds}: must be at least 0.01 s"
            )));
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            seconds,
            progress: true,
        })
    }
}
