//! `rig`: the railrig command line. Thin wiring over the `rig` library.

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use rig::cmd;

/// railrig: hardware-in-the-loop rig for the lateral semi-active suspension of a railway car.
#[derive(Parser)]
#[command(version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    Busload(cmd::busload::BusloadArgs),
    #[cfg(feature = "tools")]
    Tour(cmd::tools::TourArgs),
    Run(cmd::daemon::RunArgs),
    Log(cmd::log::LogArgs),
    #[cfg(feature = "tools")]
    Inject(cmd::tools::InjectArgs),
    Record(cmd::recording::RecordArgs),
    Replay(cmd::recording::ReplayArgs),
    Convert(cmd::recording::ConvertArgs),
    Decode(cmd::recording::DecodeArgs),
    #[cfg(feature = "study")]
    Sim(cmd::study::SimArgs),
    #[cfg(feature = "study")]
    Report(cmd::study::ReportArgs),
    Watch(cmd::daemon::WatchArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // The study prints its table; the in-process daemons' mode changes would drown it.
    #[cfg(feature = "study")]
    let default_filter = if matches!(cli.command, Command::Sim(_)) { "error" } else { "info" };
    #[cfg(not(feature = "study"))]
    let default_filter = "info";
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        // Colour only for a terminal: journald and log files get plain text.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default_filter)),
        )
        .init();
    match dispatch(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        // `rig decode f | head`: the reader went away; stop quietly, as cat and grep do.
        Err(e)
            if e.chain().any(|c| {
                c.downcast_ref::<std::io::Error>().is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
            }) =>
        {
            ExitCode::SUCCESS
        }
        #[cfg(feature = "study")]
        Err(e) if e.is::<cmd::study::UnstableRunning>() => {
            eprintln!("rig: {e}");
            ExitCode::from(plant_emulator::hunting::EXIT_UNSTABLE)
        }
        Err(e) => {
            eprintln!("rig: error: {e:#}");
            // Bad input (config, gain file, damper table) is exit 2, everything else 1.
            if e.downcast_ref::<rig::daemon::config::ConfigError>().is_some() {
                ExitCode::from(2)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

fn dispatch(c: Command) -> anyhow::Result<()> {
    match c {
        Command::Busload(a) => cmd::busload::busload(a),
        #[cfg(feature = "tools")]
        Command::Tour(a) => cmd::tools::tour(a),
        Command::Run(a) => cmd::daemon::run(a),
        Command::Log(a) => cmd::log::log(a),
        #[cfg(feature = "tools")]
        Command::Inject(a) => cmd::tools::inject(a),
        Command::Record(a) => cmd::recording::record(a),
        Command::Replay(a) => cmd::recording::replay(a),
        Command::Convert(a) => cmd::recording::convert(a),
        Command::Decode(a) => cmd::recording::decode(a),
        #[cfg(feature = "study")]
        Command::Sim(a) => cmd::study::sim(a),
        #[cfg(feature = "study")]
        Command::Report(a) => cmd::study::report(a),
        Command::Watch(a) => cmd::daemon::watch(a),
    }
}
