//! plant-proc's slot: the simulated robot, the model's plant side (`cdpr_model::plant_side`,
//! the same tick the offline episode and the tuner run), with the path it is measured against
//! and the disturbance and faults that disturbance-proc defines.

use super::slot::{Actuated, Measured, Slot, SlotFailure, SlotReport};
use crate::convert;
use crate::report::{FaultReport, RunReport};
use cdpr_ipc::samples::DisturbanceSample;
use cdpr_model::disturbance::Disturbance;
use cdpr_model::fault::Schedule;
use cdpr_model::plant_side::{PlantSide, Receipt, TickInputs};
use cdpr_model::safety::SafetySettings;
use cdpr_model::scenario::Scenario;
use cdpr_model::sensing::EstimatorError;
use cdpr_model::tick::TensionCommand;
use cdpr_model::trajectory::Path;

/// The simulation in the plant loop's slot.
pub struct Simulation {
    side: PlantSide,
    trajectory: Path,
    dt_s: f64,
    disturbance: Disturbance,
    /// The schedule the run started with (the report lists it).
    schedule: Schedule,
    /// Tick k's measurement, taken ahead of its schedule ([`Slot::prepare`]).
    prepared: Option<(u64, Measured)>,
}

impl Simulation {
    /// The plant of `scenario` with the run's first disturbance and fault schedule.
    pub fn new(
        scenario: &Scenario,
        safety: &SafetySettings,
        disturbance: Disturbance,
        schedule: Schedule,
    ) -> Result<Self, EstimatorError> {
        Ok(Simulation {
            side: PlantSide::new(scenario, safety, &schedule)?.publishing_lengths(),
            trajectory: scenario.trajectory,
            dt_s: scenario.dt_s,
            disturbance,
            schedule,
            prepared: None,
        })
    }
}

impl Simulation {
    /// Tick k's measurement: the model's plant side reads its sensors.
    #[inline]
    fn measure(&mut self, k: u64) -> Measured {
        let state = self.side.sense(k);
        Measured {
            state,
            cable_lengths_m: (*self.side.lengths_m()).into(),
            cable_rates_m_s: (*self.side.rates_m_s()).into(),
        }
    }

    /// Whether a definition is one the simulation takes.
    pub fn accepts(d: &DisturbanceSample) -> bool {
        convert::disturbance(d).is_some() && convert::schedule(d).is_some()
    }

    /// The disturbance and faults of an accepted definition.
    pub fn definition(d: &DisturbanceSample) -> (Disturbance, Schedule) {
        match (convert::disturbance(d), convert::schedule(d)) {
            (Some(v), Some(f)) => (v, f),
            _ => Self::undisturbed(),
        }
    }

    /// No disturbance and no faults (no definition came).
    pub fn undisturbed() -> (Disturbance, Schedule) {
        (Disturbance::None, Schedule::default())
    }
}

impl Slot for Simulation {
    /// The simulated sensors read the state at tick k's start, which is known once tick k-1
    /// is integrated: the measurement is taken here, before the tick's schedule, and the
    /// simulation's own cost stays out of the sensor-to-actuator time (as a real drive's
    /// encoders are latched at the bus's SYNC0, not read by the loop).
    #[inline]
    fn prepare(&mut self, k: u64) {
        self.prepared = Some((k, self.measure(k)));
    }

    #[inline]
    fn sense(&mut self, k: u64) -> Measured {
        match self.prepared.take() {
            Some((tick, measured)) if tick == k => measured,
            _ => self.measure(k),
        }
    }

    #[inline]
    fn receive(&mut self, k: u64, command: &TensionCommand) -> Receipt {
        self.side.receive(k, command)
    }

    #[inline]
    fn actuate(&mut self, k: u64, command: Option<TensionCommand>, excused: bool) -> Actuated {
        let t_s = k as f64 * self.dt_s;
        let inputs = TickInputs {
            desired_m: self.trajectory.at(t_s).position_m,
            disturbance_n: self.disturbance.at(t_s),
        };
        // The tick's record gives the state it started from, with the tick's own tensions.
        let start = self.side.plant().state;
        let out = self.side.step(k, command, excused, &inputs, None);
        let held = self.side.held();
        Actuated {
            position_m: start.position_m.into(),
            velocity_m_s: start.velocity_m_s.into(),
            reference_m: inputs.desired_m.into(),
            applied_n: out.applied_n.into(),
            force_n: held.force_n.into(),
            gains_version: held.gains_version,
            faults: self.side.active_faults(),
            failed: out.failed.map(SlotFailure::Plant),
        }
    }

    /// Decoded without allocating.
    fn define(&mut self, d: &DisturbanceSample) -> bool {
        match (convert::disturbance(d), convert::fault_slots(d)) {
            (Some(v), Some((seed, faults))) => {
                self.disturbance = v;
                self.side.redefine_faults(seed, &faults);
                true
            }
            _ => false,
        }
    }

    fn dropped(&self) -> u64 {
        self.side.books().dropped
    }

    fn final_state(&self) -> ([f64; 3], [f64; 3]) {
        let s = self.side.plant().state;
        (s.position_m.into(), s.velocity_m_s.into())
    }

    fn report(&self, ticks: u64, received: u64, lost: u64) -> SlotReport {
        let books = *self.side.books();
        let mut faults = FaultReport::new(&self.schedule);
        faults.dropped = books.dropped;
        faults.delayed = books.delayed;
        faults.slack_steps = books.policy_slack_steps;
        faults.max_error_m = books.max_error_m();
        faults.nan_applied = books.nan_applied;
        faults.finish(
            self.side.watchdog(),
            ticks,
            received,
            lost + books.dropped,
            books.tension.negative_applied,
        );
        (faults.recovery_s, faults.recovered) = self.side.recovery(ticks as f64 * self.dt_s);
        SlotReport {
            tracking: RunReport::tracking(&self.side.metrics()),
            tracking_after_start: RunReport::tracking(&self.side.metrics_after_start()),
            tension: books.tension,
            activity: self.side.activity(),
            estimate: self.side.estimate(),
            faults,
            bus: None,
            bus_histogram: None,
            warnings: Vec::new(),
        }
    }
}
