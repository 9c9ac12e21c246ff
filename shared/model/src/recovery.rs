//! How long the end-effector takes to come back to the path after a fault: the time from each
//! fault's end (a fault window's end, or the brakes' release) to the error's return under
//! [`RECOVERED_BELOW_M`]. The longest is what a run reports.

use crate::fault::Schedule;

/// Error above which the end-effector counts as not (yet) recovered from a fault, metres.
pub const RECOVERED_BELOW_M: f64 = 5e-3;

/// The recovery books of a run (no allocation per tick: the ends are sorted once).
#[derive(Debug, Clone, PartialEq)]
pub struct Recovery {
    /// Ends of the scheduled fault windows, in order.
    ends: Vec<f64>,
    next: usize,
    /// The end still waiting for the error to come back under the limit.
    pending: Option<f64>,
    longest: Option<f64>,
}

const RECOVERED_BELOW_M2: f64 = RECOVERED_BELOW_M * RECOVERED_BELOW_M;

impl Recovery {
    pub fn new(schedule: &Schedule) -> Self {
        let mut ends: Vec<f64> = schedule
            .faults
            .iter()
            .map(|f| f.start_s + f.duration_s)
            .filter(|e| e.is_finite())
            .collect();
        ends.sort_by(f64::total_cmp);
        Self {
            ends,
            next: 0,
            pending: None,
            longest: None,
        }
    }

    /// A fault ended at `t_s`, with the squared error norm `e2` then (m^2).
    pub fn fault_ended(&mut self, t_s: f64, e2: f64) {
        self.longest = Some(self.longest.unwrap_or(0.0));
        if e2 > RECOVERED_BELOW_M2 && self.pending.is_none() {
            self.pending = Some(t_s);
        }
    }

    /// Tick at `t_s` with the squared error norm `e2` (m^2): squared, so that a run without
    /// faults pays no square root for these books.
    #[inline]
    pub fn tick(&mut self, t_s: f64, e2: f64) {
        while self.next < self.ends.len() && self.ends[self.next] <= t_s {
            self.next += 1;
            self.fault_ended(t_s, e2);
        }
        if let Some(end) = self.pending
            && e2 <= RECOVERED_BELOW_M2
        {
            self.longest = Some(self.longest.unwrap_or(0.0).max(t_s - end));
            self.pending = None;
        }
    }

    /// The longest recovery (to the run's end `end_s` for one that never came), and whether
    /// every fault was recovered from.
    pub fn finish(&self, end_s: f64) -> (Option<f64>, bool) {
        match self.pending {
            Some(since) => (Some(self.longest.unwrap_or(0.0).max(end_s - since)), false),
            None => (self.longest, true),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fault::{Fault, FaultKind};

    fn window(start_s: f64, duration_s: f64) -> Schedule {
        Schedule {
            seed: 0,
            faults: vec![Fault {
                kind: FaultKind::Stuck,
                start_s,
                duration_s,
            }],
        }
    }

    #[test]
    fn recovery_runs_from_the_faults_end_to_the_first_tick_back_under_5_mm() {
        let mut r = Recovery::new(&window(1.0, 0.5));
        assert_eq!(r.finish(2.0), (None, true), "no fault has ended yet");
        r.tick(1.4, 0.02f64.powi(2));
        r.tick(1.5, 0.02f64.powi(2));
        r.tick(1.8, 0.006f64.powi(2));
        r.tick(2.25, 0.004f64.powi(2));
        let (s, recovered) = r.finish(3.0);
        assert!(recovered && (s.expect("a recovery") - 0.75).abs() < 1e-12, "{s:?}");
    }

    #[test]
    fn a_fault_that_ends_on_the_path_recovers_in_zero_and_one_never_back_runs_to_the_end() {
        let mut r = Recovery::new(&window(1.0, 0.5));
        r.tick(1.5, 0.001f64.powi(2));
        assert_eq!(r.finish(3.0), (Some(0.0), true));
        let mut never = Recovery::new(&window(1.0, 0.5));
        never.tick(1.5, 0.1f64.powi(2));
        never.tick(2.0, 0.1f64.powi(2));
        assert_eq!(never.finish(3.0), (Some(1.5), false));
    }
}
