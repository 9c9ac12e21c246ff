//! plant-proc: the simulated CDPR of the rig. Owns the loop clock, publishes the state every
//! tick, applies the controller's tensions and disturbance-proc's forces, and writes the run's
//! report (report.json, one .hgrm per stage) into the run directory.

use cdpr_config::load;
use cdpr_rig::plant::{self, IntervalOptions, PlantOptions};
use cdpr_rig::{Mode, realtime, report};
use clap::Parser;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

#[derive(Clone, Copy, clap::ValueEnum)]
enum ModeArg {
    Realtime,
    Lockstep,
}

#[derive(Parser)]
#[command(version, about = "cdpr-rig plant: the simulated robot, owner of the 1 kHz clock")]
struct Args {
    #[arg(long)]
    config: Option<PathBuf>,
    #[arg(long)]
    gains: Option<PathBuf>,
    /// Rig instance name (overrides rig.name): services are cdpr/<name>/...
    #[arg(long)]
    rig: Option<String>,
    #[arg(long, value_enum, default_value = "realtime")]
    mode: ModeArg,
    /// Run length in seconds (default: simulation.duration-s).
    #[arg(long)]
    duration: Option<f64>,
    /// Run directory for report.json and the .hgrm files.
    #[arg(long, default_value = "runs/latest")]
    out: PathBuf,
    /// Do not wait for disturbance-proc before the first tick.
    #[arg(long)]
    no_disturbance_proc: bool,
    /// Also write trace.csv (tick, position, force, tensions, gains version).
    #[arg(long)]
    trace: bool,
    /// Also write interval logs every this many seconds into the run directory (one .hlog per
    /// stage, intervals.csv) and print a progress line per interval (for long runs).
    #[arg(long, value_name = "SECONDS")]
    intervals: Option<f64>,
    /// Print the report as JSON instead of a table.
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let (scenario, mut rig) = match load(args.config.as_deref(), args.gains.as_deref()) {
        Ok(v) => v,
        Err(e) => return fail(2, &e.to_string()),
    };
    if let Some(name) = args.rig {
        rig.name = name;
    }
    if let Err(e) = rig.validate() {
        return fail(2, &e.to_string());
    }
    let ticks = match args.duration {
        Some(d) if d.is_finite() && d > 0.0 => (d / scenario.dt_s).round() as u64,
        Some(d) => return fail(2, &format!("--duration = {d}: must be positive")),
        None => scenario.steps,
    };
    for w in realtime::apply(rig.plant_cpu, rig.fifo_priority, rig.lock_memory) {
        eprintln!("plant-proc: warning: {w}; going on without it");
    }
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    if let Err(e) = ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed)) {
        return fail(1, &format!("cannot install the Ctrl-C handler: {e}"));
    }
    let intervals = match args.intervals {
        Some(s) if s.is_finite() && s >= 0.01 => Some(IntervalOptions {
            dir: args.out.clone(),
            seconds: s,
            progress: true,
        }),
        Some(s) => return fail(2, &format!("--intervals = {s}: must be at least 0.01 s")),
        None => None,
    };
    let mode = match args.mode {
        ModeArg::Realtime => Mode::Realtime,
        ModeArg::Lockstep => Mode::Lockstep,
    };
    let opts = PlantOptions {
        scenario,
        rig,
        mode,
        ticks,
        wait_for_disturbance: !args.no_disturbance_proc,
        trace: args.trace,
        intervals,
    };
    let run = match plant::run(&opts, &stop) {
        Ok(r) => r,
        Err(e) => return fail(1, &e.to_string()),
    };
    if let Err(e) = run.report.write(&args.out, &run.histograms) {
        return fail(1, &e.to_string());
    }
    if let Err(e) = report::write_misses(&args.out, &run.misses, opts.scenario.dt_s) {
        return fail(1, &e.to_string());
    }
    if args.trace {
        let path = args.out.join("trace.csv");
        let write = || -> std::io::Result<()> {
            let mut w = std::io::BufWriter::new(std::fs::File::create(&path)?);
            writeln!(
                w,
                "tick,x_m,y_m,z_m,fx_n,fy_n,fz_n,t1_n,t2_n,t3_n,t4_n,gains_version,on_time,applied,published_after_us"
            )?;
            for r in &run.trace {
                let p = r.position_m;
                let f = r.force_n;
                let t = r.tensions_n;
                writeln!(
                    w,
                    "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{:.1}",
                    r.tick,
                    p[0],
                    p[1],
                    p[2],
                    f[0],
                    f[1],
                    f[2],
                    t[0],
                    t[1],
                    t[2],
                    t[3],
                    r.gains_version,
                    u8::from(r.on_time),
                    u8::from(r.applied),
                    r.published_after_us
                )?;
            }
            w.flush()
        };
        if let Err(e) = write() {
            return fail(1, &format!("cannot write {}: {e}", path.display()));
        }
    }
    if args.json {
        println!("{}", run.report.to_json());
    } else {
        print!("{}", run.report.table());
        println!("run directory: {}", args.out.display());
    }
    ExitCode::SUCCESS
}

fn fail(code: u8, message: &str) -> ExitCode {
    eprintln!("plant-proc: {message}");
    ExitCode::from(code)
}
