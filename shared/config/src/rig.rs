//! The `[rig]` section: how the processes run, and the plant's protection.

use crate::check::*;
use cdpr_model::safety::SafetySettings;
use serde::{Deserialize, Serialize};

pub use cdpr_model::safety::NegativeTensions;

/// `rig.late-plant`: what a tick does when the plant itself publishes it past the budget
/// (the machine stalled the simulated world; on hardware this cannot happen).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LatePlant {
    /// The tick waits for its own tension for one budget from its publication and applies it:
    /// the simulated world pauses with the stall and the loop stays closed. The tick still
    /// counts as a deadline miss (the plant's wake-up), measured from its schedule.
    Wait,
    /// The tick holds the last tension like any miss (the design's step 3 taken literally): the
    /// world runs open-loop through the stall. Such ticks do not count towards the watchdog.
    Hold,
}

/// `rig.wait`: how the plant and the controller wait for each other's samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Wait {
    /// Sleep on the sender's notification (an iceoryx2 event): no CPU while waiting, the
    /// kernel's wake-up in every hand-over.
    Event,
    /// Poll the subscriber for `rig.poll-us` where the sample is due (the controller: around
    /// the next tick's schedule, asleep on the event until then; the plant: from its state's
    /// sending on), then fall back to the event. Never unbounded: the recorder, disturbance-proc
    /// and the kernel keep their time on two CPUs.
    Spin,
}

/// The `[rig]` section: how the processes run (the period is `simulation.dt-s`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RigSection {
    /// Instance name: every iceoryx2 service of this rig is named `cdpr/<name>/...`.
    pub name: String,
    /// Sensor-to-actuator budget: a tension arriving later than this after its tick is a miss,
    /// microseconds. Not set: half the period (500 us at 1 kHz, 250 us at 2 kHz).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub budget_us: Option<f64>,
    /// Time the plant waits for its peers before the first tick, seconds.
    pub startup_timeout_s: f64,
    /// In lockstep mode, how long the plant waits for a tension before giving up, seconds.
    pub lockstep_timeout_s: f64,
    /// How the plant and the controller wait for each other's samples.
    pub wait: Wait,
    /// With `wait = "spin"`: how long a side polls for a sample before it falls back to the
    /// event, microseconds (the controller polls this long either side of the state's due time).
    /// Not set: a tenth of the period (100 us at 1 kHz).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub poll_us: Option<f64>,
    /// The plant sleeps until this long before each tick and busy-waits the rest, so the
    /// kernel's timer lateness (hundreds of microseconds on a VM) does not delay the tick,
    /// microseconds. 0: a plain absolute sleep. Not set: a fifth of the period (200 us at 1 kHz).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spin_us: Option<f64>,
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
            budget_us: None,
            startup_timeout_s: 10.0,
            lockstep_timeout_s: 5.0,
            wait: Wait::Event,
            poll_us: None,
            spin_us: None,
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
    /// `rig.budget-us` at the control period `dt_s`: as set, or half the period.
    pub fn budget_us(&self, dt_s: f64) -> f64 {
        self.budget_us.unwrap_or(dt_s * 0.5e6)
    }

    /// `rig.spin-us` at the control period `dt_s`: as set, or a fifth of the period.
    pub fn spin_us(&self, dt_s: f64) -> f64 {
        self.spin_us.unwrap_or(dt_s * 0.2e6)
    }

    /// `rig.poll-us` at the control period `dt_s`: as set, or a tenth of the period.
    pub fn poll_us(&self, dt_s: f64) -> f64 {
        self.poll_us.unwrap_or(dt_s * 0.1e6)
    }

    /// The plant's protection settings of this section.
    pub fn safety(&self) -> SafetySettings {
        SafetySettings {
            check_commands: true,
            watchdog_ms: self.watchdog_ms,
            recovery_ticks: self.recovery_ticks,
            max_tension_n: self.max_tension_n,
            negative_tensions: self.negative_tensions,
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
        if let Some(b) = self.budget_us {
            positive("rig.budget-us", b)?;
        }
        if let Some(s) = self.spin_us {
            non_negative("rig.spin-us", s)?;
        }
        if let Some(p) = self.poll_us {
            positive("rig.poll-us", p)?;
        }
        if self.wait == Wait::Spin && self.plant_cpu >= 0 && self.plant_cpu == self.controller_cpu {
            return Err(ConfigError::invalid(
                "rig.wait",
                "\"spin\"",
                format!(
                    "cannot poll with the plant and the controller pinned to the same CPU (rig.plant-cpu = rig.controller-cpu = {}): each would poll while the other needs the CPU; pin them apart, or use wait = \"event\"",
                    self.plant_cpu
                ),
            ));
        }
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

    /// [`RigSection::validate`], and the budget, the spin before each tick and a polling
    /// window shorter than the control period `dt_s` (`simulation.dt-s`). Those left unset
    /// are shares of the period, and fit whatever it is.
    pub(crate) fn validate_within_period(&self, dt_s: f64) -> Result<(), ConfigError> {
        self.validate()?;
        let (poll_us, budget_us, spin_us) = (self.poll_us(dt_s), self.budget_us(dt_s), self.spin_us(dt_s));
        if self.wait == Wait::Spin && 2.0 * poll_us >= dt_s * 1e6 {
            return Err(ConfigError::invalid(
                "rig.poll-us",
                poll_us,
                format!(
                    "with wait = \"spin\", twice it (the controller's window) must be shorter than the period (simulation.dt-s = {} us)",
                    dt_s * 1e6
                ),
            ));
        }
        if budget_us >= dt_s * 1e6 {
            return Err(ConfigError::invalid(
                "rig.budget-us",
                budget_us,
                format!(
                    "must be shorter than the period (simulation.dt-s = {} us): a tension is due before the next tick (half the period is the usual budget: {} us)",
                    dt_s * 1e6,
                    dt_s * 0.5e6
                ),
            ));
        }
        if spin_us >= dt_s * 1e6 {
            return Err(ConfigError::invalid(
                "rig.spin-us",
                spin_us,
                format!("must be shorter than the period (simulation.dt-s = {} us)", dt_s * 1e6),
            ));
        }
        Ok(())
    }
}
