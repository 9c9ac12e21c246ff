//! JSON shapes of tuner-proc's output, and the readable forms of the same figures.

use cdpr_model::episode::{Divergence, Outcome};
use serde::Serialize;

/// Per-axis metrics (x, y, z).
#[derive(Serialize)]
pub struct AxisJson {
    pub itae: [f64; 3],
    pub rmse_m: [f64; 3],
    pub mae_m: [f64; 3],
}

/// ITAE, RMSE and MAE after the start.
#[derive(Serialize)]
pub struct AfterStartJson {
    pub itae: f64,
    pub rmse_m: f64,
    pub mae_m: f64,
}

/// The metrics of one episode.
#[derive(Serialize)]
pub struct EpisodeJson {
    pub itae: f64,
    pub rmse_m: f64,
    pub mae_m: f64,
    /// ITAE, RMSE and MAE after the start (1 s past the ease-in).
    pub after_start: AfterStartJson,
    pub negative_tension_steps: u64,
    /// What the tensions did: applied negative, slack, saturated, infeasible.
    pub tension: cdpr_model::tension::TensionBooks,
    /// How much the tensions and the force moved from tick to tick, after the first second.
    pub activity: cdpr_model::activity::Activity,
    /// How far the controller's state estimate was from the truth, after the first second;
    /// left out where the controller was shown the true state (the paper's plant).
    #[serde(skip_serializing_if = "cdpr_model::estimation::EstimateError::is_exact")]
    pub estimate: cdpr_model::estimation::EstimateError,
    pub steps: u64,
    pub diverged: Option<String>,
    pub per_axis: AxisJson,
}

impl From<&Outcome> for EpisodeJson {
    fn from(o: &Outcome) -> Self {
        let m = &o.metrics;
        Self {
            itae: m.itae,
            rmse_m: m.rmse_m,
            mae_m: m.mae_m,
            after_start: AfterStartJson {
                itae: o.after_start.itae,
                rmse_m: o.after_start.rmse_m,
                mae_m: o.after_start.mae_m,
            },
            negative_tension_steps: o.negative_tension_steps,
            tension: o.tension,
            activity: o.activity,
            estimate: o.estimate,
            steps: o.steps_run,
            diverged: o.diverged.map(|d| describe(&d)),
            per_axis: AxisJson {
                itae: m.per_axis.itae,
                rmse_m: m.per_axis.rmse_m,
                mae_m: m.per_axis.mae_m,
            },
        }
    }
}

/// Why a run stopped early, in words.
pub fn describe(d: &Divergence) -> String {
    match d {
        Divergence::ErrorLimit { t_s, error_m } => {
            format!("error {error_m:.3} m passed the divergence limit at t = {t_s:.3} s")
        }
        Divergence::Law { t_s, error } => format!("control law failed at t = {t_s:.3} s: {error}"),
        Divergence::Plant { t_s } => format!("the end-effector reached an anchor at t = {t_s:.3} s"),
        Divergence::Unusable { error } => format!("the scenario's sensor cannot be built: {error}"),
    }
}

/// `value` as pretty JSON.
pub fn json<T: Serialize>(value: &T) -> Result<String, crate::Failure> {
    serde_json::to_string_pretty(value).map_err(|e| crate::Failure::runtime(format!("cannot write JSON: {e}")))
}

/// Prints `value` as pretty JSON on stdout.
pub fn print_json<T: Serialize>(value: &T) -> Result<(), crate::Failure> {
    println!("{}", json(value)?);
    Ok(())
}
