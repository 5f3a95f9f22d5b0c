//! The emulator on a CAN bus: each tick it publishes the E2E-protected sensor frames, takes the
//! damper commands (E2E-checked), runs the damper drivers' fail-safe logic, and advances the plant.
//!
//! - **Lockstep**: tick k+1 is computed only after the command answering tick k's sensor frames
//!   arrived (valid or rejected by the E2E check; or `lockstep_wait` of wall time passed, counted
//!   as a missed command), so a run is identical at any machine speed.
//! - **Real time**: ticks on absolute deadlines; commands are taken as they come; a tick that
//!   starts more than a period late is counted as an overrun and the missed periods are skipped,
//!   not queued.
//!
//! The drivers behave like real ones: a command that fails its E2E check is ignored; with no
//! valid command for `command_timeout_s` (simulated time) an MR damper driver applies its
//! fail-safe current, an active actuator's driver zero force (the passive damper remains), and
//! says so in the feedback frame, until valid commands return. Which command a vehicle takes
//! (`DamperCommand` currents or `ActuatorCommand` forces) follows its `[actuator] kind`.

use std::future::Future;
use std::time::Duration;

use dbc::e2e::{E2eRx, E2eStatus, E2eTx};
use dbc::{
    ActuatorCommand, ActuatorFeedback, Bus, BusError, ClockMode, DamperCommand, DamperFeedback, Deadline,
    EmulatorState, EmulatorStatus, SensorFront, SensorRear, TypedMessage,
};

use crate::boundary::{NativePlant, PlantFault, PlantModel};
use crate::plant::{Plant, PlantConfig};
use crate::sensors::SensorModel;

/// How the emulator advances time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Clock {
    /// Wait for the controller each tick.
    Lockstep,
    /// Absolute deadlines at the control rate.
    Realtime,
}

/// Emulator settings.
#[derive(Debug, Clone)]
pub struct EmulatorConfig {
    /// The plant.
    pub plant: PlantConfig,
    /// Clock.
    pub clock: Clock,
    /// Lockstep: longest wall-clock wait for a command before the tick goes on without one.
    pub lockstep_wait: Duration,
    /// Stop after this many ticks (the plant's duration by default).
    pub ticks: u64,
    /// Keep the car-body accelerations and applied currents of every tick (for in-process
    /// studies and tests; off for the emulator process).
    pub record: bool,
}

/// One tick as recorded with [`EmulatorConfig::record`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickRecord {
    /// Car-body accelerations after the tick.
    pub body: crate::plant::BodyAccel,
    /// Currents the drivers applied during the tick, A (zero with force actuators).
    pub currents_a: [f64; 2],
    /// Force commands the actuator drivers applied during the tick, N (zero with MR dampers).
    pub force_commands_n: [f64; 2],
    /// Forces of the actuators on the car body after the tick, N (zero with MR dampers).
    pub actuator_forces_n: [f64; 2],
    /// The drivers were in fail-safe.
    pub failsafe: bool,
}

impl EmulatorConfig {
    /// Defaults: ticks from the plant's duration, 1 s lockstep wait.
    pub fn new(plant: PlantConfig, clock: Clock) -> Self {
        let ticks = (plant.duration_s * plant.rate_hz).round() as u64;
        Self { plant, clock, lockstep_wait: Duration::from_secs(1), ticks, record: false }
    }
}

/// What a run did.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct Summary {
    /// Ticks simulated.
    pub ticks: u64,
    /// Frames the bus accepted (sensor, feedback, status): what a recorder on the bus must hold.
    pub frames_sent: u64,
    /// Valid commands applied.
    pub commands_ok: u64,
    /// Commands rejected by the E2E check.
    pub commands_rejected: u64,
    /// Ticks without a valid command (lockstep waits that timed out, or real-time ticks).
    pub commands_missed: u64,
    /// Ticks with a damper driver in fail-safe.
    pub failsafe_ticks: u64,
    /// Real-time overruns (late ticks).
    pub overruns: u64,
    /// Frames received that were not damper commands.
    pub other_frames: u64,
    /// Receive overflows reported by the bus (frames lost).
    pub rx_lost: u64,
    /// Frames the bus refused to send (interface down): the vehicle keeps running.
    pub tx_errors: u64,
    /// Receive errors other than overflow (interface down): retried.
    pub rx_errors: u64,
    /// Stopped by the shutdown signal.
    pub interrupted: bool,
}

/// How a run on a bus ended.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The plant failed; the emulator said `Fault` on the bus and stopped.
    #[error(transparent)]
    Plant(#[from] PlantFault),
}

impl std::fmt::Display for Summary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "plant-emulator: {} ticks ({:.3} s), frames sent {}, commands ok {}, rejected {}, missed {}, fail-safe ticks {}, overruns {}, rx lost {}, tx errors {}, rx errors {}{}",
            self.ticks,
            self.ticks as f64 / 1000.0,
            self.frames_sent,
            self.commands_ok,
            self.commands_rejected,
            self.commands_missed,
            self.failsafe_ticks,
            self.overruns,
            self.rx_lost,
            self.tx_errors,
            self.rx_errors,
            if self.interrupted { ", interrupted" } else { "" }
        )
    }
}

/// The drivers' view of the command stream: coil currents (A) for MR dampers, forces (N) for
/// force actuators.
#[derive(Debug, Clone)]
struct Drivers {
    rx: E2eRx,
    /// The command frame these drivers take.
    command_id: dbc::CanId,
    commands: [f64; 2],
    last_valid_tick: Option<u64>,
    timeout_ticks: u64,
    /// What a driver applies without valid commands: the passive-equivalent current, or zero force.
    failsafe_command: f64,
    failsafe: bool,
}

impl Drivers {
    fn in_failsafe(&self, tick: u64) -> bool {
        match self.last_valid_tick {
            None => true,
            Some(t) => tick.saturating_sub(t) > self.timeout_ticks,
        }
    }

    fn applied(&mut self, tick: u64) -> [f64; 2] {
        self.failsafe = self.in_failsafe(tick);
        if self.failsafe { [self.failsafe_command; 2] } else { self.commands }
    }
}

/// One emulator: a plant ([`NativePlant`] unless another is given), E2E senders, drivers.
pub struct Emulator<P: PlantModel = NativePlant> {
    cfg: EmulatorConfig,
    plant: P,
    /// The sensor signals' DBC ranges: values are saturated there before encoding.
    sensor_range: [(f64, f64); 8],
    /// The plant's failure, once it failed: no tick is made after it.
    fault: Option<PlantFault>,
    tx_front: E2eTx,
    tx_rear: E2eTx,
    tx_feedback: E2eTx,
    tx_status: E2eTx,
    drivers: Drivers,
    summary: Summary,
    records: Vec<TickRecord>,
    /// What the running-stability verdict needs, recorded with the tick records.
    stability: crate::hunting::StabilityRecorder,
}

fn tx<M: TypedMessage>() -> E2eTx {
    // Every message of railrig.dbc is E2E-protected (the generator enforces it).
    E2eTx::for_message::<M>()
}

impl Emulator<NativePlant> {
    /// A new emulator of the native plant.
    pub fn new(cfg: EmulatorConfig) -> Self {
        let plant = NativePlant::new(cfg.plant.clone());
        Self::with_plant(cfg, plant)
    }

    /// The plant (for tests and the in-process simulation).
    pub fn plant(&self) -> &Plant {
        self.plant.plant()
    }

    /// The sensor model (fault injection).
    pub fn sensors_mut(&mut self) -> &mut SensorModel {
        self.plant.sensors_mut()
    }
}

impl<P: PlantModel> Emulator<P> {
    /// A new emulator of `plant`; `cfg.plant` gives the vehicle's drivers, rate and duration.
    pub fn with_plant(cfg: EmulatorConfig, plant: P) -> Self {
        let v = &cfg.plant.vehicle;
        let rate = cfg.plant.rate_hz;
        let force_commanded = cfg.plant.lateral.is_force_commanded();
        let (spec, timeout_s, failsafe_command) = if force_commanded {
            (ActuatorCommand::spec(), v.actuator.command_timeout_s, 0.0)
        } else {
            (DamperCommand::spec(), v.mr_damper.command_timeout_s, v.mr_damper.failsafe_current_a)
        };
        let timeout_ns = (timeout_s * 1e9) as u64;
        let drivers = Drivers {
            rx: if force_commanded {
                E2eRx::for_message::<ActuatorCommand>(timeout_ns)
            } else {
                E2eRx::for_message::<DamperCommand>(timeout_ns)
            },
            command_id: spec.id,
            commands: [failsafe_command; 2],
            last_valid_tick: None,
            timeout_ticks: (timeout_s * rate).round() as u64,
            failsafe_command,
            failsafe: true,
        };
        let recorded = if cfg.record { cfg.ticks as usize } else { 0 };
        Self {
            plant,
            sensor_range: crate::sensors::dbc_ranges(),
            fault: None,
            tx_front: tx::<SensorFront>(),
            tx_rear: tx::<SensorRear>(),
            tx_feedback: if cfg.plant.lateral.is_force_commanded() {
                tx::<ActuatorFeedback>()
            } else {
                tx::<DamperFeedback>()
            },
            tx_status: tx::<EmulatorStatus>(),
            drivers,
            summary: Summary::default(),
            records: Vec::with_capacity(recorded),
            stability: crate::hunting::StabilityRecorder::with_capacity(recorded),
            cfg,
        }
    }

    /// The configuration it runs.
    pub fn config(&self) -> &EmulatorConfig {
        &self.cfg
    }

    /// The plant model.
    pub fn model(&self) -> &P {
        &self.plant
    }

    /// The plant's failure, if it failed.
    pub fn fault(&self) -> Option<&PlantFault> {
        self.fault.as_ref()
    }

    /// The recorded ticks (empty unless [`EmulatorConfig::record`]).
    pub fn records(&self) -> &[TickRecord] {
        &self.records
    }

    /// The running-stability verdict of the recorded ticks after the first `skip_s` seconds
    /// (EN 14363 criteria and sustained flange contact, [`crate::hunting`]); only with `record`.
    pub fn stability(&self, skip_s: f64) -> crate::hunting::StabilityReport {
        let fs = self.cfg.plant.rate_hz;
        self.stability.report(&self.cfg.plant.vehicle, fs, (skip_s * fs) as usize)
    }

    /// Summary so far.
    pub fn summary(&self) -> Summary {
        self.summary
    }

    /// The frames of the current tick: the two sensor frames, plus feedback every 10 ticks and
    /// status every 100.
    pub fn tick_frames(&mut self, out: &mut Vec<dbc::CanFrame>) -> Result<(), dbc::EncodeError> {
        out.clear();
        let tick = self.plant.tick();
        let (values, faulty) = self.plant.sample_sensors();
        let (front, rear) = crate::sensors::frames_of(&values, &self.sensor_range);
        let mut f = self.tx_front.encode(&front)?;
        let mut r = self.tx_rear.encode(&rear)?;
        if faulty.iter().any(|&b| b) {
            inject_sna(&mut f, &mut r, &faulty);
            // Re-protect: SNA is a valid frame carrying "sensor faulty".
            let (cf, cr) =
                (self.tx_front.next_counter().wrapping_sub(1) & 0xF, self.tx_rear.next_counter().wrapping_sub(1) & 0xF);
            let (sf, sr) = (SensorFront::spec(), SensorRear::spec());
            if let (Some(lf), Some(lr)) = (sf.e2e, sr.e2e) {
                dbc::e2e::protect(sf, lf, &mut f, cf);
                dbc::e2e::protect(sr, lr, &mut r, cr);
            }
        }
        out.push(f);
        out.push(r);
        if tick.is_multiple_of(10) {
            let frame = if self.cfg.plant.lateral.is_force_commanded() {
                use dbc::messages::ActuatorFeedback as F;
                let f = self.plant.actuator_forces_n();
                let sat = self.plant.actuator_saturated();
                self.tx_feedback.encode(&ActuatorFeedback {
                    actuator_fault_front: false,
                    actuator_fault_rear: false,
                    actuator_failsafe_front: self.drivers.failsafe,
                    actuator_failsafe_rear: self.drivers.failsafe,
                    measured_force_front_n: f[0].clamp(F::MEASURED_FORCE_FRONT_N_MIN, F::MEASURED_FORCE_FRONT_N_MAX),
                    measured_force_rear_n: f[1].clamp(F::MEASURED_FORCE_REAR_N_MIN, F::MEASURED_FORCE_REAR_N_MAX),
                    actuator_saturated_front: sat[0],
                    actuator_saturated_rear: sat[1],
                })?
            } else {
                use dbc::messages::DamperFeedback as F;
                let i = self.plant.damper_currents_a();
                self.tx_feedback.encode(&DamperFeedback {
                    damper_fault_front: false,
                    damper_fault_rear: false,
                    damper_failsafe_front: self.drivers.failsafe,
                    damper_failsafe_rear: self.drivers.failsafe,
                    measured_current_front_a: i[0]
                        .clamp(F::MEASURED_CURRENT_FRONT_A_MIN, F::MEASURED_CURRENT_FRONT_A_MAX),
                    measured_current_rear_a: i[1].clamp(F::MEASURED_CURRENT_REAR_A_MIN, F::MEASURED_CURRENT_REAR_A_MAX),
                })?
            };
            out.push(frame);
        }
        if tick.is_multiple_of(100) {
            let st = EmulatorStatus {
                clock_mode: match self.cfg.clock {
                    Clock::Lockstep => ClockMode::Lockstep,
                    Clock::Realtime => ClockMode::Realtime,
                },
                emulator_state: if self.fault.is_some() { EmulatorState::Fault } else { EmulatorState::Running },
                tick: (tick & 0xFFFF_FFFF) as u32,
                overrun_count: self.summary.overruns.min(65535) as u16,
            };
            out.push(self.tx_status.encode(&st)?);
        }
        Ok(())
    }

    /// Offers a received frame to the drivers. Returns true if it was the vehicle's command
    /// frame (`DamperCommand` or `ActuatorCommand`), valid or not: in lockstep, the
    /// controller's answer to a tick, even a rejected one.
    pub fn offer(&mut self, tf: &dbc::TimedFrame) -> bool {
        if tf.frame.id() != self.drivers.command_id {
            self.summary.other_frames += 1;
            return false;
        }
        let status = self.drivers.rx.check(tf);
        if !status.is_usable() {
            self.summary.commands_rejected += 1;
            return true;
        }
        let decoded = if self.cfg.plant.lateral.is_force_commanded() {
            ActuatorCommand::decode(&tf.frame).map(|c| [c.force_front_n, c.force_rear_n])
        } else {
            DamperCommand::decode(&tf.frame).map(|c| [c.current_front_a, c.current_rear_a])
        };
        match decoded {
            Ok(commands) => {
                self.drivers.commands = commands;
                self.drivers.last_valid_tick = Some(self.plant.tick());
                self.summary.commands_ok += 1;
            }
            Err(_) => self.summary.commands_rejected += 1,
        }
        true
    }

    /// Advances the plant one tick with the drivers' commands. A plant that fails keeps its
    /// failure ([`Self::fault`]) and is not stepped again.
    pub fn advance(&mut self) -> Result<(), PlantFault> {
        if let Some(f) = &self.fault {
            return Err(f.clone());
        }
        let tick = self.plant.tick();
        let commands = self.drivers.applied(tick);
        if self.drivers.failsafe {
            self.summary.failsafe_ticks += 1;
        }
        let force = self.cfg.plant.lateral.is_force_commanded();
        self.plant.apply_commands(commands);
        if let Err(f) = self.plant.step() {
            self.fault = Some(f.clone());
            return Err(f);
        }
        self.summary.ticks += 1;
        if self.cfg.record {
            self.records.push(TickRecord {
                body: self.plant.body_accelerations(),
                currents_a: if force { [0.0; 2] } else { commands },
                force_commands_n: if force { commands } else { [0.0; 2] },
                actuator_forces_n: self.plant.actuator_forces_n(),
                failsafe: self.drivers.failsafe,
            });
            if let Some(sample) = self.plant.stability_sample() {
                self.stability.record_sample(&sample, self.cfg.plant.vehicle.wheel_rail.flange_clearance_m);
            }
        }
        Ok(())
    }

    /// Runs on a bus until the configured ticks are done or `shutdown` resolves.
    /// A plant failure ends the run: the status frame says `Fault` and the sensors go silent,
    /// so the controller meets a dead plant (sensor timeout, fail-safe).
    pub async fn run<B: Bus>(&mut self, bus: &mut B, shutdown: impl Future<Output = ()>) -> Result<Summary, RunError> {
        tokio::pin!(shutdown);
        let period = Duration::from_secs_f64(1.0 / self.cfg.plant.rate_hz);
        let start = tokio::time::Instant::now();
        let mut frames = Vec::with_capacity(4);
        let mut next_deadline = start;
        // Lockstep: the wait on the controller's command, set anew every tick on one timer
        // (dbc::Deadline).
        let mut command_wait = Deadline::new(tokio::time::Instant::now() + self.cfg.lockstep_wait);
        while self.summary.ticks < self.cfg.ticks {
            if let Err(e) = self.tick_frames(&mut frames) {
                // Sensor values are saturated to the DBC range, so this is a defect: stop loudly.
                return Err(
                    BusError::Io { iface: bus.spec().into(), source: std::io::Error::other(e.to_string()) }.into()
                );
            }
            for f in &frames {
                // Like a real sensor node: a refused frame (interface down) is counted, the
                // vehicle goes on; the controller sees the gap as a sensor timeout.
                match bus.send(f).await {
                    Ok(()) => self.summary.frames_sent += 1,
                    Err(_) => self.summary.tx_errors += 1,
                }
            }
            match self.cfg.clock {
                Clock::Lockstep => {
                    command_wait.set(tokio::time::Instant::now() + self.cfg.lockstep_wait);
                    let mut got = false;
                    while !got {
                        tokio::select! {
                            biased;
                            () = &mut shutdown => { self.summary.interrupted = true; return Ok(self.summary); }
                            r = bus.recv() => match r {
                                Ok(tf) => got = self.offer(&tf),
                                Err(BusError::RxOverflow { dropped, .. }) => self.summary.rx_lost += dropped,
                                Err(_) => {
                                    self.summary.rx_errors += 1;
                                    tokio::time::sleep(Duration::from_millis(10)).await;
                                    if command_wait.passed() { self.summary.commands_missed += 1; break; }
                                }
                            },
                            () = command_wait.reached() => { self.summary.commands_missed += 1; break; }
                        }
                    }
                }
                Clock::Realtime => {
                    if !self.take_queued(bus) {
                        self.summary.commands_missed += 1;
                    }
                }
            }
            if let Err(fault) = self.advance() {
                self.send_fault_status(bus).await;
                if self.cfg.clock == Clock::Lockstep {
                    // The controller's answer to the Fault status (its fail-safe command), so
                    // that it is on the bus and in the controller's record before the run ends.
                    command_wait.set(tokio::time::Instant::now() + self.cfg.lockstep_wait);
                    loop {
                        tokio::select! {
                            biased;
                            () = &mut shutdown => break,
                            r = bus.recv() => match r {
                                Ok(tf) => if self.offer(&tf) { break },
                                Err(_) => break,
                            },
                            () = command_wait.reached() => break,
                        }
                    }
                }
                return Err(fault.into());
            }
            if self.cfg.clock == Clock::Realtime {
                next_deadline += period;
                let now = tokio::time::Instant::now();
                if now > next_deadline + period {
                    // Late by more than a period: skip the missed periods, count the overrun.
                    self.summary.overruns += 1;
                    let behind = (now - next_deadline).as_nanos() / period.as_nanos().max(1);
                    next_deadline += period * behind as u32;
                }
                tokio::select! {
                    biased;
                    () = &mut shutdown => { self.summary.interrupted = true; return Ok(self.summary); }
                    () = tokio::time::sleep_until(next_deadline) => {}
                    r = bus.recv() => match r {
                        Ok(tf) => { self.offer(&tf); tokio::time::sleep_until(next_deadline).await; }
                        Err(BusError::RxOverflow { dropped, .. }) => self.summary.rx_lost += dropped,
                        Err(_) => { self.summary.rx_errors += 1; tokio::time::sleep_until(next_deadline).await; }
                    }
                }
            }
        }
        Ok(self.summary)
    }
}

impl<P: PlantModel> Emulator<P> {
    /// Real time: every frame already queued, offered without waiting; true if a command frame
    /// was among them.
    fn take_queued<B: Bus>(&mut self, bus: &mut B) -> bool {
        let mut got = false;
        loop {
            match bus.try_recv() {
                Ok(Some(tf)) => got |= self.offer(&tf),
                Ok(None) => return got,
                Err(BusError::RxOverflow { dropped, .. }) => self.summary.rx_lost += dropped,
                Err(_) => {
                    self.summary.rx_errors += 1;
                    return got;
                }
            }
        }
    }

    /// One `EmulatorStatus` frame saying `Fault`.
    async fn send_fault_status<B: Bus>(&mut self, bus: &mut B) {
        let st = EmulatorStatus {
            clock_mode: match self.cfg.clock {
                Clock::Lockstep => ClockMode::Lockstep,
                Clock::Realtime => ClockMode::Realtime,
            },
            emulator_state: EmulatorState::Fault,
            tick: (self.plant.tick() & 0xFFFF_FFFF) as u32,
            overrun_count: self.summary.overruns.min(65535) as u16,
        };
        if let Ok(frame) = self.tx_status.encode(&st) {
            match bus.send(&frame).await {
                Ok(()) => self.summary.frames_sent += 1,
                Err(_) => self.summary.tx_errors += 1,
            }
        }
    }
}

fn inject_sna(f: &mut dbc::CanFrame, r: &mut dbc::CanFrame, faulty: &[bool; 8]) {
    let (sf, sr) = (SensorFront::spec(), SensorRear::spec());
    for (k, name) in crate::sensors::CHANNELS.iter().enumerate() {
        if !faulty[k] {
            continue;
        }
        let (frame, spec) = if k < 4 { (&mut *f, sf) } else { (&mut *r, sr) };
        if let Some(sig) = spec.signal(name) {
            let mut data = *frame.padded();
            let sna = sig.choices.iter().find(|(_, n)| *n == "SNA").map_or(sig.raw_min, |(v, _)| *v);
            if dbc::codec::set_raw(sig, &mut data, sna).is_ok()
                && let Some(nf) = dbc::CanFrame::from_padded(frame.id(), frame.len() as u8, data)
            {
                *frame = nf;
            }
        }
    }
}

/// Classification counters of the command stream (for reports).
pub fn command_status_name(s: E2eStatus) -> &'static str {
    match s {
        E2eStatus::Ok => "ok",
        E2eStatus::Lost { .. } => "lost",
        E2eStatus::Late { .. } => "late",
        E2eStatus::Repeated => "repeated",
        E2eStatus::OutOfOrder => "out of order",
        E2eStatus::CrcMismatch => "crc mismatch",
        E2eStatus::WrongLength { .. } => "wrong length",
        E2eStatus::UnexpectedId(_) => "unexpected id",
    }
}
