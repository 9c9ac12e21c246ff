//! Deadline misses and their causes.
//!
//! A tick misses its deadline when its tension has not arrived `budget` after the scheduled
//! tick. Its time splits into four stages: plant wake-up (scheduled tick to the state sent,
//! which includes the kernel's timer lateness), state transport, controller compute and
//! tension transport. The rule: a miss is attributed to the stage that took the longest in
//! that tick, known when the late tension arrives; if the plant itself woke past the budget,
//! the miss is the wake-up's at once. A miss whose tension never arrives is `unanswered`.
//!
//! The books are kept without allocating: a ring of the ticks still waiting for an answer,
//! and a log of misses sized up front (misses past its capacity are counted, not logged).

use std::collections::BTreeMap;

/// The stage a deadline miss is attributed to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MissCause {
    PlantWakeup,
    StateTransport,
    ControllerCompute,
    TensionTransport,
    /// No tension for the tick ever arrived.
    Unanswered,
}

impl MissCause {
    pub const ALL: [MissCause; 5] = [
        MissCause::PlantWakeup,
        MissCause::StateTransport,
        MissCause::ControllerCompute,
        MissCause::TensionTransport,
        MissCause::Unanswered,
    ];

    /// The cause's key in reports (the stage names of `latency::Stage` where there is one).
    pub fn name(self) -> &'static str {
        match self {
            MissCause::PlantWakeup => "plant_wakeup",
            MissCause::StateTransport => "state_transport",
            MissCause::ControllerCompute => "controller_compute",
            MissCause::TensionTransport => "tension_transport",
            MissCause::Unanswered => "unanswered",
        }
    }

    /// The longest of a tick's four stage times, nanoseconds (ties go to the earlier stage).
    pub fn of_stages(wakeup_ns: i64, state_ns: i64, compute_ns: i64, tension_ns: i64) -> MissCause {
        let stages = [
            (MissCause::PlantWakeup, wakeup_ns),
            (MissCause::StateTransport, state_ns),
            (MissCause::ControllerCompute, compute_ns),
            (MissCause::TensionTransport, tension_ns),
        ];
        let mut best = stages[0];
        for s in &stages[1..] {
            if s.1 > best.1 {
                best = *s;
            }
        }
        best.0
    }
}

/// One attributed miss.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Miss {
    pub tick: u64,
    pub cause: MissCause,
}

/// Ticks remembered while they wait for a late answer; older ones become `unanswered`.
const RING: usize = 256;

/// A miss waiting for its late tension: its tick and the plant's stamps for it.
#[derive(Debug, Clone, Copy)]
struct Pending {
    tick: u64,
    scheduled_ns: u64,
    sent_ns: u64,
}

/// The books of a run's misses.
#[derive(Debug, Clone)]
pub struct MissBook {
    /// Misses waiting for their late tension, by `tick % RING`.
    pending: [Option<Pending>; RING],
    counts: [u64; MissCause::ALL.len()],
    log: Vec<Miss>,
}

impl MissBook {
    /// Empty books that log at most `capacity` misses.
    pub fn new(capacity: usize) -> Self {
        Self {
            pending: [None; RING],
            counts: [0; MissCause::ALL.len()],
            log: Vec::with_capacity(capacity),
        }
    }

    fn count(&mut self, tick: u64, cause: MissCause) {
        self.counts[cause as usize] += 1;
        if self.log.len() < self.log.capacity() {
            self.log.push(Miss { tick, cause });
        }
    }

    /// Tick `tick`, scheduled at `scheduled_ns` and its state sent at `sent_ns`, had no tension
    /// `budget_ns` after its schedule (CLOCK_MONOTONIC stamps).
    pub fn missed(&mut self, tick: u64, scheduled_ns: u64, sent_ns: u64, budget_ns: u64) {
        if sent_ns.saturating_sub(scheduled_ns) > budget_ns {
            self.count(tick, MissCause::PlantWakeup);
            return;
        }
        let slot = &mut self.pending[tick as usize % RING];
        let waiting = Pending {
            tick,
            scheduled_ns,
            sent_ns,
        };
        if let Some(old) = slot.replace(waiting) {
            self.count(old.tick, MissCause::Unanswered);
        }
    }

    /// The late tension of `tick` arrived at `arrival_ns`; the controller received the state
    /// at `received_ns` and sent the tension at `answered_ns`.
    pub fn answered(&mut self, tick: u64, received_ns: u64, answered_ns: u64, arrival_ns: u64) {
        let slot = &mut self.pending[tick as usize % RING];
        if let Some(p) = *slot
            && p.tick == tick
        {
            *slot = None;
            let d = |a: u64, b: u64| a as i64 - b as i64;
            let cause = MissCause::of_stages(
                d(p.sent_ns, p.scheduled_ns),
                d(received_ns, p.sent_ns),
                d(answered_ns, received_ns),
                d(arrival_ns, answered_ns),
            );
            self.count(tick, cause);
        }
    }

    /// Ends the books: misses still waiting are `unanswered`.
    pub fn close(&mut self) {
        for i in 0..RING {
            if let Some(p) = self.pending[i].take() {
                self.count(p.tick, MissCause::Unanswered);
            }
        }
    }

    /// Misses per cause, every cause listed.
    pub fn by_cause(&self) -> BTreeMap<&'static str, u64> {
        MissCause::ALL
            .iter()
            .map(|&c| (c.name(), self.counts[c as usize]))
            .collect()
    }

    /// Misses attributed so far.
    pub fn total(&self) -> u64 {
        self.counts.iter().sum()
    }

    /// The logged misses in the order they were attributed.
    pub fn log(&self) -> &[Miss] {
        &self.log
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_miss_goes_to_its_longest_stage() {
        let mut b = MissBook::new(10);
        // Stamps: scheduled, sent; then received, answered, arrived.
        b.missed(5, 0, 20_000, 500_000);
        b.answered(5, 70_000, 72_000, 772_000);
        b.missed(6, 1_000_000, 1_010_000, 500_000);
        b.answered(6, 1_910_000, 1_912_000, 1_962_000);
        b.missed(7, 2_000_000, 2_010_000, 500_000);
        b.answered(7, 2_060_000, 2_860_000, 2_910_000);
        let c = b.by_cause();
        assert_eq!(c["tension_transport"], 1);
        assert_eq!(c["state_transport"], 1);
        assert_eq!(c["controller_compute"], 1);
        assert_eq!(b.total(), 3);
        assert_eq!(
            b.log()[0],
            Miss {
                tick: 5,
                cause: MissCause::TensionTransport
            }
        );
    }

    #[test]
    fn a_late_wake_up_is_the_cause_at_once_and_a_second_answer_counts_nothing() {
        let mut b = MissBook::new(10);
        b.missed(3, 0, 600_000, 500_000);
        b.answered(3, 1_500_000, 1_500_000, 1_500_000);
        assert_eq!(b.by_cause()["plant_wakeup"], 1);
        assert_eq!(b.total(), 1);
    }

    #[test]
    fn misses_never_answered_are_counted_when_pushed_out_or_at_the_close() {
        let mut b = MissBook::new(2);
        b.missed(1, 0, 0, 500_000);
        b.missed(1 + RING as u64, 0, 0, 500_000);
        assert_eq!(b.by_cause()["unanswered"], 1);
        b.close();
        assert_eq!(b.by_cause()["unanswered"], 2);
        // An answer to a tick that is not waiting changes nothing.
        b.answered(9, 1, 1, 1);
        assert_eq!(b.total(), 2);
        assert_eq!(b.log().len(), 2);
    }

    #[test]
    fn the_log_stops_at_its_capacity_but_the_counts_do_not() {
        let mut b = MissBook::new(1);
        for t in 0..5 {
            b.missed(t, 0, 1_000_000, 500_000);
        }
        assert_eq!(b.total(), 5);
        assert_eq!(b.log().len(), 1);
    }
}
