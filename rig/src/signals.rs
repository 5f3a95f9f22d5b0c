//! SIGINT/SIGTERM as a flag, for the synchronous tools (`rig watch`, `rig log`, `rig record`,
//! `rig replay`) that must finish their files cleanly. (The daemon uses tokio's signals.)

use std::sync::atomic::AtomicBool;

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    // Only an atomic store: async-signal-safe.
    STOP.store(true, std::sync::atomic::Ordering::Relaxed);
}

/// Installs the handler for SIGINT and SIGTERM and returns the flag they set.
pub fn stop_flag() -> anyhow::Result<&'static AtomicBool> {
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: the handler only does an atomic store.
        let r = unsafe { libc::signal(sig, on_signal as *const () as libc::sighandler_t) };
        anyhow::ensure!(r != libc::SIG_ERR, "cannot install the handler for signal {sig}");
    }
    Ok(&STOP)
}
