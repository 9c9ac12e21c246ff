//! The summary of a soak run, from what the run directory holds: plant-proc's `report.json`
//! and `intervals.csv`, and `rss.csv` (`t_s,process,rss_kib`, sampled by `scripts/soak.sh`).
//! Pure: text in, summary out (`tuner-proc soak-report` does the reading and plotting).

use cdpr_latency::CSV_STAGES;
use serde::Serialize;
use serde_json::Value;
use std::collections::BTreeMap;

/// Memory growth is measured from the first sample at or after this time, seconds.
pub const RSS_SETTLED_S: f64 = 60.0;

/// One line of `intervals.csv`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IntervalRow {
    pub start_s: f64,
    pub end_s: f64,
    /// Running totals at the interval's end.
    pub ticks: u64,
    pub misses: u64,
    /// `(p50, p99, max)` per stage of `intervals::CSV_STAGES`, microseconds.
    pub stages: Vec<(f64, f64, f64)>,
}

/// `soak.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SoakSummary {
    pub duration_s: f64,
    pub ticks: u64,
    pub lost_samples: u64,
    pub deadline_misses: u64,
    pub misses_by_cause: Value,
    /// Resident memory growth per process from the first sample after `RSS_SETTLED_S` to the
    /// last, KiB.
    pub rss_growth_kib: BTreeMap<String, i64>,
    /// Resident memory per process at the end, KiB.
    pub rss_final_kib: BTreeMap<String, u64>,
    /// Heap growth per process (its counting allocator's live bytes, `heap-<process>.csv`)
    /// from the first sample after `RSS_SETTLED_S` to the last, bytes.
    pub heap_growth_bytes: BTreeMap<String, i64>,
    /// The heap per process at the first sample after `RSS_SETTLED_S` and at the end, bytes.
    pub heap_bytes: BTreeMap<String, (u64, u64)>,
    pub latency_us: Value,
    /// The interval with the highest p99 sensor-to-actuator time.
    pub worst_interval: Option<WorstInterval>,
    /// `(interval end, misses in the interval)`, for every interval with a miss.
    pub misses_over_time: Vec<(f64, u64)>,
    pub tracking: Value,
    pub placement: String,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WorstInterval {
    pub start_s: f64,
    pub end_s: f64,
    pub sensor_to_actuator_p99_us: f64,
    pub sensor_to_actuator_max_us: f64,
}

/// What could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SoakError {
    #[error("{file} line {line}: {problem}")]
    Line {
        file: &'static str,
        line: usize,
        problem: String,
    },
    #[error("report.json: missing or wrong field {0:?}")]
    Report(&'static str),
}

fn number<T: std::str::FromStr>(file: &'static str, line: usize, col: &str, name: &str) -> Result<T, SoakError> {
    col.trim().parse().map_err(|_| SoakError::Line {
        file,
        line: line + 1,
        problem: format!("{name} = {col:?} is not a number"),
    })
}

/// Reads `intervals.csv`.
pub fn parse_intervals(text: &str) -> Result<Vec<IntervalRow>, SoakError> {
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let cols: Vec<&str> = line.split(',').collect();
        let want = 7 + 3 * CSV_STAGES.len();
        if cols.len() != want {
            return Err(SoakError::Line {
                file: "intervals.csv",
                line: i + 1,
                problem: format!("{} columns, expected {want}", cols.len()),
            });
        }
        let f = |c: usize, name: &str| number::<f64>("intervals.csv", i, cols[c], name);
        let mut stages = Vec::new();
        for s in 0..CSV_STAGES.len() {
            stages.push((f(7 + 3 * s, "p50")?, f(8 + 3 * s, "p99")?, f(9 + 3 * s, "max")?));
        }
        rows.push(IntervalRow {
            start_s: f(0, "start_s")?,
            end_s: f(1, "end_s")?,
            ticks: number("intervals.csv", i, cols[2], "ticks")?,
            misses: number("intervals.csv", i, cols[3], "misses")?,
            stages,
        });
    }
    Ok(rows)
}

/// Reads `rss.csv` into `(t_s, rss_kib)` series per process.
pub fn parse_rss(text: &str) -> Result<BTreeMap<String, Vec<(f64, u64)>>, SoakError> {
    let mut series: BTreeMap<String, Vec<(f64, u64)>> = BTreeMap::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let cols: Vec<&str> = line.split(',').collect();
        if cols.len() != 3 {
            return Err(SoakError::Line {
                file: "rss.csv",
                line: i + 1,
                problem: format!("{} columns, expected 3 (t_s,process,rss_kib)", cols.len()),
            });
        }
        let t: f64 = number("rss.csv", i, cols[0], "t_s")?;
        let kib: u64 = number("rss.csv", i, cols[2], "rss_kib")?;
        series.entry(cols[1].trim().to_string()).or_default().push((t, kib));
    }
    Ok(series)
}

/// Reads a process's `heap-<process>.csv` (`t_s,heap_bytes,heap_max_bytes,rss_kib`: the least
/// and the most heap of each period) into `(t_s, heap_bytes)`, the least.
pub fn parse_heap(text: &str) -> Result<Vec<(f64, u64)>, SoakError> {
    let mut out = Vec::new();
    let lines = text.lines().count();
    for (i, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let cols: Vec<&str> = line.split(',').collect();
        if cols.len() != 4 && i + 1 == lines && !text.ends_with('\n') {
            // The last line, cut by the process's exit.
            break;
        }
        if cols.len() != 4 {
            return Err(SoakError::Line {
                file: "heap-*.csv",
                line: i + 1,
                problem: format!(
                    "{} columns, expected 4 (t_s,heap_bytes,heap_max_bytes,rss_kib)",
                    cols.len()
                ),
            });
        }
        out.push((
            number("heap-*.csv", i, cols[0], "t_s")?,
            number("heap-*.csv", i, cols[1], "heap_bytes")?,
        ));
    }
    Ok(out)
}

/// Growth from the first sample at or after `RSS_SETTLED_S` (the first sample if the run was
/// shorter) to the last, KiB.
pub fn rss_growth_kib(samples: &[(f64, u64)]) -> i64 {
    let Some(last) = samples.last() else { return 0 };
    let base = samples
        .iter()
        .find(|(t, _)| *t >= RSS_SETTLED_S)
        .or(samples.first())
        .map_or(last.1, |s| s.1);
    last.1 as i64 - base as i64
}

/// The soak's summary.
pub fn summarise(
    report: &Value,
    intervals: &[IntervalRow],
    rss: &BTreeMap<String, Vec<(f64, u64)>>,
    heap: &BTreeMap<String, Vec<(f64, u64)>>,
    placement: &str,
) -> Result<SoakSummary, SoakError> {
    let u = |k: &'static str| report.get(k).and_then(Value::as_u64).ok_or(SoakError::Report(k));
    let field = |k: &'static str| report.get(k).cloned().ok_or(SoakError::Report(k));
    let period_us = report
        .get("period_us")
        .and_then(Value::as_f64)
        .ok_or(SoakError::Report("period_us"))?;
    let ticks = u("ticks")?;
    let s2a = CSV_STAGES
        .iter()
        .position(|s| *s == cdpr_latency::Stage::SensorToActuator)
        .unwrap_or(CSV_STAGES.len() - 1);
    let worst_interval = intervals
        .iter()
        .max_by(|a, b| a.stages[s2a].1.total_cmp(&b.stages[s2a].1))
        .map(|r| WorstInterval {
            start_s: r.start_s,
            end_s: r.end_s,
            sensor_to_actuator_p99_us: r.stages[s2a].1,
            sensor_to_actuator_max_us: r.stages[s2a].2,
        });
    let mut misses_over_time = Vec::new();
    let mut before = 0;
    for r in intervals {
        if r.misses > before {
            misses_over_time.push((r.end_s, r.misses - before));
        }
        before = r.misses;
    }
    Ok(SoakSummary {
        duration_s: ticks as f64 * period_us * 1e-6,
        ticks,
        lost_samples: u("lost_samples")?,
        deadline_misses: u("deadline_misses")?,
        misses_by_cause: field("misses_by_cause")?,
        rss_growth_kib: rss.iter().map(|(p, s)| (p.clone(), rss_growth_kib(s))).collect(),
        rss_final_kib: rss
            .iter()
            .filter_map(|(p, s)| s.last().map(|l| (p.clone(), l.1)))
            .collect(),
        heap_growth_bytes: heap.iter().map(|(p, s)| (p.clone(), rss_growth_kib(s))).collect(),
        heap_bytes: heap
            .iter()
            .filter_map(|(p, s)| {
                let settled = s.iter().find(|(t, _)| *t >= RSS_SETTLED_S).or(s.first())?;
                Some((p.clone(), (settled.1, s.last()?.1)))
            })
            .collect(),
        latency_us: field("latency_us")?,
        worst_interval,
        misses_over_time,
        tracking: field("tracking")?,
        placement: placement.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn csv_line(start: f64, ticks: u64, misses: u64, p99: f64) -> String {
        let mut l = format!("{start},{},{ticks},{misses},0,0,0", start + 10.0);
        for _ in CSV_STAGES {
            l += &format!(",1.0,{p99},{}", p99 * 2.0);
        }
        l
    }

    #[test]
    fn the_summary_finds_the_worst_interval_the_misses_and_the_growth() {
        let text = format!(
            "header\n{}\n{}\n{}\n",
            csv_line(0.0, 10_000, 2, 300.0),
            csv_line(10.0, 20_000, 2, 900.0),
            csv_line(20.0, 30_000, 5, 400.0)
        );
        let rows = parse_intervals(&text).expect("intervals");
        let rss = parse_rss("t_s,process,rss_kib\n0,plant-proc,1000\n60,plant-proc,5000\n600,plant-proc,5100\n")
            .expect("rss");
        let report = serde_json::json!({
            "period_us": 1000.0, "ticks": 30_000, "lost_samples": 0, "deadline_misses": 5,
            "misses_by_cause": {"plant_wakeup": 5}, "latency_us": {}, "tracking": {"itae": 1.0}
        });
        let heap = BTreeMap::from([(
            "plant-proc".to_string(),
            parse_heap("t_s,heap_bytes,heap_max_bytes,rss_kib\n0,500,600,1\n60,900,1000,2\n600,964,1200,2\n")
                .expect("heap"),
        )]);
        let s = summarise(&report, &rows, &rss, &heap, "test").expect("summary");
        assert_eq!(s.heap_growth_bytes["plant-proc"], 64);
        assert_eq!(s.heap_bytes["plant-proc"], (900, 964));
        assert_eq!(s.duration_s, 30.0);
        let w = s.worst_interval.expect("worst");
        assert_eq!((w.start_s, w.sensor_to_actuator_p99_us), (10.0, 900.0));
        assert_eq!(s.misses_over_time, vec![(10.0, 2), (30.0, 3)]);
        assert_eq!(
            s.rss_growth_kib["plant-proc"], 100,
            "growth counts from the first minute on"
        );
    }

    #[test]
    fn a_bad_line_is_named() {
        let e = parse_intervals("h\n1,2,3\n").expect_err("short line");
        assert!(e.to_string().starts_with("intervals.csv line 2"), "{e}");
        let e = parse_rss("h\n1,plant-proc,lots\n").expect_err("not a number");
        assert!(e.to_string().contains("rss_kib"), "{e}");
        let e =
            summarise(&serde_json::json!({}), &[], &BTreeMap::new(), &BTreeMap::new(), "").expect_err("empty report");
        assert_eq!(e, SoakError::Report("period_us"));
    }
}
