//! railrig's control cycle as an FMI 3.0 co-simulation FMU.
//!
//! The binary of the FMU `rig export-fmu` writes ([`rig::controller_fmu`] has the variables
//! and the timing). An instance loads `resources/controller.toml` with the daemon's own
//! loader — gain certificates re-verified, limits taken from the DBC and the configuration —
//! and runs [`rig::daemon::core::Controller`] once per control period on simulated time (the
//! FMU's time is the only clock: lockstep). The inputs go to the core as the emulator's
//! sensor frames, the outputs come from the command frame the core sends.

use std::path::PathBuf;

use dbc::{ActuatorCommand, DamperCommand, E2eTx, SensorFront, SensorRear, TimedFrame, TypedMessage};
use fmu::export::{CoSimulation, Logger, Phase};
use rig::controller_fmu as spec;
use rig::daemon::config::{ActuatorChoice, DaemonConfig, LoopClock};
use rig::daemon::core::{Controller, CoreSettings};

/// One instance of the controller.
pub struct Instance {
    logger: Logger,
    cfg: DaemonConfig,
    core: Controller,
    tx_front: E2eTx,
    tx_rear: E2eTx,
    range: [(f64, f64); 8],
    period_ns: u64,
    /// The communication point now, in control periods from the start.
    k: u64,
    /// The sensor inputs, SI, in [`dbc::sensors::CHANNELS`] order (held between sets).
    inputs: [f64; 8],
    /// An input was set at this instant (its cycle has not run yet).
    inputs_fresh: bool,
    /// The cycle of this instant has run.
    cycle_done: bool,
    command: [f64; 2],
    force_demand_n: [f64; 2],
    mode: i32,
    faults: i32,
    phase: Phase,
}

fn core_of(cfg: &DaemonConfig) -> Result<Controller, String> {
    let mut settings = CoreSettings::from_config(cfg);
    settings.clock = LoopClock::Lockstep;
    Controller::new(settings, cfg.law.clone(), cfg.table.clone(), cfg.limits).map_err(|e| e.to_string())
}

fn initial_command(cfg: &DaemonConfig) -> [f64; 2] {
    match cfg.actuator {
        ActuatorChoice::SemiActive => [cfg.passive_current_a; 2],
        ActuatorChoice::Active => [0.0; 2],
    }
}

impl Instance {
    /// One control cycle at the present instant on the held inputs: the sensor frames in, the
    /// command frame out and decoded.
    fn cycle(&mut self) -> Result<(), String> {
        let t_ns = self.k * self.period_ns;
        let (front, rear) = dbc::sensors::frames_of(&self.inputs, &self.range);
        let f = self.tx_front.encode(&front).map_err(|e| format!("SensorFront: {e}"))?;
        let r = self.tx_rear.encode(&rear).map_err(|e| format!("SensorRear: {e}"))?;
        self.core.offer(&TimedFrame { frame: f, t_ns });
        if !self.core.offer(&TimedFrame { frame: r, t_ns }) {
            return Err("internal: the sensor frames did not complete a cycle".into());
        }
        let out = self.core.run_cycle(t_ns);
        let frame = out.command.ok_or("the command frame could not be encoded")?;
        self.command = match self.cfg.actuator {
            ActuatorChoice::SemiActive => {
                let c = DamperCommand::decode(&frame).map_err(|e| format!("DamperCommand: {e}"))?;
                [c.current_front_a, c.current_rear_a]
            }
            ActuatorChoice::Active => {
                let c = ActuatorCommand::decode(&frame).map_err(|e| format!("ActuatorCommand: {e}"))?;
                [c.force_front_n, c.force_rear_n]
            }
        };
        let state = self.core.after_send(t_ns).state;
        self.force_demand_n = state.force_demand_n;
        self.mode = i32::from(state.mode);
        self.faults = i32::from(state.faults);
        self.cycle_done = true;
        self.inputs_fresh = false;
        Ok(())
    }

    /// An instance of `cfg` at time 0, before initialisation: what instantiation and
    /// `fmi3Reset` both give.
    fn new(cfg: DaemonConfig, logger: Logger) -> Result<Self, String> {
        Ok(Instance {
            logger,
            core: core_of(&cfg)?,
            period_ns: (1e9 / cfg.rate_hz).round() as u64,
            command: initial_command(&cfg),
            cfg,
            tx_front: E2eTx::for_message::<SensorFront>(),
            tx_rear: E2eTx::for_message::<SensorRear>(),
            range: dbc::sensors::dbc_ranges(),
            k: 0,
            inputs: [0.0; 8],
            inputs_fresh: false,
            cycle_done: false,
            force_demand_n: [0.0; 2],
            mode: 0,
            faults: 0,
            phase: Phase::Instantiated,
        })
    }
}

impl CoSimulation for Instance {
    const INSTANTIATION_TOKEN: &'static str = spec::INSTANTIATION_TOKEN;

    fn instantiate(resources: PathBuf, logger: Logger) -> Result<Self, String> {
        let path = resources.join(spec::CONFIG_FILE);
        Self::new(DaemonConfig::load(&path).map_err(|e| e.to_string())?, logger)
    }

    fn logger(&self) -> &Logger {
        &self.logger
    }

    fn enter_initialization(&mut self, start_time_s: f64) -> Result<(), String> {
        if start_time_s != 0.0 {
            return Err(format!("start time {start_time_s} s: the controller starts at time 0"));
        }
        self.phase = Phase::Initialization;
        Ok(())
    }

    fn exit_initialization(&mut self) -> Result<(), String> {
        self.phase = Phase::Step;
        Ok(())
    }

    fn do_step(&mut self, current_s: f64, step_s: f64) -> Result<bool, String> {
        if self.phase != Phase::Step {
            return Err("doStep outside step mode".into());
        }
        let period_s = self.period_ns as f64 * 1e-9;
        let now_s = self.k as f64 * period_s;
        if (current_s - now_s).abs() > 1e-9 * period_s.max(now_s) {
            return Err(format!("doStep from {current_s} s: the controller is at {now_s} s"));
        }
        let n = (step_s / period_s).round();
        if !(n >= 1.0 && (n * period_s - step_s).abs() <= 1e-9 * step_s.max(period_s) && n <= 1e9) {
            return Err(format!(
                "communication step {step_s} s: must be a whole number of control periods ({period_s} s)"
            ));
        }
        // This instant's cycle (if no output read ran it), then one per further period on the
        // held inputs: a sampled controller between communication points.
        if !self.cycle_done {
            self.cycle()?;
        }
        for _ in 1..n as u64 {
            self.k += 1;
            self.cycle()?;
        }
        self.k += 1;
        self.cycle_done = false;
        self.inputs_fresh = false;
        Ok(false)
    }

    fn terminate(&mut self) -> Result<(), String> {
        self.phase = Phase::Terminated;
        Ok(())
    }

    fn reset(&mut self) -> Result<(), String> {
        *self = Self::new(self.cfg.clone(), self.logger)?;
        Ok(())
    }

    fn get_f64(&mut self, vr: u32) -> Result<f64, String> {
        if self.phase == Phase::Step && self.inputs_fresh && !self.cycle_done && vr >= spec::VR_COMMAND[0] {
            self.cycle()?;
        }
        match vr {
            0 => Ok(self.k as f64 * self.period_ns as f64 * 1e-9),
            vr if spec::INPUT_VRS.contains(&vr) => Ok(self.inputs[(vr - 1) as usize]),
            vr if spec::VR_COMMAND.contains(&vr) => Ok(self.command[(vr - spec::VR_COMMAND[0]) as usize]),
            vr if spec::VR_FORCE_DEMAND.contains(&vr) => {
                Ok(self.force_demand_n[(vr - spec::VR_FORCE_DEMAND[0]) as usize])
            }
            other => Err(format!("no Float64 variable {other}")),
        }
    }

    fn set_f64(&mut self, vr: u32, x: f64) -> Result<(), String> {
        if !spec::INPUT_VRS.contains(&vr) {
            return Err(format!("variable {vr} is not an input"));
        }
        if !x.is_finite() {
            return Err(format!("input {} = {x}: not a finite value", dbc::sensors::CHANNELS[(vr - 1) as usize]));
        }
        if self.cycle_done {
            return Err(format!(
                "input {} set at t = {} s after the cycle of that instant ran (its outputs were read): set every input, then read the outputs, then step",
                dbc::sensors::CHANNELS[(vr - 1) as usize],
                self.k as f64 * self.period_ns as f64 * 1e-9
            ));
        }
        self.inputs[(vr - 1) as usize] = x;
        self.inputs_fresh = self.phase == Phase::Step;
        Ok(())
    }

    fn get_i32(&mut self, vr: u32) -> Result<i32, String> {
        if self.phase == Phase::Step && self.inputs_fresh && !self.cycle_done {
            self.cycle()?;
        }
        match vr {
            spec::VR_MODE => Ok(self.mode),
            spec::VR_FAULTS => Ok(self.faults),
            other => Err(format!("no Int32 variable {other}")),
        }
    }
}

fmu::fmi3_cosimulation!(crate::Instance);
