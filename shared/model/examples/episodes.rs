//! Runs N episodes of the tuner's path (waypoints and disturbances from a table) on the paper's
//! plant or the realistic one, one at a time (`scalar`) or in SIMD lanes (`lanes`,
//! `cdpr_model::batch`), for instruction counts under `valgrind --tool=callgrind`, which count
//! the same on a busy machine (`scripts/episode-cost.sh`).
//!
//! `episodes [paper|realistic] [N] [scalar|lanes] [WIDTH]`: with WIDTH, the lanes are handed to
//! `batch::run` WIDTH episodes at a time, as the tuner hands them (`batch::group_size`), so
//! that groups of that width run (at most `batch::LANES`; a group of up to `batch::NARROW` or
//! `batch::HALF` episodes runs that narrow). `episodes --lanes` prints `batch::LANES` (what
//! the scripts count in).

use cdpr_model::batch;
use cdpr_model::episode::{self, Reference};
use cdpr_model::scenario::Scenario;

fn main() {
    if std::env::args().nth(1).as_deref() == Some("--lanes") {
        println!("{}", batch::LANES);
        return;
    }
    let mut args = std::env::args().skip(1);
    let plant = args.next().unwrap_or_else(|| "paper".into());
    let n: u32 = args.next().and_then(|v| v.parse().ok()).unwrap_or(10);
    let path = args.next().unwrap_or_else(|| "scalar".into());
    let width: usize = match args.next().map(|v| v.parse()) {
        None => batch::LANES,
        Some(Ok(w)) if w >= 1 => w,
        Some(_) => {
            eprintln!("episodes: WIDTH must be a whole number of at least 1");
            std::process::exit(2);
        }
    };
    let scenario = match plant.as_str() {
        "paper" => Scenario::paper(),
        "realistic" => Scenario::paper().realistic(),
        other => {
            eprintln!("episodes: plant {other:?}: paper or realistic");
            std::process::exit(2);
        }
    };
    let reference = Reference::new(&scenario);
    let itae: f64 = match path.as_str() {
        "scalar" => (0..n)
            .map(|_| {
                std::hint::black_box(episode::run_from(&scenario, &reference))
                    .metrics
                    .itae
            })
            .sum(),
        "lanes" => {
            // The noise drawn once, as the tuner draws it.
            let reference = reference.with_noise(&[scenario.realism]);
            let scenarios = vec![scenario; n as usize];
            std::hint::black_box(&scenarios)
                .chunks(width)
                .flat_map(|group| batch::run(group, &reference))
                .map(|s| s.itae)
                .sum()
        }
        other => {
            eprintln!("episodes: path {other:?}: scalar or lanes");
            std::process::exit(2);
        }
    };
    println!("{plant} ({path}): {n} episodes, mean ITAE {:.6}", itae / f64::from(n));
}
