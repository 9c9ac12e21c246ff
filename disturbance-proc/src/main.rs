//! disturbance-proc: defines the external force on the end-effector for the running rig (the
//! paper's `d(t) = (4, 2, 4) sin(10 t)` N by default) and the faults injected into it (a
//! scenario file and/or `--fault` options; see `cdpr_model::fault`), and keeps them published
//! until the run ends.

use cdpr_rig::cli::{self, Failure, Loaded};
use cdpr_rig::injector::{self, InjectionArgs};

/// Counted, so that `--heap-log` can show the heap staying flat over hours.
#[global_allocator]
static HEAP: cdpr_rig::heap::Counting = cdpr_rig::heap::Counting;

fn main() -> std::process::ExitCode {
    let about = "cdpr-rig disturbance injector: the external force on the end-effector";
    cli::rig_main("disturbance-proc", about, run)
}

fn run(args: InjectionArgs, Loaded { scenario, rig, .. }: Loaded) -> Result<(), Failure> {
    let disturbance = args.disturbance(scenario.disturbance)?;
    let faults = match args.chaos {
        Some(seed) => {
            let duration_s = args.chaos_duration.unwrap_or(scenario.duration_s());
            injector::Faults::Plan(Box::new(cdpr_rig::chaos::Plan::new(
                seed,
                duration_s,
                scenario.rejoin_s,
            )))
        }
        None => injector::Faults::Fixed(args.schedule()?),
    };
    let stop = cli::ctrl_c()?;
    injector::serve_faults(&rig.name, &disturbance, &faults, &stop)?;
    Ok(())
}
