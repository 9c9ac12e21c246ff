//! What a loop's publish costs: `send_copy` (what every loop publisher calls) against a sample
//! loaned and written in place (`loan_uninit`, then the payload's fields through
//! `payload_mut`), for the two samples of the 1 kHz path; each sample is taken back by a
//! subscriber in the same iteration, so the queue never fills. Criterion's medians
//! (`cargo bench -p cdpr-ipc --bench copies`); docs/ipc.md quotes them.

use cdpr_ipc::samples::{StateSample, TensionSample};
use cdpr_ipc::services::{self, Service, Topic};
use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, Criterion, black_box, criterion_group, criterion_main};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::ZeroCopySend;

fn state(tick: u64) -> StateSample {
    StateSample {
        tick,
        scheduled_ns: tick,
        sent_ns: tick,
        flags: 0,
        t_s: tick as f64 * 1e-3,
        period_s: 1e-3,
        position_m: [2.6, 2.0, 1.5],
        velocity_m_s: [0.0; 3],
        cable_lengths_m: [3.1, 3.2, 3.3, 3.4],
        cable_rates_m_s: [0.0; 4],
    }
}

fn tension(tick: u64) -> TensionSample {
    TensionSample {
        tick,
        state_sent_ns: tick,
        received_ns: tick,
        sent_ns: tick,
        gains_version: 1,
        status: 0,
        states_missed: 0,
        tensions_n: [20.0, 30.0, 30.0, 20.0],
        force_n: [0.0, 0.0, 49.05],
        force_error_n: 0.0,
        estimated_position_m: [2.6, 2.0, 1.5],
        estimated_velocity_m_s: [0.0; 3],
    }
}

fn benches(c: &mut Criterion) {
    let rig = format!("bench-copies-{}", std::process::id());
    let node = services::node("bench-copies").expect("node");
    let state_pub = services::publisher::<StateSample>(&node, &rig, Topic::State).expect("publisher");
    let state_sub = services::subscriber::<StateSample>(&node, &rig, Topic::State).expect("subscriber");
    let tension_pub = services::publisher::<TensionSample>(&node, &rig, Topic::Tension).expect("publisher");
    let tension_sub = services::subscriber::<TensionSample>(&node, &rig, Topic::Tension).expect("subscriber");
    use iceoryx2::port::update_connections::UpdateConnections;
    state_pub.update_connections().expect("connections");
    tension_pub.update_connections().expect("connections");

    let mut group = c.benchmark_group("publish_and_take");
    pair(&mut group, "state", &state_pub, &state_sub, state);
    pair(&mut group, "tension", &tension_pub, &tension_sub, tension);
    group.finish();
}

/// `send_copy` and a loan written in place for one sample type, each published and taken.
fn pair<T: Copy + std::fmt::Debug + ZeroCopySend>(
    group: &mut BenchmarkGroup<'_, WallTime>,
    name: &str,
    publisher: &Publisher<Service, T, ()>,
    subscriber: &Subscriber<Service, T, ()>,
    make: fn(u64) -> T,
) {
    let mut k = 0u64;
    group.bench_function(format!("{name}_send_copy"), |b| {
        b.iter(|| {
            k += 1;
            publisher.send_copy(black_box(make(k))).expect("send");
            black_box(subscriber.receive().expect("receive").is_some())
        })
    });
    group.bench_function(format!("{name}_loan_in_place"), |b| {
        b.iter(|| {
            k += 1;
            let mut sample = publisher.loan_uninit().expect("loan");
            sample.payload_mut().write(black_box(make(k)));
            // SAFETY: the payload was written whole just above.
            let sample = unsafe { sample.assume_init() };
            sample.send().expect("send");
            black_box(subscriber.receive().expect("receive").is_some())
        })
    });
}

criterion_group!(copies, benches);
criterion_main!(copies);
