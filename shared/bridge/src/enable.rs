//! The drives' way to "operation enabled" and back, for a platform that hangs on them.
//!
//! In torque mode a drive that is not enabled gives no torque, so the platform is held by the
//! brakes alone, and a brake must never open on a cable without its share of the weight. The
//! bridge therefore moves all four drives together through these phases:
//!
//! - **Starting**: each drive to "switched on" (its brake closed), a fault reset where the
//!   drive file allows it; the target torque is already the pre-load.
//! - **Preloading**: "enable operation" with the target torque equal to the static tensions
//!   at the measured position (the weight's share of each cable): the drive takes up its
//!   share and opens its brake under it. After `preload_ms` with every drive enabled, the
//!   controller's tensions take over.
//! - **Running**: the controller's tensions, turned into torques.
//! - **Holding**: a drive fault, a lost bus or a drive out of OP, the rig's watchdog braking
//!   (the controller's tensions stopped), or the end of the run: every drive gets "quick stop",
//!   which holds its torque while its brake closes (0x605A). Then, by the drive file, the
//!   bridge starts again (`rejoin`) once the cause is gone, or the run ends (`end`).
//!
//! This is the bridge's software: it is not a safety function. Real winches need an STO and
//! emergency-stop chain that holds the platform whatever the software does (docs/ethercat.md).

use cdpr_ethercat::cia402::{DriveState, control};
use cdpr_ethercat::drives::OnFault;

/// Where the group of drives is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    Starting,
    Preloading {
        enabled_since: Option<u64>,
    },
    Running,
    Holding {
        cause: Cause,
        since: u64,
    },
    /// Held for good: the run ends.
    Ended {
        cause: Cause,
    },
}

/// Why the drives were stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cause {
    /// A drive (by bus position) showed a fault, with its error code (0x603F).
    DriveFault { position: usize, code: u16 },
    /// The exchange failed (lost frames, a wrong working counter) or a drive left OP.
    Bus,
    /// The rig's watchdog braked: the controller's tensions stopped.
    Watchdog,
    /// The run ended.
    Stop,
}

impl std::fmt::Display for Cause {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Cause::DriveFault { position, code } => {
                write!(f, "drive at position {position} faulted, error code {code:#06x}")
            }
            Cause::Bus => write!(
                f,
                "the bus failed (lost frames, a wrong working counter, or a drive out of OP)"
            ),
            Cause::Watchdog => write!(f, "the rig's watchdog braked (the controller's tensions stopped)"),
            Cause::Stop => write!(f, "the run ended"),
        }
    }
}

impl Phase {
    /// The phase in a few words, for the recording (a fault's drive and code are in the
    /// drives' own fields there).
    pub fn name(&self) -> &'static str {
        match self {
            Phase::Starting => "starting",
            Phase::Preloading { .. } => "pre-loading",
            Phase::Running => "running",
            Phase::Holding { cause, .. } => match cause {
                Cause::DriveFault { .. } => "holding: a drive fault",
                Cause::Bus => "holding: the bus failed",
                Cause::Watchdog => "holding: the rig's watchdog",
                Cause::Stop => "holding: the run ended",
            },
            Phase::Ended { .. } => "held for good",
        }
    }
}

/// Which torque each drive is given this exchange.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Torque {
    /// The static tensions at the measured position.
    Preload,
    /// The controller's tensions.
    Command,
    /// The last torque sent (held while the brakes close).
    Hold,
}

/// What a drive shows this exchange.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Seen {
    pub statusword: u16,
    pub error_code: u16,
}

/// The phases' decision for one exchange.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Decision {
    pub controlwords: [u16; 4],
    pub torque: Torque,
    /// The platform is (or may be) on its brakes: the state sample says braked.
    pub braked: bool,
}

/// A phase change, for the report.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Event {
    pub tick: u64,
    pub phase: Phase,
}

/// How many phase changes a run keeps (the rest are counted).
pub const EVENTS: usize = 512;

/// Consecutive failed exchanges before the drives are stopped, at least (a lost frame leaves
/// the drives on their last torque, which their own watchdog bounds): the bridge stops them
/// after half their watchdog's time of failures ([`Enabler::new`]), before it trips.
pub const BUS_FAILURES: u32 = 3;
/// Consecutive good exchanges before a rejoin after a bus failure.
pub const BUS_GOOD: u32 = 50;

/// The group's phases (see the module's text).
#[derive(Debug, Clone)]
pub struct Enabler {
    phase: Phase,
    n: usize,
    preload_ticks: u64,
    on_fault: OnFault,
    /// Alternates a fault reset's rising edge.
    reset_high: bool,
    bad_exchanges: u32,
    good_exchanges: u32,
    /// Consecutive failed exchanges that stop the drives.
    bus_failures: u32,
    pub events: Vec<Event>,
    pub events_lost: u64,
    /// Drive faults seen (position, code), once per fault.
    pub faults: Vec<(u64, usize, u16)>,
    in_fault: [bool; 4],
}

impl Enabler {
    /// `n` drives; `preload_ticks` of pre-load with all enabled before the controller's
    /// tensions take over; `watchdog_ticks`: the drives' own watchdog in exchanges.
    pub fn new(n: usize, preload_ticks: u64, watchdog_ticks: u32, on_fault: OnFault) -> Self {
        Enabler {
            phase: Phase::Starting,
            n: n.min(4),
            preload_ticks,
            on_fault,
            reset_high: false,
            bad_exchanges: 0,
            good_exchanges: 0,
            bus_failures: (watchdog_ticks / 2).max(BUS_FAILURES),
            events: Vec::with_capacity(EVENTS),
            events_lost: 0,
            faults: Vec::with_capacity(EVENTS),
            in_fault: [false; 4],
        }
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    fn enter(&mut self, tick: u64, phase: Phase) {
        self.phase = phase;
        if self.events.len() < EVENTS {
            self.events.push(Event { tick, phase });
        } else {
            self.events_lost += 1;
        }
    }

    /// The run is ending: hold.
    pub fn stop(&mut self, tick: u64) {
        if !matches!(self.phase, Phase::Ended { .. }) {
            self.enter(tick, Phase::Ended { cause: Cause::Stop });
        }
    }

    /// Whether every drive is off its torque with its brake closed (not enabled, no quick stop
    /// or fault reaction running).
    pub fn all_held(&self, seen: &[Seen]) -> bool {
        seen[..self.n].iter().all(|s| {
            !matches!(
                DriveState::from_statusword(s.statusword),
                Some(DriveState::OperationEnabled | DriveState::QuickStopActive | DriveState::FaultReactionActive)
            )
        })
    }

    /// One exchange: `seen`, what each drive (by bus position) shows; `bus_ok`: the exchange
    /// came back whole with every drive in OP; `watchdog_braked`: the rig's watchdog holds.
    pub fn step(&mut self, tick: u64, seen: &[Seen], bus_ok: bool, watchdog_braked: bool) -> Decision {
        let states: [Option<DriveState>; 4] =
            std::array::from_fn(|i| seen.get(i).and_then(|s| DriveState::from_statusword(s.statusword)));
        if bus_ok {
            self.bad_exchanges = 0;
            self.good_exchanges = self.good_exchanges.saturating_add(1);
        } else {
            self.good_exchanges = 0;
            self.bad_exchanges = self.bad_exchanges.saturating_add(1);
        }
        // A fault, once per fault, with its code.
        let mut fault = None;
        for (i, s) in states.iter().enumerate().take(self.n) {
            let faulted = matches!(s, Some(DriveState::Fault | DriveState::FaultReactionActive));
            if faulted && !self.in_fault[i] && bus_ok {
                let code = seen[i].error_code;
                if self.faults.len() < EVENTS {
                    self.faults.push((tick, i, code));
                }
                fault = Some(Cause::DriveFault { position: i, code });
            }
            if bus_ok {
                self.in_fault[i] = faulted;
            }
        }
        let hold_cause = fault
            .or((self.bad_exchanges >= self.bus_failures).then_some(Cause::Bus))
            .or(watchdog_braked.then_some(Cause::Watchdog));
        match self.phase {
            Phase::Starting | Phase::Preloading { .. } | Phase::Running => {
                if let Some(cause) = hold_cause {
                    // The watchdog while starting: the drives stay off their brakes' release.
                    if !(cause == Cause::Watchdog && self.phase == Phase::Starting) {
                        self.hold(tick, cause);
                    }
                }
            }
            Phase::Holding { cause, since } => {
                let cleared = match cause {
                    Cause::DriveFault { .. } => fault.is_none() && bus_ok,
                    Cause::Bus => self.good_exchanges >= BUS_GOOD,
                    Cause::Watchdog => !watchdog_braked && bus_ok,
                    Cause::Stop => false,
                };
                let held = self.all_held(seen);
                if held && (self.on_fault == OnFault::End || cause == Cause::Stop) {
                    self.enter(tick, Phase::Ended { cause });
                } else if held && cleared && hold_cause.is_none() && tick > since {
                    self.enter(tick, Phase::Starting);
                }
            }
            Phase::Ended { .. } => {}
        }
        // Starting -> Preloading -> Running.
        match self.phase {
            Phase::Starting => {
                let ready = bus_ok
                    && states[..self.n]
                        .iter()
                        .all(|s| matches!(s, Some(DriveState::SwitchedOn | DriveState::OperationEnabled)));
                if ready && !watchdog_braked {
                    self.enter(tick, Phase::Preloading { enabled_since: None });
                }
            }
            Phase::Preloading { enabled_since } => {
                let all = states[..self.n]
                    .iter()
                    .all(|s| *s == Some(DriveState::OperationEnabled));
                match (all, enabled_since) {
                    (true, None) => {
                        self.phase = Phase::Preloading {
                            enabled_since: Some(tick),
                        }
                    }
                    (true, Some(t)) if tick >= t + self.preload_ticks => self.enter(tick, Phase::Running),
                    (false, Some(_)) => self.phase = Phase::Preloading { enabled_since: None },
                    _ => {}
                }
            }
            _ => {}
        }
        self.reset_high = !self.reset_high;
        let mut controlwords = [control::DISABLE_VOLTAGE; 4];
        for (i, cw) in controlwords.iter_mut().enumerate().take(self.n) {
            *cw = self.controlword(states[i]);
        }
        let torque = match self.phase {
            Phase::Starting | Phase::Preloading { .. } => Torque::Preload,
            Phase::Running => Torque::Command,
            Phase::Holding { .. } | Phase::Ended { .. } => Torque::Hold,
        };
        Decision {
            controlwords,
            torque,
            braked: self.phase != Phase::Running,
        }
    }

    fn hold(&mut self, tick: u64, cause: Cause) {
        self.enter(tick, Phase::Holding { cause, since: tick });
    }

    /// The controlword for a drive in `state` in the present phase.
    fn controlword(&self, state: Option<DriveState>) -> u16 {
        use DriveState::*;
        let Some(state) = state else {
            return control::DISABLE_VOLTAGE;
        };
        match self.phase {
            Phase::Starting => match state {
                NotReadyToSwitchOn | SwitchOnDisabled => control::SHUTDOWN,
                ReadyToSwitchOn | SwitchedOn => control::SWITCH_ON,
                // Not enabled before the whole group is ready: the brake stays closed.
                OperationEnabled => control::SWITCH_ON,
                QuickStopActive | FaultReactionActive => control::QUICK_STOP,
                Fault if self.reset_high => control::FAULT_RESET,
                Fault => control::DISABLE_VOLTAGE,
            },
            Phase::Preloading { .. } | Phase::Running => match state {
                NotReadyToSwitchOn | SwitchOnDisabled => control::SHUTDOWN,
                ReadyToSwitchOn => control::SWITCH_ON,
                SwitchedOn | OperationEnabled => control::ENABLE_OPERATION,
                QuickStopActive | FaultReactionActive | Fault => control::QUICK_STOP,
            },
            Phase::Holding { .. } | Phase::Ended { .. } => control::QUICK_STOP,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seen(state: DriveState) -> Seen {
        Seen {
            statusword: state.statusword_bits(),
            error_code: 0,
        }
    }

    #[test]
    fn the_group_is_enabled_together_with_its_preload_before_the_commands() {
        let mut e = Enabler::new(4, 5, 20, OnFault::Rejoin);
        let off = [seen(DriveState::SwitchOnDisabled); 4];
        let d = e.step(0, &off, true, false);
        assert_eq!(
            (d.controlwords, d.torque, d.braked),
            ([control::SHUTDOWN; 4], Torque::Preload, true)
        );
        // Three switched on, one behind: nobody is enabled.
        let mut some = [seen(DriveState::SwitchedOn); 4];
        some[2] = seen(DriveState::ReadyToSwitchOn);
        let d = e.step(1, &some, true, false);
        assert!(d.controlwords.iter().all(|&c| c != control::ENABLE_OPERATION));
        let on = [seen(DriveState::SwitchedOn); 4];
        let d = e.step(2, &on, true, false);
        assert_eq!(d.controlwords, [control::ENABLE_OPERATION; 4]);
        let enabled = [seen(DriveState::OperationEnabled); 4];
        for k in 3..8 {
            let d = e.step(k, &enabled, true, false);
            assert_eq!(d.torque, Torque::Preload, "tick {k}: still the pre-load");
        }
        let d = e.step(8, &enabled, true, false);
        assert_eq!((d.torque, d.braked), (Torque::Command, false));
    }

    fn running() -> Enabler {
        let mut e = Enabler::new(4, 1, 20, OnFault::Rejoin);
        e.step(0, &[seen(DriveState::SwitchedOn); 4], true, false);
        for k in 1..4 {
            e.step(k, &[seen(DriveState::OperationEnabled); 4], true, false);
        }
        assert_eq!(e.phase(), Phase::Running);
        e
    }

    #[test]
    fn a_drive_fault_quick_stops_every_drive_and_rejoins_after_the_reset() {
        let mut e = running();
        let mut s = [seen(DriveState::OperationEnabled); 4];
        s[1] = Seen {
            statusword: DriveState::FaultReactionActive.statusword_bits(),
            error_code: 0x2320,
        };
        let d = e.step(10, &s, true, false);
        assert_eq!(d.controlwords, [control::QUICK_STOP; 4]);
        assert_eq!(e.faults, vec![(10, 1, 0x2320)]);
        // Brakes closed: three in switch on disabled (quick stop option 2), one in fault.
        let mut held = [seen(DriveState::SwitchOnDisabled); 4];
        held[1] = Seen {
            statusword: DriveState::Fault.statusword_bits(),
            error_code: 0x2320,
        };
        e.step(11, &held, true, false);
        assert_eq!(e.phase(), Phase::Starting);
        let resets: Vec<u16> = (12..16)
            .map(|k| e.step(k, &held, true, false).controlwords[1])
            .collect();
        assert!(resets.contains(&control::FAULT_RESET) && resets.contains(&control::DISABLE_VOLTAGE));
    }

    #[test]
    fn with_on_fault_end_the_run_ends_once_the_brakes_hold() {
        let mut e = Enabler::new(4, 1, 20, OnFault::End);
        e.step(0, &[seen(DriveState::SwitchedOn); 4], true, false);
        e.step(1, &[seen(DriveState::OperationEnabled); 4], true, false);
        e.step(2, &[seen(DriveState::OperationEnabled); 4], true, false);
        for k in 3..13 {
            e.step(k, &[seen(DriveState::OperationEnabled); 4], false, false);
        }
        assert!(matches!(e.phase(), Phase::Holding { cause: Cause::Bus, .. }));
        e.step(10, &[seen(DriveState::QuickStopActive); 4], false, false);
        assert!(matches!(e.phase(), Phase::Holding { .. }), "not while the brakes close");
        e.step(11, &[seen(DriveState::SwitchOnDisabled); 4], false, false);
        assert_eq!(e.phase(), Phase::Ended { cause: Cause::Bus });
    }

    #[test]
    fn one_lost_exchange_does_not_stop_the_drives() {
        let mut e = running();
        let d = e.step(10, &[seen(DriveState::OperationEnabled); 4], false, false);
        assert_eq!(d.torque, Torque::Command);
    }
}
