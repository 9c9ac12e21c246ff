//! plant-proc's protection, the way drive watchdogs work (EtherCAT's process-data watchdog,
//! for example):
//! - a tension sample whose status is not OK, or with a NaN, infinite or over-limit
//!   (`rig.max-tension-n`) value is refused and counted by reason, never applied; a negative
//!   value is applied (`rig.negative-tensions = "apply"`, the paper's ideal cables), applied
//!   as a slack cable (`"slack"`: zero tension, counted) or refused (`"refuse"`);
//! - `rig.watchdog-ms` of simulated time (ticks at the period) without a valid tension applied
//!   puts the plant into the safe state: the winch brakes hold the cable lengths, so the
//!   end-effector stands still. The entry is recorded with its tick and cause. A tick the
//!   plant itself published past its budget (the machine stalled plant-proc, the simulated
//!   world) is not held against the controller: it holds the last tension like any miss but
//!   does not count towards the watchdog, and is counted as excused. A controller that is
//!   really gone still trips the watchdog on the on-time ticks;
//! - the rule to leave it: `rig.recovery-ticks` consecutive ticks with a valid tension (the
//!   controller is back and sane); the brakes release and the plant integrates again from
//!   rest, with the controller's tension.

use crate::tick::TensionCommand;
use serde::{Deserialize, Serialize};

/// `rig.negative-tensions`: what the plant does with a negative commanded tension.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NegativeTensions {
    /// Applied as commanded: the paper's ideal cables push.
    Apply,
    /// The cable goes slack: zero tension is applied (and the step is counted).
    Slack,
    /// The whole sample is refused like one with a NaN (for controllers whose tension
    /// distribution never asks a cable to push).
    Refuse,
}

/// The plant's protection settings (the `[rig]` section's watchdog keys).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetySettings {
    /// Commands are checked (else every one is applied as it comes: the offline episode's).
    pub check_commands: bool,
    /// This long without a valid tension brakes the plant, milliseconds of simulated time.
    pub watchdog_ms: f64,
    /// Consecutive valid tensions that release the brakes.
    pub recovery_ticks: u32,
    /// Tensions above this are refused, newtons.
    pub max_tension_n: f64,
    pub negative_tensions: NegativeTensions,
}

impl SafetySettings {
    /// Nothing refused: the offline episode's, whose plant (the paper's) applies whatever the
    /// law asks (a value that is not finite shows as the run's divergence).
    pub const UNGUARDED: SafetySettings = SafetySettings {
        check_commands: false,
        watchdog_ms: 20.0,
        recovery_ticks: 10,
        max_tension_n: f64::INFINITY,
        negative_tensions: NegativeTensions::Apply,
    };
}

impl Default for SafetySettings {
    fn default() -> Self {
        Self {
            check_commands: true,
            watchdog_ms: 20.0,
            recovery_ticks: 10,
            max_tension_n: 1000.0,
            negative_tensions: NegativeTensions::Apply,
        }
    }
}

/// Why a tension sample was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// The controller said it has no command (e.g. it saw a NaN state), or a status that is
    /// not in the contract.
    NoCommand,
    /// Its time stamps are out of order, or it does not echo the state it answers.
    Stamps,
    NotFinite,
    /// `force_error_n` below zero.
    OutOfRange,
    Negative,
    OverLimit,
    /// A second answer to a tick already answered.
    Repeated,
}

impl Refusal {
    pub fn name(self) -> &'static str {
        match self {
            Refusal::NoCommand => "no command",
            Refusal::Stamps => "time stamps out of order, or not answering this tick's state",
            Refusal::NotFinite => "a value not finite",
            Refusal::OutOfRange => "a negative force error",
            Refusal::Repeated => "a second answer to the tick",
            Refusal::Negative => "a negative tension",
            Refusal::OverLimit => "a tension over the limit",
        }
    }
}

/// Refusals by reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct Refusals {
    pub no_command: u64,
    pub stamps: u64,
    pub not_finite: u64,
    pub out_of_range: u64,
    pub negative: u64,
    pub over_limit: u64,
    pub repeated: u64,
}

impl Refusals {
    pub fn total(&self) -> u64 {
        self.no_command
            + self.stamps
            + self.not_finite
            + self.out_of_range
            + self.negative
            + self.over_limit
            + self.repeated
    }
}

/// Why the plant braked (kept as a value on the 1 kHz path, written out as text).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BrakeCause {
    /// The last sample of the quiet stretch was refused.
    Refused(Refusal),
    /// No sample arrived in time.
    NoSample,
}

impl BrakeCause {
    pub fn text(self) -> String {
        match self {
            BrakeCause::Refused(r) => format!("no valid tension (last sample refused: {})", r.name()),
            BrakeCause::NoSample => "no valid tension (no sample arrived in time)".into(),
        }
    }
}

/// One stay in the safe state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafeStateEntry {
    pub tick: u64,
    pub t_s: f64,
    pub cause: BrakeCause,
    /// Ticks without a valid tension when the brakes engaged.
    pub quiet_ticks: u64,
    /// The tick the brakes released (`None`: still braked at the end).
    pub left_tick: Option<u64>,
}

/// Entries kept (more are counted).
const ENTRY_CAPACITY: usize = 1000;

/// The watchdog and the safe state.
#[derive(Debug, Clone)]
pub struct Watchdog {
    limit_ticks: u64,
    recovery_ticks: u32,
    max_n: f64,
    refuse_negative: bool,
    check_commands: bool,
    /// Ticks since the last valid tension was applied.
    quiet: u64,
    /// Consecutive ticks with a valid tension while braked.
    valid_run: u32,
    braked: bool,
    last_refusal: Option<Refusal>,
    pub refusals: Refusals,
    pub entries: Vec<SafeStateEntry>,
    pub entry_count: u64,
    /// Ticks spent braked.
    pub braked_ticks: u64,
    /// Ticks without a valid tension that the plant itself was late for, not counted.
    pub excused_ticks: u64,
}

impl Watchdog {
    pub fn new(rig: &SafetySettings, period_s: f64) -> Self {
        Self {
            limit_ticks: ((rig.watchdog_ms * 1e-3 / period_s).round() as u64).max(1),
            recovery_ticks: rig.recovery_ticks.max(1),
            max_n: rig.max_tension_n,
            refuse_negative: rig.negative_tensions == NegativeTensions::Refuse,
            check_commands: rig.check_commands,
            quiet: 0,
            valid_run: 0,
            braked: false,
            last_refusal: None,
            refusals: Refusals::default(),
            entries: Vec::with_capacity(ENTRY_CAPACITY),
            entry_count: 0,
            braked_ticks: 0,
            excused_ticks: 0,
        }
    }

    /// Checks a tension command's values; a refusal is counted.
    #[inline]
    pub fn check(&mut self, t: &TensionCommand) -> Result<(), Refusal> {
        if !self.check_commands {
            return Ok(());
        }
        let (p, v) = &t.estimated_m;
        let refusal = if !t.ok {
            Some(Refusal::NoCommand)
        } else if !t.stamped {
            Some(Refusal::Stamps)
        } else if !t
            .tensions_n
            .iter()
            .chain(&t.force_n)
            .chain([&t.force_error_n])
            .chain(p.iter().chain(v))
            .all(|v| v.is_finite())
        {
            Some(Refusal::NotFinite)
        } else if t.force_error_n < 0.0 {
            Some(Refusal::OutOfRange)
        } else if self.refuse_negative && t.tensions_n.iter().any(|&v| v < 0.0) {
            Some(Refusal::Negative)
        } else if t.tensions_n.iter().any(|&v| v > self.max_n) {
            Some(Refusal::OverLimit)
        } else {
            None
        };
        match refusal {
            None => Ok(()),
            Some(r) => {
                self.count(r);
                Err(r)
            }
        }
    }

    /// Counts a refusal made elsewhere on the plant side (a second answer to a tick).
    #[inline]
    pub fn count(&mut self, r: Refusal) {
        let n = &mut self.refusals;
        match r {
            Refusal::NoCommand => n.no_command += 1,
            Refusal::Stamps => n.stamps += 1,
            Refusal::NotFinite => n.not_finite += 1,
            Refusal::OutOfRange => n.out_of_range += 1,
            Refusal::Negative => n.negative += 1,
            Refusal::OverLimit => n.over_limit += 1,
            Refusal::Repeated => n.repeated += 1,
        }
        self.last_refusal = Some(r);
    }

    /// The end of tick `tick` (time `t_s`), which had a valid tension applied or not;
    /// `plant_late`: the plant itself published the tick past its budget (the machine stalled),
    /// so the controller had no chance to answer it in time: such a tick is excused. Returns
    /// whether the plant is braked for the step that follows.
    #[inline]
    pub fn tick(&mut self, tick: u64, t_s: f64, valid: bool, plant_late: bool) -> bool {
        if valid && !self.braked {
            // The common tick, decided at once: what the full rule below gives for it.
            self.quiet = 0;
            return false;
        }
        self.tick_slow(tick, t_s, valid, plant_late)
    }

    /// [`Watchdog::tick`] for a tick without a valid tension, or while braked.
    #[inline(always)]
    fn tick_slow(&mut self, tick: u64, t_s: f64, valid: bool, plant_late: bool) -> bool {
        if valid {
            self.quiet = 0;
        } else if plant_late {
            self.excused_ticks += 1;
        } else {
            self.quiet += 1;
        }
        if self.braked {
            self.valid_run = if valid { self.valid_run + 1 } else { 0 };
            if self.valid_run >= self.recovery_ticks {
                self.braked = false;
                if let Some(e) = self.entries.last_mut().filter(|e| e.left_tick.is_none()) {
                    e.left_tick = Some(tick);
                }
            }
        } else if self.quiet >= self.limit_ticks {
            self.braked = true;
            self.valid_run = 0;
            self.entry_count += 1;
            // No allocation here: the entry is a value, its text is written with the report.
            let cause = match self.last_refusal.take() {
                Some(r) => BrakeCause::Refused(r),
                None => BrakeCause::NoSample,
            };
            if self.entries.len() < ENTRY_CAPACITY {
                self.entries.push(SafeStateEntry {
                    tick,
                    t_s,
                    cause,
                    quiet_ticks: self.quiet,
                    left_tick: None,
                });
            }
        }
        self.braked_ticks += u64::from(self.braked);
        self.braked
    }

    pub fn braked(&self) -> bool {
        self.braked
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Vec3, Vec4};

    fn sample(t: [f64; 4]) -> TensionCommand {
        TensionCommand {
            tick: 0,
            ok: true,
            stamped: true,
            tensions_n: Vec4::from(t),
            force_n: Vec3::zeros(),
            force_error_n: 0.0,
            gains_version: 0,
            estimated_m: (Vec3::zeros(), Vec3::zeros()),
        }
    }

    fn watchdog(refuse_negative: bool) -> Watchdog {
        let rig = SafetySettings {
            negative_tensions: if refuse_negative {
                NegativeTensions::Refuse
            } else {
                NegativeTensions::Apply
            },
            ..SafetySettings::default()
        };
        Watchdog::new(&rig, 1e-3)
    }

    #[test]
    fn bad_tensions_are_refused_by_reason() {
        let mut w = watchdog(true);
        assert_eq!(w.check(&sample([1.0, 2.0, 3.0, 4.0])), Ok(()));
        assert_eq!(w.check(&sample([f64::NAN, 2.0, 3.0, 4.0])), Err(Refusal::NotFinite));
        assert_eq!(
            w.check(&sample([1.0, f64::INFINITY, 3.0, 4.0])),
            Err(Refusal::NotFinite)
        );
        assert_eq!(w.check(&sample([1.0, -2.0, 3.0, 4.0])), Err(Refusal::Negative));
        assert_eq!(w.check(&sample([1.0, 2.0, 3000.0, 4.0])), Err(Refusal::OverLimit));
        let mut no = sample([1.0; 4]);
        no.ok = false;
        assert_eq!(w.check(&no), Err(Refusal::NoCommand));
        assert_eq!(w.refusals.total(), 5);
        assert_eq!(watchdog(false).check(&sample([1.0, -2.0, 3.0, 4.0])), Ok(()));
    }

    #[test]
    fn the_watchdog_fires_after_its_time_not_before_and_releases_after_the_recovery_run() {
        let mut w = watchdog(true);
        // 20 ms at 1 kHz: 19 quiet ticks keep the plant running, the 20th brakes it.
        for k in 0..19 {
            assert!(
                !w.tick(k, k as f64 * 1e-3, false, false),
                "braked too early at tick {k}"
            );
        }
        assert!(w.tick(19, 0.019, false, false));
        assert_eq!(w.entry_count, 1);
        assert!(
            w.entries[0].quiet_ticks == 20 && w.entries[0].cause == BrakeCause::NoSample,
            "{:?}",
            w.entries
        );
        // Nine valid ticks are not enough; a bad one restarts the count.
        for k in 20..29 {
            assert!(w.tick(k, 0.0, true, false));
        }
        assert!(w.tick(29, 0.0, false, true));
        for k in 30..39 {
            assert!(w.tick(k, 0.0, true, false));
        }
        assert!(
            !w.tick(39, 0.0, true, false),
            "ten valid ticks in a row release the brakes"
        );
        assert_eq!(w.entries[0].left_tick, Some(39));
        assert_eq!(w.braked_ticks, 20);
    }

    #[test]
    fn ticks_the_plant_itself_was_late_for_do_not_trip_the_watchdog() {
        let mut w = watchdog(true);
        // A 30 ms stall of the plant: its catch-up ticks are excused.
        for k in 0..30 {
            assert!(!w.tick(k, 0.0, false, true), "braked on an excused tick {k}");
        }
        assert_eq!(w.excused_ticks, 30);
        // Excused ticks neither count nor reset the count: 19 quiet on-time ticks around a
        // stall still brake on the 20th.
        for k in 30..40 {
            assert!(!w.tick(k, 0.0, false, false));
        }
        for k in 40..50 {
            assert!(!w.tick(k, 0.0, false, true));
        }
        for k in 50..59 {
            assert!(!w.tick(k, 0.0, false, false), "braked too early at tick {k}");
        }
        assert!(
            w.tick(59, 0.0, false, false),
            "a controller really gone still brakes the plant"
        );
        assert_eq!(w.entries[0].quiet_ticks, 20);
    }

    fn any_f64() -> impl proptest::strategy::Strategy<Value = f64> {
        use proptest::prelude::*;
        prop_oneof![prop::num::f64::ANY, -10.0..10.0f64, Just(0.0), Just(1.0), Just(3.0)]
    }

    proptest::proptest! {
        /// Random tension commands (what a broken or hostile peer could send): the watchdog
        /// accepts exactly the finite, non-negative, within-limit ones with a command.
        #[test]
        fn random_tension_commands_are_refused_unless_valid(
            t in proptest::array::uniform4(any_f64()),
            f in proptest::array::uniform3(any_f64()),
            ok in proptest::bool::ANY,
            stamped in proptest::bool::ANY,
            force_error in any_f64(),
            estimate in proptest::array::uniform3(any_f64()),
        ) {
            let settings = SafetySettings {
                negative_tensions: NegativeTensions::Refuse,
                ..Default::default()
            };
            let mut w = Watchdog::new(&settings, 1e-3);
            let command = TensionCommand {
                tick: 0, ok, stamped, tensions_n: Vec4::from(t), force_n: Vec3::from(f), force_error_n: force_error,
                gains_version: 0, estimated_m: (Vec3::from(estimate), Vec3::zeros()),
            };
            let valid = ok
                && stamped
                && t.iter().chain(&f).chain(&estimate).all(|v| v.is_finite())
                && force_error.is_finite() && force_error >= 0.0
                && t.iter().all(|&v| (0.0..=settings.max_tension_n).contains(&v));
            proptest::prop_assert_eq!(w.check(&command).is_ok(), valid);
        }
    }
}
