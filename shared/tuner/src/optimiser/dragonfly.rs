//! The Dragonfly Algorithm (paper section 6, eqs 28-36; Mirjalili 2016, the paper's ref [26]).
//!
//! Each dragonfly has a position `X` and a step `dX`. Per iteration k of T (1-based):
//! all agents are evaluated; food is the best position found so far and the enemy the worst
//! (inside the box); then each agent finds its neighbours (agents within the radius `r` in
//! every dimension), and
//! - separation `S = sum (X - X_j)` (eq 29), alignment `A` = mean neighbour step (eq 30; the
//!   reference code averages the neighbours' steps, the paper prints their positions),
//!   cohesion `C = mean X_j - X` (eq 31), food `F = X+ - X` (eq 32), enemy `E = X- + X` (eq 33);
//! - with food in reach: `dX = s S + a A + c C + f F + e E + w dX` (eq 28), clamped to
//!   `(ub - lb)/10`, `X += dX` (eq 34);
//! - food out of reach, two or more neighbours: `dX = w dX + rand A + rand C + rand S`, per
//!   dimension, clamped; `X += dX`;
//! - food out of reach and at most one neighbour: a Levy flight `X += Levy(dim) X` (eqs 35-36,
//!   Mantegna's method with `beta = 1.5`), `dX = 0`;
//! - positions are clamped to the box.
//!
//! Where the paper is silent or misprinted this follows the reference code DA.m:
//! - Table 2's schedules have sign slips: the inertia weight falls, `w = 0.9 - 0.5 k/T`; the
//!   swarm factor is `0.1 - 0.2 k/T`, clipped at 0, with `s, a, c = 2 rand factor`,
//!   `e = factor`, `f = 2 rand` (one draw each per iteration); the radius grows,
//!   `r = (ub - lb)/4 + 2 (ub - lb) k/T`.
//! - Neighbours differ from the agent in every dimension; the swarm terms need at least two.
//! - The initial steps are random positions in the box (as DA.m initialises them).
//! - Eq 36's `(s - 1)!` is the Gamma function of Mantegna's sigma.
//!
//! [`DaVariant::Greedy`] is our improvement, kept apart from the faithful algorithm: an agent
//! whose new position evaluates worse than its previous one goes back to it.

use super::{BatchEvaluator, Bounds, Need, Progress, RunResult, Tracker, random_population};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// The parameter schedules over iterations (DA.m's values by default).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DaSchedule {
    pub inertia_start: f64,
    pub inertia_end: f64,
    /// Swarm factor at k = 0 and its fall over the run: `start - fall k/T`, clipped at 0.
    pub factor_start: f64,
    pub factor_fall: f64,
    /// Radius `(ub - lb) (base + growth k/T)`.
    pub radius_base: f64,
    pub radius_growth: f64,
    /// Step clamp as a fraction of `ub - lb`.
    pub max_step_fraction: f64,
}

impl Default for DaSchedule {
    fn default() -> Self {
        Self {
            inertia_start: 0.9,
            inertia_end: 0.4,
            factor_start: 0.1,
            factor_fall: 0.2,
            radius_base: 0.25,
            radius_growth: 2.0,
            max_step_fraction: 0.1,
        }
    }
}

impl DaSchedule {
    /// Inertia weight at iteration `k` of `t`.
    pub fn inertia(&self, k: usize, t: usize) -> f64 {
        self.inertia_start - (self.inertia_start - self.inertia_end) * k as f64 / t as f64
    }

    /// Separation/alignment/cohesion/enemy factor at iteration `k` of `t`.
    pub fn factor(&self, k: usize, t: usize) -> f64 {
        (self.factor_start - self.factor_fall * k as f64 / t as f64).max(0.0)
    }

    /// Neighbourhood radius in a dimension of width `width` at iteration `k` of `t`.
    pub fn radius(&self, width: f64, k: usize, t: usize) -> f64 {
        width * (self.radius_base + self.radius_growth * k as f64 / t as f64)
    }
}

/// The faithful algorithm, or with greedy selection.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DaVariant {
    #[default]
    Faithful,
    Greedy,
}

/// Size, length, seed and schedules of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DaSettings {
    pub agents: usize,
    pub iterations: usize,
    pub seed: u64,
    pub schedule: DaSchedule,
    pub variant: DaVariant,
}

/// Mantegna's sigma for `beta = 1.5`: `(G(1+b) sin(pi b/2) / (G((1+b)/2) b 2^((b-1)/2)))^(1/b)`.
fn levy_sigma() -> f64 {
    const BETA: f64 = 1.5;
    const GAMMA_2_5: f64 = 1.329_340_388_179_137; // G(2.5)
    const GAMMA_1_25: f64 = 0.906_402_477_055_477; // G(1.25)
    ((GAMMA_2_5 * (std::f64::consts::PI * BETA / 2.0).sin()) / (GAMMA_1_25 * BETA * 2f64.powf((BETA - 1.0) / 2.0)))
        .powf(1.0 / BETA)
}

/// What the scores of positions `x` are read for: the faithful algorithm reads a score to find
/// a new food (below the best so far) or a new enemy (above the worst, for a position inside
/// the box); the greedy variant sends an agent that got worse back to where it was, so it
/// reads a score only if it is no worse than the agent's last.
fn needs(
    variant: DaVariant,
    x: &[Vec<f64>],
    bounds: &Bounds,
    food: f64,
    enemy: f64,
    previous: Option<&(Vec<Vec<f64>>, Vec<f64>)>,
) -> Vec<Need> {
    match (variant, previous) {
        (DaVariant::Greedy, Some((_, last))) => last.iter().map(|f| Need::below(f.next_up())).collect(),
        (DaVariant::Greedy, None) => vec![Need::EXACT; x.len()],
        (DaVariant::Faithful, _) => x
            .iter()
            .map(|xi| Need {
                below: food,
                above: if inside(xi, bounds) { enemy } else { f64::INFINITY },
            })
            .collect(),
    }
}

/// Strictly inside the box, where a position may be the enemy.
fn inside(x: &[f64], bounds: &Bounds) -> bool {
    x.iter()
        .zip(&bounds.lower)
        .zip(&bounds.upper)
        .all(|((v, l), u)| v > l && v < u)
}

/// Runs the Dragonfly Algorithm; `evaluate` scores batches, `on_iteration` sees progress.
pub fn dragonfly(
    settings: &DaSettings,
    bounds: &Bounds,
    evaluate: &mut BatchEvaluator,
    on_iteration: &mut dyn FnMut(&Progress),
) -> RunResult {
    let (n, t, dim) = (settings.agents, settings.iterations, bounds.dim());
    let sch = &settings.schedule;
    let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
    let width: Vec<f64> = bounds.lower.iter().zip(&bounds.upper).map(|(l, u)| u - l).collect();
    let max_step: Vec<f64> = width.iter().map(|w| w * sch.max_step_fraction).collect();
    let sigma = levy_sigma();

    let mut x = random_population(&mut rng, bounds, n);
    let mut dx = random_population(&mut rng, bounds, n);
    let mut fitness = vec![0.0; n];
    let mut previous: Option<(Vec<Vec<f64>>, Vec<f64>)> = None;
    let mut enemy = (f64::NEG_INFINITY, vec![0.0; dim]);
    let mut tracker = Tracker::new(dim, t);
    let mut r = vec![0.0; dim];

    for k in 1..=t {
        for (rd, w) in r.iter_mut().zip(&width) {
            *rd = sch.radius(*w, k, t);
        }
        let weights = Weights::draw(sch, k, t, &mut rng);

        let needs = needs(settings.variant, &x, bounds, tracker.best, enemy.0, previous.as_ref());
        evaluate(&x, &needs, &mut fitness);
        tracker.evaluations += n as u64;
        if let (DaVariant::Greedy, Some(previous)) = (settings.variant, &previous) {
            go_back_where_worse(&mut x, &mut dx, &mut fitness, previous);
        }
        for i in 0..n {
            tracker.offer(&x[i], fitness[i]);
            if fitness[i] > enemy.0 && inside(&x[i], bounds) {
                enemy = (fitness[i], x[i].clone());
            }
        }
        if settings.variant == DaVariant::Greedy {
            previous = Some((x.clone(), fitness.clone()));
        }
        let food = tracker.best_position.clone();
        let within = |a: &[f64], b: &[f64]| a.iter().zip(b).zip(&r).all(|((p, q), rd)| (p - q).abs() <= *rd);

        // Agents move one after another: an agent's neighbours are where they are now, those
        // before it moved already in this iteration.
        for i in 0..n {
            let neighbours = Neighbours::of(&x[i], &x, &dx, &r);
            let terms = neighbours.terms(x[i].clone(), &dx[i]);
            let food_near = within(&terms.position, &food);
            let enemy_near = within(&terms.position, &enemy.1);
            wrap_into_the_box(&mut x[i], &mut dx[i], bounds, &mut rng);
            if food_near {
                let enemy = enemy_near.then_some(enemy.1.as_slice());
                towards_food(&mut x[i], &mut dx[i], &terms, &weights, &food, enemy, &max_step);
            } else if neighbours.swarm() {
                with_the_swarm(&mut x[i], &mut dx[i], &terms, weights.inertia, &max_step, &mut rng);
            } else {
                levy_flight(&mut x[i], &mut dx[i], sigma, &mut rng);
            }
            bounds.clamp(&mut x[i]);
        }
        tracker.end_iteration(k, t, on_iteration);
    }
    tracker.finish()
}

/// One iteration's weights of eq 28's terms (DA.m's draws, one each, in this order).
struct Weights {
    separation: f64,
    alignment: f64,
    cohesion: f64,
    food: f64,
    enemy: f64,
    inertia: f64,
}

impl Weights {
    /// The weights of iteration `k` of `t`: `s, a, c = 2 rand factor`, `f = 2 rand`,
    /// `e = factor`, the inertia weight `w`.
    fn draw(sch: &DaSchedule, k: usize, t: usize, rng: &mut ChaCha8Rng) -> Self {
        let inertia = sch.inertia(k, t);
        let factor = sch.factor(k, t);
        Self {
            separation: 2.0 * rng.random::<f64>() * factor,
            alignment: 2.0 * rng.random::<f64>() * factor,
            cohesion: 2.0 * rng.random::<f64>() * factor,
            food: 2.0 * rng.random::<f64>(),
            enemy: factor,
            inertia,
        }
    }
}

/// Greedy selection: an agent whose new position scored worse than its last one (or NaN) goes
/// back to the last one, with its score, and stops.
fn go_back_where_worse(
    x: &mut [Vec<f64>],
    dx: &mut [Vec<f64>],
    fitness: &mut [f64],
    (px, pf): &(Vec<Vec<f64>>, Vec<f64>),
) {
    for i in 0..x.len() {
        if fitness[i].is_nan() || fitness[i] > pf[i] {
            x[i].copy_from_slice(&px[i]);
            fitness[i] = pf[i];
            dx[i].iter_mut().for_each(|v| *v = 0.0);
        }
    }
}

/// An agent's neighbours: the agents within the radius `r` of it in every dimension and
/// different from it in every dimension, counted, their positions and steps summed.
struct Neighbours {
    count: usize,
    sum_x: Vec<f64>,
    sum_dx: Vec<f64>,
}

/// Separation (eq 29), alignment (eq 30) and cohesion (eq 31) of one agent, and the position
/// they were found at (before the agent moves).
struct SwarmTerms {
    position: Vec<f64>,
    separation: Vec<f64>,
    alignment: Vec<f64>,
    cohesion: Vec<f64>,
}

impl Neighbours {
    /// The neighbours of the agent at `xi` among the agents at `x` with steps `dx`.
    fn of(xi: &[f64], x: &[Vec<f64>], dx: &[Vec<f64>], r: &[f64]) -> Self {
        let dim = xi.len();
        let mut count = 0usize;
        let mut sum_x = vec![0.0; dim];
        let mut sum_dx = vec![0.0; dim];
        for (xj, dxj) in x.iter().zip(dx) {
            let near = xi.iter().zip(xj).zip(r).all(|((p, q), rd)| {
                let d = (p - q).abs();
                d <= *rd && d != 0.0
            });
            if near {
                count += 1;
                for d in 0..dim {
                    sum_x[d] += xj[d];
                    sum_dx[d] += dxj[d];
                }
            }
        }
        Self { count, sum_x, sum_dx }
    }

    /// Whether there are enough neighbours for the swarm terms (two).
    fn swarm(&self) -> bool {
        self.count > 1
    }

    /// The swarm terms of the agent at `xi` with step `dxi`: `S = sum (X - X_j)`, `A` the
    /// neighbours' mean step and `C = mean X_j - X`; without a swarm none, and `A` the agent's
    /// own step.
    fn terms(&self, xi: Vec<f64>, dxi: &[f64]) -> SwarmTerms {
        let (swarm, count, dim) = (self.swarm(), self.count, xi.len());
        SwarmTerms {
            separation: (0..dim)
                .map(|d| {
                    if swarm {
                        count as f64 * xi[d] - self.sum_x[d]
                    } else {
                        0.0
                    }
                })
                .collect(),
            alignment: (0..dim)
                .map(|d| if swarm { self.sum_dx[d] / count as f64 } else { dxi[d] })
                .collect(),
            cohesion: (0..dim)
                .map(|d| {
                    if swarm {
                        self.sum_x[d] / count as f64 - xi[d]
                    } else {
                        0.0
                    }
                })
                .collect(),
            position: xi,
        }
    }
}

/// DA.m wraps an agent outside the box to the opposite bound with a random step.
fn wrap_into_the_box(xi: &mut [f64], dxi: &mut [f64], bounds: &Bounds, rng: &mut ChaCha8Rng) {
    for d in 0..xi.len() {
        if xi[d] > bounds.upper[d] {
            xi[d] = bounds.lower[d];
            dxi[d] = rng.random();
        } else if xi[d] < bounds.lower[d] {
            xi[d] = bounds.upper[d];
            dxi[d] = rng.random();
        }
    }
}

/// Food in reach: `dX = s S + a A + c C + f F + e E + w dX` (eq 28, `F` and `E` from the
/// position the terms were found at, before the agent was wrapped into the box; `E` only with
/// the enemy in reach), clamped to `max_step`, and `X += dX` (eq 34).
fn towards_food(
    xi: &mut [f64],
    dxi: &mut [f64],
    terms: &SwarmTerms,
    weights: &Weights,
    food: &[f64],
    enemy: Option<&[f64]>,
    max_step: &[f64],
) {
    for d in 0..xi.len() {
        let f_term = food[d] - terms.position[d];
        let e_term = match enemy {
            Some(enemy) => enemy[d] + terms.position[d],
            None => 0.0,
        };
        let v = weights.alignment * terms.alignment[d]
            + weights.cohesion * terms.cohesion[d]
            + weights.separation * terms.separation[d]
            + weights.food * f_term
            + weights.enemy * e_term
            + weights.inertia * dxi[d];
        dxi[d] = v.clamp(-max_step[d], max_step[d]);
        xi[d] += dxi[d];
    }
}

/// Food out of reach, two or more neighbours: `dX = w dX + rand A + rand C + rand S` per
/// dimension, clamped to `max_step`; `X += dX`.
fn with_the_swarm(
    xi: &mut [f64],
    dxi: &mut [f64],
    terms: &SwarmTerms,
    inertia: f64,
    max_step: &[f64],
    rng: &mut ChaCha8Rng,
) {
    for d in 0..xi.len() {
        let v = inertia * dxi[d]
            + rng.random::<f64>() * terms.alignment[d]
            + rng.random::<f64>() * terms.cohesion[d]
            + rng.random::<f64>() * terms.separation[d];
        dxi[d] = v.clamp(-max_step[d], max_step[d]);
        xi[d] += dxi[d];
    }
}

/// Food out of reach and at most one neighbour: a Levy flight `X += Levy(dim) X` (eqs 35-36,
/// Mantegna's method with sigma `sigma`), `dX = 0`.
fn levy_flight(xi: &mut [f64], dxi: &mut [f64], sigma: f64, rng: &mut ChaCha8Rng) {
    for d in 0..xi.len() {
        let u: f64 = rng.sample::<f64, _>(StandardNormal) * sigma;
        let v: f64 = rng.sample(StandardNormal);
        let levy = 0.01 * u / v.abs().powf(1.0 / 1.5);
        xi[d] += levy * xi[d];
        dxi[d] = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optimiser::{sequential, sphere};

    fn run(dim: usize, agents: usize, iterations: usize, seed: u64, variant: DaVariant) -> RunResult {
        let settings = DaSettings {
            agents,
            iterations,
            seed,
            schedule: DaSchedule::default(),
            variant,
        };
        dragonfly(
            &settings,
            &Bounds::uniform(dim, -100.0, 100.0),
            &mut sequential(sphere),
            &mut |_| {},
        )
    }

    fn median(mut v: Vec<f64>) -> f64 {
        v.sort_by(f64::total_cmp);
        cdpr_model::metrics::quantile(&v, 0.5)
    }

    #[test]
    fn schedules_follow_the_reference_code() {
        let s = DaSchedule::default();
        assert!((s.inertia(0, 250) - 0.9).abs() < 1e-15);
        assert!((s.inertia(125, 250) - 0.65).abs() < 1e-15);
        assert!((s.inertia(250, 250) - 0.4).abs() < 1e-15);
        assert!((s.factor(0, 50) - 0.1).abs() < 1e-15);
        assert!((s.factor(10, 50) - 0.06).abs() < 1e-15);
        assert_eq!(s.factor(25, 50), 0.0);
        assert_eq!(s.factor(40, 50), 0.0);
        assert!((s.radius(99.9, 0, 250) - 24.975).abs() < 1e-12);
        assert!((s.radius(99.9, 125, 250) - 124.875).abs() < 1e-12);
        assert!((s.radius(99.9, 250, 250) - 224.775).abs() < 1e-12);
    }

    #[test]
    fn mantegna_sigma_for_beta_one_and_a_half() {
        // The value DA.m's Levy() computes with MATLAB's gamma().
        assert!((levy_sigma() - 0.696_574_502_557_4).abs() < 1e-9, "{}", levy_sigma());
    }

    #[test]
    fn a_run_costs_agents_times_iterations_evaluations() {
        let mut calls = 0u64;
        let mut eval = |xs: &[Vec<f64>], _: &[Need], out: &mut [f64]| {
            calls += xs.len() as u64;
            for (x, o) in xs.iter().zip(out.iter_mut()) {
                *o = sphere(x);
            }
        };
        let settings = DaSettings {
            agents: 17,
            iterations: 23,
            seed: 1,
            schedule: DaSchedule::default(),
            variant: DaVariant::Faithful,
        };
        let r = dragonfly(&settings, &Bounds::uniform(5, -10.0, 10.0), &mut eval, &mut |_| {});
        assert_eq!(calls, 17 * 23);
        assert_eq!(r.evaluations, 17 * 23);
        assert_eq!(r.curve.len(), 23);
    }

    #[test]
    fn the_best_so_far_never_gets_worse() {
        for variant in [DaVariant::Faithful, DaVariant::Greedy] {
            let r = run(10, 20, 100, 7, variant);
            assert!(r.curve.windows(2).all(|w| w[1] <= w[0]), "{variant:?}");
            assert_eq!(r.best, *r.curve.last().expect("iterations"));
            assert_eq!(sphere(&r.best_position), r.best);
        }
    }

    #[test]
    fn seeded_runs_repeat_exactly_and_seeds_differ() {
        let a = run(10, 20, 50, 42, DaVariant::Faithful);
        assert_eq!(a, run(10, 20, 50, 42, DaVariant::Faithful));
        assert_ne!(a.best_position, run(10, 20, 50, 43, DaVariant::Faithful).best_position);
    }

    #[test]
    fn positions_stay_inside_the_bounds() {
        let bounds = Bounds::uniform(4, 0.1, 100.0);
        let mut eval = |xs: &[Vec<f64>], _: &[Need], out: &mut [f64]| {
            for (x, o) in xs.iter().zip(out.iter_mut()) {
                assert!(x.iter().all(|v| (0.1..=100.0).contains(v)), "{x:?}");
                *o = x.iter().map(|v| (v - 3.0).powi(2)).sum();
            }
        };
        let settings = DaSettings {
            agents: 30,
            iterations: 60,
            seed: 3,
            schedule: DaSchedule::default(),
            variant: DaVariant::Faithful,
        };
        dragonfly(&settings, &bounds, &mut eval, &mut |_| {});
    }

    #[test]
    fn on_the_30d_sphere_the_faithful_da_reaches_what_the_reference_reaches() {
        let bests: Vec<f64> = (0..10)
            .map(|seed| run(30, 30, 500, seed, DaVariant::Faithful).best)
            .collect();
        let m = median(bests.clone());
        assert!((500.0..=6000.0).contains(&m), "median best {m}, runs {bests:?}");
    }

    #[test]
    fn on_the_10d_sphere_the_faithful_da_gets_below_50() {
        let bests: Vec<f64> = (0..10)
            .map(|seed| run(10, 30, 500, seed, DaVariant::Faithful).best)
            .collect();
        let m = median(bests.clone());
        assert!(m < 50.0, "median best {m}, runs {bests:?}");
    }
}
