//! The `railrig/state` iceoryx2 service: the daemon's publisher and the subscribers of the
//! logger and `rig watch`. One function builds the service so that both ends agree on its
//! settings (iceoryx2 refuses to open a service with incompatible ones).
//!
//! Overflow policy: **safe overflow on** — a subscriber whose buffer is full loses its oldest
//! sample, the publisher never waits. Subscribers see the loss as a gap in `RigState::cycle`
//! and count it. Backpressure is set to `DiscardData` as well, so no setting can make the
//! publisher retry.

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use crate::state::RigState;

/// Samples a subscriber can queue: 4 s at 1 kHz, so a logger that stalls for less than that
/// loses nothing.
pub const SUBSCRIBER_BUFFER: usize = 4096;
/// Subscribers at once (logger, `rig watch`, a spare).
pub const MAX_SUBSCRIBERS: usize = 4;

/// Why the service could not be set up.
#[derive(Debug, thiserror::Error)]
#[error("iceoryx2 service {service}: {message}")]
pub struct PublishError {
    /// Service name.
    pub service: String,
    /// What failed.
    pub message: String,
}

type Service = iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, RigState, ()>;

/// Quiets iceoryx2's own logger (it would warn about its missing config file on every start).
pub fn quiet_iceoryx() {
    set_log_level_from_env_or(LogLevel::Error);
}

fn node_and_service(name: &str, node_name: &str) -> Result<(Node<ipc::Service>, Service), PublishError> {
    quiet_iceoryx();
    let err = |m: String| PublishError { service: name.to_string(), message: m };
    let service_name = ServiceName::new(name).map_err(|e| err(format!("invalid name: {e:?}")))?;
    let node = NodeBuilder::new()
        .name(&NodeName::new(node_name).map_err(|e| err(format!("{e:?}")))?)
        // The daemon handles SIGINT/SIGTERM itself (fail-safe command before exit).
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| err(format!("node: {e:?}")))?;
    let service = node
        .service_builder(&service_name)
        .publish_subscribe::<RigState>()
        .enable_safe_overflow(true)
        .subscriber_max_buffer_size(SUBSCRIBER_BUFFER)
        .history_size(0)
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_publishers(2)
        .open_or_create()
        .map_err(|e| err(format!("open or create: {e:?}")))?;
    Ok((node, service))
}

/// Where the daemon puts each cycle's state.
pub trait StateSink {
    /// Publishes one cycle. Never blocks; a failure is counted, not returned.
    fn publish(&mut self, state: &RigState);
    /// (published, failed) so far.
    fn counts(&self) -> (u64, u64);
}

/// No publication (publishing disabled).
#[derive(Debug, Default)]
pub struct NoSink;

impl StateSink for NoSink {
    fn publish(&mut self, _: &RigState) {}
    fn counts(&self) -> (u64, u64) {
        (0, 0)
    }
}

/// The iceoryx2 publisher.
pub struct StatePublisher {
    _node: Node<ipc::Service>,
    _service: Service,
    publisher: Publisher<ipc::Service, RigState, ()>,
    published: u64,
    failed: u64,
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
            .map_err(|e| PublishError { service: service.into(), message: format!("publisher: {e:?}") })?;
        Ok(Self { _node: node, _service: svc, publisher, published: 0, failed: 0 })
    }
}

impl StateSink for StatePublisher {
    fn publish(&mut self, state: &RigState) {
        // Loan from the preallocated shared-memory segment, write in place, send: no copy
        // beyond the one write, no allocation.
        match self.publisher.loan_uninit() {
            Ok(sample) => match sample.write_payload(*state).send() {
                Ok(_) => self.published += 1,
                Err(_) => self.failed += 1,
            },
            Err(_) => self.failed += 1,
        }
    }
    fn counts(&self) -> (u64, u64) {
        (self.published, self.failed)
    }
}

/// A subscriber that counts what it missed (gaps in the cycle number).
pub struct StateSubscriber {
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
            .map_err(|e| PublishError { service: service.into(), message: format!("subscriber: {e:?}") })?;
        Ok(Self { _node: node, _service: svc, subscriber, last_cycle: None, received: 0, missed: 0, restarts: 0 })
    }

    /// The next sample, if any. Gaps in the cycle number are counted as missed; a cycle number
    /// that goes back is a daemon restart (counted, not a loss).
    pub fn try_next(&mut self) -> Result<Option<RigState>, PublishError> {
        let sample = self
            .subscriber
            .receive()
            .map_err(|e| PublishError { service: String::new(), message: format!("receive: {e:?}") })?;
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
