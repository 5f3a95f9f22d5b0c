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
    #[cfg(feature = "monitor")]
    Monitor(cmd::monitor::MonitorArgs),
    #[cfg(feature = "study")]
    Sim(cmd::study::SimArgs),
    #[cfg(feature = "study")]
    Report(cmd::study::ReportArgs),
    #[cfg(feature = "study")]
    Study(cmd::study::StudyArgs),
    #[cfg(feature = "study")]
    ExportFmu(cmd::fmi::ExportFmuArgs),
    Watch(cmd::daemon::WatchArgs),
}

fn main() -> ExitCode {
    // `rig sim --plant fmu:…` runs each FMU in a child process: this program, as its host.
    #[cfg(feature = "study")]
    {
        let args: Vec<String> = std::env::args().skip(1).collect();
        if args.first().map(String::as_str) == Some(plant_emulator::fmu_plant::host::SUBCOMMAND) {
            return ExitCode::from(plant_emulator::fmu_plant::host::serve(&args[1..]) as u8);
        }
    }
    let cli = Cli::parse();
    // The study prints its table; the in-process daemons' mode changes would drown it.
    #[cfg(feature = "study")]
    let default_filter = if matches!(cli.command, Command::Sim(_) | Command::Study(_)) { "error" } else { "info" };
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
    let Err(e) = dispatch(cli.command) else { return ExitCode::SUCCESS };
    let failure = cmd::failure::Failure::of(&e);
    match failure {
        cmd::failure::Failure::BrokenPipe => {}
        // Its figures are printed; the line says which runs hunted.
        cmd::failure::Failure::UnstableRunning | cmd::failure::Failure::ControllerFailSafe => {
            eprintln!("rig: {}", rig::cli::one_line(&e))
        }
        cmd::failure::Failure::BadInput | cmd::failure::Failure::Other => {
            eprintln!("rig: error: {}", rig::cli::one_line(&e))
        }
    }
    ExitCode::from(failure.exit_code())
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
        #[cfg(feature = "monitor")]
        Command::Monitor(a) => cmd::monitor::monitor(a),
        #[cfg(feature = "study")]
        Command::Sim(a) => cmd::study::sim(a),
        #[cfg(feature = "study")]
        Command::Report(a) => cmd::study::report(a),
        #[cfg(feature = "study")]
        Command::Study(a) => cmd::study::study(a),
        #[cfg(feature = "study")]
        Command::ExportFmu(a) => cmd::fmi::export_fmu(a),
        Command::Watch(a) => cmd::daemon::watch(a),
    }
}
