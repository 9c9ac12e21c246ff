//! The sample layouts that cross process boundaries: fixed-size, `#[repr(C)]`, with stable
//! type names so separately built binaries (or a bridge to real winch drives) agree on them.
//! docs/ipc.md documents every field. Times are CLOCK_MONOTONIC nanoseconds, lengths metres,
//! forces newtons.

use iceoryx2::prelude::*;

/// `StateSample::flags`: the run has ended, no more ticks follow.
pub const STATE_END: u64 = 1;
/// `StateSample::flags`: the plant is in its safe state (winch brakes on); a controller holds
/// its integrator at the weight so that the brakes' release is bumpless.
pub const STATE_BRAKED: u64 = 2;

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
#[type_name("cdpr::TensionSample.v2")]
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
    /// How far the force the tensions produce is from `force_n` (0 unless the distribution
    /// found no feasible tensions), newtons.
    pub force_error_n: f64,
}

/// `DisturbanceSample::kind`: no external force.
pub const DISTURBANCE_NONE: u64 = 0;
/// `DisturbanceSample::kind`: `amplitude sin(omega (t - start))` from `start` on.
pub const DISTURBANCE_SINUSOID: u64 = 1;

/// disturbance-proc to plant: the external force on the end-effector, as a function of the
/// simulated time, and the schedule of injected faults, so that the plant evaluates both at
/// each tick (lockstep runs stay exact).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("cdpr::DisturbanceSample.v2")]
pub struct DisturbanceSample {
    /// Increases with every new definition.
    pub seq: u64,
    pub kind: u64,
    pub amplitude_n: [f64; 3],
    pub omega_rad_s: f64,
    pub start_s: f64,
    /// Seed of the faults' random draws (noise, drops).
    pub fault_seed: u64,
    /// Faults in use in `faults` (at most `fault::MAX_FAULTS`).
    pub fault_count: u64,
    pub faults: [FaultSlot; crate::fault::MAX_FAULTS],
}

/// One fault of [`DisturbanceSample::faults`]: `kind` is 1 + the index of its name in
/// `fault::KINDS` (0: unused slot); `params` by kind: sinusoid `[ax, ay, az, omega]`,
/// step/impulse `[fx, fy, fz, -]`, payload `[factor]`, noise `[sigma]`, bias `[bx, by, bz]`,
/// drop `[probability]`, delay `[ticks]`, slack `[cable]`, limit `[cable, max]`.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("cdpr::FaultSlot.v1")]
pub struct FaultSlot {
    pub kind: u64,
    pub start_s: f64,
    /// Infinite: until the run ends.
    pub duration_s: f64,
    pub params: [f64; 4],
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
        let (kind, amplitude_n, omega_rad_s, start_s) = match *d {
            crate::disturbance::Disturbance::None => (DISTURBANCE_NONE, [0.0; 3], 0.0, 0.0),
            crate::disturbance::Disturbance::Sinusoid {
                amplitude_n,
                omega_rad_s,
                start_s,
            } => (DISTURBANCE_SINUSOID, amplitude_n.into(), omega_rad_s, start_s),
        };
        Self {
            seq,
            kind,
            amplitude_n,
            omega_rad_s,
            start_s,
            fault_seed: 0,
            fault_count: 0,
            faults: [FaultSlot::default(); crate::fault::MAX_FAULTS],
        }
    }

    /// The disturbance `d` with the fault schedule `s` (at most `fault::MAX_FAULTS` faults).
    pub fn with_faults(seq: u64, d: &crate::disturbance::Disturbance, s: &crate::fault::Schedule) -> Self {
        let mut out = Self::from_disturbance(seq, d);
        out.fault_seed = s.seed;
        out.fault_count = s.faults.len().min(crate::fault::MAX_FAULTS) as u64;
        for (slot, f) in out.faults.iter_mut().zip(&s.faults) {
            *slot = FaultSlot::from_fault(f);
        }
        out
    }

    /// The fault schedule, if every slot in use is well formed (the rules of a scenario file).
    pub fn schedule(&self) -> Option<crate::fault::Schedule> {
        let n = usize::try_from(self.fault_count)
            .ok()
            .filter(|&n| n <= crate::fault::MAX_FAULTS)?;
        let faults = self.faults[..n]
            .iter()
            .map(FaultSlot::fault)
            .collect::<Option<Vec<_>>>()?;
        Some(crate::fault::Schedule {
            seed: self.fault_seed,
            faults,
        })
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

impl FaultSlot {
    pub fn from_fault(f: &crate::fault::Fault) -> Self {
        use crate::fault::FaultKind as K;
        let v = |a: crate::Vec3, w: f64| [a.x, a.y, a.z, w];
        let (name, params) = match f.kind {
            K::Sinusoid {
                amplitude_n,
                omega_rad_s,
            } => ("sinusoid", v(amplitude_n, omega_rad_s)),
            K::Step { force_n } => ("step", v(force_n, 0.0)),
            K::Impulse { force_n } => ("impulse", v(force_n, 0.0)),
            K::Payload { factor } => ("payload", [factor, 0.0, 0.0, 0.0]),
            K::Noise { sigma_m } => ("noise", [sigma_m, 0.0, 0.0, 0.0]),
            K::Bias { bias_m } => ("bias", v(bias_m, 0.0)),
            K::Stuck => ("stuck", [0.0; 4]),
            K::Nan => ("nan", [0.0; 4]),
            K::Drop { probability } => ("drop", [probability, 0.0, 0.0, 0.0]),
            K::Delay { ticks } => ("delay", [f64::from(ticks), 0.0, 0.0, 0.0]),
            K::Slack { cable } => ("slack", [cable as f64, 0.0, 0.0, 0.0]),
            K::Limit { cable, max_n } => ("limit", [cable as f64, max_n, 0.0, 0.0]),
        };
        let kind = crate::fault::KINDS
            .iter()
            .position(|k| *k == name)
            .map_or(0, |i| i as u64 + 1);
        Self {
            kind,
            start_s: f.start_s,
            duration_s: f.duration_s,
            params,
        }
    }

    /// The fault, if the slot is well formed by the rules of a scenario file.
    pub fn fault(&self) -> Option<crate::fault::Fault> {
        let name = crate::fault::KINDS.get(usize::try_from(self.kind).ok()?.checked_sub(1)?)?;
        crate::fault::Fault::from_parts(name, self.start_s, self.duration_s, self.params).ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fault::{Fault, FaultKind, KINDS, MAX_FAULTS, Schedule};
    use proptest::prelude::*;

    #[test]
    fn a_schedule_survives_the_sample() {
        let schedule = Schedule {
            seed: 9,
            faults: vec![
                Fault {
                    kind: FaultKind::Limit { cable: 2, max_n: 40.0 },
                    start_s: 1.0,
                    duration_s: 0.5,
                },
                Fault {
                    kind: FaultKind::Delay { ticks: 3 },
                    start_s: 2.0,
                    duration_s: f64::INFINITY,
                },
            ],
        };
        let s = DisturbanceSample::with_faults(4, &crate::disturbance::Disturbance::paper(), &schedule);
        assert_eq!(s.schedule(), Some(schedule));
        assert_eq!(s.disturbance(), Some(crate::disturbance::Disturbance::paper()));
    }

    fn any_f64() -> impl Strategy<Value = f64> {
        prop_oneof![prop::num::f64::ANY, -10.0..10.0f64, Just(0.0), Just(1.0), Just(3.0)]
    }

    proptest! {
        /// Random sample contents (what a broken or hostile peer could send) are refused or
        /// give a schedule every fault of which is valid; nothing panics.
        #[test]
        fn random_disturbance_samples_are_refused_or_valid(
            kind in 0u64..20,
            count in 0u64..20,
            start in any_f64(),
            duration in any_f64(),
            params in prop::array::uniform4(any_f64()),
            amplitude in prop::array::uniform3(any_f64()),
            dkind in 0u64..3,
        ) {
            let mut s = DisturbanceSample::from_disturbance(1, &crate::disturbance::Disturbance::None);
            s.kind = dkind;
            s.amplitude_n = amplitude;
            s.fault_count = count;
            for slot in s.faults.iter_mut() {
                *slot = FaultSlot { kind, start_s: start, duration_s: duration, params };
            }
            if let Some(schedule) = s.schedule() {
                prop_assert!(schedule.faults.len() <= MAX_FAULTS);
                prop_assert!((1..=KINDS.len() as u64).contains(&kind) || count == 0);
                for f in &schedule.faults {
                    prop_assert!(f.start_s.is_finite() && f.start_s >= 0.0 && f.duration_s > 0.0);
                }
            }
            if let Some(crate::disturbance::Disturbance::Sinusoid { amplitude_n, .. }) = s.disturbance() {
                prop_assert!(amplitude_n.iter().all(|v| v.is_finite()));
            }
        }

        /// Random tension samples: the watchdog accepts exactly the finite, non-negative,
        /// within-limit ones with an OK status.
        #[test]
        fn random_tension_samples_are_refused_unless_valid(
            t in prop::array::uniform4(any_f64()),
            f in prop::array::uniform3(any_f64()),
            status in 0u64..3,
        ) {
            let rig = crate::config::RigSection {
                negative_tensions: crate::config::NegativeTensions::Refuse,
                ..Default::default()
            };
            let mut w = crate::rig::safety::Watchdog::new(&rig, 1e-3);
            let sample = TensionSample {
                tick: 0, state_sent_ns: 0, received_ns: 0, sent_ns: 0, gains_version: 0,
                status, states_missed: 0, tensions_n: t, force_n: f, force_error_n: 0.0,
            };
            let valid = status == TENSION_OK
                && t.iter().chain(&f).all(|v| v.is_finite())
                && t.iter().all(|&v| (0.0..=rig.max_tension_n).contains(&v));
            prop_assert_eq!(w.check(&sample).is_ok(), valid);
        }
    }
}
