//! `tune --in-the-loop`: each candidate is scored by a lockstep run of the real processes
//! (disturbance-proc, controller-proc, plant-proc on a rig name of their own) instead of the
//! in-process simulation. Slow (one process set per episode, a few seconds each): for small
//! budgets, to check the offline tuner against the rig; lockstep makes both agree exactly.

use crate::Failure;
use cdpr_config::{ConfigFile, ControllerKind, DisturbanceKind, GainsTable};
use cdpr_rig::launch::RigRun;
use cdpr_rig::report::RunReport;
use cdpr_tuner::tuning::{Metric, Objective};
use std::path::{Path, PathBuf};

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
        std::fs::write(&config, cfg.to_toml()?)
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
        std::fs::write(&gains_path, GainsTable::from(&gains).to_toml()?)
            .map_err(|e| Failure::runtime(format!("cannot write {}: {e}", gains_path.display())))?;
        let out = self.work.join(format!("run-{n}"));
        let mut run = RigRun::new(format!("{}-{n}", self.rig), &out);
        run.config = Some(self.config.clone());
        run.gains = Some(gains_path);
        run.plant_args = vec!["--mode".into(), "lockstep".into()];
        run.capture = false;
        // A lockstep episode takes seconds; a long configuration may take minutes.
        run.limit = std::time::Duration::from_secs(3600);
        let ended = run
            .run(&self.bin_dir)
            .map_err(|e| Failure::runtime(format!("the in-the-loop run {}: {e}", out.display())))?;
        if !ended.plant.status.success() {
            return Err(Failure::runtime(format!(
                "the in-the-loop run {} failed (rig {})",
                out.display(),
                run.rig
            )));
        }
        let t = RunReport::read(&out)?.tracking;
        Ok(match self.metric {
            Metric::Itae => t.itae,
            Metric::Rmse => t.rmse_m,
            Metric::Mae => t.mae_m,
        })
    }
}
