//! `tuner-proc latency-report DIR`: the rig against the machine's own limit, from what
//! `scripts/profile-latency.sh` leaves in DIR: cyclictest's histograms (`cyclictest.txt`, the
//! machine alone; `cyclictest-during.txt`, taken during the rig's run on the rig's CPU), the
//! rig's run on events (`rig/*.hgrm`) and the bare iceoryx2 round trip on events (`bare.hgrm`);
//! where the profile has them, the rig polling (`rig-spin/*.hgrm`, `rig.wait = "spin"`) and the
//! bare round trip with both ends polling (`bare-spin.hgrm`). Prints the percentiles side by
//! side with what the rig adds beyond the machine's wake-up latency in the same minutes (on
//! this VM the host's stalls come and go within minutes, so a cyclictest taken before the rig
//! sees other stalls than the rig), each rig run's CPU time and the host's steal time, and
//! writes `profile.json` and `profile.png`.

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

/// A rig run's stages and what its report says of it.
struct RigRun {
    timer: Distribution,
    wakeup: Distribution,
    round_trip: Distribution,
    s2a: Distribution,
    /// report.json (when the run left one).
    report: Option<Value>,
}

impl RigRun {
    fn load(dir: &Path) -> Result<RigRun, Failure> {
        let stage = |name: &str| load(&dir.join(format!("{name}.hgrm")), profile::parse_hgrm);
        let report = std::fs::read_to_string(dir.join("report.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<Value>(&t).ok());
        Ok(RigRun {
            timer: stage("timer_wakeup")?,
            wakeup: stage("plant_wakeup")?,
            round_trip: stage("round_trip")?,
            s2a: stage("sensor_to_actuator")?,
            report,
        })
    }

    /// Ticks, losses, misses, each process's CPU time and the host's steal time, from the report.
    fn books(&self) -> Value {
        let Some(r) = &self.report else {
            return Value::Null;
        };
        json!({
            "ticks": r["ticks"],
            "lost_samples": r["lost_samples"],
            "deadline_misses": r["deadline_misses"],
            "cpu_s": r["cpu_s"],
            "plant_polling_ms": r["polling"]["polling_ms"],
            "steal_ms": r["steal"]["steal_ms"],
        })
    }

    /// The books in a line.
    fn line(&self, name: &str) -> String {
        let b = self.books();
        if b.is_null() {
            return format!("{name}: no report.json\n");
        }
        let cpu: Vec<String> = b["cpu_s"]
            .as_object()
            .map(|m| {
                m.iter()
                    .filter_map(|(k, v)| v.as_f64().map(|s| format!("{k} {s:.2} s")))
                    .collect()
            })
            .unwrap_or_default();
        let cpu = if cpu.is_empty() {
            "not kept".to_string()
        } else {
            cpu.join(", ")
        };
        let steal = b["steal_ms"]
            .as_f64()
            .map_or("not kept".to_string(), |s| format!("{s:.0} ms"));
        format!(
            "{name}: {} ticks, {} lost, {} misses; CPU time {cpu}; host steal {steal}\n",
            b["ticks"], b["lost_samples"], b["deadline_misses"]
        )
    }
}

pub fn run(args: &Args) -> Result<(), Failure> {
    let dir = &args.dir;
    let cyclictest = load(&dir.join("cyclictest.txt"), profile::parse_cyclictest)?;
    let during = load(&dir.join("cyclictest-during.txt"), profile::parse_cyclictest)?;
    let rig = RigRun::load(&dir.join("rig"))?;
    let bare = load(&dir.join("bare.hgrm"), profile::parse_hgrm)?;
    let polling = match dir.join("rig-spin").is_dir() {
        true => Some(RigRun::load(&dir.join("rig-spin"))?),
        false => None,
    };
    let bare_polling = match dir.join("bare-spin.hgrm").exists() {
        true => Some(load(&dir.join("bare-spin.hgrm"), profile::parse_hgrm)?),
        false => None,
    };

    let c = &cyclictest.percentiles;
    let cd = &during.percentiles;
    let s2a = &rig.s2a;
    let added = |f: Pick| f(&s2a.percentiles) - f(cd);
    // The columns: name and distribution, the event runs first, then what polled.
    let columns: [(&str, &Percentiles); 6] = [
        ("cyclictest", c),
        ("cyc. during", cd),
        ("rig timer", &rig.timer.percentiles),
        ("rig wake-up", &rig.wakeup.percentiles),
        ("round trip", &rig.round_trip.percentiles),
        ("sensor-act", &s2a.percentiles),
    ];
    let mut after: Vec<(&str, &Percentiles)> = vec![("bare rt", &bare.percentiles)];
    if let Some(p) = &polling {
        after.push(("poll rt", &p.round_trip.percentiles));
        after.push(("poll s-a", &p.s2a.percentiles));
    }
    if let Some(b) = &bare_polling {
        after.push(("bare poll rt", &b.percentiles));
    }
    let mut table = format!("{:<8}", "(us)");
    for (name, _) in &columns {
        table += &format!(" {name:>12}");
    }
    table += &format!(" {:>14}", "rig - during");
    for (name, _) in &after {
        table += &format!(" {name:>12}");
    }
    table += "\n";
    for (name, f) in ROWS {
        table += &format!("{name:<8}");
        for (_, p) in &columns {
            table += &format!(" {:>12.1}", f(p));
        }
        table += &format!(" {:>14.1}", added(f));
        for (_, p) in &after {
            table += &format!(" {:>12.1}", f(p));
        }
        table += "\n";
    }
    table += &format!(
        "samples: cyclictest {} alone and {} during the rig, rig {}, bare {}\n\
         rig - during: the rig's sensor-to-actuator time minus cyclictest's wake-up latency on the\n\
         rig's CPU in the same minutes (one SCHED_FIFO step above the rig, so it does not queue\n\
         behind it)\n",
        c.count, cd.count, s2a.percentiles.count, bare.percentiles.count
    );
    if polling.is_some() || bare_polling.is_some() {
        table += "poll: the rig with rig.wait = \"spin\" (plant-proc and controller-proc on CPUs of their own);\n\
                  bare poll rt: both ends polling, nobody notifying (the transport's floor)\n";
    }
    table += &rig.line("rig on events");
    if let Some(p) = &polling {
        table += &p.line("rig polling");
    }
    print!("{table}");
    let mut report = json!({
        "settings": args.settings,
        "cyclictest_us": percentiles(c),
        "cyclictest_during_rig_us": percentiles(cd),
        "rig_us": {
            "timer_wakeup": percentiles(&rig.timer.percentiles),
            "plant_wakeup": percentiles(&rig.wakeup.percentiles),
            "round_trip": percentiles(&rig.round_trip.percentiles),
            "sensor_to_actuator": percentiles(&s2a.percentiles),
        },
        "rig_minus_cyclictest_us": {
            "p50": added(|p| p.p50), "p90": added(|p| p.p90), "p99": added(|p| p.p99),
            "p999": added(|p| p.p999), "p9999": added(|p| p.p9999), "max": added(|p| p.max),
        },
        "bare_round_trip_us": percentiles(&bare.percentiles),
        "rig_books": rig.books(),
    });
    if let Some(p) = &polling {
        report["rig_polling_us"] = json!({
            "timer_wakeup": percentiles(&p.timer.percentiles),
            "plant_wakeup": percentiles(&p.wakeup.percentiles),
            "round_trip": percentiles(&p.round_trip.percentiles),
            "sensor_to_actuator": percentiles(&p.s2a.percentiles),
        });
        report["rig_polling_books"] = p.books();
    }
    if let Some(b) = &bare_polling {
        report["bare_polling_round_trip_us"] = percentiles(&b.percentiles);
    }
    let path = dir.join("profile.json");
    std::fs::write(&path, crate::report::json(&report)? + "\n")
        .map_err(|e| Failure::runtime(format!("cannot write {}: {e}", path.display())))?;
    std::fs::write(dir.join("profile.txt"), &table)
        .map_err(|e| Failure::runtime(format!("cannot write profile.txt: {e}")))?;
    let mut curves = vec![
        ("cyclictest wake-up, alone".to_string(), &cyclictest.points[..]),
        ("cyclictest wake-up, during the rig".to_string(), &during.points[..]),
        ("rig sensor-to-actuator, events".to_string(), &s2a.points[..]),
        ("rig round trip, events".to_string(), &rig.round_trip.points[..]),
        ("bare iceoryx2 round trip, events".to_string(), &bare.points[..]),
    ];
    if let Some(p) = &polling {
        curves.push(("rig sensor-to-actuator, polling".to_string(), &p.s2a.points[..]));
        curves.push(("rig round trip, polling".to_string(), &p.round_trip.points[..]));
    }
    if let Some(b) = &bare_polling {
        curves.push(("bare iceoryx2 round trip, pure polling".to_string(), &b.points[..]));
    }
    cdpr_report::plot::percentile_curves(&dir.join("profile.png"), "latency by percentile", &curves)
        .map_err(|e| Failure::runtime(format!("cannot draw profile.png: {e}")))?;
    println!("profile: {}/profile.json, profile.txt, profile.png", dir.display());
    Ok(())
}
