//! `tuner-proc soak-report DIR`: the summary of a soak run (`scripts/soak.sh`) from its run
//! directory: `soak.json`, `soak.txt` (the readable report), `latency_over_time.png` and
//! `memory.png`.

use crate::Failure;

use cdpr_latency::CSV_STAGES;
use cdpr_report::soak::{self, SoakSummary};
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct Args {
    /// The soak's run directory (report.json, intervals.csv, rss.csv).
    dir: PathBuf,
    /// How the processes were placed (stated in the report).
    #[arg(long, default_value = "not stated")]
    placement: String,
}

fn read(path: &Path) -> Result<String, Failure> {
    std::fs::read_to_string(path).map_err(|e| Failure {
        code: 2,
        message: format!("cannot read {}: {e}", path.display()),
    })
}

pub fn run(args: &Args) -> Result<(), Failure> {
    let dir = &args.dir;
    let bad = |e: &dyn std::fmt::Display| Failure {
        code: 2,
        message: format!("{}: {e}", dir.display()),
    };
    let report: serde_json::Value = serde_json::from_str(&read(&dir.join("report.json"))?).map_err(|e| bad(&e))?;
    let intervals = soak::parse_intervals(&read(&dir.join("intervals.csv"))?).map_err(|e| bad(&e))?;
    let rss = soak::parse_rss(&read(&dir.join("rss.csv"))?).map_err(|e| bad(&e))?;
    let mut heap = std::collections::BTreeMap::new();
    for process in ["plant-proc", "controller-proc", "disturbance-proc"] {
        let path = dir.join(format!("heap-{process}.csv"));
        if path.exists() {
            heap.insert(
                process.to_string(),
                soak::parse_heap(&read(&path)?).map_err(|e| bad(&e))?,
            );
        }
    }
    let summary = soak::summarise(&report, &intervals, &rss, &heap, &args.placement).map_err(|e| bad(&e))?;

    let write = |name: &str, text: String| {
        let path = dir.join(name);
        std::fs::write(&path, text).map_err(|e| Failure::runtime(format!("cannot write {}: {e}", path.display())))
    };
    let json = crate::report::json(&summary)?;
    write("soak.json", json + "\n")?;
    let text = readable(&summary);
    write("soak.txt", text.clone())?;
    print!("{text}");

    let mut latency = Vec::new();
    for (i, stage) in CSV_STAGES.iter().enumerate() {
        if matches!(
            stage,
            cdpr_latency::Stage::SensorToActuator | cdpr_latency::Stage::TimerWakeup
        ) {
            latency.push((
                format!("{} p99", stage.name()),
                intervals.iter().map(|r| (r.end_s, r.stages[i].1)).collect(),
            ));
            latency.push((
                format!("{} max", stage.name()),
                intervals.iter().map(|r| (r.end_s, r.stages[i].2)).collect(),
            ));
        }
    }
    let memory: Vec<(String, Vec<(f64, f64)>)> = rss
        .iter()
        .map(|(p, s)| (p.clone(), s.iter().map(|&(t, k)| (t, k as f64 / 1024.0)).collect()))
        .collect();
    let figures = [
        (
            "latency_over_time.png",
            "latency per 10 s interval",
            "latency (us)",
            latency,
            true,
        ),
        ("memory.png", "resident memory per process", "RSS (MiB)", memory, false),
    ];
    for (name, title, y, series, log) in figures {
        cdpr_report::plot::over_time(&dir.join(name), title, y, &series, log)
            .map_err(|e| Failure::runtime(format!("cannot draw {name}: {e}")))?;
    }
    println!(
        "soak report: {}/soak.json, soak.txt, latency_over_time.png, memory.png",
        dir.display()
    );
    Ok(())
}

fn readable(s: &SoakSummary) -> String {
    let mut t = format!(
        "soak: {:.0} s, {} ticks, lost samples {}, deadline misses {}\nplacement: {}\n",
        s.duration_s, s.ticks, s.lost_samples, s.deadline_misses, s.placement
    );
    t += &format!("misses by cause: {}\n", s.misses_by_cause);
    if !s.misses_over_time.is_empty() {
        let when: Vec<String> = s
            .misses_over_time
            .iter()
            .take(30)
            .map(|(at, n)| format!("{n} by {at:.0} s"))
            .collect();
        let more = if s.misses_over_time.len() > 30 { ", ..." } else { "" };
        t += &format!("misses per interval: {}{more}\n", when.join(", "));
    }
    if let Some(w) = &s.worst_interval {
        t += &format!(
            "worst interval: {:.0}-{:.0} s, sensor-to-actuator p99 {:.0} us, max {:.0} us\n",
            w.start_s, w.end_s, w.sensor_to_actuator_p99_us, w.sensor_to_actuator_max_us
        );
    }
    for (p, g) in &s.rss_growth_kib {
        let end = s.rss_final_kib.get(p).copied().unwrap_or(0);
        t += &format!("memory {p}: {end} KiB at the end, growth after the first minute {g} KiB\n");
    }
    for (p, (settled, end)) in &s.heap_bytes {
        let g = s.heap_growth_bytes.get(p).copied().unwrap_or(0);
        t += &format!("heap {p}: {settled} bytes after the first minute, {end} at the end ({g:+} bytes)\n");
    }
    t += &format!(
        "{:<20} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}\n",
        "latency (us)", "p50", "p90", "p99", "p99.9", "p99.99", "max"
    );
    if let Some(map) = s.latency_us.as_object() {
        for (stage, p) in map {
            let f = |k: &str| p.get(k).and_then(serde_json::Value::as_f64).unwrap_or(f64::NAN);
            t += &format!(
                "{:<20} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1}\n",
                stage,
                f("p50"),
                f("p90"),
                f("p99"),
                f("p999"),
                f("p9999"),
                f("max")
            );
        }
    }
    t += &format!("tracking: {}\n", s.tracking);
    t
}
