//! Speed of the simulation: one 20 s episode of the paper's robust fuzzy PID with the paper's
//! disturbance on the paper's plant and on the realistic one (the defaults); the tuner's path,
//! one episode at a time, a whole lane group and a narrow one in SIMD lanes (`tuner_path`, per
//! episode: criterion's throughput); the closest tensions on infeasible problems; one controller step.

use cdpr_model::controller::{ControlInput, Controller};
use cdpr_model::kinematics::{Frame, Jacobian};
use cdpr_model::scenario::Scenario;
use cdpr_model::{Vec3, Vec4, tension};
use cdpr_model::{batch, episode};
use criterion::{Criterion, black_box, criterion_group, criterion_main};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn benches(c: &mut Criterion) {
    let scenario = Scenario::paper();
    c.bench_function("episode_20s_robust_fuzzy_pid_disturbed", |b| {
        b.iter(|| episode::run(black_box(&scenario), &mut ()))
    });
    // The defaults: the realistic plant (encoders and forward kinematics, winches, delay).
    let realistic = scenario.realistic();
    c.bench_function("episode_20s_realistic", |b| {
        b.iter(|| episode::run(black_box(&realistic), &mut ()))
    });

    // The tuner's path: the waypoints and disturbances from a table made once per scenario.
    let reference = episode::Reference::new(&scenario);
    c.bench_function("episode_from_table", |b| {
        b.iter(|| episode::run_from(black_box(&scenario), &reference))
    });
    let realistic_reference = episode::Reference::new(&realistic);
    c.bench_function("episode_from_table_realistic", |b| {
        b.iter(|| episode::run_from(black_box(&realistic), &realistic_reference))
    });

    // The tuner's path in SIMD lanes: one lane group of episodes at a time, per episode.
    let mut group = c.benchmark_group("tuner_path");
    group.throughput(criterion::Throughput::Elements(batch::LANES as u64));
    for (name, s) in [("paper", scenario), ("realistic", realistic)] {
        let reference = episode::Reference::new(&s).with_noise(&[s.realism]);
        let scenarios = vec![s; batch::LANES];
        group.bench_function(format!("{name}_scalar_x{}", batch::LANES), |b| {
            b.iter(|| {
                scenarios
                    .iter()
                    .map(|s| episode::run_from(black_box(s), &reference).summary().itae)
                    .sum::<f64>()
            })
        });
        group.bench_function(format!("{name}_lanes_x{}", batch::LANES), |b| {
            b.iter(|| batch::run(black_box(&scenarios), &reference))
        });
        // The tuner's widths (`batch::group_size`): a half group (a plant read with encoders)
        // and a narrow one (without).
        for width in [batch::HALF, batch::NARROW] {
            let part = vec![s; width];
            group.throughput(criterion::Throughput::Elements(width as u64));
            group.bench_function(format!("{name}_lanes_x{width}"), |b| {
                b.iter(|| batch::run(black_box(&part), &reference))
            });
        }
        group.throughput(criterion::Throughput::Elements(batch::LANES as u64));
    }
    group.finish();

    // The closest tensions where none are feasible, on seeded random problems: positions in
    // the workspace, forces from 1 N to 10 kN, rate-limited boxes (what a bad candidate asks).
    let problems = infeasible_problems(256);
    let mut group = c.benchmark_group("tension");
    group.throughput(criterion::Throughput::Elements(problems.len() as u64));
    group.bench_function(format!("closest_x{}", problems.len()), |b| {
        b.iter(|| {
            problems
                .iter()
                .map(|(j, f, lo, hi)| tension::closest(black_box(j), f, lo, hi)[0])
                .sum::<f64>()
        })
    });
    group.finish();

    let mut law = scenario.law();
    let p = Vec3::new(2.601, 2.002, 1.499);
    let v = Vec3::new(0.001, 0.25, -0.002);
    let mut t = 0.0;
    c.bench_function("control_law_step", |b| {
        b.iter(|| {
            t += 1e-3;
            law.step(black_box(t), black_box(&p), black_box(&v), 1e-3)
        })
    });

    let mut controller = scenario.controller.build();
    let input = ControlInput {
        error_m: Vec3::new(1e-3, -2e-3, 5e-4),
        error_rate_m_s: Vec3::new(0.01, 0.0, -0.02),
    };
    c.bench_function("controller_force", |b| {
        b.iter(|| controller.force(black_box(&input), 1e-3))
    });
}

/// `n` problems of `tension::closest` that the feasible distribution cannot solve.
fn infeasible_problems(n: usize) -> Vec<(Jacobian, Vec3, Vec4, Vec4)> {
    let frame = Frame::paper();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let p = Vec3::new(
            rng.random_range(0.2..3.8),
            rng.random_range(0.2..3.8),
            rng.random_range(0.2..2.7),
        );
        let Some(j) = frame.jacobian(&p) else { continue };
        let scale = 10f64.powf(rng.random_range(0.0..4.0));
        let f = Vec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        ) * scale;
        let last = Vec4::from_fn(|_, _| rng.random_range(1.0..150.0));
        let (lo, hi) = (last.map(|t| (t - 20.0).max(1.0)), last.map(|t| (t + 20.0).min(150.0)));
        if tension::rate_limited(&j, &f, 1.0, 150.0, 20.0, Some(&last)).is_some_and(|t| t.force_error_n > 0.0) {
            out.push((j, f, lo, hi));
        }
    }
    out
}

criterion_group!(name = episode_benches; config = Criterion::default().sample_size(50); targets = benches);
criterion_main!(episode_benches);
