//! `rig`: the railrig command line. Thin wiring over the `rig` library.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// railrig: hardware-in-the-loop rig for the lateral semi-active suspension of a railway car.
#[derive(Parser)]
#[command(version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print the worst-case bus load of the DBC schedule (stuffed-bit model).
    ///
    /// Example: rig busload --bitrate 500000 --bitrate 1000000
    Busload {
        /// Bitrate in bit/s; repeat for several tables.
        #[arg(long = "bitrate", default_values_t = [500_000u32, 1_000_000])]
        bitrates: Vec<u32>,
    },
    /// Walk through the bus contract: bus load, one encoded and decoded cycle of every message
    /// over the in-process bus, and the E2E check against every EN 50159 threat.
    ///
    /// Example: rig tour --bus socketcan:vcan0   (while `candump -L vcan0` watches)
    Tour {
        /// Bus for the two parties: `mem:NAME` (default: a private in-process bus) or
        /// `socketcan:IFACE`.
        #[arg(long)]
        bus: Option<String>,
    },
    /// Run the controller daemon: sensor frames in, damper commands out, RigState published.
    ///
    /// The config is validated with every file it names before the bus is opened; on SIGINT or
    /// SIGTERM the daemon commands fail-safe and exits. Logs go to stderr (RUST_LOG filters).
    ///
    /// Example: rig run --config rig/config/vcan.toml
    Run {
        /// Config file (TOML; see rig/config/example.toml).
        #[arg(long)]
        config: std::path::PathBuf,
        /// Override the config's bus spec.
        #[arg(long)]
        bus: Option<String>,
        /// Validate the config and exit.
        #[arg(long)]
        check: bool,
    },
    /// Watch the daemon's RigState stream: mode, faults, currents and latency, twice a second.
    ///
    /// Example: rig watch --for 10
    Watch {
        /// iceoryx2 service.
        #[arg(long, default_value = rig::state::STATE_SERVICE)]
        service: String,
        /// Stop after this many seconds (default: until SIGINT).
        #[arg(long = "for")]
        duration_s: Option<f64>,
        /// Print every sample as one line instead of a summary twice a second.
        #[arg(long)]
        every: bool,
        /// Testing: sleep this long per sample received (a slow subscriber).
        #[arg(long, hide = true, default_value_t = 0)]
        slow_us: u64,
    },
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .init();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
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

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Busload { bitrates } => {
            for (i, b) in bitrates.into_iter().enumerate() {
                anyhow::ensure!(b > 0, "bitrate must be positive");
                if i > 0 {
                    println!();
                }
                println!("{}", dbc::busload::bus_load(dbc::MESSAGES, b));
            }
            Ok(())
        }
        Command::Tour { bus } => {
            let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
            let out = rt.block_on(async {
                match bus {
                    None => rig::tour::run().await,
                    Some(spec) => rig::tour::run_on(dbc::open(&spec)?, dbc::open(&spec)?).await,
                }
            })?;
            print!("{out}");
            Ok(())
        }
        Command::Run { config, bus, check } => {
            let mut cfg = rig::daemon::config::DaemonConfig::load(&config)?;
            if let Some(b) = bus {
                dbc::transport::parse_spec(&b).map_err(|r| anyhow::anyhow!("--bus {b}: {r}"))?;
                cfg.bus = b;
            }
            if check {
                println!(
                    "{}: valid ({} on {}, {} Hz)",
                    config.display(),
                    cfg.law.bus_kind().name(),
                    cfg.bus,
                    cfg.rate_hz
                );
                return Ok(());
            }
            let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
            let summary = rt.block_on(rig::daemon::serve(&cfg))?;
            eprint!("{summary}");
            Ok(())
        }
        Command::Watch { service, duration_s, every, slow_us } => rig::watch::run(&service, duration_s, every, slow_us),
    }
}
