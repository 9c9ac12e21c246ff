//! `tuner-proc fault-report DIR SCENARIO...`: the table of `scripts/fault-inject.sh` from each
//! scenario's `DIR/<scenario>/report.json`, and `DIR/faults.json`.

use crate::Failure;
use serde::Serialize;
use serde_json::Value;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// The directory fault-inject.sh wrote.
    dir: PathBuf,
    /// The scenarios, in the order of the table.
    #[arg(required = true)]
    scenarios: Vec<String>,
}

/// One row of `faults.json`.
#[derive(Debug, Serialize)]
struct Row {
    name: String,
    mae_m: f64,
    max_error_m: f64,
    recovery_s: Option<f64>,
    recovered: bool,
    deadline_misses: u64,
    rejected_samples: u64,
    safe_state_entries: u64,
    ticks_sent: u64,
    ticks_received: u64,
    ticks_lost_counted: u64,
    nan_applied: u64,
    negative_tension_applied: u64,
}

fn row(name: &str, r: &Value) -> Result<Row, String> {
    let f = &r["faults"];
    let num = |v: &Value, k: &str| v[k].as_f64().ok_or(format!("{k} missing"));
    let int = |v: &Value, k: &str| v[k].as_u64().ok_or(format!("{k} missing"));
    Ok(Row {
        name: name.to_string(),
        mae_m: num(&r["tracking"], "mae_m")?,
        max_error_m: num(f, "max_error_m")?,
        recovery_s: f["recovery_s"].as_f64(),
        recovered: f["recovered"].as_bool().unwrap_or(false),
        deadline_misses: int(r, "deadline_misses")?,
        rejected_samples: int(r, "rejected_tensions")?,
        safe_state_entries: int(f, "safe_state_entries")?,
        ticks_sent: int(f, "ticks_sent")?,
        ticks_received: int(f, "ticks_received")?,
        ticks_lost_counted: int(f, "ticks_lost_counted")?,
        nan_applied: int(f, "nan_applied")?,
        negative_tension_applied: int(f, "negative_tension_applied")?,
    })
}

pub fn run(args: &Args) -> Result<(), Failure> {
    let mut rows = Vec::new();
    for name in &args.scenarios {
        let path = args.dir.join(name).join("report.json");
        let text = std::fs::read_to_string(&path).map_err(|e| Failure {
            code: 2,
            message: format!("cannot read {}: {e}", path.display()),
        })?;
        let r: Value = serde_json::from_str(&text).map_err(|e| Failure {
            code: 2,
            message: format!("{}: {e}", path.display()),
        })?;
        rows.push(row(name, &r).map_err(|e| Failure {
            code: 2,
            message: format!("{}: {e}", path.display()),
        })?);
    }
    println!(
        "{:<16} {:>8} {:>9} {:>9} {:>7} {:>8} {:>5} {:>7} {:>7} {:>6} {:>5} {:>5}",
        "scenario", "MAE mm", "max mm", "recov s", "misses", "rejected", "safe", "sent", "recvd", "lost", "NaN", "neg"
    );
    for r in &rows {
        // "+": not recovered by the end of the run.
        let accounted = if r.ticks_sent == r.ticks_received + r.ticks_lost_counted {
            ""
        } else {
            "  (ticks not accounted for)"
        };
        println!(
            "{:<16} {:>8.2} {:>9.2} {:>9} {:>7} {:>8} {:>5} {:>7} {:>7} {:>6} {:>5} {:>5}{accounted}",
            r.name,
            r.mae_m * 1e3,
            r.max_error_m * 1e3,
            r.recovery_s
                .map_or("-".into(), |v| format!("{v:.3}{}", if r.recovered { "" } else { "+" })),
            r.deadline_misses,
            r.rejected_samples,
            r.safe_state_entries,
            r.ticks_sent,
            r.ticks_received,
            r.ticks_lost_counted,
            r.nan_applied,
            r.negative_tension_applied
        );
    }
    let path = args.dir.join("faults.json");
    let json = crate::report::json(&serde_json::json!({ "scenarios": rows }))?;
    std::fs::write(&path, json + "\n")
        .map_err(|e| Failure::runtime(format!("cannot write {}: {e}", path.display())))?;
    println!("written: {}", path.display());
    Ok(())
}
