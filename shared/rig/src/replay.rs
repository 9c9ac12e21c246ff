//! Replay: a recording's states fed through the controller side offline, in tick order, as
//! controller-proc took them, with the gains pushes it took (each offered before the tick
//! after which the recording shows it in use, which is when controller-proc switched), and
//! every tick's tensions compared with the recorded answer, bit for bit.

use crate::convert;
use cdpr_model::controller_side::ControllerSide;
use cdpr_model::scenario::Scenario;
use cdpr_record::reader::Reading;
use std::collections::BTreeMap;

/// Why a recording cannot be replayed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error(
        "the recording has no ticks (no {} messages)",
        cdpr_record::channels::CONTROLLER_INPUT
    )]
    Empty,
    #[error(
        "the recording does not hold every tick (tick {missing} is missing; it keeps every {every}-th): replay needs every state the controller took"
    )]
    Gaps { missing: u64, every: String },
    #[error("the controller cannot be built: {0}")]
    Controller(#[from] cdpr_model::sensing::EstimatorError),
}

/// A tick whose replayed answer is not the recorded one.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Difference {
    pub tick: u64,
    pub recorded_status: u64,
    pub replayed_status: u64,
    pub recorded_n: [f64; 4],
    pub replayed_n: [f64; 4],
}

/// What a replay found.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ReplayReport {
    pub ticks: u64,
    /// Ticks with a recorded answer (on time or late), compared.
    pub compared: u64,
    /// Ticks whose answer the recording does not have (it never reached the plant).
    pub unrecorded: u64,
    pub differing: u64,
    pub first_difference: Option<Difference>,
    /// The largest tension difference over the compared ticks, N.
    pub max_difference_n: f64,
    /// Gains pushes replayed.
    pub gains_switches: u64,
}

impl ReplayReport {
    pub fn lines(&self) -> Vec<String> {
        let mut lines = vec![format!(
            "replayed {} ticks: {} compared, {} differing, {} without a recorded answer, {} gains switches; largest tension difference {:.3e} N",
            self.ticks, self.compared, self.differing, self.unrecorded, self.gains_switches, self.max_difference_n
        )];
        if let Some(d) = &self.first_difference {
            lines.push(format!(
                "first differing tick {}: recorded {:?} (status {}), replayed {:?} (status {})",
                d.tick, d.recorded_n, d.recorded_status, d.replayed_n, d.replayed_status
            ));
        }
        lines
    }
}

/// Same value, or both NaN (a NaN command is as recorded when it replays as NaN).
fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

/// Replays `reading` through the controller of `scenario`.
pub fn replay(reading: &Reading, scenario: &Scenario) -> Result<ReplayReport, ReplayError> {
    if reading.inputs.is_empty() {
        return Err(ReplayError::Empty);
    }
    for (i, input) in reading.inputs.iter().enumerate() {
        if input.tick != i as u64 {
            return Err(ReplayError::Gaps {
                missing: i as u64,
                every: reading.run.get("record_every").cloned().unwrap_or_else(|| "?".into()),
            });
        }
    }
    let mut side = ControllerSide::new(scenario)?;
    let gains: BTreeMap<u64, _> = reading.gains.iter().map(|g| (g.version, g.sample())).collect();
    let mut report = ReplayReport {
        ticks: reading.inputs.len() as u64,
        compared: 0,
        unrecorded: 0,
        differing: 0,
        first_difference: None,
        max_difference_n: 0.0,
        gains_switches: 0,
    };
    for input in &reading.inputs {
        let tick = input.tick;
        // The recording shows new gains from the tick after the switch: offer them now, so
        // they take over at this tick's end, as they did.
        if let Some(next) = reading.answers.get(&(tick + 1))
            && next.gains_version != side.answered_with()
            && let Some(g) = gains.get(&next.gains_version)
        {
            // A refusal is counted by the controller side, as it was by controller-proc.
            let _ = side.offer_gains(g.version, convert::gains(g));
        }
        // What controller-proc does with the sample: the contract's rules, then the tick.
        let (answer, _) = crate::controller::answer(&mut side, &input.sample(), 0);
        side.end_tick();
        let Some(recorded) = reading.answers.get(&tick) else {
            report.unrecorded += 1;
            continue;
        };
        report.compared += 1;
        let (status, tensions) = (answer.status, answer.tensions_n);
        let equal = status == recorded.status && (0..4).all(|i| same(tensions[i], recorded.tensions_n[i]));
        if !equal {
            report.differing += 1;
            report.first_difference.get_or_insert(Difference {
                tick,
                recorded_status: recorded.status,
                replayed_status: status,
                recorded_n: recorded.tensions_n,
                replayed_n: tensions,
            });
        }
        for (a, b) in tensions.iter().zip(&recorded.tensions_n) {
            let d = (a - b).abs();
            if d.is_finite() {
                report.max_difference_n = report.max_difference_n.max(d);
            }
        }
    }
    report.gains_switches = side.events().gains_applied;
    Ok(report)
}
