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
#[type_name("cdpr::TensionSample.v3")]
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
    /// The position the controller computed from (its estimate when it reads encoders, else
    /// the state it was shown); zero when `status` is not OK.
    pub estimated_position_m: [f64; 3],
    /// The velocity the controller computed from, as `estimated_position_m`.
    pub estimated_velocity_m_s: [f64; 3],
}

/// Fault slots in a [`DisturbanceSample`].
pub const FAULT_SLOTS: usize = 16;

/// `FaultSlot::kind` codes: 1 + the index of a fault kind's name here (0: an unused slot).
pub const FAULT_KINDS: [&str; 12] = [
    "sinusoid", "step", "impulse", "payload", "noise", "bias", "stuck", "nan", "drop", "delay", "slack", "limit",
];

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
    /// Faults in use in `faults` (at most [`FAULT_SLOTS`]).
    pub fault_count: u64,
    pub faults: [FaultSlot; FAULT_SLOTS],
}

/// One fault of [`DisturbanceSample::faults`]: `kind` is 1 + the index of its name in
/// [`FAULT_KINDS`] (0: unused slot); `params` by kind: sinusoid `[ax, ay, az, omega]`,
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

/// [`GainsReplySample::status`]: the gains were taken; they are in use after the next tick
/// that gives a command (its tension sample carries their version).
pub const GAINS_ACCEPTED: u64 = 0;
/// [`GainsReplySample::status`]: the gains were refused; the controller keeps its own.
pub const GAINS_REFUSED: u64 = 1;

/// Controller to pushers: what became of a gains push, one reply per [`GainsSample`] received.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("cdpr::GainsReplySample.v1")]
pub struct GainsReplySample {
    /// The version of the push this answers.
    pub version: u64,
    /// [`GAINS_ACCEPTED`] or [`GAINS_REFUSED`].
    pub status: u64,
    /// Why the gains were refused (the value and the bound it broke), UTF-8, padded with NUL
    /// bytes; empty when accepted.
    pub reason: [u8; 240],
}

impl GainsReplySample {
    /// A reply to push `version`; `reason` (refused) is cut at 240 bytes, on a character
    /// boundary. Writes into the sample, without allocating.
    pub fn new(version: u64, refusal: Option<&dyn std::fmt::Display>) -> Self {
        let mut reply = Self {
            version,
            status: if refusal.is_some() {
                GAINS_REFUSED
            } else {
                GAINS_ACCEPTED
            },
            reason: [0; 240],
        };
        if let Some(why) = refusal {
            let mut w = Truncating {
                buf: &mut reply.reason,
                len: 0,
            };
            let _ = std::fmt::write(&mut w, format_args!("{why}"));
        }
        reply
    }

    /// The reason, up to its first NUL byte.
    pub fn reason(&self) -> &str {
        let end = self.reason.iter().position(|&b| b == 0).unwrap_or(self.reason.len());
        // Written whole characters only; a foreign writer's bad bytes read as cut there.
        match std::str::from_utf8(&self.reason[..end]) {
            Ok(s) => s,
            Err(e) => std::str::from_utf8(&self.reason[..e.valid_up_to()]).unwrap_or_default(),
        }
    }
}

/// A `fmt::Write` into a fixed buffer that keeps what fits, whole characters only.
struct Truncating<'a> {
    buf: &'a mut [u8],
    len: usize,
}

impl std::fmt::Write for Truncating<'_> {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        for c in s.chars() {
            let n = c.len_utf8();
            if self.len + n > self.buf.len() {
                break;
            }
            c.encode_utf8(&mut self.buf[self.len..self.len + n]);
            self.len += n;
        }
        Ok(())
    }
}

/// Any process to all: stop the run (Ctrl-C in one process stops them all).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("cdpr::StopSample.v1")]
pub struct StopSample {
    /// Process id of the sender.
    pub pid: u64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{align_of, offset_of, size_of};

    /// (field, offset, size) rows of one layout.
    type Rows = Vec<(&'static str, usize, usize)>;

    /// The size of the field `f` picks out of a `T`.
    fn size_of_field<T, F>(_: fn(&T) -> &F) -> usize {
        size_of::<F>()
    }

    /// (field, offset, size) of each field, in declaration order.
    macro_rules! fields {
        ($t:ty: $($f:ident),+) => {
            vec![$((stringify!($f), offset_of!($t, $f), size_of_field(|s: &$t| &s.$f))),+]
        };
    }

    /// The rows of the byte-layout table headed `### `<name>`` in docs/ipc.md, and the size
    /// its heading gives.
    fn documented(doc: &str, name: &str) -> (Vec<(String, usize, usize)>, usize) {
        let heading = format!("### `{name}` (");
        let start = doc
            .lines()
            .position(|l| l.starts_with(&heading))
            .unwrap_or_else(|| panic!("docs/ipc.md has no layout table for {name}"));
        let lines: Vec<&str> = doc.lines().collect();
        let size = lines[start]
            .rsplit(": ")
            .next()
            .and_then(|t| t.strip_suffix(" bytes"))
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("{name}: no size in {:?}", lines[start]));
        let rows = lines[start + 1..]
            .iter()
            .skip_while(|l| !l.starts_with("| offset"))
            .skip(2)
            .take_while(|l| l.starts_with('|'))
            .map(|l| {
                let cells: Vec<&str> = l.split('|').map(str::trim).collect();
                let number = |i: usize| cells[i].parse().unwrap_or_else(|_| panic!("{name}: {l}"));
                (cells[3].trim_matches('`').to_string(), number(1), number(2))
            })
            .collect();
        (rows, size)
    }

    #[test]
    fn a_gains_reply_carries_its_reason_cut_on_a_character_boundary() {
        let ok = GainsReplySample::new(7, None);
        assert_eq!((ok.version, ok.status, ok.reason()), (7, GAINS_ACCEPTED, ""));
        let why = "ko[2] = 790.69: outside the safe envelope [0.1, 100]";
        let refused = GainsReplySample::new(8, Some(&why));
        assert_eq!((refused.status, refused.reason()), (GAINS_REFUSED, why));
        // 239 ASCII bytes and a two-byte character: the character does not fit and is left out.
        let long = format!("{}é and more", "a".repeat(239));
        let cut = GainsReplySample::new(9, Some(&long));
        assert_eq!(cut.reason(), "a".repeat(239));
    }

    #[test]
    fn the_byte_layout_tables_in_docs_ipc_md_are_the_types() {
        let doc =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/ipc.md")).expect("docs/ipc.md");
        let types: [(&str, Rows, usize, usize); 7] = [
            (
                "StateSample",
                fields!(StateSample: tick, scheduled_ns, sent_ns, flags, t_s, period_s, position_m,
                    velocity_m_s, cable_lengths_m, cable_rates_m_s),
                size_of::<StateSample>(),
                align_of::<StateSample>(),
            ),
            (
                "TensionSample",
                fields!(TensionSample: tick, state_sent_ns, received_ns, sent_ns, gains_version, status,
                    states_missed, tensions_n, force_n, force_error_n, estimated_position_m, estimated_velocity_m_s),
                size_of::<TensionSample>(),
                align_of::<TensionSample>(),
            ),
            (
                "DisturbanceSample",
                fields!(DisturbanceSample: seq, kind, amplitude_n, omega_rad_s, start_s, fault_seed,
                    fault_count, faults),
                size_of::<DisturbanceSample>(),
                align_of::<DisturbanceSample>(),
            ),
            (
                "FaultSlot",
                fields!(FaultSlot: kind, start_s, duration_s, params),
                size_of::<FaultSlot>(),
                align_of::<FaultSlot>(),
            ),
            (
                "GainsSample",
                fields!(GainsSample: version, kp, ki, kd, ko, c, ks),
                size_of::<GainsSample>(),
                align_of::<GainsSample>(),
            ),
            (
                "GainsReplySample",
                fields!(GainsReplySample: version, status, reason),
                size_of::<GainsReplySample>(),
                align_of::<GainsReplySample>(),
            ),
            (
                "StopSample",
                fields!(StopSample: pid),
                size_of::<StopSample>(),
                align_of::<StopSample>(),
            ),
        ];
        for (name, fields, size, align) in types {
            let (rows, documented_size) = documented(&doc, name);
            let actual: Vec<(String, usize, usize)> = fields.iter().map(|(f, o, s)| (f.to_string(), *o, *s)).collect();
            assert_eq!(
                rows, actual,
                "{name}: docs/ipc.md against the type (field, offset, size)"
            );
            assert_eq!(documented_size, size, "{name}: size");
            assert_eq!(align, 8, "{name}: alignment");
            // No padding: the fields fill the sample end to end.
            assert_eq!(actual.iter().map(|r| r.2).sum::<usize>(), size, "{name}: padding");
        }
    }
}
