//! The railrig controller daemon and its tools.
//!
//! The daemon (`rig run`: [`daemon`]), its parts (estimation, laws, semi-active and active
//! realisation),
//! the `RigState` stream ([`state`], [`publish`]) and the bus tools (`rig busload`, `rig tour`).
#![deny(missing_docs)]

pub mod active;
pub mod daemon;
pub mod decode;
pub mod estimate;
pub mod fragility;
pub mod inject;
pub mod laws;
pub mod paper;
pub mod publish;
pub mod recording;
pub mod report;
pub mod semiactive;
pub mod signals;
pub mod sim;
pub mod state;
pub mod tour;
pub mod watch;
