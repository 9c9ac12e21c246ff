//! `tuner-proc push FILE`: sends gains to a running controller and waits until its tensions
//! report them in use (applied at a tick boundary, bumplessly), or until its reply says why
//! it refused them (outside the configured `[gains-envelope]`, or invalid): exit code 2.

use crate::Failure;
use cdpr_config::{GainsTable, load};
use cdpr_ipc::samples::{GAINS_REFUSED, GainsReplySample, GainsSample, TensionSample};
use cdpr_ipc::services::{self, Topic};
use cdpr_rig::clock::monotonic_ns;
use iceoryx2::port::update_connections::UpdateConnections;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// How long the publisher stays after the controller applied the gains.
const OBSERVERS_LINGER: Duration = Duration::from_millis(250);

#[derive(clap::Args)]
pub struct Args {
    /// Gains file (TOML, as `tune` writes); vectors it omits keep the configuration's values.
    file: PathBuf,
    #[arg(long)]
    config: Option<PathBuf>,
    /// Rig instance name (overrides rig.name).
    #[arg(long)]
    rig: Option<String>,
    /// How long to wait for the controller to apply them, seconds.
    #[arg(long, default_value_t = 5.0)]
    timeout: f64,
}

pub fn run(args: &Args) -> Result<(), Failure> {
    let (scenario, mut rig) = load(args.config.as_deref(), None)?;
    if let Some(name) = &args.rig {
        rig.name = name.clone();
    }
    rig.validate()?;
    let base = scenario.controller.fuzzy_gains().ok_or_else(|| Failure {
        code: 2,
        message: "the configured controller is the PID baseline: it takes no fuzzy gains".into(),
    })?;
    let gains = GainsTable::load(&args.file)?.resolve(&base, "")?;
    let ipc = |e: cdpr_ipc::IpcError| Failure::runtime(e.to_string());
    let node = services::node("tuner-push").map_err(ipc)?;
    let publisher = services::publisher::<GainsSample>(&node, &rig.name, Topic::Gains).map_err(ipc)?;
    let tensions = services::subscriber::<TensionSample>(&node, &rig.name, Topic::Tension).map_err(ipc)?;
    let replies = services::subscriber::<GainsReplySample>(&node, &rig.name, Topic::GainsReply).map_err(ipc)?;
    let version = monotonic_ns().max(1);
    publisher
        .send_copy(cdpr_rig::convert::gains_sample(version, &gains))
        .map_err(|e| Failure::runtime(format!("sending gains: {e:?}")))?;
    let started = Instant::now();
    let limit = Duration::from_secs_f64(args.timeout.max(0.0));
    while started.elapsed() < limit {
        let _ = publisher.update_connections();
        while let Ok(Some(r)) = replies.receive() {
            let reply = r.payload();
            if reply.version == version && reply.status == GAINS_REFUSED {
                // As after an accepted push: observers polling slowly (the recorder) see it too.
                std::thread::sleep(OBSERVERS_LINGER);
                return Err(Failure {
                    code: 2,
                    message: format!(
                        "the controller on rig {:?} refused gains version {version}: {}",
                        rig.name,
                        reply.reason()
                    ),
                });
            }
        }
        while let Ok(Some(t)) = tensions.receive() {
            if t.payload().gains_version == version {
                println!(
                    "gains version {version} applied by the controller at tick {}",
                    t.payload().tick
                );
                // A sample goes with its publisher: stay a moment, so that observers polling
                // more slowly than the controller (the recorder) take it too.
                std::thread::sleep(OBSERVERS_LINGER);
                return Ok(());
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    Err(Failure::runtime(format!(
        "no controller on rig {:?} applied the gains within {} s (is controller-proc running?)",
        rig.name, args.timeout
    )))
}
