//! The bounded polling wait (`rig.wait = "spin"`) and its books.
//!
//! A side that expects a sample polls its subscriber in a `spin_loop()` for `rig.poll-us`
//! where the sample is due, then falls back to the event wait it has always had. The kernel's
//! wake-up (tens of microseconds on this VM, milliseconds in its tail) then leaves the
//! hand-over whenever the sample comes inside the window. Nothing polls unbounded: on two CPUs
//! the recorder, disturbance-proc and the kernel need theirs, and a SCHED_FIFO spinner meets
//! the kernel's RT throttling.
//!
//! What the polling cost is counted: the windows opened, those in which the sample came, those
//! that fell back to the event, and the CPU time spent polling.

use crate::clock::monotonic_ns;
use serde::{Deserialize, Serialize};

/// A side's polling, over a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PollBooks {
    /// Windows opened (one per expected sample).
    pub windows: u64,
    /// Windows in which the sample came while polling.
    pub caught: u64,
    /// Samples that came before the window opened (on the event).
    pub early: u64,
    /// Windows that closed without the sample: the side fell back to the event.
    pub fell_back: u64,
    /// Time spent polling, ns (CPU time: the poll never sleeps).
    pub polling_ns: u64,
}

impl PollBooks {
    /// Polls `ready` until it says yes or CLOCK_MONOTONIC reads `until_ns`; whether it did.
    #[inline]
    pub fn poll_until(&mut self, until_ns: u64, mut ready: impl FnMut() -> bool) -> bool {
        let began = monotonic_ns();
        self.windows += 1;
        let mut now = began;
        let caught = loop {
            if ready() {
                break true;
            }
            if now >= until_ns {
                break false;
            }
            std::hint::spin_loop();
            now = monotonic_ns();
        };
        if caught {
            self.caught += 1;
            now = monotonic_ns();
        } else {
            self.fell_back += 1;
        }
        self.polling_ns += now.saturating_sub(began);
        caught
    }

    /// The books in a line, over a run of `run_ns`.
    pub fn line(&self, side: &str, run_ns: u64) -> String {
        format!(
            "{side} polling (rig.wait = \"spin\"): {} windows, {} caught the sample, {} came before the window, {} fell back to the event; {:.1} ms of CPU polling ({:.2} % of the run)",
            self.windows,
            self.caught,
            self.early,
            self.fell_back,
            self.polling_ns as f64 * 1e-6,
            100.0 * self.polling_ns as f64 / run_ns.max(1) as f64
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_window_catches_what_becomes_ready_and_falls_back_when_nothing_comes() {
        let mut books = PollBooks::default();
        let mut calls = 0;
        assert!(books.poll_until(monotonic_ns() + 10_000_000, || {
            calls += 1;
            calls == 3
        }));
        let start = monotonic_ns();
        assert!(!books.poll_until(start + 200_000, || false));
        assert!(monotonic_ns() >= start + 200_000, "the window is not closed early");
        assert_eq!((books.windows, books.caught, books.fell_back), (2, 1, 1));
        assert!(books.polling_ns >= 200_000, "{books:?}");
    }

    #[test]
    fn a_closed_window_polls_once() {
        let mut books = PollBooks::default();
        let mut calls = 0;
        assert!(!books.poll_until(0, || {
            calls += 1;
            false
        }));
        assert_eq!(calls, 1);
    }
}
