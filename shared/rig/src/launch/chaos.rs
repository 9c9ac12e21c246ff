//! The chaos soak's supervisor and verdict (`rig-proc soak --chaos`): the plan's process
//! events carried out on the running rig (SIGKILL and a restart, SIGSTOP and SIGCONT, of
//! controller-proc and disturbance-proc), each said in the report's `launch.actions`; after
//! the run, what must hold whatever happened: every tick accounted for, no NaN or negative
//! tension applied, every brake after an event released and the error back under 5 mm within
//! `rejoin-s` + 1 s, the recording complete.

use super::Running;
use crate::chaos::{Action, Plan, Target};
use std::path::Path;

/// What is due later: a restart, or a SIGCONT.
#[derive(Debug, Clone, Copy)]
enum Due {
    Restart(Target),
    Continue(Target),
}

/// Carries out a plan's events as the run's seconds pass.
pub struct Supervisor {
    plan: Plan,
    next: usize,
    due: Vec<(f64, Due)>,
    /// Restarts that failed, said in the verdict.
    pub errors: Vec<String>,
}

impl Supervisor {
    pub fn new(plan: Plan) -> Self {
        Self {
            plan,
            next: 0,
            due: Vec::new(),
            errors: Vec::new(),
        }
    }

    /// Everything due by `t_s` (seconds since the launch).
    pub fn tick(&mut self, r: &mut Running, t_s: f64) {
        while let Some(e) = self.plan.events.get(self.next).filter(|e| e.at_s <= t_s).copied() {
            self.next += 1;
            let name = e.target.name();
            let p = process(r, e.target);
            let pid = p.pid();
            match e.action {
                Action::Kill { down_s } => {
                    p.signal(libc::SIGKILL);
                    r.act(&format!("chaos: {name} (pid {pid}) SIGKILL"));
                    self.due.push((t_s + down_s, Due::Restart(e.target)));
                }
                Action::Stop { for_s } => {
                    p.signal(libc::SIGSTOP);
                    r.act(&format!("chaos: {name} (pid {pid}) SIGSTOP"));
                    self.due.push((t_s + for_s, Due::Continue(e.target)));
                }
            }
        }
        let (now, later): (Vec<_>, Vec<_>) = self.due.iter().partition(|(at, _)| *at <= t_s);
        self.due = later;
        for (_, due) in now {
            match due {
                Due::Restart(Target::Controller) => {
                    if let Err(e) = r.restart_controller() {
                        self.errors.push(format!("restarting controller-proc: {e}"));
                    }
                }
                Due::Restart(Target::Disturbance) => {
                    if let Err(e) = r.restart_disturbance() {
                        self.errors.push(format!("restarting disturbance-proc: {e}"));
                    }
                }
                Due::Continue(target) => {
                    let p = process(r, target);
                    let pid = p.pid();
                    p.signal(libc::SIGCONT);
                    r.act(&format!("chaos: {} (pid {pid}) SIGCONT", target.name()));
                }
            }
        }
    }

    /// Events carried out.
    pub fn done(&self) -> usize {
        self.next
    }
}

fn process(r: &mut Running, t: Target) -> &mut super::Process {
    match t {
        Target::Controller => &mut r.controller,
        Target::Disturbance => &mut r.disturbance,
    }
}

/// The chaos soak's verdict: lines for the reader, and what failed.
#[derive(Debug, Default)]
pub struct Verdict {
    pub lines: Vec<String>,
    pub failures: Vec<String>,
}

impl Verdict {
    fn check(&mut self, ok: bool, line: String) {
        self.lines.push(format!("{} {line}", if ok { "ok  " } else { "FAIL" }));
        if !ok {
            self.failures.push(line);
        }
    }
}

/// Seconds after a brake's release within which the error must be back under 5 mm, beyond
/// `rejoin-s`.
pub const REJOIN_MARGIN_S: f64 = 1.0;
/// The error a rejoin must come back under, metres.
pub const REJOINED_M: f64 = 5e-3;

/// Reads the run's report and recording in `dir` and checks them against the plan.
pub fn verdict(dir: &Path, plan: &Plan, rejoin_s: f64, record_every: u64, supervisor: &Supervisor) -> Verdict {
    let mut v = Verdict::default();
    for e in &supervisor.errors {
        v.check(false, e.clone());
    }
    let report: serde_json::Value = match std::fs::read_to_string(dir.join("report.json"))
        .map_err(|e| e.to_string())
        .and_then(|t| serde_json::from_str(&t).map_err(|e| e.to_string()))
    {
        Ok(r) => r,
        Err(e) => {
            v.check(false, format!("report.json: {e}"));
            return v;
        }
    };
    let f = &report["faults"];
    let n = |v: &serde_json::Value| v.as_u64().unwrap_or(u64::MAX);
    let (sent, received, lost) = (
        n(&f["ticks_sent"]),
        n(&f["ticks_received"]),
        n(&f["ticks_lost_counted"]),
    );
    v.check(
        sent == received.saturating_add(lost),
        format!("every tick accounted for: {sent} sent = {received} received + {lost} lost"),
    );
    let (nan, negative) = (n(&f["nan_applied"]), n(&f["negative_tension_applied"]));
    v.check(
        nan == 0 && negative == 0,
        format!("tensions applied: {nan} ticks with a NaN, {negative} with a negative one"),
    );
    v.check(
        supervisor.done() == plan.events.len(),
        format!(
            "{} of {} process events carried out",
            supervisor.done(),
            plan.events.len()
        ),
    );
    let ticks = n(&report["ticks"]);
    let period_s = report["period_us"].as_f64().unwrap_or(1e3) * 1e-6;
    let reading = match cdpr_record::reader::read(&dir.join("run.mcap")) {
        Ok(r) => r,
        Err(e) => {
            v.check(false, format!("the recording: {e}"));
            return v;
        }
    };
    let expected = ticks.div_ceil(record_every.max(1));
    v.check(
        reading.end.is_some() && reading.dropped == 0 && reading.inputs.len() as u64 == expected,
        format!(
            "the recording: closed {}, {} entries dropped, {} of {expected} recorded ticks",
            reading.end.is_some(),
            reading.dropped,
            reading.inputs.len()
        ),
    );
    let brakes = report["faults"]["safe_state"].as_array().cloned().unwrap_or_default();
    let mut worst: f64 = 0.0;
    let failed_before = v.failures.len();
    for e in plan.events.iter().filter(|e| e.target == Target::Controller) {
        let away = e.action.away_s();
        // The brake the event caused: within the start-up's offset of the event's time.
        let brake = brakes.iter().find(|b| {
            let t = b["t_s"].as_f64().unwrap_or(f64::NAN);
            t >= e.at_s - 3.0 && t <= e.at_s + away + 3.0
        });
        let Some(brake) = brake else {
            v.check(false, format!("event at {:.2} s: no brake followed it", e.at_s));
            continue;
        };
        let Some(left) = brake["left_tick"].as_u64() else {
            v.check(false, format!("event at {:.2} s: the brakes never released", e.at_s));
            continue;
        };
        let released_s = left as f64 * period_s;
        let back = reading
            .errors
            .iter()
            .find(|(t, err)| *t >= released_s && *err < REJOINED_M)
            .map(|(t, _)| t - released_s);
        match back {
            Some(after) if after <= rejoin_s + REJOIN_MARGIN_S => worst = worst.max(after),
            Some(after) => v.check(
                false,
                format!(
                    "event at {:.2} s: the error came back under 5 mm {after:.2} s after the release",
                    e.at_s
                ),
            ),
            None => v.check(
                false,
                format!("event at {:.2} s: the error never came back under 5 mm", e.at_s),
            ),
        }
    }
    let controller_events = plan.events.iter().filter(|e| e.target == Target::Controller).count();
    let all_back = v.failures.len() == failed_before;
    v.check(
        all_back,
        format!(
            "{controller_events} controller events (and {} of disturbance-proc): every brake released and the error under 5 mm within {:.2} s of it, the slowest {worst:.2} s",
            plan.events.len() - controller_events,
            rejoin_s + REJOIN_MARGIN_S
        ),
    );
    v
}
