//! The loop around the core: bus in, cycle, command out, state published.
//!
//! Event-driven: a cycle runs when its sensor frames are in. Before a cycle's command is sent,
//! the receive queue is peeked: if the next sensor frame is already waiting, the loop is behind
//! and the cycle is skipped (computed and published, not sent) rather than queued behind.
//! When nothing arrives for the sensor timeout, a timeout cycle commands fail-safe, then again
//! at 10 Hz while the silence lasts. In lockstep (`control.clock = "lockstep"`) the sensor
//! timeout is simulated time, judged on the emulator's status frames
//! ([`Controller::lockstep_status`]), and wall-clock silence only counts after
//! `supervision.lockstep_silence_ms` (a dead plant): a paused machine is not a dead sensor. Logs (mode changes, throttled overruns and bus errors)
//! are written after the command is out, off the latency path.

use std::time::Duration;

use dbc::{Bus, BusError, Deadline, SensorFront, SensorRear, TimedFrame, TypedMessage};
use tokio::time::Instant;

use super::core::Controller;
use crate::daemon::publish::StateSink;
use crate::daemon::state::fault;

/// Hooks the runtime calls (systemd watchdog, tests).
pub trait Hooks {
    /// Called at 10 Hz while the loop is alive (status frames sent).
    fn alive(&mut self) {}
    /// Called off the latency path when the supervision mode changes.
    fn mode_changed(&mut self, _to: dbc::RigMode) {}
}

/// No hooks.
#[derive(Debug, Default)]
pub struct NoHooks;
impl Hooks for NoHooks {}

/// Throttle for repeated log lines: at most one per second.
#[derive(Debug, Default)]
struct Throttle {
    last_ns: u64,
    suppressed: u64,
}

impl Throttle {
    fn allow(&mut self, now_ns: u64) -> Option<u64> {
        if now_ns.saturating_sub(self.last_ns) >= 1_000_000_000 || self.last_ns == 0 {
            self.last_ns = now_ns.max(1);
            Some(std::mem::take(&mut self.suppressed))
        } else {
            self.suppressed += 1;
            None
        }
    }
}

fn is_sensor(tf: &TimedFrame) -> bool {
    let id = tf.frame.id();
    id == SensorFront::ID || id == SensorRear::ID
}

struct Loop<'a, B: Bus, S: StateSink, H: Hooks> {
    core: &'a mut Controller,
    bus: &'a mut B,
    sink: &'a mut S,
    hooks: &'a mut H,
    overrun_log: Throttle,
    bus_log: Throttle,
    last_overruns: u64,
    skipped_in_a_row: u32,
    describe: String,
}

/// What starts a cycle.
#[derive(Debug, Clone, Copy)]
enum CycleKind {
    /// Both sensor frames are in.
    Sensors,
    /// Nothing arrived for the sensor timeout.
    Timeout,
    /// The last cycle before exit.
    Shutdown,
}

/// Cycles skipped in a row at most before one is sent regardless (see `on_frame`).
const MAX_SKIPPED: u32 = 3;

impl<B: Bus, S: StateSink, H: Hooks> Loop<'_, B, S, H> {
    /// One cycle of `kind`: the command goes out first; then the next cycle's early frame,
    /// the latency, the status frames due and the state; logs last, off the latency path.
    async fn emit(&mut self, kind: CycleKind, send: bool) {
        let now = dbc::monotonic_ns();
        let out = match kind {
            CycleKind::Sensors => self.core.run_cycle(now),
            CycleKind::Timeout => self.core.timeout_cycle(now),
            CycleKind::Shutdown => self.core.shutdown_cycle(now),
        };
        let after = if send {
            if let Some(f) = &out.command {
                self.send(f).await;
            }
            let after = *self.core.after_send(dbc::monotonic_ns());
            for f in after.status_frames() {
                self.send(f).await;
            }
            if !after.status_frames().is_empty() {
                self.hooks.alive();
            }
            after
        } else {
            *self.core.skipped()
        };
        self.sink.publish(&after.state);
        if let Some(t) = out.transition {
            fault::describe(t.cause, &mut self.describe);
            let cycle = self.core.counters().cycles;
            self.hooks.mode_changed(t.to);
            if t.to == dbc::RigMode::FailSafe {
                tracing::warn!(cycle, from = t.from.name(), to = t.to.name(), cause = %self.describe, "mode change");
            } else {
                tracing::info!(cycle, from = t.from.name(), to = t.to.name(), "mode change");
            }
        }
        let overruns = self.core.counters().overruns + self.core.counters().skipped;
        if overruns > self.last_overruns
            && let Some(sup) = self.overrun_log.allow(dbc::monotonic_ns())
        {
            tracing::warn!(
                total = overruns,
                new = overruns - self.last_overruns,
                suppressed = sup,
                "cycles over their deadline"
            );
            self.last_overruns = overruns;
        }
    }

    /// Sends one frame; a failure is counted (bus fault) and logged at most once a second.
    async fn send(&mut self, f: &dbc::CanFrame) {
        if let Err(e) = self.bus.send(f).await {
            self.core.note_bus_error();
            if let Some(sup) = self.bus_log.allow(dbc::monotonic_ns()) {
                tracing::error!(error = %e, suppressed = sup, "sending a frame failed");
            }
        }
    }

    /// Handles one received frame and everything queued behind it.
    async fn on_frame(&mut self, first: TimedFrame) {
        // Up to two frames of look-ahead, taken from the bus without waiting.
        let mut ahead: [Option<TimedFrame>; 2] = [None, None];
        let mut current = Some(first);
        while let Some(tf) = current.take() {
            if self.core.offer(&tf) {
                // Behind: a complete newer pair of sensor frames is already waiting, so this
                // command would be stale on arrival. Skip it — but never more than MAX_SKIPPED in
                // a row, so a loop persistently slower than its sensors still commands. Half a
                // pair waiting is not "behind": the next cycle cannot run before its other half,
                // and a lockstep sender will not send it before this command.
                if ahead[0].is_none() {
                    ahead[0] = self.poll();
                }
                if ahead[1].is_none() && ahead[0].as_ref().is_some_and(is_sensor) {
                    ahead[1] = self.poll();
                }
                let pair = matches!((&ahead[0], &ahead[1]), (Some(a), Some(b))
                    if is_sensor(a) && is_sensor(b) && a.frame.id() != b.frame.id());
                let behind = pair && self.skipped_in_a_row < MAX_SKIPPED;
                self.skipped_in_a_row = if behind { self.skipped_in_a_row + 1 } else { 0 };
                self.emit(CycleKind::Sensors, !behind).await;
            } else if self.core.lockstep_status(&tf) {
                self.emit(CycleKind::Timeout, true).await;
            }
            current = ahead[0].take().or_else(|| self.poll());
            ahead.swap(0, 1);
        }
    }

    /// The next queued frame, if any, without waiting; receive problems are noted.
    fn poll(&mut self) -> Option<TimedFrame> {
        match self.bus.try_recv() {
            Ok(n) => n,
            Err(BusError::RxOverflow { dropped, .. }) => {
                self.core.note_rx_lost(dropped);
                self.bus.try_recv().ok().flatten()
            }
            Err(e) => {
                self.core.note_bus_error();
                if let Some(sup) = self.bus_log.allow(dbc::monotonic_ns()) {
                    tracing::error!(error = %e, suppressed = sup, "bus receive failed");
                }
                None
            }
        }
    }
}

/// Runs the loop until `shutdown` resolves, then commands fail-safe once more and returns.
pub async fn run<B: Bus, S: StateSink, H: Hooks>(
    core: &mut Controller,
    bus: &mut B,
    sink: &mut S,
    hooks: &mut H,
    shutdown: impl Future<Output = ()>,
) {
    tokio::pin!(shutdown);
    let lockstep = core.clock() == crate::daemon::config::LoopClock::Lockstep;
    let timeout = Duration::from_nanos(core.silence_ns().max(1));
    // While silent: fail-safe again at 10 Hz in real time, at the guard's period in lockstep.
    let status_period = if lockstep { timeout } else { Duration::from_millis(100) };
    let mut lp = Loop {
        core,
        bus,
        sink,
        hooks,
        overrun_log: Throttle::default(),
        bus_log: Throttle::default(),
        last_overruns: 0,
        skipped_in_a_row: 0,
        describe: String::with_capacity(64),
    };
    // The silence guard: every frame moves it later, and it almost never fires (dbc::Deadline
    // keeps one timer for it instead of one per frame).
    let mut silence = Deadline::new(Instant::now() + timeout);
    let mut recv_backoff_until: Option<Instant> = None;
    loop {
        let can_recv = recv_backoff_until.is_none_or(|t| Instant::now() >= t);
        let backoff = recv_backoff_until.unwrap_or_else(Instant::now);
        tokio::select! {
            biased;
            () = &mut shutdown => break,
            r = lp.bus.recv(), if can_recv => match r {
                Ok(tf) => {
                    recv_backoff_until = None;
                    // Real time: the sensors' silence; lockstep: the bus's (any frame is the
                    // plant alive; lost sensor frames are judged in simulated time).
                    // After a silence the guard is a status period ahead: this brings it back
                    // to the sensor timeout.
                    if lockstep || is_sensor(&tf) {
                        silence.set(Instant::now() + timeout);
                    }
                    lp.on_frame(tf).await;
                }
                Err(BusError::RxOverflow { dropped, .. }) => lp.core.note_rx_lost(dropped),
                Err(e) => {
                    // Interface down or gone: report, retry in 10 ms; the timeout cycles keep
                    // commanding fail-safe meanwhile.
                    lp.core.note_bus_error();
                    if let Some(sup) = lp.bus_log.allow(dbc::monotonic_ns()) {
                        tracing::error!(error = %e, suppressed = sup, "bus receive failed");
                    }
                    recv_backoff_until = Some(Instant::now() + Duration::from_millis(10));
                }
            },
            () = tokio::time::sleep_until(backoff), if !can_recv => {}
            () = silence.reached() => {
                lp.emit(CycleKind::Timeout, true).await;
                silence.set(Instant::now() + status_period);
            }
        }
    }
    lp.emit(CycleKind::Shutdown, true).await;
}
