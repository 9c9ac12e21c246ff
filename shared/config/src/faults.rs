//! Fault scenario files (TOML) for disturbance-proc: read, then validated by the model's rules
//! (`cdpr_model::fault`). The format is documented there and in `docs/faults.md`.

use cdpr_model::fault::{FaultError, Schedule, ScheduleSpec};
use std::path::Path;

/// Parses a scenario file's text; `origin` names it in messages.
pub fn schedule_from_toml_str(text: &str, origin: &str) -> Result<Schedule, FaultError> {
    let file: ScheduleSpec = toml::from_str(text).map_err(|e| FaultError::Parse {
        origin: origin.into(),
        message: e.message().to_string(),
    })?;
    file.validate(origin)
}

/// Reads a scenario file.
pub fn load_schedule(path: &Path) -> Result<Schedule, FaultError> {
    let origin = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| FaultError::Parse {
        origin: origin.clone(),
        message: e.to_string(),
    })?;
    schedule_from_toml_str(&text, &origin)
}

#[cfg(test)]
mod tests {
    use super::*;
    use cdpr_model::fault::{FaultKind, KINDS, MAX_FAULTS};
    use proptest::prelude::*;

    #[test]
    fn a_scenario_file_reads_back_every_kind() {
        let text = r#"
seed = 3
[[fault]]
kind = "drop"
start-s = 2.0
duration-s = 5.0
probability = 0.05
[[fault]]
kind = "slack"
start-s = 1.0
duration-s = 0.1
cable = 2
[[fault]]
kind = "payload"
start-s = 0.0
factor = 1.2
"#;
        let s = schedule_from_toml_str(text, "s.toml").expect("valid");
        assert_eq!(s.seed, 3);
        assert_eq!(s.faults[0].kind, FaultKind::Drop { probability: 0.05 });
        assert_eq!(s.faults[1].kind, FaultKind::Slack { cable: 2 });
        assert!(s.faults[2].duration_s.is_infinite());
        assert!(s.faults[0].active(2.0) && s.faults[0].active(6.99) && !s.faults[0].active(7.0));
    }

    #[test]
    fn bad_faults_are_refused_by_index_field_and_value() {
        let e = schedule_from_toml_str("[[fault]]\nkind = \"wobble\"\nstart-s = 1.0\n", "f.toml").expect_err("kind");
        assert!(
            e.to_string().starts_with("f.toml: fault[0].kind = \"wobble\": unknown"),
            "{e}"
        );
        let e = schedule_from_toml_str("[[fault]]\nkind = \"slack\"\nstart-s = 1.0\ncable = 4\n", "f.toml")
            .expect_err("cable");
        assert!(e.to_string().contains("fault[0].cable = 4"), "{e}");
        let e = schedule_from_toml_str("[[fault]]\nkind = \"drop\"\nstart-s = 1.0\n", "f.toml").expect_err("missing");
        assert!(e.to_string().contains("probability = missing"), "{e}");
        let e = schedule_from_toml_str("[[fault]]\nkind = \"nan\"\nstart-s = 1.0\ncolour = 3\n", "f.toml")
            .expect_err("unknown key");
        assert!(e.to_string().contains("colour"), "{e}");
    }

    proptest! {
        #[test]
        fn random_text_is_refused_or_valid_never_a_panic(text in "\\PC{0,300}") {
            if let Ok(s) = schedule_from_toml_str(&text, "x") {
                prop_assert!(s.faults.len() <= MAX_FAULTS);
            }
        }

        #[test]
        fn random_fault_values_are_valid_or_refused_by_name(
            kind in prop::sample::select(KINDS.to_vec()),
            start in prop::num::f64::ANY,
            value in prop::num::f64::ANY,
            cable in -3i64..7,
        ) {
            let text = format!(
                "[[fault]]\nkind = \"{kind}\"\nstart-s = {start:?}\nduration-s = {value:?}\nprobability = {value:?}\n\
                 factor = {value:?}\nsigma-m = {value:?}\nmax-n = {value:?}\ncable = {cable}\nticks = 3\n\
                 force-n = [{value:?}, 0.0, 0.0]\namplitude-n = [1.0, 1.0, 1.0]\nomega-rad-s = {value:?}\n\
                 bias-m = [0.0, {value:?}, 0.0]\n"
            );
            match schedule_from_toml_str(&text, "x") {
                Ok(s) => {
                    let f = s.faults[0];
                    prop_assert!(f.start_s.is_finite() && f.start_s >= 0.0 && f.duration_s > 0.0);
                }
                Err(e) => prop_assert!(e.to_string().starts_with("x:"), "{e}"),
            }
        }
    }
}
