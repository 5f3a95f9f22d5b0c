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
    #[cfg(feature = "tools")]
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
        /// Override a config field, validated like the file: section.field=VALUE (a TOML value;
        /// a bare word is a string), e.g. --set actuator.kind=active. Repeatable.
        #[arg(long = "set", value_name = "KEY=VALUE", value_parser = rig::cli::parse_set)]
        set: Vec<(String, toml::Value)>,
        /// Validate the config and exit.
        #[arg(long)]
        check: bool,
        /// Also write the end-of-run summary as JSON to this file (counts, E2E verdicts by
        /// kind, latency and compute quantiles in µs; for scripts).
        #[arg(long, value_name = "FILE")]
        summary_json: Option<std::path::PathBuf>,
    },
    /// Log the daemon's RigState stream to MCAP (zstd chunks, JSON schema'd channel /rig/state).
    ///
    /// Starts before or after the daemon and follows it across restarts; lost samples are
    /// counted and recorded; SIGINT/SIGTERM write what is still queued (even if the daemon has
    /// exited), then finish a valid, indexed file.
    ///
    /// Example: rig log --out run.mcap --config rig/config/default.toml
    Log {
        /// Output file.
        #[arg(long)]
        out: std::path::PathBuf,
        /// iceoryx2 service [default: the config's publish.service, else railrig/state].
        #[arg(long)]
        service: Option<String>,
        /// The daemon's config, recorded as metadata with its gain files.
        #[arg(long)]
        config: Option<std::path::PathBuf>,
        /// The daemon's --set overrides, so that the config recorded is the one it ran.
        #[arg(long = "set", value_name = "KEY=VALUE", value_parser = rig::cli::parse_set, requires = "config")]
        set: Vec<(String, toml::Value)>,
        /// Stop after this many seconds.
        #[arg(long = "for")]
        duration_s: Option<f64>,
        /// Stop after this many states.
        #[arg(long)]
        count: Option<u64>,
        /// Start a new file every N MiB (NAME-0000.mcap, NAME-0001.mcap, ...; each complete and
        /// indexed; a restarted logger continues the numbering).
        #[arg(long)]
        rotate_mb: Option<u64>,
        /// Start a new file every N seconds.
        #[arg(long)]
        rotate_s: Option<f64>,
        /// Keep at most N files of the rotation, deleting the oldest (the disk budget is about
        /// N x --rotate-mb).
        #[arg(long)]
        keep: Option<usize>,
    },
    /// Fault-injection gateway: forwards frames between two buses both ways and applies EN 50159
    /// threats (repetition, deletion, insertion, resequencing, corruption, delay, masquerade) to
    /// one protected message at planned positions. Prints one line per threat applied.
    ///
    /// Example: rig inject --from socketcan:vcan1 --to socketcan:vcan0 --plan repetition@1500,corruption*5@4000
    #[cfg(feature = "tools")]
    Inject {
        /// Bus of the stream's sender (e.g. the plant emulator's).
        #[arg(long)]
        from: String,
        /// Bus of the receiver (e.g. the daemon's); its frames go back to `--from` unchanged.
        #[arg(long)]
        to: String,
        /// DBC message to attack.
        #[arg(long, default_value = "SensorFront")]
        message: String,
        /// THREAT[*COUNT]@FRAME, comma-separated; FRAME counts the message's frames from 0.
        #[arg(long)]
        plan: String,
        /// How long the delay threat holds frames back, ms.
        #[arg(long, default_value_t = 400)]
        delay_ms: u64,
        /// Stop after this many seconds (default: at SIGINT/SIGTERM).
        #[arg(long = "for")]
        duration_s: Option<f64>,
    },
    /// Record every frame of a bus to MCAP (.mcap) or a candump log (any other extension).
    ///
    /// Example: rig record --bus socketcan:vcan0 --out drive.mcap --decoded --rotate-mb 512
    Record {
        /// Bus spec.
        #[arg(long)]
        bus: String,
        /// Output file.
        #[arg(long)]
        out: std::path::PathBuf,
        /// Also write physical values per DBC message (MCAP only).
        #[arg(long)]
        decoded: bool,
        /// ID filter: hex IDs, comma-separated, each optionally ID:MASK.
        #[arg(long)]
        filter: Option<String>,
        /// Start a new file every N MiB (files are NAME-0000.EXT, NAME-0001.EXT, ...; each
        /// complete and indexed; a candump log ends within one line past the size, an MCAP file
        /// within one compressed chunk).
        #[arg(long)]
        rotate_mb: Option<u64>,
        /// Start a new file every N seconds.
        #[arg(long)]
        rotate_s: Option<f64>,
        /// Stop after this many seconds.
        #[arg(long = "for")]
        duration_s: Option<f64>,
        /// Stop after this many frames.
        #[arg(long)]
        count: Option<u64>,
        /// Socket receive buffer in bytes (SocketCAN; default: the kernel's).
        #[arg(long, default_value_t = 0)]
        rcvbuf: i32,
    },
    /// Replay an MCAP or candump recording onto a bus with its original timing.
    ///
    /// Example: rig replay drive.log --bus socketcan:vcan0 --speed 2 --loop 3
    Replay {
        /// Recording (.mcap or candump .log).
        file: std::path::PathBuf,
        /// Target bus for every interface (unless --map is given).
        #[arg(long)]
        bus: Option<String>,
        /// target=source: frames recorded on `source` go to `target` (interface or bus spec);
        /// repeatable; with maps, other interfaces are skipped (like canplayer).
        #[arg(long = "map", value_parser = rig::recording::replay::parse_map)]
        map: Vec<(String, String)>,
        /// Time scale (2 = twice as fast).
        #[arg(long, default_value_t = 1.0)]
        speed: f64,
        /// Passes through the file; 0 = until SIGINT.
        #[arg(long = "loop", default_value_t = 1)]
        loops: u32,
        /// ID filter: hex IDs, comma-separated, each optionally ID:MASK.
        #[arg(long)]
        filter: Option<String>,
        /// Ignore the recorded timing; send with --gap-ms between frames.
        #[arg(long)]
        ignore_timestamps: bool,
        /// Gap between frames with --ignore-timestamps, ms.
        #[arg(long, default_value_t = 1.0)]
        gap_ms: f64,
    },
    /// Convert between candump logs and MCAP (by extension).
    ///
    /// Example: rig convert drive.log drive.mcap --decoded
    Convert {
        /// Input file.
        input: std::path::PathBuf,
        /// Output file.
        output: std::path::PathBuf,
        /// Add decoded channels (MCAP output).
        #[arg(long)]
        decoded: bool,
    },
    /// Print every frame of a recording with its decoded signals (like cantools decode).
    ///
    /// Example: candump -L vcan0 | rig decode -
    Decode {
        /// Recording (.mcap or candump .log), or - for candump lines on stdin.
        file: std::path::PathBuf,
    },
    /// The ride-comfort study in one command: emulator and controller in one process over the
    /// in-process bus (the same encoded frames as on vcan), lockstep, one run per controller on
    /// the same track seed; an MCAP per run, a report (Markdown, SVG, JSON), and the table.
    ///
    /// Example: rig sim --duration 120 --track high --controllers passive,nonfragile_hinf
    #[cfg(feature = "study")]
    Sim {
        /// Controllers, comma-separated.
        #[arg(long, default_value = "passive,skyhook_on_off,skyhook_continuous,hinf,nonfragile_hinf", value_delimiter = ',', value_parser = rig::sim::parse_controller)]
        controllers: Vec<rig::daemon::config::ControllerChoice>,
        /// Speed, km/h (default: the vehicle file's, 300).
        #[arg(long)]
        speed: Option<f64>,
        /// Track: low, high (German low/high interference), straight, step:AMP_M@AT_M,
        /// bump:AMP_M,LEN_M@AT_M, sine:AMP_M,WAVELENGTH_M.
        #[arg(long, default_value = "low")]
        track: String,
        /// Simulated seconds per run.
        #[arg(long, default_value_t = 60.0)]
        duration: f64,
        /// Track seed (the same for every run).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Gain perturbation of the H-inf laws: a number d for K(1 + d), or class:N for N runs per
        /// law with dK = H F E, F drawn in the unit ball (seeds 1..N; the nonfragile files'
        /// class), reported as fractions broken and improvement kept (fragility.md, report.json).
        #[arg(long)]
        perturb: Option<String>,
        /// Daemon config the runs start from.
        /// Relative to the working directory; its control.gains_yaw's folder holds the gain files.
        #[arg(long, default_value = "rig/config/default.toml")]
        config: std::path::PathBuf,
        /// Vehicle file (default: plant-emulator/vehicles/default.toml).
        #[arg(long)]
        vehicle: Option<std::path::PathBuf>,
        /// Output folder: one MCAP per run, report.md, report.json, SVGs.
        #[arg(long, default_value = "sim-out")]
        out: std::path::PathBuf,
        /// Lateral actuator: semi-active (MR dampers), active (force actuators beside the passive
        /// dampers, with the vehicle file's lag and limits) or ideal (force as commanded).
        #[arg(long, default_value = "semi-active", value_parser = parse_actuator)]
        actuator: plant_emulator::vehicle::ActuatorKind,
        /// Gain-file folder (default: the config's for semi-active, its sibling `active` for
        /// force actuators).
        #[arg(long)]
        gains: Option<std::path::PathBuf>,
        /// Car body: full (the 17-DOF vehicle) or design-models (the paper's yaw and
        /// lateral/roll models driven by the bogie motion of the 17-DOF vehicle on the same
        /// track; needs a force actuator).
        #[arg(long, default_value = "full", value_parser = parse_plant)]
        plant: plant_emulator::BodyModel,
        /// Also run the paper's Table 1 conditions: passive against conventional H-inf yaw +
        /// nonfragile lateral in four settings (ideal force on the design models, ideal and
        /// active on the 17-DOF vehicle, MR damper), the paper's values beside ours.
        #[arg(long)]
        paper_conditions: bool,
    },
    /// Ride-comfort report of `rig sim` runs: per run and motion maxima, r.m.s., Sperling,
    /// EN 12299, spectra, wavelet packets, distribution; changes against passive; poles and
    /// zeros with and without gain perturbation.
    ///
    /// Example: rig report sim-out/*.mcap --out sim-out
    #[cfg(feature = "study")]
    Report {
        /// Runs (MCAP files written by rig sim).
        #[arg(required = true)]
        files: Vec<std::path::PathBuf>,
        /// Output folder.
        #[arg(long, default_value = "report")]
        out: std::path::PathBuf,
        /// Gain scale of the perturbed pole/zero tables: K(1 + delta).
        #[arg(long, default_value_t = 0.2)]
        delta: f64,
        /// Folder of the gain files the runs used (relative to the working directory).
        #[arg(long, default_value = "gains/default")]
        gains: std::path::PathBuf,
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
    let cli = Cli::parse();
    // The study prints its table; the in-process daemons' mode changes would drown it.
    #[cfg(feature = "study")]
    let default_filter = if matches!(cli.command, Command::Sim { .. }) { "error" } else { "info" };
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
    match run(cli) {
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
        Err(e) if e.is::<UnstableRunning>() => {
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

#[cfg(feature = "study")]
/// `rig sim`: runs whose vehicle hunted (EN 14363 criteria or sustained flange contact).
#[derive(Debug, thiserror::Error)]
#[error("unstable running in the runs of {0} (report written; see the running-stability lines above)")]
struct UnstableRunning(String);

#[cfg(feature = "study")]
fn parse_plant(s: &str) -> Result<plant_emulator::BodyModel, String> {
    match s {
        "full" | "17-dof" => Ok(plant_emulator::BodyModel::Full),
        "design-models" | "design_models" => Ok(plant_emulator::BodyModel::DesignModels),
        _ => Err(format!("unknown plant {s:?} (full or design-models)")),
    }
}

#[cfg(feature = "study")]
fn parse_actuator(s: &str) -> Result<plant_emulator::vehicle::ActuatorKind, String> {
    plant_emulator::vehicle::ActuatorKind::parse(s)
        .ok_or_else(|| format!("unknown actuator {s:?} (semi-active, active or ideal)"))
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Busload { bitrates } => {
            for (i, b) in bitrates.into_iter().enumerate() {
                anyhow::ensure!(b > 0, "bitrate must be positive");
                if i > 0 {
                    println!();
                }
                use dbc::busload::{Schedule, schedule_load};
                println!("semi-active (MR dampers): {}", schedule_load(dbc::MESSAGES, Schedule::SemiActive, b));
                println!("\nactive actuators: {}", schedule_load(dbc::MESSAGES, Schedule::Active, b));
            }
            Ok(())
        }
        #[cfg(feature = "tools")]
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
        Command::Run { config, bus, set, check, summary_json } => {
            let edits: Vec<(&str, toml::Value)> = set.iter().map(|(k, v)| (k.as_str(), v.clone())).collect();
            let mut cfg = rig::daemon::config::DaemonConfig::load_with(&config, &edits)?;
            if let Some(b) = bus {
                dbc::transport::parse_spec(&b).map_err(|r| anyhow::anyhow!("--bus {b}: {r}"))?;
                cfg.bus = b;
            }
            if check {
                println!(
                    "{}: valid ({} on {}, {} Hz, {} actuator)",
                    config.display(),
                    cfg.law.bus_kind().name(),
                    cfg.bus,
                    cfg.rate_hz,
                    cfg.actuator.setting().name()
                );
                return Ok(());
            }
            let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
            let summary = rt.block_on(rig::daemon::serve(&cfg))?;
            eprint!("{summary}");
            if let Some(path) = summary_json {
                rig::cli::write_json(&path, &summary)?;
            }
            Ok(())
        }
        Command::Watch { service, duration_s, every, slow_us } => {
            let d = duration_s.map(|d| rig::cli::secs_in("--for", d, 0.0)).transpose()?;
            rig::watch::run(&service, d.map(|d| d.as_secs_f64()), every, slow_us)
        }
        Command::Log { out, service, config, set, duration_s, count, rotate_mb, rotate_s, keep } => {
            anyhow::ensure!(rotate_mb != Some(0), "--rotate-mb must be at least 1");
            anyhow::ensure!(
                keep != Some(0) && (keep.is_none() || rotate_mb.is_some() || rotate_s.is_some()),
                "--keep needs --rotate-mb or --rotate-s, and at least 1 file"
            );
            let o = rig::recording::log::LogOptions {
                out: &out,
                service: service.as_deref(),
                config: config.as_deref(),
                set: &set,
                duration: duration_s.map(|d| rig::cli::secs_in("--for", d, 0.0)).transpose()?,
                max_states: count,
                rotate_bytes: rotate_mb.map(|m| m.saturating_mul(1024 * 1024)),
                rotate_every: rotate_s.map(|r| rig::cli::secs_in("--rotate-s", r, 1.0)).transpose()?,
                keep,
            };
            let s = rig::recording::log::run(&o)?;
            eprintln!(
                "rig log: {} states written to {} ({} file{}, {} old removed), {} missed, {} daemon restarts",
                s.written,
                out.display(),
                s.files,
                if s.files == 1 { "" } else { "s" },
                s.removed,
                s.missed,
                s.restarts
            );
            Ok(())
        }
        #[cfg(feature = "tools")]
        Command::Inject { from, to, message, plan, delay_ms, duration_s } => {
            let target =
                dbc::message_by_name(&message).ok_or_else(|| anyhow::anyhow!("--message {message}: not in the DBC"))?;
            let steps = rig::inject::parse_plan(&plan).map_err(|e| anyhow::anyhow!("--plan: {e}"))?;
            let mut inj = rig::inject::Injector::new(target, steps, std::time::Duration::from_millis(delay_ms))?;
            let limit = duration_s.map(|d| rig::cli::secs_in("--for", d, 0.0)).transpose()?;
            let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
            let s = rt.block_on(async {
                let stopped = dbc::shutdown::signal()?;
                let (mut up, mut down) = (dbc::open(&from)?, dbc::open(&to)?);
                eprintln!("rig inject: {from} -> {to}, attacking {} ({plan})", target.name);
                let stop = async {
                    tokio::select! {
                        _ = stopped => {}
                        () = async { match limit { Some(d) => tokio::time::sleep(d).await, None => std::future::pending().await } } => {}
                    }
                };
                let s = rig::inject::run(&mut inj, &mut up, &mut down, stop, |i, t_ns| {
                    println!(
                        "inject {} {} frame {} t_ns {t_ns} original {} (receiver should see {})",
                        i.threat,
                        target.name,
                        i.frame,
                        i.original,
                        i.threat.expected()
                    );
                })
                .await;
                anyhow::Ok(s)
            })?;
            eprintln!("rig inject: {s}");
            anyhow::ensure!(inj.done(), "the plan was not finished: fewer {} frames than planned", target.name);
            Ok(())
        }
        Command::Record { bus, out, decoded, filter, rotate_mb, rotate_s, duration_s, count, rcvbuf } => {
            dbc::transport::parse_spec(&bus).map_err(|r| anyhow::anyhow!("--bus {bus}: {r}"))?;
            let o = rig::recording::record::RecordOptions {
                bus,
                out,
                decoded,
                filter: filter.as_deref().map(rig::recording::parse_filter).transpose()?.unwrap_or_default(),
                rotate_bytes: rotate_mb.map(|m| m * 1024 * 1024),
                rotate_every: rotate_s.map(|r| rig::cli::secs_in("--rotate-s", r, 1.0)).transpose()?,
                duration: duration_s.map(|d| rig::cli::secs_in("--for", d, 0.0)).transpose()?,
                max_frames: count,
                rcvbuf,
            };
            let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
            let s = rt.block_on(rig::recording::record::run(&o))?;
            eprintln!(
                "rig record: {} frames, {} filtered out, {} lost in the receive path, {} remote or error frames not recorded, {} stamps held back to keep time increasing, files: {}",
                s.frames,
                s.filtered,
                s.lost,
                s.not_data,
                s.held_stamps,
                s.files.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(" ")
            );
            if s.frames == 0 {
                eprintln!(
                    "rig record: warning: no frame recorded{}",
                    if s.link_down { " (the interface was down)" } else { "" }
                );
            }
            Ok(())
        }
        Command::Replay { file, bus, map, speed, loops, filter, ignore_timestamps, gap_ms } => {
            let (frames, warn) = rig::recording::read_frames(&file)?;
            if let Some(w) = &warn {
                eprintln!("rig replay: warning: {w}");
            }
            anyhow::ensure!(
                !frames.is_empty(),
                "{}: no frame to replay{}",
                file.display(),
                if warn.is_some() { " (none recovered before the damage above)" } else { "" }
            );
            let o = rig::recording::replay::ReplayOptions {
                bus,
                map,
                speed,
                loops,
                filter: filter.as_deref().map(rig::recording::parse_filter).transpose()?.unwrap_or_default(),
                ignore_timestamps,
                gap: rig::cli::secs_in("--gap-ms / 1000", gap_ms / 1000.0, 0.0)?,
            };
            let s = rig::recording::replay::run(&frames, &o)?;
            eprintln!("rig replay: {s}");
            Ok(())
        }
        Command::Convert { input, output, decoded } => {
            let (n, warn) = rig::recording::convert::convert(&input, &output, decoded)?;
            if let Some(w) = warn {
                eprintln!("rig convert: warning: {w}");
            }
            eprintln!("rig convert: {n} frames, {} -> {}", input.display(), output.display());
            Ok(())
        }
        Command::Decode { file } => rig::recording::convert::decode(&file),
        #[cfg(feature = "study")]
        Command::Sim {
            controllers,
            speed,
            track,
            duration,
            seed,
            perturb,
            config,
            vehicle,
            out,
            actuator,
            gains,
            plant,
            paper_conditions,
        } => {
            let perturbation = perturb.as_deref().map(rig::cli::parse_perturbation).transpose()?;
            let o = rig::sim::SimOptions {
                config: config.clone(),
                controllers,
                vehicle,
                speed_kmh: speed,
                track,
                duration_s: duration,
                seed,
                out: out.clone(),
                perturbation,
                actuator,
                gains: gains.clone(),
                body: plant,
            };
            o.validate()?;
            let ticks = (o.duration_s * 1000.0) as u64;
            let bar = indicatif::ProgressBar::new(ticks * o.controllers.len() as u64);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{msg:<20} [{bar:40}] {percent:>3}% {elapsed_precise} eta {eta}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
            let names: Vec<&str> = o.controllers.iter().map(|c| rig::sim::controller_name(*c)).collect();
            let t0 = std::time::Instant::now();
            let runs = rig::sim::run(&o, |run, cycle| {
                bar.set_message(names[run]);
                bar.set_position(run as u64 * ticks + cycle.min(ticks));
            })?;
            bar.finish_and_clear();
            let sim_s = t0.elapsed().as_secs_f64();
            for r in &runs {
                anyhow::ensure!(
                    r.emulator.commands_rejected == 0,
                    "{}: {}",
                    rig::sim::controller_name(r.controller),
                    r.emulator
                );
            }
            let files: Vec<_> = runs.iter().map(|r| r.mcap.clone()).collect();
            let gain_dir = match gains {
                Some(g) => g,
                None => rig::sim::gain_dir_for(&config, actuator)?,
            };
            let delta = match perturbation {
                Some(rig::sim::Perturbation::Scale(d)) => d,
                _ => 0.2,
            };
            let mut loaded = rig::report::build(&files, &gain_dir, delta)?;
            if let Some(rig::sim::Perturbation::ClassDraws(n)) = perturbation {
                let bar = indicatif::ProgressBar::new(0);
                bar.set_style(
                    indicatif::ProgressStyle::with_template("fragility, {pos}/{len} runs [{bar:40}] eta {eta}")
                        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                        .progress_chars("=> "),
                );
                let study = rig::fragility::run(&o, n, |done, total| {
                    bar.set_length(total);
                    bar.set_position(done);
                })?;
                bar.finish_and_clear();
                loaded.report.fragility = Some(study);
            }
            if paper_conditions {
                loaded.report.paper_conditions = Some(rig::paper::run(&o)?);
            }
            rig::report::write(&loaded, &out, &rerun_command())?;
            println!("{}", rig::report::table(&loaded.report));
            if let Some(t) = &loaded.report.paper_conditions {
                println!("\nPaper conditions (Table 1):\n\n{}", rig::paper::table(t));
            }
            if let Some(f) = &loaded.report.fragility {
                println!("\nFragility in the closed loop:\n\n{}", rig::fragility::table(f));
            }
            println!(
                "{} runs of {} s simulated in {:.1} s wall; report: {}, figures: {}",
                runs.len(),
                o.duration_s,
                sim_s,
                out.join("report.md").display(),
                out.join("report.json").display()
            );
            let mut unstable = Vec::new();
            for r in &runs {
                let name = rig::sim::controller_name(r.controller);
                if r.stability.unstable() {
                    println!("{name}:");
                    for line in r.stability.to_string().lines() {
                        println!("  {line}");
                    }
                    unstable.push(name);
                }
            }
            if !unstable.is_empty() {
                return Err(UnstableRunning(unstable.join(", ")).into());
            }
            Ok(())
        }
        #[cfg(feature = "study")]
        Command::Report { files, out, delta, gains } => {
            let loaded = rig::report::build(&files, &gains, delta)?;
            rig::report::write(&loaded, &out, &rerun_command())?;
            println!("{}", rig::report::table(&loaded.report));
            println!("report: {}", out.join("report.md").display());
            Ok(())
        }
    }
}

/// The command that reproduces this report, for its header.
#[cfg(feature = "study")]
fn rerun_command() -> String {
    format!("cargo run --release -p rig -- {}", std::env::args().skip(1).collect::<Vec<_>>().join(" "))
}
