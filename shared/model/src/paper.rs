//! The paper's experiment (section 7): its four Table-3 cases and the values it reports.

use crate::controller::{ControllerSpec, Switching};
use crate::disturbance::Disturbance;
use crate::scenario::Scenario;

/// One of the four rows of the paper's Table 3.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Case {
    FuzzyPid,
    FuzzyPidDisturbed,
    RobustFuzzyPid,
    RobustFuzzyPidDisturbed,
}

/// What the paper reports for a case.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reported {
    pub itae: f64,
    pub rmse_m: f64,
    pub mae_m: f64,
}

impl Case {
    pub const ALL: [Case; 4] = [
        Case::FuzzyPid,
        Case::FuzzyPidDisturbed,
        Case::RobustFuzzyPid,
        Case::RobustFuzzyPidDisturbed,
    ];

    /// The name used in JSON output.
    pub fn name(self) -> &'static str {
        match self {
            Case::FuzzyPid => "fuzzy_pid",
            Case::FuzzyPidDisturbed => "fuzzy_pid_disturbed",
            Case::RobustFuzzyPid => "robust_fuzzy_pid",
            Case::RobustFuzzyPidDisturbed => "robust_fuzzy_pid_disturbed",
        }
    }

    /// The row's title in the paper's Table 3.
    pub fn title(self) -> &'static str {
        match self {
            Case::FuzzyPid => "Fuzzy PID",
            Case::FuzzyPidDisturbed => "Fuzzy PID + disturbance",
            Case::RobustFuzzyPid => "Robust fuzzy PID",
            Case::RobustFuzzyPidDisturbed => "Robust fuzzy PID + disturbance",
        }
    }

    pub fn robust(self) -> bool {
        matches!(self, Case::RobustFuzzyPid | Case::RobustFuzzyPidDisturbed)
    }

    pub fn disturbed(self) -> bool {
        matches!(self, Case::FuzzyPidDisturbed | Case::RobustFuzzyPidDisturbed)
    }

    /// The paper's Table 3 values for this case.
    pub fn reported(self) -> Reported {
        let (itae, rmse_m, mae_m) = match self {
            Case::FuzzyPid => (0.1077, 2.2711e-4, 0.0028),
            Case::FuzzyPidDisturbed => (2.4148, 0.0017, 0.0043),
            Case::RobustFuzzyPid => (0.1085, 1.7428e-4, 0.0025),
            Case::RobustFuzzyPidDisturbed => (0.3096, 3.0974e-4, 0.0026),
        };
        Reported { itae, rmse_m, mae_m }
    }

    /// `base` turned into this case: the fuzzy PID or the robust one with `base`'s gains and
    /// fuzzy system, and `base`'s disturbance (the paper's if `base` has none) or none.
    pub fn scenario(self, base: &Scenario) -> Scenario {
        let sign = Switching::Sign;
        let (gains, fuzzy, model_mass_kg, switching) = match base.controller {
            ControllerSpec::FuzzyPid { gains, fuzzy } => (gains, fuzzy, base.plant.mass_kg, sign),
            ControllerSpec::RobustFuzzyPid {
                gains,
                fuzzy,
                model_mass_kg,
                switching,
            } => (gains, fuzzy, model_mass_kg, switching),
            ControllerSpec::Pid { model_mass_kg, .. } => (Default::default(), Default::default(), model_mass_kg, sign),
        };
        let controller = if self.robust() {
            ControllerSpec::RobustFuzzyPid {
                gains,
                fuzzy,
                model_mass_kg,
                switching,
            }
        } else {
            ControllerSpec::FuzzyPid { gains, fuzzy }
        };
        let disturbance = match (self.disturbed(), base.disturbance) {
            (false, _) => Disturbance::None,
            (true, Disturbance::None) => Disturbance::paper(),
            (true, d) => d,
        };
        Scenario {
            controller,
            disturbance,
            ..*base
        }
    }
}
