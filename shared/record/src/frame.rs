//! What the plant's loop hands the recorder: per tick a [`TickRecord`], a late tension sample
//! when one arrives, and the gains pushes the recorder sees itself. All `Copy`, so a push into
//! the preallocated queue is a copy and never allocates.

use cdpr_ipc::samples::{GainsSample, StateSample, TensionSample};

/// The latency stages of a tick, in the order of [`TickRecord::latency_ns`] (the rig's
/// `latency::Stage::ALL`, whose names these are).
pub const STAGES: [&str; 7] = [
    "timer_wakeup",
    "plant_wakeup",
    "state_transport",
    "controller_compute",
    "tension_transport",
    "round_trip",
    "sensor_to_actuator",
];

/// One tick as the plant lived it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickRecord {
    /// The true state at the tick's start (what the tick's state sample was taken from).
    pub position_m: [f64; 3],
    pub velocity_m_s: [f64; 3],
    /// Where the path is at the tick's time.
    pub reference_m: [f64; 3],
    /// What the controller was shown: the state sample as it was sent.
    pub shown: StateSample,
    /// The tick's own tension sample, when it came in time to be applied.
    pub answer: Option<TensionSample>,
    /// The tensions the winches applied over the tick (after faults and winch dynamics), N.
    pub applied_n: [f64; 4],
    /// Each stage's latency in this tick, ns, in [`STAGES`] order; `None`: not measured (a
    /// lockstep tick has no timer, a missed tick no arrival).
    pub latency_ns: [Option<i64>; 7],
    /// The tick missed its deadline.
    pub deadline_miss: bool,
    /// Deadline misses so far in the run.
    pub deadline_misses: u64,
    /// The plant is in its safe state (brakes on).
    pub braked: bool,
    /// The fault kinds acting in the tick: bit i for `cdpr_ipc::samples::FAULT_KINDS[i]`.
    pub faults: u16,
}

/// One tick of a bridge's bus (bridge-proc's slot; a simulation has none): the tick's
/// process-data exchange, the bus books so far, and what each drive showed and was sent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BusRecord {
    pub tick: u64,
    pub t_s: f64,
    /// The exchange came back whole (working counter as expected, every drive in OP).
    pub exchanged: bool,
    /// The frame came back at all (else the working counter is 0 and the drives' fields are
    /// the last ones seen).
    pub returned: bool,
    pub working_counter: u16,
    pub expected_working_counter: u16,
    /// From queued to back, ns (None: the frame was given up at the deadline).
    pub round_trip_ns: Option<u64>,
    /// The books so far.
    pub exchanges: u64,
    pub lost_exchanges: u64,
    pub wkc_mismatches: u64,
    pub not_op: u64,
    pub stray_replies: u64,
    /// The group's phase (the bridge's words: "running the controller's tensions", ...).
    pub phase: &'static str,
    /// Drives on the bus (the arrays' first `drives` entries count).
    pub drives: u8,
    /// Per drive, in bus order: its CiA 402 state's name, statusword, error code (0x603F),
    /// the target torque sent in this exchange and the actual torque read (per mille of the
    /// rated torque), the encoder count (unwrapped).
    pub states: [&'static str; 4],
    pub statusword: [u16; 4],
    pub error_code: [u16; 4],
    pub target_permille: [i16; 4],
    pub actual_permille: [i16; 4],
    pub position_counts: [i64; 4],
}

/// One entry of the recorder's queue. Unboxed on purpose: the queue's slots are allocated once,
/// and a push is a copy into one (a box would allocate on the loop, every tick).
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Entry {
    Tick(TickRecord),
    /// A tension sample that came after its tick's budget (counted late, never applied).
    Late(TensionSample),
    /// A gains push, as the controller received it.
    Gains(GainsSample),
    /// A bridge's bus in the tick (after the tick's own record).
    Bus(BusRecord),
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_recordings_stage_order_is_the_books() {
        // The plant's loop stores each tick's stage at `stage as usize`; the recording names
        // the slots by `STAGES`.
        for (i, s) in cdpr_latency::Stage::ALL.iter().enumerate() {
            assert_eq!(*s as usize, i);
            assert_eq!(s.name(), super::STAGES[i]);
        }
    }
}
