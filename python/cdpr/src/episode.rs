//! One episode from Python: `evaluate` (what `tuner-proc evaluate --json` prints, from the same
//! struct) and `Episode`, stepped from Python with its time series as NumPy arrays.

use crate::config::{Config, config_of};
use cdpr_model::episode::{self, StepRecord};
use cdpr_model::episode_json::EpisodeJson;
use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The outcome as a dict: `tuner-proc evaluate --json`'s JSON (the one struct, `EpisodeJson`)
/// built as Python objects, the floats the same doubles.
pub fn outcome_dict<'py>(py: Python<'py>, outcome: &episode::Outcome) -> PyResult<Bound<'py, PyAny>> {
    let value = serde_json::to_value(EpisodeJson::from(outcome))
        .map_err(|e| PyRuntimeError::new_err(format!("cannot convert the outcome: {e}")))?;
    to_py(py, &value)
}

/// A JSON value as the Python object `json.loads` makes of its text.
fn to_py<'py>(py: Python<'py>, value: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use serde_json::Value;
    Ok(match value {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any(),
        Value::Number(n) => match (n.as_u64(), n.as_i64(), n.as_f64()) {
            (Some(u), _, _) => u.into_pyobject(py)?.into_any(),
            (None, Some(i), _) => i.into_pyobject(py)?.into_any(),
            (None, None, Some(f)) => f.into_pyobject(py)?.into_any(),
            (None, None, None) => py.None().into_bound(py),
        },
        Value::String(s) => s.into_pyobject(py)?.into_any(),
        Value::Array(items) => {
            let list = pyo3::types::PyList::empty(py);
            for item in items {
                list.append(to_py(py, item)?)?;
            }
            list.into_any()
        }
        Value::Object(fields) => {
            let dict = PyDict::new(py);
            for (k, v) in fields {
                dict.set_item(k, to_py(py, v)?)?;
            }
            dict.into_any()
        }
    })
}

/// `config` (a `Config`, a path or TOML text), with a gains file over it if one is given.
fn configured(config: &Bound<'_, PyAny>, gains: Option<std::path::PathBuf>) -> PyResult<Config> {
    let c = config_of(config)?;
    match gains {
        Some(path) => Config::new(
            c.file()
                .clone()
                .with_gains_file(&path)
                .map_err(crate::config::config_error)?,
        ),
        None => Ok(c),
    }
}

/// One episode of `config` to its end, the GIL released while it runs: the outcome, the dict
/// of `tuner-proc evaluate --json`.
#[pyfunction]
#[pyo3(signature = (config, gains = None))]
pub fn evaluate<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    gains: Option<std::path::PathBuf>,
) -> PyResult<Bound<'py, PyAny>> {
    let scenario = configured(config, gains)?.scenario();
    let outcome = py.detach(|| episode::run(&scenario, &mut ()));
    outcome_dict(py, &outcome)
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
        let scenario = configured(config, gains)?.scenario();
        Ok(Self {
            episode: episode::Episode::new(&scenario),
            steps: scenario.steps,
            dt_s: scenario.dt_s,
            // Room for a 20 s episode at 1 kHz; a longer one grows as it runs.
            records: record.then(|| Vec::with_capacity(scenario.steps.min(1 << 15) as usize)),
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

    /// Runs the remaining steps; returns the outcome (`evaluate`'s dict).
    fn run<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.step(py, u64::MAX);
        self.outcome(py)
    }

    /// The books of the steps run so far (`evaluate`'s dict).
    fn outcome<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        outcome_dict(py, &self.episode.outcome())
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

/// For the benchmark (python/cdpr/benchmarks/module.py): the seconds each of `repeats` episodes of
/// `config` takes in Rust alone (`episode::run`, no conversion, no JSON): what `evaluate`'s
/// cost is compared with.
#[pyfunction]
pub fn bench_episode_s(py: Python<'_>, config: &Bound<'_, PyAny>, repeats: usize) -> PyResult<Vec<f64>> {
    let scenario = config_of(config)?.scenario();
    Ok(py.detach(|| {
        (0..repeats)
            .map(|_| {
                let start = std::time::Instant::now();
                std::hint::black_box(episode::run(std::hint::black_box(&scenario), &mut ()));
                start.elapsed().as_secs_f64()
            })
            .collect()
    }))
}
