//! The one way every railrig process stops: the daemon and its tools, and the plant emulator,
//! all end on SIGINT or SIGTERM through this module (mini-redis style: one shutdown future,
//! selected on beside the work). The handlers are registered when [`signal`] is called, not when
//! its future is first polled, so a signal that arrives in between is not lost. Synchronous
//! loops (`rig log`, `rig watch`, `rig replay`) poll a [`StopFlag`] that a watcher thread sets
//! when the same future resolves — no signal handler writes a static.

use std::future::Future;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use tokio::signal::unix::{SignalKind, signal as unix_signal};

/// Which signal asked the process to stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signal {
    /// SIGINT (ctrl-c).
    Interrupt,
    /// SIGTERM (systemd's stop, `kill`).
    Terminate,
}

impl Signal {
    /// The signal's name, for log lines.
    pub fn name(self) -> &'static str {
        match self {
            Self::Interrupt => "SIGINT",
            Self::Terminate => "SIGTERM",
        }
    }
}

/// Registers SIGINT and SIGTERM now and returns a future that resolves on the first of them.
/// Needs a tokio runtime context (inside `block_on` or a runtime's `enter`).
pub fn signal() -> std::io::Result<impl Future<Output = Signal> + Send + 'static> {
    let mut int = unix_signal(SignalKind::interrupt())?;
    let mut term = unix_signal(SignalKind::terminate())?;
    Ok(async move {
        tokio::select! {
            _ = int.recv() => Signal::Interrupt,
            _ = term.recv() => Signal::Terminate,
        }
    })
}

/// A stop request for a synchronous loop: set once SIGINT or SIGTERM arrived.
#[derive(Debug, Clone, Default)]
pub struct StopFlag(Arc<AtomicBool>);

impl StopFlag {
    /// True once a stop was asked for.
    pub fn is_set(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    /// Asks for the stop, as a signal would: for a loop's own end condition, and for tests.
    pub fn set(&self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

/// Registers SIGINT and SIGTERM (before returning) and sets the flag when one arrives, from a
/// watcher thread running [`signal`]'s future on its own small runtime.
pub fn stop_flag() -> std::io::Result<StopFlag> {
    let flag = StopFlag(Arc::new(AtomicBool::new(false)));
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    let stopped = {
        let _inside = rt.enter();
        signal()?
    };
    let set = flag.clone();
    std::thread::Builder::new().name("railrig-shutdown".into()).spawn(move || {
        rt.block_on(stopped);
        set.0.store(true, Ordering::Relaxed);
    })?;
    Ok(flag)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// SIGTERM to this process resolves the future (registered before the signal is sent) and
    /// sets a flag created before it.
    #[test]
    fn a_signal_resolves_the_future_and_sets_the_flag() {
        let flag = stop_flag().unwrap_or_else(|e| panic!("{e}"));
        let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap_or_else(|e| panic!("{e}"));
        let got = rt.block_on(async {
            let stopped = signal().unwrap_or_else(|e| panic!("{e}"));
            // SAFETY: sends a signal to this process, whose handlers are registered above.
            unsafe { libc::kill(libc::getpid(), libc::SIGTERM) };
            tokio::time::timeout(std::time::Duration::from_secs(5), stopped).await
        });
        assert_eq!(got.ok(), Some(Signal::Terminate));
        let t0 = std::time::Instant::now();
        while !flag.is_set() && t0.elapsed() < std::time::Duration::from_secs(5) {
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        assert!(flag.is_set(), "the flag follows the signal");
    }
}
