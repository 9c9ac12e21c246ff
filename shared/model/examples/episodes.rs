//! Runs N episodes of the tuner's path (waypoints and disturbances from a table) on the paper's
//! plant or the realistic one, for instruction counts under `valgrind --tool=callgrind`, which
//! count the same on a busy machine (`scripts/episode-cost.sh`).
//!
//! `episodes [paper|realistic] [N]`

use cdpr_model::episode::{self, Reference, Scenario};

fn main() {
    let mut args = std::env::args().skip(1);
    let plant = args.next().unwrap_or_else(|| "paper".into());
    let n: u32 = args.next().and_then(|v| v.parse().ok()).unwrap_or(10);
    let scenario = match plant.as_str() {
        "paper" => Scenario::paper(),
        "realistic" => Scenario::paper().realistic(),
        other => {
            eprintln!("episodes: plant {other:?}: paper or realistic");
            std::process::exit(2);
        }
    };
    let reference = Reference::new(&scenario);
    let mut itae = 0.0;
    for _ in 0..n {
        itae += std::hint::black_box(episode::run_from(&scenario, &reference))
            .metrics
            .itae;
    }
    println!("{plant}: {n} episodes, mean ITAE {:.6}", itae / f64::from(n));
}
