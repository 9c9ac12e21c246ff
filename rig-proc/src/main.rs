//! rig-proc: the rig's launcher. `rig-proc run` is the main job (`scripts/rig.sh`): the three
//! processes of the rig started in order beside this binary, watched to their end (Ctrl-C, a
//! process that fails), their summary printed and the run's picture drawn (`run.png`).

use cdpr_rig::cli::{self, Failure};
use cdpr_rig::launch::job::{self, JobArgs};
use clap::Parser;

#[derive(Debug, Parser)]
#[command(name = "rig-proc", version, about = "cdpr-rig's launcher: runs the rig's processes")]
enum Command {
    /// The main job: one run of disturbance-proc, controller-proc and plant-proc into a run
    /// directory (report.json, one .hgrm per stage, run.mcap, run.png, the processes' logs).
    Run(JobArgs),
}

fn main() -> std::process::ExitCode {
    let result = match Command::parse() {
        Command::Run(args) => run(&args),
    };
    cli::exit("rig-proc", result)
}

fn run(args: &JobArgs) -> Result<(), Failure> {
    let interrupt = cli::ctrl_c()?;
    let bin_dir = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(|d| d.to_path_buf()))
        .ok_or_else(|| Failure::runtime("cannot find the directory of rig-proc's binary"))?;
    let end = job::run(args, &bin_dir, &interrupt).map_err(|e| Failure::runtime(e.to_string()))?;
    print!("{}", end.summary);
    match cdpr_report::run_figure::draw(&end.dir, &format!("rig run {}", end.dir.display())) {
        Ok(file) => println!("picture: {}", file.display()),
        Err(e) => eprintln!("rig-proc: no picture of the run: {e}"),
    }
    if end.failed.is_empty() {
        return Ok(());
    }
    for log in ["plant", "controller", "disturbance"] {
        if let Ok(text) = std::fs::read_to_string(end.dir.join(format!("{log}.log"))) {
            for line in text.lines() {
                eprintln!("{log}: {line}");
            }
        }
    }
    Err(Failure::runtime(format!(
        "{}; logs and report.json in {}",
        end.failed.join(", "),
        end.dir.display()
    )))
}
