//! Differential evolution, DE/rand/1/bin (F = 0.5, CR = 0.9), for comparison. The first
//! iteration evaluates the initial population, each later one a trial per agent.

use super::{BatchEvaluator, Bounds, Need, Progress, RunResult, Tracker, random_population};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeSettings {
    pub agents: usize,
    pub iterations: usize,
    pub seed: u64,
}

pub fn differential_evolution(
    settings: &DeSettings,
    bounds: &Bounds,
    evaluate: &mut BatchEvaluator,
    on_iteration: &mut dyn FnMut(&Progress),
) -> RunResult {
    const F: f64 = 0.5;
    const CR: f64 = 0.9;
    let (n, t, dim) = (settings.agents, settings.iterations, bounds.dim());
    let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
    let mut x = random_population(&mut rng, bounds, n);
    let mut fx = vec![0.0; n];
    let mut tracker = Tracker::new(dim, t);
    let mut trial_f = vec![0.0; n];
    for k in 1..=t {
        if k == 1 {
            evaluate(&x, &vec![Need::EXACT; n], &mut fx);
            for i in 0..n {
                tracker.offer(&x[i], fx[i]);
            }
        } else {
            let trials: Vec<Vec<f64>> = (0..n)
                .map(|i| {
                    let pick = |rng: &mut ChaCha8Rng, not: &[usize]| loop {
                        let j = rng.random_range(0..n);
                        if !not.contains(&j) {
                            break j;
                        }
                    };
                    let a = pick(&mut rng, &[i]);
                    let b = pick(&mut rng, &[i, a]);
                    let c = pick(&mut rng, &[i, a, b]);
                    let forced = rng.random_range(0..dim);
                    let mut y = x[i].clone();
                    for d in 0..dim {
                        if d == forced || rng.random::<f64>() < CR {
                            y[d] = x[a][d] + F * (x[b][d] - x[c][d]);
                        }
                    }
                    bounds.clamp(&mut y);
                    y
                })
                .collect();
            // A trial worse than its target is dropped, whatever it scored (the best so far is
            // no worse than the target); one as good replaces it.
            let needs: Vec<Need> = fx.iter().map(|f| Need::below(f.next_up())).collect();
            evaluate(&trials, &needs, &mut trial_f);
            for i in 0..n {
                tracker.offer(&trials[i], trial_f[i]);
                if trial_f[i] <= fx[i] {
                    x[i] = trials[i].clone();
                    fx[i] = trial_f[i];
                }
            }
        }
        tracker.evaluations += n as u64;
        tracker.end_iteration(k, t, on_iteration);
    }
    tracker.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optimiser::{sequential, sphere};

    #[test]
    fn de_solves_the_10d_sphere_with_the_stated_budget() {
        let s = DeSettings {
            agents: 30,
            iterations: 500,
            seed: 1,
        };
        let r = differential_evolution(
            &s,
            &Bounds::uniform(10, -100.0, 100.0),
            &mut sequential(sphere),
            &mut |_| {},
        );
        assert_eq!(r.evaluations, 15_000);
        assert!(r.best < 1e-3, "best {}", r.best);
    }
}
