//! The `railrig/state` iceoryx2 service: the daemon's publisher and the subscribers of the
//! logger and `rig watch`. One function builds the service so that both ends agree on its
//! settings (iceoryx2 refuses to open a service with incompatible ones).
//!
//! Overflow policy: **safe overflow on** — a subscriber whose buffer is full loses its oldest
//! sample, the publisher never waits. Subscribers see the loss as a gap in `RigState::cycle`
//! and count it. Backpressure is set to `DiscardData` as well, so no setting can make the
//! publisher retry.

use iceoryx2::node::NodeCreationFailure;
use iceoryx2::port::ReceiveError;
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::subscriber::{Subscriber, SubscriberCreateError};
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError;

use crate::daemon::state::RigState;

/// Samples a subscriber can queue: 4 s at 1 kHz, so a logger that stalls for less than that
/// loses nothing.
pub const SUBSCRIBER_BUFFER: usize = 4096;
/// Subscribers at once (logger, `rig watch`, a spare).
pub const MAX_SUBSCRIBERS: usize = 4;

/// Why the service could not be set up or read, with iceoryx2's own error as the source.
#[derive(Debug, thiserror::Error)]
pub enum PublishError {
    /// The service name is not a valid iceoryx2 name.
    #[error("iceoryx2 service {service}: invalid service name")]
    ServiceName {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: iceoryx2::service::service_name::ServiceNameError,
    },
    /// The node name is not a valid iceoryx2 name.
    #[error("iceoryx2 service {service}: invalid node name {node}")]
    NodeName {
        /// Service name.
        service: String,
        /// Node name.
        node: String,
        /// iceoryx2's reason.
        #[source]
        source: SemanticStringError,
    },
    /// The node (this process's iceoryx2 presence) could not be created.
    #[error("iceoryx2 service {service}: node {node} not created")]
    Node {
        /// Service name.
        service: String,
        /// Node name.
        node: String,
        /// iceoryx2's reason.
        #[source]
        source: NodeCreationFailure,
    },
    /// The service could not be opened or created (e.g. another one of that name with other
    /// settings).
    #[error("iceoryx2 service {service}: not opened or created")]
    OpenOrCreate {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: PublishSubscribeOpenOrCreateError,
    },
    /// No publisher port on the service.
    #[error("iceoryx2 service {service}: publisher not created")]
    Publisher {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: PublisherCreateError,
    },
    /// No subscriber port on the service.
    #[error("iceoryx2 service {service}: subscriber not created")]
    Subscriber {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: SubscriberCreateError,
    },
    /// A subscriber's receive failed.
    #[error("iceoryx2 service {service}: receive failed")]
    Receive {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: ReceiveError,
    },
}

/// What a publisher did with the states it was given.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PublishCounts {
    /// Samples sent.
    pub published: u64,
    /// No sample could be loaned from the shared-memory segment (all loaned, or the segment
    /// gone): the state was dropped before it was written.
    pub loan_failed: u64,
    /// Written but not delivered (e.g. the connection to a subscriber broke).
    pub send_failed: u64,
}

impl PublishCounts {
    /// Samples not published, for either reason.
    pub fn failed(&self) -> u64 {
        self.loan_failed + self.send_failed
    }
}

type Service = iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, RigState, ()>;

/// Quiets iceoryx2's own logger (it would warn about its missing config file on every start).
pub fn quiet_iceoryx() {
    set_log_level_from_env_or(LogLevel::Error);
}

fn node_and_service(name: &str, node_name: &str) -> Result<(Node<ipc::Service>, Service), PublishError> {
    quiet_iceoryx();
    let service_name =
        ServiceName::new(name).map_err(|source| PublishError::ServiceName { service: name.to_string(), source })?;
    let node = NodeBuilder::new()
        .name(&NodeName::new(node_name).map_err(|source| PublishError::NodeName {
            service: name.to_string(),
            node: node_name.to_string(),
            source,
        })?)
        // The daemon handles SIGINT/SIGTERM itself (fail-safe command before exit).
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|source| PublishError::Node { service: name.to_string(), node: node_name.to_string(), source })?;
    let service = node
        .service_builder(&service_name)
        .publish_subscribe::<RigState>()
        .enable_safe_overflow(true)
        .subscriber_max_buffer_size(SUBSCRIBER_BUFFER)
        .history_size(0)
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_publishers(2)
        .open_or_create()
        .map_err(|source| PublishError::OpenOrCreate { service: name.to_string(), source })?;
    Ok((node, service))
}

/// Where the daemon puts each cycle's state.
pub trait StateSink {
    /// Publishes one cycle. Never blocks; a failure is counted, not returned.
    fn publish(&mut self, state: &RigState);
    /// What became of the states so far.
    fn counts(&self) -> PublishCounts;
}

/// A sink chosen at run time (iceoryx2 or none) is a sink.
impl<S: StateSink + ?Sized> StateSink for Box<S> {
    fn publish(&mut self, state: &RigState) {
        (**self).publish(state);
    }
    fn counts(&self) -> PublishCounts {
        (**self).counts()
    }
}

/// No publication (publishing disabled).
#[derive(Debug, Default)]
pub struct NoSink;

impl StateSink for NoSink {
    fn publish(&mut self, _: &RigState) {}
    fn counts(&self) -> PublishCounts {
        PublishCounts::default()
    }
}

/// The iceoryx2 publisher.
pub struct StatePublisher {
    _node: Node<ipc::Service>,
    _service: Service,
    publisher: Publisher<ipc::Service, RigState, ()>,
    counts: PublishCounts,
}

impl StatePublisher {
    /// Opens (or creates) the service and a publisher on it.
    pub fn new(service: &str) -> Result<Self, PublishError> {
        let (node, svc) = node_and_service(service, "rig-run")?;
        let publisher = svc
            .publisher_builder()
            .max_loaned_samples(2)
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|source| PublishError::Publisher { service: service.into(), source })?;
        Ok(Self { _node: node, _service: svc, publisher, counts: PublishCounts::default() })
    }
}

impl StateSink for StatePublisher {
    fn publish(&mut self, state: &RigState) {
        // Loan from the preallocated shared-memory segment, write in place, send: no copy
        // beyond the one write. iceoryx2 0.10 allocates one `Rc` on the heap per loan (the
        // sample's shared state; upstream eclipse-iceoryx/iceoryx2#101) and frees it at the
        // send: the one heap call of the running loop (`rig/tests/no_alloc.rs` holds it to that).
        match self.publisher.loan_uninit() {
            Ok(sample) => match sample.write_payload(*state).send() {
                Ok(_) => self.counts.published += 1,
                Err(_) => self.counts.send_failed += 1,
            },
            Err(_) => self.counts.loan_failed += 1,
        }
    }
    fn counts(&self) -> PublishCounts {
        self.counts
    }
}

/// A subscriber that counts what it missed (gaps in the cycle number).
pub struct StateSubscriber {
    service: String,
    _node: Node<ipc::Service>,
    _service: Service,
    subscriber: Subscriber<ipc::Service, RigState, ()>,
    last_cycle: Option<u64>,
    received: u64,
    missed: u64,
    restarts: u64,
}

impl StateSubscriber {
    /// Opens (or creates: the daemon may start later) the service and subscribes.
    pub fn new(service: &str, node_name: &str) -> Result<Self, PublishError> {
        let (node, svc) = node_and_service(service, node_name)?;
        let subscriber = svc
            .subscriber_builder()
            .buffer_size(SUBSCRIBER_BUFFER)
            .create()
            .map_err(|source| PublishError::Subscriber { service: service.into(), source })?;
        Ok(Self {
            service: service.into(),
            _node: node,
            _service: svc,
            subscriber,
            last_cycle: None,
            received: 0,
            missed: 0,
            restarts: 0,
        })
    }

    /// The next sample, if any. Gaps in the cycle number are counted as missed; a cycle number
    /// that goes back is a daemon restart (counted, not a loss).
    pub fn try_next(&mut self) -> Result<Option<RigState>, PublishError> {
        let sample = self
            .subscriber
            .receive()
            .map_err(|source| PublishError::Receive { service: self.service.clone(), source })?;
        let Some(sample) = sample else { return Ok(None) };
        let s = *sample.payload();
        match self.last_cycle {
            Some(last) if s.cycle > last => self.missed += s.cycle - last - 1,
            Some(_) => self.restarts += 1,
            None => {}
        }
        self.last_cycle = Some(s.cycle);
        self.received += 1;
        Ok(Some(s))
    }

    /// (received, missed, daemon restarts seen).
    pub fn counts(&self) -> (u64, u64, u64) {
        (self.received, self.missed, self.restarts)
    }
}
