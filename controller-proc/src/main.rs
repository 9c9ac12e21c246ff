//! controller-proc: a process of the cdpr-rig (see docs/). The IPC rig is not built yet.

use std::process::ExitCode;

fn main() -> ExitCode {
    eprintln!(
        "controller-proc: the iceoryx2 rig is not implemented yet; use `tuner-proc evaluate` for the offline simulation"
    );
    ExitCode::from(1)
}
