//! The in-process bus: a broadcast channel of encoded, timestamped frames.
//!
//! Every party sees every frame sent by the others, in one global order, as on a real CAN bus.
//! The receive queue of each party is bounded; a party that falls behind loses the oldest frames
//! and is told how many ([`BusError::RxOverflow`]), like SocketCAN's receive-queue overflow.
//! Timestamps come from `CLOCK_MONOTONIC`, or from a [`MemClock::Manual`] clock that a lockstep
//! simulation advances, so that recorded runs are identical at any machine speed.

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, OnceLock, Weak};

use tokio::sync::broadcast;

use super::{Bus, BusError, BusStats};
use crate::frame::{CanFrame, TimedFrame, monotonic_ns};

/// Default receive queue per party: 4096 frames, a second of the default schedule.
pub const DEFAULT_CAPACITY: usize = 4096;

/// Where a mem bus takes its frame timestamps from.
#[derive(Debug, Clone)]
pub enum MemClock {
    /// `CLOCK_MONOTONIC`.
    Monotonic,
    /// A simulated clock in ns, advanced by its owner (lockstep runs).
    Manual(Arc<AtomicU64>),
}

impl MemClock {
    fn now_ns(&self) -> u64 {
        match self {
            MemClock::Monotonic => monotonic_ns(),
            MemClock::Manual(t) => t.load(Ordering::Acquire),
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Envelope {
    from: u64,
    frame: TimedFrame,
}

#[derive(Debug)]
struct Shared {
    tx: broadcast::Sender<Envelope>,
    clock: MemClock,
    next_party: AtomicU64,
}

/// One party on an in-process bus.
#[derive(Debug)]
pub struct MemBus {
    spec: String,
    shared: Arc<Shared>,
    party: u64,
    rx: broadcast::Receiver<Envelope>,
    stats: BusStats,
}

fn registry() -> &'static Mutex<HashMap<String, Weak<Shared>>> {
    static REGISTRY: OnceLock<Mutex<HashMap<String, Weak<Shared>>>> = OnceLock::new();
    REGISTRY.get_or_init(Default::default)
}

impl MemBus {
    /// A new bus that no name refers to; more parties come from [`MemBus::join`].
    pub fn new(capacity: usize, clock: MemClock) -> Self {
        let (tx, rx) = broadcast::channel(capacity.max(1));
        let shared = Arc::new(Shared { tx, clock, next_party: AtomicU64::new(1) });
        Self { spec: "mem:<anonymous>".into(), shared, party: 0, rx, stats: BusStats::default() }
    }

    /// Joins the named bus of this process (`mem:NAME`), creating it on first use.
    pub fn open(name: &str) -> Self {
        Self::open_with_capacity(name, DEFAULT_CAPACITY)
    }

    /// [`MemBus::open`], creating the bus (if it is new) with room for `capacity` frames per
    /// receiver: a test that sends a whole recording back to back makes it as large as the
    /// recording, so that a receiver the machine starves for a while still loses nothing.
    pub fn open_with_capacity(name: &str, capacity: usize) -> Self {
        // A poisoned registry only means another thread panicked while holding it; the map
        // itself is still consistent.
        let mut map = registry().lock().unwrap_or_else(|p| p.into_inner());
        map.retain(|_, w| w.strong_count() > 0);
        let shared = match map.get(name).and_then(Weak::upgrade) {
            Some(shared) => shared,
            None => {
                let (tx, _) = broadcast::channel(capacity.max(1));
                let shared = Arc::new(Shared { tx, clock: MemClock::Monotonic, next_party: AtomicU64::new(0) });
                map.insert(name.to_string(), Arc::downgrade(&shared));
                shared
            }
        };
        let party = shared.next_party.fetch_add(1, Ordering::Relaxed);
        let rx = shared.tx.subscribe();
        Self { spec: format!("mem:{name}"), shared, party, rx, stats: BusStats::default() }
    }

    /// How many parties have joined the named bus of this process (0 if none): a test starts
    /// its sender once the receivers it expects are there, instead of sleeping for a guess.
    pub fn parties(name: &str) -> usize {
        let map = registry().lock().unwrap_or_else(|p| p.into_inner());
        map.get(name).and_then(Weak::upgrade).map_or(0, |s| s.tx.receiver_count())
    }

    /// Another party on the same bus. It sees frames sent from now on.
    pub fn join(&self) -> Self {
        let party = self.shared.next_party.fetch_add(1, Ordering::Relaxed);
        Self {
            spec: self.spec.clone(),
            shared: Arc::clone(&self.shared),
            party,
            rx: self.shared.tx.subscribe(),
            stats: BusStats::default(),
        }
    }

    /// Sends without waiting: the in-process bus never blocks a sender.
    pub fn send_now(&mut self, frame: &CanFrame) {
        let tf = TimedFrame { t_ns: self.shared.clock.now_ns(), frame: *frame };
        // `send` fails only when no receiver exists; we hold one ourselves.
        let _ = self.shared.tx.send(Envelope { from: self.party, frame: tf });
        self.stats.tx_frames += 1;
    }

    fn accept(&mut self, env: Envelope) -> Option<TimedFrame> {
        if env.from == self.party {
            return None;
        }
        self.stats.rx_frames += 1;
        Some(env.frame)
    }

    fn overflow(&mut self, dropped: u64) -> BusError {
        self.stats.rx_dropped += dropped;
        BusError::RxOverflow { bus: self.spec.clone(), dropped }
    }
}

impl Bus for MemBus {
    async fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        self.send_now(frame);
        Ok(())
    }

    async fn recv(&mut self) -> Result<TimedFrame, BusError> {
        loop {
            match self.rx.recv().await {
                Ok(env) => {
                    if let Some(f) = self.accept(env) {
                        return Ok(f);
                    }
                }
                Err(broadcast::error::RecvError::Lagged(n)) => return Err(self.overflow(n)),
                // Unreachable while we hold `shared.tx`, but never panic on it.
                Err(broadcast::error::RecvError::Closed) => std::future::pending::<()>().await,
            }
        }
    }

    fn try_recv(&mut self) -> Result<Option<TimedFrame>, BusError> {
        loop {
            match self.rx.try_recv() {
                Ok(env) => {
                    if let Some(f) = self.accept(env) {
                        return Ok(Some(f));
                    }
                }
                Err(broadcast::error::TryRecvError::Lagged(n)) => return Err(self.overflow(n)),
                Err(broadcast::error::TryRecvError::Empty | broadcast::error::TryRecvError::Closed) => {
                    return Ok(None);
                }
            }
        }
    }

    fn spec(&self) -> &str {
        &self.spec
    }

    fn stats(&self) -> BusStats {
        self.stats
    }
}
