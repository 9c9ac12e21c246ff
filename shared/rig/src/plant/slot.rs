//! The slot of the plant loop: what produces each tick's measurements and takes its tensions.
//!
//! The loop ([`super::run`]) owns the clock, the budget, the waits, the late and lost books,
//! the recording and the report; what sits in the slot owns the robot's side of the tick. In
//! plant-proc that is the simulation ([`super::Simulation`]: the model's plant side, the same
//! tick the offline episode runs); in a bridge to real drives it is a bus exchange (encoder
//! counts in, target torques out). The model's safety rules come with the slot: every tension
//! that arrives is sorted by [`Slot::receive`] (the watchdog), and a tick without a good one
//! is the slot's to hold or brake.
//!
//! Every method is called on the 1 kHz path but [`Slot::report`]: none may allocate, lock,
//! log or block.

use crate::report::{BusReport, FaultReport, TrackingJson};
use cdpr_ipc::samples::DisturbanceSample;
use cdpr_model::activity::Activity;
use cdpr_model::estimation::EstimateError;
use cdpr_model::plant_side::Receipt;
use cdpr_model::tension::TensionBooks;
use cdpr_model::tick::{StateInput, TensionCommand};

/// What tick k shows the controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measured {
    /// The state as the controller is shown it (or the cable lengths it estimates it from).
    pub state: StateInput,
    /// The cable lengths and their rates, published beside the state.
    pub cable_lengths_m: [f64; 4],
    pub cable_rates_m_s: [f64; 4],
}

/// What tick k did with its tensions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Actuated {
    /// Where the tick started: the end-effector's position and velocity (the truth of a
    /// simulation; a bridge's best knowledge).
    pub position_m: [f64; 3],
    pub velocity_m_s: [f64; 3],
    /// The path's position at the tick, which the error is measured against.
    pub reference_m: [f64; 3],
    /// The tensions the cables carried during the tick, newtons.
    pub applied_n: [f64; 4],
    /// The force of the command held, and its gains version (the trace's columns).
    pub force_n: [f64; 3],
    pub gains_version: u64,
    /// The injected faults active in the tick (bit i: slot i).
    pub faults: u16,
    /// The robot cannot go on (the run ends after this tick); said in the report.
    pub failed: Option<SlotFailure>,
}

/// Why the robot's side cannot go on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SlotFailure {
    /// The simulated plant could not be integrated.
    Plant(cdpr_model::dynamics::PlantError),
    /// The drives were stopped and the drive file says to end the run (the slot's warnings
    /// say which drive and why).
    Drives(&'static str),
}

impl std::fmt::Display for SlotFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SlotFailure::Plant(e) => write!(f, "{e}"),
            SlotFailure::Drives(why) => write!(f, "the drives were stopped: {why}"),
        }
    }
}

/// The slot's part of the run's report.
#[derive(Debug, Clone, PartialEq)]
pub struct SlotReport {
    pub tracking: TrackingJson,
    pub tracking_after_start: TrackingJson,
    pub tension: TensionBooks,
    pub activity: Activity,
    pub estimate: EstimateError,
    pub faults: FaultReport,
    /// A bridge's bus books (none for a simulation).
    pub bus: Option<BusReport>,
    /// The bus exchange's latency, nanoseconds (a bridge's: `bus_exchange.hgrm`).
    pub bus_histogram: Option<hdrhistogram::Histogram<u64>>,
    /// What the slot has to say (a drive's fault, by name and code).
    pub warnings: Vec<String>,
}

/// What sits in the plant loop's slot.
pub trait Slot {
    /// Before tick k's schedule (after its definitions are taken): what the slot can do
    /// ahead of the tick. A simulation takes its measurement here (the state at the tick's
    /// start is known once the last tick is integrated); a bridge does nothing (its bus
    /// exchange is the tick's own, at the schedule).
    #[inline]
    fn prepare(&mut self, _k: u64) {}

    /// Step 1 of tick k: the measurement the controller is shown.
    fn sense(&mut self, k: u64) -> Measured;

    /// Step 2, for each tension sample that arrives during tick k: where it belongs (the
    /// watchdog's verdict; a fault may drop it).
    fn receive(&mut self, k: u64, command: &TensionCommand) -> Receipt;

    /// Step 3: tick k's own accepted command, if it came (else the slot holds or brakes);
    /// `excused`: the loop itself was late, so the watchdog does not count the tick.
    fn actuate(&mut self, k: u64, command: Option<TensionCommand>, excused: bool) -> Actuated;

    /// A disturbance definition from disturbance-proc; `false` when it is malformed (counted
    /// by the loop). Applies from the next tick.
    fn define(&mut self, definition: &DisturbanceSample) -> bool;

    /// Accepted commands that a fault discarded so far (answered, but never applied).
    fn dropped(&self) -> u64;

    /// Where the end-effector is at the run's end (the end-of-run sample).
    fn final_state(&self) -> ([f64; 3], [f64; 3]);

    /// After [`Slot::actuate`] of a recorded tick k: the slot's bus in the tick, for the
    /// recording (a bridge's; none for a simulation). A copy, on the 1 kHz path.
    fn bus_record(&self, _k: u64) -> Option<cdpr_record::frame::BusRecord> {
        None
    }

    /// After the last tick, before the end-of-run sample: what the slot does to end (a bridge
    /// applies the brakes). Not on the 1 kHz path.
    fn end(&mut self) {}

    /// The slot's part of the report of a run of `ticks`, of which `received` had their
    /// tension applied or booked late and `lost` never came (the loop's books).
    fn report(&self, ticks: u64, received: u64, lost: u64) -> SlotReport;
}
