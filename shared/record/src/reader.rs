//! Reading a recording back: the run's description, what the controller was shown every
//! tick, what it answered (on time or late), and the gains pushes.

use crate::RecordError;
use crate::channels::{self, AnswerMessage, BusMessage, ControllerInputMessage, GainsMessage, TensionMessage};
use serde::de::DeserializeOwned;
use std::collections::BTreeMap;
use std::path::Path;

/// The controller's recorded answer to one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Answer {
    pub status: u64,
    pub gains_version: u64,
    pub tensions_n: [f64; 4],
    pub force_n: [f64; 3],
    /// It came after the tick's budget (recorded on [`channels::LATE_TENSION`]).
    pub late: bool,
}

/// A recording, read.
#[derive(Debug, Clone, Default)]
pub struct Reading {
    /// The metadata record [`channels::RUN_METADATA`] (`config`, `rig`, `mode`, ...).
    pub run: BTreeMap<String, String>,
    /// The closing metadata record ([`channels::END_METADATA`]); None: the recording was cut.
    pub end: Option<BTreeMap<String, String>>,
    /// Entries the recorder's queue had no room for, from the closing record (0 when the
    /// recording was cut short before it).
    pub dropped: u64,
    /// What the controller was shown, in tick order.
    pub inputs: Vec<ControllerInputMessage>,
    /// Its answers by tick.
    pub answers: BTreeMap<u64, Answer>,
    pub gains: Vec<GainsMessage>,
    /// The true error's norm at each recorded tick: `(t_s, metres)`, in tick order.
    pub errors: Vec<(f64, f64)>,
    /// A bridge's bus at each recorded tick, in tick order (none for a simulation).
    pub bus: Vec<BusMessage>,
    /// Messages per channel.
    pub counts: BTreeMap<String, u64>,
}

/// Reads the recording at `path`.
pub fn read(path: &Path) -> Result<Reading, RecordError> {
    let fail = |what: String| RecordError::Content {
        path: path.to_path_buf(),
        what,
    };
    let bytes = crate::read_file(path)?;
    let mcap = |source| RecordError::Mcap {
        path: path.to_path_buf(),
        source,
    };
    let mut reading = Reading::default();
    for record in mcap::read::LinearReader::new(&bytes).map_err(mcap)? {
        if let mcap::records::Record::Metadata(m) = record.map_err(mcap)? {
            match m.name.as_str() {
                channels::RUN_METADATA => reading.run = m.metadata,
                channels::END_METADATA => {
                    reading.dropped = match m.metadata.get("dropped") {
                        Some(d) => d
                            .parse()
                            .map_err(|_| fail(format!("the closing record's dropped = {d:?} is not a count")))?,
                        None => return Err(fail("the closing record has no dropped count".into())),
                    };
                    reading.end = Some(m.metadata);
                }
                _ => {}
            }
        }
    }
    for message in mcap::MessageStream::new(&bytes).map_err(mcap)? {
        let message = message.map_err(mcap)?;
        let topic = message.channel.topic.as_str();
        *reading.counts.entry(topic.to_string()).or_default() += 1;
        fn parse<T: DeserializeOwned>(topic: &str, data: &[u8]) -> Result<T, String> {
            serde_json::from_slice(data).map_err(|e| format!("a {topic} message: {e}"))
        }
        match topic {
            channels::CONTROLLER_INPUT => reading.inputs.push(parse(topic, &message.data).map_err(fail)?),
            channels::TENSION => {
                let t: TensionMessage = parse(topic, &message.data).map_err(fail)?;
                if let (Some(tensions_n), Some(force_n), Some(status), Some(gains_version)) =
                    (t.commanded_n, t.force_n, t.status, t.gains_version)
                {
                    reading.answers.insert(
                        t.tick,
                        Answer {
                            status,
                            gains_version,
                            tensions_n,
                            force_n,
                            late: false,
                        },
                    );
                }
            }
            channels::LATE_TENSION => {
                let a: AnswerMessage = parse(topic, &message.data).map_err(fail)?;
                reading.answers.entry(a.tick).or_insert(Answer {
                    status: a.status,
                    gains_version: a.gains_version,
                    tensions_n: a.tensions_n,
                    force_n: a.force_n,
                    late: true,
                });
            }
            channels::GAINS => reading.gains.push(parse(topic, &message.data).map_err(fail)?),
            channels::BUS => reading.bus.push(parse(topic, &message.data).map_err(fail)?),
            channels::STATE => {
                let st: crate::channels::StateMessage = parse(topic, &message.data).map_err(fail)?;
                reading.errors.push((st.t_s, st.error_norm_m));
            }
            _ => {}
        }
    }
    reading.inputs.sort_by_key(|i| i.tick);
    reading.bus.sort_by_key(|b| b.tick);
    reading.errors.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(reading)
}
