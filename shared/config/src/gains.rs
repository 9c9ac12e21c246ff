//! Gains as a file holds them: the `[gains]` table of a configuration, or a gains file with the
//! same keys (at its top level or under a `[gains]` header: either reads). Any of the six
//! vectors may be left out; the rest come from what they are put over. The one check of the
//! values is the model's [`Gains::check`].

use crate::check::{ConfigError, parse_str};
use cdpr_model::Vec3;
use cdpr_model::gains::{Envelope, Gains};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Any of the six gain vectors, per axis x, y, z.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct GainsTable {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kp: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ki: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kd: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ko: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub c: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ks: Option<[f64; 3]>,
}

/// The `[gains-envelope]` section: the range `[min, max]` of each gain vector's values that a
/// running controller accepts from a push (`cdpr_model::gains::Envelope`; by default the
/// tuner's bounds).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct EnvelopeSection {
    pub kp: [f64; 2],
    pub ki: [f64; 2],
    pub kd: [f64; 2],
    pub ko: [f64; 2],
    pub c: [f64; 2],
    pub ks: [f64; 2],
}

impl Default for EnvelopeSection {
    fn default() -> Self {
        let r = Envelope::tuner().ranges.map(|(min, max)| [min, max]);
        Self {
            kp: r[0],
            ki: r[1],
            kd: r[2],
            ko: r[3],
            c: r[4],
            ks: r[5],
        }
    }
}

impl EnvelopeSection {
    pub(crate) fn validate(&self) -> Result<Envelope, ConfigError> {
        let given = [self.kp, self.ki, self.kd, self.ko, self.c, self.ks];
        let named = Gains::NAMES.into_iter().zip(given);
        let mut ranges = [(0.0, 0.0); 6];
        for (range, (name, [min, max])) in ranges.iter_mut().zip(named) {
            let key = format!("gains-envelope.{name}");
            if !(min.is_finite() && max.is_finite() && min >= 0.0 && min <= max) {
                return Err(ConfigError::invalid(
                    key,
                    format!("[{min}, {max}]"),
                    "must be [min, max] with 0 <= min <= max, both finite",
                ));
            }
            *range = (min, max);
        }
        Ok(Envelope { ranges })
    }
}

/// A gains file with its vectors under a `[gains]` header, as in a configuration.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct UnderHeader {
    gains: GainsTable,
}

impl From<&Gains> for GainsTable {
    fn from(g: &Gains) -> Self {
        Self {
            kp: Some(g.kp.into()),
            ki: Some(g.ki.into()),
            kd: Some(g.kd.into()),
            ko: Some(g.ko.into()),
            c: Some(g.c.into()),
            ks: Some(g.ks.into()),
        }
    }
}

impl GainsTable {
    /// Reads a gains file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text, path)
    }

    /// Parses a gains file's text (top-level keys, or a `[gains]` table); `origin` names it in
    /// messages.
    pub fn from_toml_str(text: &str, origin: &Path) -> Result<Self, ConfigError> {
        // Under a header when the file's one table is `[gains]`: then its own keys are checked,
        // and a typo among them is named as such.
        let under_header = toml::from_str::<toml::Table>(text)
            .is_ok_and(|t| t.len() == 1 && t.get("gains").is_some_and(toml::Value::is_table));
        if under_header {
            return Ok(parse_str::<UnderHeader>(text, origin)?.gains);
        }
        parse_str(text, origin)
    }

    /// The table as TOML, one line per vector (`kp = [2.3813, 0.8393, 3.5]`).
    pub fn to_toml(&self) -> Result<String, ConfigError> {
        toml::to_string(self).map_err(|e| ConfigError::Serialise {
            what: "gains",
            message: e.to_string(),
        })
    }

    /// `self` with the vectors `over` names put over it.
    pub fn overlaid(&self, over: &GainsTable) -> GainsTable {
        GainsTable {
            kp: over.kp.or(self.kp),
            ki: over.ki.or(self.ki),
            kd: over.kd.or(self.kd),
            ko: over.ko.or(self.ko),
            c: over.c.or(self.c),
            ks: over.ks.or(self.ks),
        }
    }

    /// The gains, the vectors left out taken from `base`, checked by [`Gains::check`]; a bad
    /// value is named as `<prefix><vector>[<axis>]`.
    pub fn resolve(&self, base: &Gains, prefix: &str) -> Result<Gains, ConfigError> {
        let v = |a: Option<[f64; 3]>, b: Vec3| a.map_or(b, Vec3::from);
        let g = Gains {
            kp: v(self.kp, base.kp),
            ki: v(self.ki, base.ki),
            kd: v(self.kd, base.kd),
            ko: v(self.ko, base.ko),
            c: v(self.c, base.c),
            ks: v(self.ks, base.ks),
        };
        // `check` refuses only invalid values (the envelope is for pushes).
        g.check().map_err(|e| {
            let (name, axis) = e.at();
            ConfigError::invalid(
                format!("{prefix}{name}[{axis}]"),
                e.value(),
                "must be zero or positive, and finite",
            )
        })?;
        Ok(g)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_gains_file_overrides_only_what_it_names() {
        let g = GainsTable::from_toml_str("ks = [5.0, 5.0, 5.0]\n", Path::new("g.toml")).expect("parses");
        let resolved = g.resolve(&Gains::paper(), "").expect("valid");
        assert_eq!(resolved.ks, Vec3::repeat(5.0));
        assert_eq!(resolved.kp, Gains::paper().kp);
    }

    #[test]
    fn a_gains_file_reads_with_or_without_the_gains_header() {
        let plain = GainsTable::from_toml_str("kd = [1.0, 2.0, 3.0]\n", Path::new("g.toml")).expect("plain");
        let headed = GainsTable::from_toml_str("[gains]\nkd = [1.0, 2.0, 3.0]\n", Path::new("g.toml")).expect("headed");
        assert_eq!(plain, headed);
        assert_eq!(plain.kd, Some([1.0, 2.0, 3.0]));
        let e = GainsTable::from_toml_str("[gains]\nkq = [1.0, 2.0, 3.0]\n", Path::new("g.toml")).expect_err("typo");
        assert!(e.to_string().contains("g.toml") && e.to_string().contains("kq"), "{e}");
        let e = GainsTable::from_toml_str("kq = [1.0, 2.0, 3.0]\n", Path::new("g.toml")).expect_err("typo");
        assert!(e.to_string().contains("kq"), "{e}");
    }

    #[test]
    fn a_gains_file_round_trips_one_line_per_vector() {
        let text = GainsTable::from(&Gains::paper()).to_toml().expect("toml");
        assert!(text.contains("kp = [2.3813, 0.8393, 3.5]\n"), "{text}");
        assert_eq!(text.lines().count(), 6, "{text}");
        let back = GainsTable::from_toml_str(&text, Path::new("g.toml")).expect("parses");
        assert_eq!(back.resolve(&Gains::default(), "").expect("valid"), Gains::paper());
    }

    #[test]
    fn a_bad_gain_is_named_by_vector_and_axis() {
        let g = GainsTable::from_toml_str("ko = [80.0, -1.0, 79.0]\n", Path::new("g.toml")).expect("parses");
        let e = g.resolve(&Gains::paper(), "gains.").expect_err("negative");
        assert!(e.to_string().contains("gains.ko[1] = -1"), "{e}");
    }
}
