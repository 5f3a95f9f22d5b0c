//! A user's FMI co-simulation FMU as the plant, through its map ([`crate::fmu_map`]).
//!
//! Per tick: the drivers' commands are written to the FMU's inputs, the FMU steps
//! `steps_per_tick` communication steps (at times k·h, as FMPy's fixed-step master steps), and
//! every mapped output is read in one call. A step that fails (Discard, Error, Fatal), an FMU
//! that ends the simulation, or a non-finite output is a [`PlantFault`]: the emulator ends the
//! run there and says so on the bus.

use crate::boundary::{PlantFault, PlantModel, StabilitySample};
use crate::fmu_map::{FmuMap, ParamSource, RunValues};
use crate::plant::{BodyAccel, WheelsetContact};

/// Why an FMU plant could not start.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// Instantiation, a parameter, or initialisation failed.
    #[error(transparent)]
    Fmu(#[from] fmu::FmuError),
    /// An output is not finite after initialisation.
    #[error("{0}")]
    Output(String),
}

/// The FMU plant.
pub struct FmuPlant {
    instance: fmu::Instance,
    map: FmuMap,
    /// Value references read after each step, and their values.
    read_vrs: Vec<u32>,
    read: Vec<f64>,
    /// Names of `read_vrs`, for messages.
    read_names: Vec<String>,
    steps: u64,
    ticks: u64,
    commands: [f64; 2],
    force_commanded: bool,
    sensors: [f64; 8],
    body: BodyAccel,
}

impl FmuPlant {
    /// Instantiates `fmu`, sets the map's parameters (the run's values for `run.KEY`),
    /// initialises it and reads the first outputs.
    pub fn new(fmu: &fmu::Fmu, map: FmuMap, run: &RunValues, force_commanded: bool) -> Result<Self, StartError> {
        let mut instance = fmu.instantiate("railrig-plant")?;
        for (var, source) in &map.parameters {
            let value = match source {
                ParamSource::Literal(v) => v.clone(),
                ParamSource::Run(key) => run.get(key),
            };
            instance.set_value(var, &value)?;
        }
        instance.initialize(0.0, Some(run.duration_s))?;
        let md = fmu.description();
        let mut read_vrs: Vec<u32> = map.sensors.iter().chain(&map.truth).map(|b| b.vr).collect();
        read_vrs.extend(map.feedback.iter().flatten().map(|b| b.vr));
        if let Some(s) = &map.stability {
            read_vrs.extend(s.iter().map(|b| b.vr));
        }
        let read_names = read_vrs
            .iter()
            .map(|vr| {
                md.variables
                    .iter()
                    .find(|v| v.value_reference == *vr)
                    .map_or_else(|| vr.to_string(), |v| v.name.clone())
            })
            .collect();
        let mut p = Self {
            read: vec![0.0; read_vrs.len()],
            read_vrs,
            read_names,
            instance,
            map,
            steps: 0,
            ticks: 0,
            commands: [0.0; 2],
            force_commanded,
            sensors: [0.0; 8],
            body: BodyAccel { lateral_mps2: 0.0, front_mps2: 0.0, rear_mps2: 0.0, yaw_radps2: 0.0, roll_radps2: 0.0 },
        };
        p.read_outputs().map_err(|f| StartError::Output(f.reason))?;
        Ok(p)
    }

    /// The messages the FMU logged last.
    pub fn messages(&self) -> Vec<String> {
        self.instance.messages()
    }

    fn time_s(&self) -> f64 {
        self.steps as f64 * self.map.step_s
    }

    fn fault(&self, reason: String) -> PlantFault {
        PlantFault { time_s: self.time_s(), reason }
    }

    fn read_outputs(&mut self) -> Result<(), PlantFault> {
        let vrs = std::mem::take(&mut self.read_vrs);
        let mut read = std::mem::take(&mut self.read);
        let r = self.instance.get_f64(&vrs, &mut read);
        self.read_vrs = vrs;
        self.read = read;
        r.map_err(|e| self.fault(e.to_string()))?;
        if let Some(k) = self.read.iter().position(|x| !x.is_finite()) {
            return Err(self.fault(format!("the FMU's output {} is {}", self.read_names[k], self.read[k])));
        }
        for k in 0..8 {
            self.sensors[k] = self.map.sensors[k].apply(self.read[k]);
        }
        let t: [f64; 5] = std::array::from_fn(|k| self.map.truth[k].apply(self.read[8 + k]));
        self.body =
            BodyAccel { lateral_mps2: t[0], front_mps2: t[1], rear_mps2: t[2], yaw_radps2: t[3], roll_radps2: t[4] };
        Ok(())
    }

    /// The mapped feedback value `k` ([`crate::fmu_map::FEEDBACK_KEYS`]), if mapped.
    fn feedback(&self, k: usize) -> Option<f64> {
        self.map.feedback[k]?;
        let before = self.map.feedback[..k].iter().flatten().count();
        Some(self.map.feedback[k].map_or(0.0, |b| b.apply(self.read[13 + before])))
    }
}

impl PlantModel for FmuPlant {
    fn tick(&self) -> u64 {
        self.ticks
    }

    fn sample_sensors(&mut self) -> ([f64; 8], [bool; 8]) {
        (self.sensors, [false; 8])
    }

    fn apply_commands(&mut self, commands: [f64; 2]) {
        self.commands = commands;
    }

    fn step(&mut self) -> Result<(), PlantFault> {
        let inputs = [self.map.commands[0].apply(self.commands[0]), self.map.commands[1].apply(self.commands[1])];
        let vrs = [self.map.commands[0].vr, self.map.commands[1].vr];
        self.instance.set_f64(&vrs, &inputs).map_err(|e| self.fault(e.to_string()))?;
        for _ in 0..self.map.steps_per_tick {
            let t = self.time_s();
            let next = (self.steps + 1) as f64 * self.map.step_s;
            let stepped = self.instance.do_step(t, next - t).map_err(|e| self.fault(e.to_string()))?;
            if let Some(at) = stepped.terminated_at_s {
                return Err(self.fault(format!("the FMU ended the simulation at t = {at} s")));
            }
            self.steps += 1;
        }
        self.ticks += 1;
        self.read_outputs()
    }

    fn body_accelerations(&self) -> BodyAccel {
        self.body
    }

    fn damper_currents_a(&self) -> [f64; 2] {
        let commanded = if self.force_commanded { [0.0; 2] } else { self.commands };
        [self.feedback(0).unwrap_or(commanded[0]), self.feedback(1).unwrap_or(commanded[1])]
    }

    fn actuator_forces_n(&self) -> [f64; 2] {
        let commanded = if self.force_commanded { self.commands } else { [0.0; 2] };
        [self.feedback(2).unwrap_or(commanded[0]), self.feedback(3).unwrap_or(commanded[1])]
    }

    fn actuator_saturated(&self) -> [bool; 2] {
        [self.feedback(4).is_some_and(|x| x > 0.5), self.feedback(5).is_some_and(|x| x > 0.5)]
    }

    fn stability_sample(&self) -> Option<StabilitySample> {
        let s = self.map.stability.as_ref()?;
        let base = 13 + self.map.feedback.iter().flatten().count();
        let x: [f64; 10] = std::array::from_fn(|k| s[k].apply(self.read[base + k]));
        Some(StabilitySample {
            bogie_accel_mps2: [x[0], x[1]],
            wheelsets: std::array::from_fn(|j| WheelsetContact { offset_m: x[2 + j], track_shift_n: x[6 + j] }),
        })
    }
}
