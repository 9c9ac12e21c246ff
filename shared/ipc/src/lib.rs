//! cdpr-rig's IPC contract: the sample layouts that cross process boundaries and the iceoryx2
//! services they travel on, with the one set of settings every process opens them with.
//!
//! This is the hardware boundary: a bridge to real winch drives depends on this crate alone
//! (and iceoryx2), not on the model, the tuner or the configuration. `docs/ipc.md` documents
//! every field and the timing contract.

pub mod samples;
pub mod services;

use iceoryx2::node::NodeCreationFailure;
use iceoryx2::port::listener::ListenerCreateError;
use iceoryx2::port::notifier::{NotifierCreateError, NotifierNotifyError};
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::port::update_connections::ConnectionFailure;
use iceoryx2::port::{ReceiveError, SendError};
use iceoryx2::prelude::SemanticStringError;
use iceoryx2::service::builder::event::EventOpenOrCreateError;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError;
use iceoryx2::service::service_name::ServiceNameError;

/// An iceoryx2 operation that failed: one variant per operation, with what it was done on and
/// iceoryx2's own error (its enum, kept, shown as iceoryx2 names it).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum IpcError {
    #[error("iceoryx2: {name:?} is not a valid node name: {source:?}")]
    NodeName { name: String, source: SemanticStringError },
    #[error("iceoryx2: cannot create the node {name}: {source:?}")]
    Node { name: String, source: NodeCreationFailure },
    #[error("iceoryx2: {name:?} is not a valid service name: {source:?}")]
    ServiceName { name: String, source: ServiceNameError },
    #[error("iceoryx2: cannot open service {service}: {source:?}")]
    OpenPubSub {
        service: String,
        source: PublishSubscribeOpenOrCreateError,
    },
    #[error("iceoryx2: cannot open event service {service}: {source:?}")]
    OpenEvent {
        service: String,
        source: EventOpenOrCreateError,
    },
    #[error("iceoryx2: rig {rig:?} already has {holder} publishing on {service} (one per rig)")]
    Taken {
        rig: String,
        holder: &'static str,
        service: String,
    },
    #[error("iceoryx2: cannot create a publisher on {service}: {source:?}")]
    Publisher {
        service: String,
        source: PublisherCreateError,
    },
    #[error("iceoryx2: cannot create a subscriber on {service}: {source:?}")]
    Subscriber {
        service: String,
        source: SubscriberCreateError,
    },
    #[error("iceoryx2: cannot create a notifier on {service}: {source:?}")]
    Notifier {
        service: String,
        source: NotifierCreateError,
    },
    #[error("iceoryx2: cannot create a listener on {service}: {source:?}")]
    Listener {
        service: String,
        source: ListenerCreateError,
    },
    #[error("iceoryx2: {what}: {source:?}")]
    Send { what: &'static str, source: SendError },
    #[error("iceoryx2: {what}: {source:?}")]
    Notify {
        what: &'static str,
        source: NotifierNotifyError,
    },
    #[error("iceoryx2: {what}: {source:?}")]
    Receive { what: &'static str, source: ReceiveError },
    #[error("iceoryx2: {what}: {source:?}")]
    Connect {
        what: &'static str,
        source: ConnectionFailure,
    },
}
