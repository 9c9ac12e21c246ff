//! disturbance-proc: defines the external force on the end-effector for the running rig (the
//! paper's `d(t) = (4, 2, 4) sin(10 t)` N by default) and the faults injected into it (a
//! scenario file and/or `--fault` options; see `cdpr_model::fault`), and keeps them published
//! until the run ends.

use cdpr_rig::cli::{self, Failure, RigArgs};
use cdpr_rig::injector::{self, InjectionArgs};
use clap::Parser;

#[derive(Parser)]
#[command(
    version,
    about = "cdpr-rig disturbance injector: the external force on the end-effector"
)]
struct Args {
    #[command(flatten)]
    rig: RigArgs,
    #[command(flatten)]
    injection: InjectionArgs,
}

fn main() -> std::process::ExitCode {
    cli::main("disturbance-proc", run)
}

fn run(args: Args) -> Result<(), Failure> {
    let (scenario, rig) = args.rig.load()?;
    let disturbance = args.injection.disturbance(scenario.disturbance)?;
    let schedule = args.injection.schedule()?;
    let stop = cli::ctrl_c()?;
    injector::serve(&rig.name, &disturbance, &schedule, &stop)?;
    Ok(())
}
