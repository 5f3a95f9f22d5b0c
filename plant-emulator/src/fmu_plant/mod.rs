//! A user's FMI co-simulation FMU as the plant, through its map ([`crate::fmu_map`]).
//!
//! Per tick: the drivers' commands are written to the FMU's inputs, the FMU steps
//! `steps_per_tick` communication steps (at times k·h, as FMPy's fixed-step master steps), and
//! every mapped output is read in one call. A step that fails (Discard, Error, Fatal), an FMU
//! that ends the simulation, or a non-finite output is a [`PlantFault`]: the emulator ends the
//! run there and says so on the bus.

pub mod host;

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

/// Where the FMU runs.
enum Engine {
    /// In this process.
    Local(fmu::Instance),
    /// In a child process ([`crate::fmu_plant::host`]): a crash or a hang in the FMU's code ends that
    /// process, not this one.
    Child(crate::fmu_plant::host::Child),
}

/// The FMU plant.
pub struct FmuPlant {
    engine: Engine,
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
        let mut p = Self::with_engine(Engine::Local(instance), fmu.description(), map, force_commanded);
        p.read_outputs().map_err(|f| StartError::Output(f.reason))?;
        Ok(p)
    }

    /// The FMU plant in a child process: `exe` (this program, which must hand its
    /// [`crate::fmu_plant::host::SUBCOMMAND`] to [`crate::fmu_plant::host::serve`]) opens the FMU and steps
    /// it; a step that takes longer than `step_limit` of wall time is a hang: the child is
    /// killed and the run ends with that reason.
    pub fn in_child(
        exe: &std::path::Path,
        fmu: &fmu::Fmu,
        map: FmuMap,
        run: &RunValues,
        force_commanded: bool,
        step_limit: std::time::Duration,
    ) -> Result<Self, StartError> {
        let n = read_count(&map);
        let (child, first) =
            crate::fmu_plant::host::Child::spawn(exe, fmu.path(), &map.path, run, force_commanded, n, step_limit)
                .map_err(StartError::Output)?;
        let mut p = Self::with_engine(Engine::Child(child), fmu.description(), map, force_commanded);
        p.read.copy_from_slice(&first);
        p.map_read().map_err(|f| StartError::Output(f.reason))?;
        Ok(p)
    }

    fn with_engine(engine: Engine, md: &fmu::ModelDescription, map: FmuMap, force_commanded: bool) -> Self {
        let read_vrs = read_vrs(&map);
        let read_names = read_vrs
            .iter()
            .map(|vr| {
                md.variables
                    .iter()
                    .find(|v| v.value_reference == *vr)
                    .map_or_else(|| vr.to_string(), |v| v.name.clone())
            })
            .collect();
        Self {
            read: vec![0.0; read_vrs.len()],
            read_vrs,
            read_names,
            engine,
            map,
            steps: 0,
            ticks: 0,
            commands: [0.0; 2],
            force_commanded,
            sensors: [0.0; 8],
            body: BodyAccel { lateral_mps2: 0.0, front_mps2: 0.0, rear_mps2: 0.0, yaw_radps2: 0.0, roll_radps2: 0.0 },
        }
    }

    /// The FMU's outputs as last read, raw (before the map's scales), in the order of the map's
    /// sensors, truth, feedback and stability channels.
    pub fn raw_outputs(&self) -> &[f64] {
        &self.read
    }

    fn time_s(&self) -> f64 {
        self.steps as f64 * self.map.step_s
    }

    fn fault(&self, reason: String) -> PlantFault {
        PlantFault { time_s: self.time_s(), reason }
    }

    fn read_outputs(&mut self) -> Result<(), PlantFault> {
        let Engine::Local(instance) = &mut self.engine else { return Ok(()) };
        let r = instance.get_f64(&self.read_vrs, &mut self.read);
        r.map_err(|e| self.fault(e.to_string()))?;
        self.map_read()
    }

    /// Checks the raw outputs and maps them.
    fn map_read(&mut self) -> Result<(), PlantFault> {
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

/// The value references a plant reads after each step, in [`FmuPlant::raw_outputs`]' order.
fn read_vrs(map: &FmuMap) -> Vec<u32> {
    let mut vrs: Vec<u32> = map.sensors.iter().chain(&map.truth).map(|b| b.vr).collect();
    vrs.extend(map.feedback.iter().flatten().map(|b| b.vr));
    if let Some(s) = &map.stability {
        vrs.extend(s.iter().map(|b| b.vr));
    }
    vrs
}

/// How many values a step reads.
pub fn read_count(map: &FmuMap) -> usize {
    read_vrs(map).len()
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
        let t0 = self.time_s();
        match &mut self.engine {
            Engine::Local(instance) => {
                let inputs =
                    [self.map.commands[0].apply(self.commands[0]), self.map.commands[1].apply(self.commands[1])];
                let vrs = [self.map.commands[0].vr, self.map.commands[1].vr];
                let fault = |reason: String| PlantFault { time_s: t0, reason };
                instance.set_f64(&vrs, &inputs).map_err(|e| fault(e.to_string()))?;
                for _ in 0..self.map.steps_per_tick {
                    let t = self.steps as f64 * self.map.step_s;
                    let next = (self.steps + 1) as f64 * self.map.step_s;
                    let stepped =
                        instance.do_step(t, next - t).map_err(|e| PlantFault { time_s: t, reason: e.to_string() })?;
                    if let Some(at) = stepped.terminated_at_s {
                        return Err(PlantFault {
                            time_s: t,
                            reason: format!("the FMU ended the simulation at t = {at} s"),
                        });
                    }
                    self.steps += 1;
                }
                self.ticks += 1;
                self.read_outputs()
            }
            Engine::Child(child) => {
                child.step(self.commands, &mut self.read).map_err(|reason| PlantFault { time_s: t0, reason })?;
                self.steps += u64::from(self.map.steps_per_tick);
                self.ticks += 1;
                self.map_read()
            }
        }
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
