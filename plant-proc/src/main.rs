//! plant-proc: the simulated CDPR of the rig. Owns the loop clock, publishes the state every
//! tick, applies the controller's tensions and disturbance-proc's forces, and writes the run's
//! report (report.json, one .hgrm per stage, misses.csv, trace.csv) into the run directory.

use cdpr_rig::cli::{self, Failure, RigArgs};
use cdpr_rig::plant::{self, PlantArgs};
use clap::Parser;

#[derive(Parser)]
#[command(version, about = "cdpr-rig plant: the simulated robot, owner of the 1 kHz clock")]
struct Args {
    #[command(flatten)]
    rig: RigArgs,
    #[command(flatten)]
    plant: PlantArgs,
}

fn main() -> std::process::ExitCode {
    cli::main("plant-proc", run)
}

fn run(args: Args) -> Result<(), Failure> {
    let (scenario, rig) = args.rig.load()?;
    cli::realtime("plant-proc", rig.plant_cpu, &rig);
    let stop = cli::ctrl_c()?;
    let opts = args.plant.options(scenario, rig)?;
    let run = plant::run(&opts, &stop)?;
    run.write(&args.plant.out, opts.scenario.dt_s, opts.trace)?;
    if args.plant.json {
        println!("{}", run.report.to_json());
    } else {
        print!("{}", run.report.table());
        println!("run directory: {}", args.plant.out.display());
    }
    Ok(())
}
