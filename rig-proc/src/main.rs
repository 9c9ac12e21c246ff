//! rig-proc: the rig's launcher, behind every script that runs the rig. Each subcommand starts
//! the rig's processes (beside this binary) in order, watches them to their end (Ctrl-C, a
//! process that fails), and prints what the run left: `run` the main job (and draws its
//! picture, run.png), `soak` a long run, `faults` the fault scenarios, `profile` the latency
//! against the machine's own limit.

use cdpr_rig::cli::{self, Failure};
use cdpr_rig::launch::bus_bench::{self, BusBenchArgs};
use cdpr_rig::launch::faults::{self, FaultsArgs};
use cdpr_rig::launch::job::{self, JobArgs};
use cdpr_rig::launch::profile::{self, ProfileArgs};
use cdpr_rig::launch::soak::{self, SoakArgs};
use clap::Parser;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

#[derive(Debug, Parser)]
#[command(name = "rig-proc", version, about = "cdpr-rig's launcher: runs the rig's processes")]
enum Command {
    /// The main job: one run of disturbance-proc, controller-proc and plant-proc into a run
    /// directory (report.json, one .hgrm per stage, run.mcap, run.png, the processes' logs).
    Run(JobArgs),
    /// A soak run: the rig for a long time, interval logs, memory, gains pushes, its report.
    Soak(SoakArgs),
    /// Fault scenarios, one rig run each, and their table.
    Faults(FaultsArgs),
    /// cyclictest, the rig beside a second cyclictest, the bare iceoryx2 round trip.
    Profile(ProfileArgs),
    /// The bus benchmark: a bare raw-socket ping-pong over veth beside the bridge's bus
    /// exchange, and the bridge's sensor-to-actuator beside plant-proc's (needs root).
    BusBench(BusBenchArgs),
    /// Closes a recording whose writer was killed after its last complete record, so that any
    /// MCAP reader opens it (the launcher does this itself when plant-proc is killed).
    Recover {
        /// The MCAP file.
        file: PathBuf,
    },
}

fn main() -> std::process::ExitCode {
    let result = (|| {
        let interrupt = cli::ctrl_c()?;
        let bin = bin_dir()?;
        match Command::parse() {
            Command::Run(a) => run(&a, &bin, &interrupt),
            Command::Soak(a) => {
                let end = soak::run(&a, &bin, &interrupt).map_err(runtime)?;
                print!("{}{}", end.summary, end.report);
                failed(&end.failed, &end.dir)
            }
            Command::Faults(a) => {
                let end = faults::run(&a, &bin, &interrupt).map_err(|e| match e {
                    faults::FaultsError::Launch(_) => runtime(e),
                    _ => Failure::usage(e.to_string()),
                })?;
                print!("{}", end.report);
                failed(&end.failed, &end.dir)
            }
            Command::Profile(a) => {
                let end = profile::run(&a, &bin, &interrupt).map_err(runtime)?;
                print!("{}", end.report);
                failed(&end.failed, &end.dir)
            }
            Command::BusBench(a) => {
                let bench = bus_bench::run(&a, &bin, &interrupt).map_err(|e| match e {
                    bus_bench::BenchError::Segment(cdpr_rig::launch::ethercat::SegmentError::Capabilities(_)) => {
                        Failure::usage(e.to_string())
                    }
                    _ => runtime(e),
                })?;
                print!("{}", bench.table());
                Ok(())
            }
            Command::Recover { file } => {
                use cdpr_record::recover::{Recovery, recover};
                match recover(&file).map_err(|e| Failure::usage(e.to_string()))? {
                    Recovery::Complete => println!("{}: complete, left as it is", file.display()),
                    Recovery::Closed { kept, length, chunks } => println!(
                        "{}: closed after its last complete record: {kept} of {length} bytes kept ({chunks} chunks)",
                        file.display()
                    ),
                }
                Ok(())
            }
        }
    })();
    cli::exit("rig-proc", result)
}

fn runtime(e: impl std::fmt::Display) -> Failure {
    Failure::runtime(e.to_string())
}

/// The directory of this binary, where the rig's binaries are.
fn bin_dir() -> Result<PathBuf, Failure> {
    std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(Path::to_path_buf))
        .ok_or_else(|| Failure::runtime("cannot find the directory of rig-proc's binary"))
}

/// A failure naming the processes that did not exit 0, if any.
fn failed(failed: &[String], dir: &Path) -> Result<(), Failure> {
    if failed.is_empty() {
        return Ok(());
    }
    Err(Failure::runtime(format!(
        "{}; logs and report.json in {}",
        failed.join(", "),
        dir.display()
    )))
}

fn run(args: &JobArgs, bin: &Path, interrupt: &AtomicBool) -> Result<(), Failure> {
    let end = job::run(args, bin, interrupt).map_err(|e| {
        if e.is_usage() {
            Failure::usage(e.to_string())
        } else {
            runtime(e)
        }
    })?;
    print!("{}", end.summary);
    match cdpr_report::run_figure::draw(&end.dir, &format!("rig run {}", end.dir.display())) {
        Ok(file) => println!("picture: {}", file.display()),
        Err(e) => eprintln!("rig-proc: no picture of the run: {e}"),
    }
    if !end.failed.is_empty() {
        for log in ["plant", "controller", "disturbance", "drives-sim"] {
            if let Ok(text) = std::fs::read_to_string(end.dir.join(format!("{log}.log"))) {
                for line in text.lines() {
                    eprintln!("{log}: {line}");
                }
            }
        }
    }
    failed(&end.failed, &end.dir)
}
