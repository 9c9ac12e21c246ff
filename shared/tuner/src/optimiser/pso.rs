//! Particle swarm optimisation (global best, constriction weights of Clerc and Kennedy:
//! inertia 0.7298, c1 = c2 = 1.49618; velocities clamped to 20% of the box), for comparison.

use super::{BatchEvaluator, Bounds, Need, Progress, RunResult, Tracker, random_population};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PsoSettings {
    pub agents: usize,
    pub iterations: usize,
    pub seed: u64,
}

pub fn particle_swarm(
    settings: &PsoSettings,
    bounds: &Bounds,
    evaluate: &mut BatchEvaluator,
    on_iteration: &mut dyn FnMut(&Progress),
) -> RunResult {
    const W: f64 = 0.7298;
    const C: f64 = 1.49618;
    let (n, t, dim) = (settings.agents, settings.iterations, bounds.dim());
    let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
    let vmax: Vec<f64> = bounds
        .lower
        .iter()
        .zip(&bounds.upper)
        .map(|(l, u)| 0.2 * (u - l))
        .collect();
    let mut x = random_population(&mut rng, bounds, n);
    let mut v: Vec<Vec<f64>> = (0..n)
        .map(|_| (0..dim).map(|d| vmax[d] * (2.0 * rng.random::<f64>() - 1.0)).collect())
        .collect();
    let mut personal = x.clone();
    let mut personal_f = vec![f64::INFINITY; n];
    let mut fitness = vec![0.0; n];
    let mut tracker = Tracker::new(dim, t);
    let mut needs = vec![Need::EXACT; n];
    for k in 1..=t {
        // A score no better than the particle's best changes nothing (the swarm's best is
        // no worse than it).
        for (need, &best) in needs.iter_mut().zip(&personal_f) {
            *need = Need::below(best);
        }
        evaluate(&x, &needs, &mut fitness);
        tracker.evaluations += n as u64;
        for i in 0..n {
            if fitness[i] < personal_f[i] {
                personal_f[i] = fitness[i];
                personal[i].copy_from_slice(&x[i]);
            }
            tracker.offer(&x[i], fitness[i]);
        }
        let g = tracker.best_position.clone();
        for i in 0..n {
            for d in 0..dim {
                let (r1, r2): (f64, f64) = (rng.random(), rng.random());
                let vel = W * v[i][d] + C * r1 * (personal[i][d] - x[i][d]) + C * r2 * (g[d] - x[i][d]);
                v[i][d] = vel.clamp(-vmax[d], vmax[d]);
                x[i][d] += v[i][d];
            }
            bounds.clamp(&mut x[i]);
        }
        tracker.end_iteration(k, t, on_iteration);
    }
    tracker.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optimiser::{sequential, sphere};

    #[test]
    fn pso_solves_the_10d_sphere_with_the_stated_budget() {
        let s = PsoSettings {
            agents: 30,
            iterations: 300,
            seed: 1,
        };
        let r = particle_swarm(
            &s,
            &Bounds::uniform(10, -100.0, 100.0),
            &mut sequential(sphere),
            &mut |_| {},
        );
        assert_eq!(r.evaluations, 9000);
        assert!(r.best < 1e-3, "best {}", r.best);
    }
}
