//! Speed of the simulation: one 20 s episode of the paper's robust fuzzy PID with the paper's
//! disturbance on the paper's plant and on the realistic one (the defaults); the tuner's path,
//! one episode at a time and a lane group in SIMD lanes (`tuner_path`, per episode: criterion's
//! throughput); one controller step.

use cdpr_model::Vec3;
use cdpr_model::controller::{ControlInput, Controller};
use cdpr_model::{batch, episode};
use criterion::{Criterion, black_box, criterion_group, criterion_main};

fn benches(c: &mut Criterion) {
    let scenario = episode::Scenario::paper();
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
    }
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

criterion_group!(name = episode_benches; config = Criterion::default().sample_size(50); targets = benches);
criterion_main!(episode_benches);
