//! plant-proc: the rig's plant loop with the simulated CDPR in its slot. Owns the loop clock,
//! publishes the state every tick, applies the controller's tensions and disturbance-proc's
//! forces, and writes the run's report (report.json, one .hgrm per stage, misses.csv,
//! trace.csv) into the run directory.

use cdpr_rig::cli::{self, Failure, Loaded};
use cdpr_rig::plant::{self, PlantArgs};

/// Counted, so that `--heap-log` can show the heap staying flat over hours.
#[global_allocator]
static HEAP: cdpr_rig::heap::Counting = cdpr_rig::heap::Counting;

fn main() -> std::process::ExitCode {
    let about = "cdpr-rig plant: the simulated robot, owner of the 1 kHz clock";
    cli::rig_main("plant-proc", about, run)
}

fn run(args: PlantArgs, loaded: Loaded) -> Result<(), Failure> {
    cli::realtime("plant-proc", loaded.rig.plant_cpu, &loaded.rig);
    let stop = cli::ctrl_c()?;
    let (opts, scenario) = args.options(loaded)?;
    let run = plant::run_simulation(&opts, &scenario, &stop)?;
    run.write(&args.out, opts.period_s, opts.trace)?;
    if args.json {
        println!("{}", run.report.to_json());
    } else {
        print!("{}", run.report.table());
        println!("run directory: {}", args.out.display());
    }
    Ok(())
}
