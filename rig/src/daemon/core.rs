//! The control cycle, free of I/O: frames in, frames and a [`RigState`] out.
//!
//! A cycle is the pair of sensor frames of one sample (SensorFront, SensorRear). It runs when
//! both have arrived — valid or not — so the loop is driven by the sensors, not by a timer.
//! If one stream delivers twice before the other, the cycle runs with the other missing (its
//! last valid value held). The runtime ([`super::run`]) calls [`Controller::timeout_cycle`]
//! when nothing at all arrives. Every method here is allocation-free.

use dbc::{
    ActuatorCommand, ControllerKind, DamperCommand, E2eRx, E2eTx, EmulatorStatus, RigMode, RigStatus, RigTiming,
    SensorFront, SensorRear, TimedFrame, TypedMessage,
};

use super::config::{ActiveSettings, ActuatorChoice, DaemonConfig, LoopClock, Supervision};
use super::supervisor::{CycleHealth, Supervisor, Transition};
use super::timing::{Histogram, Window};
use crate::daemon::active::{Divergence, ForceRealiser};
use crate::daemon::estimate::{Estimate, Estimator, EstimatorSettings, SensorSample};
use crate::daemon::laws::{Demand, Law};
use crate::daemon::semiactive::{DamperTable, Realiser};
use crate::daemon::state::{RigState, STATE_VERSION, fault};

/// Settings of the core (the part of [`DaemonConfig`] the cycle needs).
#[derive(Debug, Clone)]
pub struct CoreSettings {
    /// Control rate, Hz.
    pub rate_hz: f64,
    /// Latency above this is an overrun, ns (real time only).
    pub deadline_ns: u64,
    /// Wall-clock or simulated time ([`LoopClock`]).
    pub clock: LoopClock,
    /// Passive-equivalent current, A.
    pub passive_current_a: f64,
    /// The actuator commanded.
    pub actuator: ActuatorChoice,
    /// Its limits and divergence rule when active.
    pub active: ActiveSettings,
    /// Largest plausible demanded force, N.
    pub max_force_n: f64,
    /// Estimator geometry b2, h2, l, m.
    pub geometry_m: [f64; 3],
    /// Supervision thresholds.
    pub supervision: Supervision,
}

impl CoreSettings {
    /// From a validated config.
    pub fn from_config(c: &DaemonConfig) -> Self {
        Self {
            rate_hz: c.rate_hz,
            deadline_ns: (c.deadline_fraction * 1e9 / c.rate_hz) as u64,
            clock: c.clock,
            passive_current_a: c.passive_current_a,
            actuator: c.actuator,
            active: c.active,
            max_force_n: c.max_force_n,
            geometry_m: c.geometry_m,
            supervision: c.supervision,
        }
    }

    /// Cycle period, ns.
    pub fn period_ns(&self) -> u64 {
        (1e9 / self.rate_hz) as u64
    }

    /// Sensor timeout, ns.
    pub fn sensor_timeout_ns(&self) -> u64 {
        self.period_ns() * u64::from(self.supervision.sensor_timeout_cycles)
    }

    /// How long the loop waits, wall clock, with nothing arriving before a timeout cycle: the
    /// sensor timeout in real time, the dead-plant guard in lockstep (where the sensor timeout
    /// counts the emulator's ticks instead: [`Controller::lockstep_status`]).
    pub fn silence_ns(&self) -> u64 {
        match self.clock {
            LoopClock::Realtime => self.sensor_timeout_ns(),
            LoopClock::Lockstep => u64::from(self.supervision.lockstep_silence_ms) * 1_000_000,
        }
    }
}

/// Simulated time in lockstep: the emulator's tick from its status frames, against the sensor
/// cycles run since the last of them.
#[derive(Debug, Clone, Copy, Default)]
struct SimTime {
    /// Sensor cycles run so far.
    sensor_cycles: u64,
    /// `sensor_cycles` when the last status frame came.
    sensor_cycles_at_status: u64,
    /// The tick of the last sensor frames the daemon got (the status tick after which a sensor
    /// cycle had run); `None` before the first status frame.
    last_sensor_tick: Option<u64>,
}

/// A sensor message as the plausibility checks see it: the signals both streams carry, and the
/// one that differs (front: roll stroke, rear: roll rate) with its limit.
trait SensorMessage: TypedMessage + Copy {
    /// Body acceleration, bogie acceleration, lateral stroke (m/s², m/s², m).
    fn common(&self) -> [f64; 3];
    /// The stream's own signal and its range limit.
    fn own(&self, s: &Supervision) -> (f64, f64);
}

impl SensorMessage for SensorFront {
    fn common(&self) -> [f64; 3] {
        [self.body_accel_front_mps2, self.bogie_accel_front_mps2, self.lat_stroke_front_m]
    }
    fn own(&self, s: &Supervision) -> (f64, f64) {
        (self.roll_stroke_front_m, s.max_stroke_m)
    }
}

impl SensorMessage for SensorRear {
    fn common(&self) -> [f64; 3] {
        [self.body_accel_rear_mps2, self.bogie_accel_rear_mps2, self.lat_stroke_rear_m]
    }
    fn own(&self, s: &Supervision) -> (f64, f64) {
        (self.body_roll_rate_radps, s.max_roll_rate_radps)
    }
}

/// Every value within the sensor's range, and the fast signals (body acceleration, lateral
/// stroke) within their step limit over `cycles` since the previous valid sample.
fn plausible<M: SensorMessage>(m: &M, prev: Option<&M>, s: &Supervision, cycles: f64) -> bool {
    let [body, bogie, stroke] = m.common();
    let (own, own_max) = m.own(s);
    let in_range = body.abs() <= s.max_body_accel_mps2
        && bogie.abs() <= s.max_bogie_accel_mps2
        && stroke.abs() <= s.max_stroke_m
        && own.abs() <= own_max;
    in_range
        && prev.is_none_or(|p| {
            let [p_body, _, p_stroke] = p.common();
            (body - p_body).abs() <= s.max_body_accel_step_mps2 * cycles
                && (stroke - p_stroke).abs() <= s.max_stroke_step_m * cycles
        })
}

/// What one stream delivered this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Slot<T> {
    Empty,
    Valid(T, u64),
    Invalid(u16, u64),
}

/// What a cycle produced, by value: the command to send at once and the mode change.
///
/// Everything else the cycle owes — the next cycle's early frame, the latency, the 10 Hz
/// status frames, the state to publish — comes after the command is out
/// ([`Controller::after_send`], [`Controller::skipped`]).
#[derive(Debug, Clone, Copy)]
pub struct CycleOutput {
    /// The command frame (`DamperCommand` or `ActuatorCommand`); `None` only if it could not be
    /// encoded, which the clamped values rule out.
    pub command: Option<dbc::CanFrame>,
    /// The mode change of this cycle, if any.
    pub transition: Option<Transition>,
}

/// What follows a sent command: the status frames due this cycle and the state to publish.
#[derive(Debug, Clone, Copy)]
pub struct AfterSend {
    status: [dbc::CanFrame; 2],
    n_status: usize,
    /// The cycle's state, latency included.
    pub state: RigState,
}

impl AfterSend {
    /// `RigStatus` and `RigTiming` at 10 Hz and on every timeout or shutdown cycle; else empty.
    pub fn status_frames(&self) -> &[dbc::CanFrame] {
        &self.status[..self.n_status]
    }
}

/// The sensor side of a cycle: what the two slots delivered.
#[derive(Debug, Clone, Copy)]
struct Harvest {
    faults: u16,
    valid: [bool; 2],
    /// The latest sensor frame's receive time, ns (0: none).
    t_sensor_ns: u64,
}

/// The actuator side of a cycle: what the realisation commands.
#[derive(Debug, Clone, Copy, Default)]
struct Commanded {
    force_demand_n: [f64; 2],
    currents_a: [f64; 2],
    forces_n: [f64; 2],
}

/// What the cycle's state is built from once its command is out.
#[derive(Debug, Clone, Copy)]
struct Unpublished {
    cycle: u64,
    now_ns: u64,
    t_sensor_ns: u64,
    faults: u16,
    mode: RigMode,
    estimate: Estimate,
    cmd: Commanded,
    compute_ns: u64,
}

/// Counters over the run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Counters {
    /// Cycles run.
    pub cycles: u64,
    /// Cycles run with a stream missing.
    pub missing: u64,
    /// Sensor frames refused by E2E (CRC, repetition, order, length) or undecodable.
    pub e2e_errors: u64,
    /// Sensor frames lost according to their counters (deletion).
    pub lost_by_counter: u64,
    /// Sensor frames accepted after a silence (delay).
    pub late: u64,
    /// Sensor values out of range or rate (including SNA).
    pub implausible: u64,
    /// Frames lost by the bus receive path.
    pub bus_lost: u64,
    /// Damper commands seen from another sender (masquerade of our ID).
    pub foreign_commands: u64,
    /// Frames of other IDs.
    pub other_frames: u64,
    /// Cycles over their deadline.
    pub overruns: u64,
    /// Cycles computed but not sent because the loop was behind.
    pub skipped: u64,
    /// Timeout cycles (nothing arrived).
    pub timeouts: u64,
    /// Mode changes.
    pub transitions: u64,
    /// Bus send or receive failures (interface down or gone).
    pub bus_errors: u64,
    /// Commands that could not be encoded (none went out that cycle; fault `command`).
    pub command_errors: u64,
}

/// The controller core.
pub struct Controller {
    s: CoreSettings,
    law: Law,
    table: DamperTable,
    realisers: [Realiser; 2],
    force_realisers: [ForceRealiser; 2],
    divergence: Divergence,
    /// The command frame this daemon sends (`DamperCommand` or `ActuatorCommand`).
    command_id: dbc::CanId,
    estimator: Estimator,
    sup: Supervisor,
    rx_front: E2eRx,
    rx_rear: E2eRx,
    rx_status: E2eRx,
    sim: SimTime,
    tx_cmd: E2eTx,
    tx_status: E2eTx,
    tx_timing: E2eTx,
    front: Slot<SensorFront>,
    rear: Slot<SensorRear>,
    /// A frame that arrived for a stream whose slot was full: it opens the next cycle.
    carry: Option<TimedFrame>,
    held_front: Option<SensorFront>,
    held_rear: Option<SensorRear>,
    since_valid: [u32; 2],
    pending_faults: u16,
    /// The cycle run whose state is not built yet.
    unpublished: Option<Unpublished>,
    window_faults: u16,
    last_overrun: bool,
    /// The last cycle was a timeout or shutdown cycle: no sensor frame, no latency.
    last_forced: bool,
    status_every: u64,
    counters: Counters,
    latency: Histogram,
    compute: Histogram,
    window: Window,
    /// The last cycle's state and status frames, completed after its command was sent.
    after: AfterSend,
}

/// Why the core refused to start.
#[derive(Debug, thiserror::Error)]
pub enum CoreError {
    /// A message the core sends or receives has no E2E protection in the DBC.
    #[error("internal: railrig.dbc lacks E2E protection for {0}")]
    E2e(&'static str),
    /// The law's comfort filter cannot run at the cycle rate.
    #[error("the comfort filter of the law cannot be discretised at {0} Hz")]
    ComfortFilter(f64),
}

fn rx(spec: &'static dbc::MessageSpec, timeout_ns: u64) -> Result<E2eRx, CoreError> {
    E2eRx::new(spec, timeout_ns).ok_or(CoreError::E2e(spec.name))
}

impl Controller {
    /// A controller in `Startup`, commanding nothing until the first cycle.
    pub fn new(
        s: CoreSettings,
        law: Law,
        table: DamperTable,
        limits: crate::daemon::semiactive::CurrentLimits,
    ) -> Result<Self, CoreError> {
        let [b2, h2, l] = s.geometry_m;
        let mut es = EstimatorSettings::new(b2, h2, l);
        es.dt_s = 1.0 / s.rate_hz;
        es.comfort = law.comfort_weighting();
        let timeout = s.sensor_timeout_ns();
        let status_every = ((s.rate_hz / 10.0).round() as u64).max(1);
        let law_is_passive = matches!(law, Law::Passive { .. });
        let placeholder = DamperCommand::default().encode().map_err(|_| CoreError::E2e("DamperCommand"))?;
        let (tx_cmd, command_id) = match s.actuator {
            ActuatorChoice::SemiActive => (E2eTx::for_message::<DamperCommand>(), DamperCommand::ID),
            ActuatorChoice::Active => (E2eTx::for_message::<ActuatorCommand>(), ActuatorCommand::ID),
        };
        let fr = ForceRealiser::new(s.active.limits, s.active.passive_damping_ns_per_m);
        Ok(Self {
            realisers: [Realiser::new(limits, s.passive_current_a), Realiser::new(limits, s.passive_current_a)],
            force_realisers: [fr; 2],
            divergence: Divergence::new(s.active.divergence),
            command_id,
            estimator: {
                let e = Estimator::new(es);
                if es.comfort.is_some() && !e.has_comfort_filter() {
                    return Err(CoreError::ComfortFilter(s.rate_hz));
                }
                e
            },
            sup: Supervisor::new(s.supervision, law_is_passive),
            rx_front: rx(SensorFront::spec(), timeout)?,
            rx_rear: rx(SensorRear::spec(), timeout)?,
            rx_status: rx(EmulatorStatus::spec(), u64::MAX / 2)?,
            sim: SimTime::default(),
            tx_cmd,
            tx_status: E2eTx::for_message::<RigStatus>(),
            tx_timing: E2eTx::for_message::<RigTiming>(),
            front: Slot::Empty,
            rear: Slot::Empty,
            carry: None,
            held_front: None,
            held_rear: None,
            since_valid: [0; 2],
            pending_faults: 0,
            unpublished: None,
            window_faults: 0,
            last_overrun: false,
            last_forced: false,
            status_every,
            counters: Counters::default(),
            latency: Histogram::default(),
            compute: Histogram::default(),
            window: Window::new(status_every as usize),
            after: AfterSend { status: [placeholder; 2], n_status: 0, state: RigState::default() },
            law,
            table,
            s,
        })
    }

    /// The mode now.
    pub fn mode(&self) -> RigMode {
        self.sup.mode()
    }

    /// Counters so far.
    pub fn counters(&self) -> Counters {
        Counters { transitions: self.sup.transitions(), ..self.counters }
    }

    /// Entries into fail-safe so far.
    pub fn failsafe_entries(&self) -> u32 {
        self.sup.failsafe_entries()
    }

    /// Latency histogram over the run (last sensor frame in → command handed to the bus).
    pub fn latency(&self) -> &Histogram {
        &self.latency
    }

    /// Compute-time histogram over the run.
    pub fn compute(&self) -> &Histogram {
        &self.compute
    }

    /// Sensor timeout, ns.
    pub fn sensor_timeout_ns(&self) -> u64 {
        self.s.sensor_timeout_ns()
    }

    /// Wall-clock silence before a timeout cycle, ns ([`CoreSettings::silence_ns`]).
    pub fn silence_ns(&self) -> u64 {
        self.s.silence_ns()
    }

    /// Wall-clock or simulated time.
    pub fn clock(&self) -> LoopClock {
        self.s.clock
    }

    /// The law in use.
    pub fn law(&self) -> &Law {
        &self.law
    }

    /// The E2E counters of the two sensor streams.
    pub fn e2e_counters(&self) -> [dbc::E2eCounters; 2] {
        [*self.rx_front.counters(), *self.rx_rear.counters()]
    }

    /// The bus lost `n` frames (receive overflow): the next cycle is invalid.
    pub fn note_rx_lost(&mut self, n: u64) {
        self.counters.bus_lost += n;
        self.pending_faults |= fault::BUS;
    }

    /// The bus reported an error (interface down, send refused): the next cycle is invalid.
    pub fn note_bus_error(&mut self) {
        self.counters.bus_errors += 1;
        self.pending_faults |= fault::BUS;
    }

    /// Offers a received frame. Returns true when a cycle is ready to run.
    pub fn offer(&mut self, tf: &TimedFrame) -> bool {
        let id = tf.frame.id();
        if id == SensorFront::ID {
            if !matches!(self.front, Slot::Empty) {
                self.carry = Some(*tf);
                return true;
            }
            self.front = self.classify_front(tf);
        } else if id == SensorRear::ID {
            if !matches!(self.rear, Slot::Empty) {
                self.carry = Some(*tf);
                return true;
            }
            self.rear = self.classify_rear(tf);
        } else {
            if id == self.command_id {
                self.counters.foreign_commands += 1;
            } else {
                self.counters.other_frames += 1;
            }
            return false;
        }
        !matches!(self.front, Slot::Empty) && !matches!(self.rear, Slot::Empty)
    }

    fn e2e_status(&mut self, rear: bool, tf: &TimedFrame) -> Result<(), u16> {
        let rx = if rear { &mut self.rx_rear } else { &mut self.rx_front };
        let st = rx.check(tf);
        match st {
            dbc::E2eStatus::Lost { missing } => self.counters.lost_by_counter += u64::from(missing),
            dbc::E2eStatus::Late { .. } => self.counters.late += 1,
            _ => {}
        }
        if st.is_usable() {
            Ok(())
        } else {
            self.counters.e2e_errors += 1;
            Err(fault::E2E)
        }
    }

    /// E2E, then decoding, then range and rate: the verdict on one sensor frame. `rear` picks
    /// the stream, `prev` its last valid sample.
    fn classify<M: SensorMessage>(&mut self, rear: bool, prev: Option<M>, tf: &TimedFrame) -> Slot<M> {
        if let Err(f) = self.e2e_status(rear, tf) {
            return Slot::Invalid(f, tf.t_ns);
        }
        // Intact but undecodable: a raw value outside the DBC range, i.e. SNA or a broken sensor.
        let Ok(m) = M::decode(&tf.frame) else {
            self.counters.implausible += 1;
            return Slot::Invalid(fault::IMPLAUSIBLE, tf.t_ns);
        };
        // The rate limit is per cycle since the last valid sample, so a stream that comes back
        // after an outage is judged against the time it was away.
        let cycles = f64::from(self.since_valid[usize::from(rear)].saturating_add(1));
        if plausible(&m, prev.as_ref(), &self.s.supervision, cycles) {
            Slot::Valid(m, tf.t_ns)
        } else {
            self.counters.implausible += 1;
            Slot::Invalid(fault::IMPLAUSIBLE, tf.t_ns)
        }
    }

    fn classify_front(&mut self, tf: &TimedFrame) -> Slot<SensorFront> {
        self.classify(false, self.held_front, tf)
    }

    fn classify_rear(&mut self, tf: &TimedFrame) -> Slot<SensorRear> {
        self.classify(true, self.held_rear, tf)
    }

    /// Runs the ready cycle up to its command. `now_ns`: the time compute starts (for the
    /// compute histogram). Send the command, then call [`Self::after_send`] (or
    /// [`Self::skipped`] if it was not sent).
    pub fn run_cycle(&mut self, now_ns: u64) -> CycleOutput {
        self.sim.sensor_cycles += 1;
        self.cycle(now_ns, 0)
    }

    /// Lockstep ([`LoopClock::Lockstep`]): an `EmulatorStatus` frame, the emulator's tick at
    /// 10 Hz (sent after that tick's sensor frames). True if the sensor timeout has passed in
    /// simulated time: the emulator went on for `sensor_timeout_cycles` ticks or more while
    /// no sensor cycle ran — frames lost between plant and daemon, however fast the machine —
    /// or the emulator says its plant failed (`Fault`).
    /// A frame that fails its E2E check or decoding is not time (counted with the other frames).
    pub fn lockstep_status(&mut self, tf: &TimedFrame) -> bool {
        if self.s.clock != LoopClock::Lockstep || tf.frame.id() != EmulatorStatus::ID {
            return false;
        }
        let Ok(st) = EmulatorStatus::decode(&tf.frame) else { return false };
        if !self.rx_status.check(tf).is_usable() {
            return false;
        }
        // The plant failed and the emulator stopped: no sensor frame will come, and simulated
        // time has stopped with it, so the timeout is now.
        if st.emulator_state == dbc::EmulatorState::Fault {
            return true;
        }
        let tick = u64::from(st.tick);
        let ran = self.sim.sensor_cycles > self.sim.sensor_cycles_at_status;
        self.sim.sensor_cycles_at_status = self.sim.sensor_cycles;
        let last = match self.sim.last_sensor_tick {
            Some(t) if !ran && tick > t => t,
            // A sensor cycle since the last status (or the first status, or a restarted
            // emulator): the sensors are current at this tick.
            _ => {
                self.sim.last_sensor_tick = Some(tick);
                return false;
            }
        };
        tick - last >= u64::from(self.s.supervision.sensor_timeout_cycles)
    }

    /// Runs a cycle because nothing arrived for the sensor timeout: fail-safe, status frames.
    pub fn timeout_cycle(&mut self, now_ns: u64) -> CycleOutput {
        self.counters.timeouts += 1;
        self.since_valid = self.since_valid.map(|c| c.max(self.s.supervision.sensor_timeout_cycles));
        self.cycle(now_ns, fault::SENSOR_TIMEOUT)
    }

    /// The last cycle before exit: fail-safe current, mode FailSafe, status frames.
    pub fn shutdown_cycle(&mut self, now_ns: u64) -> CycleOutput {
        self.cycle(now_ns, fault::SHUTDOWN)
    }

    /// The phases of the latency path, in order; nothing here that can wait until the command
    /// is out.
    fn cycle(&mut self, now_ns: u64, forced: u16) -> CycleOutput {
        let t0 = dbc::monotonic_ns();
        let mut h = self.harvest(forced);
        let estimate = self.estimate(&mut h.faults);
        let (demand, force_demand_n) = self.law_demand(estimate.as_ref(), &mut h.faults);
        if self.s.actuator == ActuatorChoice::Active {
            self.watch_divergence(estimate.as_ref(), &mut h.faults);
        }
        let health =
            CycleHealth { sensors_valid: h.valid[0] && h.valid[1], faults: h.faults, overrun: self.last_overrun };
        let (faults, transition) = self.sup.step(health);
        let mode = self.sup.mode();
        let cmd = self.realise(mode, demand, force_demand_n, estimate.as_ref());
        let command = self.encode_command(mode, &cmd);
        self.window_faults |= faults;
        self.last_forced = forced != 0;
        let compute_ns = dbc::monotonic_ns().saturating_sub(t0);
        self.compute.record(compute_ns);
        // The state is built after the send ([`Self::after_send`]): nothing for the logger on
        // the sensor-to-command path.
        self.unpublished = Some(Unpublished {
            cycle: self.counters.cycles,
            now_ns,
            t_sensor_ns: h.t_sensor_ns,
            faults,
            mode,
            estimate: estimate.unwrap_or_default(),
            cmd,
            compute_ns,
        });
        self.counters.cycles += 1;
        CycleOutput { command, transition }
    }

    /// Harvest: empties both slots into the cycle's faults, validity and sensor time; holds
    /// the valid samples; counts a missing stream and the sensor timeout.
    fn harvest(&mut self, forced: u16) -> Harvest {
        let sup = self.s.supervision;
        let mut h =
            Harvest { faults: forced | std::mem::take(&mut self.pending_faults), valid: [false; 2], t_sensor_ns: 0 };
        let (front, rear) =
            (std::mem::replace(&mut self.front, Slot::Empty), std::mem::replace(&mut self.rear, Slot::Empty));
        if forced == 0 && (matches!(front, Slot::Empty) || matches!(rear, Slot::Empty)) {
            self.counters.missing += 1;
        }
        match front {
            Slot::Valid(m, t) => {
                self.held_front = Some(m);
                h.valid[0] = true;
                h.t_sensor_ns = h.t_sensor_ns.max(t);
            }
            Slot::Invalid(f, t) => {
                h.faults |= f;
                h.t_sensor_ns = h.t_sensor_ns.max(t);
            }
            Slot::Empty => {}
        }
        match rear {
            Slot::Valid(m, t) => {
                self.held_rear = Some(m);
                h.valid[1] = true;
                h.t_sensor_ns = h.t_sensor_ns.max(t);
            }
            Slot::Invalid(f, t) => {
                h.faults |= f;
                h.t_sensor_ns = h.t_sensor_ns.max(t);
            }
            Slot::Empty => {}
        }
        for (since, ok) in self.since_valid.iter_mut().zip(h.valid) {
            *since = if ok { 0 } else { since.saturating_add(1) };
            if *since >= sup.sensor_timeout_cycles {
                h.faults |= fault::SENSOR_TIMEOUT;
            }
        }
        h
    }

    /// Estimate: on held values for a bad frame (zero-order hold); a sensor outage restarts
    /// the estimator, a non-finite or implausibly large state is a fault and restarts it too.
    fn estimate(&mut self, faults: &mut u16) -> Option<Estimate> {
        let sup = self.s.supervision;
        if *faults & fault::SENSOR_TIMEOUT != 0 {
            self.estimator.reset();
            // Nothing held across an outage: the first frames after it start afresh.
            if self.since_valid[0] > 0 {
                self.held_front = None;
            }
            if self.since_valid[1] > 0 {
                self.held_rear = None;
            }
            return None;
        }
        let (f, r) = (self.held_front?, self.held_rear?);
        let e = self.estimator.update(&SensorSample::from_frames(&f, &r));
        let finite = e.x_y.iter().chain(&e.x_l).chain(&e.stroke_velocity_mps).all(|x| x.is_finite());
        let bounded = e.x_y[0].abs() <= sup.max_state_velocity_mps
            && e.x_l[0].abs() <= sup.max_state_velocity_mps
            && e.x_y[1].abs() <= sup.max_state_displacement_m
            && e.x_l[1].abs() <= sup.max_state_displacement_m
            && e.x_l[3].abs() <= sup.max_state_roll_rad;
        if finite && bounded {
            Some(e)
        } else {
            *faults |= fault::ESTIMATOR;
            self.estimator.reset();
            None
        }
    }

    /// Law: runs whenever there is an estimate, so a broken law is seen before it acts; a
    /// non-finite or implausible demand is a gain fault (and no force).
    fn law_demand(&mut self, estimate: Option<&Estimate>, faults: &mut u16) -> (Option<Demand>, [f64; 2]) {
        let demand = estimate.map(|e| self.law.demand(e));
        let mut force = [0.0; 2];
        match demand {
            Some(Demand::Force(f)) => {
                if f.iter().any(|x| !x.is_finite() || x.abs() > self.s.max_force_n) {
                    *faults |= fault::GAIN;
                } else {
                    force = f;
                }
            }
            Some(Demand::Current(c)) if c.iter().any(|x| !x.is_finite()) => *faults |= fault::GAIN,
            Some(Demand::Current(_)) | None => {}
        }
        (demand, force)
    }

    /// Supervise (active actuators): last cycle's command at its limit and the state not
    /// coming back is a loop running away ([`crate::daemon::active::Divergence`]).
    fn watch_divergence(&mut self, estimate: Option<&Estimate>, faults: &mut u16) {
        let sup = self.s.supervision;
        match estimate {
            Some(e) if self.sup.mode() == RigMode::Active => {
                let saturated = self.force_realisers.iter().any(ForceRealiser::saturated);
                let size = [
                    e.x_y[0].abs() / sup.max_state_velocity_mps,
                    e.x_l[0].abs() / sup.max_state_velocity_mps,
                    e.x_y[1].abs() / sup.max_state_displacement_m,
                    e.x_l[1].abs() / sup.max_state_displacement_m,
                    e.x_l[3].abs() / sup.max_state_roll_rad,
                ]
                .into_iter()
                .fold(0.0, f64::max);
                if self.divergence.update(saturated, size) {
                    *faults |= fault::DIVERGENCE;
                }
            }
            _ => self.divergence.reset(),
        }
    }

    /// Realise: the mode's command through the configured limits, whatever law made it.
    fn realise(
        &mut self,
        mode: RigMode,
        demand: Option<Demand>,
        force: [f64; 2],
        estimate: Option<&Estimate>,
    ) -> Commanded {
        let stroke_velocity_mps = estimate.map_or([0.0; 2], |e| e.stroke_velocity_mps);
        let mut c = Commanded { force_demand_n: force, ..Commanded::default() };
        if self.s.actuator == ActuatorChoice::Active {
            c.forces_n = match (mode, demand) {
                (RigMode::Active, Some(Demand::Force(_))) => {
                    [0, 1].map(|i| self.force_realisers[i].realise(force[i], stroke_velocity_mps[i]))
                }
                // The passive law, start-up, passive and fail-safe: zero force at once, the
                // passive damper alone.
                _ => {
                    self.force_realisers.iter_mut().for_each(|r| r.hold(0.0));
                    [0.0; 2]
                }
            };
            return c;
        }
        let passive = self.s.passive_current_a;
        c.currents_a = match (mode, demand) {
            (RigMode::Active, Some(Demand::Force(_))) => {
                [0, 1].map(|i| self.realisers[i].realise(&self.table, force[i], stroke_velocity_mps[i]).current_a)
            }
            // A law that asks for currents gets them through the same limits as one that asks
            // for forces: the configured range and rate, never only the DBC's.
            (RigMode::Active, Some(Demand::Current(i_a))) => [0, 1].map(|i| self.realisers[i].command(i_a[i])),
            _ => {
                // Passive, start-up and fail-safe: the passive-equivalent current, at once.
                self.realisers.iter_mut().for_each(|r| r.hold(passive));
                [passive; 2]
            }
        };
        c
    }

    /// Encode: the command frame of the configured actuator. A command that cannot be encoded
    /// (a value the DBC cannot carry: no path should make one, so this is the net under them)
    /// sends nothing this cycle, is counted, and raises fault `command` for the next cycle,
    /// which the supervisor takes to fail-safe at once — never a daemon that silently stops
    /// commanding.
    fn encode_command(&mut self, mode: RigMode, c: &Commanded) -> Option<dbc::CanFrame> {
        let encoded = if self.s.actuator == ActuatorChoice::Active {
            self.tx_cmd.encode(&ActuatorCommand {
                rig_mode: mode,
                force_front_n: c.forces_n[0],
                force_rear_n: c.forces_n[1],
            })
        } else {
            self.tx_cmd.encode(&DamperCommand {
                rig_mode: mode,
                current_front_a: c.currents_a[0],
                current_rear_a: c.currents_a[1],
            })
        };
        if encoded.is_err() {
            self.counters.command_errors += 1;
            self.pending_faults |= fault::COMMAND;
        }
        encoded.ok()
    }

    /// Builds the state of the cycle just run, once (the first of `after_send`/`skipped`).
    fn publishable(&mut self) {
        if let Some(u) = self.unpublished.take() {
            self.fill_state(&u);
            self.after.state.compute_ns = u.compute_ns;
        }
    }

    /// The cycle's state as it will be published, built once its command is out (the latency is
    /// filled in by [`Self::after_send`]).
    fn fill_state(&mut self, u: &Unpublished) {
        let Unpublished { cycle, now_ns, t_sensor_ns, faults, mode, estimate: e, cmd: ref c, .. } = *u;
        let (hf, hr) = (self.held_front.unwrap_or_default(), self.held_rear.unwrap_or_default());
        self.after.n_status = 0;
        self.after.state = RigState {
            cycle,
            t_sensor_ns: if t_sensor_ns == 0 { now_ns } else { t_sensor_ns },
            t_command_ns: 0,
            body_accel_front_mps2: hf.body_accel_front_mps2,
            body_accel_rear_mps2: hr.body_accel_rear_mps2,
            bogie_accel_front_mps2: hf.bogie_accel_front_mps2,
            bogie_accel_rear_mps2: hr.bogie_accel_rear_mps2,
            lat_stroke_front_m: hf.lat_stroke_front_m,
            lat_stroke_rear_m: hr.lat_stroke_rear_m,
            roll_stroke_front_m: hf.roll_stroke_front_m,
            body_roll_rate_radps: hr.body_roll_rate_radps,
            x_yaw: e.x_y,
            x_lateral: e.x_l,
            stroke_velocity_mps: e.stroke_velocity_mps,
            force_demand_n: c.force_demand_n,
            current_cmd_a: c.currents_a,
            force_cmd_n: c.forces_n,
            latency_ns: 0,
            compute_ns: 0,
            overruns: self.counters.overruns,
            skipped_cycles: self.counters.skipped,
            e2e_errors: self.counters.e2e_errors,
            bus_lost_frames: self.counters.bus_lost,
            failsafe_entries: self.sup.failsafe_entries(),
            mode: mode as u8,
            controller_kind: controller_kind_u8(self.law.bus_kind()),
            faults,
            version: STATE_VERSION,
            reserved: 0,
        };
    }

    /// The cycle's command reached the bus at `t_ns`: records the latency and the overrun,
    /// opens the next cycle with a frame that arrived early, and encodes the status frames
    /// due. Returns them with the state to publish.
    pub fn after_send(&mut self, t_ns: u64) -> &AfterSend {
        self.publishable();
        self.after.state.t_command_ns = t_ns;
        if self.last_forced {
            // No sensor frame started this cycle: there is no latency to measure.
            self.last_overrun = false;
        } else {
            let latency = t_ns.saturating_sub(self.after.state.t_sensor_ns);
            self.after.state.latency_ns = latency;
            self.latency.record(latency);
            self.window.record(latency);
            // Lockstep: the plant waits for this command, so it cannot be late.
            self.last_overrun = self.s.clock == LoopClock::Realtime && latency > self.s.deadline_ns;
            if self.last_overrun {
                self.counters.overruns += 1;
            }
            self.after.state.overruns = self.counters.overruns;
        }
        self.open_next();
        // The cycle just counted is `cycles - 1`: status at 10 Hz and on every forced cycle.
        let cycle = self.counters.cycles.saturating_sub(1);
        if self.last_forced || cycle.is_multiple_of(self.status_every) {
            self.encode_status();
        }
        &self.after
    }

    /// The cycle was computed but not sent (the loop was behind): counted, no latency, no
    /// status frames (the faults stay in the window for the next status).
    pub fn skipped(&mut self) -> &AfterSend {
        self.publishable();
        self.counters.skipped += 1;
        self.last_overrun = true;
        self.after.state.skipped_cycles = self.counters.skipped;
        self.open_next();
        &self.after
    }

    /// A frame that arrived while its slot was full opens the next cycle.
    fn open_next(&mut self) {
        if let Some(tf) = self.carry.take() {
            if tf.frame.id() == SensorFront::ID {
                self.front = self.classify_front(&tf);
            } else {
                self.rear = self.classify_rear(&tf);
            }
        }
    }

    /// `RigStatus` (mode, the faults since the last status, counts) and `RigTiming` (latency
    /// quantiles of the window).
    fn encode_status(&mut self) {
        let (p50, p99, max) = self.window.take();
        let w = self.window_faults;
        let mode = self.sup.mode();
        let status = RigStatus {
            rig_mode: mode,
            controller_kind: self.law.bus_kind(),
            fault_sensor_timeout: w & fault::SENSOR_TIMEOUT != 0,
            fault_e2e: w & fault::E2E != 0,
            fault_implausible: w & fault::IMPLAUSIBLE != 0,
            fault_estimator: w & fault::ESTIMATOR != 0,
            fault_overrun: w & fault::OVERRUN != 0,
            fault_gain: w & fault::GAIN != 0,
            fault_bus: w & fault::BUS != 0,
            fault_shutdown: w & fault::SHUTDOWN != 0,
            fault_divergence: w & fault::DIVERGENCE != 0,
            fault_command: w & fault::COMMAND != 0,
            // Saturating, as the DBC says (the generated field type is the signal's width).
            overrun_count: u16::try_from(self.counters.overruns).unwrap_or(u16::MAX),
            failsafe_entries: u16::try_from(self.sup.failsafe_entries()).unwrap_or(u16::MAX),
        };
        // Saturate at the DBC's range instead of failing the encode.
        let s = |ns: u64| (ns as f64 * 1e-9).min(RigTiming::CYCLE_LATENCY_MAX_S_MAX);
        let timing =
            RigTiming { cycle_latency_p50_s: s(p50), cycle_latency_p99_s: s(p99), cycle_latency_max_s: s(max) };
        let mut n = 0;
        for f in [self.tx_status.encode(&status), self.tx_timing.encode(&timing)].into_iter().flatten() {
            self.after.status[n] = f;
            n += 1;
        }
        self.after.n_status = n;
        self.window_faults = 0;
    }
}

fn controller_kind_u8(k: ControllerKind) -> u8 {
    k as u8
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use dbc::TypedMessage;

    fn core() -> Controller {
        let edits: Vec<(&str, toml::Value)> = vec![
            ("bus.spec", "mem:core-test".into()),
            ("publish.enabled", false.into()),
            ("control.clock", "lockstep".into()),
        ];
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/default.toml");
        crate::daemon::controller(&crate::daemon::config::DaemonConfig::load_with(&path, &edits).unwrap()).unwrap()
    }

    /// A command the DBC cannot carry was dropped without a word: no fault, no counter, no
    /// fail-safe. Now it is counted, flagged, and the next cycle commands fail-safe.
    #[test]
    fn a_command_that_cannot_be_encoded_is_a_fault_and_the_next_cycle_is_fail_safe() {
        let mut c = core();
        let passive = c.s.passive_current_a;
        let bad = Commanded { currents_a: [f64::NAN, 1.0], ..Commanded::default() };
        assert!(c.encode_command(RigMode::Active, &bad).is_none());
        assert_eq!(c.counters().command_errors, 1);
        let out = c.run_cycle(0);
        let t = out.transition.unwrap();
        assert_eq!(t.to, RigMode::FailSafe);
        assert_ne!(t.cause & fault::COMMAND, 0, "cause {:#x}", t.cause);
        let cmd = DamperCommand::decode(&out.command.unwrap()).unwrap();
        assert_eq!(cmd.rig_mode, RigMode::FailSafe);
        assert!((cmd.current_front_a - passive).abs() < 1e-3 && (cmd.current_rear_a - passive).abs() < 1e-3);
        let after = *c.after_send(10);
        assert_ne!(after.state.faults & fault::COMMAND, 0);
        let status = after.status_frames().iter().find(|f| f.id() == RigStatus::ID).unwrap();
        assert!(RigStatus::decode(status).unwrap().fault_command, "RigStatus carries the flag");
    }

    /// The state of a cycle is built after its command is sent, not on the sensor-to-command
    /// path: by the order of calls, not by timing.
    #[test]
    fn a_cycles_state_is_built_after_its_command_is_sent() {
        let mut c = core();
        assert!(c.run_cycle(0).command.is_some());
        assert_eq!(c.after_send(5).state.cycle, 0);
        assert!(c.run_cycle(1_000_000).command.is_some());
        assert_eq!(c.after.state.cycle, 0, "cycle 1's state was built before its command went out");
        let st = c.after_send(1_000_500).state;
        assert_eq!((st.cycle, st.t_command_ns), (1, 1_000_500));
        assert!(c.run_cycle(2_000_000).command.is_some());
        assert_eq!(c.skipped().state.cycle, 2, "a skipped cycle's state is built too");
    }
}
