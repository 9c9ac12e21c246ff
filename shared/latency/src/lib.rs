//! The rig's latency books: one HdrHistogram per loop stage, recorded in nanoseconds
//! without allocating (the histograms are sized up front), reported in microseconds.
//!
//! Stages (design notes, loop timing contract), all taken from the scheduled tick or the
//! samples' CLOCK_MONOTONIC stamps so that stalls are not hidden:
//! the kernel's timer wake-up lateness (what cyclictest measures), plant wake-up lateness
//! (after the spin that absorbs the timer's lateness), state transport (plant send to
//! controller receive), controller compute, tension transport (controller send to plant
//! receive), round trip (state sent to tension received) and sensor-to-actuator (scheduled
//! tick to the tension's arrival at the plant), which the budget is held against.

use hdrhistogram::Histogram;
use std::io::Write;

/// The stages of one tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// The kernel's lateness waking the plant's absolute sleep (before the spin that follows).
    TimerWakeup,
    PlantWakeup,
    StateTransport,
    ControllerCompute,
    TensionTransport,
    RoundTrip,
    SensorToActuator,
}

impl Stage {
    pub const ALL: [Stage; 7] = [
        Stage::TimerWakeup,
        Stage::PlantWakeup,
        Stage::StateTransport,
        Stage::ControllerCompute,
        Stage::TensionTransport,
        Stage::RoundTrip,
        Stage::SensorToActuator,
    ];

    /// The stage's key in reports and its .hgrm file name.
    pub fn name(self) -> &'static str {
        match self {
            Stage::TimerWakeup => "timer_wakeup",
            Stage::PlantWakeup => "plant_wakeup",
            Stage::StateTransport => "state_transport",
            Stage::ControllerCompute => "controller_compute",
            Stage::TensionTransport => "tension_transport",
            Stage::RoundTrip => "round_trip",
            Stage::SensorToActuator => "sensor_to_actuator",
        }
    }
}

/// Percentiles of one stage, microseconds (also the shape of each `latency_us` entry in
/// `report.json`).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Percentiles {
    pub p50: f64,
    pub p90: f64,
    pub p99: f64,
    pub p999: f64,
    pub p9999: f64,
    pub max: f64,
    pub count: u64,
}

/// Largest latency a histogram holds, nanoseconds (60 s); larger values are clamped to it.
pub const MAX_TRACKABLE_NS: u64 = 60_000_000_000;

/// One histogram per stage.
#[derive(Debug, Clone)]
pub struct StageHistograms {
    histograms: Vec<Histogram<u64>>,
}

impl Default for StageHistograms {
    fn default() -> Self {
        Self::new()
    }
}

impl StageHistograms {
    /// Empty histograms, 3 significant digits from 1 ns to 60 s.
    pub fn new() -> Self {
        let histograms = Stage::ALL
            .iter()
            .map(|_| {
                // Constant, valid bounds: creation cannot fail.
                Histogram::new_with_bounds(1, MAX_TRACKABLE_NS, 3).unwrap_or_else(|_| unreachable!("valid bounds"))
            })
            .collect();
        Self { histograms }
    }

    /// Records `ns` for `stage`; negative or zero values count as 1 ns, huge ones as the maximum.
    /// Never allocates.
    #[inline]
    pub fn record(&mut self, stage: Stage, ns: i64) {
        let v = (ns.max(1) as u64).min(MAX_TRACKABLE_NS);
        self.histograms[stage as usize].saturating_record(v);
    }

    /// Records `count` values of `ns` for `stage` (within the trackable range).
    pub fn record_n(&mut self, stage: Stage, ns: u64, count: u64) {
        let v = ns.clamp(1, MAX_TRACKABLE_NS);
        let _ = self.histograms[stage as usize].record_n(v, count);
    }

    /// Empties every histogram (keeps their memory).
    pub fn reset(&mut self) {
        self.histograms.iter_mut().for_each(Histogram::reset);
    }

    pub fn histogram(&self, stage: Stage) -> &Histogram<u64> {
        &self.histograms[stage as usize]
    }

    /// Percentiles of `stage` in microseconds.
    pub fn percentiles(&self, stage: Stage) -> Percentiles {
        percentiles(self.histogram(stage))
    }

    /// Writes `stage` as a percentile distribution in HdrHistogram's .hgrm text format
    /// (values in microseconds), which HdrHistogram's plotter reads.
    pub fn write_hgrm(&self, stage: Stage, mut w: impl Write) -> std::io::Result<()> {
        write_hgrm(self.histogram(stage), &mut w)
    }
}

/// Percentiles of a histogram of nanoseconds, in microseconds.
pub fn percentiles(h: &Histogram<u64>) -> Percentiles {
    let us = |q: f64| h.value_at_quantile(q) as f64 / 1e3;
    Percentiles {
        p50: us(0.5),
        p90: us(0.9),
        p99: us(0.99),
        p999: us(0.999),
        p9999: us(0.9999),
        max: h.max() as f64 / 1e3,
        count: h.len(),
    }
}

/// An empty histogram of nanoseconds with the stages' bounds (1 ns to 60 s, 3 digits).
pub fn histogram() -> Histogram<u64> {
    // Constant, valid bounds: creation cannot fail.
    Histogram::new_with_bounds(1, MAX_TRACKABLE_NS, 3).unwrap_or_else(|_| unreachable!("valid bounds"))
}

/// A histogram (nanoseconds) as .hgrm text in microseconds, 5 ticks per half-distance.
pub fn write_hgrm(h: &Histogram<u64>, w: &mut impl Write) -> std::io::Result<()> {
    writeln!(
        w,
        "{:>12} {:>14} {:>10} {:>14}",
        "Value", "Percentile", "TotalCount", "1/(1-Percentile)"
    )?;
    writeln!(w)?;
    for v in h.iter_quantiles(5) {
        let q = v.quantile_iterated_to();
        let inv = if q < 1.0 {
            format!("{:.2}", 1.0 / (1.0 - q))
        } else {
            "inf".to_string()
        };
        writeln!(
            w,
            "{:>12.3} {:>14.12} {:>10} {:>14}",
            v.value_iterated_to() as f64 / 1e3,
            q,
            v.count_since_last_iteration(),
            inv
        )?;
    }
    let mean = h.mean() / 1e3;
    let sd = h.stdev() / 1e3;
    writeln!(w, "#[Mean    = {mean:>12.3}, StdDeviation   = {sd:>12.3}]")?;
    writeln!(
        w,
        "#[Max     = {:>12.3}, Total count    = {:>12}]",
        h.max() as f64 / 1e3,
        h.len()
    )?;
    writeln!(
        w,
        "#[Buckets = {:>12}, SubBuckets     = {:>12}]",
        h.buckets(),
        h.distinct_values()
    )?;
    Ok(())
}

/// The stages `intervals.csv` reports after its totals (p50, p99 and max each, microseconds).
pub const CSV_STAGES: [Stage; 4] = [
    Stage::TimerWakeup,
    Stage::PlantWakeup,
    Stage::RoundTrip,
    Stage::SensorToActuator,
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_known_values() {
        let mut s = StageHistograms::new();
        for us in 1..=1000 {
            s.record(Stage::RoundTrip, us * 1000);
        }
        let p = s.percentiles(Stage::RoundTrip);
        assert_eq!(p.count, 1000);
        assert!((p.p50 - 500.0).abs() <= 1.0, "{p:?}");
        assert!((p.p99 - 990.0).abs() <= 1.0, "{p:?}");
        assert!((p.max - 1000.0).abs() <= 1.0, "{p:?}");
        assert_eq!(s.percentiles(Stage::PlantWakeup).count, 0);
    }

    #[test]
    fn out_of_range_values_are_clamped_not_lost() {
        let mut s = StageHistograms::new();
        s.record(Stage::PlantWakeup, -5);
        s.record(Stage::PlantWakeup, i64::MAX);
        assert_eq!(s.percentiles(Stage::PlantWakeup).count, 2);
    }

    #[test]
    fn hgrm_output_ends_at_the_maximum() {
        let mut s = StageHistograms::new();
        for ns in [10_000, 20_000, 30_000, 400_000] {
            s.record(Stage::SensorToActuator, ns);
        }
        let mut out = Vec::new();
        s.write_hgrm(Stage::SensorToActuator, &mut out)
            .expect("write to memory");
        let text = String::from_utf8(out).expect("utf-8");
        assert!(text.starts_with("       Value"));
        assert!(text.contains("Total count    =            4"), "{text}");
        let last_row = text
            .lines()
            .rfind(|l| !l.starts_with('#') && !l.trim().is_empty())
            .expect("rows");
        assert!(last_row.trim_start().starts_with("400."), "{last_row}");
    }
}
