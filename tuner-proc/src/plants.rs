//! `tuner-proc plants`: gain sets evaluated on the paper's ideal plant and on the realistic one
//! (issue "A rig that could drive real cables"): ITAE, RMSE, MAE, saturated and slack steps,
//! on the ideal plant once and on the realistic plant as the median over seeded realisations
//! (sensor noise, payload within +-20%). The case is the paper's disturbed robust fuzzy PID.

use crate::Failure;
use crate::report::print_json;
use cdpr_config::load_scenario;
use cdpr_model::episode::{self, Outcome};
use cdpr_model::gains::Gains;
use cdpr_model::paper::Case;
use cdpr_model::realism::Realism;
use cdpr_model::scenario::Scenario;
use cdpr_model::tension::TensionMethod;
use serde::Serialize;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Gain sets to compare, as NAME=FILE (gains files); the paper's gains are always the first.
    #[arg(long = "gains", value_name = "NAME=FILE")]
    gains: Vec<String>,
    /// The configuration (default: the built-in one, the realistic control stack), run on the
    /// paper's ideal plant (`print-config --paper` writes Table 3's); the realistic plant is it
    /// with `[realism] setting = "realistic"` unless it sets a realism of its own, and
    /// rate-limited tensions where it asks for the pseudo-inverse.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Realisations of the realistic plant (the median is reported).
    #[arg(long, default_value_t = 5)]
    seeds: u32,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Clone, Copy, Serialize)]
struct Score {
    itae: f64,
    rmse_m: f64,
    mae_m: f64,
    saturated_steps: f64,
    slack_steps: f64,
    infeasible_steps: f64,
    /// The busiest cable's commanded total variation, N/s (`cdpr_model::activity`).
    activity_n_s: f64,
    /// The busiest cable's commanded RMS tick-to-tick change, N.
    step_rms_n: f64,
    /// The same two of the applied tensions (after the winches).
    applied_activity_n_s: f64,
    applied_step_rms_n: f64,
    /// RMS of the controller's velocity error against the truth, m/s (`cdpr_model::estimation`).
    velocity_error_m_s: f64,
    diverged: bool,
}

impl Score {
    fn of(o: &Outcome) -> Self {
        Score {
            itae: o.metrics.itae,
            rmse_m: o.metrics.rmse_m,
            mae_m: o.metrics.mae_m,
            saturated_steps: o.tension.saturated_steps as f64,
            slack_steps: o.tension.slack_steps as f64,
            infeasible_steps: o.tension.infeasible_steps as f64,
            activity_n_s: o.activity.commanded.max_total_variation_n_s(),
            step_rms_n: o.activity.commanded.max_rms_step_n(),
            applied_activity_n_s: o.activity.applied.max_total_variation_n_s(),
            applied_step_rms_n: o.activity.applied.max_rms_step_n(),
            velocity_error_m_s: o.estimate.velocity_rmse_m_s,
            diverged: o.diverged.is_some(),
        }
    }

    /// The median of each figure over the scores (any divergence marks the median diverged).
    fn median(all: &[Score]) -> Self {
        let med = |f: fn(&Score) -> f64| {
            let mut v: Vec<f64> = all.iter().map(f).collect();
            v.sort_by(f64::total_cmp);
            cdpr_model::metrics::quantile(&v, 0.5)
        };
        Score {
            itae: med(|s| s.itae),
            rmse_m: med(|s| s.rmse_m),
            mae_m: med(|s| s.mae_m),
            saturated_steps: med(|s| s.saturated_steps),
            slack_steps: med(|s| s.slack_steps),
            infeasible_steps: med(|s| s.infeasible_steps),
            activity_n_s: med(|s| s.activity_n_s),
            step_rms_n: med(|s| s.step_rms_n),
            applied_activity_n_s: med(|s| s.applied_activity_n_s),
            applied_step_rms_n: med(|s| s.applied_step_rms_n),
            velocity_error_m_s: med(|s| s.velocity_error_m_s),
            diverged: all.iter().any(|s| s.diverged),
        }
    }
}

#[derive(Serialize)]
struct Row {
    gains: String,
    ideal: Score,
    realistic: Score,
    realistic_seeds: Vec<Score>,
}

pub fn run(args: &Args) -> Result<(), Failure> {
    if args.seeds == 0 {
        return Err(Failure {
            code: 2,
            message: "--seeds must be at least 1".into(),
        });
    }
    let base = load_scenario(args.config.as_deref(), None)?;
    let ideal = Case::RobustFuzzyPidDisturbed.scenario(&base.on_papers_plant());
    let realistic = Scenario {
        realism: if base.realism.is_ideal() {
            Realism::realistic()
        } else {
            base.realism
        },
        tension: match base.tension {
            // The realistic defaults' distribution (`Scenario::realistic`).
            TensionMethod::PseudoInverse => TensionMethod::RateLimited {
                min_n: 1.0,
                max_n: base.tension_max_n,
                max_step_n: 20_000.0 * base.dt_s,
            },
            feasible => feasible,
        },
        bumpless_start: true,
        ..ideal
    };
    let mut sets = vec![("paper".to_string(), Gains::paper())];
    for spec in &args.gains {
        let (name, file) = spec.split_once('=').ok_or_else(|| Failure {
            code: 2,
            message: format!("--gains {spec:?}: expected NAME=FILE"),
        })?;
        let with_file = load_scenario(args.config.as_deref(), Some(std::path::Path::new(file)))?;
        sets.push((
            name.to_string(),
            with_file.controller.fuzzy_gains().unwrap_or_else(Gains::paper),
        ));
    }
    let mut rows = Vec::new();
    for (name, gains) in sets {
        let with = |s: &Scenario| Scenario {
            controller: s.controller.with_gains(gains),
            ..*s
        };
        let on_ideal = Score::of(&episode::run(&with(&ideal), &mut ()));
        let seeds: Vec<Score> = (0..args.seeds)
            .map(|i| {
                let s = Scenario {
                    realism: realistic.realism.realisation(i),
                    ..with(&realistic)
                };
                Score::of(&episode::run(&s, &mut ()))
            })
            .collect();
        rows.push(Row {
            gains: name,
            ideal: on_ideal,
            realistic: Score::median(&seeds),
            realistic_seeds: seeds,
        });
    }
    if args.json {
        print_json(&serde_json::json!({ "seeds": args.seeds, "rows": rows }))?;
        return Ok(());
    }
    println!(
        "robust fuzzy PID, the paper's disturbance; realistic plant: median of {} realisations; activity: the busiest cable's commanded and applied tension after 1 s (total variation per second, RMS tick-to-tick change); v error: the controller's velocity estimate against the truth, RMS after 1 s",
        args.seeds
    );
    println!(
        "{:<14} {:<10} {:>10} {:>11} {:>9} {:>10} {:>8} {:>10} {:>10} {:>9} {:>10} {:>9} {:>12}",
        "gains",
        "plant",
        "ITAE",
        "RMSE mm",
        "MAE mm",
        "saturated",
        "slack",
        "infeasible",
        "commanded",
        "step RMS",
        "applied",
        "step RMS",
        "v error"
    );
    for r in &rows {
        for (plant, s) in [("ideal", &r.ideal), ("realistic", &r.realistic)] {
            println!(
                "{:<14} {:<10} {:>10.6} {:>11.4} {:>9.3} {:>10} {:>8} {:>10} {:>6.0} N/s {:>7.3} N {:>6.0} N/s {:>7.3} N {:>6.2} mm/s{}",
                r.gains,
                plant,
                s.itae,
                s.rmse_m * 1e3,
                s.mae_m * 1e3,
                s.saturated_steps,
                s.slack_steps,
                s.infeasible_steps,
                s.activity_n_s,
                s.step_rms_n,
                s.applied_activity_n_s,
                s.applied_step_rms_n,
                s.velocity_error_m_s * 1e3,
                if s.diverged { "  diverged" } else { "" }
            );
        }
    }
    Ok(())
}
