//! The plant loop: the rig's clock and the transport around a slot for the robot's side.
//!
//! - [`slot`]: what sits in the slot ([`Slot`]): it measures each tick and takes its tensions;
//! - [`simulation`]: plant-proc's slot, the simulated robot ([`Simulation`]);
//! - `ports`: the loop's ends of the rig's services and the wait for its peers;
//! - `tick_loop`: the ticks themselves, their books and the report;
//! - [`args`]: plant-proc's command line.
//!
//! [`run`] is the loop with any slot; [`run_simulation`] is plant-proc's. The loop owns the
//! clock, the budget, the waits, the late and lost books, the recording and the report, so a
//! bridge to real drives puts a bus exchange in the slot and keeps all of that. docs/ipc.md
//! states the timing contract it implements.

pub mod args;
mod ports;
pub mod simulation;
pub mod slot;
mod tick_loop;

pub use args::{IntervalOptions, PlantArgs};
pub use simulation::Simulation;
pub use slot::Slot;
pub use tick_loop::{DRAIN_NS, MISS_LOG_CAPACITY};

use crate::misses::Miss;
use crate::report::{RunReport, TraceRow};
use crate::{Mode, RigError};
use cdpr_config::RigSection;
use cdpr_ipc::samples::DisturbanceSample;
use cdpr_latency::StageHistograms;
use cdpr_model::scenario::Scenario;
use cdpr_record::writer::{RecordOptions, RunInfo};
use iceoryx2::prelude::*;
use ports::Ports;
use std::sync::atomic::AtomicBool;
use tick_loop::PlantLoop;

/// What the plant loop runs, whatever is in its slot.
#[derive(Debug, Clone)]
pub struct PlantOptions {
    pub rig: RigSection,
    pub mode: Mode,
    /// The tick's period, seconds.
    pub period_s: f64,
    pub ticks: u64,
    /// Wait for disturbance-proc's definition before the first tick (else: no disturbance
    /// until one arrives).
    pub wait_for_disturbance: bool,
    /// Keep a per-tick trace (preallocated; written after the run).
    pub trace: bool,
    /// Write interval logs (long runs).
    pub intervals: Option<IntervalOptions>,
    /// Record the run (an MCAP file and/or the live view).
    pub record: Option<(RecordOptions, RunInfo)>,
}

/// A finished run.
#[derive(Debug)]
pub struct PlantRun {
    pub report: RunReport,
    pub histograms: StageHistograms,
    pub trace: Vec<TraceRow>,
    /// The deadline misses with their causes, in the order they were attributed.
    pub misses: Vec<Miss>,
    /// A bridge's bus exchange latency, nanoseconds.
    pub bus_histogram: Option<hdrhistogram::Histogram<u64>>,
}

impl PlantRun {
    /// Writes the run directory: report.json, one .hgrm per stage, misses.csv, and trace.csv
    /// if `trace` (even a run without ticks gets its header).
    pub fn write(&self, dir: &std::path::Path, dt_s: f64, trace: bool) -> Result<(), RigError> {
        self.report.write(dir, &self.histograms)?;
        if let Some(h) = &self.bus_histogram {
            crate::report::write_histogram(dir, crate::report::BUS_EXCHANGE, h)?;
        }
        crate::report::write_misses(dir, &self.misses, dt_s)?;
        if trace {
            crate::report::write_trace(dir, &self.trace)?;
        }
        Ok(())
    }
}

/// How a slot comes to be once the peers are there: `accepts` says which disturbance
/// definitions it takes (the loop waits for one when `wait_for_disturbance`), `make` builds
/// it from the last one accepted (none: the slot's own default).
pub struct SlotMaker<S, F: FnOnce(Option<&DisturbanceSample>) -> Result<S, RigError>> {
    pub accepts: fn(&DisturbanceSample) -> bool,
    pub make: F,
}

/// plant-proc's run: the simulation of `scenario` in the slot.
pub fn run_simulation(opts: &PlantOptions, scenario: &Scenario, stop: &AtomicBool) -> Result<PlantRun, RigError> {
    let safety = opts.rig.safety();
    run(
        opts,
        stop,
        SlotMaker {
            accepts: Simulation::accepts,
            make: |first: Option<&DisturbanceSample>| {
                let (disturbance, schedule) = first.map_or_else(Simulation::undisturbed, Simulation::definition);
                Simulation::new(scenario, &safety, disturbance, schedule)
                    .map_err(|source| RigError::Sensor { side: "plant", source })
            },
        },
    )
}

/// Runs the loop with the slot `maker` makes, until `ticks` are done, `stop` is set, or
/// another process asks to stop.
pub fn run<S: Slot>(
    opts: &PlantOptions,
    stop: &AtomicBool,
    maker: SlotMaker<S, impl FnOnce(Option<&DisturbanceSample>) -> Result<S, RigError>>,
) -> Result<PlantRun, RigError> {
    let (_node, ports) = Ports::open(&opts.rig.name)?;
    // SAFETY: the descriptor is only polled, never closed, and only while the listener (which
    // owns it and never changes it) lives: as long as the loop that holds both.
    let tension_fd = unsafe { ports.tension_listener.file_descriptor().native_handle() };
    // The recorder (and the live view) start before the peers, so a viewer can connect first.
    let (tap, recorder) = match &opts.record {
        Some((options, info)) => {
            let (tap, recorder) = crate::recording::start(options, info.clone())?;
            if let Some(port) = recorder.live_port {
                eprintln!("plant-proc: live view on ws://127.0.0.1:{port} (Foxglove: open connection)");
            }
            (Some(tap), Some(recorder))
        }
        None => (None, None),
    };
    let ran = (|| {
        let mut warnings = Vec::new();
        let first = ports::wait_for_peers(opts, &ports, stop, maker.accepts, &mut warnings)?;
        let slot = (maker.make)(first.as_ref())?;
        let seq = first.as_ref().map(|d| d.seq);
        PlantLoop::new(opts, ports, tension_fd, slot, tap, warnings, seq)?.run(stop)
    })();
    let Some(recorder) = recorder else {
        return ran.map(|(run, _)| run);
    };
    // The recording is finished whatever the run's end, so what was recorded is kept.
    let (mut run, tap) = match ran {
        Ok(r) => r,
        Err(e) => {
            recorder.abandon();
            return Err(e);
        }
    };
    let Some(tap) = tap else {
        return Ok(run);
    };
    match recorder.finish(tap) {
        Ok(summary) => run.report.recording = Some(summary.report()),
        Err(e) => run.report.warnings.push(format!("the recording is incomplete: {e}")),
    }
    Ok(run)
}

#[cfg(test)]
mod tests {
    //! The same loop with a second, minimal slot: a robot held still at its start, which
    //! takes every tick's tensions and applies nothing. The loop's books must not care.

    use super::slot::{Actuated, Measured, SlotReport};
    use super::*;
    use crate::controller::{self, ControllerOptions};
    use crate::report::{FaultReport, TrackingJson};
    use cdpr_model::fault::Schedule;
    use cdpr_model::plant_side::Receipt;
    use cdpr_model::tick::{StateInput, TensionCommand};
    use std::cell::RefCell;
    use std::rc::Rc;

    /// What the held robot saw: each accepted command's tick, and whether its tensions were
    /// finite.
    #[derive(Default)]
    struct Seen {
        accepted: Vec<u64>,
        finite: bool,
        actuated: Vec<(u64, bool)>,
    }

    struct HeldStill {
        scenario: Scenario,
        seen: Rc<RefCell<Seen>>,
    }

    impl Slot for HeldStill {
        fn sense(&mut self, k: u64) -> Measured {
            let p = self.scenario.initial.position_m;
            Measured {
                state: StateInput {
                    tick: k,
                    t_s: k as f64 * self.scenario.dt_s,
                    period_s: self.scenario.dt_s,
                    braked: false,
                    exact: false,
                    position_m: p,
                    velocity_m_s: self.scenario.initial.velocity_m_s,
                    lengths_m: self.scenario.frame.cable_lengths(&p),
                },
                cable_lengths_m: self.scenario.frame.cable_lengths(&p).into(),
                cable_rates_m_s: [0.0; 4],
            }
        }

        fn receive(&mut self, k: u64, c: &TensionCommand) -> Receipt {
            match c.tick.cmp(&k) {
                std::cmp::Ordering::Less => Receipt::Late,
                std::cmp::Ordering::Greater => Receipt::Early,
                std::cmp::Ordering::Equal => {
                    let mut seen = self.seen.borrow_mut();
                    seen.accepted.push(k);
                    seen.finite &= c.tensions_n.iter().all(|t| t.is_finite());
                    Receipt::Accepted
                }
            }
        }

        fn actuate(&mut self, k: u64, command: Option<TensionCommand>, _excused: bool) -> Actuated {
            self.seen.borrow_mut().actuated.push((k, command.is_some()));
            let p = self.scenario.initial.position_m.into();
            Actuated {
                position_m: p,
                velocity_m_s: [0.0; 3],
                reference_m: p,
                applied_n: command.map_or([0.0; 4], |c| c.tensions_n.into()),
                force_n: command.map_or([0.0; 3], |c| c.force_n.into()),
                gains_version: 0,
                faults: 0,
                failed: None,
            }
        }

        fn define(&mut self, _: &DisturbanceSample) -> bool {
            true
        }

        fn dropped(&self) -> u64 {
            0
        }

        fn final_state(&self) -> ([f64; 3], [f64; 3]) {
            (self.scenario.initial.position_m.into(), [0.0; 3])
        }

        fn report(&self, ticks: u64, received: u64, lost: u64) -> SlotReport {
            let mut faults = FaultReport::new(&Schedule::default());
            faults.ticks_sent = ticks;
            faults.ticks_received = received;
            faults.ticks_lost_counted = lost;
            SlotReport {
                tracking: TrackingJson::default(),
                tracking_after_start: TrackingJson::default(),
                tension: Default::default(),
                activity: Default::default(),
                estimate: Default::default(),
                faults,
                bus: None,
                bus_histogram: None,
                warnings: Vec::new(),
            }
        }
    }

    #[test]
    fn the_loop_drives_a_second_slot_and_books_every_tick_of_it() {
        let scenario = Scenario::paper();
        let rig = RigSection {
            name: format!("t-slot-{}", std::process::id()),
            ..RigSection::default()
        };
        let ticks = 300;
        let opts = PlantOptions {
            rig: rig.clone(),
            mode: Mode::Lockstep,
            period_s: scenario.dt_s,
            ticks,
            wait_for_disturbance: false,
            trace: true,
            intervals: None,
            record: None,
        };
        let stop = AtomicBool::new(false);
        let controller = {
            let opts = ControllerOptions {
                scenario,
                rig,
                stale_exit: Some(std::time::Duration::from_secs(20)),
            };
            std::thread::spawn(move || {
                let stop = AtomicBool::new(false);
                controller::run(&opts, &stop, &mut |_| {}).1
            })
        };
        let seen = Rc::new(RefCell::new(Seen {
            finite: true,
            ..Seen::default()
        }));
        let slot = HeldStill {
            scenario,
            seen: seen.clone(),
        };
        let run = run(
            &opts,
            &stop,
            SlotMaker {
                accepts: |_| true,
                make: |first| {
                    assert!(first.is_none(), "no disturbance-proc on this rig");
                    Ok(slot)
                },
            },
        )
        .expect("the loop runs");
        controller
            .join()
            .expect("the controller's thread")
            .expect("the controller ends with the run");
        let seen = seen.borrow();
        let every: Vec<u64> = (0..ticks).collect();
        assert_eq!(seen.accepted, every, "every tick's own command, in order");
        assert!(seen.finite);
        assert!(seen.actuated.iter().all(|&(_, applied)| applied));
        let r = &run.report;
        assert_eq!((r.ticks, r.lost_samples, r.rejected_tensions), (ticks, 0, 0));
        assert_eq!((r.faults.ticks_sent, r.faults.ticks_received), (ticks, ticks));
        assert_eq!(run.trace.len(), ticks as usize);
        assert!(run.trace.iter().all(|t| t.applied && t.on_time));
        assert_eq!(run.histograms.histogram(cdpr_latency::Stage::RoundTrip).len(), ticks);
    }
}
