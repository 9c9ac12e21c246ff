//! `tuner-proc tune`: the paper's two Dragonfly phases, in parallel over a rayon pool, with a
//! progress bar, a results table, a gains file and convergence curves (CSV and PNG).

use crate::Failure;
use crate::report::print_json;
use cdpr_config::GainsTable;
use cdpr_model::episode;
use cdpr_model::gains::Gains;
use cdpr_model::paper::Case;
use cdpr_model::scenario::Scenario;
use cdpr_tuner::lane_order::LaneOrder;
use cdpr_tuner::optimiser::{DaSchedule, DaSettings, DaVariant, Need, Progress, RunResult, dragonfly};
use cdpr_tuner::tuning::{Metric, Objective, ObjectiveSettings, Phase};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PhaseArg {
    #[value(name = "1")]
    One,
    #[value(name = "2")]
    Two,
    Both,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MetricArg {
    Itae,
    Rmse,
    Mae,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum VariantArg {
    /// The paper's DA as its reference code runs it.
    Faithful,
    /// DA with greedy selection (ours): an agent never moves to a worse position.
    Greedy,
}

#[derive(clap::Args)]
pub struct Args {
    /// Which phase: 1 (fuzzy PID gains), 2 (sliding slope c) or both.
    #[arg(long, value_enum, default_value = "both")]
    phase: PhaseArg,
    /// Agents per phase (default: the paper's, 120 for phase 1 and 30 for phase 2).
    #[arg(long)]
    agents: Option<usize>,
    /// Iterations per phase (default: the paper's, 250 and 50).
    #[arg(long)]
    iterations: Option<usize>,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Worker threads (default: one per core). The result does not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Gains file to write; convergence curves go beside it.
    #[arg(long, default_value = "tuned-gains.toml")]
    out: PathBuf,
    /// The configuration, and gains to start from (phase 2 alone takes its fixed gains from
    /// the gains file).
    #[command(flatten)]
    files: cdpr_rig::cli::ScenarioArgs,
    /// Tune with the disturbance on (the paper tunes without).
    #[arg(long)]
    disturbed: bool,
    #[arg(long, value_enum, default_value = "itae")]
    metric: MetricArg,
    /// Added to the objective per step with a negative tension.
    #[arg(long, default_value_t = 0.0)]
    negative_tension_penalty: f64,
    /// Added to the objective times the share of steps with a tension at its upper limit
    /// (controller.tension-max-n).
    #[arg(long, default_value_t = 0.0)]
    saturation_penalty: f64,
    /// Added to the objective times the busiest cable's commanded tension activity after the
    /// first second, in kN/s (its total variation per second: chattering costs).
    #[arg(long, default_value_t = 0.0)]
    activity_penalty: f64,
    /// Score each candidate on this many seeded realisations of the configured realism
    /// (`[realism]`: sensor noise seeds, payloads within +-20%) and average (0: the
    /// configuration as it is).
    #[arg(long, default_value_t = 0)]
    realisations: u32,
    #[arg(long, value_enum, default_value = "faithful")]
    variant: VariantArg,
    /// Run every candidate's episodes to their end. By default a run is cut as soon as it shows
    /// that its score cannot change what the optimiser does (no better than the best so far,
    /// and no new worst): the same gains and curves, sooner.
    #[arg(long)]
    full_runs: bool,
    /// Score each candidate by a lockstep run of the real rig processes (slow: small budgets).
    #[arg(long)]
    in_the_loop: bool,
    /// Print JSON instead of tables.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct PhaseJson {
    best: f64,
    evaluations: u64,
    /// Candidates whose runs were cut short (`--full-runs`: none).
    cut_short: u64,
    seconds: f64,
}

#[derive(Serialize)]
struct GainsJson {
    kp: [f64; 3],
    ki: [f64; 3],
    kd: [f64; 3],
    ko: [f64; 3],
    c: [f64; 3],
    ks: [f64; 3],
}

#[derive(Serialize)]
struct TuneJson {
    phase1: Option<PhaseJson>,
    phase2: Option<PhaseJson>,
    gains: GainsJson,
}

struct PhaseRun {
    phase: Phase,
    result: RunResult,
    seconds: f64,
    paper_score: f64,
    /// Candidates whose runs were cut short.
    cut: u64,
}

pub fn run(args: &Args) -> Result<(), Failure> {
    if args.agents == Some(0) || args.iterations == Some(0) || args.threads == Some(0) {
        return Err(Failure {
            code: 2,
            message: "--agents, --iterations and --threads must be at least 1".into(),
        });
    }
    for (name, v) in [
        ("--negative-tension-penalty", args.negative_tension_penalty),
        ("--saturation-penalty", args.saturation_penalty),
        ("--activity-penalty", args.activity_penalty),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(Failure {
                code: 2,
                message: format!("{name} = {v}: must be zero or positive"),
            });
        }
    }
    let base = args.files.scenario()?;
    // The PID baseline has no fuzzy gains: tuning then starts from the paper's.
    let start_gains = base.controller.fuzzy_gains().unwrap_or_else(Gains::paper);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads.unwrap_or(0))
        .build()
        .map_err(|e| Failure::runtime(format!("cannot start worker threads: {e}")))?;
    let settings = ObjectiveSettings {
        metric: match args.metric {
            MetricArg::Itae => Metric::Itae,
            MetricArg::Rmse => Metric::Rmse,
            MetricArg::Mae => Metric::Mae,
        },
        disturbed: args.disturbed,
        negative_tension_penalty: args.negative_tension_penalty,
        saturation_penalty: args.saturation_penalty,
        activity_penalty: args.activity_penalty,
        realisations: args.realisations,
    };
    let phases: &[Phase] = match args.phase {
        PhaseArg::One => &[Phase::FuzzyGains],
        PhaseArg::Two => &[Phase::SlidingSlope],
        PhaseArg::Both => &[Phase::FuzzyGains, Phase::SlidingSlope],
    };
    let mut gains = start_gains;
    let mut runs = Vec::new();
    for (i, &phase) in phases.iter().enumerate() {
        let objective = Objective::new(phase, &base, gains, settings);
        let (paper_agents, paper_iterations) = phase.paper_budget();
        let da = DaSettings {
            agents: args.agents.unwrap_or(paper_agents),
            iterations: args.iterations.unwrap_or(paper_iterations),
            seed: cdpr_tuner::tuning::phase_seed(args.seed, i),
            schedule: DaSchedule::default(),
            variant: match args.variant {
                VariantArg::Faithful => DaVariant::Faithful,
                VariantArg::Greedy => DaVariant::Greedy,
            },
        };
        let in_loop = if args.in_the_loop {
            let file = match &args.files.config {
                Some(p) => cdpr_config::ConfigFile::load(p)?,
                None => cdpr_config::ConfigFile::default(),
            };
            let work = args
                .out
                .with_extension(format!("in-the-loop.phase{}", phase_number(phase)));
            Some(crate::in_the_loop::InTheLoop::new(&file, &objective, &work)?)
        } else {
            None
        };
        let run = run_phase(&pool, &objective, &da, !args.json, !args.full_runs, in_loop.as_ref())?;
        gains = phase.gains(&gains, &run.result.best_position);
        runs.push(PhaseRun {
            phase,
            paper_score: objective.score(&phase.vector(&Gains::paper())),
            ..run
        });
    }
    write_outputs(&args.out, &gains, &runs)?;
    if args.json {
        let phase_json = |p: Phase| {
            runs.iter().find(|r| r.phase == p).map(|r| PhaseJson {
                best: r.result.best,
                evaluations: r.result.evaluations,
                cut_short: r.cut,
                seconds: r.seconds,
            })
        };
        print_json(&TuneJson {
            phase1: phase_json(Phase::FuzzyGains),
            phase2: phase_json(Phase::SlidingSlope),
            gains: GainsJson {
                kp: gains.kp.into(),
                ki: gains.ki.into(),
                kd: gains.kd.into(),
                ko: gains.ko.into(),
                c: gains.c.into(),
                ks: gains.ks.into(),
            },
        })?;
    } else {
        print_summary(&base, &gains, &runs, &args.out);
    }
    Ok(())
}

fn run_phase(
    pool: &rayon::ThreadPool,
    objective: &Objective,
    da: &DaSettings,
    show_progress: bool,
    cut_short: bool,
    in_loop: Option<&crate::in_the_loop::InTheLoop>,
) -> Result<PhaseRun, Failure> {
    let bounds = objective.phase.paper_bounds();
    let total = da.iterations as u64;
    let bar = if show_progress {
        ProgressBar::new(total)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("{prefix} [{bar:30}] it {pos}/{len} | best {msg} | {elapsed} elapsed, {eta} left")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let name = match objective.phase {
        Phase::FuzzyGains => "phase 1 (12 fuzzy PID gains)",
        Phase::SlidingSlope => "phase 2 (sliding slope c)",
    };
    bar.set_prefix(name.to_string());
    let started = Instant::now();
    let mut failure: Option<Failure> = None;
    let cut = std::cell::Cell::new(0u64);
    let mut lane_order = LaneOrder::default();
    let mut evaluate = |xs: &[Vec<f64>], needs: &[Need], out: &mut [f64]| match in_loop {
        None if cut_short => {
            let n = pool.install(|| objective.score_all_within(xs, needs, &mut lane_order, out));
            cut.set(cut.get() + n as u64);
        }
        None => pool.install(|| objective.score_all(xs, out)),
        Some(rig) => {
            for (x, o) in xs.iter().zip(out.iter_mut()) {
                // After a failed run the remaining candidates are not run; the phase then fails.
                *o = f64::INFINITY;
                if failure.is_none() {
                    match rig.score(objective, x) {
                        Ok(v) => *o = v,
                        Err(e) => failure = Some(e),
                    }
                }
            }
        }
    };
    // Where standard error is no terminal (a log file, a pipe), the bar is hidden: a line per
    // tenth of the phase says how it goes instead.
    let lines = show_progress && !std::io::stderr().is_terminal();
    let every = (total / 10).max(1);
    let mut on_iteration = |p: &Progress| {
        let elapsed_s = started.elapsed().as_secs_f64();
        let rate = p.evaluations as f64 / elapsed_s.max(1e-9);
        let cut_share = 100.0 * cut.get() as f64 / p.evaluations.max(1) as f64;
        bar.set_message(format!(
            "{:.5} | {rate:.0} candidates/s, {cut_share:.0}% cut short",
            p.best
        ));
        bar.set_position(p.iteration as u64);
        let it = p.iteration as u64;
        if lines && it > 0 && (it.is_multiple_of(every) || it == total) {
            eprintln!(
                "{name}: iteration {it}/{total}, best {:.6}, {} evaluations in {elapsed_s:.1} s ({rate:.0}/s, {cut_share:.0}% cut short)",
                p.best, p.evaluations
            );
        }
    };
    let result = dragonfly(da, &bounds, &mut evaluate, &mut on_iteration);
    bar.finish_and_clear();
    if let Some(f) = failure {
        return Err(f);
    }
    Ok(PhaseRun {
        phase: objective.phase,
        result,
        seconds: started.elapsed().as_secs_f64(),
        paper_score: f64::NAN,
        cut: cut.get(),
    })
}

fn write_outputs(out: &Path, gains: &Gains, runs: &[PhaseRun]) -> Result<(), Failure> {
    let fail =
        |what: &Path, e: &dyn std::fmt::Display| Failure::runtime(format!("cannot write {}: {e}", what.display()));
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| fail(dir, &e))?;
    }
    let header = "# Gains tuned by `tuner-proc tune` (Dragonfly Algorithm). Read by `tuner-proc evaluate --gains`,\n# `tuner-proc push` and controller-proc.\n";
    std::fs::write(out, format!("{header}{}", GainsTable::from(gains).to_toml()?)).map_err(|e| fail(out, &e))?;
    let csv = out.with_extension("convergence.csv");
    let write_csv = || -> std::io::Result<()> {
        let mut w = std::io::BufWriter::new(std::fs::File::create(&csv)?);
        writeln!(w, "phase,iteration,best")?;
        for r in runs {
            for (k, b) in r.result.curve.iter().enumerate() {
                writeln!(w, "{},{},{}", phase_number(r.phase), k + 1, b)?;
            }
        }
        w.flush()
    };
    write_csv().map_err(|e| fail(&csv, &e))?;
    let png = out.with_extension("convergence.png");
    let curves: Vec<(String, &[f64])> = runs
        .iter()
        .map(|r| (format!("phase {}", phase_number(r.phase)), r.result.curve.as_slice()))
        .collect();
    cdpr_report::plot::convergence(&png, &curves).map_err(|e| fail(&png, &e))?;
    Ok(())
}

fn phase_number(p: Phase) -> u8 {
    match p {
        Phase::FuzzyGains => 1,
        Phase::SlidingSlope => 2,
    }
}

fn print_summary(base: &Scenario, gains: &Gains, runs: &[PhaseRun], out: &Path) {
    for r in runs {
        println!(
            "phase {}: best objective {:.6} (paper's gains: {:.6}) after {} candidates ({} cut short) in {:.1} s ({:.0} per second)",
            phase_number(r.phase),
            r.result.best,
            r.paper_score,
            r.result.evaluations,
            r.cut,
            r.seconds,
            r.result.evaluations as f64 / r.seconds.max(1e-9)
        );
    }
    println!();
    println!("{:<4} {:>30} {:>30}", "gain", "tuned (x, y, z)", "paper (x, y, z)");
    for ((name, t), (_, p)) in gains.named().iter().zip(Gains::paper().named().iter()) {
        println!(
            "{:<4} {:>30} {:>30}",
            name,
            format!("{:.4}, {:.4}, {:.4}", t.x, t.y, t.z),
            format!("{:.4}, {:.4}, {:.4}", p.x, p.y, p.z)
        );
    }
    println!();
    println!(
        "{:<32} {:>10} {:>10} {:>11} {:>11} {:>9} {:>9}",
        "Table-3 case", "ITAE", "paper g.", "RMSE m", "paper g.", "MAE m", "paper g."
    );
    for case in Case::ALL {
        let with = |g: &Gains| {
            let s = case.scenario(base);
            episode::run(
                &Scenario {
                    controller: s.controller.with_gains(*g),
                    ..s
                },
                &mut (),
            )
            .metrics
        };
        let (t, p) = (with(gains), with(&Gains::paper()));
        println!(
            "{:<32} {:>10.4} {:>10.4} {:>11.4e} {:>11.4e} {:>9.5} {:>9.5}",
            case.title(),
            t.itae,
            p.itae,
            t.rmse_m,
            p.rmse_m,
            t.mae_m,
            p.mae_m
        );
    }
    println!();
    println!(
        "gains written to {}; convergence in {} and {}",
        out.display(),
        out.with_extension("convergence.csv").display(),
        out.with_extension("convergence.png").display()
    );
}
