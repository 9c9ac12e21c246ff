//! Configuration: TOML read into serde structs whose defaults are the paper's setup on the
//! realistic plant (pull-only cables, encoders, winch dynamics, the loop delay, feasible
//! tensions, a bumpless start; [`ConfigFile::paper`] is the paper's own), then a validation
//! step into a checked [`Scenario`].
//!
//! Every key is kebab-case and optional (a partial file works; unknown keys are refused so a
//! typo does not pass silently). Validation names the offending field and value:
//! `plant.mass-kg = -5: must be positive`. A gains file holds the keys of a `[gains]` table
//! ([`GainsTable`]) and overrides the configuration's.
//!
//! One module per concern: `check` (the error and the field checks), `sections` (the model's
//! sections), `gains`, `realism`, `rig`, `file` (the whole file and its validation into a
//! scenario), `faults` (fault scenario files).

mod check;
pub mod faults;
mod file;
mod gains;
mod realism;
mod rig;
mod sections;

pub use check::ConfigError;
pub use file::ConfigFile;
pub use gains::GainsTable;
pub use realism::{RealismSection, RealismSetting, SensingName};
pub use rig::{LatePlant, NegativeTensions, RigSection, Wait};
pub use sections::*;

use cdpr_model::scenario::Scenario;
use std::path::Path;

/// The scenario of a configuration file (the defaults without one) with a gains file
/// (if any) put over its `[gains]`: what every process loads from `--config` and `--gains`.
pub fn load_scenario(config: Option<&Path>, gains: Option<&Path>) -> Result<Scenario, ConfigError> {
    Ok(load(config, gains)?.0)
}

/// [`load_scenario`] and the validated `[rig]` section of the same file.
pub fn load(config: Option<&Path>, gains: Option<&Path>) -> Result<(Scenario, RigSection), ConfigError> {
    let file = load_file(config, gains)?;
    Ok((file.validate()?, file.rig))
}

/// The configuration file with the gains file put over it (the defaults without a file), its
/// gains checked; [`ConfigFile::validate`] checks the rest.
pub fn load_file(config: Option<&Path>, gains: Option<&Path>) -> Result<ConfigFile, ConfigError> {
    let file = match config {
        Some(path) => ConfigFile::load(path)?,
        None => ConfigFile::default(),
    };
    match gains {
        Some(path) => file.with_gains_file(path),
        None => Ok(file),
    }
}

impl ConfigFile {
    /// This configuration with the gains file at `path` put over its gains, checked (the
    /// file named in the message when its values are the bad ones).
    pub fn with_gains_file(mut self, path: &Path) -> Result<ConfigFile, ConfigError> {
        let over = GainsTable::load(path)?;
        self.gains = self.gains.overlaid(&over);
        let prefix = format!("{} (gains.", path.display());
        self.gains
            .resolve(&cdpr_model::gains::Gains::paper(), &prefix)
            .map_err(|e| match e {
                ConfigError::Invalid { field, value, problem } => ConfigError::Invalid {
                    field: field + ")",
                    value,
                    problem,
                },
                other => other,
            })?;
        Ok(self)
    }
}
