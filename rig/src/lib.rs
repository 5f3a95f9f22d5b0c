//! The railrig controller daemon and its tools, one folder per role:
//!
//! - [`daemon`]: `rig run` — configuration, the control cycle and its phases (estimation, laws,
//!   semi-active and active realisation, supervision), the event loop, the `RigState` stream;
//! - [`recording`]: `rig log`, `record`, `replay`, `convert`, `decode`;
//! - [`views`]: `rig watch` (and its Foxglove server), `rig monitor`;
//! - [`study`]: `rig sim`, `rig report`, `rig study` (workstation builds only);
//! - [`tools`]: `rig inject`, `rig tour` (bench tools);
//! - [`controller_fmu`]: the control cycle as an FMI 3.0 FMU (`rig export-fmu`);
//! - [`cmd`] and [`cli`]: one function per subcommand, and the values the command line takes.
#![deny(missing_docs)]

pub mod cli;
pub mod cmd;
pub mod controller_fmu;
pub mod daemon;
pub mod recording;
#[cfg(feature = "study")]
pub mod study;
#[cfg(feature = "tools")]
pub mod tools;
pub mod views;
