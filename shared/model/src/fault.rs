//! Faults injected into the rig on purpose, each active from `start_s` for `duration_s`
//! (simulated time): forces on the end-effector, a payload change, faults of the state the
//! controller sees, of the tension link and of the actuators. disturbance-proc defines a
//! schedule (from its command line or a TOML scenario file) and publishes it; plant-proc
//! applies it tick by tick, so lockstep runs with faults stay deterministic (noise and drops
//! come from a seeded generator).
//!
//! A scenario file:
//! ```toml
//! seed = 7
//! [[fault]]
//! kind = "drop"          # tension samples lost with a probability
//! start-s = 2.0
//! duration-s = 5.0
//! probability = 0.05
//! ```
//! Kinds and their parameters: `sinusoid` (amplitude-n = [x, y, z], omega-rad-s), `step`
//! (force-n), `impulse` (force-n; usually a short duration), `payload` (factor: the simulated
//! mass is multiplied, the controller's model is not), `noise` (sigma-m: Gaussian noise on the
//! position the controller sees), `bias` (bias-m), `stuck` (the state the controller sees
//! freezes at the fault's start), `nan` (the state the controller sees is NaN), `drop`
//! (probability), `delay` (ticks: tension samples applied that many ticks late), `slack`
//! (cable: 0-3; its tension is zero), `limit` (cable, max-n: its tension is capped).

use crate::Vec3;
use serde::Deserialize;

/// At most this many faults in one schedule (the sample that carries them is fixed-size).
pub const MAX_FAULTS: usize = 16;

/// What a fault does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultKind {
    Sinusoid { amplitude_n: Vec3, omega_rad_s: f64 },
    Step { force_n: Vec3 },
    Impulse { force_n: Vec3 },
    Payload { factor: f64 },
    Noise { sigma_m: f64 },
    Bias { bias_m: Vec3 },
    Stuck,
    Nan,
    Drop { probability: f64 },
    Delay { ticks: u32 },
    Slack { cable: usize },
    Limit { cable: usize, max_n: f64 },
}

/// One timed fault.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    pub kind: FaultKind,
    pub start_s: f64,
    /// `f64::INFINITY`: until the run ends.
    pub duration_s: f64,
}

impl Fault {
    /// Whether the fault acts at simulated time `t_s`.
    #[inline]
    pub fn active(&self, t_s: f64) -> bool {
        t_s >= self.start_s && t_s < self.start_s + self.duration_s
    }
}

/// A seeded list of faults.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Schedule {
    pub seed: u64,
    pub faults: Vec<Fault>,
}

/// A scenario file or fault definition that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FaultError {
    #[error("{origin}: {message}")]
    Parse { origin: String, message: String },
    #[error("{origin}: fault[{index}].{field} = {value}: {problem}")]
    Invalid {
        origin: String,
        index: usize,
        field: &'static str,
        value: String,
        problem: String,
    },
    #[error("{origin}: {count} faults; at most {MAX_FAULTS} fit in one schedule")]
    TooMany { origin: String, count: usize },
}

/// A scenario file as read (`cdpr_config` parses it), before validation.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct ScheduleSpec {
    #[serde(default)]
    pub seed: u64,
    #[serde(default)]
    pub fault: Vec<FileFault>,
}

/// One `[[fault]]` of a scenario file as read, before validation.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct FileFault {
    kind: String,
    start_s: f64,
    duration_s: Option<f64>,
    amplitude_n: Option<[f64; 3]>,
    omega_rad_s: Option<f64>,
    force_n: Option<[f64; 3]>,
    factor: Option<f64>,
    sigma_m: Option<f64>,
    bias_m: Option<[f64; 3]>,
    probability: Option<f64>,
    ticks: Option<u32>,
    cable: Option<i64>,
    max_n: Option<f64>,
}

/// The kinds a file may name.
pub const KINDS: [&str; 12] = [
    "sinusoid", "step", "impulse", "payload", "noise", "bias", "stuck", "nan", "drop", "delay", "slack", "limit",
];

impl FaultKind {
    /// Its name's index in [`KINDS`].
    pub fn index(&self) -> usize {
        match self {
            FaultKind::Sinusoid { .. } => 0,
            FaultKind::Step { .. } => 1,
            FaultKind::Impulse { .. } => 2,
            FaultKind::Payload { .. } => 3,
            FaultKind::Noise { .. } => 4,
            FaultKind::Bias { .. } => 5,
            FaultKind::Stuck => 6,
            FaultKind::Nan => 7,
            FaultKind::Drop { .. } => 8,
            FaultKind::Delay { .. } => 9,
            FaultKind::Slack { .. } => 10,
            FaultKind::Limit { .. } => 11,
        }
    }
}

impl ScheduleSpec {
    /// The schedule this file describes, validated; `origin` names it in messages.
    pub fn validate(&self, origin: &str) -> Result<Schedule, FaultError> {
        if self.fault.len() > MAX_FAULTS {
            return Err(FaultError::TooMany {
                origin: origin.into(),
                count: self.fault.len(),
            });
        }
        let faults = self
            .fault
            .iter()
            .enumerate()
            .map(|(i, f)| f.validate(origin, i))
            .collect::<Result<_, _>>()?;
        Ok(Schedule {
            seed: self.seed,
            faults,
        })
    }
}

impl FileFault {
    fn validate(&self, origin: &str, index: usize) -> Result<Fault, FaultError> {
        self.validate_as(&self.kind, origin, index)
    }

    /// The fault of kind `kind` with this file fault's values (the kind passed apart, so a
    /// sample's fault is checked without building a `String`).
    fn validate_as(&self, kind: &str, origin: &str, index: usize) -> Result<Fault, FaultError> {
        let invalid = |field: &'static str, value: String, problem: &str| FaultError::Invalid {
            origin: origin.into(),
            index,
            field,
            value,
            problem: problem.into(),
        };
        let need = |field: &'static str, v: Option<f64>| -> Result<f64, FaultError> {
            match v {
                Some(x) if x.is_finite() => Ok(x),
                Some(x) => Err(invalid(field, x.to_string(), "must be finite")),
                None => Err(invalid(field, "missing".into(), &format!("needed by kind {kind:?}"))),
            }
        };
        let need3 = |field: &'static str, v: Option<[f64; 3]>| -> Result<Vec3, FaultError> {
            match v {
                Some(a) if a.iter().all(|x| x.is_finite()) => Ok(Vec3::from(a)),
                Some(a) => Err(invalid(field, format!("{a:?}"), "must be three finite numbers")),
                None => Err(invalid(field, "missing".into(), &format!("needed by kind {kind:?}"))),
            }
        };
        let cable = || -> Result<usize, FaultError> {
            match self.cable {
                Some(c @ 0..=3) => Ok(c as usize),
                Some(c) => Err(invalid("cable", c.to_string(), "must be 0, 1, 2 or 3")),
                None => Err(invalid("cable", "missing".into(), &format!("needed by kind {kind:?}"))),
            }
        };
        if !(self.start_s.is_finite() && self.start_s >= 0.0) {
            return Err(invalid("start-s", self.start_s.to_string(), "must be zero or positive"));
        }
        let duration_s = match self.duration_s {
            None => f64::INFINITY,
            Some(d) if d > 0.0 && !d.is_nan() => d,
            Some(d) => return Err(invalid("duration-s", d.to_string(), "must be positive")),
        };
        let kind = match kind {
            "sinusoid" => FaultKind::Sinusoid {
                amplitude_n: need3("amplitude-n", self.amplitude_n)?,
                omega_rad_s: need("omega-rad-s", self.omega_rad_s)?,
            },
            "step" => FaultKind::Step {
                force_n: need3("force-n", self.force_n)?,
            },
            "impulse" => FaultKind::Impulse {
                force_n: need3("force-n", self.force_n)?,
            },
            "payload" => {
                let factor = need("factor", self.factor)?;
                if !(0.1..=10.0).contains(&factor) {
                    return Err(invalid("factor", factor.to_string(), "must be between 0.1 and 10"));
                }
                FaultKind::Payload { factor }
            }
            "noise" => {
                let sigma_m = need("sigma-m", self.sigma_m)?;
                if sigma_m < 0.0 {
                    return Err(invalid("sigma-m", sigma_m.to_string(), "must be zero or positive"));
                }
                FaultKind::Noise { sigma_m }
            }
            "bias" => FaultKind::Bias {
                bias_m: need3("bias-m", self.bias_m)?,
            },
            "stuck" => FaultKind::Stuck,
            "nan" => FaultKind::Nan,
            "drop" => {
                let probability = need("probability", self.probability)?;
                if !(0.0..=1.0).contains(&probability) {
                    return Err(invalid("probability", probability.to_string(), "must be in [0, 1]"));
                }
                FaultKind::Drop { probability }
            }
            "delay" => match self.ticks {
                Some(t @ 1..=DELAY_MAX_TICKS) => FaultKind::Delay { ticks: t },
                Some(t) => return Err(invalid("ticks", t.to_string(), "must be 1 to 32")),
                None => return Err(invalid("ticks", "missing".into(), "needed by kind \"delay\"")),
            },
            "slack" => FaultKind::Slack { cable: cable()? },
            "limit" => {
                let max_n = need("max-n", self.max_n)?;
                if max_n < 0.0 {
                    return Err(invalid("max-n", max_n.to_string(), "must be zero or positive"));
                }
                FaultKind::Limit { cable: cable()?, max_n }
            }
            other => {
                return Err(invalid(
                    "kind",
                    format!("{other:?}"),
                    &format!("unknown; one of {}", KINDS.join(", ")),
                ));
            }
        };
        Ok(Fault {
            kind,
            start_s: self.start_s,
            duration_s,
        })
    }
}

impl Fault {
    /// A fault from a kind's name, its window and its four parameters in the layout of
    /// `rig::samples::FaultSlot`, checked by the rules of a scenario file.
    pub fn from_parts(kind: &str, start_s: f64, duration_s: f64, p: [f64; 4]) -> Result<Fault, FaultError> {
        let v3 = Some([p[0], p[1], p[2]]);
        let int = |x: f64| (x.fract() == 0.0 && x.abs() < 1e6).then_some(x as i64);
        let file = FileFault {
            kind: String::new(),
            start_s,
            // Only +infinity means "until the run ends"; -infinity is refused as any bad value.
            duration_s: (duration_s != f64::INFINITY).then_some(duration_s),
            amplitude_n: v3,
            omega_rad_s: Some(p[3]),
            force_n: v3,
            factor: Some(p[0]),
            sigma_m: Some(p[0]),
            bias_m: v3,
            probability: Some(p[0]),
            ticks: int(p[0]).and_then(|t| u32::try_from(t).ok()),
            cable: int(p[0]),
            max_n: Some(p[1]),
        };
        file.validate_as(kind, "fault sample", 0)
    }
}

/// The longest tension delay a fault may ask for, ticks.
pub const DELAY_MAX_TICKS: u32 = 32;

/// A schedule being applied, tick by tick, without allocating: what plant-proc runs.
#[derive(Debug, Clone)]
pub struct Injector {
    faults: [Option<Fault>; MAX_FAULTS],
    /// Slots up to the last one in use.
    used: usize,
    rng: rand_chacha::ChaCha8Rng,
    /// The state seen when each `stuck` fault began.
    stuck: [Option<(Vec3, Vec3)>; MAX_FAULTS],
}

impl Injector {
    pub fn new(schedule: &Schedule) -> Self {
        let mut faults = [None; MAX_FAULTS];
        for (slot, f) in faults.iter_mut().zip(&schedule.faults) {
            *slot = Some(*f);
        }
        Self::from_slots(schedule.seed, &faults)
    }

    /// An injector for faults held in fixed slots (a definition decoded on the 1 kHz path,
    /// without allocating).
    pub fn from_slots(seed: u64, faults: &[Option<Fault>; MAX_FAULTS]) -> Self {
        Self {
            used: faults.iter().rposition(Option::is_some).map_or(0, |i| i + 1),
            faults: *faults,
            rng: rand::SeedableRng::seed_from_u64(seed),
            stuck: [None; MAX_FAULTS],
        }
    }

    fn active(&self, t_s: f64) -> impl Iterator<Item = (usize, &FaultKind)> {
        self.faults[..self.used]
            .iter()
            .enumerate()
            .filter_map(move |(i, f)| f.as_ref().filter(|f| f.active(t_s)).map(|f| (i, &f.kind)))
    }

    /// Whether any fault acts at `t_s` (at once false without faults: the offline episode's
    /// every tick asks).
    #[inline(always)]
    pub fn any_active(&self, t_s: f64) -> bool {
        self.active(t_s).next().is_some()
    }

    /// The kinds acting at `t_s`: bit i set when a fault of kind [`KINDS`]`[i]` acts.
    pub fn active_kinds(&self, t_s: f64) -> u16 {
        self.active(t_s).fold(0, |mask, (_, kind)| mask | 1 << kind.index())
    }

    /// The force of the force faults at `t_s`, newtons.
    #[inline]
    pub fn force_n(&self, t_s: f64) -> Vec3 {
        let mut f = Vec3::zeros();
        for (i, kind) in self.active(t_s) {
            f += match *kind {
                FaultKind::Sinusoid {
                    amplitude_n,
                    omega_rad_s,
                } => {
                    let start = self.faults[i].map_or(0.0, |f| f.start_s);
                    amplitude_n * (omega_rad_s * (t_s - start)).sin()
                }
                FaultKind::Step { force_n } | FaultKind::Impulse { force_n } => force_n,
                _ => Vec3::zeros(),
            };
        }
        f
    }

    /// The factor on the simulated mass at `t_s`.
    #[inline]
    pub fn mass_factor(&self, t_s: f64) -> f64 {
        self.active(t_s)
            .map(|(_, k)| match k {
                FaultKind::Payload { factor } => *factor,
                _ => 1.0,
            })
            .product()
    }

    /// The position and velocity the controller is shown at `t_s`, given the true ones.
    #[inline]
    pub fn sensed(&mut self, t_s: f64, position_m: Vec3, velocity_m_s: Vec3) -> (Vec3, Vec3) {
        use rand_distr::Distribution;
        let (mut p, mut v) = (position_m, velocity_m_s);
        for i in 0..MAX_FAULTS {
            let Some(f) = self.faults[i] else { continue };
            if !f.active(t_s) {
                if matches!(f.kind, FaultKind::Stuck) {
                    self.stuck[i] = None;
                }
                continue;
            }
            match f.kind {
                FaultKind::Noise { sigma_m } => {
                    if let Ok(n) = rand_distr::Normal::new(0.0, sigma_m) {
                        p += Vec3::new(
                            n.sample(&mut self.rng),
                            n.sample(&mut self.rng),
                            n.sample(&mut self.rng),
                        );
                    }
                }
                FaultKind::Bias { bias_m } => p += bias_m,
                FaultKind::Stuck => (p, v) = *self.stuck[i].get_or_insert((p, v)),
                FaultKind::Nan => (p, v) = (Vec3::repeat(f64::NAN), Vec3::repeat(f64::NAN)),
                _ => {}
            }
        }
        (p, v)
    }

    /// Whether the link loses this tick's tension sample (a seeded draw per tick with a drop
    /// fault active).
    #[inline]
    pub fn drops_tension(&mut self, t_s: f64) -> bool {
        let mut dropped = false;
        for i in 0..MAX_FAULTS {
            if let Some(Fault {
                kind: FaultKind::Drop { probability },
                ..
            }) = self.faults[i].filter(|f| f.active(t_s))
            {
                dropped |= rand::Rng::random::<f64>(&mut self.rng) < probability;
            }
        }
        dropped
    }

    /// How many ticks late the link delivers tension samples at `t_s` (0: on time).
    #[inline]
    pub fn delay_ticks(&self, t_s: f64) -> u32 {
        self.active(t_s)
            .map(|(_, k)| match k {
                FaultKind::Delay { ticks } => *ticks,
                _ => 0,
            })
            .max()
            .unwrap_or(0)
    }

    /// The tensions the winches produce at `t_s` from the commanded ones.
    #[inline]
    pub fn actuated(&self, t_s: f64, tensions_n: crate::Vec4) -> crate::Vec4 {
        let mut t = tensions_n;
        for (_, kind) in self.active(t_s) {
            match *kind {
                FaultKind::Slack { cable } => t[cable] = 0.0,
                FaultKind::Limit { cable, max_n } => t[cable] = t[cable].min(max_n),
                _ => {}
            }
        }
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_kind_knows_its_names_index_and_shows_while_it_acts() {
        for (i, name) in KINDS.iter().enumerate() {
            let fault = Fault::from_parts(name, 1.0, 0.5, [1.0; 4]).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(fault.kind.index(), i, "{name}");
            let injector = one(fault.kind, 1.0, 0.5);
            assert_eq!(injector.active_kinds(0.9), 0, "{name} before its start");
            assert_eq!(injector.active_kinds(1.2), 1 << i, "{name}");
            assert_eq!(injector.active_kinds(1.6), 0, "{name} after its end");
        }
    }

    fn one(kind: FaultKind, start_s: f64, duration_s: f64) -> Injector {
        Injector::new(&Schedule {
            seed: 1,
            faults: vec![Fault {
                kind,
                start_s,
                duration_s,
            }],
        })
    }

    #[test]
    fn faults_act_only_in_their_window() {
        let inj = one(
            FaultKind::Step {
                force_n: Vec3::new(1.0, 2.0, 3.0),
            },
            1.0,
            0.5,
        );
        assert_eq!(inj.force_n(0.99), Vec3::zeros());
        assert_eq!(inj.force_n(1.2), Vec3::new(1.0, 2.0, 3.0));
        assert_eq!(inj.force_n(1.5), Vec3::zeros());
        assert_eq!(one(FaultKind::Payload { factor: 1.2 }, 0.0, 1.0).mass_factor(0.5), 1.2);
    }

    #[test]
    fn actuator_faults_slacken_or_cap_one_cable() {
        let t = crate::Vec4::new(10.0, 20.0, 30.0, 40.0);
        assert_eq!(one(FaultKind::Slack { cable: 1 }, 0.0, 1.0).actuated(0.5, t)[1], 0.0);
        let capped = one(FaultKind::Limit { cable: 3, max_n: 25.0 }, 0.0, 1.0).actuated(0.5, t);
        assert_eq!(capped, crate::Vec4::new(10.0, 20.0, 30.0, 25.0));
    }

    #[test]
    fn sensor_faults_change_only_what_the_controller_sees() {
        let (p, v) = (Vec3::new(1.0, 2.0, 1.0), Vec3::new(0.1, 0.0, 0.0));
        let mut stuck = one(FaultKind::Stuck, 1.0, 1.0);
        assert_eq!(stuck.sensed(1.0, p, v), (p, v));
        assert_eq!(stuck.sensed(1.5, p * 2.0, v * 2.0), (p, v), "frozen at the start");
        assert_eq!(stuck.sensed(2.5, p * 2.0, v), (p * 2.0, v), "released after");
        let (np, _) = one(FaultKind::Nan, 0.0, 1.0).sensed(0.5, p, v);
        assert!(np.x.is_nan());
        let mut noisy = one(FaultKind::Noise { sigma_m: 1e-3 }, 0.0, 100.0);
        let spread: f64 = (0..2000)
            .map(|k| (noisy.sensed(k as f64 * 1e-3, p, v).0 - p).x.powi(2))
            .sum::<f64>()
            / 2000.0;
        assert!((spread.sqrt() - 1e-3).abs() < 1e-4, "noise sigma {}", spread.sqrt());
    }

    #[test]
    fn drops_follow_their_probability_and_the_seed() {
        let mut a = one(FaultKind::Drop { probability: 0.05 }, 0.0, 100.0);
        let mut b = a.clone();
        let da: Vec<bool> = (0..20_000).map(|k| a.drops_tension(k as f64 * 1e-3)).collect();
        let db: Vec<bool> = (0..20_000).map(|k| b.drops_tension(k as f64 * 1e-3)).collect();
        assert_eq!(da, db, "seeded");
        let rate = da.iter().filter(|d| **d).count() as f64 / 20_000.0;
        assert!((rate - 0.05).abs() < 0.01, "rate {rate}");
    }
}
