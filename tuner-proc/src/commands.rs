//! tuner-proc's subcommands and where each goes.

use crate::{
    Failure, compare, evaluate, fault_report, latency_report, plants, push, replay, reproduce, soak_report, tune,
};
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    version,
    about = "cdpr-rig tuner: the paper's experiment, evaluation and Dragonfly tuning"
)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The paper's four Table-3 cases with our metrics beside the paper's.
    Reproduce {
        #[command(flatten)]
        files: cdpr_rig::cli::ScenarioArgs,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// One episode of the configured controller (default: robust fuzzy PID, paper disturbance).
    Evaluate(evaluate::Args),
    /// Tune the gains with the Dragonfly Algorithm, the paper's two phases.
    Tune(tune::Args),
    /// Compare the Dragonfly Algorithm with particle swarm and differential evolution.
    Compare(compare::Args),
    /// Gain sets on the paper's ideal plant and on the realistic one, side by side.
    Plants(plants::Args),
    /// Send gains to a running controller.
    Push(push::Args),
    /// Feed a recording's states through the controller offline and report where its
    /// tensions differ from the recorded ones.
    Replay(replay::Args),
    /// The table and faults.json of scripts/fault-inject.sh's scenarios.
    FaultReport(fault_report::Args),
    /// The rig against cyclictest and the bare round trip (scripts/profile-latency.sh's directory).
    LatencyReport(latency_report::Args),
    /// Summarise a soak's run directory (scripts/soak.sh): soak.json, soak.txt and plots.
    SoakReport(soak_report::Args),
    /// Print the default configuration (every key; the realistic setting) as TOML, or a
    /// configuration file with every key filled in, checked.
    PrintConfig {
        /// The paper's own setup instead: its ideal plant, the pseudo-inverse distribution,
        /// eq 27's sign, the velocity step at the start and the start from a zero integrator
        /// (what Table 3 was run on).
        #[arg(long, conflicts_with = "config")]
        paper: bool,
        /// A configuration file to start from instead of the defaults.
        #[arg(long)]
        config: Option<std::path::PathBuf>,
        /// Sets SECTION.KEY to VALUE (a TOML value; a bare word is a string), after the file:
        /// for example `--set controller.estimator=difference`. May be repeated.
        #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
        settings: Vec<String>,
    },
}

impl Cli {
    /// Runs the subcommand.
    pub fn run(self) -> Result<(), Failure> {
        match self.command {
            Command::Reproduce { files, json } => reproduce::run(&files, json),
            Command::Evaluate(args) => evaluate::run(&args),
            Command::Tune(args) => tune::run(&args),
            Command::Compare(args) => compare::run(&args),
            Command::Plants(args) => plants::run(&args),
            Command::Push(args) => push::run(&args),
            Command::Replay(args) => replay::run(&args),
            Command::SoakReport(args) => soak_report::run(&args),
            Command::LatencyReport(args) => latency_report::run(&args),
            Command::FaultReport(args) => fault_report::run(&args),
            Command::PrintConfig {
                paper,
                config,
                settings,
            } => {
                let mut file = match (&config, paper) {
                    (Some(path), _) => cdpr_config::ConfigFile::load(path)?,
                    (None, true) => cdpr_config::ConfigFile::paper(),
                    (None, false) => cdpr_config::ConfigFile::default(),
                };
                for setting in &settings {
                    let (key, value) = setting.split_once('=').ok_or_else(|| Failure {
                        code: 2,
                        message: format!("--set {setting:?}: expected SECTION.KEY=VALUE"),
                    })?;
                    file = file.with_setting(key.trim(), value.trim())?;
                }
                // What is printed is what the rig would run: checked like any configuration.
                file.validate()?;
                print!("{}", file.to_toml()?);
                Ok(())
            }
        }
    }
}
