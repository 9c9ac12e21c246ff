//! `cdpr._cdpr`, the extension under the Python package `cdpr` (python/cdpr/cdpr/): the
//! model's scenarios and episodes and the tuner's objectives and optimisers, the same Rust code
//! that `tuner-proc` runs, so the same bits. Thin: every concept is the library's; this crate
//! converts arguments and errors and releases the GIL around the work.
//!
//! One module per concept: `config` (configurations and the errors that name a key),
//! `episode` (`evaluate` and the stepped episode), `objective` (scoring in lanes, the
//! optimisers).

mod config;
mod episode;
mod objective;

use pyo3::prelude::*;

#[pymodule]
fn _cdpr(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("ConfigError", m.py().get_type::<config::ConfigError>())?;
    m.add_class::<config::Config>()?;
    m.add_class::<episode::Episode>()?;
    m.add_class::<objective::Objective>()?;
    m.add_function(wrap_pyfunction!(episode::evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(episode::bench_episode_s, m)?)?;
    m.add_function(wrap_pyfunction!(objective::optimise, m)?)?;
    m.add_function(wrap_pyfunction!(objective::phase_seed, m)?)?;
    m.add("LANES", cdpr_model::batch::LANES)?;
    Ok(())
}
