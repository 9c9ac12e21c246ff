//! `tune --in-the-loop`: each candidate is scored by a lockstep run of the real processes
//! (disturbance-proc, controller-proc, plant-proc on a rig name of their own) instead of the
//! in-process simulation. Slow (one process set per episode, a few seconds each): for small
//! budgets, to check the offline tuner against the rig; lockstep makes both agree exactly.

use crate::Failure;
use cdpr_config::{ConfigFile, ControllerKind, DisturbanceKind, GainsFile};
use cdpr_tuner::tuning::{Metric, Objective};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

pub struct InTheLoop {
    bin_dir: PathBuf,
    work: PathBuf,
    config: PathBuf,
    rig: String,
    metric: Metric,
    count: std::cell::Cell<u64>,
}

impl InTheLoop {
    /// Prepares a work folder with the configuration of `objective`'s case.
    pub fn new(base: &ConfigFile, objective: &Objective, work: &Path) -> Result<Self, Failure> {
        let bin_dir = std::env::current_exe()
            .ok()
            .and_then(|p| p.parent().map(Path::to_path_buf))
            .ok_or_else(|| Failure::runtime("cannot find the rig binaries beside tuner-proc"))?;
        let mut cfg = base.clone();
        cfg.controller.kind = match objective.scenario.controller.name() {
            "fuzzy-pid" => ControllerKind::FuzzyPid,
            _ => ControllerKind::RobustFuzzyPid,
        };
        if objective.scenario.disturbance.is_none() {
            cfg.disturbance.kind = DisturbanceKind::None;
        } else if cfg.disturbance.kind == DisturbanceKind::None {
            cfg.disturbance = Default::default();
        }
        std::fs::create_dir_all(work)
            .map_err(|e| Failure::runtime(format!("cannot create {}: {e}", work.display())))?;
        let config = work.join("case.toml");
        std::fs::write(&config, cfg.to_toml())
            .map_err(|e| Failure::runtime(format!("cannot write {}: {e}", config.display())))?;
        let rig = format!("loop-{}", std::process::id());
        Ok(Self {
            bin_dir,
            work: work.to_path_buf(),
            config,
            rig,
            metric: objective.settings.metric,
            count: std::cell::Cell::new(0),
        })
    }

    /// One lockstep rig run with the candidate's gains; its tracking metric.
    pub fn score(&self, objective: &Objective, x: &[f64]) -> Result<f64, Failure> {
        let n = self.count.get();
        self.count.set(n + 1);
        let gains = objective.phase.gains(&objective.fixed, x);
        let gains_path = self.work.join(format!("candidate-{n}.toml"));
        std::fs::write(&gains_path, GainsFile::from_gains(&gains).to_toml())
            .map_err(|e| Failure::runtime(format!("cannot write {}: {e}", gains_path.display())))?;
        let out = self.work.join(format!("run-{n}"));
        let rig = format!("{}-{n}", self.rig);
        let (cfg, g) = (
            self.config.to_string_lossy().into_owned(),
            gains_path.to_string_lossy().into_owned(),
        );
        let spawn = |name: &str, extra: &[&str]| {
            Command::new(self.bin_dir.join(name))
                .args(["--rig", &rig, "--config", &cfg])
                .args(extra)
                .env("IOX2_LOG_LEVEL", "Error")
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .map_err(|e| Failure::runtime(format!("cannot start {name}: {e}")))
        };
        let mut d = spawn("disturbance-proc", &[])?;
        let mut c = spawn("controller-proc", &["--gains", &g])?;
        let out_s = out.to_string_lossy().into_owned();
        let plant = spawn("plant-proc", &["--mode", "lockstep", "--gains", &g, "--out", &out_s])
            .and_then(|mut p| p.wait().map_err(|e| Failure::runtime(e.to_string())));
        let _ = c.wait();
        let _ = d.wait();
        if !plant?.success() {
            return Err(Failure::runtime(format!(
                "the in-the-loop run {} failed (rig {rig})",
                out.display()
            )));
        }
        let report = std::fs::read_to_string(out.join("report.json"))
            .map_err(|e| Failure::runtime(format!("no report from {}: {e}", out.display())))?;
        let v: serde_json::Value = serde_json::from_str(&report)
            .map_err(|e| Failure::runtime(format!("bad report in {}: {e}", out.display())))?;
        let key = match self.metric {
            Metric::Itae => "itae",
            Metric::Rmse => "rmse_m",
            Metric::Mae => "mae_m",
        };
        v["tracking"][key]
            .as_f64()
            .ok_or_else(|| Failure::runtime(format!("report in {} has no tracking.{key}", out.display())))
    }
}
