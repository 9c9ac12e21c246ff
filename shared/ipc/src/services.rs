//! Service names and the QoS settings every process opens them with (one place, so that every
//! opener's requirements agree: iceoryx2 refuses an open whose settings differ).
//!
//! Every service of a rig instance is named `cdpr/<rig>/<service>`; two rigs (or two tests)
//! with different names never see each other. The state and tension services each have an
//! event service of the same name, notified after every sample, that the peer waits on.

use crate::IpcError;
use crate::samples::{DisturbanceSample, GainsReplySample, GainsSample, StateSample, StopSample, TensionSample};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use std::fmt::Debug;

pub type Service = ipc::Service;

/// The six services of a rig.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Topic {
    /// Plant to controller, every tick ([`StateSample`]).
    State,
    /// Controller to plant, every tick ([`TensionSample`]).
    Tension,
    /// disturbance-proc to plant ([`DisturbanceSample`]).
    Disturbance,
    /// tuner-proc to controller ([`GainsSample`]).
    Gains,
    /// Controller to pushers: each push accepted or refused, and why ([`GainsReplySample`]).
    GainsReply,
    /// Any process to all ([`StopSample`]).
    Stop,
}

impl Topic {
    pub fn suffix(self) -> &'static str {
        match self {
            Topic::State => "state",
            Topic::Tension => "tension",
            Topic::Disturbance => "disturbance",
            Topic::Gains => "gains",
            Topic::GainsReply => "gains_reply",
            Topic::Stop => "stop",
        }
    }

    /// `cdpr/<rig>/<service>`.
    pub fn name(self, rig: &str) -> String {
        format!("cdpr/{rig}/{}", self.suffix())
    }

    /// Publishers a topic admits: one plant publishes states and one controller tensions (real
    /// winches must never take commands from two controllers); a second one is refused when
    /// it creates its publisher. The other topics take several.
    pub fn max_publishers(self) -> usize {
        match self {
            Topic::State | Topic::Tension | Topic::GainsReply => 1,
            Topic::Disturbance | Topic::Gains | Topic::Stop => 4,
        }
    }

    /// (subscriber buffer, history): per-tick topics keep a few samples so a briefly delayed
    /// reader loses none; definitions (disturbance, gains) keep the last one for late joiners.
    fn buffering(self) -> (usize, usize) {
        match self {
            Topic::State | Topic::Tension => (64, 0),
            Topic::Disturbance | Topic::Gains => (4, 1),
            Topic::Stop => (4, 0),
            // A pusher subscribes before it pushes: no history needed, a few in flight.
            Topic::GainsReply => (8, 0),
        }
    }
}

/// A node of this rig, quiet unless `IOX2_LOG_LEVEL` says otherwise, with our own signal
/// handling (ctrlc), and with dead nodes' resources cleaned on creation (iceoryx2's default).
pub fn node(name: &str) -> Result<Node<Service>, IpcError> {
    set_log_level_from_env_or(LogLevel::Error);
    let node_name: NodeName = name.try_into().map_err(|source| IpcError::NodeName {
        name: name.into(),
        source,
    })?;
    NodeBuilder::new()
        .name(&node_name)
        .config(&Config::default())
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Service>()
        .map_err(|source| IpcError::Node {
            name: name.into(),
            source,
        })
}

/// The publish-subscribe service of `topic`, opened or created with the rig's settings.
pub fn pubsub<T: Debug + ZeroCopySend>(
    node: &Node<Service>,
    rig: &str,
    topic: Topic,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Service, T, ()>, IpcError> {
    let name = topic.name(rig);
    let service_name: ServiceName = name.as_str().try_into().map_err(|source| IpcError::ServiceName {
        name: name.clone(),
        source,
    })?;
    let (buffer, history) = topic.buffering();
    node.service_builder(&service_name)
        .publish_subscribe::<T>()
        .max_publishers(topic.max_publishers())
        .max_subscribers(8)
        .max_nodes(16)
        .subscriber_max_buffer_size(buffer)
        .history_size(history)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|source| IpcError::OpenPubSub { service: name, source })
}

/// The event service paired with `topic`.
pub fn event(
    node: &Node<Service>,
    rig: &str,
    topic: Topic,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<Service>, IpcError> {
    let name = topic.name(rig);
    let service_name: ServiceName = name.as_str().try_into().map_err(|source| IpcError::ServiceName {
        name: name.clone(),
        source,
    })?;
    node.service_builder(&service_name)
        .event()
        .max_notifiers(4)
        .max_listeners(8)
        .max_nodes(16)
        .open_or_create()
        .map_err(|source| IpcError::OpenEvent { service: name, source })
}

/// A publisher of `topic` that never blocks the sender (a slow reader loses its oldest sample).
pub fn publisher<T: Debug + ZeroCopySend>(
    node: &Node<Service>,
    rig: &str,
    topic: Topic,
) -> Result<Publisher<Service, T, ()>, IpcError> {
    pubsub::<T>(node, rig, topic)?
        .publisher_builder()
        .backpressure_strategy(BackpressureStrategy::DiscardData)
        .create()
        .map_err(|e| {
            let holder = match topic {
                Topic::State => Some("a plant (plant-proc or a bridge to the drives)"),
                Topic::Tension => Some("a controller (controller-proc)"),
                _ => None,
            };
            match (e, holder) {
                (iceoryx2::port::publisher::PublisherCreateError::ExceedsMaxSupportedPublishers, Some(holder)) => {
                    IpcError::Taken {
                        rig: rig.into(),
                        holder,
                        service: topic.name(rig),
                    }
                }
                (source, _) => IpcError::Publisher {
                    service: topic.name(rig),
                    source,
                },
            }
        })
}

pub fn subscriber<T: Debug + ZeroCopySend>(
    node: &Node<Service>,
    rig: &str,
    topic: Topic,
) -> Result<Subscriber<Service, T, ()>, IpcError> {
    let (buffer, history) = topic.buffering();
    let service = pubsub::<T>(node, rig, topic)?;
    let mut b = service.subscriber_builder().buffer_size(buffer);
    if history > 0 {
        b = b.history_request(history);
    }
    b.create().map_err(|source| IpcError::Subscriber {
        service: topic.name(rig),
        source,
    })
}

pub fn notifier(node: &Node<Service>, rig: &str, topic: Topic) -> Result<Notifier<Service>, IpcError> {
    event(node, rig, topic)?
        .notifier_builder()
        .create()
        .map_err(|source| IpcError::Notifier {
            service: topic.name(rig),
            source,
        })
}

pub fn listener(node: &Node<Service>, rig: &str, topic: Topic) -> Result<Listener<Service>, IpcError> {
    event(node, rig, topic)?
        .listener_builder()
        .create()
        .map_err(|source| IpcError::Listener {
            service: topic.name(rig),
            source,
        })
}

/// The type each topic carries, for documentation and type checks.
pub fn payload_type(topic: Topic) -> &'static str {
    match topic {
        Topic::State => std::any::type_name::<StateSample>(),
        Topic::Tension => std::any::type_name::<TensionSample>(),
        Topic::Disturbance => std::any::type_name::<DisturbanceSample>(),
        Topic::Gains => std::any::type_name::<GainsSample>(),
        Topic::GainsReply => std::any::type_name::<GainsReplySample>(),
        Topic::Stop => std::any::type_name::<StopSample>(),
    }
}

/// The stop topic's two ends: ask everyone to stop, and see whether anyone asked.
pub struct StopLine {
    publisher: Publisher<Service, StopSample, ()>,
    subscriber: Subscriber<Service, StopSample, ()>,
}

impl StopLine {
    pub fn open(node: &Node<Service>, rig: &str) -> Result<Self, IpcError> {
        Ok(Self {
            publisher: publisher(node, rig, Topic::Stop)?,
            subscriber: subscriber(node, rig, Topic::Stop)?,
        })
    }

    /// Asks every process of the rig to stop.
    pub fn request(&self) {
        // Best effort: the peers may already be gone.
        let _ = self.publisher.send_copy(StopSample {
            pid: u64::from(std::process::id()),
        });
    }

    /// Whether another process asked to stop (our own requests are ignored).
    pub fn requested(&self) -> bool {
        let me = u64::from(std::process::id());
        let mut asked = false;
        while let Ok(Some(s)) = self.subscriber.receive() {
            asked |= s.payload().pid != me;
        }
        asked
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::samples::StateSample;

    /// The state sample's layout under an older version's name.
    #[derive(Debug, Clone, Copy, ZeroCopySend)]
    #[repr(C)]
    #[type_name("cdpr::StateSample.v0")]
    struct RenamedState([u64; 20]);

    /// The right name over a layout of another size.
    #[derive(Debug, Clone, Copy, ZeroCopySend)]
    #[repr(C)]
    #[type_name("cdpr::StateSample.v1")]
    struct ShorterState([u64; 19]);

    #[test]
    fn a_service_opened_with_another_layout_is_refused_by_name() {
        let rig = format!("layout-test-{}", std::process::id());
        let node = super::node("layout-test").expect("node");
        let _open = pubsub::<StateSample>(&node, &rig, Topic::State).expect("the rig's own layout");
        assert_eq!(std::mem::size_of::<RenamedState>(), std::mem::size_of::<StateSample>());
        for refused in [
            pubsub::<RenamedState>(&node, &rig, Topic::State).map(|_| ()),
            pubsub::<ShorterState>(&node, &rig, Topic::State).map(|_| ()),
        ] {
            let e = refused.expect_err("another layout opened the rig's state service");
            assert!(
                matches!(e, IpcError::OpenPubSub { .. }) && e.to_string().contains(&Topic::State.name(&rig)),
                "{e}"
            );
        }
    }
}
