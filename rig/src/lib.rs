//! The railrig controller daemon and its tools.
//!
//! The daemon (`rig run`: [`daemon`]), its parts (estimation, laws, semi-active and active
//! realisation),
//! the `RigState` stream ([`state`], [`publish`]) and the bus tools (`rig busload`, `rig tour`).
#![deny(missing_docs)]

pub mod active;
pub mod cli;
pub mod cmd;
pub mod controller_fmu;
pub mod daemon;
pub mod decode;
pub mod estimate;
#[cfg(feature = "study")]
pub mod fragility;
#[cfg(feature = "tools")]
pub mod inject;
pub mod laws;
#[cfg(feature = "live")]
pub mod live;
#[cfg(feature = "monitor")]
pub mod monitor;
#[cfg(feature = "study")]
pub mod paper;
pub mod publish;
pub mod recording;
#[cfg(feature = "study")]
pub mod report;
pub mod semiactive;
#[cfg(feature = "study")]
pub mod sim;
pub mod state;
#[cfg(feature = "study")]
pub mod study;
#[cfg(feature = "tools")]
pub mod tour;
pub mod watch;
