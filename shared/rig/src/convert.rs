//! Between the IPC contract's samples and the model's types: the only place that knows both.
//! Decoding checks what a peer sent by the model's own rules (a broken or hostile sample is
//! refused, never a panic).

use cdpr_ipc::samples::{
    DISTURBANCE_NONE, DISTURBANCE_SINUSOID, DisturbanceSample, FAULT_KINDS, FAULT_SLOTS, FaultSlot, GainsSample,
    STATE_BRAKED, STATE_END, StateSample, TENSION_OK, TensionSample,
};
use cdpr_model::Vec3;
use cdpr_model::admission::StateRefusal;
use cdpr_model::disturbance::Disturbance;
use cdpr_model::fault::{Fault, FaultKind, KINDS, MAX_FAULTS, Schedule};
use cdpr_model::gains::Gains;
use cdpr_model::tick::{StateInput, TensionCommand};

// The contract's fault slots and kind codes are the model's schedule and kinds.
const _: () = assert!(FAULT_SLOTS == MAX_FAULTS);
const _: () = assert!(FAULT_KINDS.len() == KINDS.len());

/// The gains as a sample of `version`.
pub fn gains_sample(version: u64, g: &Gains) -> GainsSample {
    GainsSample {
        version,
        kp: g.kp.into(),
        ki: g.ki.into(),
        kd: g.kd.into(),
        ko: g.ko.into(),
        c: g.c.into(),
        ks: g.ks.into(),
    }
}

/// A gains sample's six vectors, unchecked (see [`Gains::check`]).
pub fn gains(s: &GainsSample) -> Gains {
    let v = Vec3::from;
    Gains {
        kp: v(s.kp),
        ki: v(s.ki),
        kd: v(s.kd),
        ko: v(s.ko),
        c: v(s.c),
        ks: v(s.ks),
    }
}

/// What the plant side receives from a tension sample that arrived during tick `k`, whose
/// state was sent at `k_sent_ns`: its stamps must be in order (`state_sent_ns <= received_ns
/// <= sent_ns`) and, for tick k's own answer, echo that state's `sent_ns` (else the watchdog
/// refuses it: `Refusal::Stamps`); a status other than OK is no command.
#[inline]
pub fn command(t: &TensionSample, k: u64, k_sent_ns: u64) -> TensionCommand {
    let in_order = t.state_sent_ns <= t.received_ns && t.received_ns <= t.sent_ns;
    TensionCommand {
        tick: t.tick,
        ok: t.status == TENSION_OK,
        stamped: in_order && (t.tick != k || t.state_sent_ns == k_sent_ns),
        tensions_n: t.tensions_n.into(),
        force_n: t.force_n.into(),
        force_error_n: t.force_error_n,
        gains_version: t.gains_version,
        estimated_m: (t.estimated_position_m.into(), t.estimated_velocity_m_s.into()),
    }
}

/// Why a disturbance definition cannot be put into a sample.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DefinitionError {
    #[error("{count} faults: a definition sample holds at most {max}")]
    TooManyFaults { count: usize, max: usize },
    #[error("the fault kind {name:?} has no code in the IPC contract (cdpr_ipc::samples::FAULT_KINDS)")]
    UnknownKind { name: &'static str },
}

/// The disturbance `d` with the fault schedule `s` (at most [`MAX_FAULTS`] faults) as one
/// definition sample.
pub fn disturbance_sample(seq: u64, d: &Disturbance, s: &Schedule) -> Result<DisturbanceSample, DefinitionError> {
    if s.faults.len() > MAX_FAULTS {
        return Err(DefinitionError::TooManyFaults {
            count: s.faults.len(),
            max: MAX_FAULTS,
        });
    }
    let (kind, amplitude_n, omega_rad_s, start_s) = match *d {
        Disturbance::None => (DISTURBANCE_NONE, [0.0; 3], 0.0, 0.0),
        Disturbance::Sinusoid {
            amplitude_n,
            omega_rad_s,
            start_s,
        } => (DISTURBANCE_SINUSOID, amplitude_n.into(), omega_rad_s, start_s),
    };
    let mut out = DisturbanceSample {
        seq,
        kind,
        amplitude_n,
        omega_rad_s,
        start_s,
        fault_seed: s.seed,
        fault_count: s.faults.len() as u64,
        faults: [FaultSlot::default(); FAULT_SLOTS],
    };
    for (slot, f) in out.faults.iter_mut().zip(&s.faults) {
        *slot = fault_slot(f)?;
    }
    Ok(out)
}

/// The disturbance of a definition, if it is well formed.
pub fn disturbance(s: &DisturbanceSample) -> Option<Disturbance> {
    let finite = s
        .amplitude_n
        .iter()
        .chain([&s.omega_rad_s, &s.start_s])
        .all(|v| v.is_finite());
    match (s.kind, finite) {
        (DISTURBANCE_NONE, _) => Some(Disturbance::None),
        (DISTURBANCE_SINUSOID, true) => Some(Disturbance::Sinusoid {
            amplitude_n: Vec3::from(s.amplitude_n),
            omega_rad_s: s.omega_rad_s,
            start_s: s.start_s,
        }),
        _ => None,
    }
}

/// The fault schedule of a definition, if every slot in use is well formed (the rules of a
/// scenario file).
pub fn schedule(s: &DisturbanceSample) -> Option<Schedule> {
    let n = usize::try_from(s.fault_count).ok().filter(|&n| n <= MAX_FAULTS)?;
    let faults = s.faults[..n].iter().map(fault).collect::<Option<Vec<_>>>()?;
    Some(Schedule {
        seed: s.fault_seed,
        faults,
    })
}

/// The faults of a definition in fixed slots, if every slot in use is well formed: what the
/// plant decodes mid-run, on the 1 kHz path, without allocating.
pub fn fault_slots(s: &DisturbanceSample) -> Option<(u64, [Option<Fault>; MAX_FAULTS])> {
    let n = usize::try_from(s.fault_count).ok().filter(|&n| n <= MAX_FAULTS)?;
    let mut out = [None; MAX_FAULTS];
    for (slot, f) in out.iter_mut().zip(&s.faults[..n]) {
        *slot = Some(fault(f)?);
    }
    Some((s.fault_seed, out))
}

fn fault_slot(f: &Fault) -> Result<FaultSlot, DefinitionError> {
    use FaultKind as K;
    let v = |a: Vec3, w: f64| [a.x, a.y, a.z, w];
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
    let index = FAULT_KINDS
        .iter()
        .position(|k| *k == name)
        .ok_or(DefinitionError::UnknownKind { name })?;
    Ok(FaultSlot {
        kind: index as u64 + 1,
        start_s: f.start_s,
        duration_s: f.duration_s,
        params,
    })
}

fn fault(slot: &FaultSlot) -> Option<Fault> {
    let name = FAULT_KINDS.get(usize::try_from(slot.kind).ok()?.checked_sub(1)?)?;
    Fault::from_parts(name, slot.start_s, slot.duration_s, slot.params).ok()
}

/// What the controller side takes from a state sample; flags outside the contract refuse it
/// (the other fields are [`cdpr_model::admission`]'s to check).
#[inline]
pub fn state_input(st: &StateSample) -> Result<StateInput, StateRefusal> {
    let unknown = st.flags & !(STATE_END | STATE_BRAKED);
    if unknown != 0 {
        return Err(StateRefusal::UnknownFlags {
            flags: st.flags,
            unknown,
        });
    }
    Ok(StateInput {
        tick: st.tick,
        t_s: st.t_s,
        period_s: st.period_s,
        braked: st.flags & STATE_BRAKED != 0,
        position_m: st.position_m.into(),
        velocity_m_s: st.velocity_m_s.into(),
        lengths_m: st.cable_lengths_m.into(),
        exact: false,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn a_tension_sample_is_a_command_only_with_an_ok_status() {
        let mut t = TensionSample {
            tick: 7,
            state_sent_ns: 0,
            received_ns: 0,
            sent_ns: 0,
            gains_version: 3,
            status: TENSION_OK,
            states_missed: 0,
            tensions_n: [1.0, 2.0, 3.0, 4.0],
            force_n: [0.5, 0.0, 49.0],
            force_error_n: 0.25,
            estimated_position_m: [0.0; 3],
            estimated_velocity_m_s: [0.0; 3],
        };
        let c = command(&t, 7, 0);
        assert!(c.ok && c.stamped && c.tick == 7 && c.gains_version == 3 && c.force_error_n == 0.25);
        assert_eq!(c.tensions_n, cdpr_model::Vec4::new(1.0, 2.0, 3.0, 4.0));
        assert!(!command(&t, 7, 5).stamped, "not the echo of tick 7's state");
        assert!(command(&t, 8, 5).stamped, "a late answer is not held to tick 8's state");
        let backwards = TensionSample {
            received_ns: 9,
            sent_ns: 8,
            ..t
        };
        assert!(!command(&backwards, 7, 0).stamped, "sent before it was received");
        for status in [cdpr_ipc::samples::TENSION_NO_COMMAND, 2, u64::MAX] {
            t.status = status;
            assert!(!command(&t, 7, 0).ok, "status {status}");
        }
    }

    #[test]
    fn the_contract_names_the_fault_kinds_in_the_models_order() {
        assert_eq!(FAULT_KINDS, KINDS);
    }

    #[test]
    fn a_schedule_too_long_for_the_sample_is_refused_not_cut() {
        let one = Fault {
            kind: FaultKind::Stuck,
            start_s: 1.0,
            duration_s: 0.5,
        };
        let schedule = Schedule {
            seed: 1,
            faults: vec![one; MAX_FAULTS + 1],
        };
        assert_eq!(
            disturbance_sample(1, &Disturbance::None, &schedule),
            Err(DefinitionError::TooManyFaults {
                count: MAX_FAULTS + 1,
                max: MAX_FAULTS
            })
        );
    }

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
        let s = disturbance_sample(4, &Disturbance::paper(), &schedule).expect("a definition");
        assert_eq!(super::schedule(&s), Some(schedule.clone()));
        let (seed, slots) = fault_slots(&s).expect("well formed");
        assert_eq!(seed, 9);
        assert_eq!(slots[..2], [Some(schedule.faults[0]), Some(schedule.faults[1])]);
        assert!(slots[2..].iter().all(Option::is_none));
        assert_eq!(disturbance(&s), Some(Disturbance::paper()));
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
            let mut s = disturbance_sample(1, &Disturbance::None, &Schedule::default()).expect("a definition");
            s.kind = dkind;
            s.amplitude_n = amplitude;
            s.fault_count = count;
            for slot in s.faults.iter_mut() {
                *slot = FaultSlot { kind, start_s: start, duration_s: duration, params };
            }
            if let Some(schedule) = schedule(&s) {
                prop_assert!(schedule.faults.len() <= MAX_FAULTS);
                prop_assert!((1..=KINDS.len() as u64).contains(&kind) || count == 0);
                for f in &schedule.faults {
                    prop_assert!(f.start_s.is_finite() && f.start_s >= 0.0 && f.duration_s > 0.0);
                }
            }
            if let Some(Disturbance::Sinusoid { amplitude_n, .. }) = disturbance(&s) {
                prop_assert!(amplitude_n.iter().all(|v| v.is_finite()));
            }
        }
    }
}
