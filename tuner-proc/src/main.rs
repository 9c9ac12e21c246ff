//! tuner-proc: reproduces the paper's experiment, evaluates configurations and tunes gains.

mod commands;
mod compare;
mod evaluate;
mod fault_report;
mod in_the_loop;
mod latency_report;
mod plants;
mod push;
mod replay;
mod report;
mod reproduce;
mod soak_report;
mod tune;

pub use cdpr_rig::cli::Failure;
use clap::Parser;

fn main() -> std::process::ExitCode {
    // Output piped into `head` and closed early ends the process quietly, as for any Unix
    // tool, instead of a panic on the failed write.
    // SAFETY: setting a signal disposition to the default before any thread is started.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    cdpr_rig::cli::exit("tuner-proc", commands::Cli::parse().run())
}
