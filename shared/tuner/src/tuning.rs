//! The tuning problem of the paper (section 6, Fig. 4): what the optimiser minimises.
//!
//! Phase 1 tunes the twelve fuzzy PID gains (Kp, Ki, Kd, Ko per axis; 120 agents, 250
//! iterations, bounds [0.1, 100]) on the fuzzy PID alone; phase 2 tunes the sliding-surface
//! slope c (3 values; 30 agents, 50 iterations, bounds [0.001, 10]) of the robust fuzzy PID
//! with the phase-1 gains fixed and Ks = 7 N. The objective is ITAE by default; the case
//! (disturbance off, as the paper's phase results, or on), the metric and a penalty per step
//! with a negative tension are settings. A run that diverges scores above every run that
//! does not, the earlier the worse.

use crate::in_turn::chunks_in_turn;
use crate::lane_order::LaneOrder;
use crate::optimiser::{Bounds, Need};
use cdpr_model::Vec3;
use cdpr_model::batch::{self, Ending, Partial};
use cdpr_model::episode::{self, Reference, Summary};
use cdpr_model::gains::{Envelope, Gains};
use cdpr_model::paper::Case;
use cdpr_model::realism::Realism;
use cdpr_model::scenario::Scenario;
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

/// The optimiser's seed of the `i`-th phase a tuning runs (0 for the first) from the tuning's
/// one seed: each phase its own stream (`tuner-proc tune --seed`, Python's `cdpr.tune`).
pub fn phase_seed(seed: u64, i: usize) -> u64 {
    seed.wrapping_mul(0x9E37_79B9_7F4A_7C15).wrapping_add(i as u64)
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
            // Groups of `batch::group_size`: no wider than half of `batch::LANES` (AVX2 runs
            // whole ones as two halves; on AVX-512, 16 lanes and 32 took the same time per
            // episode), so more pieces to share among the threads (the realistic full budget's
            // 600 episodes an iteration made 19 whole groups: 10 on one thread, 9 on the
            // other), and narrower where that idles fewer lanes at no cost per lane. Each
            // thread takes the next group as it comes free.
            chunks_in_turn(&episodes, batch::group_size(&self.scenario, per), |_, group| {
                batch::run(group, &self.reference)
            })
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

    /// The scores of the candidates `xs` into `out` as the optimisers' contract has them
    /// ([`crate::optimiser::BatchEvaluator`]): [`Objective::score_all`]'s, except where the
    /// runs show before their end that a candidate's score is in `needs[i]`'s range. Its runs
    /// are then cut ([`batch::run_with_cutoff`]) and it gets a lower bound of its score, which
    /// is in that range. A candidate's realisations run in one lane group where they fit,
    /// so that all of them bound its score; nothing depends on the number of threads.
    /// The candidates take their lanes in `order`'s order, which then learns from this
    /// batch's runs: it changes no exact score, nor a cut one whose runs share one group (a
    /// candidate with more realisations than a group holds is bounded by each group apart, so
    /// its cut score, a value in its range all the same, depends on how its runs fall into
    /// groups, that is on its place in the order). Returns how many candidates were cut short.
    pub fn score_all_within(&self, xs: &[Vec<f64>], needs: &[Need], order: &mut LaneOrder, out: &mut [f64]) -> usize {
        debug_assert_eq!(xs.len(), needs.len());
        debug_assert_eq!(xs.len(), out.len());
        // The bounds hold for penalties of zero or more (what `tune` accepts).
        let s = &self.settings;
        let penalties = [s.negative_tension_penalty, s.saturation_penalty, s.activity_penalty];
        if !batch::supports(&self.scenario) || needs.iter().all(Need::is_exact) || !penalties.iter().all(|p| *p >= 0.0)
        {
            self.score_all(xs, out);
            return 0;
        }
        let per = self.realisations.len().max(1);
        let group = batch::group_size(&self.scenario, per);
        // The candidates in lane order: `ranked[i]` is the i-th to take lanes.
        let ranked = order.order(xs.len());
        let needs: Vec<Need> = ranked.iter().map(|&c| needs[c]).collect();
        let episodes: Vec<Scenario> = ranked.iter().flat_map(|&c| self.episodes_for(&xs[c])).collect();
        // The groups in turn, longest-lived first: the last to start are the shortest.
        let endings: Vec<Ending> = chunks_in_turn(&episodes, group, |g, chunk| {
            let cutoff = |first: usize, lanes: &[Option<Ending>], stop: &mut [bool]| {
                self.cut(g * group + first, lanes, &needs, stop)
            };
            batch::run_with_cutoff(chunk, &self.reference, &cutoff)
        });
        let mut cut = 0;
        let mut steps = vec![0; xs.len()];
        for (&c, runs) in ranked.iter().zip(endings.chunks(per)) {
            let ran: Option<Vec<Summary>> = runs
                .iter()
                .map(|e| match e {
                    Ending::Ran(s) => Some(*s),
                    Ending::Cut(_) => None,
                })
                .collect();
            out[c] = match ran {
                Some(ran) => self.mean_score(&ran),
                None => {
                    cut += 1;
                    self.mean(runs.iter().map(|e| self.lower(e)).sum())
                }
            };
            steps[c] = runs.iter().map(Ending::steps_run).max().unwrap_or(0);
        }
        order.learn(steps);
        cut
    }

    /// The cutoff of a lane group whose first lane is episode `first`: a candidate's runs are
    /// cut where its score is known to be in its need's range, from below (what its runs
    /// have counted) and from above (what they could still count).
    fn cut(&self, first: usize, lanes: &[Option<Ending>], needs: &[Need], stop: &mut [bool]) {
        let per = self.realisations.len().max(1);
        let end = first + lanes.len();
        for (c, need) in needs.iter().enumerate().take(end.div_ceil(per)).skip(first / per) {
            let (from, to) = ((c * per).max(first) - first, ((c + 1) * per).min(end) - first);
            // Runs in another group, or handed back to the scalar path, count nothing yet and
            // could still count anything.
            let whole = c * per >= first && (c + 1) * per <= end;
            let mut running = false;
            let mut lower = 0.0;
            let mut upper = if whole { 0.0 } else { f64::INFINITY };
            for lane in &lanes[from..to] {
                match lane {
                    Some(e) => {
                        running |= matches!(e, Ending::Cut(_));
                        lower += self.lower(e);
                        upper += self.upper(e);
                    }
                    None => upper = f64::INFINITY,
                }
            }
            let (lower, upper) = (self.mean(lower), self.mean(upper));
            if running && need.indifferent_to(lower) && need.indifferent_to(upper) {
                stop[from..to].fill(true);
            }
        }
    }

    /// A lower bound of the score of a run (its score if it ran its course): what its books
    /// have counted cannot shrink, and a run that diverges later scores [`DIVERGED_SCORE`] or
    /// more. The score's own sums, in its order, with the activity left out.
    fn lower(&self, ending: &Ending) -> f64 {
        let steps = self.scenario.steps;
        let p: &Partial = match ending {
            Ending::Ran(s) => return self.settings.score(s, steps),
            Ending::Cut(p) => p,
        };
        let s = &p.summary;
        let value = match self.settings.metric {
            Metric::Itae => s.itae,
            Metric::Rmse => (p.sum_sq_m2 / steps.max(1) as f64).sqrt(),
            Metric::Mae => s.mae_m,
        };
        let counted = value
            + self.settings.negative_tension_penalty * s.negative_tension_steps as f64
            + self.settings.saturation_penalty * s.saturated_steps as f64 / steps.max(1) as f64;
        counted.min(DIVERGED_SCORE)
    }

    /// An upper bound of the score of a run (its score if it ran its course): a run that
    /// diverges later misses fewer steps than one that diverged now, and one that does not
    /// never passes the divergence limit ([`Objective::converging_bound`]).
    fn upper(&self, ending: &Ending) -> f64 {
        let steps = self.scenario.steps;
        let p = match ending {
            Ending::Ran(s) => return self.settings.score(s, steps),
            Ending::Cut(p) => p,
        };
        let diverging = Summary {
            diverged: true,
            ..p.summary
        };
        self.settings.score(&diverging, steps).max(self.converging_bound())
    }

    /// Above the score of any run that does not diverge: every error it books is within the
    /// divergence limit, so its ITAE (the norm of a sum of `t_k dt |e_k|` per axis, at most
    /// the sum of their norms) is at most the limit times `sum t_k dt`, the RMSE and the MAE
    /// at most the limit; at most every step is penalised. Infinite with an activity penalty
    /// (the activity has no such bound). A margin of 1e-6 covers rounding.
    fn converging_bound(&self) -> f64 {
        let s = &self.scenario;
        if self.settings.activity_penalty > 0.0 {
            return f64::INFINITY;
        }
        let limit = s.divergence_limit_m;
        let weights = s.dt_s * s.dt_s * (s.steps * s.steps.saturating_sub(1) / 2) as f64;
        let metric = match self.settings.metric {
            Metric::Itae => limit * weights,
            Metric::Rmse | Metric::Mae => limit,
        };
        (metric + self.settings.negative_tension_penalty * s.steps as f64 + self.settings.saturation_penalty)
            * (1.0 + 1e-6)
    }

    /// The mean of a sum over a candidate's runs (summed in their order) as
    /// [`Objective::mean_score`] takes it: divided by the realisations, the one run's value
    /// without them.
    fn mean(&self, total: f64) -> f64 {
        if self.realisations.is_empty() {
            return total;
        }
        total / self.realisations.len() as f64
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

    fn pool(threads: usize) -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool")
    }

    /// `n` candidates drawn uniformly in the phase's box.
    fn random_candidates(rng: &mut impl rand::Rng, phase: Phase, n: usize) -> Vec<Vec<f64>> {
        let bounds = phase.paper_bounds();
        (0..n)
            .map(|_| {
                (0..phase.dim())
                    .map(|d| rng.random_range(bounds.lower[d]..bounds.upper[d]))
                    .collect()
            })
            .collect()
    }

    #[test]
    fn the_paper_gains_score_their_own_fuzzy_pid_itae_in_phase_1() {
        let o = Objective::new(Phase::FuzzyGains, &base(), Gains::paper(), ObjectiveSettings::default());
        let direct = episode::run(&Case::FuzzyPid.scenario(&base()), &mut ());
        assert_eq!(o.score(&Phase::FuzzyGains.vector(&Gains::paper())), direct.metrics.itae);
    }

    #[test]
    fn the_batched_scores_are_the_scalar_ones_whatever_the_threads() {
        use rand::SeedableRng;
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
            // More candidates than a lane group: a full group and a padded one.
            let xs = random_candidates(&mut rng, phase, cdpr_model::batch::LANES + 3);
            let scalar: Vec<f64> = xs.iter().map(|x| o.score(x)).collect();
            assert!(scalar.iter().any(|&v| v < 1.0), "{scalar:?}");
            for threads in [1, 2] {
                let pool = pool(threads);
                let mut batched = vec![0.0; xs.len()];
                pool.install(|| o.score_all(&xs, &mut batched));
                assert_eq!(batched, scalar, "{phase:?}, {threads} threads");
            }
        }
    }

    /// The contract the optimisers rely on: a score outside its need's range is exact; one
    /// inside may be cut short, and is then a value in the range and no more than the score.
    /// Needs as the faithful DA makes them: below the first quartile of the candidates, and
    /// either no enemy to beat or one that diverged half way; on both plants, with 1 and 2
    /// threads, and with more realisations than a lane group holds (each candidate's runs in
    /// two groups); in the candidates' order, in a learnt one and in a rotated one.
    #[test]
    fn scores_the_optimiser_needs_are_exact_and_the_rest_are_bounds_in_their_range() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let realistic = base().realistic();
        let half = cdpr_model::batch::HALF;
        for (phase, scenario, realisations, candidates) in [
            (Phase::FuzzyGains, base(), 0, half + 5),
            // Realisations (payloads) on the paper's plant: narrow groups of whole candidates.
            (Phase::SlidingSlope, base(), 6, 5),
            (Phase::SlidingSlope, realistic, 5, half + 5),
            (Phase::FuzzyGains, realistic, half as u32 + 1, 6),
        ] {
            let settings = ObjectiveSettings {
                disturbed: true,
                saturation_penalty: 1.0,
                realisations,
                ..Default::default()
            };
            let o = Objective::new(phase, &scenario, Gains::paper(), settings);
            let xs = random_candidates(&mut rng, phase, candidates);
            let mut exact = vec![0.0; xs.len()];
            o.score_all(&xs, &mut exact);
            let mut sorted = exact.clone();
            sorted.sort_by(f64::total_cmp);
            let quartile = sorted[sorted.len() / 4];
            let median = sorted[sorted.len() / 2];
            let enemy = DIVERGED_SCORE * 1.5;
            // Needs that differ from one candidate to the next, so that a need given to the
            // wrong candidate shows.
            let needs: Vec<Need> = (0..xs.len())
                .map(|i| Need {
                    below: if i % 2 == 0 { quartile } else { median },
                    above: if i % 3 == 0 { f64::INFINITY } else { enemy },
                })
                .collect();
            let mut first: std::collections::HashMap<Order, Vec<f64>> = Default::default();
            // On each pool: in the candidates' order, in the order learnt from that run
            // (longest-lived first), and rotated by one. Every order gives the same scores
            // where a candidate's runs share one group; where they span two, a cut score (a
            // bound in the range) depends on how its runs fall into groups, so only the
            // thread count must not change it.
            #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
            enum Order {
                Given,
                Learnt,
                Rotated,
            }
            let spans_groups =
                realisations as usize > cdpr_model::batch::group_size(&o.scenario, realisations as usize);
            let n = xs.len();
            let mut learnt = LaneOrder::default();
            let mut rotated = LaneOrder::default();
            // Candidate 1 first, then 2, ..., and 0 last.
            rotated.learn((0..n).map(|c| (n - (c + n - 1) % n) as u64).collect());
            assert_eq!(rotated.order(n)[..2], [1, 2]);
            for (threads, order) in [1, 2]
                .into_iter()
                .flat_map(|t| [(t, Order::Given), (t, Order::Learnt), (t, Order::Rotated)])
            {
                let pool = pool(threads);
                let mut got = vec![0.0; xs.len()];
                let mut given = LaneOrder::default();
                let lane_order = match order {
                    Order::Given => &mut given,
                    Order::Learnt => &mut learnt,
                    Order::Rotated => &mut rotated.clone(),
                };
                pool.install(|| o.score_all_within(&xs, &needs, lane_order, &mut got));
                if order == Order::Given {
                    learnt = given;
                }
                for (i, ((g, e), need)) in got.iter().zip(&exact).zip(&needs).enumerate() {
                    if need.indifferent_to(*e) {
                        assert!(
                            need.indifferent_to(*g) && g <= e,
                            "{phase:?} {i}: {g} for {e}, {need:?}"
                        );
                    } else {
                        assert_eq!(g, e, "{phase:?} {i}: {need:?}");
                    }
                }
                let cut = got.iter().zip(&exact).filter(|(g, e)| g != e).count();
                assert!(
                    cut >= xs.len() / 4 && cut > 0,
                    "{phase:?}: {cut} of {} cut, scores {exact:?}",
                    xs.len()
                );
                let key = if spans_groups { order } else { Order::Given };
                assert_eq!(
                    *first.entry(key).or_insert_with(|| got.clone()),
                    got,
                    "{phase:?}, {threads} threads, {order:?} order"
                );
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
