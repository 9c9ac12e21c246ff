//! Configurations from Python: a file, TOML text, the defaults or the paper's setup, with keys
//! set one by one; and the error that names the bad key or value.

use cdpr_config::ConfigFile;
use cdpr_model::scenario::Scenario;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::{Path, PathBuf};

pyo3::create_exception!(
    _cdpr,
    ConfigError,
    PyValueError,
    "A configuration, gains table or argument that cannot be used; the message names the key and the value."
);

/// `e` as the Python exception (the library's message names the field and the value).
pub fn config_error(e: cdpr_config::ConfigError) -> PyErr {
    ConfigError::new_err(e.to_string())
}

/// A configuration: the sections of a `cdpr` TOML file, validated when it is made (a bad key
/// or value raises `ConfigError` then), with the scenario it validates to. Immutable:
/// `with_setting` and `with_gains` return a new one.
#[pyclass(module = "cdpr._cdpr", frozen)]
#[derive(Clone)]
pub struct Config {
    file: ConfigFile,
    scenario: Scenario,
}

#[pymethods]
impl Config {
    /// The built-in defaults: the paper's setup on the realistic plant.
    #[staticmethod]
    fn default() -> PyResult<Self> {
        Self::new(ConfigFile::default())
    }

    /// The paper's own ideal setup (`tuner-proc print-config --paper`).
    #[staticmethod]
    fn paper() -> PyResult<Self> {
        Self::new(ConfigFile::paper())
    }

    /// A configuration file.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        Self::new(ConfigFile::load(&path).map_err(config_error)?)
    }

    /// Configuration TOML text (`origin` names it in messages).
    #[staticmethod]
    #[pyo3(signature = (text, origin = "<toml>"))]
    fn from_toml(text: &str, origin: &str) -> PyResult<Self> {
        Self::new(ConfigFile::from_toml_str(text, Path::new(origin)).map_err(config_error)?)
    }

    /// Any `config` argument as a `Config`: a `Config`, a path, or TOML text (the rule every
    /// function taking a configuration follows).
    #[staticmethod]
    fn of(config: &Bound<'_, PyAny>) -> PyResult<Self> {
        config_of(config)
    }

    /// This configuration with `key` (`section.key`, as in the file) set to `value`, a TOML
    /// value's text (`"0.5"`, `"[1.0, 2.0, 3.0]"`, `"true"`, `"kalman"`).
    fn with_setting(&self, key: &str, value: &str) -> PyResult<Self> {
        Self::new(self.file.with_setting(key, value).map_err(config_error)?)
    }

    /// This configuration with the gains of a gains file (TOML, the keys of a `[gains]` table)
    /// put over its own.
    fn with_gains_file(&self, path: PathBuf) -> PyResult<Self> {
        Self::new(self.file.clone().with_gains_file(&path).map_err(config_error)?)
    }

    /// This configuration with some gain vectors replaced: `gains` maps any of "kp", "ki", "kd",
    /// "ko", "c", "ks" to three values (x, y, z); the others stay.
    fn with_gains(&self, gains: &Bound<'_, PyDict>) -> PyResult<Self> {
        let mut table = self.file.gains.clone();
        for (name, v) in gain_vectors(gains)? {
            let slot = match name.as_str() {
                "kp" => &mut table.kp,
                "ki" => &mut table.ki,
                "kd" => &mut table.kd,
                "ko" => &mut table.ko,
                "c" => &mut table.c,
                _ => &mut table.ks,
            };
            *slot = Some(v);
        }
        Self::new(ConfigFile {
            gains: table,
            ..self.file.clone()
        })
    }

    /// The configuration as TOML: every key, as `tuner-proc print-config` writes it.
    fn to_toml(&self) -> PyResult<String> {
        self.file.to_toml().map_err(config_error)
    }

    /// The control period, s.
    #[getter]
    fn dt_s(&self) -> f64 {
        self.scenario.dt_s
    }

    /// The steps of an episode.
    #[getter]
    fn steps(&self) -> u64 {
        self.scenario.steps
    }

    /// The controller's gains: `{"kp": [x, y, z], "ki": ..., "kd", "ko", "c", "ks"}` (the
    /// paper's for the PID baseline, which has no fuzzy gains).
    fn gains<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let g = self
            .scenario
            .controller
            .fuzzy_gains()
            .unwrap_or_else(cdpr_model::gains::Gains::paper);
        gains_dict(py, &g)
    }

    fn __repr__(&self) -> String {
        let s = &self.scenario;
        format!("Config({}, {} steps of {} s)", s.controller.name(), s.steps, s.dt_s)
    }
}

impl Config {
    /// `file`, validated.
    pub fn new(file: ConfigFile) -> PyResult<Self> {
        let scenario = file.validate().map_err(config_error)?;
        Ok(Self { file, scenario })
    }

    /// The scenario the configuration validated to.
    pub fn scenario(&self) -> Scenario {
        self.scenario
    }

    /// The configuration file.
    pub fn file(&self) -> &ConfigFile {
        &self.file
    }
}

/// `gains` as a dict of its six vectors, `{"kp": [x, y, z], ...}`.
pub fn gains_dict<'py>(py: Python<'py>, gains: &cdpr_model::gains::Gains) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    for (name, v) in gains.named() {
        out.set_item(name, [v.x, v.y, v.z])?;
    }
    Ok(out)
}

/// The gain vectors of a dict (`{"kp": [x, y, z], ...}`), each name one of the six, each value
/// three numbers; a `ConfigError` names the first that is not.
fn gain_vectors(gains: &Bound<'_, PyDict>) -> PyResult<Vec<(String, [f64; 3])>> {
    let mut out = Vec::new();
    for (key, value) in gains.iter() {
        let name: String = key
            .extract()
            .map_err(|_| ConfigError::new_err(format!("gains key {key}: must be a name (kp, ki, kd, ko, c or ks)")))?;
        if !cdpr_model::gains::Gains::NAMES.contains(&name.as_str()) {
            return Err(ConfigError::new_err(format!(
                "gains.{name}: unknown gain (kp, ki, kd, ko, c or ks)"
            )));
        }
        let v: [f64; 3] = value
            .extract()
            .map_err(|_| ConfigError::new_err(format!("gains.{name} = {value}: must be three numbers (x, y, z)")))?;
        out.push((name, v));
    }
    Ok(out)
}

/// `base` with the gain vectors of `gains` put over it, checked as a file's gains are.
pub fn gains_over(base: cdpr_model::gains::Gains, gains: &Bound<'_, PyDict>) -> PyResult<cdpr_model::gains::Gains> {
    let mut g = base;
    for (name, v) in gain_vectors(gains)? {
        let v = cdpr_model::Vec3::from(v);
        match name.as_str() {
            "kp" => g.kp = v,
            "ki" => g.ki = v,
            "kd" => g.kd = v,
            "ko" => g.ko = v,
            "c" => g.c = v,
            _ => g.ks = v,
        }
    }
    g.check()
        .map_err(|e| ConfigError::new_err(format!("fixed gains: {e}")))?;
    Ok(g)
}

/// What a `config` argument may be: a `Config`, a path (`os.PathLike`, or a `str` without a
/// newline or `=`), or TOML text (a `str` with either; `""` is the defaults).
pub fn config_of(config: &Bound<'_, PyAny>) -> PyResult<Config> {
    if let Ok(c) = config.cast::<Config>() {
        return Ok(c.get().clone());
    }
    if let Ok(text) = config.extract::<String>() {
        return if text.trim().is_empty() || text.contains('\n') || text.contains('=') {
            Config::from_toml(&text, "<toml>")
        } else {
            Config::load(PathBuf::from(text))
        };
    }
    match config.extract::<PathBuf>() {
        Ok(path) => Config::load(path),
        Err(_) => Err(ConfigError::new_err(format!(
            "config = {}: must be a cdpr.Config, a path or TOML text",
            config.repr().map_or_else(|_| "?".to_string(), |r| r.to_string())
        ))),
    }
}
