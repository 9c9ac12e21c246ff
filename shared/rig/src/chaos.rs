//! The chaos soak's plan (`scripts/soak.sh --chaos`): one seeded schedule of what goes wrong,
//! computed the same by the launcher's supervisor (which kills, stops and restarts
//! controller-proc and disturbance-proc) and by disturbance-proc (which injects the faults,
//! more than a definition holds, as a rolling window over the run). The same seed and
//! duration give the same plan, printed at the start so that a failure can be replayed.
//!
//! Faults stay out of the windows around the process events (from 3 s before one to
//! `rejoin-s` + 4 s after the process is back), so that each restart's recovery is measured on
//! its own; times of faults are simulated seconds, of events seconds since the launch (the two
//! differ by the start-up, under 3 s).

use cdpr_model::Vec3;
use cdpr_model::fault::{Fault, FaultKind, MAX_FAULTS, Schedule};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::fmt::Write as _;

/// Which process an event is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    Controller,
    Disturbance,
}

impl Target {
    pub fn name(self) -> &'static str {
        match self {
            Target::Controller => "controller-proc",
            Target::Disturbance => "disturbance-proc",
        }
    }
}

/// What happens to it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// SIGKILL, and a new process `down_s` later.
    Kill { down_s: f64 },
    /// SIGSTOP, and SIGCONT `for_s` later.
    Stop { for_s: f64 },
}

impl Action {
    /// How long the process is away.
    pub fn away_s(self) -> f64 {
        match self {
            Action::Kill { down_s } => down_s,
            Action::Stop { for_s } => for_s,
        }
    }
}

/// One process event.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Event {
    /// Seconds since the launch.
    pub at_s: f64,
    pub target: Target,
    pub action: Action,
}

/// The plan of a chaos soak.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub seed: u64,
    pub duration_s: f64,
    pub events: Vec<Event>,
    /// Every fault of the run, by start.
    pub faults: Vec<Fault>,
}

/// Seconds kept free of faults before an event and after its process is back (plus rejoin-s).
const QUIET_BEFORE_S: f64 = 3.0;
const QUIET_AFTER_S: f64 = 4.0;

impl Plan {
    /// The plan of seed `seed` for a run of `duration_s`, whose controller rejoins the path in
    /// `rejoin_s`: a process event every 15-35 s from 10 s on (until 15 s before the end), a
    /// fault every 1-4 s in between.
    pub fn new(seed: u64, duration_s: f64, rejoin_s: f64) -> Plan {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut events = Vec::new();
        let mut at = 10.0 + rng.random_range(0.0..5.0);
        while at < duration_s - 15.0 {
            let target = if rng.random_bool(0.7) {
                Target::Controller
            } else {
                Target::Disturbance
            };
            let action = if rng.random_bool(0.5) {
                Action::Kill {
                    down_s: rng.random_range(0.2..2.0),
                }
            } else {
                Action::Stop {
                    for_s: rng.random_range(0.05..1.0),
                }
            };
            events.push(Event {
                at_s: at,
                target,
                action,
            });
            at += rng.random_range(15.0..35.0);
        }
        let quiet = |t: f64, d: f64| {
            events.iter().any(|e| {
                let (from, to) = (
                    e.at_s - QUIET_BEFORE_S,
                    e.at_s + e.action.away_s() + rejoin_s + QUIET_AFTER_S,
                );
                t < to && t + d > from
            })
        };
        let mut faults = Vec::new();
        let mut t = 3.0;
        while t < duration_s - 2.0 {
            let f = random_fault(&mut rng, t);
            if !quiet(f.start_s, f.duration_s) && f.start_s + f.duration_s < duration_s {
                faults.push(f);
            }
            t += rng.random_range(1.0..4.0);
        }
        Plan {
            seed,
            duration_s,
            events,
            faults,
        }
    }

    /// The faults of the run not yet over at simulated time `t_s`, the earliest first, as many
    /// as a definition holds: what disturbance-proc publishes at `t_s`.
    pub fn window(&self, t_s: f64) -> Schedule {
        Schedule {
            seed: self.seed,
            faults: self
                .faults
                .iter()
                .filter(|f| f.start_s + f.duration_s > t_s)
                .take(MAX_FAULTS)
                .copied()
                .collect(),
        }
    }

    /// The plan, a line per event and a line per fault.
    pub fn text(&self) -> String {
        let mut t = format!(
            "chaos plan, seed {}, {} s: {} process events, {} faults\n",
            self.seed,
            self.duration_s,
            self.events.len(),
            self.faults.len()
        );
        for e in &self.events {
            let what = match e.action {
                Action::Kill { down_s } => format!("SIGKILL, restarted {down_s:.2} s later"),
                Action::Stop { for_s } => format!("SIGSTOP, SIGCONT {for_s:.2} s later"),
            };
            let _ = writeln!(t, "  event at {:7.2} s: {} {what}", e.at_s, e.target.name());
        }
        for f in &self.faults {
            let _ = writeln!(
                t,
                "  fault from {:7.2} s for {:.2} s: {:?}",
                f.start_s, f.duration_s, f.kind
            );
        }
        t
    }
}

/// A fault of the catalogue with its parameters in the ranges a robot survives, from `t_s` on.
fn random_fault(rng: &mut ChaCha8Rng, t_s: f64) -> Fault {
    let sign = |rng: &mut ChaCha8Rng| if rng.random_bool(0.5) { 1.0 } else { -1.0 };
    let axis = |rng: &mut ChaCha8Rng, max: f64| Vec3::from_fn(|_, _| sign(rng) * rng.random_range(0.0..max));
    let (kind, duration_s) = match rng.random_range(0..12) {
        0 => (
            FaultKind::Sinusoid {
                amplitude_n: axis(rng, 3.0),
                omega_rad_s: rng.random_range(2.0..10.0),
            },
            rng.random_range(0.5..3.0),
        ),
        1 => (
            FaultKind::Step {
                force_n: axis(rng, 3.0),
            },
            rng.random_range(0.3..2.0),
        ),
        2 => (
            FaultKind::Impulse {
                force_n: axis(rng, 20.0),
            },
            0.02,
        ),
        3 => (
            FaultKind::Payload {
                factor: rng.random_range(0.9..1.2),
            },
            rng.random_range(0.5..3.0),
        ),
        4 => (
            FaultKind::Noise {
                sigma_m: rng.random_range(1e-4..5e-4),
            },
            rng.random_range(0.3..2.0),
        ),
        5 => (
            FaultKind::Bias {
                bias_m: axis(rng, 1e-3),
            },
            rng.random_range(0.3..2.0),
        ),
        6 => (FaultKind::Stuck, rng.random_range(0.01..0.1)),
        7 => (FaultKind::Nan, rng.random_range(0.005..0.05)),
        8 => (
            FaultKind::Drop {
                probability: rng.random_range(0.01..0.2),
            },
            rng.random_range(0.3..2.0),
        ),
        9 => (
            FaultKind::Delay {
                ticks: rng.random_range(1..5),
            },
            rng.random_range(0.3..2.0),
        ),
        10 => (
            FaultKind::Slack {
                cable: rng.random_range(0..4),
            },
            rng.random_range(0.01..0.05),
        ),
        _ => (
            FaultKind::Limit {
                cable: rng.random_range(0..4),
                max_n: rng.random_range(30.0..80.0),
            },
            rng.random_range(0.2..1.0),
        ),
    };
    Fault {
        kind,
        start_s: t_s,
        duration_s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_seed_gives_one_plan_whose_faults_keep_out_of_the_events_windows() {
        let a = Plan::new(7, 1800.0, 1.0);
        assert_eq!(a, Plan::new(7, 1800.0, 1.0));
        assert_ne!(a.events, Plan::new(8, 1800.0, 1.0).events);
        assert!(
            a.events.len() > 40 && a.faults.len() > 200,
            "{} events, {} faults",
            a.events.len(),
            a.faults.len()
        );
        for e in &a.events {
            let (from, to) = (
                e.at_s - QUIET_BEFORE_S,
                e.at_s + e.action.away_s() + 1.0 + QUIET_AFTER_S,
            );
            assert!(
                a.faults
                    .iter()
                    .all(|f| f.start_s + f.duration_s <= from || f.start_s >= to),
                "{e:?}"
            );
        }
        // Every fault is one the plant takes: the rules of a scenario file.
        for f in &a.faults {
            let slot = crate::convert::disturbance_sample(
                1,
                &cdpr_model::disturbance::Disturbance::None,
                &Schedule {
                    seed: 1,
                    faults: vec![*f],
                },
            )
            .expect("a definition");
            assert!(crate::convert::schedule(&slot).is_some(), "{f:?}");
        }
        let w = a.window(100.0);
        assert!(w.faults.len() <= MAX_FAULTS && w.faults.iter().all(|f| f.start_s + f.duration_s > 100.0));
        assert!(a.text().lines().count() == 1 + a.events.len() + a.faults.len());
    }
}
