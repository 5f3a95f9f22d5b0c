//! The ride-comfort study: closed loops of emulator and daemon in one process and what is made
//! of them.
//!
//! - [`sim`]: `rig sim`'s closed loops (one per controller, lockstep, the in-process bus);
//! - [`fragility`] and [`paper`]: experiments made of such loops (gain perturbations, the
//!   paper's conditions);
//! - [`sweep`]: `rig study`, sweeps at scale, sharded and merged;
//! - [`ride`]: the ride figures of one run and their plots;
//! - [`report`]: `rig report`, the figures of the runs side by side, changes against passive;
//! - [`provenance`]: what a run's figures came from (build, command, files and fingerprints);
//! - [`jobs`]: runs on every core, in order.

pub mod fragility;
pub mod jobs;
pub mod paper;
pub mod provenance;
pub mod report;
pub mod ride;
pub mod sim;
pub mod sweep;
