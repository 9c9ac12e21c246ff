//! What a state must be for the controller side to take it: the rules a sample from another
//! process (plant-proc, a bridge to real drives, a plant side in another language) is held
//! to before anything is computed from it.
//!
//! A state that breaks a rule is refused whole and touches nothing: the controller answers
//! it with no command, and goes on bit for bit as if that sample had been lost in transit
//! (its next state sees a gap in the tick numbers, which the estimator spans). The rules are
//! [`RULES`], one per field, in the order they are checked; docs/ipc.md has them as a table,
//! and a test in `cdpr_rig::boundary` holds the two together.
//!
//! Units: metres, seconds, m/s.

use crate::Vec3;
use crate::kinematics::{Frame, MIN_CABLE_LENGTH_M};
use crate::tick::StateInput;

/// A speed no winch of this robot reaches: a velocity beyond it is a broken sample, m/s.
pub const MAX_SPEED_M_S: f64 = 10.0;

/// How far `t_s` may be from `tick * period_s`, relative to the larger of the two (a plant
/// that adds the period up tick by tick stays far inside it for years of ticks).
pub const TIME_TOLERANCE: f64 = 1e-9;

/// Why a state was refused: the field, the value, the bound it broke.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum StateRefusal {
    #[error("flags = {flags:#x}: bits {unknown:#x} are not in the contract (only 1 end, 2 braked)")]
    UnknownFlags { flags: u64, unknown: u64 },
    #[error("tick = {tick}: not after the last tick taken, {last} (a repeat, or backwards)")]
    TickNotAfter { tick: u64, last: u64 },
    #[error("period_s = {period_s} s: the controller runs at a period of {expected_s} s")]
    WrongPeriod { period_s: f64, expected_s: f64 },
    #[error("t_s = {t_s} s: tick {tick} is at {expected_s} s (tick x period_s)")]
    TimeNotOfTick { t_s: f64, tick: u64, expected_s: f64 },
    #[error("position_m[{axis}] = {value} m: outside the frame [{lo}, {hi}] m")]
    Position { axis: usize, value: f64, lo: f64, hi: f64 },
    #[error("velocity_m_s[{axis}] = {value} m/s: not within +-{max} m/s")]
    Velocity { axis: usize, value: f64, max: f64 },
    #[error("cable_lengths_m[{cable}] = {value} m: outside [{lo}, {hi}] m")]
    Length { cable: usize, value: f64, lo: f64, hi: f64 },
}

impl StateRefusal {
    /// The rule it broke (its index in [`RULES`]).
    pub fn rule(&self) -> usize {
        match self {
            StateRefusal::UnknownFlags { .. } => 0,
            StateRefusal::TickNotAfter { .. } => 1,
            StateRefusal::WrongPeriod { .. } => 2,
            StateRefusal::TimeNotOfTick { .. } => 3,
            StateRefusal::Position { .. } => 4,
            StateRefusal::Velocity { .. } => 5,
            StateRefusal::Length { .. } => 6,
        }
    }

    /// The `StateSample` field the rule is about.
    pub fn field(&self) -> &'static str {
        RULES[self.rule()]
    }
}

/// The rules, by the field each is about, in the order they are checked (flags are the wire's:
/// `cdpr_rig::convert` checks them; the rest are here).
pub const RULES: [&str; 7] = [
    "flags",
    "tick",
    "period_s",
    "t_s",
    "position_m",
    "velocity_m_s",
    "cable_lengths_m",
];

/// Refusals counted by rule ([`StateRefusal::rule`]).
pub type RefusalCounts = [u64; RULES.len()];

/// The bounds a controller holds states to: its period, what it reads, the frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateRules {
    pub period_s: f64,
    /// It reads the cable lengths (else the position and velocity).
    pub encoders: bool,
    /// The box the anchors span, from the floor (z = 0) up: `(lo, hi)` per axis, metres.
    pub bounds_m: (Vec3, Vec3),
    /// The longest cable the frame can hold: an anchor to the farthest corner of the box, m.
    pub max_length_m: f64,
    /// Rules switched off (bit i: [`RULES`]`[i]`): only for the mutation check, which proves
    /// that the tests catch each rule's absence. Zero in every real controller.
    pub disabled: u32,
}

impl StateRules {
    pub fn new(frame: &Frame, period_s: f64, encoders: bool) -> Self {
        let a = &frame.anchors_m;
        let lo = Vec3::from_fn(|c, _| a.iter().map(|p| p[c]).fold(f64::INFINITY, f64::min));
        let hi = Vec3::from_fn(|c, _| a.iter().map(|p| p[c]).fold(f64::NEG_INFINITY, f64::max));
        let lo = Vec3::new(lo.x, lo.y, 0.0);
        let corners = (0..8).map(|i| {
            Vec3::new(
                if i & 1 == 0 { lo.x } else { hi.x },
                if i & 2 == 0 { lo.y } else { hi.y },
                if i & 4 == 0 { lo.z } else { hi.z },
            )
        });
        let max_length_m = corners
            .flat_map(|c| a.iter().map(move |p| (p - c).norm()))
            .fold(0.0, f64::max);
        Self {
            period_s,
            encoders,
            bounds_m: (lo, hi),
            max_length_m,
            disabled: 0,
        }
    }

    fn on(&self, rule: usize) -> bool {
        self.disabled & (1 << rule) == 0
    }

    /// Whether `s` may be taken after the state of tick `last` (`None`: none taken yet).
    /// Reads only what the controller reads: the position and velocity, or the lengths.
    #[inline]
    pub fn check(&self, s: &StateInput, last: Option<u64>) -> Result<(), StateRefusal> {
        if let Some(last) = last.filter(|&l| self.on(1) && s.tick <= l) {
            return Err(StateRefusal::TickNotAfter { tick: s.tick, last });
        }
        let h = self.period_s;
        if self.on(2) && !close(s.period_s, h, 1e-9 * h) {
            return Err(StateRefusal::WrongPeriod {
                period_s: s.period_s,
                expected_s: h,
            });
        }
        let expected_s = s.tick as f64 * h;
        if self.on(3) && !close(s.t_s, expected_s, TIME_TOLERANCE * expected_s.max(h)) {
            return Err(StateRefusal::TimeNotOfTick {
                t_s: s.t_s,
                tick: s.tick,
                expected_s,
            });
        }
        if self.encoders {
            let (lo, hi) = (MIN_CABLE_LENGTH_M, self.max_length_m);
            match s.lengths_m.iter().position(|l| !(lo..=hi).contains(l)) {
                Some(cable) if self.on(6) => Err(StateRefusal::Length {
                    cable,
                    value: s.lengths_m[cable],
                    lo,
                    hi,
                }),
                _ => Ok(()),
            }
        } else {
            let (lo, hi) = self.bounds_m;
            if let Some(axis) = (0..3).find(|&c| !(lo[c]..=hi[c]).contains(&s.position_m[c]))
                && self.on(4)
            {
                return Err(StateRefusal::Position {
                    axis,
                    value: s.position_m[axis],
                    lo: lo[axis],
                    hi: hi[axis],
                });
            }
            let max = MAX_SPEED_M_S;
            match s.velocity_m_s.iter().position(|v| !(-max..=max).contains(v)) {
                Some(axis) if self.on(5) => Err(StateRefusal::Velocity {
                    axis,
                    value: s.velocity_m_s[axis],
                    max,
                }),
                _ => Ok(()),
            }
        }
    }
}

/// `x` within `tolerance` of `target` (false for NaN).
fn close(x: f64, target: f64, tolerance: f64) -> bool {
    (target - tolerance..=target + tolerance).contains(&x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Vec4;

    fn state(tick: u64) -> StateInput {
        StateInput {
            tick,
            t_s: tick as f64 * 1e-3,
            period_s: 1e-3,
            braked: false,
            exact: false,
            position_m: Vec3::new(2.0, 2.0, 1.0),
            velocity_m_s: Vec3::new(0.1, 0.0, -0.1),
            lengths_m: Vec4::repeat(3.0),
        }
    }

    #[test]
    fn the_paper_frame_gives_its_box_and_its_longest_cable() {
        let r = StateRules::new(&Frame::paper(), 1e-3, true);
        assert_eq!(r.bounds_m, (Vec3::zeros(), Vec3::new(4.0, 4.0, 3.0)));
        assert_eq!(r.max_length_m, (16.0f64 + 16.0 + 9.0).sqrt());
    }

    #[test]
    fn each_refusal_names_its_field_and_its_value() {
        let exact = StateRules::new(&Frame::paper(), 1e-3, false);
        let encoders = StateRules {
            encoders: true,
            ..exact
        };
        let cases: [(StateRules, StateInput, Option<u64>, &str, &str); 7] = [
            (
                exact,
                state(5),
                Some(5),
                "tick",
                "tick = 5: not after the last tick taken, 5",
            ),
            (
                exact,
                StateInput {
                    period_s: 2e-3,
                    ..state(5)
                },
                None,
                "period_s",
                "period_s = 0.002 s",
            ),
            (
                exact,
                StateInput {
                    t_s: f64::NAN,
                    ..state(5)
                },
                None,
                "t_s",
                "t_s = NaN s: tick 5 is at 0.005 s",
            ),
            (
                exact,
                StateInput {
                    position_m: Vec3::new(2.0, 4.5, 1.0),
                    ..state(5)
                },
                None,
                "position_m",
                "position_m[1] = 4.5 m: outside the frame [0, 4] m",
            ),
            (
                exact,
                StateInput {
                    velocity_m_s: Vec3::new(0.0, 0.0, f64::INFINITY),
                    ..state(5)
                },
                None,
                "velocity_m_s",
                "velocity_m_s[2] = inf m/s",
            ),
            (
                encoders,
                StateInput {
                    lengths_m: Vec4::new(3.0, -1.0, 3.0, 3.0),
                    ..state(5)
                },
                None,
                "cable_lengths_m",
                "cable_lengths_m[1] = -1 m",
            ),
            (
                exact,
                StateInput {
                    tick: 2,
                    t_s: 0.002,
                    ..state(2)
                },
                Some(9),
                "tick",
                "tick = 2: not after the last tick taken, 9",
            ),
        ];
        for (rules, s, last, field, text) in cases {
            let e = rules.check(&s, last).expect_err(text);
            assert_eq!(e.field(), field, "{e}");
            assert!(e.to_string().starts_with(text), "{e}");
        }
        // What the controller does not read is not held against the state.
        let nan_lengths = StateInput {
            lengths_m: Vec4::repeat(f64::NAN),
            ..state(5)
        };
        assert_eq!(exact.check(&nan_lengths, Some(4)), Ok(()));
        let nan_position = StateInput {
            position_m: Vec3::repeat(f64::NAN),
            ..state(5)
        };
        assert_eq!(encoders.check(&nan_position, Some(4)), Ok(()));
    }
}
