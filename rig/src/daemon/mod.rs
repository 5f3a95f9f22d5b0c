//! `rig run`: the controller daemon.
//!
//! - [`config`]: the TOML file, validated with every file it names before the bus is opened;
//! - [`core`]: the allocation-free control cycle (E2E check → estimate → law → semi-active
//!   realisation → DamperCommand, or active realisation → ActuatorCommand; RigStatus/RigTiming
//!   at 10 Hz);
//! - [`supervisor`]: the mode machine (startup → passive → active ⇄ fail-safe);
//! - [`run`]: the event loop over a [`dbc::Bus`] and the state publisher;
//! - [`timing`]: latency histograms.

pub mod active;
pub mod config;
pub mod core;
pub mod estimate;
pub mod laws;
pub mod publish;
pub mod run;
pub mod semiactive;
pub mod state;
pub mod supervisor;
pub mod timing;

use std::fmt::Write as _;

use self::config::DaemonConfig;
use self::core::{Controller, CoreSettings};
use crate::daemon::publish::{NoSink, StatePublisher, StateSink};

/// Builds the core for a validated config.
pub fn controller(cfg: &DaemonConfig) -> Result<Controller, core::CoreError> {
    Controller::new(CoreSettings::from_config(cfg), cfg.law.clone(), cfg.table.clone(), cfg.limits)
}

/// Applies the real-time options; each refusal is a warning (the loop still runs, with
/// ordinary scheduling). Returns what was applied, for the start-up log.
pub fn apply_realtime(rt: &config::Realtime) -> String {
    let mut applied = String::new();
    if rt.mlockall {
        // SAFETY: mlockall has no memory-safety preconditions.
        let r = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        if r == 0 {
            applied.push_str("mlockall ");
        } else {
            tracing::warn!(
                error = %std::io::Error::last_os_error(),
                "mlockall refused (needs CAP_IPC_LOCK or LimitMEMLOCK=infinity); memory may page"
            );
        }
    }
    if rt.sched_fifo_priority > 0 {
        let param = libc::sched_param { sched_priority: i32::from(rt.sched_fifo_priority) };
        // SAFETY: pid 0 is this thread; `param` is a valid sched_param.
        let r = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
        if r == 0 {
            let _ = write!(applied, "SCHED_FIFO {} ", rt.sched_fifo_priority);
        } else {
            tracing::warn!(
                error = %std::io::Error::last_os_error(),
                priority = rt.sched_fifo_priority,
                "SCHED_FIFO refused (needs CAP_SYS_NICE or LimitRTPRIO); running with normal scheduling"
            );
        }
    }
    if applied.is_empty() { "none".into() } else { applied.trim_end().into() }
}

/// systemd notification: READY at start, WATCHDOG=1 at 10 Hz from the loop (so a stalled loop
/// gets the unit restarted), the supervision mode as STATUS (`systemctl status rig` shows it),
/// STOPPING at exit. Silent when not run by systemd.
#[derive(Debug, Default)]
pub struct Systemd {
    watchdog: bool,
}

impl Systemd {
    /// Reads the environment systemd set.
    pub fn new() -> Self {
        let mut usec = 0;
        Self { watchdog: sd_notify::watchdog_enabled(false, &mut usec) }
    }
    /// Tells systemd the daemon is ready.
    pub fn ready(&self) {
        let _ = sd_notify::notify(
            false,
            &[sd_notify::NotifyState::Ready, sd_notify::NotifyState::Status(status_text(dbc::RigMode::Startup))],
        );
    }
    /// Tells systemd the daemon is stopping.
    pub fn stopping(&self) {
        let _ = sd_notify::notify(false, &[sd_notify::NotifyState::Stopping]);
    }
}

impl run::Hooks for Systemd {
    fn alive(&mut self) {
        if self.watchdog {
            let _ = sd_notify::notify(false, &[sd_notify::NotifyState::Watchdog]);
        }
    }
    fn mode_changed(&mut self, to: dbc::RigMode) {
        let _ = sd_notify::notify(false, &[sd_notify::NotifyState::Status(status_text(to))]);
    }
}

/// The unit's status line per mode (static: nothing is formatted in the loop).
fn status_text(mode: dbc::RigMode) -> &'static str {
    match mode {
        dbc::RigMode::Startup => "mode Startup (waiting for sensors)",
        dbc::RigMode::Passive => "mode Passive (warming up or recovering)",
        dbc::RigMode::Active => "mode Active (controlling)",
        dbc::RigMode::FailSafe => "mode FailSafe (passive-equivalent command; see the journal for the cause)",
    }
}

/// Resolves on SIGINT or SIGTERM ([`dbc::shutdown`], registered when this is called).
pub fn termination() -> std::io::Result<impl std::future::Future<Output = ()>> {
    let stopped = dbc::shutdown::signal()?;
    Ok(async move {
        let which = stopped.await;
        tracing::info!("{}: commanding fail-safe and exiting", which.name());
    })
}

/// Latency or compute quantiles, µs.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct Quantiles {
    /// Median.
    pub p50_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// Largest.
    pub max_us: f64,
}

impl Quantiles {
    fn of(h: &timing::Histogram) -> Self {
        let us = |ns: u64| ns as f64 / 1000.0;
        Self { p50_us: us(h.quantile_ns(0.5)), p99_us: us(h.quantile_ns(0.99)), max_us: us(h.max_ns()) }
    }
}

/// E2E verdicts on both sensor streams, by kind.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct E2eByKind {
    /// CRC mismatch (corruption, insertion, masquerade).
    pub crc: u64,
    /// The same counter twice (repetition).
    pub repeated: u64,
    /// A counter behind the last (resequencing).
    pub out_of_order: u64,
    /// Wrong length.
    pub wrong_length: u64,
    /// Frames missing by the counter (deletion).
    pub lost: u64,
    /// Accepted after a silence (delay).
    pub late: u64,
}

/// The end of a `rig run`: printed as text, written as JSON with `--summary-json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Summary {
    /// Wall-clock (`realtime`) or simulated (`lockstep`) time.
    pub clock: &'static str,
    /// The mode at exit (after the shutdown cycle: FailSafe).
    pub mode: &'static str,
    /// Fail-safe entries over the run.
    pub failsafe_entries: u32,
    /// Counts over the run.
    #[serde(flatten)]
    pub counters: core::Counters,
    /// E2E verdicts by kind, front and rear together.
    pub e2e_by_kind: E2eByKind,
    /// Sensor in -> command out.
    pub latency: Quantiles,
    /// Compute per cycle up to the command.
    pub compute: Quantiles,
    /// RigState samples published.
    pub states_published: u64,
    /// RigState samples that could not be published (loan and send failures).
    pub states_failed: u64,
    /// Of those, no shared-memory sample to loan.
    pub states_loan_failed: u64,
    /// Of those, written but not sent.
    pub states_send_failed: u64,
}

/// The end-of-run summary of a core and its state sink.
pub fn summary(core: &Controller, sink: &dyn StateSink) -> Summary {
    let [f, r] = core.e2e_counters();
    let published = sink.counts();
    Summary {
        clock: core.clock().name(),
        mode: core.mode().name(),
        failsafe_entries: core.failsafe_entries(),
        counters: core.counters(),
        e2e_by_kind: E2eByKind {
            crc: f.crc_mismatch + r.crc_mismatch,
            repeated: f.repeated + r.repeated,
            out_of_order: f.out_of_order + r.out_of_order,
            wrong_length: f.wrong_length + r.wrong_length,
            lost: f.lost + r.lost,
            late: f.late + r.late,
        },
        latency: Quantiles::of(core.latency()),
        compute: Quantiles::of(core.compute()),
        states_published: published.published,
        states_failed: published.failed(),
        states_loan_failed: published.loan_failed,
        states_send_failed: published.send_failed,
    }
}

impl std::fmt::Display for Summary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let c = &self.counters;
        writeln!(
            f,
            "cycles {} (missing a stream {}, skipped {}, timeouts {}), mode {} , fail-safe entries {}, transitions {}",
            c.cycles, c.missing, c.skipped, c.timeouts, self.mode, self.failsafe_entries, c.transitions
        )?;
        writeln!(
            f,
            "sensor frames: E2E refused {}, lost by counter {}, late {}, implausible {}; bus lost {}; foreign commands {}; bus errors {}",
            c.e2e_errors, c.lost_by_counter, c.late, c.implausible, c.bus_lost, c.foreign_commands, c.bus_errors
        )?;
        let k = &self.e2e_by_kind;
        writeln!(
            f,
            "E2E by kind (front+rear): crc {}, repeated {}, out of order {}, wrong length {}, lost {}, late {}",
            k.crc, k.repeated, k.out_of_order, k.wrong_length, k.lost, k.late
        )?;
        // Lockstep: the plant waits for the command, so latency is information, not a deadline.
        let deadline = if self.clock == "lockstep" { " (lockstep: no deadline)" } else { "" };
        writeln!(
            f,
            "latency (sensor in -> command out): p50 {:.1} us, p99 {:.1} us, max {:.1} us; overruns {}{deadline}",
            self.latency.p50_us, self.latency.p99_us, self.latency.max_us, c.overruns
        )?;
        writeln!(
            f,
            "compute per cycle (to the command): p50 {:.2} us, p99 {:.2} us; RigState published {}, failed {} (loan {}, send {})",
            self.compute.p50_us,
            self.compute.p99_us,
            self.states_published,
            self.states_failed,
            self.states_loan_failed,
            self.states_send_failed
        )
    }
}

/// Why the daemon could not start serving (once serving, faults are the supervisor's, not
/// errors).
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The control core refused the config's law, table or limits.
    #[error(transparent)]
    Core(#[from] core::CoreError),
    /// The bus could not be opened.
    #[error("bus {spec}: {source}")]
    Bus {
        /// The config's bus spec.
        spec: String,
        /// Why.
        source: dbc::transport::BusError,
    },
    /// The termination signals could not be installed.
    #[error("signal handlers: {0}")]
    Signals(#[from] std::io::Error),
}

/// `rig run`: everything after the config was validated. Returns the summary.
pub async fn serve(cfg: &DaemonConfig) -> Result<Summary, ServeError> {
    let rt = apply_realtime(&cfg.realtime);
    let mut core = controller(cfg)?;
    let mut bus = dbc::open(&cfg.bus).map_err(|source| ServeError::Bus { spec: cfg.bus.clone(), source })?;
    let mut sink: Box<dyn StateSink> = match &cfg.publish {
        Some(service) => match StatePublisher::new(service) {
            Ok(p) => Box::new(p),
            Err(e) => {
                // Control goes on without the logger's feed.
                tracing::error!(error = %e, "cannot publish RigState; running without it");
                Box::new(NoSink)
            }
        },
        None => Box::new(NoSink),
    };
    tracing::info!(
        config = %cfg.path.display(),
        bus = %cfg.bus,
        rate_hz = cfg.rate_hz,
        clock = cfg.clock.name(),
        law = core.law().bus_kind().name(),
        gains = ?cfg.gain_fingerprints,
        realtime = %rt,
        publish = ?cfg.publish,
        "rig run started"
    );
    let mut sd = Systemd::new();
    sd.ready();
    run::run(&mut core, &mut bus, &mut sink, &mut sd, termination()?).await;
    sd.stopping();
    // No linger for subscribers: a state already delivered stays receivable after this
    // process (the publisher) is gone (rig/tests/log_mcap.rs checks it).
    Ok(summary(&core, sink.as_ref()))
}
