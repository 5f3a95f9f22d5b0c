//! railrig's vehicle as an FMI 3.0 co-simulation FMU.
//!
//! The binary of the FMU `plant-emulator export-fmu` writes: every function of
//! `fmi3Functions.h` is exported (importers such as FMPy look them all up); co-simulation ones
//! run [`plant_emulator::boundary::NativePlant`], the rest return `fmi3Error`. The vehicle file
//! and the actuator kind come from the FMU's `resources/`; the variables from
//! [`plant_emulator::fmu_export`], the same table the model description is written from.
//!
//! One internal step is the vehicle's 1 ms tick: a communication step must be a whole number of
//! ticks. Within a step the inputs are held; the sensor model is sampled after every tick, as
//! the emulator samples it before each tick's frames, so the FMU's outputs at a communication
//! point are the values the emulator would put on the bus at that tick.

use std::ffi::{CStr, CString, c_char};
use std::path::PathBuf;

use fmu::export::{CoSimulation, Logger, Phase};
use plant_emulator::boundary::{NativePlant, PlantModel};
use plant_emulator::fmu_export as spec;
use plant_emulator::track::TrackKind;
use plant_emulator::vehicle::ActuatorKind;
use plant_emulator::{LateralDampers, PlantConfig, Vehicle};

/// Which value references below 60 are outputs (looked up per value read, every tick).
static IS_OUTPUT: std::sync::LazyLock<[bool; 60]> = std::sync::LazyLock::new(|| {
    let mut is = [false; 60];
    for v in spec::outputs() {
        is[v.vr as usize] = true;
    }
    is
});

/// One instance of the vehicle.
pub struct Instance {
    logger: Logger,
    vehicle: Vehicle,
    actuator: ActuatorKind,
    speed_m_per_s: f64,
    track: CString,
    track_seed: u64,
    noise_seed: u64,
    duration_s: f64,
    inputs: [f64; 2],
    plant: Option<NativePlant>,
    /// Output values by value reference (20–59).
    outputs: [f64; 60],
    phase: Phase,
}

impl Instance {
    fn start(&mut self) -> Result<(), String> {
        let track_text = self.track.to_str().map_err(|_| "track is not UTF-8".to_string())?;
        let track = TrackKind::parse(track_text)?;
        let v = self.speed_m_per_s;
        if !(v.is_finite() && (1.0 / 3.6..=1000.0 / 3.6).contains(&v)) {
            return Err(format!("speed_m_per_s = {v}: must be in [{:.4}, {:.2}]", 1.0 / 3.6, 1000.0 / 3.6));
        }
        if !(self.duration_s.is_finite() && self.duration_s > 0.0 && self.duration_s <= 86_400.0) {
            return Err(format!("duration_s = {}: must be in (0, 86400]", self.duration_s));
        }
        let mut vehicle = self.vehicle.clone();
        vehicle.operation.speed_m_per_s = v;
        vehicle.actuator.kind = self.actuator;
        let lateral = LateralDampers::of_vehicle(&vehicle);
        let mut cfg = PlantConfig::new(vehicle, track, self.track_seed, self.duration_s, lateral);
        cfg.sensor_seed = Some(self.noise_seed);
        let mut plant = NativePlant::new(cfg);
        spec::sample_outputs(&mut plant, &mut self.outputs);
        self.plant = Some(plant);
        Ok(())
    }

    fn before_start(&self) -> bool {
        matches!(self.phase, Phase::Instantiated | Phase::Initialization)
    }
}

fn read_resources(dir: &std::path::Path) -> Result<(Vehicle, ActuatorKind), String> {
    let vehicle_path = dir.join("vehicle.toml");
    let text = std::fs::read_to_string(&vehicle_path).map_err(|e| format!("{}: {e}", vehicle_path.display()))?;
    let vehicle = Vehicle::from_toml_str(&text, &vehicle_path.display().to_string()).map_err(|e| e.to_string())?;
    let kind_path = dir.join("actuator.txt");
    let kind_text = std::fs::read_to_string(&kind_path).map_err(|e| format!("{}: {e}", kind_path.display()))?;
    let actuator =
        ActuatorKind::parse(kind_text.trim()).ok_or_else(|| format!("{}: unknown actuator", kind_path.display()))?;
    Ok((vehicle, actuator))
}

impl CoSimulation for Instance {
    const INSTANTIATION_TOKEN: &'static str = spec::INSTANTIATION_TOKEN;

    fn instantiate(resources: PathBuf, logger: Logger) -> Result<Self, String> {
        let (vehicle, actuator) = read_resources(&resources)?;
        Ok(Instance {
            logger,
            speed_m_per_s: vehicle.operation.speed_m_per_s,
            vehicle,
            actuator,
            track: c"low".into(),
            track_seed: 1,
            noise_seed: 1,
            duration_s: 60.0,
            inputs: [0.0; 2],
            plant: None,
            outputs: [0.0; 60],
            phase: Phase::Instantiated,
        })
    }

    fn logger(&self) -> &Logger {
        &self.logger
    }

    fn enter_initialization(&mut self, start_time_s: f64) -> Result<(), String> {
        if start_time_s != 0.0 {
            return Err("the vehicle starts at time 0".into());
        }
        self.phase = Phase::Initialization;
        Ok(())
    }

    fn exit_initialization(&mut self) -> Result<(), String> {
        self.start()?;
        self.phase = Phase::Step;
        Ok(())
    }

    fn do_step(&mut self, _current_s: f64, step_s: f64) -> Result<bool, String> {
        if self.phase != Phase::Step {
            return Err("doStep outside step mode".into());
        }
        let plant = self.plant.as_mut().ok_or("doStep before initialisation")?;
        let ticks = (step_s * 1000.0).round();
        if !(ticks >= 1.0 && (ticks / 1000.0 - step_s).abs() <= 1e-9 * step_s.max(1e-3) && ticks <= 1e9) {
            return Err(format!("communication step {step_s} s: must be a whole number of 1 ms ticks"));
        }
        for _ in 0..ticks as u64 {
            plant.apply_commands(self.inputs);
            let _ = plant.step();
            spec::sample_outputs(plant, &mut self.outputs);
        }
        Ok(false)
    }

    fn terminate(&mut self) -> Result<(), String> {
        self.phase = Phase::Terminated;
        Ok(())
    }

    fn reset(&mut self) -> Result<(), String> {
        self.plant = None;
        self.inputs = [0.0; 2];
        self.phase = Phase::Instantiated;
        Ok(())
    }

    fn get_f64(&mut self, vr: u32) -> Result<f64, String> {
        Ok(match vr {
            0 => self.plant.as_ref().map_or(0.0, |p| p.tick() as f64 / 1000.0),
            1 => self.speed_m_per_s,
            5 => self.duration_s,
            10 | 11 => self.inputs[(vr - 10) as usize],
            vr @ 20..=59 if IS_OUTPUT[vr as usize] => self.outputs[vr as usize],
            other => return Err(format!("no Float64 variable {other}")),
        })
    }

    fn set_f64(&mut self, vr: u32, x: f64) -> Result<(), String> {
        match vr {
            1 if self.before_start() => self.speed_m_per_s = x,
            5 if self.before_start() => self.duration_s = x,
            10 | 11 if x.is_finite() => self.inputs[(vr - 10) as usize] = x,
            10 | 11 => return Err(format!("input {vr} = {x} is not finite")),
            other => return Err(format!("variable {other} cannot be set now")),
        }
        Ok(())
    }

    fn get_u64(&mut self, vr: u32) -> Result<u64, String> {
        match vr {
            3 => Ok(self.track_seed),
            4 => Ok(self.noise_seed),
            other => Err(format!("no UInt64 variable {other}")),
        }
    }

    fn set_u64(&mut self, vr: u32, x: u64) -> Result<(), String> {
        if !self.before_start() {
            return Err("the seeds are fixed parameters".into());
        }
        match vr {
            3 => self.track_seed = x,
            4 => self.noise_seed = x,
            other => return Err(format!("no UInt64 variable {other}")),
        }
        Ok(())
    }

    fn get_string(&mut self, vr: u32) -> Result<*const c_char, String> {
        match vr {
            2 => Ok(self.track.as_ptr()),
            other => Err(format!("no String variable {other}")),
        }
    }

    fn set_string(&mut self, vr: u32, x: &CStr) -> Result<(), String> {
        if !self.before_start() {
            return Err("the track is a fixed parameter".into());
        }
        match vr {
            2 => self.track = x.to_owned(),
            other => return Err(format!("no String variable {other}")),
        }
        Ok(())
    }
}

fmu::fmi3_cosimulation!(crate::Instance);
