//! disturbance-proc: defines the external force on the end-effector for the running rig (the
//! paper's `d(t) = (4, 2, 4) sin(10 t)` N by default) and the faults injected into it (a
//! scenario file and/or `--fault` options; see `cdpr_model::fault`), and keeps them published
//! until the run ends.

use cdpr_rig::cli::{self, Failure, Loaded};
use cdpr_rig::injector::{self, InjectionArgs};

fn main() -> std::process::ExitCode {
    let about = "cdpr-rig disturbance injector: the external force on the end-effector";
    cli::rig_main("disturbance-proc", about, run)
}

fn run(args: InjectionArgs, Loaded { scenario, rig, .. }: Loaded) -> Result<(), Failure> {
    let disturbance = args.disturbance(scenario.disturbance)?;
    let schedule = args.schedule()?;
    let stop = cli::ctrl_c()?;
    injector::serve(&rig.name, &disturbance, &schedule, &stop)?;
    Ok(())
}
