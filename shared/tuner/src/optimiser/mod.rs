//! Population optimisers over a box: the Dragonfly Algorithm (the paper's, section 6), and
//! particle swarm and differential evolution to compare it with.
//!
//! All three share one shape: a population of `agents` evaluated once per iteration, so a run
//! costs exactly `agents x iterations` evaluations. Evaluation is the caller's (a batch at a
//! time, so the caller may spread it over threads); the optimisers draw every random number
//! themselves, in a fixed order, from one seeded generator: the same seed gives the same run
//! whatever evaluates the batches. No I/O inside.
//!
//! With each batch an optimiser says which scores it needs exactly ([`Need`]): a candidate
//! worse than its agent's best can only be told apart from other such candidates by what the
//! optimiser never reads. An evaluator may then stop a run as soon as it knows the score is
//! in that range (`cdpr_tuner::tuning` does), and the optimiser decides exactly as with the
//! exact score.

mod de;
mod dragonfly;
mod pso;

pub use de::{DeSettings, differential_evolution};
pub use dragonfly::{DaSchedule, DaSettings, DaVariant, dragonfly};
pub use pso::{PsoSettings, particle_swarm};

/// The search box: `lower[d] <= x[d] <= upper[d]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Bounds {
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
}

impl Bounds {
    /// The same interval in every one of `dim` dimensions.
    pub fn uniform(dim: usize, lower: f64, upper: f64) -> Self {
        Self {
            lower: vec![lower; dim],
            upper: vec![upper; dim],
        }
    }

    pub fn dim(&self) -> usize {
        self.lower.len()
    }

    fn clamp(&self, x: &mut [f64]) {
        for ((v, &lo), &hi) in x.iter_mut().zip(&self.lower).zip(&self.upper) {
            *v = v.clamp(lo, hi);
        }
    }
}

/// Which scores of a candidate an optimiser needs exactly: a score inside `[below, above]`
/// it treats as any other there, so the evaluator may give any value in that range instead of
/// it (a bound it knows before the run has ended).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Need {
    pub below: f64,
    pub above: f64,
}

impl Need {
    /// Every score exactly (the range is empty).
    pub const EXACT: Need = Need {
        below: f64::INFINITY,
        above: f64::NEG_INFINITY,
    };

    /// Exactly below `below`; above it, any value that is.
    pub fn below(below: f64) -> Self {
        Self {
            below,
            above: f64::INFINITY,
        }
    }

    /// Whether no score may be given otherwise (the range is empty, or no score is in it).
    pub fn is_exact(&self) -> bool {
        self.below > self.above || self.below == f64::INFINITY || self.above == f64::NEG_INFINITY
    }

    /// Whether `score` is in the range where any value in it will do.
    pub fn indifferent_to(&self, score: f64) -> bool {
        score >= self.below && score <= self.above
    }
}

/// Evaluates a batch of positions (each `dim` long) into `fitness` (lower is better): the
/// score of `xs[i]`, or, where that score is in `needs[i]`'s range, any value in it.
pub type BatchEvaluator<'a> = dyn FnMut(&[Vec<f64>], &[Need], &mut [f64]) + 'a;

/// Reported after every iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// 1-based.
    pub iteration: usize,
    pub iterations: usize,
    pub best: f64,
    pub evaluations: u64,
}

/// What a run found.
#[derive(Debug, Clone, PartialEq)]
pub struct RunResult {
    pub best: f64,
    pub best_position: Vec<f64>,
    pub evaluations: u64,
    /// Best objective so far after each iteration.
    pub curve: Vec<f64>,
}

/// Keeps the best-so-far and the convergence curve.
struct Tracker {
    best: f64,
    best_position: Vec<f64>,
    evaluations: u64,
    curve: Vec<f64>,
}

impl Tracker {
    fn new(dim: usize, iterations: usize) -> Self {
        Self {
            best: f64::INFINITY,
            best_position: vec![0.0; dim],
            evaluations: 0,
            curve: Vec::with_capacity(iterations),
        }
    }

    fn offer(&mut self, x: &[f64], f: f64) {
        if f < self.best {
            self.best = f;
            self.best_position.copy_from_slice(x);
        }
    }

    fn end_iteration(&mut self, iteration: usize, iterations: usize, on_iteration: &mut dyn FnMut(&Progress)) {
        self.curve.push(self.best);
        on_iteration(&Progress {
            iteration,
            iterations,
            best: self.best,
            evaluations: self.evaluations,
        });
    }

    fn finish(self) -> RunResult {
        RunResult {
            best: self.best,
            best_position: self.best_position,
            evaluations: self.evaluations,
            curve: self.curve,
        }
    }
}

/// Uniform random positions inside the box.
fn random_population(rng: &mut impl rand::Rng, bounds: &Bounds, agents: usize) -> Vec<Vec<f64>> {
    (0..agents)
        .map(|_| {
            bounds
                .lower
                .iter()
                .zip(&bounds.upper)
                .map(|(&lo, &hi)| lo + (hi - lo) * rng.random::<f64>())
                .collect()
        })
        .collect()
}

/// The sphere function `sum x_d^2`, the standard first test of an optimiser.
pub fn sphere(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum()
}

/// A sequential batch evaluator from a per-position objective (every score exact).
pub fn sequential(f: impl Fn(&[f64]) -> f64) -> impl FnMut(&[Vec<f64>], &[Need], &mut [f64]) {
    move |xs, _, out| {
        for (x, o) in xs.iter().zip(out.iter_mut()) {
            *o = f(x);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An evaluator that gives the nearest end of the range instead of every score the
    /// optimiser said it does not need exactly (and counts how often it did).
    fn lazy<'a>(
        f: impl Fn(&[f64]) -> f64 + 'a,
        lazied: &'a mut u64,
    ) -> impl FnMut(&[Vec<f64>], &[Need], &mut [f64]) + 'a {
        move |xs, needs, out| {
            for ((x, need), o) in xs.iter().zip(needs).zip(out.iter_mut()) {
                let score = f(x);
                *o = if need.indifferent_to(score) {
                    *lazied += 1;
                    if need.above.is_finite() && need.above - score < score - need.below {
                        need.above
                    } else {
                        need.below
                    }
                } else {
                    score
                };
            }
        }
    }

    #[test]
    fn every_optimiser_runs_the_same_on_scores_it_said_it_does_not_need() {
        // Rastrigin's function: many local minima, so agents keep finding worse places.
        let rastrigin = |x: &[f64]| {
            x.iter()
                .map(|v| v * v - 10.0 * (std::f64::consts::TAU * v).cos() + 10.0)
                .sum::<f64>()
        };
        let bounds = Bounds::uniform(4, -5.12, 5.12);
        type Run = fn(u64, &Bounds, &mut BatchEvaluator) -> RunResult;
        fn da(variant: DaVariant, seed: u64, bounds: &Bounds, eval: &mut BatchEvaluator) -> RunResult {
            let settings = DaSettings {
                agents: 20,
                iterations: 40,
                seed,
                schedule: DaSchedule::default(),
                variant,
            };
            dragonfly(&settings, bounds, eval, &mut |_| {})
        }
        let optimisers: [(&str, Run); 4] = [
            ("DA", |seed, b, e| da(DaVariant::Faithful, seed, b, e)),
            ("greedy DA", |seed, b, e| da(DaVariant::Greedy, seed, b, e)),
            ("PSO", |seed, b, e| {
                let s = PsoSettings {
                    agents: 20,
                    iterations: 40,
                    seed,
                };
                particle_swarm(&s, b, e, &mut |_| {})
            }),
            ("DE", |seed, b, e| {
                let s = DeSettings {
                    agents: 20,
                    iterations: 40,
                    seed,
                };
                differential_evolution(&s, b, e, &mut |_| {})
            }),
        ];
        for (name, optimise) in optimisers {
            let mut lazied = 0;
            for seed in 0..5 {
                let exact = optimise(seed, &bounds, &mut sequential(rastrigin));
                let given = optimise(seed, &bounds, &mut lazy(rastrigin, &mut lazied));
                assert_eq!(given, exact, "{name}, seed {seed}");
            }
            // Most candidates of such a run are no better than their agent's best.
            assert!(lazied > 5 * 20 * 40 / 4, "{name}: only {lazied} scores not needed");
        }
    }
}
