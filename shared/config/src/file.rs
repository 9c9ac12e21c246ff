//! The whole configuration file, and its validation into the model's scenario.

use crate::check::*;
use crate::gains::{EnvelopeSection, GainsTable};
use crate::realism::{RealismSection, RealismSetting};
use crate::rig::RigSection;
use crate::sections::*;
use cdpr_model::controller::{ControllerSpec, Switching};
use cdpr_model::fuzzy::FuzzySystem;
use cdpr_model::gains::{Gains, PidGains};
use cdpr_model::scenario::Scenario;
use cdpr_model::sensing::EstimatorKind;
use cdpr_model::tension::TensionMethod;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A whole configuration file as read, before validation. Its defaults are the realistic
/// setting; [`ConfigFile::paper`] is the paper's own setup.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct ConfigFile {
    pub robot: RobotSection,
    pub plant: PlantSection,
    pub simulation: SimulationSection,
    pub trajectory: TrajectorySection,
    pub initial_state: InitialStateSection,
    pub disturbance: DisturbanceSection,
    pub controller: ControllerSection,
    pub gains: GainsTable,
    pub gains_envelope: EnvelopeSection,
    pub pid: PidSection,
    pub fuzzy: FuzzySection,
    pub realism: RealismSection,
    pub rig: RigSection,
}

impl Default for ConfigFile {
    fn default() -> Self {
        Self {
            robot: Default::default(),
            plant: Default::default(),
            simulation: Default::default(),
            trajectory: Default::default(),
            initial_state: Default::default(),
            disturbance: Default::default(),
            controller: Default::default(),
            // Every key is there, so that the printed defaults document them.
            gains: GainsTable::from(&Gains::paper()),
            gains_envelope: Default::default(),
            pid: Default::default(),
            fuzzy: Default::default(),
            realism: Default::default(),
            rig: Default::default(),
        }
    }
}

impl ConfigFile {
    /// The paper's own setup: its ideal plant (cables that push, the true state, no delay),
    /// the pseudo-inverse distribution, eq 27's `sign`, the filtered-difference estimator (used
    /// only with encoders), the circle's velocity step at the start, the start from a zero
    /// integrator and no planned way back after a brake (the paper has none); everything else
    /// as the defaults (the paper's values).
    pub fn paper() -> Self {
        let mut file = Self::default();
        file.realism.setting = RealismSetting::Ideal;
        file.controller.tension = TensionName::PseudoInverse;
        file.controller.bumpless_start = false;
        file.controller.rejoin_s = 0.0;
        file.controller.switching = SwitchingName::Sign;
        file.controller.estimator = EstimatorName::Difference;
        file.trajectory.ease_in_s = 0.0;
        file
    }

    /// Reads a configuration file (no validation yet).
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        parse_file(path)
    }

    /// Parses configuration TOML; `origin` names it in messages.
    pub fn from_toml_str(text: &str, origin: &Path) -> Result<Self, ConfigError> {
        parse_str(text, origin)
    }

    /// The configuration as TOML (the defaults, printed, document every key), each vector on
    /// one line.
    pub fn to_toml(&self) -> Result<String, ConfigError> {
        toml::to_string(self).map_err(|e| ConfigError::Serialise {
            what: "configuration",
            message: e.to_string(),
        })
    }

    /// This configuration with `key` (`section.key`, as in the file) set to `value`, which is
    /// read as a TOML value (`0.5`, `[1.0, 2.0, 3.0]`, `true`, `"kalman"`; a bare word that is
    /// not one is taken as a string). An unknown key or a value of the wrong type is refused by
    /// name; the values themselves are checked by [`ConfigFile::validate`].
    pub fn with_setting(&self, key: &str, value: &str) -> Result<Self, ConfigError> {
        let origin = Path::new("--set");
        let (section, field) = key.split_once('.').ok_or_else(|| {
            ConfigError::invalid(
                key,
                value,
                "must be SECTION.KEY, as in the file (for example controller.estimator)",
            )
        })?;
        let value = match toml::from_str::<toml::Table>(&format!("v = {value}")) {
            Ok(mut t) => t.remove("v").unwrap_or(toml::Value::String(value.to_string())),
            Err(_) => toml::Value::String(value.to_string()),
        };
        let mut table = toml::Table::try_from(self).map_err(|e| ConfigError::Serialise {
            what: "configuration",
            message: e.to_string(),
        })?;
        let part = table
            .entry(section)
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let toml::Value::Table(part) = part else {
            return Err(ConfigError::invalid(key, value, format!("{section} is not a section")));
        };
        part.insert(field.to_string(), value);
        let text = toml::to_string(&table).map_err(|e| ConfigError::Serialise {
            what: "configuration",
            message: e.to_string(),
        })?;
        parse_str(&text, origin)
    }

    /// Checks every field and builds the scenario, section by section in the file's order (the
    /// first bad value is the one named).
    pub fn validate(&self) -> Result<Scenario, ConfigError> {
        let frame = self.robot.validate()?;
        let plant = self.plant.validate()?;
        let simulation = self.simulation.validate()?;
        let trajectory = self.trajectory.validate()?;
        let initial = self.initial_state.validate(&frame)?;
        let disturbance = self.disturbance.validate()?;
        let control = self.validate_controller(simulation.dt_s)?;
        self.rig.validate_within_period(simulation.dt_s)?;

        let c = &self.controller;
        let scenario = Scenario {
            frame,
            plant,
            integrator: self.plant.integrator,
            plant_substeps: self.plant.substeps,
            dt_s: simulation.dt_s,
            steps: simulation.steps,
            trajectory,
            initial,
            disturbance,
            controller: control.controller,
            tension: control.tension,
            divergence_limit_m: simulation.divergence_limit_m,
            bumpless_start: c.bumpless_start,
            rejoin_s: non_negative("controller.rejoin-s", c.rejoin_s)?,
            realism: self.realism.validate()?,
            tension_max_n: positive("controller.tension-max-n", c.tension_max_n)?,
            gains_envelope: self.gains_envelope.validate()?,
            estimator: control.estimator,
        };
        // The start and the path within what the cables can hold, with the configured bounds.
        let (min_n, max_n) = (
            non_negative("controller.tension-min-n", c.tension_min_n)?,
            scenario.tension_max_n,
        );
        cdpr_model::workspace::check(&scenario, min_n, max_n).map_err(ConfigError::Workspace)?;
        Ok(scenario)
    }

    /// The `[controller]` section with the `[fuzzy]`, `[gains]` and `[pid]` sections it reads,
    /// for the control period `dt_s`.
    fn validate_controller(&self, dt_s: f64) -> Result<ControlStack, ConfigError> {
        let c = &self.controller;
        let model_mass_kg = positive("controller.model-mass-kg", c.model_mass_kg)?;
        let model_gravity_m_s2 = non_negative("controller.model-gravity-m-s2", c.model_gravity_m_s2)?;
        let fuzzy = FuzzySystem::new(&self.fuzzy.validate()?);
        let gains = self.gains.resolve(&Gains::paper(), "gains.")?;
        // Checked whichever law, estimator and distribution use them, so that a bad value is
        // named before someone switches to the option that reads it.
        let width_m_s = positive("controller.switching-width-m-s", c.switching_width_m_s)?;
        let twisting_s = positive("controller.twisting-s", c.twisting_s)?;
        let accel_noise_m_s2 = positive("controller.kalman-accel-noise-m-s2", c.kalman_accel_noise_m_s2)?;
        let tension_rate_n_s = positive("controller.tension-rate-n-s", c.tension_rate_n_s)?;
        let controller = match c.kind {
            ControllerKind::FuzzyPid => ControllerSpec::FuzzyPid { gains, fuzzy },
            ControllerKind::RobustFuzzyPid => ControllerSpec::RobustFuzzyPid {
                gains,
                fuzzy,
                model_mass_kg,
                switching: match c.switching {
                    SwitchingName::Sign => Switching::Sign,
                    SwitchingName::BoundaryLayer => Switching::BoundaryLayer { width_m_s },
                    SwitchingName::SuperTwisting => Switching::SuperTwisting {
                        width_m_s,
                        time_s: twisting_s,
                    },
                },
            },
            ControllerKind::Pid => ControllerSpec::Pid {
                gains: PidGains {
                    kp: vec3_non_negative("pid.kp", &self.pid.kp)?,
                    ki: vec3_non_negative("pid.ki", &self.pid.ki)?,
                    kd: vec3_non_negative("pid.kd", &self.pid.kd)?,
                },
                model_mass_kg,
                model_gravity_m_s2,
            },
        };
        Ok(ControlStack {
            controller,
            tension: c.tension_method(tension_rate_n_s, dt_s)?,
            estimator: match c.estimator {
                EstimatorName::Difference => EstimatorKind::Difference,
                EstimatorName::Kalman => EstimatorKind::Kalman { accel_noise_m_s2 },
            },
        })
    }
}

/// What the `[controller]` section validates to: the control law, the tension distribution and
/// the velocity estimator.
struct ControlStack {
    controller: ControllerSpec,
    tension: TensionMethod,
    estimator: EstimatorKind,
}

#[cfg(test)]
mod tests {
    use super::*;
    use cdpr_model::Vec3;
    use cdpr_model::disturbance::Disturbance;
    use cdpr_model::dynamics::State;
    use cdpr_model::realism::{Realism, Sensing};
    use cdpr_model::trajectory::Trajectory;
    use proptest::prelude::*;

    #[test]
    fn the_files_defaults_are_the_models_paper_and_realistic_scenarios() {
        assert_eq!(ConfigFile::paper().validate().expect("paper"), Scenario::paper());
        assert_eq!(
            ConfigFile::default().validate().expect("defaults"),
            Scenario::paper().realistic()
        );
    }

    proptest! {
        /// Random text, and random values in real keys, are refused with a message or
        /// accepted as a valid scenario; nothing panics.
        #[test]
        fn random_configuration_text_never_panics(text in "\\PC{0,300}") {
            if let Ok(f) = ConfigFile::from_toml_str(&text, Path::new("x.toml")) {
                let _ = f.validate();
            }
        }

        #[test]
        fn random_values_in_real_keys_are_refused_by_name_or_valid(
            key in prop::sample::select(vec![
                "plant.mass-kg", "plant.substeps", "simulation.dt-s", "simulation.duration-s",
                "rig.budget-us", "rig.spin-us", "rig.watchdog-ms", "rig.max-tension-n",
                "rig.plant-cpu", "rig.fifo-priority", "fuzzy.sigma", "trajectory.radius-m",
                "realism.actuator-lag-s", "realism.tension-rate-n-s", "realism.delay-ticks",
                "realism.payload-factor", "realism.velocity-cutoff-hz", "realism.length-noise-m",
                "controller.tension-rate-n-s", "controller.switching-width-m-s", "controller.twisting-s",
                "controller.kalman-accel-noise-m-s2", "trajectory.ease-in-s",
            ]),
            value in prop_oneof![
                prop::num::f64::ANY.prop_map(|v| format!("{v:?}")),
                (-5i64..2000).prop_map(|v| v.to_string()),
                Just("\"text\"".to_string()),
            ],
        ) {
            let (section, field) = key.split_once('.').expect("dotted");
            let text = format!("[{section}]\n{field} = {value}\n");
            match ConfigFile::from_toml_str(&text, Path::new("x.toml")).map_err(|e| e.to_string()).and_then(|f| f.validate().map_err(|e| e.to_string())) {
                Ok(s) => prop_assert!(s.dt_s > 0.0 && s.plant.mass_kg > 0.0),
                // Named by its key, or by the field it made invalid (a tiny dt-s gives too many steps).
                Err(e) => prop_assert!(e.contains(field) || e.contains(section) || e.contains("x.toml"), "{e} does not name {key}"),
            }
        }
    }

    fn validate(text: &str) -> Result<Scenario, ConfigError> {
        ConfigFile::from_toml_str(text, Path::new("test.toml"))?.validate()
    }

    #[test]
    fn every_new_control_option_is_refused_by_name_when_out_of_range_whichever_is_selected() {
        for (section, key, value) in [
            ("controller", "tension-rate-n-s", "0.0"),
            ("controller", "switching-width-m-s", "-0.01"),
            ("controller", "twisting-s", "0.0"),
            ("controller", "kalman-accel-noise-m-s2", "nan"),
            ("trajectory", "ease-in-s", "-1.0"),
            ("gains-envelope", "ko", "[10.0, 1.0]"),
            ("gains-envelope", "c", "[-1.0, 1.0]"),
            ("gains-envelope", "ks", "[0.0, inf]"),
        ] {
            // With the paper's sign, difference and pseudo-inverse selected too: the value is
            // checked though nothing reads it.
            for selection in [
                "",
                "[controller]\nswitching = \"sign\"\nestimator = \"difference\"\ntension = \"pseudo-inverse\"\n",
            ] {
                let text = if section == "controller" && !selection.is_empty() {
                    format!("{selection}{key} = {value}\n")
                } else {
                    format!("{selection}[{section}]\n{key} = {value}\n")
                };
                let e = validate(&text).expect_err(&text);
                assert!(e.to_string().contains(&format!("{section}.{key}")), "{text}: {e}");
            }
        }
        let s = validate("[gains-envelope]\nko = [0.0, 200.0]\n").expect("a wider envelope");
        assert_eq!(s.gains_envelope.ranges[3], (0.0, 200.0));
        assert_eq!(
            validate("").expect("defaults").gains_envelope,
            cdpr_model::gains::Envelope::tuner()
        );
    }

    #[test]
    fn a_setting_from_the_command_line_overrides_its_key_and_is_refused_by_name_when_unknown() {
        let f = ConfigFile::default()
            .with_setting("controller.estimator", "difference")
            .and_then(|f| f.with_setting("rig.plant-cpu", "1"))
            .and_then(|f| f.with_setting("controller.tension-max-n", "120.0"))
            .expect("known keys");
        assert_eq!(f.controller.estimator, EstimatorName::Difference);
        assert_eq!((f.rig.plant_cpu, f.controller.tension_max_n), (1, 120.0));
        // Everything else is as it was.
        let back = f.with_setting("controller.estimator", "\"kalman\"").expect("quoted");
        let mut expected = ConfigFile::default();
        (expected.rig.plant_cpu, expected.controller.tension_max_n) = (1, 120.0);
        assert_eq!(back, expected);
        for (key, value, named) in [
            ("controller.estimater", "kalman", "estimater"),
            ("controller.tension-max-n", "\"lots\"", "tension-max-n"),
            ("estimator", "kalman", "estimator"),
        ] {
            let e = ConfigFile::default().with_setting(key, value).expect_err(key);
            assert!(e.to_string().contains(named), "{key}: {e}");
        }
    }

    #[test]
    fn the_tension_distribution_is_named_in_the_controller_section() {
        let bounds = |text: &str| validate(text).expect("valid").tension;
        assert_eq!(
            bounds(""),
            TensionMethod::RateLimited {
                min_n: 1.0,
                max_n: 150.0,
                max_step_n: 20.0
            }
        );
        assert_eq!(
            bounds("[controller]\ntension = \"feasible\"\n"),
            TensionMethod::Feasible {
                min_n: 1.0,
                max_n: 150.0
            }
        );
        assert_eq!(
            bounds("[controller]\ntension = \"feasible-midpoint\"\ntension-min-n = 2.0\n"),
            TensionMethod::FeasibleMidpoint {
                min_n: 2.0,
                max_n: 150.0
            }
        );
        assert_eq!(
            bounds("[controller]\ntension = \"pseudo-inverse\"\n"),
            TensionMethod::PseudoInverse
        );
        assert_eq!(
            bounds("[controller]\ntension = \"rate-limited\"\ntension-rate-n-s = 5000.0\n"),
            TensionMethod::RateLimited {
                min_n: 1.0,
                max_n: 150.0,
                max_step_n: 5.0
            }
        );
        let e = validate("[controller]\ntension = \"rate-limited\"\ntension-rate-n-s = -1.0\n")
            .expect_err("a negative rate");
        assert!(e.to_string().contains("controller.tension-rate-n-s"), "{e}");
        let e = validate("[controller]\ntension = \"feasible-midpoint\"\ntension-max-n = 0.5\n")
            .expect_err("max below min");
        assert!(e.to_string().contains("controller.tension-max-n"), "{e}");
    }

    #[test]
    fn the_realistic_setting_is_a_preset_whose_fields_can_be_overridden() {
        assert_eq!(validate("").expect("defaults").realism, Realism::realistic());
        assert!(ConfigFile::paper().validate().expect("the paper's").realism.is_ideal());
        assert!(
            validate("[realism]\nsetting = \"ideal\"\n")
                .expect("ideal")
                .realism
                .is_ideal()
        );
        let r = validate("[realism]\nsetting = \"realistic\"\n")
            .expect("realistic")
            .realism;
        assert_eq!(r, Realism::realistic());
        let r = validate("[realism]\nsetting = \"realistic\"\ndelay-ticks = 3\nsensing = \"truth\"\n")
            .expect("overridden")
            .realism;
        assert_eq!((r.delay_ticks, r.sensing, r.pull_only), (3, Sensing::Truth, true));
        let e = validate("[realism]\ndelay-ticks = 99\n").expect_err("too long a delay");
        assert!(e.to_string().contains("realism.delay-ticks"), "{e}");
        let e = validate("[realism]\nsetting = \"real\"\n").expect_err("unknown preset");
        assert!(e.to_string().contains("setting"), "{e}");
    }

    #[test]
    fn an_empty_file_is_the_paper_setup_with_a_control_stack_for_winches() {
        let s = validate("").expect("defaults are valid");
        assert_eq!(s.steps, 20_000);
        assert_eq!(
            s.controller,
            ControllerSpec::RobustFuzzyPid {
                gains: Gains::paper(),
                fuzzy: FuzzySystem::default(),
                model_mass_kg: 5.0,
                switching: Switching::BoundaryLayer { width_m_s: 0.01 },
            }
        );
        assert_eq!(s.estimator, EstimatorKind::Kalman { accel_noise_m_s2: 0.25 });
        assert_eq!(s.disturbance, Disturbance::paper());
        assert_eq!(
            s.trajectory,
            cdpr_model::trajectory::Path {
                shape: Trajectory::paper(),
                ease_in_s: 2.0
            }
        );
        // The paper's own setup keeps the paper's law, estimator, distribution and start.
        let p = ConfigFile::paper().validate().expect("the paper's");
        assert_eq!(
            p.controller
                .with_switching(Switching::BoundaryLayer { width_m_s: 0.01 }),
            s.controller
        );
        assert!(matches!(
            p.controller,
            ControllerSpec::RobustFuzzyPid {
                switching: Switching::Sign,
                ..
            }
        ));
        assert_eq!(
            (p.estimator, p.tension),
            (EstimatorKind::Difference, TensionMethod::PseudoInverse)
        );
        assert_eq!(p.trajectory, Trajectory::paper().into());
        assert_eq!(s.initial, State::at_rest(Vec3::new(2.6, 2.0, 1.5)));
    }

    #[test]
    fn the_switching_laws_are_read_and_their_widths_refused_by_name_when_not_positive() {
        let s = validate("[controller]\nswitching = \"boundary-layer\"\nswitching-width-m-s = 0.02\n")
            .expect("a boundary layer");
        assert!(matches!(
            s.controller,
            ControllerSpec::RobustFuzzyPid {
                switching: Switching::BoundaryLayer { width_m_s: 0.02 },
                ..
            }
        ));
        let s = validate("[controller]\nswitching = \"super-twisting\"\ntwisting-s = 0.1\n").expect("super-twisting");
        assert!(matches!(
            s.controller,
            ControllerSpec::RobustFuzzyPid {
                switching: Switching::SuperTwisting {
                    width_m_s: 0.01,
                    time_s: 0.1
                },
                ..
            }
        ));
        for (text, field) in [
            (
                "switching = \"boundary-layer\"\nswitching-width-m-s = 0.0",
                "controller.switching-width-m-s",
            ),
            (
                "switching = \"super-twisting\"\ntwisting-s = -1.0",
                "controller.twisting-s",
            ),
            (
                "switching = \"super-twisting\"\nswitching-width-m-s = nan",
                "controller.switching-width-m-s",
            ),
        ] {
            let e = validate(&format!("[controller]\n{text}\n")).expect_err(text);
            assert!(e.to_string().contains(field), "{text}: {e}");
        }
        let s = validate("[controller]\nestimator = \"kalman\"\nkalman-accel-noise-m-s2 = 3.0\n").expect("kalman");
        assert_eq!(s.estimator, EstimatorKind::Kalman { accel_noise_m_s2: 3.0 });
        let e = validate("[controller]\nestimator = \"kalman\"\nkalman-accel-noise-m-s2 = 0.0\n").expect_err("zero");
        assert!(e.to_string().contains("controller.kalman-accel-noise-m-s2"), "{e}");
        let s = validate("[trajectory]\nease-in-s = 2.0\n").expect("an ease-in");
        assert_eq!(s.trajectory.ease_in_s, 2.0);
        let e = validate("[trajectory]\nease-in-s = -1.0\n").expect_err("negative");
        assert!(e.to_string().contains("trajectory.ease-in-s"), "{e}");
        let e = validate("[controller]\nswitching = \"tanh\"\n").expect_err("unknown law");
        assert!(e.to_string().contains("switching"), "{e}");
    }

    #[test]
    fn a_start_outside_the_workspace_is_refused_naming_the_point_and_the_cables() {
        let e = validate("[initial-state]\nposition-m = [2.0, 2.0, 2.99]\n").expect_err("too high");
        assert!(matches!(e, ConfigError::Workspace(_)), "{e}");
        let msg = e.to_string();
        assert!(
            msg.contains("the start") && msg.contains("(2.000, 2.000, 2.990)") && msg.contains("cable"),
            "{msg}"
        );
        let e = validate("[trajectory]\nradius-m = 2.5\n").expect_err("the circle leaves the frame");
        assert!(e.to_string().contains("the path at t = 0 s"), "{e}");
    }

    #[test]
    fn a_negative_mass_is_reported_by_field_and_value() {
        let e = validate("[plant]\nmass-kg = -5.0\n").expect_err("negative mass");
        let msg = e.to_string();
        assert!(msg.contains("plant.mass-kg") && msg.contains("-5"), "{msg}");
    }

    #[test]
    fn a_negative_gain_is_reported_with_its_axis() {
        let e = validate("[gains]\nkd = [1.0, -2.0, 3.0]\n").expect_err("negative gain");
        assert!(e.to_string().starts_with("gains.kd[1] = -2"), "{e}");
    }

    #[test]
    fn an_unknown_rule_label_is_refused() {
        let mut f = ConfigFile::default();
        f.fuzzy.rules[2][3] = "BIG".into();
        let e = f.validate().expect_err("bad label");
        assert!(e.to_string().contains("fuzzy.rules[2][3]"), "{e}");
    }

    #[test]
    fn a_spin_as_long_as_the_period_is_refused() {
        let e = validate("[rig]\nspin-us = 1000.0\n").expect_err("spin = period");
        assert!(e.to_string().starts_with("rig.spin-us = 1000"), "{e}");
    }

    #[test]
    fn a_budget_as_long_as_the_period_is_refused_and_an_unset_one_follows_the_period() {
        let e = validate("[simulation]\ndt-s = 0.0005\n[rig]\nbudget-us = 500.0\n").expect_err("500 us at 2 kHz");
        assert!(e.to_string().starts_with("rig.budget-us = 500"), "{e}");
        assert!(e.to_string().contains("250 us"), "{e}");
        // Unset, the budget, the spin and the polling window are shares of the period.
        for (dt_s, budget, spin, poll) in [
            (0.001, 500.0, 200.0, 100.0),
            (0.0005, 250.0, 100.0, 50.0),
            (0.00025, 125.0, 50.0, 25.0),
        ] {
            let text = format!("[simulation]\ndt-s = {dt_s}\n[rig]\nwait = \"spin\"\n");
            validate(&text).expect("unset: fits the period");
            let f = ConfigFile::from_toml_str(&text, Path::new("t.toml")).expect("parses");
            let r = &f.rig;
            assert_eq!(
                (r.budget_us(dt_s), r.spin_us(dt_s), r.poll_us(dt_s)),
                (budget, spin, poll),
                "dt {dt_s}"
            );
        }
        // Set, they are what was set, at any period.
        let f = ConfigFile::from_toml_str(
            "[rig]\nbudget-us = 300.0\nspin-us = 0.0\npoll-us = 40.0\n",
            Path::new("t.toml"),
        )
        .expect("parses");
        assert_eq!(
            (f.rig.budget_us(0.0005), f.rig.spin_us(0.0005), f.rig.poll_us(0.0005)),
            (300.0, 0.0, 40.0)
        );
        // And through --set, whatever the period.
        let f = ConfigFile::default()
            .with_setting("simulation.dt-s", "0.0005")
            .expect("set");
        assert_eq!(f.rig.budget_us(0.0005), 250.0);
        f.validate().expect("2 kHz with the budget unset");
    }

    #[test]
    fn a_polling_wait_that_cannot_work_is_refused_by_name() {
        let e = validate("[rig]\nwait = \"spin\"\nplant-cpu = 1\ncontroller-cpu = 1\n").expect_err("one CPU");
        assert!(e.to_string().starts_with("rig.wait = \"spin\""), "{e}");
        assert!(e.to_string().contains("the same CPU"), "{e}");
        let e = validate("[rig]\nwait = \"spin\"\npoll-us = 500.0\n").expect_err("window = period");
        assert!(e.to_string().starts_with("rig.poll-us = 500"), "{e}");
        // Pinned apart, or not pinned, or the event wait whatever the pinning: fine.
        for ok in [
            "[rig]\nwait = \"spin\"\nplant-cpu = 1\ncontroller-cpu = 0\n",
            "[rig]\nwait = \"spin\"\npoll-us = 400.0\n[simulation]\ndt-s = 0.002\n",
            "[rig]\nwait = \"event\"\nplant-cpu = 1\ncontroller-cpu = 1\n",
        ] {
            validate(ok).unwrap_or_else(|e| panic!("{ok}: {e}"));
        }
        let e = validate("[rig]\nwait = \"sleep\"\n").expect_err("unknown strategy");
        assert!(e.to_string().contains("expected `event` or `spin`"), "{e}");
    }

    #[test]
    fn a_misspelt_key_is_refused_by_name() {
        let e = validate("[plant]\nmas-kg = 5.0\n").expect_err("typo");
        assert!(e.to_string().contains("mas-kg"), "{e}");
    }

    #[test]
    fn a_wrongly_typed_value_is_refused_with_its_key() {
        let e = validate("[simulation]\ndt-s = \"fast\"\n").expect_err("string for a float");
        assert!(e.to_string().contains("dt-s"), "{e}");
    }

    #[test]
    fn a_start_in_the_anchor_plane_is_refused() {
        let e = validate("[initial-state]\nposition-m = [2.0, 2.0, 3.0]\n").expect_err("anchor plane");
        assert!(e.to_string().contains("initial-state.position-m"), "{e}");
    }

    #[test]
    fn the_printed_defaults_read_back_as_the_defaults() {
        let text = ConfigFile::default().to_toml().expect("toml");
        assert_eq!(
            ConfigFile::from_toml_str(&text, Path::new("x")).expect("parses"),
            ConfigFile::default()
        );
    }
}
