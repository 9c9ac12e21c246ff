//! controller-proc: the robust fuzzy PID (or any configured controller) of the library, run on
//! every state sample the plant (or a bridge to real winch drives) publishes.

use cdpr_rig::cli::{self, Failure, Loaded};
use cdpr_rig::controller::{self, ControllerOptions};
use std::time::Duration;

/// Counted, so that `--heap-log` can show the heap staying flat over hours.
#[global_allocator]
static HEAP: cdpr_rig::heap::Counting = cdpr_rig::heap::Counting;

/// controller-proc's own arguments.
#[derive(clap::Args)]
struct Args {
    /// Exit with an error when no state arrives for this many ms, counted from the start until
    /// the first state comes (default: wait).
    #[arg(long)]
    stale_exit_ms: Option<u64>,
}

fn main() -> std::process::ExitCode {
    let about = "cdpr-rig controller: state in, cable tensions out";
    cli::rig_main("controller-proc", about, run)
}

fn run(args: Args, Loaded { scenario, rig, .. }: Loaded) -> Result<(), Failure> {
    cli::realtime("controller-proc", rig.controller_cpu, &rig);
    let stop = cli::ctrl_c()?;
    let opts = ControllerOptions {
        scenario,
        rig,
        stale_exit: args.stale_exit_ms.map(Duration::from_millis),
    };
    let (stats, ended) = controller::run(&opts, &stop, &mut |m| eprintln!("controller-proc: {m}"));
    for line in stats.lines() {
        eprintln!("controller-proc: {line}");
    }
    Ok(ended?)
}
