//! tuner-proc's JSON output (an episode's own shape is `cdpr_model::episode_json`).

use serde::Serialize;

/// `value` as pretty JSON.
pub fn json<T: Serialize>(value: &T) -> Result<String, crate::Failure> {
    serde_json::to_string_pretty(value).map_err(|e| crate::Failure::runtime(format!("cannot write JSON: {e}")))
}

/// Prints `value` as pretty JSON on stdout.
pub fn print_json<T: Serialize>(value: &T) -> Result<(), crate::Failure> {
    println!("{}", json(value)?);
    Ok(())
}
