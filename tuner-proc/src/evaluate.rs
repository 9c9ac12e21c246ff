//! `tuner-proc evaluate`: one episode of the configured controller, its metrics, and on request
//! the time series as CSV and the paper's figures 6-11 equivalents as PNG.

use crate::Failure;
use crate::report::print_json;
use cdpr_model::episode::{self, StepRecord};
use cdpr_model::episode_json::EpisodeJson;
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    files: cdpr_rig::cli::ScenarioArgs,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
    /// Write the time series (t, desired and actual position, error, force, tensions) here.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Draw path, error and tension plots (PNG) into this folder.
    #[arg(long)]
    plot: Option<PathBuf>,
}

pub fn run(args: &Args) -> Result<(), Failure> {
    let scenario = args.files.scenario()?;
    let keep = args.csv.is_some() || args.plot.is_some();
    let mut series: Vec<StepRecord> = Vec::with_capacity(if keep { scenario.steps as usize } else { 0 });
    let outcome = if keep {
        episode::run(&scenario, &mut series)
    } else {
        episode::run(&scenario, &mut ())
    };
    if let Some(path) = &args.csv {
        write_csv(path, &series).map_err(|e| Failure::runtime(format!("cannot write {}: {e}", path.display())))?;
    }
    if let Some(dir) = &args.plot {
        cdpr_report::plot::episode_figures(dir, scenario.controller.name(), &series)
            .map_err(|e| Failure::runtime(format!("cannot draw plots in {}: {e}", dir.display())))?;
    }
    if args.json {
        print_json(&EpisodeJson::from(&outcome))?;
    } else {
        let m = &outcome.metrics;
        println!(
            "controller {}, {} steps of {} s, disturbance {}",
            scenario.controller.name(),
            outcome.steps_run,
            scenario.dt_s,
            if scenario.disturbance.is_none() { "none" } else { "on" }
        );
        println!("{:<8} {:>10} {:>12} {:>10}", "", "ITAE", "RMSE m", "MAE m");
        println!(
            "{:<8} {:>10.4} {:>12.4e} {:>10.5}",
            "overall", m.itae, m.rmse_m, m.mae_m
        );
        for (a, name) in ["x", "y", "z"].iter().enumerate() {
            let p = &m.per_axis;
            println!(
                "{:<8} {:>10.4} {:>12.4e} {:>10.5}",
                name, p.itae[a], p.rmse_m[a], p.mae_m[a]
            );
        }
        let a = &outcome.after_start;
        println!(
            "{:<8} {:>10.4} {:>12.4e} {:>10.5}   (from 1 s past the ease-in on)",
            "after start", a.itae, a.rmse_m, a.mae_m
        );
        println!("steps with a negative tension: {}", outcome.negative_tension_steps);
        let t = &outcome.tension;
        println!(
            "tensions: saturated steps {}, infeasible steps {} (largest force error {:.1} N)",
            t.saturated_steps, t.infeasible_steps, t.max_force_error_n
        );
        println!("{}", outcome.activity.line());
        println!("{}", outcome.estimate.line());
        if let Some(dir) = &args.plot {
            println!("plots: {}", dir.display());
        }
    }
    match outcome.diverged {
        Some(d) => Err(Failure::runtime(format!("the run diverged: {d}"))),
        None => Ok(()),
    }
}

fn write_csv(path: &Path, series: &[StepRecord]) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(
        w,
        "t_s,xd_m,yd_m,zd_m,x_m,y_m,z_m,ex_m,ey_m,ez_m,fx_n,fy_n,fz_n,t1_n,t2_n,t3_n,t4_n"
    )?;
    for r in series {
        write!(w, "{}", r.t_s)?;
        for v in r
            .desired_m
            .iter()
            .chain(r.position_m.iter())
            .chain(r.error_m.iter())
            .chain(r.force_n.iter())
            .chain(r.tensions_n.iter())
        {
            write!(w, ",{v}")?;
        }
        writeln!(w)?;
    }
    w.flush()
}
