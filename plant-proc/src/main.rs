//! plant-proc: the simulated CDPR of the rig. Owns the loop clock, publishes the state every
//! tick, applies the controller's tensions and disturbance-proc's forces, and writes the run's
//! report (report.json, one .hgrm per stage, misses.csv, trace.csv) into the run directory.

use cdpr_rig::Mode;
use cdpr_rig::cli::{self, Failure, RigArgs};
use cdpr_rig::plant::{self, IntervalOptions, PlantOptions};
use clap::Parser;
use std::path::PathBuf;

#[derive(Parser)]
#[command(version, about = "cdpr-rig plant: the simulated robot, owner of the 1 kHz clock")]
struct Args {
    #[command(flatten)]
    rig: RigArgs,
    #[arg(long, value_enum, default_value = "realtime")]
    mode: Mode,
    /// Run length in seconds (default: simulation.duration-s).
    #[arg(long)]
    duration: Option<f64>,
    /// Run directory for report.json and the .hgrm files.
    #[arg(long, default_value = "runs/latest")]
    out: PathBuf,
    /// Do not wait for disturbance-proc before the first tick.
    #[arg(long)]
    no_disturbance_proc: bool,
    /// Also write trace.csv (tick, position, force, tensions, gains version).
    #[arg(long)]
    trace: bool,
    /// Also write interval logs every this many seconds into the run directory (one .hlog per
    /// stage, intervals.csv) and print a progress line per interval (for long runs).
    #[arg(long, value_name = "SECONDS")]
    intervals: Option<f64>,
    /// Print the report as JSON instead of a table.
    #[arg(long)]
    json: bool,
}

fn main() -> std::process::ExitCode {
    cli::exit("plant-proc", run(Args::parse()))
}

fn run(args: Args) -> Result<(), Failure> {
    let (scenario, rig) = args.rig.load()?;
    let ticks = cli::ticks(args.duration, &scenario)?;
    let intervals = args
        .intervals
        .map(|s| IntervalOptions::every(s, &args.out))
        .transpose()?;
    cli::realtime("plant-proc", rig.plant_cpu, &rig);
    let stop = cli::ctrl_c()?;
    let opts = PlantOptions {
        scenario,
        rig,
        mode: args.mode,
        ticks,
        wait_for_disturbance: !args.no_disturbance_proc,
        trace: args.trace,
        intervals,
    };
    let run = plant::run(&opts, &stop)?;
    run.write(&args.out, opts.scenario.dt_s)?;
    if args.json {
        println!("{}", run.report.to_json());
    } else {
        print!("{}", run.report.table());
        println!("run directory: {}", args.out.display());
    }
    Ok(())
}
