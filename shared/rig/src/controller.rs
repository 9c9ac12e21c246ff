//! controller-proc's loop: the clock and the transport around the model's controller side
//! (`cdpr_model::controller_side`, the same tick the offline episode runs). It wakes on each
//! state sample (on the event, or polling for a bounded window with `rig.wait = "spin"`:
//! [`crate::polling`]), hands it to the controller side, publishes the answer, and offers
//! pushed gains to it (taken over at a tick boundary, bumplessly). Events are counted on the
//! loop and said once the run is over ([`ControllerStats::lines`]).

use crate::RigError;
use crate::clock::{monotonic_ns, wait_readable_until_ns};
use crate::convert;
use crate::polling::PollBooks;
use cdpr_config::{RigSection, Wait};
use cdpr_ipc::IpcError;
use cdpr_ipc::samples::{
    GainsReplySample, GainsSample, STATE_END, StateSample, TENSION_NO_COMMAND, TENSION_OK, TensionSample,
};
use cdpr_ipc::services::{self, StopLine, Topic};
use cdpr_model::Vec3;
use cdpr_model::admission::StateRefusal;
use cdpr_model::controller_side::{ControllerEvents, ControllerSide};
use cdpr_model::scenario::Scenario;
use iceoryx2::prelude::FileDescriptorBased;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// A receive's sample, if one came; an error ends that drain, is counted and, the first time,
/// said by name (a publisher that died mid-connection, for one): the loop goes on.
fn said_once<S>(
    received: Result<Option<S>, iceoryx2::port::ReceiveError>,
    what: &'static str,
    errors: &mut u64,
    on_message: &mut dyn FnMut(&str),
) -> Option<S> {
    match received {
        Ok(s) => s,
        Err(source) => {
            *errors += 1;
            if *errors == 1 {
                on_message(&format!(
                    "{}; going on (later ones are not said)",
                    IpcError::Receive { what, source }
                ));
            }
            None
        }
    }
}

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
    pub events: ControllerEvents,
    /// The plant ended the run (rather than a stop request or a signal).
    pub run_ended: bool,
    /// The polling wait's books (`rig.wait = "spin"`), and the run's length for its share.
    pub polling: Option<(PollBooks, u64)>,
}

impl ControllerStats {
    /// The run's events as lines for the user, formatted after the run (off the loop).
    pub fn lines(&self) -> Vec<String> {
        let e = &self.events;
        let mut lines = Vec::new();
        if let Some(j) = e.joined {
            let how = if j.bumpless {
                ": bumpless start"
            } else {
                " without a bumpless start"
            };
            let estimate = match e.join_estimate_ticks {
                0 => String::new(),
                n => format!(", after {n} ticks of estimate (no command in them)"),
            };
            lines.push(format!("joined the running plant at tick {}{how}{estimate}", j.tick));
        }
        if let Some((version, tick)) = e.last_applied {
            lines.push(format!(
                "{} gains pushes applied; the last, version {version}, after tick {tick}",
                e.gains_applied
            ));
        }
        let refused: u64 = e.refused.iter().sum();
        if refused > 0 {
            let by_rule: Vec<String> = cdpr_model::admission::RULES
                .iter()
                .zip(&e.refused)
                .filter(|(_, n)| **n > 0)
                .map(|(rule, n)| format!("{n} on {rule}"))
                .collect();
            lines.push(format!(
                "{refused} states refused, answered as if lost ({})",
                by_rule.join(", ")
            ));
        }
        if e.wrong_period > 0 {
            lines.push(format!(
                "{} states refused for a period other than the controller's",
                e.wrong_period
            ));
        }
        if e.switches_not_bumpless > 0 {
            lines.push(format!(
                "{} gain switches without a bumpless start (a zero ki or ko)",
                e.switches_not_bumpless
            ));
        }
        if let Some((version, error)) = e.last_rejected {
            lines.push(format!(
                "{} gains pushes rejected; the last, version {version}: {error}",
                e.gains_rejected
            ));
        }
        let end = if self.run_ended {
            "; the plant ended the run"
        } else {
            "; stopped"
        };
        lines.push(format!(
            "{} commands, {} without a command, {} state samples missed, {} gains applied{end}",
            e.commands, e.no_command, e.states_missed, e.gains_applied
        ));
        if let Some((books, run_ns)) = &self.polling {
            lines.push(books.line("state", *run_ns));
        }
        lines
    }
}

/// The tension sample answering `st`, taken at `received_ns`, and the refusal if the state
/// broke a rule of the contract (`cdpr_model::admission`): a refused state is answered with
/// no command and never reaches the law, so the controller goes on as if it had been lost.
/// Every answer that is not OK carries zero tensions.
#[inline]
pub fn answer(side: &mut ControllerSide, st: &StateSample, received_ns: u64) -> (TensionSample, Option<StateRefusal>) {
    let taken = convert::state_input(st)
        .inspect_err(|r| side.refuse(st.tick, *r))
        .and_then(|input| side.admit(&input).map(|()| input));
    let (command, refused) = match taken {
        Ok(input) => (side.step(&input, None).ok(), None),
        Err(r) => (None, Some(r)),
    };
    let (status, tensions_n, force_n, force_error_n, (p, v)) = match &command {
        Some(cmd) => (
            TENSION_OK,
            cmd.tensions.tensions_n.into(),
            cmd.force_n.into(),
            cmd.tensions.force_error_n,
            side.computed_from(),
        ),
        None => (
            TENSION_NO_COMMAND,
            [0.0; 4],
            [0.0; 3],
            0.0,
            (Vec3::zeros(), Vec3::zeros()),
        ),
    };
    let sample = TensionSample {
        tick: st.tick,
        state_sent_ns: st.sent_ns,
        received_ns,
        sent_ns: monotonic_ns(),
        gains_version: side.answered_with(),
        status,
        states_missed: side.events().states_missed,
        tensions_n,
        force_n,
        force_error_n,
        estimated_position_m: p.into(),
        estimated_velocity_m_s: v.into(),
    };
    (sample, refused)
}

/// Runs the controller until the plant ends the run, `stop` is set or a stop is requested.
/// `on_message` hears what is said while the loop waits (a plant gone quiet), never per tick.
/// The stats come back whatever the end, so that what happened is said also after a failure.
pub fn run(
    opts: &ControllerOptions,
    stop: &AtomicBool,
    on_message: &mut dyn FnMut(&str),
) -> (ControllerStats, Result<(), RigError>) {
    let mut side = match ControllerSide::new(&opts.scenario) {
        Ok(side) => side,
        Err(e) => {
            let e = RigError::Sensor {
                side: "controller",
                source: e,
            };
            return (ControllerStats::default(), Err(e));
        }
    };
    let mut polls = PollBooks::default();
    let began = monotonic_ns();
    let ended = serve(opts, stop, on_message, &mut side, &mut polls);
    let stats = ControllerStats {
        events: *side.events(),
        run_ended: ended.as_ref().is_ok_and(|e| *e),
        polling: (opts.rig.wait == Wait::Spin).then(|| (polls, monotonic_ns() - began)),
    };
    (stats, ended.map(|_| ()))
}

/// The loop; `Ok(true)` when the plant ended the run.
fn serve(
    opts: &ControllerOptions,
    stop: &AtomicBool,
    on_message: &mut dyn FnMut(&str),
    side: &mut ControllerSide,
    polls: &mut PollBooks,
) -> Result<bool, RigError> {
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
    // After the tension publisher: a second controller is refused there, by name.
    let gains_reply_pub = services::publisher::<GainsReplySample>(&node, rig, Topic::GainsReply)?;

    let mut run_ended = false;
    let mut seen_any = false;
    let mut last_state_ns = monotonic_ns();
    let mut stale_reported = false;

    let mut receive_errors = 0u64;
    let spin = opts.rig.wait == Wait::Spin;
    let poll_ns = (opts.rig.poll_us(opts.scenario.dt_s) * 1e3) as u64;
    // With `wait = "spin"`: when the next state is due: its tick's schedule (one period after
    // the last state's), plus how long after its schedule the last state was sent, at most
    // `poll-us` (a bridge sends after its bus exchange; a stalled plant's late sending moves
    // the next window by no more than its half, so an on-time state still falls in it). A
    // polling plant notifies only a state its own poll did not see answered; a notification
    // that finds no state (one of a state taken by polling) is drained by the next wait.
    let mut due: Option<u64> = None;
    'outer: loop {
        if stop.load(Ordering::Relaxed) {
            // Our own Ctrl-C stops the whole rig, not just this process.
            stop_line.request();
            break;
        }
        if stop_line.requested() {
            break;
        }
        // With `wait = "spin"`: asleep on the event until the window opens (an early state
        // wakes it), then polling the subscriber through the window.
        let mut polled = false;
        if let Some(d) = due.take().filter(|_| spin) {
            let open = d.saturating_sub(poll_ns).min(monotonic_ns() + 50_000_000);
            // A notification with no state behind it is the polled state's own, come after
            // its drain: asleep again until the window.
            while monotonic_ns() < open && wait_readable_until_ns(state_fd, open) {
                let _ = state_listener.try_wait(|_| {});
                if state_sub.has_samples().unwrap_or(true) {
                    polls.early += 1;
                    polled = true;
                    break;
                }
            }
            polled = polled || polls.poll_until(d.saturating_add(poll_ns), || state_sub.has_samples().unwrap_or(true));
        }
        if !polled {
            // Wakes on the plant's notification (one ppoll: see `clock`); the timeout lets us
            // see stop requests.
            if wait_readable_until_ns(state_fd, monotonic_ns() + 50_000_000) {
                let _ = state_listener.try_wait(|_| {});
            }
        }
        // Pushed gains are taken at a tick boundary. A state caught by polling is answered
        // first (the pushes wait for the answer, off its path); on the event, before it.
        let take_gains = |side: &mut ControllerSide, receive_errors: &mut u64, on_message: &mut dyn FnMut(&str)| {
            while let Some(g) = said_once(
                gains_sub.receive(),
                "receiving a gains push",
                receive_errors,
                on_message,
            ) {
                // The pusher hears the answer; a refusal is also counted (and said after the run).
                let version = g.payload().version;
                let offered = side.offer_gains(version, convert::gains(g.payload()));
                let reply = match &offered {
                    Ok(()) => GainsReplySample::new(version, None),
                    Err(e) => GainsReplySample::new(version, Some(e)),
                };
                // The reply is advice to the pusher: a failed one (a pusher gone) costs the run nothing.
                if let Err(e) = gains_reply_pub.send_copy(reply) {
                    on_message(&format!("could not answer gains push version {version}: {e:?}"));
                }
            }
        };
        if !polled {
            take_gains(side, &mut receive_errors, on_message);
        }
        let mut any = false;
        while let Some(sample) = said_once(
            state_sub.receive(),
            "receiving a state",
            &mut receive_errors,
            on_message,
        ) {
            let st = *sample.payload();
            drop(sample);
            any = true;
            // The end, unless it carries bits outside the contract (then refused as a state).
            if st.flags & STATE_END != 0 && convert::state_input(&st).is_ok() {
                run_ended = true;
                break 'outer;
            }
            let received = monotonic_ns();
            let (answer, refused) = answer(side, &st, received);
            tension_pub.send_copy(answer).map_err(|source| IpcError::Send {
                what: "sending tensions",
                source,
            })?;
            tension_notifier.notify().map_err(|source| IpcError::Notify {
                what: "notifying tensions",
                source,
            })?;
            side.end_tick();
            if refused.is_none() && st.scheduled_ns != 0 {
                let lead = st.sent_ns.saturating_sub(st.scheduled_ns).min(poll_ns);
                due = Some(st.scheduled_ns.saturating_add((st.period_s * 1e9) as u64) + lead);
            }
            if let Some(r) = refused
                && side.events().refused[r.rule()] == 1
            {
                // Said once per rule, after the answer went out (the rest are counted).
                on_message(&format!(
                    "refusing a state (tick {}): {r}; it gets no command, as if lost (later ones are counted)",
                    st.tick
                ));
            }
        }
        if polled {
            take_gains(side, &mut receive_errors, on_message);
        }
        let now = monotonic_ns();
        if any {
            seen_any = true;
            last_state_ns = now;
            stale_reported = false;
        } else {
            // Quiet since the last state, or since the start when none came yet: a plant that
            // never started is as gone as one that died.
            let quiet = Duration::from_nanos(now - last_state_ns);
            if let Some(limit) = opts.stale_exit.filter(|l| quiet >= *l) {
                return Err(if seen_any {
                    RigError::PlantGone {
                        quiet_ms: limit.as_millis(),
                    }
                } else {
                    RigError::NoPlant {
                        quiet_ms: limit.as_millis(),
                        service: Topic::State.name(rig),
                    }
                });
            }
            if seen_any && !stale_reported && quiet >= Duration::from_secs(1) {
                on_message("no state from plant-proc for 1 s; waiting");
                stale_reported = true;
            }
        }
    }
    Ok(run_ended)
}
