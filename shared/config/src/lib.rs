//! Configuration: TOML read into serde structs whose defaults are the paper's setup on the
//! realistic plant (pull-only cables, encoders, winch dynamics, the loop delay, feasible
//! tensions, a bumpless start; [`ConfigFile::paper`] is the paper's own), then a validation
//! step into a checked [`Scenario`].
//!
//! Every key is kebab-case and optional (a partial file works; unknown keys are refused so a
//! typo does not pass silently). Validation names the offending field and value:
//! `plant.mass-kg = -5: must be positive`. A gains file ([`GainsFile`]) holds only gains and
//! overrides the configuration's `[gains]` section.

pub mod faults;

use cdpr_model::Vec3;
use cdpr_model::controller::ControllerSpec;
use cdpr_model::disturbance::Disturbance;
use cdpr_model::dynamics::{Integrator, PlantParams, State};
use cdpr_model::episode::Scenario;
use cdpr_model::fuzzy::{FuzzySpec, FuzzySystem, LABELS, SETS};
use cdpr_model::gains::{Gains, PidGains};
use cdpr_model::kinematics::Frame;
use cdpr_model::realism::{MAX_DELAY_TICKS, Realism, Sensing};
use cdpr_model::safety::SafetySettings;
use cdpr_model::tension::{self, TensionMethod};
use cdpr_model::trajectory::Trajectory;
use serde::{Deserialize, Serialize};
use std::fmt::Display;
use std::path::{Path, PathBuf};

/// What was wrong with a configuration or gains file.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read {path}: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("{field} = {value}: {problem}")]
    Invalid {
        field: String,
        value: String,
        problem: String,
    },
}

impl ConfigError {
    fn invalid(field: impl Into<String>, value: impl Display, problem: impl Into<String>) -> Self {
        ConfigError::Invalid {
            field: field.into(),
            value: value.to_string(),
            problem: problem.into(),
        }
    }
}

/// The `[robot]` section: the frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RobotSection {
    /// Pulley positions A1..A4, metres.
    pub anchors_m: [[f64; 3]; 4],
}

impl Default for RobotSection {
    fn default() -> Self {
        Self {
            anchors_m: Frame::paper().anchors_m.map(|a| a.into()),
        }
    }
}

/// The integrator names in a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum IntegratorName {
    #[default]
    SemiImplicitEuler,
    Rk4,
}

/// The `[plant]` section: the simulated end-effector (set it apart from `[controller]`'s model
/// to create the mass and gravity mismatch of paper section 5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct PlantSection {
    pub mass_kg: f64,
    pub gravity_m_s2: f64,
    pub viscous_n_s_m: [f64; 3],
    pub coulomb_n: [f64; 3],
    pub integrator: IntegratorName,
    /// Integration steps per control step.
    pub substeps: u32,
}

impl Default for PlantSection {
    fn default() -> Self {
        let p = PlantParams::paper();
        Self {
            mass_kg: p.mass_kg,
            gravity_m_s2: p.gravity_m_s2,
            viscous_n_s_m: [0.0; 3],
            coulomb_n: [0.0; 3],
            integrator: IntegratorName::SemiImplicitEuler,
            substeps: 1,
        }
    }
}

/// The `[simulation]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct SimulationSection {
    /// Control period, seconds.
    pub dt_s: f64,
    pub duration_s: f64,
    /// Error norm past which a run counts as diverged and stops, metres.
    pub divergence_limit_m: f64,
}

impl Default for SimulationSection {
    fn default() -> Self {
        Self {
            dt_s: 1e-3,
            duration_s: 20.0,
            divergence_limit_m: 2.0,
        }
    }
}

/// Trajectory kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TrajectoryKind {
    #[default]
    Circle,
    PointToPoint,
    Helix,
}

/// The `[trajectory]` section; each kind reads the keys it needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct TrajectorySection {
    pub kind: TrajectoryKind,
    /// circle, helix.
    pub centre_m: [f64; 3],
    pub radius_m: f64,
    pub period_s: f64,
    /// helix: rise per second.
    pub rise_m_s: f64,
    /// point-to-point.
    pub from_m: [f64; 3],
    pub to_m: [f64; 3],
    pub move_duration_s: f64,
}

impl Default for TrajectorySection {
    fn default() -> Self {
        Self {
            kind: TrajectoryKind::Circle,
            centre_m: [1.8, 2.0, 1.5],
            radius_m: 0.8,
            period_s: 20.0,
            rise_m_s: 0.02,
            from_m: [2.6, 2.0, 1.5],
            to_m: [1.8, 2.4, 1.2],
            move_duration_s: 5.0,
        }
    }
}

/// The `[initial-state]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct InitialStateSection {
    pub position_m: [f64; 3],
    pub velocity_m_s: [f64; 3],
}

impl Default for InitialStateSection {
    fn default() -> Self {
        Self {
            position_m: [2.6, 2.0, 1.5],
            velocity_m_s: [0.0; 3],
        }
    }
}

/// Disturbance kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DisturbanceKind {
    None,
    #[default]
    Sinusoid,
}

/// The `[disturbance]` section: the external force `d` on the end-effector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct DisturbanceSection {
    pub kind: DisturbanceKind,
    pub amplitude_n: [f64; 3],
    pub omega_rad_s: f64,
    pub start_s: f64,
}

impl Default for DisturbanceSection {
    fn default() -> Self {
        Self {
            kind: DisturbanceKind::Sinusoid,
            amplitude_n: [4.0, 2.0, 4.0],
            omega_rad_s: 10.0,
            start_s: 0.0,
        }
    }
}

/// Controller kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    FuzzyPid,
    #[default]
    RobustFuzzyPid,
    Pid,
}

/// Tension method names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TensionName {
    /// The paper's `pinv(-J^T) f`, which asks cables to push at times.
    PseudoInverse,
    /// Tensions within [tension-min-n, tension-max-n] (the null-space distribution): the
    /// default, as real cables only pull.
    #[default]
    Feasible,
    /// The same at the middle of the null-space coefficient's feasible interval.
    FeasibleMidpoint,
}

/// The `[controller]` section: which controller, and the model it assumes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct ControllerSection {
    pub kind: ControllerKind,
    pub model_mass_kg: f64,
    pub model_gravity_m_s2: f64,
    pub tension: TensionName,
    /// Bounds of the feasible distribution, newtons.
    pub tension_min_n: f64,
    pub tension_max_n: f64,
    /// Start with the integrator set so that the first command holds the end-effector's
    /// weight (false: the paper's start from a zero integrator, whose first commands ask
    /// cables to push).
    pub bumpless_start: bool,
    /// Seconds the way back to the path takes after the brakes held the end-effector or the
    /// controller started into a running plant (see `cdpr_model::rejoin`; 0: step back onto it).
    pub rejoin_s: f64,
}

impl Default for ControllerSection {
    fn default() -> Self {
        Self {
            kind: ControllerKind::RobustFuzzyPid,
            model_mass_kg: 5.0,
            model_gravity_m_s2: 9.81,
            tension: TensionName::Feasible,
            tension_min_n: 1.0,
            tension_max_n: 150.0,
            bumpless_start: true,
            rejoin_s: 1.0,
        }
    }
}

/// The `[gains]` section: the (robust) fuzzy PID's gains, per axis x, y, z.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct GainsSection {
    pub kp: [f64; 3],
    pub ki: [f64; 3],
    pub kd: [f64; 3],
    pub ko: [f64; 3],
    pub c: [f64; 3],
    pub ks: [f64; 3],
}

impl From<Gains> for GainsSection {
    fn from(g: Gains) -> Self {
        Self {
            kp: g.kp.into(),
            ki: g.ki.into(),
            kd: g.kd.into(),
            ko: g.ko.into(),
            c: g.c.into(),
            ks: g.ks.into(),
        }
    }
}

impl Default for GainsSection {
    fn default() -> Self {
        Gains::paper().into()
    }
}

/// The `[pid]` section: gains of the PID baseline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct PidSection {
    pub kp: [f64; 3],
    pub ki: [f64; 3],
    pub kd: [f64; 3],
}

impl Default for PidSection {
    fn default() -> Self {
        let g = PidGains::default();
        Self {
            kp: g.kp.into(),
            ki: g.ki.into(),
            kd: g.kd.into(),
        }
    }
}

/// The `[fuzzy]` section: memberships, singletons and the rule table by label.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct FuzzySection {
    pub means: [f64; SETS],
    pub sigma: f64,
    pub singletons: [f64; SETS],
    /// Rows: error set NL..PL; columns: error-rate set NL..PL; entries: output labels.
    pub rules: [[String; SETS]; SETS],
}

impl Default for FuzzySection {
    fn default() -> Self {
        let p = FuzzySpec::paper();
        Self {
            means: p.means,
            sigma: p.sigma,
            singletons: p.singletons,
            rules: p.rules.map(|row| row.map(|r| LABELS[r].to_string())),
        }
    }
}

/// `realism.setting`: the preset the `[realism]` fields start from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RealismSetting {
    /// The paper's plant: cables push, ideal winches, the true state, no delay.
    Ideal,
    /// Pull-only cables, 0.1 mm encoders with 0.05 mm of noise, 5 ms winch lag at most
    /// 20 kN/s, a one-tick delay (`cdpr_model::realism::Realism::realistic`). The default: a rig's
    /// results should mean something for a real robot.
    #[default]
    Realistic,
}

/// `realism.sensing`: what the controller is shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SensingName {
    /// The true position and velocity.
    Truth,
    /// Cable-length encoders, forward kinematics and a filtered difference.
    Encoders,
}

/// The `[realism]` section: how far the plant and the sensing are from the paper's ideal ones.
/// `setting` picks a preset; each field given overrides it.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RealismSection {
    pub setting: RealismSetting,
    /// Cables only pull: a negative command leaves the cable slack.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pull_only: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sensing: Option<SensingName>,
    /// One encoder count, metres (0: exact lengths).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub encoder_resolution_m: Option<f64>,
    /// Standard deviation of the noise on each measured length, metres.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub length_noise_m: Option<f64>,
    /// Cut-off of the velocity estimate's low-pass, hertz.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub velocity_cutoff_hz: Option<f64>,
    /// Time constant of each winch's tension, seconds (0: none).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub actuator_lag_s: Option<f64>,
    /// Largest rate of change of a winch's tension, N/s (inf: none).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tension_rate_n_s: Option<f64>,
    /// Ticks from a state to the application of the tension computed from it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub delay_ticks: Option<u32>,
    /// The plant's mass over `plant.mass-kg` (a payload the controller's model does not know).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub payload_factor: Option<f64>,
    /// Seed of the sensor noise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
}

impl RealismSection {
    /// The checked realism.
    pub fn validate(&self) -> Result<Realism, ConfigError> {
        let mut r = match self.setting {
            RealismSetting::Ideal => Realism::IDEAL,
            RealismSetting::Realistic => Realism::realistic(),
        };
        let (mut resolution_m, mut noise_m, mut cutoff_hz) = match r.sensing {
            Sensing::Encoders {
                resolution_m,
                noise_m,
                velocity_cutoff_hz,
            } => (resolution_m, noise_m, velocity_cutoff_hz),
            Sensing::Truth => (1e-4, 0.0, cdpr_model::sensing::DEFAULT_VELOCITY_CUTOFF_HZ),
        };
        let mut encoders = matches!(r.sensing, Sensing::Encoders { .. });
        if let Some(v) = self.pull_only {
            r.pull_only = v;
        }
        if let Some(v) = self.sensing {
            encoders = v == SensingName::Encoders;
        }
        if let Some(v) = self.encoder_resolution_m {
            resolution_m = non_negative("realism.encoder-resolution-m", v)?;
        }
        if let Some(v) = self.length_noise_m {
            noise_m = non_negative("realism.length-noise-m", v)?;
        }
        if let Some(v) = self.velocity_cutoff_hz {
            cutoff_hz = positive("realism.velocity-cutoff-hz", v)?;
        }
        r.sensing = if encoders {
            Sensing::Encoders {
                resolution_m,
                noise_m,
                velocity_cutoff_hz: cutoff_hz,
            }
        } else {
            Sensing::Truth
        };
        if let Some(v) = self.actuator_lag_s {
            r.actuator_lag_s = non_negative("realism.actuator-lag-s", v)?;
        }
        if let Some(v) = self.tension_rate_n_s {
            if v.is_nan() || v <= 0.0 {
                return Err(ConfigError::invalid(
                    "realism.tension-rate-n-s",
                    v,
                    "must be positive (inf: no limit)",
                ));
            }
            r.tension_rate_n_s = v;
        }
        if let Some(v) = self.delay_ticks {
            if v > MAX_DELAY_TICKS {
                return Err(ConfigError::invalid(
                    "realism.delay-ticks",
                    v,
                    format!("must be at most {MAX_DELAY_TICKS}"),
                ));
            }
            r.delay_ticks = v;
        }
        if let Some(v) = self.payload_factor {
            r.payload_factor = positive("realism.payload-factor", v)?;
        }
        if let Some(v) = self.seed {
            r.seed = v;
        }
        Ok(r)
    }
}

pub use cdpr_model::safety::{LatePlant, NegativeTensions};

/// The `[rig]` section: how the processes run (the period is `simulation.dt-s`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RigSection {
    /// Instance name: every iceoryx2 service of this rig is named `cdpr/<name>/...`.
    pub name: String,
    /// Sensor-to-actuator budget: a tension arriving later than this after its tick is a miss.
    pub budget_us: f64,
    /// Time the plant waits for its peers before the first tick, seconds.
    pub startup_timeout_s: f64,
    /// In lockstep mode, how long the plant waits for a tension before giving up, seconds.
    pub lockstep_timeout_s: f64,
    /// The controller busy-polls for state instead of sleeping on an event.
    pub busy_poll: bool,
    /// The plant sleeps until this long before each tick and busy-waits the rest, so the
    /// kernel's timer lateness (hundreds of microseconds on a VM) does not delay the tick.
    /// 0: a plain absolute sleep.
    pub spin_us: f64,
    /// CPUs to pin the plant and the controller to (-1: not pinned).
    pub plant_cpu: i32,
    pub controller_cpu: i32,
    /// SCHED_FIFO priority for plant and controller (0: normal scheduling).
    pub fifo_priority: i32,
    /// Lock the processes' memory (mlockall).
    pub lock_memory: bool,
    /// The plant's watchdog: this long without a valid tension puts it in the safe state
    /// (winch brakes: cable lengths held), milliseconds of simulated time.
    pub watchdog_ms: f64,
    /// Consecutive valid tensions that release the safe state.
    pub recovery_ticks: u32,
    /// Tensions above this are refused by the plant, newtons.
    pub max_tension_n: f64,
    /// What the plant does with a negative commanded tension.
    pub negative_tensions: NegativeTensions,
    /// What a tick does when the plant itself is late for it.
    pub late_plant: LatePlant,
}

impl Default for RigSection {
    fn default() -> Self {
        Self {
            name: "default".into(),
            budget_us: 500.0,
            startup_timeout_s: 10.0,
            lockstep_timeout_s: 5.0,
            busy_poll: false,
            spin_us: 200.0,
            plant_cpu: -1,
            controller_cpu: -1,
            fifo_priority: 0,
            lock_memory: false,
            watchdog_ms: 20.0,
            recovery_ticks: 10,
            max_tension_n: 1000.0,
            negative_tensions: NegativeTensions::Apply,
            late_plant: LatePlant::Wait,
        }
    }
}

impl RigSection {
    /// The plant's protection settings of this section.
    pub fn safety(&self) -> SafetySettings {
        SafetySettings {
            check_commands: true,
            watchdog_ms: self.watchdog_ms,
            recovery_ticks: self.recovery_ticks,
            max_tension_n: self.max_tension_n,
            negative_tensions: self.negative_tensions,
            late_plant: self.late_plant,
        }
    }

    /// Checks the section's values.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let ok_name = !self.name.is_empty()
            && self.name.len() <= 64
            && self
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
        if !ok_name {
            return Err(ConfigError::invalid(
                "rig.name",
                format!("{:?}", self.name),
                "must be 1-64 characters of a-z, A-Z, 0-9, - and _",
            ));
        }
        positive("rig.budget-us", self.budget_us)?;
        non_negative("rig.spin-us", self.spin_us)?;
        positive("rig.watchdog-ms", self.watchdog_ms)?;
        positive("rig.max-tension-n", self.max_tension_n)?;
        if self.recovery_ticks == 0 {
            return Err(ConfigError::invalid("rig.recovery-ticks", 0, "must be at least 1"));
        }
        positive("rig.startup-timeout-s", self.startup_timeout_s)?;
        positive("rig.lockstep-timeout-s", self.lockstep_timeout_s)?;
        for (field, cpu) in [
            ("rig.plant-cpu", self.plant_cpu),
            ("rig.controller-cpu", self.controller_cpu),
        ] {
            if !(-1..=1023).contains(&cpu) {
                return Err(ConfigError::invalid(
                    field,
                    cpu,
                    "must be -1 (not pinned) or a CPU number",
                ));
            }
        }
        if !(0..=99).contains(&self.fifo_priority) {
            return Err(ConfigError::invalid(
                "rig.fifo-priority",
                self.fifo_priority,
                "must be 0 (off) to 99",
            ));
        }
        Ok(())
    }
}

/// A whole configuration file as read, before validation. Its defaults are the realistic
/// setting; [`ConfigFile::paper`] is the paper's own setup.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct ConfigFile {
    pub robot: RobotSection,
    pub plant: PlantSection,
    pub simulation: SimulationSection,
    pub trajectory: TrajectorySection,
    pub initial_state: InitialStateSection,
    pub disturbance: DisturbanceSection,
    pub controller: ControllerSection,
    pub gains: GainsSection,
    pub pid: PidSection,
    pub fuzzy: FuzzySection,
    pub realism: RealismSection,
    pub rig: RigSection,
}

/// A gains file: any of the six gain vectors; the rest come from the configuration.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct GainsFile {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kp: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ki: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kd: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ko: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub c: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ks: Option<[f64; 3]>,
}

impl GainsFile {
    /// A file holding all six vectors of `g`.
    pub fn from_gains(g: &Gains) -> Self {
        Self {
            kp: Some(g.kp.into()),
            ki: Some(g.ki.into()),
            kd: Some(g.kd.into()),
            ko: Some(g.ko.into()),
            c: Some(g.c.into()),
            ks: Some(g.ks.into()),
        }
    }

    /// Reads a gains file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        parse_file(path)
    }

    /// Parses gains from TOML text; `origin` names it in messages.
    pub fn from_toml_str(text: &str, origin: &Path) -> Result<Self, ConfigError> {
        parse_str(text, origin)
    }

    /// TOML text for this file.
    pub fn to_toml(&self) -> String {
        // Serialising plain optional float arrays cannot fail.
        toml::to_string(self).unwrap_or_default()
    }

    /// `section` with this file's vectors put over it.
    pub fn apply(&self, section: &mut GainsSection) {
        let pairs = [
            (&self.kp, &mut section.kp),
            (&self.ki, &mut section.ki),
            (&self.kd, &mut section.kd),
            (&self.ko, &mut section.ko),
            (&self.c, &mut section.c),
            (&self.ks, &mut section.ks),
        ];
        for (src, dst) in pairs {
            if let Some(v) = src {
                *dst = *v;
            }
        }
    }

    /// The gains, validated, with missing vectors taken from `base`.
    pub fn resolve(&self, base: &Gains) -> Result<Gains, ConfigError> {
        let mut s = GainsSection::from(*base);
        self.apply(&mut s);
        validate_gains(&s, "")
    }
}

fn parse_str<T: for<'de> Deserialize<'de>>(text: &str, origin: &Path) -> Result<T, ConfigError> {
    toml::from_str(text).map_err(|e| ConfigError::Parse {
        path: origin.to_path_buf(),
        message: e.to_string().trim_end().to_string(),
    })
}

fn parse_file<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    parse_str(&text, path)
}

impl ConfigFile {
    /// The paper's own setup: its ideal plant (cables that push, the true state, no delay),
    /// the pseudo-inverse distribution, the start from a zero integrator and no planned way
    /// back after a brake (the paper has none); everything else as the defaults (the paper's
    /// values).
    pub fn paper() -> Self {
        let mut file = Self::default();
        file.realism.setting = RealismSetting::Ideal;
        file.controller.tension = TensionName::PseudoInverse;
        file.controller.bumpless_start = false;
        file.controller.rejoin_s = 0.0;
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

    /// The configuration as TOML (the defaults, printed, document every key).
    pub fn to_toml(&self) -> String {
        // Plain numbers, strings and arrays: serialising cannot fail.
        toml::to_string_pretty(self).unwrap_or_default()
    }

    /// Checks every field and builds the scenario.
    pub fn validate(&self) -> Result<Scenario, ConfigError> {
        let mut anchors = [Vec3::zeros(); 4];
        for (i, a) in self.robot.anchors_m.iter().enumerate() {
            anchors[i] = vec3_finite(&format!("robot.anchors-m[{i}]"), a)?;
        }
        for i in 0..4 {
            for j in i + 1..4 {
                if (anchors[i] - anchors[j]).norm() < 1e-6 {
                    return Err(ConfigError::invalid(
                        format!("robot.anchors-m[{j}]"),
                        fmt3(&self.robot.anchors_m[j]),
                        format!("coincides with anchor {i}"),
                    ));
                }
            }
        }
        let frame = Frame { anchors_m: anchors };

        let p = &self.plant;
        let plant = PlantParams {
            mass_kg: positive("plant.mass-kg", p.mass_kg)?,
            gravity_m_s2: non_negative("plant.gravity-m-s2", p.gravity_m_s2)?,
            viscous_n_s_m: vec3_non_negative("plant.viscous-n-s-m", &p.viscous_n_s_m)?,
            coulomb_n: vec3_non_negative("plant.coulomb-n", &p.coulomb_n)?,
        };
        if !(1..=1000).contains(&p.substeps) {
            return Err(ConfigError::invalid(
                "plant.substeps",
                p.substeps,
                "must be between 1 and 1000",
            ));
        }
        let integrator = match p.integrator {
            IntegratorName::SemiImplicitEuler => Integrator::SemiImplicitEuler,
            IntegratorName::Rk4 => Integrator::Rk4,
        };

        let s = &self.simulation;
        let dt_s = positive("simulation.dt-s", s.dt_s)?;
        if dt_s > 0.1 {
            return Err(ConfigError::invalid("simulation.dt-s", dt_s, "must be at most 0.1 s"));
        }
        let duration_s = positive("simulation.duration-s", s.duration_s)?;
        let steps = (duration_s / dt_s).round();
        if !(1.0..=1e9).contains(&steps) {
            return Err(ConfigError::invalid(
                "simulation.duration-s",
                duration_s,
                format!("gives {steps} steps of {dt_s} s; must be 1 to 1e9"),
            ));
        }
        let divergence_limit_m = positive("simulation.divergence-limit-m", s.divergence_limit_m)?;

        let trajectory = self.trajectory.validate()?;
        let initial = State {
            position_m: vec3_finite("initial-state.position-m", &self.initial_state.position_m)?,
            velocity_m_s: vec3_finite("initial-state.velocity-m-s", &self.initial_state.velocity_m_s)?,
        };
        let j = frame.jacobian(&initial.position_m);
        if j.and_then(|j| tension::pseudo_inverse(&j, &Vec3::zeros())).is_none() {
            return Err(ConfigError::invalid(
                "initial-state.position-m",
                fmt3(&self.initial_state.position_m),
                "lies on an anchor or in the anchor plane",
            ));
        }

        let d = &self.disturbance;
        let disturbance = match d.kind {
            DisturbanceKind::None => Disturbance::None,
            DisturbanceKind::Sinusoid => Disturbance::Sinusoid {
                amplitude_n: vec3_finite("disturbance.amplitude-n", &d.amplitude_n)?,
                omega_rad_s: finite("disturbance.omega-rad-s", d.omega_rad_s)?,
                start_s: non_negative("disturbance.start-s", d.start_s)?,
            },
        };

        let c = &self.controller;
        let model_mass_kg = positive("controller.model-mass-kg", c.model_mass_kg)?;
        let model_gravity_m_s2 = non_negative("controller.model-gravity-m-s2", c.model_gravity_m_s2)?;
        let fuzzy = FuzzySystem::new(&self.fuzzy.validate()?);
        let gains = validate_gains(&self.gains, "gains.")?;
        let controller = match c.kind {
            ControllerKind::FuzzyPid => ControllerSpec::FuzzyPid { gains, fuzzy },
            ControllerKind::RobustFuzzyPid => ControllerSpec::RobustFuzzyPid {
                gains,
                fuzzy,
                model_mass_kg,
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
        let tension = match c.tension {
            TensionName::PseudoInverse => TensionMethod::PseudoInverse,
            TensionName::Feasible | TensionName::FeasibleMidpoint => {
                let min_n = non_negative("controller.tension-min-n", c.tension_min_n)?;
                let max_n = positive("controller.tension-max-n", c.tension_max_n)?;
                if max_n <= min_n {
                    return Err(ConfigError::invalid(
                        "controller.tension-max-n",
                        max_n,
                        "must be above controller.tension-min-n",
                    ));
                }
                if c.tension == TensionName::Feasible {
                    TensionMethod::Feasible { min_n, max_n }
                } else {
                    TensionMethod::FeasibleMidpoint { min_n, max_n }
                }
            }
        };
        self.rig.validate()?;
        if self.rig.spin_us >= dt_s * 1e6 {
            return Err(ConfigError::invalid(
                "rig.spin-us",
                self.rig.spin_us,
                format!("must be shorter than the period (simulation.dt-s = {} us)", dt_s * 1e6),
            ));
        }

        Ok(Scenario {
            frame,
            plant,
            integrator,
            plant_substeps: p.substeps,
            dt_s,
            steps: steps as u64,
            trajectory,
            initial,
            disturbance,
            controller,
            tension,
            divergence_limit_m,
            bumpless_start: c.bumpless_start,
            rejoin_s: non_negative("controller.rejoin-s", c.rejoin_s)?,
            realism: self.realism.validate()?,
            tension_max_n: positive("controller.tension-max-n", c.tension_max_n)?,
        })
    }
}

impl TrajectorySection {
    fn validate(&self) -> Result<Trajectory, ConfigError> {
        Ok(match self.kind {
            TrajectoryKind::Circle => Trajectory::Circle {
                centre_m: vec3_finite("trajectory.centre-m", &self.centre_m)?,
                radius_m: non_negative("trajectory.radius-m", self.radius_m)?,
                period_s: positive("trajectory.period-s", self.period_s)?,
            },
            TrajectoryKind::Helix => Trajectory::Helix {
                centre_m: vec3_finite("trajectory.centre-m", &self.centre_m)?,
                radius_m: non_negative("trajectory.radius-m", self.radius_m)?,
                period_s: positive("trajectory.period-s", self.period_s)?,
                rise_m_s: finite("trajectory.rise-m-s", self.rise_m_s)?,
            },
            TrajectoryKind::PointToPoint => Trajectory::PointToPoint {
                from_m: vec3_finite("trajectory.from-m", &self.from_m)?,
                to_m: vec3_finite("trajectory.to-m", &self.to_m)?,
                duration_s: positive("trajectory.move-duration-s", self.move_duration_s)?,
            },
        })
    }
}

impl FuzzySection {
    fn validate(&self) -> Result<FuzzySpec, ConfigError> {
        for (i, &m) in self.means.iter().enumerate() {
            finite(&format!("fuzzy.means[{i}]"), m)?;
            if i > 0 && m <= self.means[i - 1] {
                return Err(ConfigError::invalid(
                    format!("fuzzy.means[{i}]"),
                    m,
                    "means must increase from NL to PL",
                ));
            }
        }
        let sigma = positive("fuzzy.sigma", self.sigma)?;
        if sigma < 1e-3 {
            return Err(ConfigError::invalid(
                "fuzzy.sigma",
                sigma,
                "must be at least 0.001 (memberships underflow)",
            ));
        }
        for (i, &s) in self.singletons.iter().enumerate() {
            finite(&format!("fuzzy.singletons[{i}]"), s)?;
        }
        let mut rules = [[0; SETS]; SETS];
        for (i, row) in self.rules.iter().enumerate() {
            for (j, label) in row.iter().enumerate() {
                rules[i][j] = LABELS.iter().position(|l| l == label).ok_or_else(|| {
                    ConfigError::invalid(
                        format!("fuzzy.rules[{i}][{j}]"),
                        format!("{label:?}"),
                        format!("must be one of {}", LABELS.join(", ")),
                    )
                })?;
            }
        }
        Ok(FuzzySpec {
            means: self.means,
            sigma,
            singletons: self.singletons,
            rules,
        })
    }
}

/// Checks the six gain vectors (finite, not negative); `prefix` goes before field names.
pub fn validate_gains(s: &GainsSection, prefix: &str) -> Result<Gains, ConfigError> {
    let v = |name: &str, a: &[f64; 3]| vec3_non_negative(&format!("{prefix}{name}"), a);
    Ok(Gains {
        kp: v("kp", &s.kp)?,
        ki: v("ki", &s.ki)?,
        kd: v("kd", &s.kd)?,
        ko: v("ko", &s.ko)?,
        c: v("c", &s.c)?,
        ks: v("ks", &s.ks)?,
    })
}

fn fmt3(a: &[f64; 3]) -> String {
    format!("[{}, {}, {}]", a[0], a[1], a[2])
}

fn finite(field: &str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(ConfigError::invalid(field, v, "must be a finite number"))
    }
}

fn positive(field: &str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(ConfigError::invalid(field, v, "must be positive and finite"))
    }
}

fn non_negative(field: &str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(ConfigError::invalid(field, v, "must be zero or positive, and finite"))
    }
}

fn vec3_with(field: &str, a: &[f64; 3], check: fn(&str, f64) -> Result<f64, ConfigError>) -> Result<Vec3, ConfigError> {
    for (i, &x) in a.iter().enumerate() {
        check(&format!("{field}[{i}]"), x)?;
    }
    Ok(Vec3::from(*a))
}

fn vec3_finite(field: &str, a: &[f64; 3]) -> Result<Vec3, ConfigError> {
    vec3_with(field, a, finite)
}

fn vec3_non_negative(field: &str, a: &[f64; 3]) -> Result<Vec3, ConfigError> {
    vec3_with(field, a, non_negative)
}

/// The scenario of a configuration file (the defaults without one) with a gains file
/// (if any) put over its `[gains]`: what every process loads from `--config` and `--gains`.
pub fn load_scenario(config: Option<&Path>, gains: Option<&Path>) -> Result<Scenario, ConfigError> {
    Ok(load(config, gains)?.0)
}

/// [`load_scenario`] and the validated `[rig]` section of the same file.
pub fn load(config: Option<&Path>, gains: Option<&Path>) -> Result<(Scenario, RigSection), ConfigError> {
    let mut file = match config {
        Some(path) => ConfigFile::load(path)?,
        None => ConfigFile::default(),
    };
    if let Some(path) = gains {
        let g = GainsFile::load(path)?;
        g.apply(&mut file.gains);
        // Name the gains file in the message when its values are the bad ones.
        validate_gains(&file.gains, "gains.").map_err(|e| match e {
            ConfigError::Invalid { field, value, problem } => ConfigError::Invalid {
                field: format!("{} ({field})", path.display()),
                value,
                problem,
            },
            other => other,
        })?;
    }
    Ok((file.validate()?, file.rig))
}

#[cfg(test)]
mod tests {
    use super::*;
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
    fn the_tension_distribution_is_named_in_the_controller_section() {
        let bounds = |text: &str| validate(text).expect("valid").tension;
        assert_eq!(
            bounds(""),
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
    fn an_empty_file_is_the_paper_setup() {
        let s = validate("").expect("defaults are valid");
        assert_eq!(s.steps, 20_000);
        assert_eq!(
            s.controller,
            ControllerSpec::RobustFuzzyPid {
                gains: Gains::paper(),
                fuzzy: FuzzySystem::default(),
                model_mass_kg: 5.0
            }
        );
        assert_eq!(s.disturbance, Disturbance::paper());
        assert_eq!(s.trajectory, Trajectory::paper());
        assert_eq!(s.initial, State::at_rest(Vec3::new(2.6, 2.0, 1.5)));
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
        let text = ConfigFile::default().to_toml();
        assert_eq!(
            ConfigFile::from_toml_str(&text, Path::new("x")).expect("parses"),
            ConfigFile::default()
        );
    }

    #[test]
    fn a_gains_file_overrides_only_what_it_names() {
        let g = GainsFile::from_toml_str("ks = [5.0, 5.0, 5.0]\n", Path::new("g.toml")).expect("parses");
        let resolved = g.resolve(&Gains::paper()).expect("valid");
        assert_eq!(resolved.ks, Vec3::repeat(5.0));
        assert_eq!(resolved.kp, Gains::paper().kp);
    }

    #[test]
    fn a_gains_file_round_trips() {
        let g = GainsFile::from_gains(&Gains::paper());
        let back = GainsFile::from_toml_str(&g.to_toml(), Path::new("g.toml")).expect("parses");
        assert_eq!(back.resolve(&Gains::default()).expect("valid"), Gains::paper());
    }
}
