//! The plant loop's ends of the rig's services, and the wait for its peers before the first
//! tick.

use super::PlantOptions;
use crate::RigError;
use crate::clock::monotonic_ns;
use cdpr_ipc::IpcError;
use cdpr_ipc::samples::{DisturbanceSample, StateSample, TensionSample};
use cdpr_ipc::services::{self, Service, StopLine, Topic};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// The plant's ends of the rig's services.
pub(super) struct Ports {
    pub state_pub: Publisher<Service, StateSample, ()>,
    pub state_notifier: Notifier<Service>,
    pub tension_sub: Subscriber<Service, TensionSample, ()>,
    pub tension_listener: Listener<Service>,
    pub disturbance_sub: Subscriber<Service, DisturbanceSample, ()>,
    pub stop_line: StopLine,
    /// Whether a controller is there: someone publishes tensions and subscribes to states.
    pub controller_present: Box<dyn Fn() -> bool>,
    /// Receive errors met so far (said in the report).
    pub receive_errors: ReceiveErrors,
}

impl Ports {
    pub fn open(rig: &str) -> Result<(Node<Service>, Self), RigError> {
        let node = services::node("plant")?;
        let state_service = services::pubsub::<StateSample>(&node, rig, Topic::State)?;
        let tension_service = services::pubsub::<TensionSample>(&node, rig, Topic::Tension)?;
        let ports = Ports {
            state_pub: services::publisher::<StateSample>(&node, rig, Topic::State)?,
            state_notifier: services::notifier(&node, rig, Topic::State)?,
            tension_sub: services::subscriber::<TensionSample>(&node, rig, Topic::Tension)?,
            tension_listener: services::listener(&node, rig, Topic::Tension)?,
            disturbance_sub: services::subscriber::<DisturbanceSample>(&node, rig, Topic::Disturbance)?,
            stop_line: StopLine::open(&node, rig)?,
            controller_present: Box::new(move || {
                tension_service.dynamic_config().number_of_publishers() > 0
                    && state_service.dynamic_config().number_of_subscribers() > 0
            }),
            receive_errors: ReceiveErrors::default(),
        };
        Ok((node, ports))
    }

    /// The next disturbance definition, if one is waiting.
    pub fn next_definition(&self) -> Option<DisturbanceSample> {
        next(
            &self.disturbance_sub,
            "receiving a disturbance definition",
            &self.receive_errors,
        )
    }

    /// The next tension sample, if one is waiting.
    pub fn next_tension(&self) -> Option<TensionSample> {
        next(&self.tension_sub, "receiving a tension sample", &self.receive_errors)
    }

    pub fn send(&self, sample: StateSample) -> Result<(), RigError> {
        self.send_quietly(sample)?;
        self.notify_state()
    }

    /// The state sample without its notification (a polling controller takes it from the
    /// subscriber; [`Ports::notify_state`] wakes one that is not polling).
    pub fn send_quietly(&self, sample: StateSample) -> Result<(), RigError> {
        self.state_pub.send_copy(sample).map_err(|source| IpcError::Send {
            what: "sending state",
            source,
        })?;
        Ok(())
    }

    pub fn notify_state(&self) -> Result<(), RigError> {
        self.state_notifier.notify().map_err(|source| IpcError::Notify {
            what: "notifying state",
            source,
        })?;
        Ok(())
    }
}

/// The next sample `sub` holds, copied out, if one is waiting.
/// A receive error (a publisher that died mid-connection, for one) ends that drain: it is
/// counted, the first kept, and said in the report; the loop goes on.
fn next<T: std::fmt::Debug + Copy + ZeroCopySend>(
    sub: &Subscriber<Service, T, ()>,
    what: &'static str,
    book: &ReceiveErrors,
) -> Option<T> {
    match sub.receive() {
        Ok(s) => s.map(|s| *s.payload()),
        Err(source) => {
            book.count.set(book.count.get() + 1);
            if book.first.get().is_none() {
                book.first.set(Some((what, source)));
            }
            None
        }
    }
}

/// Receive errors of a run: how many, and the first (no allocation when one happens).
#[derive(Debug, Default)]
pub(super) struct ReceiveErrors {
    pub count: std::cell::Cell<u64>,
    pub first: std::cell::Cell<Option<(&'static str, iceoryx2::port::ReceiveError)>>,
}

impl ReceiveErrors {
    /// The report's warning, if there were any.
    pub fn warning(&self) -> Option<String> {
        let (what, source) = self.first.take()?;
        let first = IpcError::Receive { what, source };
        Some(format!(
            "{} receive errors (each ended that wait; the loop went on); the first: {first}",
            self.count.get()
        ))
    }
}

/// Waits for a controller (and, if `opts.wait_for_disturbance`, a disturbance definition that
/// `accepts` takes) before the first tick counts; returns the last accepted definition.
pub(super) fn wait_for_peers(
    opts: &PlantOptions,
    ports: &Ports,
    stop: &AtomicBool,
    accepts: fn(&DisturbanceSample) -> bool,
    warnings: &mut Vec<String>,
) -> Result<Option<DisturbanceSample>, RigError> {
    let rig = opts.rig.name.as_str();
    let mut definition = None;
    let give_up = monotonic_ns() + (opts.rig.startup_timeout_s * 1e9) as u64;
    loop {
        if stop.load(Ordering::Relaxed) || ports.stop_line.requested() {
            return Err(RigError::StoppedBeforeStart);
        }
        while let Some(d) = ports.next_definition() {
            let newer = definition
                .as_ref()
                .is_none_or(|old: &DisturbanceSample| d.seq > old.seq);
            if !newer {
                // The history delivered again, or one from the past: the newest counts.
            } else if accepts(&d) {
                definition = Some(d);
            } else {
                warnings.push("refused a malformed disturbance definition".into());
            }
        }
        let controller = (ports.controller_present)();
        if controller && (definition.is_some() || !opts.wait_for_disturbance) {
            break;
        }
        if monotonic_ns() > give_up {
            let waited_s = opts.rig.startup_timeout_s;
            return Err(if controller {
                RigError::NoDisturbance {
                    service: Topic::Disturbance.name(rig),
                    waited_s,
                }
            } else {
                RigError::NoController {
                    service: Topic::Tension.name(rig),
                    waited_s,
                }
            });
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    ports
        .state_pub
        .update_connections()
        .map_err(|source| IpcError::Connect {
            what: "connecting the state publisher",
            source,
        })?;
    Ok(definition)
}
