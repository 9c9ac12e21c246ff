//! `tuner-proc latency-report DIR`: the rig against the machine's own limit, from what
//! `scripts/profile-latency.sh` leaves in DIR: cyclictest's histograms (`cyclictest.txt`, the
//! machine alone; `cyclictest-during.txt`, taken during the rig's run on the rig's CPU), the
//! rig's run (`rig/*.hgrm`) and the bare iceoryx2 round trip (`bare.hgrm`). Prints the
//! percentiles side by side with what the rig adds beyond the machine's wake-up latency in the
//! same minutes (on this VM the host's stalls come and go within minutes, so a cyclictest taken
//! before the rig sees other stalls than the rig), and writes `profile.json` and `profile.png`.

use crate::Failure;

use cdpr_latency::Percentiles;
use cdpr_report::profile::{self, Distribution};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct Args {
    /// The profile's directory.
    dir: PathBuf,
    /// How the runs were made (stated in profile.json).
    #[arg(long, default_value = "not stated")]
    settings: String,
}

fn load(path: &Path, parse: fn(&str) -> Result<Distribution, profile::ProfileError>) -> Result<Distribution, Failure> {
    let text = std::fs::read_to_string(path).map_err(|e| Failure {
        code: 2,
        message: format!("cannot read {}: {e}", path.display()),
    })?;
    parse(&text).map_err(|e| Failure {
        code: 2,
        message: format!("{}: {e}", path.display()),
    })
}

fn percentiles(p: &Percentiles) -> Value {
    json!({"p50": p.p50, "p90": p.p90, "p99": p.p99, "p999": p.p999, "p9999": p.p9999, "max": p.max})
}

/// One percentile of a summary.
type Pick = fn(&Percentiles) -> f64;

const ROWS: [(&str, Pick); 6] = [
    ("p50", |p| p.p50),
    ("p90", |p| p.p90),
    ("p99", |p| p.p99),
    ("p99.9", |p| p.p999),
    ("p99.99", |p| p.p9999),
    ("max", |p| p.max),
];

pub fn run(args: &Args) -> Result<(), Failure> {
    let dir = &args.dir;
    let cyclictest = load(&dir.join("cyclictest.txt"), profile::parse_cyclictest)?;
    let during = load(&dir.join("cyclictest-during.txt"), profile::parse_cyclictest)?;
    let stage = |name: &str| load(&dir.join("rig").join(format!("{name}.hgrm")), profile::parse_hgrm);
    let timer = stage("timer_wakeup")?;
    let wakeup = stage("plant_wakeup")?;
    let round_trip = stage("round_trip")?;
    let s2a = stage("sensor_to_actuator")?;
    let bare = load(&dir.join("bare.hgrm"), profile::parse_hgrm)?;

    let c = &cyclictest.percentiles;
    let cd = &during.percentiles;
    let added = |f: Pick| f(&s2a.percentiles) - f(cd);
    let mut table = format!(
        "{:<8} {:>12} {:>12} {:>12} {:>12} {:>12} {:>12} {:>14} {:>12}\n",
        "(us)",
        "cyclictest",
        "cyc. during",
        "rig timer",
        "rig wake-up",
        "round trip",
        "sensor-act",
        "rig - during",
        "bare rt"
    );
    for (name, f) in ROWS {
        table += &format!(
            "{:<8} {:>12.1} {:>12.1} {:>12.1} {:>12.1} {:>12.1} {:>12.1} {:>14.1} {:>12.1}\n",
            name,
            f(c),
            f(cd),
            f(&timer.percentiles),
            f(&wakeup.percentiles),
            f(&round_trip.percentiles),
            f(&s2a.percentiles),
            added(f),
            f(&bare.percentiles)
        );
    }
    table += &format!(
        "samples: cyclictest {} alone and {} during the rig, rig {}, bare {}\n\
         rig - during: the rig's sensor-to-actuator time minus cyclictest's wake-up latency on the\n\
         rig's CPU in the same minutes (one SCHED_FIFO step above the rig, so it does not queue\n\
         behind it)\n",
        c.count, cd.count, s2a.percentiles.count, bare.percentiles.count
    );
    print!("{table}");
    let report = json!({
        "settings": args.settings,
        "cyclictest_us": percentiles(c),
        "cyclictest_during_rig_us": percentiles(cd),
        "rig_us": {
            "timer_wakeup": percentiles(&timer.percentiles),
            "plant_wakeup": percentiles(&wakeup.percentiles),
            "round_trip": percentiles(&round_trip.percentiles),
            "sensor_to_actuator": percentiles(&s2a.percentiles),
        },
        "rig_minus_cyclictest_us": {
            "p50": added(|p| p.p50), "p90": added(|p| p.p90), "p99": added(|p| p.p99),
            "p999": added(|p| p.p999), "p9999": added(|p| p.p9999), "max": added(|p| p.max),
        },
        "bare_round_trip_us": percentiles(&bare.percentiles),
    });
    let path = dir.join("profile.json");
    std::fs::write(&path, crate::report::json(&report)? + "\n")
        .map_err(|e| Failure::runtime(format!("cannot write {}: {e}", path.display())))?;
    std::fs::write(dir.join("profile.txt"), &table)
        .map_err(|e| Failure::runtime(format!("cannot write profile.txt: {e}")))?;
    let curves = [
        ("cyclictest wake-up, alone".to_string(), &cyclictest.points[..]),
        ("cyclictest wake-up, during the rig".to_string(), &during.points[..]),
        ("rig sensor-to-actuator".to_string(), &s2a.points[..]),
        ("rig round trip".to_string(), &round_trip.points[..]),
        ("bare iceoryx2 round trip".to_string(), &bare.points[..]),
    ];
    cdpr_report::plot::percentile_curves(&dir.join("profile.png"), "latency by percentile", &curves)
        .map_err(|e| Failure::runtime(format!("cannot draw profile.png: {e}")))?;
    println!("profile: {}/profile.json, profile.txt, profile.png", dir.display());
    Ok(())
}
