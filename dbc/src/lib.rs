//! The railrig bus contract.
//!
//! Every frame on the rig's CAN bus is defined in `dbc/railrig.dbc`; this crate is the only code
//! that knows byte layouts. It holds:
//!
//! - [`messages`]: one typed struct per DBC message, generated at build time (physical values in
//!   SI units; encoding matches cantools byte for byte, rounding included);
//! - [`e2e`]: counter + CRC protection and the receiver's EN 50159 threat classification;
//! - [`busload`]: the worst-case load of the DBC's schedule;
//! - [`transport`]: the async [`Bus`] trait with SocketCAN and in-process backends;
//! - [`candump`]: can-utils log files;
//! - [`shutdown`] and [`deadline`]: the one stop signal, and the one moving timer, that the
//!   daemon and the emulator select on.
//!
//! ```
//! use dbc::{Bus, E2eRx, E2eTx, MemBus, MemClock, SensorFront, TypedMessage};
//!
//! # tokio_test_block(async {
//! let mut emulator = MemBus::new(64, MemClock::Monotonic);
//! let mut rig = emulator.join();
//! let mut tx = E2eTx::for_message::<SensorFront>();
//! let sample = SensorFront { body_accel_front_mps2: 0.125, ..Default::default() };
//! emulator.send(&tx.encode(&sample).unwrap()).await.unwrap();
//!
//! let got = rig.recv().await.unwrap();
//! let mut rx = E2eRx::new(SensorFront::spec(), 3_000_000).unwrap();
//! assert!(rx.check(&got).is_usable());
//! assert_eq!(SensorFront::decode(&got.frame).unwrap(), sample);
//! # });
//! # fn tokio_test_block(f: impl std::future::Future<Output = ()>) {
//! #     tokio::runtime::Builder::new_current_thread().build().unwrap().block_on(f)
//! # }
//! ```
#![deny(missing_docs)]

pub mod busload;
pub mod candump;
pub mod codec;
pub mod deadline;
pub mod e2e;
pub mod frame;
pub mod messages;
pub mod sensors;
pub mod shutdown;
pub mod transport;

pub use codec::{DecodeError, EncodeError, MessageSpec, SignalSpec, TypedMessage};
pub use deadline::Deadline;
pub use e2e::{E2eCounters, E2eRx, E2eStatus, E2eTx};
pub use frame::{CanFrame, CanId, TimedFrame, monotonic_ns, realtime_ns};
pub use messages::*;
pub use transport::{AnyBus, Bus, BusError, BusStats, MemBus, MemClock, SocketCanBus, open};

/// The DBC text this crate was generated from, for tools that want to show or export it.
pub const DBC_TEXT: &str = include_str!("../railrig.dbc");

/// A message of the DBC by name.
pub fn message_by_name(name: &str) -> Option<&'static MessageSpec> {
    MESSAGES.iter().find(|m| m.name == name)
}

/// A message of the DBC by identifier.
pub fn message_by_id(id: CanId) -> Option<&'static MessageSpec> {
    MESSAGES.iter().find(|m| m.id == id)
}
