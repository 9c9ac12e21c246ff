//! tuner-proc: reproduces the paper's experiment, evaluates configurations and tunes gains.

mod evaluate;
mod plot;
mod report;
mod reproduce;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    version,
    about = "cdpr-rig tuner: the paper's experiment, evaluation and Dragonfly tuning"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The paper's four Table-3 cases with our metrics beside the paper's.
    Reproduce {
        #[arg(long)]
        config: Option<PathBuf>,
        #[arg(long)]
        gains: Option<PathBuf>,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// One episode of the configured controller (default: robust fuzzy PID, paper disturbance).
    Evaluate(evaluate::Args),
    /// Print the default configuration (every key, the paper's values) as TOML.
    PrintConfig,
}

/// A failure and the exit code it warrants: 2 for bad input, 1 for anything else.
pub struct Failure {
    pub code: u8,
    pub message: String,
}

impl From<cdpr::config::ConfigError> for Failure {
    fn from(e: cdpr::config::ConfigError) -> Self {
        Failure {
            code: 2,
            message: e.to_string(),
        }
    }
}

impl Failure {
    pub fn runtime(message: impl Into<String>) -> Self {
        Failure {
            code: 1,
            message: message.into(),
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Reproduce { config, gains, json } => reproduce::run(config.as_deref(), gains.as_deref(), json),
        Command::Evaluate(args) => evaluate::run(&args),
        Command::PrintConfig => {
            print!("{}", cdpr::config::ConfigFile::default().to_toml());
            Ok(())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("tuner-proc: {}", f.message);
            ExitCode::from(f.code)
        }
    }
}
