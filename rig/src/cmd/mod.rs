//! One function per `rig` subcommand, each taking its clap arguments ([`clap::Args`]) and
//! checking them before anything starts; `main.rs` only dispatches and maps errors to exit codes.

pub mod busload;
pub mod daemon;
pub mod failure;
#[cfg(feature = "study")]
pub mod fmi;
pub mod log;
#[cfg(feature = "monitor")]
pub mod monitor;
pub mod recording;
#[cfg(feature = "study")]
pub mod study;
#[cfg(feature = "tools")]
pub mod tools;

/// The one runtime of a subcommand that needs one: current-thread (the daemon's loop, the
/// recorder and the injector are single-threaded by design), with timers and I/O.
pub fn block_on<T, E>(f: impl Future<Output = Result<T, E>>) -> anyhow::Result<T>
where
    anyhow::Error: From<E>,
{
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    Ok(rt.block_on(f)?)
}
