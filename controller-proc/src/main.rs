//! controller-proc: the robust fuzzy PID (or any configured controller) of the library, run on
//! every state sample the plant (or a bridge to real winch drives) publishes.

use cdpr_config::load;
use cdpr_rig::controller::{self, ControllerOptions};
use cdpr_rig::realtime;
use clap::Parser;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

#[derive(Parser)]
#[command(version, about = "cdpr-rig controller: state in, cable tensions out")]
struct Args {
    #[arg(long)]
    config: Option<PathBuf>,
    #[arg(long)]
    gains: Option<PathBuf>,
    /// Rig instance name (overrides rig.name).
    #[arg(long)]
    rig: Option<String>,
    /// Busy-poll for state instead of sleeping on the event (needs a core of its own).
    #[arg(long)]
    busy_poll: bool,
    /// Exit with an error when no state arrives for this many ms (default: wait).
    #[arg(long)]
    stale_exit_ms: Option<u64>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let (scenario, mut rig) = match load(args.config.as_deref(), args.gains.as_deref()) {
        Ok(v) => v,
        Err(e) => return fail(2, &e.to_string()),
    };
    if let Some(name) = args.rig {
        rig.name = name;
    }
    rig.busy_poll |= args.busy_poll;
    if let Err(e) = rig.validate() {
        return fail(2, &e.to_string());
    }
    for w in realtime::apply(rig.controller_cpu, rig.fifo_priority, rig.lock_memory) {
        eprintln!("controller-proc: warning: {w}; going on without it");
    }
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    if let Err(e) = ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed)) {
        return fail(1, &format!("cannot install the Ctrl-C handler: {e}"));
    }
    let opts = ControllerOptions {
        scenario,
        rig,
        stale_exit: args.stale_exit_ms.map(Duration::from_millis),
    };
    match controller::run(&opts, &stop, &mut |m| eprintln!("controller-proc: {m}")) {
        Ok(stats) => {
            eprintln!(
                "controller-proc: {} commands, {} without a command, {} state samples missed, {} gains applied{}",
                stats.commands,
                stats.no_command,
                stats.states_missed,
                stats.gains_applied,
                if stats.run_ended {
                    "; the plant ended the run"
                } else {
                    "; stopped"
                }
            );
            ExitCode::SUCCESS
        }
        Err(e) => fail(1, &e.to_string()),
    }
}

fn fail(code: u8, message: &str) -> ExitCode {
    eprintln!("controller-proc: {message}");
    ExitCode::from(code)
}
