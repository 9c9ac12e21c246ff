//! What a rig run leaves behind: `report.json` and one .hgrm percentile file per stage in the
//! run directory, and the same summary as a table.

use super::RigError;
use crate::misses::Miss;
use cdpr_latency::{Percentiles, Stage, StageHistograms};
use cdpr_model::fault::Schedule;
use cdpr_model::metrics::Metrics;
use cdpr_model::safety::{Refusals, SafeStateEntry, Watchdog};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// Writes `misses.csv` (tick, time, cause of each logged deadline miss) into `dir`.
pub fn write_misses(dir: &Path, misses: &[Miss], dt_s: f64) -> Result<(), RigError> {
    let path = dir.join("misses.csv");
    let mut text = String::from("tick,t_s,cause\n");
    for m in misses {
        text += &format!("{},{:.3},{}\n", m.tick, m.tick as f64 * dt_s, m.cause.name());
    }
    std::fs::write(&path, text).map_err(|source| RigError::Write { path, source })
}

/// One tick of the trace.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceRow {
    pub tick: u64,
    pub position_m: [f64; 3],
    /// The path's position at the tick, which the error is measured against.
    pub reference_m: [f64; 3],
    pub force_n: [f64; 3],
    /// The tensions the winches applied in the tick (after actuator faults).
    pub tensions_n: [f64; 4],
    pub gains_version: u64,
    /// The tick's tension arrived within its budget.
    pub on_time: bool,
    /// The tick's own tension was applied (on time, or late while the plant caught up).
    pub applied: bool,
    /// The state's publication after the tick's schedule, microseconds (the plant's lateness).
    pub published_after_us: f64,
}

/// Writes `trace.csv` (one row per tick: position, force, applied tensions, gains version,
/// timeliness) into `dir`.
pub fn write_trace(dir: &Path, trace: &[TraceRow]) -> Result<(), RigError> {
    use std::io::Write;
    let path = dir.join("trace.csv");
    let write = || -> std::io::Result<()> {
        let mut w = std::io::BufWriter::new(std::fs::File::create(&path)?);
        writeln!(
            w,
            "tick,x_m,y_m,z_m,fx_n,fy_n,fz_n,t1_n,t2_n,t3_n,t4_n,gains_version,on_time,applied,published_after_us,ref_x_m,ref_y_m,ref_z_m"
        )?;
        for r in trace {
            let (p, f, t) = (r.position_m, r.force_n, r.tensions_n);
            writeln!(
                w,
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{:.1},{},{},{}",
                r.tick,
                p[0],
                p[1],
                p[2],
                f[0],
                f[1],
                f[2],
                t[0],
                t[1],
                t[2],
                t[3],
                r.gains_version,
                u8::from(r.on_time),
                u8::from(r.applied),
                r.published_after_us,
                r.reference_m[0],
                r.reference_m[1],
                r.reference_m[2]
            )?;
        }
        w.flush()
    };
    write().map_err(|source| RigError::Write {
        path: path.clone(),
        source,
    })
}

/// What faults did to a run, and how the plant's protection answered (`report.json`'s
/// `faults`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultReport {
    /// The injected faults, as defined.
    pub schedule: Vec<String>,
    /// Tension samples a drop fault discarded.
    pub dropped: u64,
    /// Tension samples a delay fault held back.
    pub delayed: u64,
    /// Disturbance definitions refused as malformed during the run.
    pub malformed_definitions: u64,
    /// Definitions ignored during the run for a `seq` not greater than the one in use.
    #[serde(default)]
    pub stale_definitions: u64,
    /// Ticks in which a negative commanded tension was applied as a slack cable
    /// (`rig.negative-tensions = "slack"`).
    pub slack_steps: u64,
    /// Tension samples refused by the plant, by reason.
    pub refused: Refusals,
    pub safe_state_entries: u64,
    pub safe_state: Vec<SafeStateRow>,
    /// Ticks the plant spent braked.
    pub braked_ticks: u64,
    /// Ticks without a valid tension that plant-proc itself published past the budget (the
    /// machine stalled it): they held the last tension but did not count towards the watchdog.
    pub watchdog_excused_ticks: u64,
    /// Largest error norm of the run, metres.
    pub max_error_m: f64,
    /// The longest time from a fault's end (a fault window's end, or the brakes' release) to
    /// the error's return under 5 mm, seconds (0: it was under; null: no fault ended).
    pub recovery_s: Option<f64>,
    /// Whether the error came back under 5 mm after every fault (if not, `recovery_s` runs to
    /// the end of the run).
    pub recovered: bool,
    /// Ticks in which a non-finite tension reached the integrator.
    pub nan_applied: u64,
    /// Ticks in which a negative tension reached the integrator.
    pub negative_tension_applied: u64,
    /// State samples sent (one per tick).
    pub ticks_sent: u64,
    /// Ticks whose tension arrived (on time or late).
    pub ticks_received: u64,
    /// Ticks whose tension was lost, counted: dropped by a fault, never answered, or states the
    /// controller never saw. `ticks_sent = ticks_received + ticks_lost_counted` when every
    /// tick is accounted for.
    pub ticks_lost_counted: u64,
}

impl FaultReport {
    pub fn new(schedule: &Schedule) -> Self {
        Self {
            schedule: schedule
                .faults
                .iter()
                .map(|f| format!("{:?} from {} s for {} s", f.kind, f.start_s, f.duration_s))
                .collect(),
            dropped: 0,
            delayed: 0,
            malformed_definitions: 0,
            stale_definitions: 0,
            slack_steps: 0,
            refused: Refusals::default(),
            safe_state_entries: 0,
            safe_state: Vec::new(),
            braked_ticks: 0,
            watchdog_excused_ticks: 0,
            max_error_m: 0.0,
            recovery_s: None,
            recovered: true,
            nan_applied: 0,
            negative_tension_applied: 0,
            ticks_sent: 0,
            ticks_received: 0,
            ticks_lost_counted: 0,
        }
    }

    /// Fills in the watchdog's books and the tick accounting at the end of a run.
    pub fn finish(&mut self, w: &Watchdog, sent: u64, received: u64, lost: u64, negative_applied: u64) {
        self.refused = w.refusals;
        self.safe_state_entries = w.entry_count;
        self.safe_state = w.entries.iter().map(SafeStateRow::from).collect();
        self.braked_ticks = w.braked_ticks;
        self.watchdog_excused_ticks = w.excused_ticks;
        self.ticks_sent = sent;
        self.ticks_received = received;
        self.ticks_lost_counted = lost;
        self.negative_tension_applied = negative_applied;
    }
}

/// Writes one histogram as `<name>.hgrm` into `dir`.
pub fn write_histogram(dir: &Path, name: &str, h: &hdrhistogram::Histogram<u64>) -> Result<(), RigError> {
    let path = dir.join(format!("{name}.hgrm"));
    let io = |source| RigError::Write {
        path: path.clone(),
        source,
    };
    let file = std::fs::File::create(&path).map_err(io)?;
    let mut w = std::io::BufWriter::new(file);
    cdpr_latency::write_hgrm(h, &mut w).map_err(io)?;
    std::io::Write::flush(&mut w).map_err(io)
}

/// The bus exchange's stage name (`latency_us`, `bus_exchange.hgrm`): a bridge's runs only.
pub const BUS_EXCHANGE: &str = "bus_exchange";

/// A bridge's bus books (`report.json`'s `bus`): what went over the bus and what the drives
/// did.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct BusReport {
    pub interface: String,
    /// Process-data exchanges tried, and how they went.
    pub exchanges: u64,
    /// Exchanges whose frame never came back within the deadline (the tick used the last
    /// inputs).
    pub lost_exchanges: u64,
    /// Exchanges that came back with another working counter than `expected_wkc`.
    pub wkc_mismatches: u64,
    pub expected_wkc: u16,
    /// Exchanges in which some drive was not in OP.
    pub not_op: u64,
    /// Frames the bus thread sent and got back; replies it could not place (duplicates,
    /// late ones), counted and ignored.
    pub frames_sent: u64,
    pub frames_returned: u64,
    pub stray_replies: u64,
    /// Frames on the interface that were not replies to the bridge (another sender's).
    #[serde(default)]
    pub frames_ignored: u64,
    pub send_errors: u64,
    /// AL recoveries requested (a drive back to OP after its watchdog or a link loss).
    pub al_recoveries: u64,
    /// Target torques that the bridge clamped to the file's limit, and non-finite tensions
    /// it sent as 0.
    pub torques_clamped: u64,
    pub torques_not_finite: u64,
    pub drives: Vec<DriveReport>,
    /// The group's phase changes, with their tick and cause.
    pub phases: Vec<String>,
    /// Every drive fault seen: tick, drive, error code.
    pub faults: Vec<String>,
    /// The pcap capture, if any, and its frames.
    pub capture: Option<String>,
    pub captured_frames: Option<u64>,
}

/// One drive's part of the bus books.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct DriveReport {
    pub name: String,
    pub position: usize,
    pub cable: usize,
    /// Exchanges spent in each CiA 402 state.
    pub states: BTreeMap<String, u64>,
    pub faults: u64,
    pub last_error_code: u16,
    /// The largest target torque sent and torque read back, per mille.
    pub max_target_permille: i16,
    pub max_actual_permille: i16,
}

/// One stay in the safe state, as `report.json` keeps it (its cause as text).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SafeStateRow {
    pub tick: u64,
    pub t_s: f64,
    pub cause: String,
    /// Ticks without a valid tension when the brakes engaged.
    pub quiet_ticks: u64,
    /// The tick the brakes released (`None`: still braked at the end).
    pub left_tick: Option<u64>,
}

impl From<&SafeStateEntry> for SafeStateRow {
    fn from(e: &SafeStateEntry) -> Self {
        Self {
            tick: e.tick,
            t_s: e.t_s,
            cause: e.cause.text(),
            quiet_ticks: e.quiet_ticks,
            left_tick: e.left_tick,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TrackingJson {
    pub itae: f64,
    pub rmse_m: f64,
    pub mae_m: f64,
}

/// `report.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunReport {
    pub mode: String,
    pub period_us: f64,
    pub budget_us: f64,
    pub ticks: u64,
    /// Ticks whose tension never arrived (states the controller never saw among them).
    pub lost_samples: u64,
    pub deadline_misses: u64,
    /// Deadline misses by the stage they are attributed to (`rig::misses`).
    pub misses_by_cause: BTreeMap<String, u64>,
    /// Tensions that arrived after their budget (counted in the misses): not applied, but for
    /// `late_applied`.
    pub late_tensions: u64,
    /// Late tensions applied because plant-proc itself was behind (`rig.late-plant = "wait"`:
    /// the simulated world paused with the machine's stall).
    pub late_applied: u64,
    /// Tension samples refused (status not OK, tick out of order, non-finite values).
    pub rejected_tensions: u64,
    pub stopped_early: bool,
    pub latency_us: BTreeMap<String, Percentiles>,
    pub tracking: TrackingJson,
    /// The same after the start: from 1 s past the ease-in on.
    #[serde(default)]
    pub tracking_after_start: TrackingJson,
    /// Ticks in which a negative tension was applied.
    pub negative_tension_steps: u64,
    /// What the tensions did: applied negative, slack, saturated (at controller.tension-max-n),
    /// infeasible (no feasible tensions for the force), and the largest force error.
    pub tension: cdpr_model::tension::TensionBooks,
    /// How much the commanded and applied tensions and the force moved from tick to tick,
    /// after the first second (`cdpr_model::activity`).
    #[serde(default)]
    pub activity: cdpr_model::activity::Activity,
    /// How far the controller's state estimate was from the true state, after the first
    /// second (`cdpr_model::estimation`; zero where it was shown the true state).
    #[serde(default)]
    pub estimate: cdpr_model::estimation::EstimateError,
    pub faults: FaultReport,
    pub warnings: Vec<String>,
    /// What the recording kept, when the run was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recording: Option<RecordingReport>,
    /// How the run's processes ended, written by the launcher when one did not end well or
    /// the launcher stepped in (`rig::launch`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub launch: Option<LaunchReport>,
    /// A bridge's bus books (`bridge-proc`'s runs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bus: Option<BusReport>,
    /// The plant's polling wait (`rig.wait = "spin"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub polling: Option<PollReport>,
    /// The host's steal time over the run (None where `/proc/stat` has none).
    #[serde(default)]
    pub steal: Option<crate::host::StealReport>,
    /// The CPU time each of the run's processes used, user and system, seconds, by name
    /// (written by the launcher: a plant-proc run alone has none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cpu_s: Option<BTreeMap<String, f64>>,
}

/// The plant's polling wait over the run (`report.json`'s `polling`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PollReport {
    pub windows: u64,
    pub caught: u64,
    pub fell_back: u64,
    /// CPU time spent polling, ms, and its share of the run, per cent.
    pub polling_ms: f64,
    pub share_percent: f64,
}

impl PollReport {
    pub fn of(b: &crate::polling::PollBooks, run_ns: u64) -> Self {
        PollReport {
            windows: b.windows,
            caught: b.caught,
            fell_back: b.fell_back,
            polling_ms: b.polling_ns as f64 * 1e-6,
            share_percent: 100.0 * b.polling_ns as f64 / run_ns.max(1) as f64,
        }
    }
}

/// How a launched run's processes ended (`report.json`'s `launch`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LaunchReport {
    /// Every process exited 0 and the launcher did nothing to the run.
    pub complete: bool,
    pub processes: Vec<ProcessEnd>,
    /// What the launcher did (a scenario's fault, a stop after a peer failed, Ctrl-C).
    pub actions: Vec<String>,
    /// What was cut: the processes that did not exit 0, and how they ended.
    pub cut: Vec<String>,
    /// The run's wall time, seconds.
    pub wall_s: f64,
}

/// How one process ended: "exit 0", "killed by signal 9 (SIGKILL)".
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProcessEnd {
    pub name: String,
    pub pid: i32,
    pub ended: String,
    /// The CPU time it used, user and system, all its threads, seconds (from `wait4`; None
    /// where it could not be read, and in reports written before it was kept).
    #[serde(default)]
    pub cpu_s: Option<f64>,
}

impl LaunchReport {
    pub fn of(processes: Vec<ProcessEnd>, actions: Vec<String>, wall_s: f64) -> Self {
        let cut: Vec<String> = processes
            .iter()
            .filter(|p| p.ended != "exit 0")
            .map(|p| format!("{} (pid {}) {}", p.name, p.pid, p.ended))
            .collect();
        LaunchReport {
            complete: cut.is_empty() && actions.is_empty(),
            processes,
            actions,
            cut,
            wall_s,
        }
    }
}

/// A recorded run's recording (`rig::recording`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordingReport {
    /// The MCAP file (none: the live view only).
    pub path: Option<String>,
    pub ticks: u64,
    pub messages: BTreeMap<String, u64>,
    /// Entries the recorder's queue had no room for.
    pub dropped: u64,
    pub error: Option<String>,
}

impl RunReport {
    pub fn latency(h: &StageHistograms) -> BTreeMap<String, Percentiles> {
        Stage::ALL
            .iter()
            .map(|&s| (s.name().to_string(), h.percentiles(s)))
            .collect()
    }

    /// Reads `report.json` back from a run directory.
    pub fn read(dir: &Path) -> Result<RunReport, RigError> {
        let path = dir.join("report.json");
        let text = std::fs::read_to_string(&path).map_err(|source| RigError::Read {
            path: path.clone(),
            message: source.to_string(),
        })?;
        serde_json::from_str(&text).map_err(|e| RigError::Read {
            path,
            message: e.to_string(),
        })
    }

    pub fn tracking(m: &Metrics) -> TrackingJson {
        TrackingJson {
            itae: m.itae,
            rmse_m: m.rmse_m,
            mae_m: m.mae_m,
        }
    }

    /// The report as pretty JSON.
    pub fn to_json(&self) -> String {
        // Plain numbers, strings and maps with string keys: serialising cannot fail, and if it
        // did the message would stand in the report's place rather than an empty file.
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }

    /// Writes `report.json` and `<stage>.hgrm` files into `dir`.
    pub fn write(&self, dir: &Path, histograms: &StageHistograms) -> Result<(), RigError> {
        let io = |path: &Path, source| RigError::Write {
            path: path.to_path_buf(),
            source,
        };
        std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
        let json = dir.join("report.json");
        std::fs::write(&json, self.to_json() + "\n").map_err(|e| io(&json, e))?;
        for stage in Stage::ALL {
            let path = dir.join(format!("{}.hgrm", stage.name()));
            let file = std::fs::File::create(&path).map_err(|e| io(&path, e))?;
            histograms
                .write_hgrm(stage, std::io::BufWriter::new(file))
                .map_err(|e| io(&path, e))?;
        }
        Ok(())
    }

    /// The readable summary.
    pub fn table(&self) -> String {
        let mut s = self.table_without_bus();
        if let Some(b) = &self.bus {
            s += &format!(
                "bus {}: {} exchanges, {} lost, {} with a wrong working counter (expected {}), {} with a drive out of OP; frames sent {}, returned {}, stray replies {}\n",
                b.interface,
                b.exchanges,
                b.lost_exchanges,
                b.wkc_mismatches,
                b.expected_wkc,
                b.not_op,
                b.frames_sent,
                b.frames_returned,
                b.stray_replies
            );
            if let Some(l) = self.latency_us.get(BUS_EXCHANGE) {
                s += &format!(
                    "bus exchange (us): p50 {:.1}, p99 {:.1}, p99.9 {:.1}, max {:.1}\n",
                    l.p50, l.p99, l.p999, l.max
                );
            }
            for d in &b.drives {
                s += &format!(
                    "  drive {} (position {}, cable {}): faults {}, last error {:#06x}, largest torque sent {} per mille, read back {}\n",
                    d.name,
                    d.position,
                    d.cable,
                    d.faults,
                    d.last_error_code,
                    d.max_target_permille,
                    d.max_actual_permille
                );
            }
            for f in &b.faults {
                s += &format!("  fault: {f}\n");
            }
        }
        s
    }

    fn table_without_bus(&self) -> String {
        let mut s = format!(
            "{} run: {} ticks of {} us, budget {} us; lost samples {}, deadline misses {} ({} late{}, {} rejected){}\n",
            self.mode,
            self.ticks,
            self.period_us,
            self.budget_us,
            self.lost_samples,
            self.deadline_misses,
            self.late_tensions,
            if self.late_applied > 0 {
                format!(", {} of them applied as the plant caught up", self.late_applied)
            } else {
                String::new()
            },
            self.rejected_tensions,
            if self.stopped_early { ", stopped early" } else { "" }
        );
        if self.deadline_misses > 0 {
            let causes: Vec<String> = self
                .misses_by_cause
                .iter()
                .filter(|(_, n)| **n > 0)
                .map(|(c, n)| format!("{c} {n}"))
                .collect();
            s += &format!("misses by cause: {}\n", causes.join(", "));
        }
        s += &format!(
            "{:<20} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>8}\n",
            "latency (us)", "p50", "p90", "p99", "p99.9", "p99.99", "max", "count"
        );
        for stage in Stage::ALL {
            if let Some(l) = self.latency_us.get(stage.name()) {
                s += &format!(
                    "{:<20} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>8}\n",
                    stage.name(),
                    l.p50,
                    l.p90,
                    l.p99,
                    l.p999,
                    l.p9999,
                    l.max,
                    l.count
                );
            }
        }
        if let Some(p) = &self.polling {
            s += &format!(
                "tension polling (rig.wait = \"spin\"): {} windows, {} caught the sample, {} fell back to the event; {:.1} ms of CPU polling ({:.2} % of the run)\n",
                p.windows, p.caught, p.fell_back, p.polling_ms, p.share_percent
            );
        }
        if let Some(st) = &self.steal {
            s += &format!(
                "host steal time: {:.0} ms over the run ({:.2} % of the CPUs' time)\n",
                st.steal_ms, st.share_percent
            );
        }
        s += &format!(
            "tracking: ITAE {:.6}, RMSE {:.4e} m, MAE {:.5} m; steps with a negative tension {}\n",
            self.tracking.itae, self.tracking.rmse_m, self.tracking.mae_m, self.negative_tension_steps
        );
        let a = &self.tracking_after_start;
        s += &format!(
            "tracking after the start (1 s past the ease-in): RMSE {:.4e} m, MAE {:.5} m\n",
            a.rmse_m, a.mae_m
        );
        let t = &self.tension;
        s += &format!(
            "tensions applied: negative {}, slack steps {}, saturated steps {}, infeasible steps {} (largest force error {:.1} N)\n",
            t.negative_applied, t.slack_steps, t.saturated_steps, t.infeasible_steps, t.max_force_error_n
        );
        s += &self.activity.line();
        s.push('\n');
        s += &self.estimate.line();
        s.push('\n');
        let f = &self.faults;
        if !f.schedule.is_empty() || f.safe_state_entries > 0 || f.refused.total() > 0 {
            s += &format!(
                "faults: {} injected; dropped {}, delayed {}, refused {} (no command {}, not finite {}, negative {}, over limit {}); safe-state entries {} ({} ticks braked); max error {:.4} m, recovery {}\n",
                f.schedule.len(),
                f.dropped,
                f.delayed,
                f.refused.total(),
                f.refused.no_command,
                f.refused.not_finite,
                f.refused.negative,
                f.refused.over_limit,
                f.safe_state_entries,
                f.braked_ticks,
                f.max_error_m,
                f.recovery_s.map_or("-".to_string(), |r| format!("{r:.3} s")),
            );
        }
        if let Some(r) = &self.recording {
            let messages: u64 = r.messages.values().sum();
            s += &format!(
                "recording: {} ticks, {messages} messages into {}; {} dropped{}\n",
                r.ticks,
                r.path.as_deref().unwrap_or("the live view only"),
                r.dropped,
                r.error.as_ref().map_or(String::new(), |e| format!("; error: {e}")),
            );
        }
        for w in &self.warnings {
            s += &format!("warning: {w}\n");
        }
        s
    }
}
