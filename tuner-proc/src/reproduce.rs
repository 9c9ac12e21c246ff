//! `tuner-proc reproduce`: the paper's Table 3, our figures beside the paper's.

use crate::Failure;
use crate::report::print_json;
use cdpr_model::episode::{self, Outcome};
use cdpr_model::paper::Case;
use serde::Serialize;

#[derive(Serialize)]
struct CaseJson {
    name: &'static str,
    itae: f64,
    rmse_m: f64,
    mae_m: f64,
    negative_tension_steps: u64,
    paper: PaperJson,
}

#[derive(Serialize)]
struct PaperJson {
    itae: f64,
    rmse_m: f64,
    mae_m: f64,
}

#[derive(Serialize)]
struct ReproduceJson {
    cases: Vec<CaseJson>,
}

/// Runs the four cases on the configured scenario, always as Table 3 was run (the ideal plant,
/// the pseudo-inverse, a zero start, eq 27's sign and the velocity step at the start:
/// `Scenario::as_in_the_paper`).
pub fn run(files: &cdpr_rig::cli::ScenarioArgs, json: bool) -> Result<(), Failure> {
    let base = files.scenario()?.as_in_the_paper();
    let outcomes: Vec<(Case, Outcome)> = Case::ALL
        .iter()
        .map(|&c| (c, episode::run(&c.scenario(&base), &mut ())))
        .collect();
    if json {
        let cases = outcomes
            .iter()
            .map(|(c, o)| {
                let p = c.reported();
                CaseJson {
                    name: c.name(),
                    itae: o.metrics.itae,
                    rmse_m: o.metrics.rmse_m,
                    mae_m: o.metrics.mae_m,
                    negative_tension_steps: o.negative_tension_steps,
                    paper: PaperJson {
                        itae: p.itae,
                        rmse_m: p.rmse_m,
                        mae_m: p.mae_m,
                    },
                }
            })
            .collect();
        print_json(&ReproduceJson { cases })?;
    } else {
        print_table(&outcomes);
    }
    match outcomes.iter().find_map(|(c, o)| o.diverged.map(|d| (c, d))) {
        Some((c, d)) => Err(Failure::runtime(format!("{}: {d}", c.name()))),
        None => Ok(()),
    }
}

fn print_table(outcomes: &[(Case, Outcome)]) {
    println!(
        "Paper Table 3 reproduced ({} steps of the paper's 20 s circle)",
        outcomes.first().map_or(0, |(_, o)| o.steps_run)
    );
    println!();
    println!(
        "{:<32} {:>9} {:>9} {:>11} {:>11} {:>9} {:>9} {:>8}",
        "case", "ITAE", "paper", "RMSE m", "paper", "MAE m", "paper", "T<0 steps"
    );
    for (c, o) in outcomes {
        let p = c.reported();
        let m = &o.metrics;
        println!(
            "{:<32} {:>9.4} {:>9.4} {:>11.4e} {:>11.4e} {:>9.5} {:>9.4} {:>8}",
            c.title(),
            m.itae,
            p.itae,
            m.rmse_m,
            p.rmse_m,
            m.mae_m,
            p.mae_m,
            o.negative_tension_steps
        );
    }
    if let [(_, f), (_, fd), (_, r), (_, rd)] = outcomes {
        println!();
        println!(
            "disturbance raises the RMSE {:.2}x for the fuzzy PID (paper {:.2}x) and {:.2}x for the robust one (paper {:.2}x)",
            fd.metrics.rmse_m / f.metrics.rmse_m,
            Case::FuzzyPidDisturbed.reported().rmse_m / Case::FuzzyPid.reported().rmse_m,
            rd.metrics.rmse_m / r.metrics.rmse_m,
            Case::RobustFuzzyPidDisturbed.reported().rmse_m / Case::RobustFuzzyPid.reported().rmse_m,
        );
    }
}
