//! disturbance-proc's work: the external force on the end-effector and the fault schedule, from
//! the configuration and the command line, published for the running rig until its run ends
//! (late joiners get the definition from the service's history).

use crate::RigError;
use crate::cli::Failure;
use crate::clock::monotonic_ns;
use crate::convert;
use cdpr_ipc::IpcError;
use cdpr_ipc::samples::{DisturbanceSample, STATE_END, StateSample};
use cdpr_ipc::services::{self, StopLine, Topic};
use cdpr_model::Vec3;
use cdpr_model::disturbance::Disturbance;
use cdpr_model::fault::{MAX_FAULTS, Schedule};
use iceoryx2::port::update_connections::UpdateConnections;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// The disturbance and the faults as the command line gives them.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct InjectionArgs {
    /// No disturbance at all.
    #[arg(long, conflicts_with_all = ["amplitude", "omega", "start"])]
    pub none: bool,
    /// Amplitude per axis in newtons, e.g. 4,2,4.
    #[arg(long, value_delimiter = ',', num_args = 3)]
    pub amplitude: Option<Vec<f64>>,
    /// Angular frequency, rad/s.
    #[arg(long)]
    pub omega: Option<f64>,
    /// Start time in simulated seconds.
    #[arg(long)]
    pub start: Option<f64>,
    /// A fault scenario file (TOML: `seed`, `[[fault]]` tables; see the docs of cdpr_model::fault).
    #[arg(long, value_name = "FILE")]
    pub faults: Option<PathBuf>,
    /// One more fault, its keys as in a scenario file separated by ';', e.g.
    /// 'kind=drop;start-s=2;duration-s=5;probability=0.05' (repeatable).
    #[arg(long = "fault", value_name = "KEYS")]
    pub fault: Vec<String>,
    /// Seed of the faults' random draws (overrides the file's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// The chaos soak's faults (`cdpr_rig::chaos`): those of the plan of this seed, published
    /// as a rolling window as the run goes (the launcher's supervisor passes it).
    #[arg(long, value_name = "SEED", conflicts_with_all = ["faults", "fault"])]
    pub chaos: Option<u64>,
    /// The chaos plan's run length, seconds (with --chaos).
    #[arg(long, value_name = "S", requires = "chaos")]
    pub chaos_duration: Option<f64>,
}

impl InjectionArgs {
    /// The fault schedule of the scenario file and the `--fault` options.
    pub fn schedule(&self) -> Result<Schedule, Failure> {
        let mut schedule = match &self.faults {
            Some(path) => cdpr_config::faults::load_schedule(path).map_err(|e| Failure::usage(e.to_string()))?,
            None => Schedule::default(),
        };
        for (i, spec) in self.fault.iter().enumerate() {
            let mut toml = String::from("[[fault]]\n");
            for pair in spec.split(';').filter(|p| !p.trim().is_empty()) {
                let Some((key, value)) = pair.split_once('=') else {
                    return Err(Failure::usage(format!("--fault {spec:?}: {pair:?} is not key=value")));
                };
                let (key, value) = (key.trim(), value.trim());
                if key == "kind" {
                    toml += &format!("kind = {value:?}\n");
                } else {
                    toml += &format!("{key} = {value}\n");
                }
            }
            let one = cdpr_config::faults::schedule_from_toml_str(&toml, &format!("--fault {spec:?}"))
                .map_err(|e| Failure::usage(e.to_string()))?;
            schedule.faults.extend(one.faults);
            if schedule.faults.len() > MAX_FAULTS {
                return Err(Failure::usage(format!(
                    "--fault number {}: more than {MAX_FAULTS} faults in all",
                    i + 1
                )));
            }
        }
        if let Some(seed) = self.seed {
            schedule.seed = seed;
        }
        Ok(schedule)
    }

    /// The configured disturbance with the command line's changes.
    pub fn disturbance(&self, configured: Disturbance) -> Result<Disturbance, Failure> {
        if self.none {
            return Ok(Disturbance::None);
        }
        let (mut amplitude_n, mut omega_rad_s, mut start_s) = match configured {
            Disturbance::Sinusoid {
                amplitude_n,
                omega_rad_s,
                start_s,
            } => (amplitude_n, omega_rad_s, start_s),
            Disturbance::None if self.amplitude.is_none() && self.omega.is_none() && self.start.is_none() => {
                return Ok(Disturbance::None);
            }
            Disturbance::None => (Vec3::new(4.0, 2.0, 4.0), 10.0, 0.0),
        };
        if let Some(a) = &self.amplitude {
            if !a.iter().all(|v| v.is_finite()) {
                return Err(Failure::usage(format!(
                    "--amplitude = {a:?}: must be three finite numbers"
                )));
            }
            amplitude_n = Vec3::new(a[0], a[1], a[2]);
        }
        if let Some(w) = self.omega {
            if !w.is_finite() {
                return Err(Failure::usage(format!("--omega = {w}: must be finite")));
            }
            omega_rad_s = w;
        }
        if let Some(s) = self.start {
            if !(s.is_finite() && s >= 0.0) {
                return Err(Failure::usage(format!("--start = {s}: must be zero or positive")));
            }
            start_s = s;
        }
        Ok(Disturbance::Sinusoid {
            amplitude_n,
            omega_rad_s,
            start_s,
        })
    }
}

/// Where the faults come from: one schedule for the run, or the chaos plan's rolling window.
pub enum Faults {
    Fixed(Schedule),
    Plan(Box<crate::chaos::Plan>),
}

impl Faults {
    /// The faults to publish at simulated time `t_s`.
    fn at(&self, t_s: f64) -> Schedule {
        match self {
            Faults::Fixed(s) => s.clone(),
            Faults::Plan(p) => p.window(t_s),
        }
    }
}

/// Publishes `d` and `schedule` on `rig` until the run ends, `stop` is set or a stop is requested.
pub fn serve(rig: &str, d: &Disturbance, schedule: &Schedule, stop: &AtomicBool) -> Result<(), RigError> {
    serve_faults(rig, d, &Faults::Fixed(schedule.clone()), stop)
}

/// [`serve`] with the faults of `faults`: a plan's window is published again whenever it
/// changes as the run's simulated time (from the state samples) goes on.
pub fn serve_faults(rig: &str, d: &Disturbance, faults: &Faults, stop: &AtomicBool) -> Result<(), RigError> {
    let node = services::node("disturbance")?;
    let publisher = services::publisher::<DisturbanceSample>(&node, rig, Topic::Disturbance)?;
    let state = services::subscriber::<StateSample>(&node, rig, Topic::State)?;
    let stop_line = StopLine::open(&node, rig)?;
    let publish = |schedule: &Schedule| -> Result<(), RigError> {
        // The clock as `seq`: a restarted disturbance-proc's definition is newer than its last.
        publisher
            .send_copy(convert::disturbance_sample(monotonic_ns().max(1), d, schedule)?)
            .map_err(|source| IpcError::Send {
                what: "sending the disturbance",
                source,
            })?;
        Ok(())
    };
    let mut published = faults.at(0.0);
    publish(&published)?;
    eprintln!(
        "disturbance-proc: publishing {d:?} and {} faults on {}",
        published.faults.len(),
        Topic::Disturbance.name(rig)
    );
    if let Faults::Plan(p) = faults {
        eprintln!(
            "disturbance-proc: the chaos plan of seed {}: {} faults over {} s, as a rolling window",
            p.seed,
            p.faults.len(),
            p.duration_s
        );
    }
    for f in &published.faults {
        eprintln!(
            "disturbance-proc: fault {:?} from {} s for {} s",
            f.kind, f.start_s, f.duration_s
        );
    }
    let mut republished = 0u64;
    // Stay up (late joiners get the definition from the history) until the run ends.
    loop {
        if stop.load(Ordering::Relaxed) {
            // Our own Ctrl-C stops the whole rig, not just this process.
            stop_line.request();
            return Ok(());
        }
        if stop_line.requested() {
            return Ok(());
        }
        // Delivers the history (the definition) to subscribers that joined since.
        publisher.update_connections().map_err(|source| IpcError::Connect {
            what: "delivering the definition to new subscribers",
            source,
        })?;
        let mut t_s = None;
        while let Some(s) = match state.receive() {
            Ok(s) => s,
            Err(source) => {
                // Only the run's end is looked for here: said, and looked for again.
                eprintln!(
                    "disturbance-proc: {}",
                    IpcError::Receive {
                        what: "receiving a state",
                        source
                    }
                );
                None
            }
        } {
            if s.payload().flags & STATE_END != 0 {
                if republished > 0 {
                    eprintln!("disturbance-proc: the fault window published {republished} times");
                }
                return Ok(());
            }
            t_s = Some(s.payload().t_s);
        }
        if let (Faults::Plan(_), Some(t)) = (faults, t_s) {
            let now = faults.at(t);
            if now.faults != published.faults {
                publish(&now)?;
                published = now;
                republished += 1;
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}
