//! The bare iceoryx2 round trip the rig is measured against: the rig's sample sizes
//! (StateSample out, TensionSample back) and wake-up mode (event notification, listener
//! wait), with no rig logic around them, at the rig's period. Run by
//! `scripts/bare-roundtrip.sh`; prints percentiles in microseconds.
//!
//! `bare_roundtrip [seconds] [period_us] [hgrm_file|-] [event|spin]` starts an echo copy of
//! itself and pings it; with a file, also writes the round trip there as an .hgrm percentile
//! distribution. `spin`: both ends poll their subscriber and nobody notifies (the echo polls
//! for the whole run): the transport's lower bound, not what the rig does.

use cdpr_ipc::samples::{StateSample, TensionSample};
use cdpr_ipc::services::{self, Topic};
use cdpr_latency::{Stage, StageHistograms};
use cdpr_rig::clock::{monotonic_ns, sleep_until_ns};
use std::time::Duration;

fn zero_state(tick: u64, sent_ns: u64) -> StateSample {
    StateSample {
        tick,
        scheduled_ns: 0,
        sent_ns,
        flags: 0,
        t_s: 0.0,
        period_s: 0.0,
        position_m: [0.0; 3],
        velocity_m_s: [0.0; 3],
        cable_lengths_m: [0.0; 4],
        cable_rates_m_s: [0.0; 4],
    }
}

fn echo(rig: &str, spin: bool) -> Result<(), Box<dyn std::error::Error>> {
    let node = services::node("bare-echo")?;
    let sub = services::subscriber::<StateSample>(&node, rig, Topic::State)?;
    let listener = services::listener(&node, rig, Topic::State)?;
    let publisher = services::publisher::<TensionSample>(&node, rig, Topic::Tension)?;
    let notifier = services::notifier(&node, rig, Topic::Tension)?;
    loop {
        if spin {
            while !sub.has_samples()? {
                std::hint::spin_loop();
            }
        } else {
            let _ = listener.timed_wait(|_| {}, Duration::from_millis(100));
        }
        while let Some(s) = sub.receive()? {
            let st = *s.payload();
            if st.flags != 0 {
                return Ok(());
            }
            publisher.send_copy(TensionSample {
                tick: st.tick,
                state_sent_ns: st.sent_ns,
                received_ns: 0,
                sent_ns: 0,
                gains_version: 0,
                status: 0,
                states_missed: 0,
                tensions_n: [0.0; 4],
                force_n: [0.0; 3],
                force_error_n: 0.0,
                estimated_position_m: [0.0; 3],
                estimated_velocity_m_s: [0.0; 3],
            })?;
            if !spin {
                notifier.notify()?;
            }
        }
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) == Some("--echo") {
        return echo(&args[2], args.get(3).map(String::as_str) == Some("spin"));
    }
    let seconds: f64 = args.get(1).map_or(Ok(10.0), |s| s.parse())?;
    let period_ns: u64 = args.get(2).map_or(Ok(1000), |s| s.parse::<u64>())? * 1000;
    let wait = args.get(4).map_or("event", String::as_str);
    if !["event", "spin"].contains(&wait) {
        return Err(format!("the wait must be event or spin, not {wait:?}").into());
    }
    let spin = wait == "spin";
    let rig = format!("bare-{}", std::process::id());
    let mut child = std::process::Command::new(&args[0])
        .args(["--echo", &rig, wait])
        .spawn()?;
    let node = services::node("bare-ping")?;
    let publisher = services::publisher::<StateSample>(&node, &rig, Topic::State)?;
    let notifier = services::notifier(&node, &rig, Topic::State)?;
    let sub = services::subscriber::<TensionSample>(&node, &rig, Topic::Tension)?;
    let listener = services::listener(&node, &rig, Topic::Tension)?;
    let tension_service = services::pubsub::<TensionSample>(&node, &rig, Topic::Tension)?;
    use iceoryx2::prelude::PortFactory;
    while tension_service.dynamic_config().number_of_publishers() == 0 {
        std::thread::sleep(Duration::from_millis(2));
    }
    use iceoryx2::port::update_connections::UpdateConnections;
    publisher.update_connections()?;
    let mut h = StageHistograms::new();
    let ticks = (seconds * 1e9 / period_ns as f64) as u64;
    let t0 = monotonic_ns() + period_ns;
    for k in 0..ticks {
        sleep_until_ns(t0 + k * period_ns);
        let sent = monotonic_ns();
        publisher.send_copy(zero_state(k, sent))?;
        if !spin {
            notifier.notify()?;
        }
        'wait: loop {
            while let Some(t) = sub.receive()? {
                if t.payload().tick == k {
                    h.record(Stage::RoundTrip, monotonic_ns() as i64 - sent as i64);
                    break 'wait;
                }
            }
            if spin {
                std::hint::spin_loop();
            } else {
                let _ = listener.timed_wait(|_| {}, Duration::from_millis(100));
            }
        }
    }
    let mut end = zero_state(ticks, 0);
    end.flags = 1;
    publisher.send_copy(end)?;
    notifier.notify()?;
    child.wait()?;
    if let Some(path) = args.get(3).filter(|p| *p != "-") {
        h.write_hgrm(Stage::RoundTrip, std::io::BufWriter::new(std::fs::File::create(path)?))?;
    }
    let p = h.percentiles(Stage::RoundTrip);
    println!(
        "bare iceoryx2 round trip ({wait}), {} samples at {} us: p50 {:.1} p90 {:.1} p99 {:.1} p99.9 {:.1} p99.99 {:.1} max {:.1} us",
        p.count,
        period_ns / 1000,
        p.p50,
        p.p90,
        p.p99,
        p.p999,
        p.p9999,
        p.max
    );
    println!(
        "{{\"p50\":{},\"p90\":{},\"p99\":{},\"p999\":{},\"p9999\":{},\"max\":{},\"count\":{}}}",
        p.p50, p.p90, p.p99, p.p999, p.p9999, p.max, p.count
    );
    Ok(())
}
