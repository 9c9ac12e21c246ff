//! What every rig binary does around its work, written once: the shared command-line
//! arguments, loading and validating the configuration for a rig, the real-time settings, the
//! Ctrl-C flag, and the exit with a message that names the process (2 for bad input, 1 for
//! anything else).

use crate::{RigError, realtime};
use cdpr_config::{ConfigError, RigSection};
use cdpr_model::scenario::Scenario;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// A failure and the exit code it warrants: 2 for bad input, 1 for anything else.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Failure {
    pub code: u8,
    pub message: String,
}

impl Failure {
    /// Bad input (a command line, a file): exit code 2.
    pub fn usage(message: impl Into<String>) -> Self {
        Failure {
            code: 2,
            message: message.into(),
        }
    }

    /// Anything else that stops the process: exit code 1.
    pub fn runtime(message: impl Into<String>) -> Self {
        Failure {
            code: 1,
            message: message.into(),
        }
    }
}

impl From<ConfigError> for Failure {
    fn from(e: ConfigError) -> Self {
        Failure::usage(e.to_string())
    }
}

impl From<RigError> for Failure {
    fn from(e: RigError) -> Self {
        match e {
            RigError::SlotRefused(_) => Failure::usage(e.to_string()),
            _ => Failure::runtime(e.to_string()),
        }
    }
}

impl From<cdpr_ipc::IpcError> for Failure {
    fn from(e: cdpr_ipc::IpcError) -> Self {
        Failure::runtime(e.to_string())
    }
}

/// The configuration and gains files every command that runs the model takes.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ScenarioArgs {
    /// Configuration file (TOML); without it, the built-in defaults: the paper's setup on the
    /// realistic plant (`tuner-proc print-config --paper` writes the paper's own).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Gains file (TOML, the keys of a `[gains]` table) put over the configuration's gains.
    #[arg(long)]
    pub gains: Option<PathBuf>,
}

impl ScenarioArgs {
    /// The scenario of the files (the defaults without them).
    pub fn scenario(&self) -> Result<Scenario, Failure> {
        Ok(cdpr_config::load_scenario(
            self.config.as_deref(),
            self.gains.as_deref(),
        )?)
    }
}

/// The arguments every rig process takes.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct RigArgs {
    #[command(flatten)]
    pub files: ScenarioArgs,
    /// Rig instance name (overrides rig.name): its services are `cdpr/<name>/...`
    #[arg(long)]
    pub rig: Option<String>,
    /// Write the process's heap (a counting allocator's live bytes) and resident memory to
    /// FILE every 10 s, as CSV (what the soak checks for growth).
    #[arg(long, value_name = "FILE")]
    pub heap_log: Option<std::path::PathBuf>,
}

/// What a rig process runs: the configuration as loaded, its scenario and its `[rig]` section.
#[derive(Debug, Clone)]
pub struct Loaded {
    pub scenario: Scenario,
    pub rig: RigSection,
    /// The configuration file with the gains file over it (and the rig name overridden).
    pub config: cdpr_config::ConfigFile,
}

impl RigArgs {
    /// The scenario and the validated `[rig]` section, the rig name overridden.
    pub fn load(&self) -> Result<(Scenario, RigSection), Failure> {
        let l = self.load_all()?;
        Ok((l.scenario, l.rig))
    }

    /// [`RigArgs::load`], with the configuration it came from.
    pub fn load_all(&self) -> Result<Loaded, Failure> {
        let mut config = cdpr_config::load_file(self.files.config.as_deref(), self.files.gains.as_deref())?;
        if let Some(name) = &self.rig {
            config.rig.name.clone_from(name);
        }
        let scenario = config.validate()?;
        let rig = config.rig.clone();
        rig.validate()?;
        Ok(Loaded { scenario, rig, config })
    }
}

/// Ticks in a run of `duration_s` (the scenario's own length without one).
pub fn ticks(duration_s: Option<f64>, scenario: &Scenario) -> Result<u64, Failure> {
    match duration_s {
        Some(d) if d.is_finite() && d > 0.0 => Ok((d / scenario.dt_s).round() as u64),
        Some(d) => Err(Failure::usage(format!("--duration = {d}: must be positive"))),
        None => Ok(scenario.steps),
    }
}

/// Applies the rig's real-time settings to `process` on `cpu` (-1: not pinned); what cannot be
/// had is said and the process goes on without it.
pub fn realtime(process: &str, cpu: i32, rig: &RigSection) {
    for w in realtime::apply(cpu, rig.fifo_priority, rig.lock_memory) {
        eprintln!("{process}: warning: {w}; going on without it");
    }
}

/// A flag that Ctrl-C (SIGINT or SIGTERM) sets: the loops check it and stop cleanly.
pub fn ctrl_c() -> Result<Arc<AtomicBool>, Failure> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed))
        .map_err(|e| Failure::runtime(format!("cannot install the Ctrl-C handler: {e}")))?;
    Ok(stop)
}

/// A rig process's command line: the arguments every rig process takes, and its own.
#[derive(Debug, clap::Parser)]
#[command(version)]
pub struct RigCommand<T: clap::Args> {
    #[command(flatten)]
    pub rig: RigArgs,
    #[command(flatten)]
    pub own: T,
}

/// A rig process's whole `main`: its command line (`about` is its `--help` line) parsed, the
/// configuration loaded and validated, `run` given its own arguments, the scenario and the
/// `[rig]` section, and the exit as [`exit`] says.
pub fn rig_main<T: clap::Args>(
    process: &'static str,
    about: &'static str,
    run: fn(T, Loaded) -> Result<(), Failure>,
) -> ExitCode {
    use clap::{CommandFactory, FromArgMatches};
    let matches = RigCommand::<T>::command().name(process).about(about).get_matches();
    let result = RigCommand::<T>::from_arg_matches(&matches)
        .map_err(|e| Failure::usage(e.to_string()))
        .and_then(|c| {
            if let Some(path) = &c.rig.heap_log {
                crate::heap::watch(process, path.clone());
            }
            let loaded = c.rig.load_all()?;
            run(c.own, loaded)
        });
    exit(process, result)
}

/// The process's exit: a failure is said as `process: message`, with its code.
pub fn exit(process: &str, result: Result<(), Failure>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("{process}: {}", f.message);
            ExitCode::from(f.code)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bad_rig_name_is_refused_as_bad_input() {
        let args = RigArgs {
            rig: Some("no spaces".into()),
            ..Default::default()
        };
        let e = args.load().expect_err("refused");
        assert_eq!(e.code, 2);
        assert!(e.message.contains("rig.name"), "{}", e.message);
        let (_, rig) = RigArgs {
            rig: Some("mine".into()),
            ..Default::default()
        }
        .load()
        .expect("valid");
        assert_eq!(rig.name, "mine");
    }

    #[test]
    fn a_duration_becomes_ticks_and_a_bad_one_is_refused() {
        let s = Scenario::paper();
        assert_eq!(ticks(Some(2.5), &s), Ok(2500));
        assert_eq!(ticks(None, &s), Ok(s.steps));
        assert_eq!(ticks(Some(-1.0), &s).map_err(|f| f.code), Err(2));
        assert_eq!(ticks(Some(f64::NAN), &s).map_err(|f| f.code), Err(2));
    }
}
