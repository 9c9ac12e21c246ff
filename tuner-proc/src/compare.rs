//! `tuner-proc compare`: the Dragonfly Algorithm against particle swarm and differential
//! evolution on the paper's tuning problem, at equal evaluation budgets, over several seeds.

use crate::Failure;
use crate::report::print_json;
use cdpr_config::load_scenario;
use cdpr_model::gains::Gains;
use cdpr_tuner::lane_order::LaneOrder;
use cdpr_tuner::optimiser::{
    BatchEvaluator, DaSchedule, DaSettings, DaVariant, DeSettings, Need, Progress, PsoSettings, RunResult,
    differential_evolution, dragonfly, particle_swarm,
};
use cdpr_tuner::tuning::{Objective, ObjectiveSettings, Phase};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::io::IsTerminal;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Seeds per optimiser.
    #[arg(long, default_value_t = 5)]
    seeds: u64,
    #[arg(long, default_value_t = 30)]
    agents: usize,
    #[arg(long, default_value_t = 100)]
    iterations: usize,
    /// 1: the twelve fuzzy PID gains; 2: the sliding slope c.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=2))]
    phase: u8,
    #[arg(long)]
    threads: Option<usize>,
    #[arg(long)]
    config: Option<PathBuf>,
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct AlgorithmJson {
    name: &'static str,
    evaluations_per_run: u64,
    best: Vec<f64>,
    median: f64,
    min: f64,
    max: f64,
    iqr: f64,
}

#[derive(Serialize)]
struct CompareJson {
    phase: u8,
    paper_gains_objective: f64,
    algorithms: Vec<AlgorithmJson>,
}

type Algorithm =
    fn(usize, usize, u64, &cdpr_tuner::optimiser::Bounds, &mut BatchEvaluator, &mut dyn FnMut(&Progress)) -> RunResult;

const ALGORITHMS: [(&str, Algorithm); 4] = [
    ("DA (faithful)", |a, i, seed, b, e, p| {
        dragonfly(
            &DaSettings {
                agents: a,
                iterations: i,
                seed,
                schedule: DaSchedule::default(),
                variant: DaVariant::Faithful,
            },
            b,
            e,
            p,
        )
    }),
    ("DA (greedy)", |a, i, seed, b, e, p| {
        dragonfly(
            &DaSettings {
                agents: a,
                iterations: i,
                seed,
                schedule: DaSchedule::default(),
                variant: DaVariant::Greedy,
            },
            b,
            e,
            p,
        )
    }),
    ("PSO", |a, i, seed, b, e, p| {
        particle_swarm(
            &PsoSettings {
                agents: a,
                iterations: i,
                seed,
            },
            b,
            e,
            p,
        )
    }),
    ("DE", |a, i, seed, b, e, p| {
        differential_evolution(
            &DeSettings {
                agents: a,
                iterations: i,
                seed,
            },
            b,
            e,
            p,
        )
    }),
];

pub fn run(args: &Args) -> Result<(), Failure> {
    if args.seeds == 0 || args.agents < 4 || args.iterations == 0 {
        return Err(Failure {
            code: 2,
            message: "--seeds and --iterations must be at least 1, --agents at least 4".into(),
        });
    }
    let base = load_scenario(args.config.as_deref(), None)?;
    let phase = if args.phase == 1 {
        Phase::FuzzyGains
    } else {
        Phase::SlidingSlope
    };
    let objective = Objective::new(phase, &base, Gains::paper(), ObjectiveSettings::default());
    let bounds = phase.paper_bounds();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads.unwrap_or(0))
        .build()
        .map_err(|e| Failure::runtime(format!("cannot start worker threads: {e}")))?;
    let runs = ALGORITHMS.len() as u64 * args.seeds;
    let bar = if args.json {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(runs * args.iterations as u64)
    };
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {percent}% | {elapsed} elapsed, {eta} left")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    // One order for every run: what it learnt from another run's last batch only guesses
    // worse (`compare` scores without realisations, so no score depends on the order).
    let mut lane_order = LaneOrder::default();
    let mut evaluate = |xs: &[Vec<f64>], needs: &[Need], out: &mut [f64]| {
        pool.install(|| objective.score_all_within(xs, needs, &mut lane_order, out));
    };
    // Where standard error is no terminal (a log, a pipe), the bar is hidden: a line per run
    // says how it goes instead.
    let lines = !args.json && !std::io::stderr().is_terminal();
    let started = std::time::Instant::now();
    let mut done = 0;
    let mut algorithms = Vec::new();
    for (name, algorithm) in ALGORITHMS {
        let mut best = Vec::new();
        let mut evaluations = 0;
        for seed in 0..args.seeds {
            bar.set_message(format!("{name}, seed {seed}"));
            let r = algorithm(args.agents, args.iterations, seed, &bounds, &mut evaluate, &mut |_| {
                bar.inc(1)
            });
            evaluations = r.evaluations;
            best.push(r.best);
            done += 1;
            if lines {
                eprintln!(
                    "{name}, seed {seed}: best {:.6} (run {done}/{runs}, {:.1} s elapsed)",
                    r.best,
                    started.elapsed().as_secs_f64()
                );
            }
        }
        let mut sorted = best.clone();
        sorted.sort_by(f64::total_cmp);
        algorithms.push(AlgorithmJson {
            name,
            evaluations_per_run: evaluations,
            median: cdpr_model::metrics::quantile(&sorted, 0.5),
            min: sorted[0],
            max: sorted[sorted.len() - 1],
            iqr: cdpr_model::metrics::quantile(&sorted, 0.75) - cdpr_model::metrics::quantile(&sorted, 0.25),
            best,
        });
    }
    bar.finish_and_clear();
    let paper = objective.score(&phase.vector(&Gains::paper()));
    if args.json {
        print_json(&CompareJson {
            phase: args.phase,
            paper_gains_objective: paper,
            algorithms,
        })?;
    } else {
        println!(
            "phase {} objective (ITAE), {} seeds, {} agents x {} iterations each; the paper's gains score {:.6}",
            args.phase, args.seeds, args.agents, args.iterations, paper
        );
        println!(
            "{:<14} {:>12} {:>12} {:>12} {:>12} {:>12}",
            "optimiser", "evaluations", "median", "min", "max", "IQR"
        );
        for a in &algorithms {
            println!(
                "{:<14} {:>12} {:>12.6} {:>12.6} {:>12.6} {:>12.6}",
                a.name, a.evaluations_per_run, a.median, a.min, a.max, a.iqr
            );
        }
    }
    Ok(())
}
