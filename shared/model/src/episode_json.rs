//! An episode's outcome in the shape the tools print it: `tuner-proc evaluate --json` and the
//! Python module's `cdpr.evaluate` serialise this one struct, so the two say the same.

use crate::episode::Outcome;
use serde::Serialize;

/// Per-axis metrics (x, y, z).
#[derive(Debug, Serialize)]
pub struct AxisJson {
    pub itae: [f64; 3],
    pub rmse_m: [f64; 3],
    pub mae_m: [f64; 3],
}

/// ITAE, RMSE and MAE after the start.
#[derive(Debug, Serialize)]
pub struct AfterStartJson {
    pub itae: f64,
    pub rmse_m: f64,
    pub mae_m: f64,
}

/// The metrics of one episode.
#[derive(Debug, Serialize)]
pub struct EpisodeJson {
    pub itae: f64,
    pub rmse_m: f64,
    pub mae_m: f64,
    /// ITAE, RMSE and MAE after the start (1 s past the ease-in).
    pub after_start: AfterStartJson,
    pub negative_tension_steps: u64,
    /// What the tensions did: applied negative, slack, saturated, infeasible.
    pub tension: crate::tension::TensionBooks,
    /// How much the tensions and the force moved from tick to tick, after the first second.
    pub activity: crate::activity::Activity,
    /// How far the controller's state estimate was from the truth, after the first second;
    /// left out where the controller was shown the true state (the paper's plant).
    #[serde(skip_serializing_if = "crate::estimation::EstimateError::is_exact")]
    pub estimate: crate::estimation::EstimateError,
    pub steps: u64,
    /// Why the run stopped early, in words (`Divergence`'s `Display`).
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
            diverged: o.diverged.map(|d| d.to_string()),
            per_axis: AxisJson {
                itae: m.per_axis.itae,
                rmse_m: m.per_axis.rmse_m,
                mae_m: m.per_axis.mae_m,
            },
        }
    }
}
