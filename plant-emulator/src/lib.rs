//! The railrig plant: the vehicle that the controller under test drives.
//!
//! - [`vehicle`]: the vehicle file every crate reads;
//! - [`model`]: the 17-DOF lateral multi-body model (linear part, eigen-analysis, hunting speed);
//! - [`plant`]: the model in time (full right-hand side, MR dampers, the integrators);
//! - [`exponential`]: the exact discretisation of the linear part the default integrator uses;
//! - [`hunting`]: the running-instability criterion and the nonlinear critical speed (run-down);
//! - [`fft`]: FFT plans shared by the runs of a process;
//! - [`track`]: German track spectra and deterministic inputs;
//! - [`wheel_rail`]: creep saturation and flange contact beyond the linear model;
//! - [`damper`]: Bouc–Wen and Bingham MR dampers and the damper test bench;
//! - [`sensors`]: accelerometers, gyro and stroke sensors as the DBC carries them;
//! - [`comfort`]: r.m.s. and Sperling index;
//! - [`emulator`]: the emulator process on a CAN bus (lockstep or real time).
#![deny(missing_docs)]

mod biquad;
pub mod boundary;
pub mod comfort;
pub mod damper;
pub mod design_body;
pub mod emulator;
pub mod exponential;
pub mod fft;
pub mod fmu_export;
pub mod fmu_map;
pub mod fmu_plant;
pub mod hunting;
mod memo;
pub mod model;
pub mod plant;
pub mod sensors;
pub mod track;
pub mod vehicle;
pub mod wheel_rail;

/// The FMU importer, re-exported for the emulator's users.
pub use fmu;
pub use plant::{BodyModel, Integrator, LateralDampers, Plant, PlantConfig};
pub use vehicle::{Vehicle, VehicleError};
