//! The plant behind one boundary: what the emulator needs of a vehicle, whichever model plays
//! it — the native model ([`NativePlant`]: the 17-DOF vehicle or the paper's design models,
//! chosen by [`crate::BodyModel`]) or a user's FMI co-simulation FMU ([`crate::fmu_plant`]).
//!
//! The emulator owns the bus side (E2E, the drivers' fail-safe, frames, the clock); a plant owns
//! the dynamics and the sensors' values in SI units. One tick is: read the sensors, apply the
//! drivers' commands, step.

use crate::plant::{BodyAccel, Plant, PlantConfig, WheelsetContact};
use crate::sensors::SensorModel;

/// What the running-stability verdict reads of a tick ([`crate::hunting`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StabilitySample {
    /// Lateral acceleration of the bogie frames (front, rear), m/s².
    pub bogie_accel_mps2: [f64; 2],
    /// Per wheelset, front to rear.
    pub wheelsets: [WheelsetContact; 4],
}

/// A plant step that failed: the run ends there, with this message.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("the plant failed at t = {time_s} s: {reason}")]
pub struct PlantFault {
    /// Simulated time of the failed step's start, s.
    pub time_s: f64,
    /// Why, in one line.
    pub reason: String,
}

/// A vehicle the emulator can play.
pub trait PlantModel {
    /// Ticks advanced since the start.
    fn tick(&self) -> u64;
    /// The sensor channels now, as measured (SI, the order of [`crate::sensors::CHANNELS`]),
    /// and which channels are faulty (sent as SNA). Called once per tick, before the step.
    fn sample_sensors(&mut self) -> ([f64; 8], [bool; 8]);
    /// The drivers' commands for the coming tick: coil currents (A) for MR dampers, forces (N)
    /// for force actuators, front and rear.
    fn apply_commands(&mut self, commands: [f64; 2]);
    /// Advances one tick.
    fn step(&mut self) -> Result<(), PlantFault>;
    /// Car-body accelerations after the last step (the report's truth).
    fn body_accelerations(&self) -> BodyAccel;
    /// Damper coil currents now, A (the feedback frame).
    fn damper_currents_a(&self) -> [f64; 2];
    /// Force of the actuators on the car body now, N (the feedback frame; zero with dampers).
    fn actuator_forces_n(&self) -> [f64; 2];
    /// Whether each actuator is at its force or rate limit.
    fn actuator_saturated(&self) -> [bool; 2];
    /// Bogie and wheelset motion for the running-stability verdict, if the plant has it.
    fn stability_sample(&self) -> Option<StabilitySample>;
}

/// The native vehicle model and its sensor model.
pub struct NativePlant {
    plant: Plant,
    sensors: SensorModel,
}

impl NativePlant {
    /// The plant of `cfg` with its sensors (seeded by `sensor_seed`, else the track seed).
    pub fn new(cfg: PlantConfig) -> Self {
        let v = &cfg.vehicle;
        let sensors = SensorModel::new(
            &v.sensors,
            v.geometry.secondary_spring_half_span_m,
            cfg.rate_hz,
            cfg.sensor_seed.unwrap_or(cfg.seed),
        );
        Self { plant: Plant::new(cfg), sensors }
    }

    /// The vehicle model.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The sensor model (fault injection).
    pub fn sensors_mut(&mut self) -> &mut SensorModel {
        &mut self.sensors
    }
}

impl PlantModel for NativePlant {
    fn tick(&self) -> u64 {
        self.plant.tick()
    }

    fn sample_sensors(&mut self) -> ([f64; 8], [bool; 8]) {
        (self.sensors.sample_si(&self.plant), self.sensors.faulty)
    }

    fn apply_commands(&mut self, commands: [f64; 2]) {
        if self.plant.config().lateral.is_force_commanded() {
            self.plant.set_forces(commands);
        } else {
            self.plant.set_currents(commands);
        }
    }

    fn step(&mut self) -> Result<(), PlantFault> {
        self.plant.step();
        Ok(())
    }

    fn body_accelerations(&self) -> BodyAccel {
        self.plant.body_accelerations()
    }

    fn damper_currents_a(&self) -> [f64; 2] {
        self.plant.damper_currents_a()
    }

    fn actuator_forces_n(&self) -> [f64; 2] {
        self.plant.actuator_forces_n()
    }

    fn actuator_saturated(&self) -> [bool; 2] {
        self.plant.actuator_saturated()
    }

    fn stability_sample(&self) -> Option<StabilitySample> {
        let qdd = self.plant.qdd();
        Some(StabilitySample {
            bogie_accel_mps2: [qdd[crate::model::dof::y_t(0)], qdd[crate::model::dof::y_t(1)]],
            wheelsets: self.plant.wheelset_contact(),
        })
    }
}
