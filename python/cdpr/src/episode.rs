//! One episode from Python: `evaluate` (what `tuner-proc evaluate --json` prints, from the same
//! struct) and `Episode`, stepped from Python with its time series as NumPy arrays.

use crate::config::{Config, config_of};
use cdpr_model::episode::{self, StepRecord};
use cdpr_model::episode_json::EpisodeJson;
use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The outcome's JSON (`cdpr.evaluate` parses it): the bytes `tuner-proc evaluate --json`
/// prints, without the indentation.
pub fn outcome_json(outcome: &episode::Outcome) -> PyResult<String> {
    serde_json::to_string(&EpisodeJson::from(outcome))
        .map_err(|e| PyRuntimeError::new_err(format!("cannot write the outcome as JSON: {e}")))
}

/// `config` (a `Config`, a path or TOML text), with a gains file over it if one is given.
fn configured(config: &Bound<'_, PyAny>, gains: Option<std::path::PathBuf>) -> PyResult<Config> {
    let c = config_of(config)?;
    match gains {
        Some(path) => Ok(Config {
            file: c.file.with_gains_file(&path).map_err(crate::config::config_error)?,
        }),
        None => Ok(c),
    }
}

/// One episode of `config` to its end, the GIL released while it runs: the outcome as JSON
/// text (`cdpr.evaluate` returns it parsed).
#[pyfunction]
#[pyo3(signature = (config, gains = None))]
pub fn evaluate_json(py: Python<'_>, config: &Bound<'_, PyAny>, gains: Option<std::path::PathBuf>) -> PyResult<String> {
    let scenario = configured(config, gains)?.scenario()?;
    let outcome = py.detach(|| episode::run(&scenario, &mut ()));
    outcome_json(&outcome)
}

/// An episode stepped from Python: `step(n)` runs up to n steps (the GIL released), `outcome()`
/// gives the books so far, `traces()` the time series of the steps run (with `record=True`).
/// Run to its end it equals `evaluate` of the same configuration.
#[pyclass(module = "cdpr._cdpr")]
pub struct Episode {
    episode: episode::Episode,
    steps: u64,
    dt_s: f64,
    records: Option<Vec<StepRecord>>,
}

#[pymethods]
impl Episode {
    #[new]
    #[pyo3(signature = (config, gains = None, record = true))]
    fn new(config: &Bound<'_, PyAny>, gains: Option<std::path::PathBuf>, record: bool) -> PyResult<Self> {
        let scenario = configured(config, gains)?.scenario()?;
        Ok(Self {
            episode: episode::Episode::new(&scenario),
            steps: scenario.steps,
            dt_s: scenario.dt_s,
            records: record.then(|| Vec::with_capacity(scenario.steps as usize)),
        })
    }

    /// Runs up to `n` more steps; returns how many ran (fewer once the run is over).
    #[pyo3(signature = (n = 1))]
    fn step(&mut self, py: Python<'_>, n: u64) -> u64 {
        let (episode, records) = (&mut self.episode, &mut self.records);
        py.detach(|| match records {
            Some(r) => episode.advance(n, r),
            None => episode.advance(n, &mut ()),
        })
    }

    /// Runs the remaining steps; returns the outcome as JSON text (`cdpr.Episode.run` parses it).
    fn run_json(&mut self, py: Python<'_>) -> PyResult<String> {
        self.step(py, u64::MAX);
        self.outcome_json()
    }

    /// The books of the steps run so far, as JSON text.
    fn outcome_json(&self) -> PyResult<String> {
        outcome_json(&self.episode.outcome())
    }

    /// The steps run so far.
    #[getter]
    fn steps_run(&self) -> u64 {
        self.episode.steps_run()
    }

    /// The episode's length in steps.
    #[getter]
    fn steps(&self) -> u64 {
        self.steps
    }

    /// The control period, s.
    #[getter]
    fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// Whether the run is over (every step run, or diverged).
    #[getter]
    fn done(&self) -> bool {
        self.episode.is_over()
    }

    /// The time series of the steps run: `t_s` (n,), `desired_m`, `position_m`, `error_m`,
    /// `force_n` (n, 3) and `tensions_n` (n, 4, the tensions applied), as NumPy arrays.
    fn traces<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let Some(records) = &self.records else {
            return Err(PyRuntimeError::new_err(
                "this episode keeps no traces: make it with record=True",
            ));
        };
        let out = PyDict::new(py);
        out.set_item("t_s", PyArray1::from_vec(py, records.iter().map(|r| r.t_s).collect()))?;
        let rows3 = |f: fn(&StepRecord) -> cdpr_model::Vec3| -> Vec<Vec<f64>> {
            records.iter().map(|r| f(r).as_slice().to_vec()).collect()
        };
        for (name, rows) in [
            ("desired_m", rows3(|r| r.desired_m)),
            ("position_m", rows3(|r| r.position_m)),
            ("error_m", rows3(|r| r.error_m)),
            ("force_n", rows3(|r| r.force_n)),
        ] {
            out.set_item(name, array2(py, &rows, 3)?)?;
        }
        let tensions: Vec<Vec<f64>> = records.iter().map(|r| r.tensions_n.as_slice().to_vec()).collect();
        out.set_item("tensions_n", array2(py, &tensions, 4)?)?;
        Ok(out)
    }
}

/// Rows of `width` values as an (n, width) array (an empty run gives (0, width)).
fn array2<'py>(py: Python<'py>, rows: &[Vec<f64>], width: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
    if rows.is_empty() {
        return Ok(PyArray2::zeros(py, [0, width], false));
    }
    PyArray2::from_vec2(py, rows).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}
