//! disturbance-proc: defines the external force on the end-effector for the running rig (the
//! paper's `d(t) = (4, 2, 4) sin(10 t)` N by default) and the faults injected into it (a
//! scenario file and/or `--fault` options; see `cdpr_model::fault`), and keeps them published until
//! the run ends.

use cdpr_config::load;
use cdpr_ipc::samples::{DisturbanceSample, STATE_END, StateSample};
use cdpr_ipc::services::{self, StopLine, Topic};
use cdpr_model::Vec3;
use cdpr_model::disturbance::Disturbance;
use cdpr_model::fault::{MAX_FAULTS, Schedule};
use clap::Parser;
use iceoryx2::port::update_connections::UpdateConnections;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

#[derive(Parser)]
#[command(
    version,
    about = "cdpr-rig disturbance injector: the external force on the end-effector"
)]
struct Args {
    #[arg(long)]
    config: Option<PathBuf>,
    #[arg(long)]
    rig: Option<String>,
    /// No disturbance at all.
    #[arg(long, conflicts_with_all = ["amplitude", "omega", "start"])]
    none: bool,
    /// Amplitude per axis in newtons, e.g. 4,2,4.
    #[arg(long, value_delimiter = ',', num_args = 3)]
    amplitude: Option<Vec<f64>>,
    /// Angular frequency, rad/s.
    #[arg(long)]
    omega: Option<f64>,
    /// Start time in simulated seconds.
    #[arg(long)]
    start: Option<f64>,
    /// A fault scenario file (TOML: `seed`, `[[fault]]` tables; see the docs of cdpr_model::fault).
    #[arg(long, value_name = "FILE")]
    faults: Option<PathBuf>,
    /// One more fault, its keys as in a scenario file separated by ';', e.g.
    /// 'kind=drop;start-s=2;duration-s=5;probability=0.05' (repeatable).
    #[arg(long = "fault", value_name = "KEYS")]
    fault: Vec<String>,
    /// Seed of the faults' random draws (overrides the file's).
    #[arg(long)]
    seed: Option<u64>,
}

/// The fault schedule of the scenario file and the `--fault` options.
fn faults(args: &Args) -> Result<Schedule, String> {
    let mut schedule = match &args.faults {
        Some(path) => cdpr_config::faults::load_schedule(path).map_err(|e| e.to_string())?,
        None => Schedule::default(),
    };
    for (i, spec) in args.fault.iter().enumerate() {
        let mut toml = String::from("[[fault]]\n");
        for pair in spec.split(';').filter(|p| !p.trim().is_empty()) {
            let Some((key, value)) = pair.split_once('=') else {
                return Err(format!("--fault {spec:?}: {pair:?} is not key=value"));
            };
            let (key, value) = (key.trim(), value.trim());
            if key == "kind" {
                toml += &format!("kind = {value:?}\n");
            } else {
                toml += &format!("{key} = {value}\n");
            }
        }
        let one = cdpr_config::faults::schedule_from_toml_str(&toml, &format!("--fault {spec:?}"))
            .map_err(|e| e.to_string())?;
        schedule.faults.extend(one.faults);
        if schedule.faults.len() > MAX_FAULTS {
            return Err(format!(
                "--fault number {}: more than {MAX_FAULTS} faults in all",
                i + 1
            ));
        }
    }
    if let Some(seed) = args.seed {
        schedule.seed = seed;
    }
    Ok(schedule)
}

fn main() -> ExitCode {
    let args = Args::parse();
    let (scenario, mut rig) = match load(args.config.as_deref(), None) {
        Ok(v) => v,
        Err(e) => return fail(2, &e.to_string()),
    };
    if let Some(name) = args.rig.clone() {
        rig.name = name;
    }
    if let Err(e) = rig.validate() {
        return fail(2, &e.to_string());
    }
    let disturbance = match resolve(&args, scenario.disturbance) {
        Ok(d) => d,
        Err(m) => return fail(2, &m),
    };
    let schedule = match faults(&args) {
        Ok(s) => s,
        Err(m) => return fail(2, &m),
    };
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    if let Err(e) = ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed)) {
        return fail(1, &format!("cannot install the Ctrl-C handler: {e}"));
    }
    match serve(&rig.name, &disturbance, &schedule, &stop) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => fail(1, &e.to_string()),
    }
}

/// The configured disturbance with the command line's changes.
fn resolve(args: &Args, configured: Disturbance) -> Result<Disturbance, String> {
    if args.none {
        return Ok(Disturbance::None);
    }
    let (mut amplitude_n, mut omega_rad_s, mut start_s) = match configured {
        Disturbance::Sinusoid {
            amplitude_n,
            omega_rad_s,
            start_s,
        } => (amplitude_n, omega_rad_s, start_s),
        Disturbance::None if args.amplitude.is_none() && args.omega.is_none() && args.start.is_none() => {
            return Ok(Disturbance::None);
        }
        Disturbance::None => (Vec3::new(4.0, 2.0, 4.0), 10.0, 0.0),
    };
    if let Some(a) = &args.amplitude {
        if !a.iter().all(|v| v.is_finite()) {
            return Err(format!("--amplitude = {a:?}: must be three finite numbers"));
        }
        amplitude_n = Vec3::new(a[0], a[1], a[2]);
    }
    if let Some(w) = args.omega {
        if !w.is_finite() {
            return Err(format!("--omega = {w}: must be finite"));
        }
        omega_rad_s = w;
    }
    if let Some(s) = args.start {
        if !(s.is_finite() && s >= 0.0) {
            return Err(format!("--start = {s}: must be zero or positive"));
        }
        start_s = s;
    }
    Ok(Disturbance::Sinusoid {
        amplitude_n,
        omega_rad_s,
        start_s,
    })
}

fn serve(rig: &str, d: &Disturbance, schedule: &Schedule, stop: &AtomicBool) -> Result<(), cdpr_rig::RigError> {
    let node = services::node("disturbance")?;
    let publisher = services::publisher::<DisturbanceSample>(&node, rig, Topic::Disturbance)?;
    let state = services::subscriber::<StateSample>(&node, rig, Topic::State)?;
    let stop_line = StopLine::open(&node, rig)?;
    publisher
        .send_copy(cdpr_rig::convert::disturbance_sample(1, d, schedule))
        .map_err(|e| cdpr_rig::RigError::from(cdpr_ipc::IpcError::new("sending the disturbance", e)))?;
    eprintln!(
        "disturbance-proc: publishing {d:?} and {} faults on {}",
        schedule.faults.len(),
        Topic::Disturbance.name(rig)
    );
    for f in &schedule.faults {
        eprintln!(
            "disturbance-proc: fault {:?} from {} s for {} s",
            f.kind, f.start_s, f.duration_s
        );
    }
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
        let _ = publisher.update_connections();
        while let Ok(Some(s)) = state.receive() {
            if s.payload().flags & STATE_END != 0 {
                return Ok(());
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn fail(code: u8, message: &str) -> ExitCode {
    eprintln!("disturbance-proc: {message}");
    ExitCode::from(code)
}
