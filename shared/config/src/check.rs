//! What was wrong with a configuration or gains file, and the checks that name the field and
//! the value.

use cdpr_model::Vec3;
use serde::Deserialize;
use std::fmt::Display;
use std::path::{Path, PathBuf};

/// What was wrong with a configuration or gains file.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read {path}: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("{field} = {value}: {problem}")]
    Invalid {
        field: String,
        value: String,
        problem: String,
    },
    #[error("cannot write the {what} as TOML: {message}")]
    Serialise { what: &'static str, message: String },
    /// The start or the path leaves the wrench-feasible workspace (`cdpr_model::workspace`).
    #[error("{0}")]
    Workspace(Box<cdpr_model::workspace::OutsideWorkspace>),
}

impl ConfigError {
    pub fn invalid(field: impl Into<String>, value: impl Display, problem: impl Into<String>) -> Self {
        ConfigError::Invalid {
            field: field.into(),
            value: value.to_string(),
            problem: problem.into(),
        }
    }
}

pub(crate) fn parse_str<T: for<'de> Deserialize<'de>>(text: &str, origin: &Path) -> Result<T, ConfigError> {
    toml::from_str(text).map_err(|e| ConfigError::Parse {
        path: origin.to_path_buf(),
        message: e.to_string().trim_end().to_string(),
    })
}

pub(crate) fn parse_file<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    parse_str(&text, path)
}

pub(crate) fn fmt3(a: &[f64; 3]) -> String {
    format!("[{}, {}, {}]", a[0], a[1], a[2])
}

pub(crate) fn finite(field: &str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(ConfigError::invalid(field, v, "must be a finite number"))
    }
}

pub(crate) fn positive(field: &str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(ConfigError::invalid(field, v, "must be positive and finite"))
    }
}

pub(crate) fn non_negative(field: &str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(ConfigError::invalid(field, v, "must be zero or positive, and finite"))
    }
}

pub(crate) fn vec3_with(
    field: &str,
    a: &[f64; 3],
    check: fn(&str, f64) -> Result<f64, ConfigError>,
) -> Result<Vec3, ConfigError> {
    for (i, &x) in a.iter().enumerate() {
        check(&format!("{field}[{i}]"), x)?;
    }
    Ok(Vec3::from(*a))
}

pub(crate) fn vec3_finite(field: &str, a: &[f64; 3]) -> Result<Vec3, ConfigError> {
    vec3_with(field, a, finite)
}

pub(crate) fn vec3_non_negative(field: &str, a: &[f64; 3]) -> Result<Vec3, ConfigError> {
    vec3_with(field, a, non_negative)
}
