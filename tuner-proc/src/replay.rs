//! `tuner-proc replay RUN.mcap`: the recorded states fed through the controller offline, and
//! every tick where its tensions differ from the recorded ones (`cdpr_rig::replay`).

use crate::Failure;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// The recording (plant-proc --record, scripts/rig.sh's run.mcap).
    recording: PathBuf,
    /// Configuration to replay with instead of the one recorded with the run.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Gains file put over the configuration's gains (to see where other gains would differ).
    #[arg(long)]
    gains: Option<PathBuf>,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

/// Exits 0 when every compared tick is identical, 1 when some differ.
pub fn run(args: &Args) -> Result<(), Failure> {
    let reading = cdpr_record::reader::read(&args.recording).map_err(|e| Failure::usage(e.to_string()))?;
    let config = match (&args.config, reading.run.get("config")) {
        (Some(path), _) => cdpr_config::ConfigFile::load(path)?,
        (None, Some(text)) => cdpr_config::ConfigFile::from_toml_str(
            text,
            &args.recording.with_extension("mcap (its recorded configuration)"),
        )?,
        (None, None) => {
            return Err(Failure::usage(format!(
                "{} holds no configuration: give --config",
                args.recording.display()
            )));
        }
    };
    let config = match &args.gains {
        Some(path) => config.with_gains_file(path)?,
        None => config,
    };
    let scenario = config.validate()?;
    let report = cdpr_rig::replay::replay(&reading, &scenario).map_err(|e| Failure::usage(e.to_string()))?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string(&report).map_err(|e| Failure::runtime(e.to_string()))?
        );
    } else {
        for line in report.lines() {
            println!("{line}");
        }
    }
    if report.differing > 0 {
        return Err(Failure {
            code: 1,
            message: format!(
                "{} of {} compared ticks differ from the recording",
                report.differing, report.compared
            ),
        });
    }
    Ok(())
}
