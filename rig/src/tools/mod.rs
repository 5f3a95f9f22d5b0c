//! Bench tools, not for a vehicle's bus: `rig inject` (the EN 50159 threats put into a protected
//! stream) and `rig tour` (the bus contract at work in one process).

pub mod inject;
pub mod tour;
