//! controller-proc's loop: wakes on each state sample (event, or busy-polling), runs the
//! library's control law on it, publishes the tensions, and takes new gains at a tick
//! boundary without a jump in the output (bumpless: the integrator is reset so that the
//! new gains give, at that tick's state, the force the old ones gave).

use super::RigError;
use crate::clock::{monotonic_ns, wait_readable_until_ns};
use crate::convert;
use cdpr_config::RigSection;
use cdpr_ipc::samples::{
    GainsSample, STATE_BRAKED, STATE_END, StateSample, TENSION_NO_COMMAND, TENSION_OK, TensionSample,
};
use cdpr_ipc::services::{self, StopLine, Topic};
use cdpr_model::controller::ControllerSpec;
use cdpr_model::episode::Scenario;
use cdpr_model::realism::Sensor;
use cdpr_model::{Vec3, Vec4};
use iceoryx2::prelude::FileDescriptorBased;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

#[derive(Debug, Clone)]
pub struct ControllerOptions {
    pub scenario: Scenario,
    pub rig: RigSection,
    /// Exit (with an error) when no state arrives for this long after the first; `None`: wait.
    pub stale_exit: Option<Duration>,
}

/// What the controller did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControllerStats {
    pub commands: u64,
    pub no_command: u64,
    pub states_missed: u64,
    pub gains_applied: u64,
    pub gains_rejected: u64,
    /// The plant ended the run (rather than a stop request or a signal).
    pub run_ended: bool,
}

/// Runs the controller until the plant ends the run, `stop` is set or a stop is requested.
pub fn run(
    opts: &ControllerOptions,
    stop: &AtomicBool,
    on_message: &mut dyn FnMut(&str),
) -> Result<ControllerStats, RigError> {
    let rig = opts.rig.name.as_str();
    let node = services::node("controller")?;
    // Subscribe before publishing: the plant starts once it sees our tension publisher.
    let state_sub = services::subscriber::<StateSample>(&node, rig, Topic::State)?;
    let state_listener = services::listener(&node, rig, Topic::State)?;
    // SAFETY: the descriptor is only polled, never closed, and only while `state_listener`
    // (which owns it and never changes it) lives: to the end of this function.
    let state_fd = unsafe { state_listener.file_descriptor().native_handle() };
    let gains_sub = services::subscriber::<GainsSample>(&node, rig, Topic::Gains)?;
    let stop_line = StopLine::open(&node, rig)?;
    let tension_pub = services::publisher::<TensionSample>(&node, rig, Topic::Tension)?;
    let tension_notifier = services::notifier(&node, rig, Topic::Tension)?;

    let sc = &opts.scenario;
    // With encoders, the state comes from the published cable lengths (realism.sensing). A
    // sensor that cannot be built (a bad period or cut-off, which validation refuses) is the
    // truth, as in the offline episode.
    let mut sensor = Sensor::new(&sc.realism, sc.frame, sc.initial.position_m, sc.dt_s)
        .unwrap_or_else(|_| Sensor::truth(sc.frame, sc.initial.position_m));
    let mut spec: ControllerSpec = opts.scenario.controller;
    let mut law = opts.scenario.law();
    let mut stats = ControllerStats::default();
    let mut last_tick: Option<u64> = None;
    // Whether a usable (finite) state has been commanded from: until then each sample may be
    // this controller's start, a join if the plant is already running.
    let mut started = false;
    let mut gains_version = 0u64;
    let mut pending: Option<GainsSample> = None;
    let mut last_state_ns = monotonic_ns();
    let mut stale_reported = false;

    'outer: loop {
        if stop.load(Ordering::Relaxed) {
            // Our own Ctrl-C stops the whole rig, not just this process.
            stop_line.request();
            break;
        }
        if stop_line.requested() {
            break;
        }
        if !opts.rig.busy_poll {
            // Wakes on the plant's notification (one ppoll: see `clock`); the timeout lets us
            // see stop requests.
            if wait_readable_until_ns(state_fd, monotonic_ns() + 50_000_000) {
                let _ = state_listener.try_wait(|_| {});
            }
        }
        while let Ok(Some(g)) = gains_sub.receive() {
            let g = *g.payload();
            if g.version != gains_version && convert::gains(&g).check().is_ok() {
                pending = Some(g);
            } else if convert::gains(&g).check().is_err() {
                stats.gains_rejected += 1;
                on_message(&format!(
                    "rejected gains version {}: a value is negative or not finite",
                    g.version
                ));
            }
        }
        let mut any = false;
        while let Ok(Some(sample)) = state_sub.receive() {
            let st = *sample.payload();
            drop(sample);
            any = true;
            if st.flags & STATE_END != 0 {
                stats.run_ended = true;
                break 'outer;
            }
            if let Some(last) = last_tick
                && st.tick > last + 1
            {
                stats.states_missed += st.tick - last - 1;
            }
            let into_running = !started && st.tick > 0;
            last_tick = Some(st.tick);
            let received = monotonic_ns();
            let (p, v) = if sensor.uses_encoders() {
                if into_running {
                    sensor.restart(sc.initial.position_m);
                }
                let lengths = Vec4::from(st.cable_lengths_m);
                let seen = sensor.estimate(&lengths);
                if lengths.iter().all(|l| l.is_finite()) {
                    seen
                } else {
                    // An unreadable encoder sample is no state: nothing is commanded from it
                    // (the plant's watchdog decides what follows), as for a state with NaN in
                    // it, rather than commanding from the last fit. The estimator counted the
                    // miss, so its next velocity spans the gap.
                    (Vec3::repeat(f64::NAN), Vec3::repeat(f64::NAN))
                }
            } else {
                (Vec3::from(st.position_m), Vec3::from(st.velocity_m_s))
            };
            let usable = p.iter().chain(v.iter()).all(|x| x.is_finite());
            // A join starts from the first usable state, so a bad first sample does not cost
            // the bumpless start or the way back.
            let joining = into_running && usable;
            started |= usable;
            if st.flags & STATE_BRAKED != 0 || joining {
                // Held off the path (or starting into a running plant, wherever it is): plan
                // the way back from here rather than step onto the path, which has moved on.
                law.rejoin(st.t_s, &p);
            }
            if st.flags & STATE_BRAKED != 0 && !joining {
                // The plant's brakes hold it: integrating the growing error would wind the
                // controller up; hold the weight instead, so the release is bumpless.
                let _ = law.preload(st.t_s, &p, &v, &opts.scenario.weight_n(), st.period_s);
            } else if joining {
                // Started (or restarted) into a running plant: begin bumplessly, with the
                // integrator set so that the first command holds the weight of the model.
                match law.preload(st.t_s, &p, &v, &opts.scenario.weight_n(), st.period_s) {
                    Ok(true) => on_message(&format!("joined the running plant at tick {}: bumpless start", st.tick)),
                    _ => on_message(&format!(
                        "joined the running plant at tick {} without a bumpless start",
                        st.tick
                    )),
                }
            }
            let (status, tensions, force, force_error_n) = match law.step(st.t_s, &p, &v, st.period_s) {
                Ok(cmd) => (
                    TENSION_OK,
                    cmd.tensions.tensions_n.into(),
                    cmd.force_n.into(),
                    cmd.tensions.force_error_n,
                ),
                Err(_) => (TENSION_NO_COMMAND, [0.0; 4], [0.0; 3], 0.0),
            };
            let out = TensionSample {
                tick: st.tick,
                state_sent_ns: st.sent_ns,
                received_ns: received,
                sent_ns: monotonic_ns(),
                gains_version,
                status,
                states_missed: stats.states_missed,
                tensions_n: tensions,
                force_n: force,
                force_error_n,
            };
            tension_pub
                .send_copy(out)
                .map_err(|e| RigError::ipc("sending tensions", e))?;
            tension_notifier
                .notify()
                .map_err(|e| RigError::ipc("notifying tensions", e))?;
            if status == TENSION_OK {
                stats.commands += 1;
            } else {
                stats.no_command += 1;
            }
            // New gains take over after this tick, starting from the force just commanded.
            if status == TENSION_OK
                && let Some(g) = pending.take()
                && let gains = convert::gains(&g)
            {
                spec = spec.with_gains(gains);
                law.controller = spec.build();
                let f = Vec3::from(force);
                if !matches!(law.preload(st.t_s, &p, &v, &f, st.period_s), Ok(true)) {
                    on_message(&format!(
                        "gains version {} have a zero ki or ko: switched without a bumpless start",
                        g.version
                    ));
                }
                gains_version = g.version;
                stats.gains_applied += 1;
                on_message(&format!("gains version {} applied after tick {}", g.version, st.tick));
            }
        }
        let now = monotonic_ns();
        if any {
            last_state_ns = now;
            stale_reported = false;
        } else if last_tick.is_some() {
            let quiet = Duration::from_nanos(now - last_state_ns);
            if let Some(limit) = opts.stale_exit.filter(|l| quiet >= *l) {
                return Err(RigError::Peer(format!(
                    "no state from plant-proc for {} ms: the plant stopped or died",
                    limit.as_millis()
                )));
            }
            if !stale_reported && quiet >= Duration::from_secs(1) {
                on_message("no state from plant-proc for 1 s; waiting");
                stale_reported = true;
            }
        }
    }
    Ok(stats)
}
