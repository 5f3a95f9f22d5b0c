//! What a person watches: `rig watch` (the RigState stream, twice a second), its Foxglove
//! server (`rig watch --foxglove`) and `rig monitor` (every DBC message on a bus, decoded).

#[cfg(feature = "live")]
pub mod live;
#[cfg(feature = "monitor")]
pub mod monitor;
pub mod watch;
