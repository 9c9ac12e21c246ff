//! What the host did to the run: the steal time of a VM's CPUs (`/proc/stat`), read at a
//! run's start and end, never on the loop's path.

use serde::{Deserialize, Serialize};

/// The machine's CPU time counters at one moment, in USER_HZ ticks (`/proc/stat`'s `cpu` line).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CpuTimes {
    pub steal: u64,
    pub total: u64,
}

/// USER_HZ: the unit of `/proc/stat` (100 on every Linux build this runs on).
const TICKS_PER_S: f64 = 100.0;

impl CpuTimes {
    /// The counters now (None where `/proc/stat` cannot be read or has no steal column).
    pub fn now() -> Option<Self> {
        Self::parse(&std::fs::read_to_string("/proc/stat").ok()?)
    }

    /// The `cpu` line of a `/proc/stat` text.
    pub fn parse(stat: &str) -> Option<Self> {
        let line = stat.lines().find(|l| l.starts_with("cpu "))?;
        let fields: Vec<u64> = line
            .split_whitespace()
            .skip(1)
            .map(|f| f.parse().ok())
            .collect::<Option<_>>()?;
        // user nice system idle iowait irq softirq steal [guest guest_nice]: the guests are
        // already in user and nice.
        let steal = *fields.get(7)?;
        Some(CpuTimes {
            steal,
            total: fields.iter().take(8).sum(),
        })
    }
}

/// The host's steal time between two readings (`report.json`'s `steal`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StealReport {
    /// CPU time the host took from the VM's CPUs, all CPUs together, ms.
    pub steal_ms: f64,
    /// Its share of all the CPUs' time, per cent.
    pub share_percent: f64,
}

impl StealReport {
    pub fn between(start: CpuTimes, end: CpuTimes) -> Self {
        let steal = end.steal.saturating_sub(start.steal);
        let total = end.total.saturating_sub(start.total).max(1);
        StealReport {
            steal_ms: steal as f64 / TICKS_PER_S * 1e3,
            share_percent: 100.0 * steal as f64 / total as f64,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_steal_column_is_read_and_a_run_s_share_of_it_computed() {
        let a = CpuTimes::parse("cpu  100 0 50 800 10 0 5 35 0 0\ncpu0 1 2 3 4 5 6 7 8 9 10\n").expect("parses");
        assert_eq!(a, CpuTimes { steal: 35, total: 1000 });
        let b = CpuTimes::parse("cpu  200 0 90 1600 10 0 5 95 0 0\n").expect("parses");
        let s = StealReport::between(a, b);
        assert_eq!(s.steal_ms, 600.0);
        assert!((s.share_percent - 6.0).abs() < 1e-9, "{s:?}");
        assert_eq!(CpuTimes::parse("cpu  1 2 3\n"), None, "no steal column");
        assert!(CpuTimes::now().is_some(), "this machine's /proc/stat");
    }
}
