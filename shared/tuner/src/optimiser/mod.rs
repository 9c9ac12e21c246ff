//! Population optimisers over a box: the Dragonfly Algorithm (the paper's, section 6), and
//! particle swarm and differential evolution to compare it with.
//!
//! All three share one shape: a population of `agents` evaluated once per iteration, so a run
//! costs exactly `agents x iterations` evaluations. Evaluation is the caller's (a batch at a
//! time, so the caller may spread it over threads); the optimisers draw every random number
//! themselves, in a fixed order, from one seeded generator: the same seed gives the same run
//! whatever evaluates the batches. No I/O inside.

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

/// Evaluates a batch of positions (each `dim` long) into `fitness` (lower is better).
pub type BatchEvaluator<'a> = dyn FnMut(&[Vec<f64>], &mut [f64]) + 'a;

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

/// A sequential batch evaluator from a per-position objective.
pub fn sequential(f: impl Fn(&[f64]) -> f64) -> impl FnMut(&[Vec<f64>], &mut [f64]) {
    move |xs, out| {
        for (x, o) in xs.iter().zip(out.iter_mut()) {
            *o = f(x);
        }
    }
}
