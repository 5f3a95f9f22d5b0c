//! Transports that carry timestamped frames: one async [`Bus`] trait, two backends.
//!
//! | spec | backend |
//! |---|---|
//! | `socketcan:IFACE` (e.g. `socketcan:vcan0`, `socketcan:can0`) | [`SocketCanBus`], the kernel's CAN stack |
//! | `mem:NAME` | [`MemBus`], an in-process broadcast bus shared by every party that opens `NAME` |
//!
//! Both carry encoded frames, never structs, so code tested over the in-process bus runs
//! unchanged on SocketCAN. Like a CAN socket, a party never receives its own frames.

use std::future::Future;

use crate::frame::{CanFrame, TimedFrame};

pub mod mem;
pub mod socketcan;

pub use self::mem::{MemBus, MemClock};
pub use self::socketcan::SocketCanBus;

/// Errors of opening and using a bus. Each names the interface or bus it concerns.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The spec string is not `socketcan:IFACE` or `mem:NAME`.
    #[error("bad bus spec {spec:?}: {reason} (expected socketcan:IFACE or mem:NAME)")]
    InvalidSpec {
        /// The spec given.
        spec: String,
        /// What is wrong with it.
        #[source]
        reason: SpecError,
    },
    /// The kernel has no interface of that name (ENODEV).
    #[error(
        "CAN interface {iface}: no such device (create it, e.g. `ip link add dev {iface} type vcan && ip link set up {iface}`)"
    )]
    NoSuchInterface {
        /// Interface name.
        iface: String,
    },
    /// The kernel refuses `AF_CAN` sockets (EAFNOSUPPORT): it was built without CAN support or
    /// the `can`/`can-raw` modules are not loaded.
    #[error(
        "CAN interface {iface}: this kernel has no SocketCAN support (address family not supported; load the can and can-raw modules, or run inside a CAN-capable VM)"
    )]
    NoCanSupport {
        /// Interface name.
        iface: String,
    },
    /// The interface exists but is down (ENETDOWN).
    #[error("CAN interface {iface}: network is down")]
    InterfaceDown {
        /// Interface name.
        iface: String,
    },
    /// Frames were lost because this receiver fell behind (kernel or in-process queue full).
    #[error("{bus}: receive queue overflowed, {dropped} frames lost")]
    RxOverflow {
        /// Bus name.
        bus: String,
        /// How many frames were lost.
        dropped: u64,
    },
    /// Any other I/O error.
    #[error("CAN interface {iface}: {source}")]
    Io {
        /// Interface name.
        iface: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
}

/// Counters every bus keeps.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BusStats {
    /// Frames sent.
    pub tx_frames: u64,
    /// Data frames received.
    pub rx_frames: u64,
    /// Frames lost to receive-queue overflow.
    pub rx_dropped: u64,
    /// Received frames that are not classic data frames (remote, error, FD): counted, passed by.
    pub rx_ignored: u64,
}

/// A CAN bus as seen by one party.
pub trait Bus {
    /// Sends one frame.
    fn send(&mut self, frame: &CanFrame) -> impl Future<Output = Result<(), BusError>> + Send;

    /// Waits for the next frame from another party. Cancel-safe: dropping the future loses
    /// nothing.
    fn recv(&mut self) -> impl Future<Output = Result<TimedFrame, BusError>> + Send;

    /// The next frame if one is queued, without waiting.
    fn try_recv(&mut self) -> Result<Option<TimedFrame>, BusError>;

    /// The spec this bus was opened with.
    fn spec(&self) -> &str;

    /// Counters.
    fn stats(&self) -> BusStats;
}

/// A bus of any backend, chosen at run time by a spec string.
#[derive(Debug)]
pub enum AnyBus {
    /// Kernel SocketCAN.
    SocketCan(SocketCanBus),
    /// In-process.
    Mem(MemBus),
}

/// A parsed bus spec.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Spec<'a> {
    /// `socketcan:IFACE`.
    SocketCan(&'a str),
    /// `mem:NAME`.
    Mem(&'a str),
}

/// What is wrong with a bus spec string.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SpecError {
    /// No `backend:name` separator.
    #[error("missing ':'")]
    MissingColon,
    /// Nothing after the colon.
    #[error("empty name")]
    EmptyName,
    /// Longer than the kernel's IFNAMSIZ allows, or with a character no interface name has.
    #[error("not a valid interface name (at most 15 bytes, no '/', ' ' or ':')")]
    InterfaceName,
    /// Neither `socketcan` nor `mem`.
    #[error("unknown backend {0:?}")]
    UnknownBackend(String),
}

/// Checks a spec string without opening anything (for config validation).
pub fn parse_spec(spec: &str) -> Result<Spec<'_>, SpecError> {
    let (kind, name) = spec.split_once(':').ok_or(SpecError::MissingColon)?;
    if name.is_empty() {
        return Err(SpecError::EmptyName);
    }
    match kind {
        "socketcan" => {
            // IFNAMSIZ is 16 including the NUL.
            if name.len() > 15 || name.contains(['/', ' ', ':']) {
                return Err(SpecError::InterfaceName);
            }
            Ok(Spec::SocketCan(name))
        }
        "mem" => Ok(Spec::Mem(name)),
        _ => Err(SpecError::UnknownBackend(kind.to_string())),
    }
}

/// Opens a bus from a spec string (`socketcan:IFACE` or `mem:NAME`).
pub fn open(spec: &str) -> Result<AnyBus, BusError> {
    match parse_spec(spec).map_err(|reason| BusError::InvalidSpec { spec: spec.to_string(), reason })? {
        Spec::SocketCan(name) => SocketCanBus::open(name).map(AnyBus::SocketCan),
        Spec::Mem(name) => Ok(AnyBus::Mem(MemBus::open(name))),
    }
}

impl Bus for AnyBus {
    async fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        match self {
            AnyBus::SocketCan(b) => b.send(frame).await,
            AnyBus::Mem(b) => b.send(frame).await,
        }
    }

    async fn recv(&mut self) -> Result<TimedFrame, BusError> {
        match self {
            AnyBus::SocketCan(b) => b.recv().await,
            AnyBus::Mem(b) => b.recv().await,
        }
    }

    fn try_recv(&mut self) -> Result<Option<TimedFrame>, BusError> {
        match self {
            AnyBus::SocketCan(b) => b.try_recv(),
            AnyBus::Mem(b) => b.try_recv(),
        }
    }

    fn spec(&self) -> &str {
        match self {
            AnyBus::SocketCan(b) => b.spec(),
            AnyBus::Mem(b) => b.spec(),
        }
    }

    fn stats(&self) -> BusStats {
        match self {
            AnyBus::SocketCan(b) => b.stats(),
            AnyBus::Mem(b) => b.stats(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spec_strings_are_validated() {
        for bad in ["vcan0", "socketcan:", "tcp:x", "socketcan:waytoolonginterfacename", "mem:"] {
            let err = open(bad).unwrap_err();
            assert!(matches!(err, BusError::InvalidSpec { .. }), "{bad}: {err}");
            assert!(err.to_string().contains(bad), "{err}");
        }
        assert!(matches!(open("mem:x").unwrap(), AnyBus::Mem(_)));
    }
}
