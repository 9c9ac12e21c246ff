//! The tuner's objectives from Python: the bounds, a candidate's score on the scalar path, a
//! batch of candidates (a NumPy array, or any buffer of doubles) scored in the SIMD lanes with
//! the GIL released, and the project's optimisers (Dragonfly, particle swarm, differential
//! evolution) on them.

use crate::config::{Config, ConfigError, config_of};
use cdpr_model::gains::Gains;
use cdpr_tuner::lane_order::LaneOrder;
use cdpr_tuner::optimiser::{
    self, DaSchedule, DaSettings, DaVariant, DeSettings, Need, Progress, PsoSettings, RunResult,
};
use cdpr_tuner::tuning::{self, Metric, ObjectiveSettings, Phase};
use numpy::PyArray1;
use pyo3::buffer::PyBuffer;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::atomic::{AtomicBool, Ordering};

/// What a tuning minimises: one of the paper's two phases on a configuration, scored as
/// `tuner-proc tune` scores it (the same settings, the same bits).
#[pyclass(module = "cdpr._cdpr", frozen)]
pub struct Objective {
    objective: tuning::Objective,
    config: Config,
    pool: rayon::ThreadPool,
    threads: usize,
}

#[pymethods]
impl Objective {
    /// `phase` 1 tunes the twelve fuzzy PID gains (kp, ki, kd, ko, each x, y, z) on the fuzzy
    /// PID, 2 the sliding slope c (x, y, z) of the robust fuzzy PID with the configuration's
    /// other gains fixed. `threads`: the workers a batch is spread over (default: one per core).
    #[new]
    #[pyo3(signature = (config, phase = None, *, disturbed = false, metric = "itae", realisations = None,
        negative_tension_penalty = 0.0, saturation_penalty = 0.0, activity_penalty = 0.0, threads = None, fixed = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        config: &Bound<'_, PyAny>,
        phase: Option<&Bound<'_, PyAny>>,
        disturbed: bool,
        metric: &str,
        realisations: Option<&Bound<'_, PyAny>>,
        negative_tension_penalty: f64,
        saturation_penalty: f64,
        activity_penalty: f64,
        threads: Option<&Bound<'_, PyAny>>,
        fixed: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let config = config_of(config)?;
        let base = config.scenario();
        let phase = match phase.map(|p| p.extract::<i64>()) {
            None | Some(Ok(1)) => Phase::FuzzyGains,
            Some(Ok(2)) => Phase::SlidingSlope,
            _ => {
                let shown = phase.map_or_else(
                    || "?".to_string(),
                    |p| p.repr().map_or_else(|_| "?".to_string(), |r| r.to_string()),
                );
                return Err(ConfigError::new_err(format!("phase = {shown}: must be 1 or 2")));
            }
        };
        let realisations = realisations
            .map(|r| whole::<u32>("realisations", r))
            .transpose()?
            .unwrap_or(0);
        let threads = threads.map(|t| whole::<usize>("threads", t)).transpose()?;
        let metric = match metric {
            "itae" => Metric::Itae,
            "rmse" => Metric::Rmse,
            "mae" => Metric::Mae,
            other => {
                return Err(ConfigError::new_err(format!(
                    "metric = {other:?}: must be \"itae\", \"rmse\" or \"mae\""
                )));
            }
        };
        for (name, v) in [
            ("negative_tension_penalty", negative_tension_penalty),
            ("saturation_penalty", saturation_penalty),
            ("activity_penalty", activity_penalty),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ConfigError::new_err(format!("{name} = {v}: must be zero or positive")));
            }
        }
        if threads == Some(0) {
            return Err(ConfigError::new_err("threads = 0: must be at least 1"));
        }
        let settings = ObjectiveSettings {
            metric,
            disturbed,
            negative_tension_penalty,
            saturation_penalty,
            activity_penalty,
            realisations,
        };
        // As `tuner-proc tune`: the PID baseline has no fuzzy gains, tuning then starts from
        // the paper's; `fixed` puts gain vectors over them (a later phase's: the earlier's).
        let mut gains = base.controller.fuzzy_gains().unwrap_or_else(Gains::paper);
        if let Some(fixed) = fixed {
            gains = crate::config::gains_over(gains, fixed)?;
        }
        let fixed = gains;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads.unwrap_or(0))
            .build()
            .map_err(|e| PyRuntimeError::new_err(format!("cannot start worker threads: {e}")))?;
        Ok(Self {
            threads: pool.current_num_threads(),
            objective: tuning::Objective::new(phase, &base, fixed, settings),
            config,
            pool,
        })
    }

    /// The number of values in a candidate (12 or 3).
    #[getter]
    fn dim(&self) -> usize {
        self.objective.phase.dim()
    }

    /// The phase (1 or 2).
    #[getter]
    fn phase(&self) -> u8 {
        match self.objective.phase {
            Phase::FuzzyGains => 1,
            Phase::SlidingSlope => 2,
        }
    }

    /// The worker threads a batch is spread over.
    #[getter]
    fn threads(&self) -> usize {
        self.threads
    }

    /// The episodes a candidate's score takes (its realisations, at least 1).
    #[getter]
    fn episodes_per_candidate(&self) -> usize {
        (self.objective.settings.realisations as usize).max(1)
    }

    /// The candidate values' names in order: `kp_x .. ko_z`, or `c_x, c_y, c_z`.
    #[getter]
    fn names(&self) -> Vec<String> {
        let gains: &[&str] = match self.objective.phase {
            Phase::FuzzyGains => &["kp", "ki", "kd", "ko"],
            Phase::SlidingSlope => &["c"],
        };
        gains
            .iter()
            .flat_map(|g| ["x", "y", "z"].map(|a| format!("{g}_{a}")))
            .collect()
    }

    /// The paper's search box's lower ends (NumPy, `dim` values).
    #[getter]
    fn lower<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.objective.phase.paper_bounds().lower)
    }

    /// The search box's upper ends.
    #[getter]
    fn upper<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.objective.phase.paper_bounds().upper)
    }

    /// Candidate `x`'s vector as the box holds it (this phase's vector of the configuration's
    /// gains: where a tuning starts from).
    fn start<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.objective.phase.vector(&self.objective.fixed))
    }

    /// The score of candidate `x` (lower is better) on the scalar path, one episode after the
    /// other: the reference that `score_batch` equals.
    fn score(&self, py: Python<'_>, x: &Bound<'_, PyAny>) -> PyResult<f64> {
        let x = self.candidate(x)?;
        Ok(py.detach(|| self.objective.score(&x)))
    }

    /// The scores of the rows of `xs` (an (n, dim) array of doubles, or any buffer of them),
    /// exactly `score` of each, their episodes in SIMD lanes over the worker threads, the GIL
    /// released: a NumPy array of n scores.
    fn score_batch<'py>(&self, py: Python<'py>, xs: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let xs = self.candidates(py, xs)?;
        let mut out = vec![0.0; xs.len()];
        py.detach(|| self.pool.install(|| self.objective.score_all(&xs, &mut out)));
        Ok(PyArray1::from_vec(py, out))
    }

    /// For the benchmark (python/cdpr/benchmarks/module.py): the seconds the tuner's own call
    /// (`Objective::score_all`, in Rust, on this objective's threads) takes for the rows of
    /// `xs`, the candidates already converted: what `score_batch`'s rate is compared with.
    fn bench_score_all_s(&self, py: Python<'_>, xs: &Bound<'_, PyAny>) -> PyResult<f64> {
        let xs = self.candidates(py, xs)?;
        let mut out = vec![0.0; xs.len()];
        Ok(py.detach(|| {
            let start = std::time::Instant::now();
            self.pool.install(|| self.objective.score_all(&xs, &mut out));
            start.elapsed().as_secs_f64()
        }))
    }

    /// The gains candidate `x` stands for (the others fixed): `{"kp": [x, y, z], ...}`.
    fn gains<'py>(&self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
        let g = self.objective.phase.gains(&self.objective.fixed, &self.candidate(x)?);
        crate::config::gains_dict(py, &g)
    }

    /// The configuration with candidate `x`'s gains put in (to run, or to save with
    /// `to_toml`). The case (disturbance on or off) is the configuration's, not the phase's.
    fn config_for(&self, x: &Bound<'_, PyAny>) -> PyResult<Config> {
        let g = self.objective.phase.gains(&self.objective.fixed, &self.candidate(x)?);
        let mut file = self.config.file().clone();
        file.gains = cdpr_config::GainsTable::from(&g);
        Config::new(file)
    }
}

impl Objective {
    /// A candidate from any sequence or buffer of `dim` numbers.
    fn candidate(&self, x: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
        let v: Vec<f64> = match PyBuffer::<f64>::get(x) {
            Ok(buffer) => buffer.to_vec(x.py())?,
            Err(_) => x.extract()?,
        };
        if v.len() != self.dim() {
            return Err(PyValueError::new_err(format!(
                "a candidate of phase {} has {} values ({}), not {}",
                self.phase(),
                self.dim(),
                self.names().join(", "),
                v.len()
            )));
        }
        Ok(v)
    }

    /// Candidates from an (n, dim) buffer of doubles (a NumPy array, C- or Fortran-ordered).
    fn candidates(&self, py: Python<'_>, xs: &Bound<'_, PyAny>) -> PyResult<Vec<Vec<f64>>> {
        let buffer = PyBuffer::<f64>::get(xs).map_err(|e| {
            PyValueError::new_err(format!(
                "the candidates must be a 2-D array of float64 (n, {}): {e}",
                self.dim()
            ))
        })?;
        let shape = buffer.shape().to_vec();
        if shape.len() != 2 || shape[1] != self.dim() {
            return Err(PyValueError::new_err(format!(
                "the candidates have the shape {shape:?}: phase {} takes (n, {})",
                self.phase(),
                self.dim()
            )));
        }
        let flat = buffer.to_vec(py)?;
        Ok(flat.chunks(self.dim()).map(<[f64]>::to_vec).collect())
    }
}

/// Runs one of the project's optimisers on `objective`, the GIL released between progress
/// calls: `{"best", "x", "evaluations", "curve", "cut_short"}`. `optimiser`: "da" (the paper's
/// Dragonfly Algorithm, `variant` "faithful" or "greedy"), "pso" or "de". Runs are cut short as
/// `tuner-proc tune` cuts them (the same result, sooner) unless `full_runs`. `progress(iteration,
/// iterations, best, evaluations)` is called after every iteration; an exception it raises (a
/// KeyboardInterrupt too) ends the run and is raised here.
#[pyfunction]
#[pyo3(signature = (objective, optimiser = "da", *, agents, iterations, seed = None, variant = "faithful",
    full_runs = false, progress = None))]
#[allow(clippy::too_many_arguments)]
pub fn optimise<'py>(
    py: Python<'py>,
    objective: &Objective,
    optimiser: &str,
    agents: &Bound<'py, PyAny>,
    iterations: &Bound<'py, PyAny>,
    seed: Option<&Bound<'py, PyAny>>,
    variant: &str,
    full_runs: bool,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let agents = whole::<usize>("agents", agents)?;
    let iterations = whole::<usize>("iterations", iterations)?;
    let seed = seed.map(|s| whole::<u64>("seed", s)).transpose()?.unwrap_or(1);
    if agents == 0 || iterations == 0 {
        return Err(ConfigError::new_err(format!(
            "agents = {agents}, iterations = {iterations}: both must be at least 1"
        )));
    }
    if agents.checked_mul(iterations).is_none_or(|n| n > MAX_CANDIDATES) {
        return Err(ConfigError::new_err(format!(
            "agents x iterations = {agents} x {iterations}: at most {MAX_CANDIDATES} candidates a run"
        )));
    }
    if optimiser == "de" && agents < 4 {
        // DE/rand/1 draws three other agents for each.
        return Err(ConfigError::new_err(format!("agents = {agents}: de needs at least 4")));
    }
    let variant = match variant {
        "faithful" => DaVariant::Faithful,
        "greedy" => DaVariant::Greedy,
        other => {
            return Err(ConfigError::new_err(format!(
                "variant = {other:?}: must be \"faithful\" or \"greedy\""
            )));
        }
    };
    if !["da", "pso", "de"].contains(&optimiser) {
        return Err(ConfigError::new_err(format!(
            "optimiser = {optimiser:?}: must be \"da\", \"pso\" or \"de\" (Optuna and Nevergrad: cdpr.compare)"
        )));
    }
    let bounds = objective.objective.phase.paper_bounds();
    let stopped = AtomicBool::new(false);
    let mut failure: Option<PyErr> = None;
    let mut cut = 0u64;
    let mut order = LaneOrder::default();
    let result: RunResult = py.detach(|| {
        let mut evaluate = |xs: &[Vec<f64>], needs: &[Need], out: &mut [f64]| {
            if stopped.load(Ordering::Relaxed) {
                // Ended by the progress callback: the rest of the run scores nothing.
                out.fill(f64::INFINITY);
                return;
            }
            let o = &objective.objective;
            if full_runs {
                objective.pool.install(|| o.score_all(xs, out));
            } else {
                cut += objective
                    .pool
                    .install(|| o.score_all_within(xs, needs, &mut order, out)) as u64;
            }
        };
        // After every iteration: Ctrl-C (a signal handler runs only with the GIL), then the
        // callback; either's exception ends the run.
        let mut on_iteration = |p: &Progress| {
            if stopped.load(Ordering::Relaxed) {
                return;
            }
            Python::attach(|py| {
                let called = py.check_signals().and_then(|()| match &progress {
                    Some(callback) => callback
                        .call1(py, (p.iteration, p.iterations, p.best, p.evaluations))
                        .map(drop),
                    None => Ok(()),
                });
                if let Err(e) = called {
                    failure = Some(e);
                    stopped.store(true, Ordering::Relaxed);
                }
            });
        };
        match optimiser {
            "pso" => optimiser::particle_swarm(
                &PsoSettings {
                    agents,
                    iterations,
                    seed,
                },
                &bounds,
                &mut evaluate,
                &mut on_iteration,
            ),
            "de" => optimiser::differential_evolution(
                &DeSettings {
                    agents,
                    iterations,
                    seed,
                },
                &bounds,
                &mut evaluate,
                &mut on_iteration,
            ),
            _ => optimiser::dragonfly(
                &DaSettings {
                    agents,
                    iterations,
                    seed,
                    schedule: DaSchedule::default(),
                    variant,
                },
                &bounds,
                &mut evaluate,
                &mut on_iteration,
            ),
        }
    });
    if let Some(e) = failure {
        return Err(e);
    }
    let out = PyDict::new(py);
    out.set_item("best", result.best)?;
    out.set_item("x", PyArray1::from_vec(py, result.best_position))?;
    out.set_item("evaluations", result.evaluations)?;
    out.set_item("curve", PyArray1::from_vec(py, result.curve))?;
    out.set_item("cut_short", cut)?;
    Ok(out)
}

/// The most candidates one run of an optimiser may take (its books hold a curve point per
/// iteration and a population of `agents`: far past this, memory, not time, runs out).
const MAX_CANDIDATES: usize = 1 << 32;

/// A whole number argument `name` that fits `T`, or a `ConfigError` naming it.
pub fn whole<'py, T: for<'a> FromPyObject<'a, 'py>>(name: &str, value: &Bound<'py, PyAny>) -> PyResult<T> {
    value.extract::<T>().map_err(|_| {
        ConfigError::new_err(format!(
            "{name} = {}: must be a whole number, 0 or more (at most {})",
            value.repr().map_or_else(|_| "?".to_string(), |r| r.to_string()),
            std::any::type_name::<T>()
        ))
    })
}

/// The optimiser's seed of the `i`-th phase of a tuning of seed `seed` (0 for the first), as
/// `tuner-proc tune --seed` derives it.
#[pyfunction]
pub fn phase_seed(seed: &Bound<'_, PyAny>, i: &Bound<'_, PyAny>) -> PyResult<u64> {
    Ok(tuning::phase_seed(whole("seed", seed)?, whole("i", i)?))
}
