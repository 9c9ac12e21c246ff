//! The sample layouts that cross process boundaries: fixed-size, `#[repr(C)]`, with stable
//! type names so separately built binaries (or a bridge to real winch drives) agree on them.
//! docs/ipc.md documents every field. Times are CLOCK_MONOTONIC nanoseconds, lengths metres,
//! forces newtons.

use iceoryx2::prelude::*;

/// `StateSample::flags`: the run has ended, no more ticks follow.
pub const STATE_END: u64 = 1;

/// Plant to controller, once per tick: what a winch-side sensor system would report.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("cdpr::StateSample.v1")]
pub struct StateSample {
    /// Tick number k, from 0, continuous.
    pub tick: u64,
    /// When tick k was scheduled (`t_0 + k h`), ns.
    pub scheduled_ns: u64,
    /// When the plant sent this sample, ns.
    pub sent_ns: u64,
    /// [`STATE_END`] on the sample that ends a run.
    pub flags: u64,
    /// Simulated time of the tick, `k h`, seconds.
    pub t_s: f64,
    /// Control period h, seconds.
    pub period_s: f64,
    pub position_m: [f64; 3],
    pub velocity_m_s: [f64; 3],
    pub cable_lengths_m: [f64; 4],
    pub cable_rates_m_s: [f64; 4],
}

/// `TensionSample::status`: the tensions are valid.
pub const TENSION_OK: u64 = 0;
/// `TensionSample::status`: the controller could not compute tensions from this state.
pub const TENSION_NO_COMMAND: u64 = 1;

/// Controller to plant, once per state sample: the cable tensions to apply from now on.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("cdpr::TensionSample.v1")]
pub struct TensionSample {
    /// The tick of the state sample these tensions answer.
    pub tick: u64,
    /// That state sample's `sent_ns`, echoed.
    pub state_sent_ns: u64,
    /// When the controller took the state sample, ns.
    pub received_ns: u64,
    /// When the controller sent this sample, ns.
    pub sent_ns: u64,
    /// Version of the gains in use ([`GainsSample::version`], 0: the configured ones).
    pub gains_version: u64,
    /// [`TENSION_OK`] or [`TENSION_NO_COMMAND`].
    pub status: u64,
    /// State samples the controller never saw (gaps in tick numbers), cumulative.
    pub states_missed: u64,
    pub tensions_n: [f64; 4],
    /// The task-space force the tensions were computed from.
    pub force_n: [f64; 3],
}

/// `DisturbanceSample::kind`: no external force.
pub const DISTURBANCE_NONE: u64 = 0;
/// `DisturbanceSample::kind`: `amplitude sin(omega (t - start))` from `start` on.
pub const DISTURBANCE_SINUSOID: u64 = 1;

/// disturbance-proc to plant: the external force on the end-effector, as a function of the
/// simulated time, so that the plant evaluates it at each tick (lockstep runs stay exact).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("cdpr::DisturbanceSample.v1")]
pub struct DisturbanceSample {
    /// Increases with every new definition.
    pub seq: u64,
    pub kind: u64,
    pub amplitude_n: [f64; 3],
    pub omega_rad_s: f64,
    pub start_s: f64,
}

/// tuner-proc to controller: new gains, applied at the next tick, bumplessly.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("cdpr::GainsSample.v1")]
pub struct GainsSample {
    /// Non-zero, different for every push.
    pub version: u64,
    pub kp: [f64; 3],
    pub ki: [f64; 3],
    pub kd: [f64; 3],
    pub ko: [f64; 3],
    pub c: [f64; 3],
    pub ks: [f64; 3],
}

/// Any process to all: stop the run (Ctrl-C in one process stops them all).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("cdpr::StopSample.v1")]
pub struct StopSample {
    /// Process id of the sender.
    pub pid: u64,
}

impl GainsSample {
    pub fn from_gains(version: u64, g: &crate::gains::Gains) -> Self {
        Self {
            version,
            kp: g.kp.into(),
            ki: g.ki.into(),
            kd: g.kd.into(),
            ko: g.ko.into(),
            c: g.c.into(),
            ks: g.ks.into(),
        }
    }

    /// The gains, if every value is finite and not negative.
    pub fn gains(&self) -> Option<crate::gains::Gains> {
        let all = [self.kp, self.ki, self.kd, self.ko, self.c, self.ks];
        if !all.iter().flatten().all(|v| v.is_finite() && *v >= 0.0) {
            return None;
        }
        let v = crate::Vec3::from;
        Some(crate::gains::Gains {
            kp: v(self.kp),
            ki: v(self.ki),
            kd: v(self.kd),
            ko: v(self.ko),
            c: v(self.c),
            ks: v(self.ks),
        })
    }
}

impl DisturbanceSample {
    pub fn from_disturbance(seq: u64, d: &crate::disturbance::Disturbance) -> Self {
        match *d {
            crate::disturbance::Disturbance::None => Self {
                seq,
                kind: DISTURBANCE_NONE,
                amplitude_n: [0.0; 3],
                omega_rad_s: 0.0,
                start_s: 0.0,
            },
            crate::disturbance::Disturbance::Sinusoid {
                amplitude_n,
                omega_rad_s,
                start_s,
            } => Self {
                seq,
                kind: DISTURBANCE_SINUSOID,
                amplitude_n: amplitude_n.into(),
                omega_rad_s,
                start_s,
            },
        }
    }

    /// The disturbance, if the sample is well formed.
    pub fn disturbance(&self) -> Option<crate::disturbance::Disturbance> {
        let finite = self
            .amplitude_n
            .iter()
            .chain([&self.omega_rad_s, &self.start_s])
            .all(|v| v.is_finite());
        match (self.kind, finite) {
            (DISTURBANCE_NONE, _) => Some(crate::disturbance::Disturbance::None),
            (DISTURBANCE_SINUSOID, true) => Some(crate::disturbance::Disturbance::Sinusoid {
                amplitude_n: crate::Vec3::from(self.amplitude_n),
                omega_rad_s: self.omega_rad_s,
                start_s: self.start_s,
            }),
            _ => None,
        }
    }
}
