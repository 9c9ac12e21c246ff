//! The tuning problem of the paper (section 6, Fig. 4): what the optimiser minimises.
//!
//! Phase 1 tunes the twelve fuzzy PID gains (Kp, Ki, Kd, Ko per axis; 120 agents, 250
//! iterations, bounds [0.1, 100]) on the fuzzy PID alone; phase 2 tunes the sliding-surface
//! slope c (3 values; 30 agents, 50 iterations, bounds [0.001, 10]) of the robust fuzzy PID
//! with the phase-1 gains fixed and Ks = 7 N. The objective is ITAE by default; the case
//! (disturbance off, as the paper's phase results, or on), the metric and a penalty per step
//! with a negative tension are settings. A run that diverges scores above every run that
//! does not, the earlier the worse.

use crate::optimiser::Bounds;
use cdpr_model::Vec3;
use cdpr_model::batch;
use cdpr_model::episode::{self, Reference, Scenario, Summary};
use cdpr_model::gains::{Envelope, Gains};
use cdpr_model::paper::Case;
use cdpr_model::realism::Realism;
use rayon::prelude::*;

/// Which tracking metric is minimised.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Metric {
    #[default]
    Itae,
    Rmse,
    Mae,
}

/// How a candidate is scored.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectiveSettings {
    pub metric: Metric,
    /// Run with the scenario's disturbance (the paper's if it has none) or without.
    pub disturbed: bool,
    /// Added per step in which any commanded tension is negative.
    pub negative_tension_penalty: f64,
    /// Added times the share of steps with a commanded tension at its upper limit.
    pub saturation_penalty: f64,
    /// Added times the busiest cable's commanded tension activity (total variation per
    /// second after the settling time, `cdpr_model::activity`), in kN/s.
    pub activity_penalty: f64,
    /// Seeded realisations of the scenario's realism (sensor noise, payload within +-20%)
    /// each candidate is scored on, the scores averaged; 0: the scenario as it is.
    pub realisations: u32,
}

impl Default for ObjectiveSettings {
    fn default() -> Self {
        Self {
            metric: Metric::Itae,
            disturbed: false,
            negative_tension_penalty: 0.0,
            saturation_penalty: 0.0,
            activity_penalty: 0.0,
            realisations: 0,
        }
    }
}

/// Score of a diverged run: above any sane metric, growing with the steps it missed.
pub const DIVERGED_SCORE: f64 = 1e3;

impl ObjectiveSettings {
    /// The score of one run of a scenario with `steps` steps (lower is better), from what
    /// it [`Summary`] says.
    pub fn score(&self, run: &Summary, steps: u64) -> f64 {
        if run.diverged {
            let missed = 1.0 - run.steps_run as f64 / steps.max(1) as f64;
            return DIVERGED_SCORE * (1.0 + missed);
        }
        let value = match self.metric {
            Metric::Itae => run.itae,
            Metric::Rmse => run.rmse_m,
            Metric::Mae => run.mae_m,
        };
        value
            + self.negative_tension_penalty * run.negative_tension_steps as f64
            + self.saturation_penalty * run.saturated_steps as f64 / steps.max(1) as f64
            + self.activity_penalty * run.commanded_activity_n_s * 1e-3
    }
}

/// One of the paper's two tuning phases.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// The twelve fuzzy PID gains, on the fuzzy PID.
    FuzzyGains,
    /// The sliding slope c, on the robust fuzzy PID with the other gains fixed.
    SlidingSlope,
}

impl Phase {
    pub fn dim(self) -> usize {
        match self {
            Phase::FuzzyGains => 12,
            Phase::SlidingSlope => 3,
        }
    }

    /// The paper's search box.
    pub fn paper_bounds(self) -> Bounds {
        match self {
            Phase::FuzzyGains => Bounds::uniform(12, Envelope::FUZZY_GAINS.0, Envelope::FUZZY_GAINS.1),
            Phase::SlidingSlope => Bounds::uniform(3, Envelope::SLIDING_SLOPE.0, Envelope::SLIDING_SLOPE.1),
        }
    }

    /// The paper's (agents, iterations).
    pub fn paper_budget(self) -> (usize, usize) {
        match self {
            Phase::FuzzyGains => (120, 250),
            Phase::SlidingSlope => (30, 50),
        }
    }

    /// `base` with the candidate `x` put in.
    pub fn gains(self, base: &Gains, x: &[f64]) -> Gains {
        match self {
            Phase::FuzzyGains => {
                let mut v = [0.0; 12];
                v.copy_from_slice(&x[..12]);
                base.with_fuzzy_vector(&v)
            }
            Phase::SlidingSlope => Gains {
                c: Vec3::new(x[0], x[1], x[2]),
                ..*base
            },
        }
    }

    /// The candidate vector of `g` for this phase.
    pub fn vector(self, g: &Gains) -> Vec<f64> {
        match self {
            Phase::FuzzyGains => g.fuzzy_vector().to_vec(),
            Phase::SlidingSlope => g.c.as_slice().to_vec(),
        }
    }

    /// The paper's case this phase runs on.
    pub fn case(self, disturbed: bool) -> Case {
        match (self, disturbed) {
            (Phase::FuzzyGains, false) => Case::FuzzyPid,
            (Phase::FuzzyGains, true) => Case::FuzzyPidDisturbed,
            (Phase::SlidingSlope, false) => Case::RobustFuzzyPid,
            (Phase::SlidingSlope, true) => Case::RobustFuzzyPidDisturbed,
        }
    }
}

/// A phase's objective: scenario, fixed gains and scoring.
#[derive(Debug, Clone, PartialEq)]
pub struct Objective {
    pub phase: Phase,
    /// The scenario of the phase's case; its gains are replaced by each candidate.
    pub scenario: Scenario,
    /// Gains the candidate does not set.
    pub fixed: Gains,
    pub settings: ObjectiveSettings,
    /// The scenario's waypoints and disturbances, computed once for every candidate.
    reference: Reference,
    /// The realisations each candidate runs on (none: the scenario's own realism only).
    realisations: Vec<Realism>,
}

impl Objective {
    pub fn new(phase: Phase, base: &Scenario, fixed: Gains, settings: ObjectiveSettings) -> Self {
        let scenario = phase.case(settings.disturbed).scenario(base);
        let realisations: Vec<Realism> = (0..settings.realisations)
            .map(|i| scenario.realism.realisation(i))
            .collect();
        let noise = if realisations.is_empty() {
            vec![scenario.realism]
        } else {
            realisations.clone()
        };
        Self {
            phase,
            reference: Reference::new(&scenario).with_noise(&noise),
            realisations,
            scenario,
            fixed,
            settings,
        }
    }

    /// The score of candidate `x` (lower is better): the mean over the realisations. The
    /// scalar reference of [`Objective::score_all`].
    pub fn score(&self, x: &[f64]) -> f64 {
        let runs: Vec<Summary> = self
            .episodes_for(x)
            .iter()
            .map(|s| episode::run_from(s, &self.reference).summary())
            .collect();
        self.mean_score(&runs)
    }

    /// The scores of the candidates `xs` into `out`, exactly [`Objective::score`] of each: their
    /// episodes run in SIMD lanes (`cdpr_model::batch`), lane groups spread over the threads of
    /// the current rayon pool. Every episode's result is its own whatever it shares a group
    /// with, so the scores do not depend on the number of threads.
    pub fn score_all(&self, xs: &[Vec<f64>], out: &mut [f64]) {
        debug_assert_eq!(xs.len(), out.len());
        let per = self.realisations.len().max(1);
        let episodes: Vec<Scenario> = xs.iter().flat_map(|x| self.episodes_for(x)).collect();
        let runs: Vec<Summary> = if batch::supports(&self.scenario) {
            // Half lane groups: as fast per lane as whole ones (AVX2 runs whole ones as two
            // halves; on AVX-512, 16 lanes and 32 took the same time per episode), and twice
            // as many pieces to share among the threads (the realistic full budget's 600
            // episodes an iteration made 19 whole groups: 10 on one thread, 9 on the other).
            episodes
                .par_chunks(batch::HALF)
                .flat_map_iter(|group| batch::run(group, &self.reference))
                .collect()
        } else {
            // What the lanes do not cover runs one episode per task.
            episodes
                .par_iter()
                .map(|s| episode::run_from(s, &self.reference).summary())
                .collect()
        };
        for (o, runs) in out.iter_mut().zip(runs.chunks(per)) {
            *o = self.mean_score(runs);
        }
    }

    /// The episodes candidate `x` is scored on: one per realisation (the scenario itself
    /// without realisations).
    fn episodes_for(&self, x: &[f64]) -> Vec<Scenario> {
        let s = self.scenario_for(x);
        if self.realisations.is_empty() {
            return vec![s];
        }
        self.realisations
            .iter()
            .map(|&realism| Scenario { realism, ..s })
            .collect()
    }

    /// The mean score of a candidate's runs (summed in order, then divided: the one score
    /// without realisations).
    fn mean_score(&self, runs: &[Summary]) -> f64 {
        let steps = self.scenario.steps;
        if self.realisations.is_empty() {
            return self.settings.score(&runs[0], steps);
        }
        let total: f64 = runs.iter().map(|r| self.settings.score(r, steps)).sum();
        total / self.realisations.len() as f64
    }

    /// The scenario that candidate `x` is scored on.
    pub fn scenario_for(&self, x: &[f64]) -> Scenario {
        let gains = self.phase.gains(&self.fixed, x);
        Scenario {
            controller: self.scenario.controller.with_gains(gains),
            ..self.scenario
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's setup (the defaults are the realistic one).
    fn base() -> Scenario {
        Scenario::paper()
    }

    #[test]
    fn the_paper_gains_score_their_own_fuzzy_pid_itae_in_phase_1() {
        let o = Objective::new(Phase::FuzzyGains, &base(), Gains::paper(), ObjectiveSettings::default());
        let direct = episode::run(&Case::FuzzyPid.scenario(&base()), &mut ());
        assert_eq!(o.score(&Phase::FuzzyGains.vector(&Gains::paper())), direct.metrics.itae);
    }

    #[test]
    fn the_batched_scores_are_the_scalar_ones_whatever_the_threads() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let realistic = base().realistic();
        for (phase, scenario, realisations) in [(Phase::FuzzyGains, base(), 0), (Phase::SlidingSlope, realistic, 3)] {
            let settings = ObjectiveSettings {
                metric: Metric::Rmse,
                disturbed: true,
                saturation_penalty: 0.01,
                activity_penalty: 0.001,
                realisations,
                ..Default::default()
            };
            let o = Objective::new(phase, &scenario, Gains::paper(), settings);
            let bounds = phase.paper_bounds();
            // More candidates than a lane group: a full group and a padded one.
            let xs: Vec<Vec<f64>> = (0..cdpr_model::batch::LANES + 3)
                .map(|_| {
                    (0..phase.dim())
                        .map(|d| rng.random_range(bounds.lower[d]..bounds.upper[d]))
                        .collect()
                })
                .collect();
            let scalar: Vec<f64> = xs.iter().map(|x| o.score(x)).collect();
            assert!(scalar.iter().any(|&v| v < 1.0), "{scalar:?}");
            for threads in [1, 2] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .expect("pool");
                let mut batched = vec![0.0; xs.len()];
                pool.install(|| o.score_all(&xs, &mut batched));
                assert_eq!(batched, scalar, "{phase:?}, {threads} threads");
            }
        }
    }

    #[test]
    fn phase_2_changes_only_c() {
        let x = [1.0, 2.0, 3.0];
        let g = Phase::SlidingSlope.gains(&Gains::paper(), &x);
        assert_eq!(g.c, Vec3::new(1.0, 2.0, 3.0));
        assert_eq!(
            Gains {
                c: Gains::paper().c,
                ..g
            },
            Gains::paper()
        );
    }

    #[test]
    fn a_diverging_candidate_scores_worse_than_any_converging_one() {
        let o = Objective::new(Phase::FuzzyGains, &base(), Gains::paper(), ObjectiveSettings::default());
        // Tiny output gains cannot hold the weight: the end-effector falls away.
        let mut x = Phase::FuzzyGains.vector(&Gains::paper());
        x[9..12].copy_from_slice(&[0.1, 0.1, 0.1]);
        let s = o.score(&x);
        assert!(s > DIVERGED_SCORE, "score {s}");
        assert!(o.score(&Phase::FuzzyGains.vector(&Gains::paper())) < 1.0);
    }

    #[test]
    fn the_negative_tension_penalty_counts_steps() {
        let settings = ObjectiveSettings {
            negative_tension_penalty: 0.5,
            ..Default::default()
        };
        let o = Objective::new(Phase::FuzzyGains, &base(), Gains::paper(), settings);
        let x = Phase::FuzzyGains.vector(&Gains::paper());
        let out = episode::run(&o.scenario_for(&x), &mut ());
        assert!(out.negative_tension_steps > 0);
        assert_eq!(o.score(&x), out.metrics.itae + 0.5 * out.negative_tension_steps as f64);
    }

    #[test]
    fn the_activity_penalty_counts_the_busiest_cables_kilonewtons_per_second() {
        let settings = ObjectiveSettings {
            activity_penalty: 0.1,
            ..Default::default()
        };
        let o = Objective::new(Phase::SlidingSlope, &base(), Gains::paper(), settings);
        let x = Phase::SlidingSlope.vector(&Gains::paper());
        let out = episode::run(&o.scenario_for(&x), &mut ());
        let busiest = out.activity.commanded.max_total_variation_n_s();
        assert!(busiest > 100.0, "the paper's sliding term chatters: {busiest} N/s");
        assert_eq!(o.score(&x), out.metrics.itae + 0.1 * busiest * 1e-3);
    }
}
