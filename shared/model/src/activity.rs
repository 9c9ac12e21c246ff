//! Tension activity: how far the tensions and the requested force move from one tick to the
//! next. Real winches follow a smooth tension; one that jumps by newtons every millisecond is
//! chattering, which the paper's ideal plant hides. Counted after a settling time (the first
//! second by default, so the start's transient does not count), per cable:
//!
//! - the total variation per second, `sum |T(k) - T(k-1)| / duration`, N/s;
//! - the RMS tick-to-tick change, `sqrt(mean (T(k) - T(k-1))^2)`, N;
//!
//! of the commanded and of the applied tensions, and the RMS tick-to-tick change of the
//! requested task-space force (its norm), N.

use crate::{Vec3, Vec4};

/// From when activity counts, seconds.
pub const SETTLING_S: f64 = 1.0;

/// The moves of four tensions.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Moves {
    last: Vec4,
    abs: Vec4,
    sq: Vec4,
}

/// A cable's total variation after a tick that took its tension from `last_n` to `now_n`.
/// The episode's books and the lanes' (`batch`) both add so.
#[inline(always)]
pub(crate) fn moved(total_n: f64, now_n: f64, last_n: f64) -> f64 {
    total_n + (now_n - last_n).abs()
}

/// Whether the tick at `t_s` counts: after the first (`started`: a tick before it to move
/// from) and from `from_s` on. The episode's books and the lanes' both count so.
#[inline(always)]
pub(crate) fn counts(started: bool, t_s: f64, from_s: f64) -> bool {
    started && t_s >= from_s
}

/// The time `steps` counted ticks of `dt_s` span, seconds.
#[inline(always)]
pub(crate) fn duration_s(steps: u64, dt_s: f64) -> f64 {
    steps as f64 * dt_s
}

/// The busiest cable's figure of four (0 if all are 0; a NaN one is passed over).
#[inline(always)]
pub(crate) fn busiest(per_cable: &[f64; 4]) -> f64 {
    per_cable.iter().copied().fold(0.0, f64::max)
}

/// A cable's total variation `total_n` over the `duration_s` counted, N/s (0 before any).
/// The episode's books and the lanes' both finish so.
#[inline(always)]
pub(crate) fn per_second(total_n: f64, duration_s: f64) -> f64 {
    if duration_s > 0.0 { total_n / duration_s } else { 0.0 }
}

impl Moves {
    fn new() -> Self {
        Moves {
            last: Vec4::zeros(),
            abs: Vec4::zeros(),
            sq: Vec4::zeros(),
        }
    }

    #[inline(always)]
    fn push(&mut self, now: &Vec4, counted: bool) {
        let d = now - self.last;
        if counted {
            for i in 0..4 {
                self.abs[i] = moved(self.abs[i], now[i], self.last[i]);
            }
            self.sq += d.component_mul(&d);
        }
        self.last = *now;
    }

    fn finish(&self, steps: u64, duration_s: f64) -> CableActivity {
        let n = steps.max(1) as f64;
        let per = |v: Vec4, f: &dyn Fn(f64) -> f64| -> [f64; 4] { std::array::from_fn(|i| f(v[i])) };
        CableActivity {
            total_variation_n_s: per(self.abs, &|a| per_second(a, duration_s)),
            rms_step_n: per(self.sq, &|s| (s / n).sqrt()),
        }
    }
}

/// Accumulates a run's activity, tick by tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActivityAccumulator {
    from_s: f64,
    dt_s: f64,
    commanded: Moves,
    applied: Moves,
    last_force: Vec3,
    force_sq: f64,
    /// Ticks counted (after the settling time, with a tick before them).
    steps: u64,
    started: bool,
}

/// One set of tensions' activity, per cable.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct CableActivity {
    pub total_variation_n_s: [f64; 4],
    pub rms_step_n: [f64; 4],
}

impl CableActivity {
    /// The busiest cable's total variation, N/s.
    pub fn max_total_variation_n_s(&self) -> f64 {
        busiest(&self.total_variation_n_s)
    }

    /// The busiest cable's RMS tick-to-tick change, N.
    pub fn max_rms_step_n(&self) -> f64 {
        self.rms_step_n.iter().copied().fold(0.0, f64::max)
    }
}

/// A run's tension activity: the `activity` section of the books.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Activity {
    /// Counted from this time on, seconds.
    pub from_s: f64,
    pub commanded: CableActivity,
    pub applied: CableActivity,
    /// RMS tick-to-tick change of the requested force's vector, N.
    pub force_rms_step_n: f64,
}

impl Activity {
    /// One line for a summary.
    pub fn line(&self) -> String {
        format!(
            "tension activity after {} s (busiest cable): commanded {:.0} N/s, {:.2} N RMS per tick; applied {:.0} N/s, {:.2} N RMS per tick; force {:.2} N RMS per tick",
            self.from_s,
            self.commanded.max_total_variation_n_s(),
            self.commanded.max_rms_step_n(),
            self.applied.max_total_variation_n_s(),
            self.applied.max_rms_step_n(),
            self.force_rms_step_n
        )
    }
}

impl ActivityAccumulator {
    /// Ticks `dt_s` apart, counted from `from_s` on.
    pub fn new(dt_s: f64, from_s: f64) -> Self {
        ActivityAccumulator {
            from_s,
            dt_s,
            commanded: Moves::new(),
            applied: Moves::new(),
            last_force: Vec3::zeros(),
            force_sq: 0.0,
            steps: 0,
            started: false,
        }
    }

    /// The tick at `t_s`: the commanded tensions, the applied ones and the requested force.
    #[inline(always)]
    pub fn push(&mut self, t_s: f64, commanded: &Vec4, applied: &Vec4, force_n: &Vec3) {
        let counted = counts(self.started, t_s, self.from_s);
        self.commanded.push(commanded, counted);
        self.applied.push(applied, counted);
        if counted {
            self.force_sq += (force_n - self.last_force).norm_squared();
            self.steps += 1;
        }
        self.last_force = *force_n;
        self.started = true;
    }

    pub fn finish(&self) -> Activity {
        let duration_s = duration_s(self.steps, self.dt_s);
        Activity {
            from_s: self.from_s,
            commanded: self.commanded.finish(self.steps, duration_s),
            applied: self.applied.finish(self.steps, duration_s),
            force_rms_step_n: (self.force_sq / self.steps.max(1) as f64).sqrt(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_steady_tension_has_no_activity_and_a_chattering_one_has_its_own() {
        let dt = 1e-3;
        let mut a = ActivityAccumulator::new(dt, 1.0);
        let f = Vec3::new(0.0, 0.0, 49.05);
        for k in 0..3000 {
            let t = k as f64 * dt;
            // Cable 1 alternates 10 +- 1 N every tick; cable 2 ramps at 5 N/s; 3 and 4 hold.
            let c1 = if k % 2 == 0 { 11.0 } else { 9.0 };
            let commanded = Vec4::new(c1, 5.0 * t, 20.0, 20.0);
            let applied = Vec4::new(10.0, 5.0 * t, 20.0, 20.0);
            let force = if k % 2 == 0 { f } else { f + Vec3::new(3.0, 4.0, 0.0) };
            a.push(t, &commanded, &applied, &force);
        }
        let r = a.finish();
        // 2 N every tick: 2,000 N/s and 2 N RMS; the ramp 5 N/s and 5 mN per tick.
        assert!((r.commanded.total_variation_n_s[0] - 2000.0).abs() < 1e-6, "{r:?}");
        assert!((r.commanded.rms_step_n[0] - 2.0).abs() < 1e-9);
        assert!((r.commanded.total_variation_n_s[1] - 5.0).abs() < 1e-6);
        assert!((r.commanded.rms_step_n[1] - 0.005).abs() < 1e-9);
        assert_eq!(r.commanded.total_variation_n_s[2], 0.0);
        assert_eq!(r.applied.total_variation_n_s[0], 0.0);
        assert!((r.force_rms_step_n - 5.0).abs() < 1e-9);
        assert_eq!(
            r.commanded.max_total_variation_n_s(),
            r.commanded.total_variation_n_s[0]
        );
    }

    #[test]
    fn the_settling_time_is_left_out() {
        let dt = 1e-3;
        let mut a = ActivityAccumulator::new(dt, 1.0);
        for k in 0..2000 {
            let t = k as f64 * dt;
            // A big transient in the first second, then steady.
            let v = if t < 1.0 { 100.0 * (k % 2) as f64 } else { 30.0 };
            a.push(t, &Vec4::repeat(v), &Vec4::repeat(v), &Vec3::zeros());
        }
        let r = a.finish();
        // Only the step into 30 N at t = 1 s counts (from 0 or 100 N).
        assert!(r.commanded.total_variation_n_s[0] <= 70.0 / 1.0 + 1e-9, "{r:?}");
        assert!(r.commanded.rms_step_n[0] < 3.0);
    }
}
