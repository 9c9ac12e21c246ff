//! The recording's channels: one JSON message per tick on each per-tick channel, and events.
//! Every message carries `tick`; the per-tick channels log at the tick's time. Each channel
//! has a JSON Schema built from the same field list that names its message's fields, so
//! Foxglove knows every number's type (a test holds messages and schemas together).

use crate::frame::{BusRecord, STAGES, TickRecord};
use cdpr_ipc::samples::{FAULT_KINDS, GainsSample, StateSample, TensionSample};
use serde::{Deserialize, Serialize};

/// The true and the estimated state, the reference and the error.
pub const STATE: &str = "/state";
/// Commanded and applied tensions, the force asked for, the gains version.
pub const TENSION: &str = "/tension";
/// Each stage's latency and the deadline misses.
pub const LATENCY: &str = "/latency";
/// The safe state and the active faults.
pub const SAFETY: &str = "/safety";
/// The state sample as the controller was shown it (what replay feeds the controller).
pub const CONTROLLER_INPUT: &str = "/controller_input";
/// Tension samples that came after their tick's budget (events).
pub const LATE_TENSION: &str = "/late_tension";
/// Gains pushes (events).
pub const GAINS: &str = "/gains";
/// A bridge's bus every recorded tick: the exchange, the books so far, each drive's state,
/// error code, torques and encoder count (bridge-proc only: a simulation writes none).
pub const BUS: &str = "/bus";

/// The channels with a message every recorded tick.
pub const PER_TICK: [&str; 5] = [STATE, TENSION, LATENCY, SAFETY, CONTROLLER_INPUT];
/// Every channel.
pub const ALL: [&str; 8] = [
    STATE,
    TENSION,
    LATENCY,
    SAFETY,
    CONTROLLER_INPUT,
    LATE_TENSION,
    GAINS,
    BUS,
];

/// The MCAP metadata record that describes the run (`config`: the scenario as TOML, `rig`,
/// `mode`, `period_s`, `record_every`), and the one written at the end (`dropped`, `ticks`).
pub const RUN_METADATA: &str = "cdpr-rig run";
pub const END_METADATA: &str = "cdpr-rig recording";

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StateMessage {
    pub tick: u64,
    pub t_s: f64,
    pub position_m: [f64; 3],
    pub velocity_m_s: [f64; 3],
    /// What the controller computed from (its estimate, or what it was shown); null when the
    /// tick's tension did not arrive in time.
    pub estimated_position_m: Option<[f64; 3]>,
    pub estimated_velocity_m_s: Option<[f64; 3]>,
    pub reference_m: [f64; 3],
    pub error_m: [f64; 3],
    pub error_norm_m: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TensionMessage {
    pub tick: u64,
    pub t_s: f64,
    /// The controller's answer to this tick (null: none in time).
    #[serde(default, deserialize_with = "null_is_nan::maybe_numbers")]
    pub commanded_n: Option<[f64; 4]>,
    #[serde(default, deserialize_with = "null_is_nan::maybe_numbers")]
    pub force_n: Option<[f64; 3]>,
    pub force_error_n: Option<f64>,
    pub status: Option<u64>,
    pub gains_version: Option<u64>,
    /// What the winches applied.
    #[serde(deserialize_with = "null_is_nan::numbers")]
    pub applied_n: [f64; 4],
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LatencyMessage {
    pub tick: u64,
    pub t_s: f64,
    pub timer_wakeup_us: Option<f64>,
    pub plant_wakeup_us: Option<f64>,
    pub state_transport_us: Option<f64>,
    pub controller_compute_us: Option<f64>,
    pub tension_transport_us: Option<f64>,
    pub round_trip_us: Option<f64>,
    pub sensor_to_actuator_us: Option<f64>,
    pub deadline_miss: bool,
    pub deadline_misses: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SafetyMessage {
    pub tick: u64,
    pub t_s: f64,
    pub braked: bool,
    /// Bit i: `FAULT_KINDS[i]` acts.
    pub fault_mask: u16,
    pub faults: Vec<String>,
}

/// A state sample as sent, every field (replay feeds it to the controller bit for bit: JSON
/// numbers written by serde_json read back to the same f64).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerInputMessage {
    pub tick: u64,
    #[serde(deserialize_with = "null_is_nan::number")]
    pub t_s: f64,
    #[serde(deserialize_with = "null_is_nan::number")]
    pub period_s: f64,
    pub flags: u64,
    pub scheduled_ns: u64,
    pub sent_ns: u64,
    #[serde(deserialize_with = "null_is_nan::numbers")]
    pub position_m: [f64; 3],
    #[serde(deserialize_with = "null_is_nan::numbers")]
    pub velocity_m_s: [f64; 3],
    #[serde(deserialize_with = "null_is_nan::numbers")]
    pub cable_lengths_m: [f64; 4],
    #[serde(deserialize_with = "null_is_nan::numbers")]
    pub cable_rates_m_s: [f64; 4],
}

/// A tension sample, every field that is the controller's answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AnswerMessage {
    pub tick: u64,
    pub status: u64,
    pub gains_version: u64,
    #[serde(deserialize_with = "null_is_nan::numbers")]
    pub tensions_n: [f64; 4],
    #[serde(deserialize_with = "null_is_nan::numbers")]
    pub force_n: [f64; 3],
    #[serde(deserialize_with = "null_is_nan::number")]
    pub force_error_n: f64,
    #[serde(deserialize_with = "null_is_nan::numbers")]
    pub estimated_position_m: [f64; 3],
    #[serde(deserialize_with = "null_is_nan::numbers")]
    pub estimated_velocity_m_s: [f64; 3],
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GainsMessage {
    pub version: u64,
    #[serde(deserialize_with = "null_is_nan::numbers")]
    pub kp: [f64; 3],
    #[serde(deserialize_with = "null_is_nan::numbers")]
    pub ki: [f64; 3],
    #[serde(deserialize_with = "null_is_nan::numbers")]
    pub kd: [f64; 3],
    #[serde(deserialize_with = "null_is_nan::numbers")]
    pub ko: [f64; 3],
    #[serde(deserialize_with = "null_is_nan::numbers")]
    pub c: [f64; 3],
    #[serde(deserialize_with = "null_is_nan::numbers")]
    pub ks: [f64; 3],
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BusMessage {
    pub tick: u64,
    pub t_s: f64,
    pub exchanged: bool,
    pub returned: bool,
    pub working_counter: u64,
    pub expected_working_counter: u64,
    pub round_trip_us: Option<f64>,
    pub exchanges: u64,
    pub lost_exchanges: u64,
    pub wkc_mismatches: u64,
    pub not_op: u64,
    pub stray_replies: u64,
    pub phase: String,
    /// Per drive, in bus order.
    pub drive_states: Vec<String>,
    pub statusword: Vec<u64>,
    pub error_code: Vec<u64>,
    pub target_permille: Vec<i64>,
    pub actual_permille: Vec<i64>,
    pub position_counts: Vec<i64>,
}

impl BusMessage {
    pub fn of(b: &BusRecord) -> Self {
        let n = usize::from(b.drives).min(4);
        BusMessage {
            tick: b.tick,
            t_s: b.t_s,
            exchanged: b.exchanged,
            returned: b.returned,
            working_counter: u64::from(b.working_counter),
            expected_working_counter: u64::from(b.expected_working_counter),
            round_trip_us: b.round_trip_ns.map(|ns| ns as f64 * 1e-3),
            exchanges: b.exchanges,
            lost_exchanges: b.lost_exchanges,
            wkc_mismatches: b.wkc_mismatches,
            not_op: b.not_op,
            stray_replies: b.stray_replies,
            phase: b.phase.to_string(),
            drive_states: b.states[..n].iter().map(|s| s.to_string()).collect(),
            statusword: b.statusword[..n].iter().map(|&v| u64::from(v)).collect(),
            error_code: b.error_code[..n].iter().map(|&v| u64::from(v)).collect(),
            target_permille: b.target_permille[..n].iter().map(|&v| i64::from(v)).collect(),
            actual_permille: b.actual_permille[..n].iter().map(|&v| i64::from(v)).collect(),
            position_counts: b.position_counts[..n].to_vec(),
        }
    }
}

/// A field's JSON type, for the schemas.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Field {
    Int,
    Number,
    Bool,
    Numbers(usize),
    /// An array of integers, one per drive.
    Ints,
    Strings,
    Text,
    /// Null when there is nothing to say that tick.
    Maybe(&'static Field),
}

const NUM: Field = Field::Number;
const INT: Field = Field::Int;
const V3: Field = Field::Numbers(3);
const V4: Field = Field::Numbers(4);

/// Each channel's schema name and fields, in message order.
pub fn fields(topic: &str) -> Option<(&'static str, Vec<(&'static str, Field)>)> {
    use Field::Maybe;
    let f = match topic {
        STATE => (
            "cdpr.State",
            vec![
                ("tick", INT),
                ("t_s", NUM),
                ("position_m", V3),
                ("velocity_m_s", V3),
                ("estimated_position_m", Maybe(&V3)),
                ("estimated_velocity_m_s", Maybe(&V3)),
                ("reference_m", V3),
                ("error_m", V3),
                ("error_norm_m", NUM),
            ],
        ),
        TENSION => (
            "cdpr.Tension",
            vec![
                ("tick", INT),
                ("t_s", NUM),
                ("commanded_n", Maybe(&V4)),
                ("force_n", Maybe(&V3)),
                ("force_error_n", Maybe(&NUM)),
                ("status", Maybe(&INT)),
                ("gains_version", Maybe(&INT)),
                ("applied_n", V4),
            ],
        ),
        LATENCY => {
            let mut v = vec![("tick", INT), ("t_s", NUM)];
            v.extend(LATENCY_FIELDS.iter().map(|f| (*f, Maybe(&NUM))));
            v.extend([("deadline_miss", Field::Bool), ("deadline_misses", INT)]);
            ("cdpr.Latency", v)
        }
        SAFETY => (
            "cdpr.Safety",
            vec![
                ("tick", INT),
                ("t_s", NUM),
                ("braked", Field::Bool),
                ("fault_mask", INT),
                ("faults", Field::Strings),
            ],
        ),
        CONTROLLER_INPUT => (
            "cdpr.ControllerInput",
            vec![
                ("tick", INT),
                ("t_s", NUM),
                ("period_s", NUM),
                ("flags", INT),
                ("scheduled_ns", INT),
                ("sent_ns", INT),
                ("position_m", V3),
                ("velocity_m_s", V3),
                ("cable_lengths_m", V4),
                ("cable_rates_m_s", V4),
            ],
        ),
        LATE_TENSION => (
            "cdpr.Answer",
            vec![
                ("tick", INT),
                ("status", INT),
                ("gains_version", INT),
                ("tensions_n", V4),
                ("force_n", V3),
                ("force_error_n", NUM),
                ("estimated_position_m", V3),
                ("estimated_velocity_m_s", V3),
            ],
        ),
        GAINS => (
            "cdpr.Gains",
            vec![
                ("version", INT),
                ("kp", V3),
                ("ki", V3),
                ("kd", V3),
                ("ko", V3),
                ("c", V3),
                ("ks", V3),
            ],
        ),
        BUS => (
            "cdpr.Bus",
            vec![
                ("tick", INT),
                ("t_s", NUM),
                ("exchanged", Field::Bool),
                ("returned", Field::Bool),
                ("working_counter", INT),
                ("expected_working_counter", INT),
                ("round_trip_us", Maybe(&NUM)),
                ("exchanges", INT),
                ("lost_exchanges", INT),
                ("wkc_mismatches", INT),
                ("not_op", INT),
                ("stray_replies", INT),
                ("phase", Field::Text),
                ("drive_states", Field::Strings),
                ("statusword", Field::Ints),
                ("error_code", Field::Ints),
                ("target_permille", Field::Ints),
                ("actual_permille", Field::Ints),
                ("position_counts", Field::Ints),
            ],
        ),
        _ => return None,
    };
    Some(f)
}

/// The latency message's stage fields: each stage's name in microseconds.
pub const LATENCY_FIELDS: [&str; 7] = [
    "timer_wakeup_us",
    "plant_wakeup_us",
    "state_transport_us",
    "controller_compute_us",
    "tension_transport_us",
    "round_trip_us",
    "sensor_to_actuator_us",
];

const _: () = assert!(LATENCY_FIELDS.len() == STAGES.len());

fn field_schema(f: &Field) -> serde_json::Value {
    use serde_json::json;
    match f {
        Field::Int => json!({"type": "integer"}),
        Field::Number => json!({"type": "number"}),
        Field::Bool => json!({"type": "boolean"}),
        // A non-finite number is written as null (JSON has no NaN).
        Field::Numbers(n) => {
            json!({"type": "array", "items": {"type": ["number", "null"]}, "minItems": n, "maxItems": n})
        }
        Field::Strings => json!({"type": "array", "items": {"type": "string"}}),
        Field::Ints => json!({"type": "array", "items": {"type": "integer"}}),
        Field::Text => json!({"type": "string"}),
        Field::Maybe(inner) => {
            let mut s = field_schema(inner);
            let t = s["type"].clone();
            s["type"] = json!([t, "null"]);
            s
        }
    }
}

/// The JSON Schema of `topic`'s messages.
pub fn schema(topic: &str) -> Option<(&'static str, String)> {
    let (name, fields) = fields(topic)?;
    let properties: serde_json::Map<String, serde_json::Value> =
        fields.iter().map(|(n, f)| (n.to_string(), field_schema(f))).collect();
    let required: Vec<&str> = fields.iter().map(|(n, _)| *n).collect();
    let schema = serde_json::json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": name,
        "type": "object",
        "properties": properties,
        "required": required,
    });
    Some((name, schema.to_string()))
}

/// The per-tick messages of a record.
pub struct TickMessages {
    pub state: StateMessage,
    pub tension: TensionMessage,
    pub latency: LatencyMessage,
    pub safety: SafetyMessage,
    pub input: ControllerInputMessage,
}

impl TickMessages {
    pub fn of(r: &TickRecord) -> Self {
        let s = &r.shown;
        let (tick, t_s) = (s.tick, s.t_s);
        let error_m: [f64; 3] = std::array::from_fn(|i| r.position_m[i] - r.reference_m[i]);
        let answer = r.answer.as_ref();
        let us = |i: usize| r.latency_ns[i].map(|ns| ns as f64 * 1e-3);
        TickMessages {
            state: StateMessage {
                tick,
                t_s,
                position_m: r.position_m,
                velocity_m_s: r.velocity_m_s,
                estimated_position_m: answer.map(|a| a.estimated_position_m),
                estimated_velocity_m_s: answer.map(|a| a.estimated_velocity_m_s),
                reference_m: r.reference_m,
                error_m,
                error_norm_m: error_m.iter().map(|e| e * e).sum::<f64>().sqrt(),
            },
            tension: TensionMessage {
                tick,
                t_s,
                commanded_n: answer.map(|a| a.tensions_n),
                force_n: answer.map(|a| a.force_n),
                force_error_n: answer.map(|a| a.force_error_n),
                status: answer.map(|a| a.status),
                gains_version: answer.map(|a| a.gains_version),
                applied_n: r.applied_n,
            },
            latency: LatencyMessage {
                tick,
                t_s,
                timer_wakeup_us: us(0),
                plant_wakeup_us: us(1),
                state_transport_us: us(2),
                controller_compute_us: us(3),
                tension_transport_us: us(4),
                round_trip_us: us(5),
                sensor_to_actuator_us: us(6),
                deadline_miss: r.deadline_miss,
                deadline_misses: r.deadline_misses,
            },
            safety: SafetyMessage {
                tick,
                t_s,
                braked: r.braked,
                fault_mask: r.faults,
                faults: FAULT_KINDS
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| r.faults & (1 << i) != 0)
                    .map(|(_, k)| k.to_string())
                    .collect(),
            },
            input: ControllerInputMessage::of(s),
        }
    }
}

impl ControllerInputMessage {
    pub fn of(s: &StateSample) -> Self {
        ControllerInputMessage {
            tick: s.tick,
            t_s: s.t_s,
            period_s: s.period_s,
            flags: s.flags,
            scheduled_ns: s.scheduled_ns,
            sent_ns: s.sent_ns,
            position_m: s.position_m,
            velocity_m_s: s.velocity_m_s,
            cable_lengths_m: s.cable_lengths_m,
            cable_rates_m_s: s.cable_rates_m_s,
        }
    }

    /// The state sample it records.
    pub fn sample(&self) -> StateSample {
        StateSample {
            tick: self.tick,
            scheduled_ns: self.scheduled_ns,
            sent_ns: self.sent_ns,
            flags: self.flags,
            t_s: self.t_s,
            period_s: self.period_s,
            position_m: self.position_m,
            velocity_m_s: self.velocity_m_s,
            cable_lengths_m: self.cable_lengths_m,
            cable_rates_m_s: self.cable_rates_m_s,
        }
    }
}

impl AnswerMessage {
    pub fn of(t: &TensionSample) -> Self {
        AnswerMessage {
            tick: t.tick,
            status: t.status,
            gains_version: t.gains_version,
            tensions_n: t.tensions_n,
            force_n: t.force_n,
            force_error_n: t.force_error_n,
            estimated_position_m: t.estimated_position_m,
            estimated_velocity_m_s: t.estimated_velocity_m_s,
        }
    }
}

impl GainsMessage {
    pub fn of(g: &GainsSample) -> Self {
        GainsMessage {
            version: g.version,
            kp: g.kp,
            ki: g.ki,
            kd: g.kd,
            ko: g.ko,
            c: g.c,
            ks: g.ks,
        }
    }

    pub fn sample(&self) -> GainsSample {
        GainsSample {
            version: self.version,
            kp: self.kp,
            ki: self.ki,
            kd: self.kd,
            ko: self.ko,
            c: self.c,
            ks: self.ks,
        }
    }
}

/// JSON has no NaN: serde_json writes a non-finite number as null, and these read it back as
/// NaN, so a recorded NaN state (a `nan` fault) replays as one.
mod null_is_nan {
    use serde::{Deserialize, Deserializer};

    pub fn number<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }

    /// An array that may be null as a whole (nothing that tick); within it, null is NaN.
    pub fn maybe_numbers<'de, D: Deserializer<'de>, const N: usize>(d: D) -> Result<Option<[f64; N]>, D::Error> {
        let Some(v) = Option::<Vec<Option<f64>>>::deserialize(d)? else {
            return Ok(None);
        };
        if v.len() != N {
            return Err(serde::de::Error::invalid_length(v.len(), &"a fixed-length array"));
        }
        Ok(Some(std::array::from_fn(|i| v[i].unwrap_or(f64::NAN))))
    }

    pub fn numbers<'de, D: Deserializer<'de>, const N: usize>(d: D) -> Result<[f64; N], D::Error> {
        let v = Vec::<Option<f64>>::deserialize(d)?;
        if v.len() != N {
            return Err(serde::de::Error::invalid_length(v.len(), &"a fixed-length array"));
        }
        Ok(std::array::from_fn(|i| v[i].unwrap_or(f64::NAN)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::TickRecord;
    use cdpr_ipc::samples::{StateSample, TensionSample};

    fn record() -> TickRecord {
        let shown = StateSample {
            tick: 7,
            scheduled_ns: 1,
            sent_ns: 2,
            flags: 0,
            t_s: 0.007,
            period_s: 1e-3,
            position_m: [2.6, 2.0, 1.5],
            velocity_m_s: [0.0; 3],
            cable_lengths_m: [f64::NAN, 3.1, 3.2, 3.3],
            cable_rates_m_s: [0.0; 4],
        };
        let answer = TensionSample {
            tick: 7,
            state_sent_ns: 2,
            received_ns: 3,
            sent_ns: 4,
            gains_version: 0,
            status: 0,
            states_missed: 0,
            tensions_n: [10.0, 11.0, 12.0, 13.0],
            force_n: [0.0, 0.0, 49.05],
            force_error_n: 0.0,
            estimated_position_m: [2.6, 2.0, 1.5],
            estimated_velocity_m_s: [0.0; 3],
        };
        TickRecord {
            position_m: [2.6, 2.0, 1.5],
            velocity_m_s: [0.0; 3],
            reference_m: [2.6, 2.001, 1.5],
            shown,
            answer: Some(answer),
            applied_n: [10.0, 11.0, 12.0, 13.0],
            latency_ns: [
                Some(1000),
                None,
                Some(3000),
                Some(4000),
                Some(5000),
                Some(6000),
                Some(7000),
            ],
            deadline_miss: false,
            deadline_misses: 0,
            braked: false,
            faults: 1 << 7,
        }
    }

    fn bus() -> BusRecord {
        BusRecord {
            tick: 7,
            t_s: 0.007,
            exchanged: false,
            returned: true,
            working_counter: 9,
            expected_working_counter: 9,
            round_trip_ns: Some(80_500),
            exchanges: 60,
            lost_exchanges: 0,
            wkc_mismatches: 0,
            not_op: 0,
            stray_replies: 1,
            phase: "running the controller's tensions",
            drives: 3,
            states: ["operation enabled", "fault", "operation enabled", ""],
            statusword: [0x0237, 0x0218, 0x0237, 0],
            error_code: [0, 0x2320, 0, 0],
            target_permille: [310, 0, -305, 0],
            actual_permille: [309, 0, -305, 0],
            position_counts: [-4_000_000, 2_147_483_648, 12, 0],
        }
    }

    #[test]
    fn a_bus_message_has_one_entry_per_drive_on_the_bus() {
        let m = BusMessage::of(&bus());
        assert_eq!(m.drive_states, ["operation enabled", "fault", "operation enabled"]);
        assert_eq!(m.error_code, [0, 0x2320, 0]);
        assert_eq!(m.target_permille, [310, 0, -305]);
        assert_eq!(m.position_counts, [-4_000_000, 2_147_483_648, 12]);
        assert_eq!(m.round_trip_us, Some(80.5));
        let back: BusMessage = serde_json::from_value(serde_json::to_value(&m).expect("JSON")).expect("reads back");
        assert_eq!(back, m);
    }

    fn keys(v: &serde_json::Value) -> Vec<String> {
        let mut k: Vec<String> = v.as_object().expect("object").keys().cloned().collect();
        k.sort();
        k
    }

    #[test]
    fn every_message_has_exactly_the_fields_of_its_schema() {
        let m = TickMessages::of(&record());
        let t = record().answer.expect("answer");
        let g = GainsSample {
            version: 3,
            kp: [1.0; 3],
            ki: [1.0; 3],
            kd: [1.0; 3],
            ko: [1.0; 3],
            c: [1.0; 3],
            ks: [1.0; 3],
        };
        let messages = [
            (STATE, serde_json::to_value(&m.state)),
            (TENSION, serde_json::to_value(&m.tension)),
            (LATENCY, serde_json::to_value(&m.latency)),
            (SAFETY, serde_json::to_value(&m.safety)),
            (CONTROLLER_INPUT, serde_json::to_value(&m.input)),
            (LATE_TENSION, serde_json::to_value(AnswerMessage::of(&t))),
            (GAINS, serde_json::to_value(GainsMessage::of(&g))),
            (BUS, serde_json::to_value(BusMessage::of(&bus()))),
        ];
        assert_eq!(messages.len(), ALL.len());
        for (topic, message) in messages {
            let message = message.expect("serialises");
            let (_, schema) = schema(topic).expect("schema");
            let schema: serde_json::Value = serde_json::from_str(&schema).expect("schema is JSON");
            assert_eq!(keys(&message), keys(&schema["properties"]), "{topic}");
        }
        assert_eq!(m.safety.faults, vec!["nan".to_string()]);
        assert_eq!(m.latency.plant_wakeup_us, None);
        assert_eq!(m.latency.sensor_to_actuator_us, Some(7.0));
    }

    #[test]
    fn a_state_sample_survives_its_message_nan_included() {
        let r = record();
        let text = serde_json::to_string(&ControllerInputMessage::of(&r.shown)).expect("json");
        let back: ControllerInputMessage = serde_json::from_str(&text).expect("reads back");
        let s = back.sample();
        assert!(s.cable_lengths_m[0].is_nan());
        assert_eq!(s.cable_lengths_m[1..], r.shown.cable_lengths_m[1..]);
        assert_eq!(
            (s.tick, s.t_s, s.period_s, s.position_m),
            (7, 0.007, 1e-3, r.shown.position_m)
        );
        // A hostile push with a NaN gain, and a tick without an answer, read back too.
        let mut g = GainsMessage::of(&GainsSample {
            version: 2,
            kp: [1.0; 3],
            ki: [1.0; 3],
            kd: [1.0; 3],
            ko: [1.0; 3],
            c: [1.0; 3],
            ks: [1.0; 3],
        });
        g.kp[1] = f64::NAN;
        let back: GainsMessage = serde_json::from_str(&serde_json::to_string(&g).expect("json")).expect("reads");
        assert!(back.kp[1].is_nan() && back.kp[0] == 1.0);
        let mut none = record();
        none.answer = None;
        none.applied_n[2] = f64::INFINITY;
        let t = TickMessages::of(&none).tension;
        let back: TensionMessage = serde_json::from_str(&serde_json::to_string(&t).expect("json")).expect("reads");
        assert_eq!((back.commanded_n, back.status), (None, None));
        assert!(back.applied_n[2].is_nan());
    }

    #[test]
    fn every_path_of_the_foxglove_layout_is_a_recorded_field() {
        let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/foxglove-layout.json"))
            .expect("docs/foxglove-layout.json");
        let layout: serde_json::Value = serde_json::from_str(&text).expect("the layout is JSON");
        let mut paths = Vec::new();
        fn walk(v: &serde_json::Value, out: &mut Vec<String>) {
            match v {
                serde_json::Value::String(s) if s.starts_with('/') => out.push(s.clone()),
                serde_json::Value::Array(a) => a.iter().for_each(|x| walk(x, out)),
                serde_json::Value::Object(o) => o.values().for_each(|x| walk(x, out)),
                _ => {}
            }
        }
        walk(&layout["configById"], &mut paths);
        assert!(paths.len() > 10, "{paths:?}");
        for p in paths {
            let (topic, field) = p.split_once('.').map_or((p.as_str(), None), |(t, f)| (t, Some(f)));
            let (_, fields) = fields(topic).unwrap_or_else(|| panic!("{p}: no channel {topic}"));
            if let Some(field) = field {
                let name = field.split('[').next().expect("a name");
                assert!(
                    fields.iter().any(|(n, _)| *n == name),
                    "{p}: {topic} has no field {name}"
                );
            }
        }
    }
}
