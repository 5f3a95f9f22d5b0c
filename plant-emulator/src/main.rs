//! `plant-emulator`: the vehicle on a CAN bus, and the plant's own reports. Thin wiring.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use plant_emulator::damper::{Damper, characterise, table_csv};
use plant_emulator::emulator::{Clock, Emulator, EmulatorConfig};
use plant_emulator::model::critical_speed;
use plant_emulator::track::TrackKind;
use plant_emulator::vehicle::ActuatorKind;
use plant_emulator::{LateralDampers, Plant, PlantConfig, Vehicle};
use plant_emulator::{comfort, hunting};

/// The railrig plant emulator: a 17-DOF lateral vehicle model with MR dampers on a CAN bus.
#[derive(Parser)]
#[command(
    version,
    about,
    after_help = "Examples:
  plant-emulator run --bus socketcan:vcan0 --clock lockstep --duration 20
  plant-emulator run --bus socketcan:vcan0 --clock realtime --track high --speed-kmh 250
  plant-emulator passive-report
  plant-emulator characterise --out damper.csv"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum ClockArg {
    Lockstep,
    Realtime,
}

#[derive(clap::Args)]
struct Common {
    /// Vehicle file.
    #[arg(long, default_value = "plant-emulator/vehicles/default.toml")]
    vehicle: PathBuf,
    /// Track: low, high, straight, step:AMP_M@AT_M, bump:AMP_M,LEN_M@AT_M, sine:AMP_M,WAVELENGTH_M.
    #[arg(long, default_value = "low")]
    track: String,
    /// Speed in km/h (default: the vehicle file's).
    #[arg(long)]
    speed_kmh: Option<f64>,
    /// Seed of the track and the sensor noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Simulated duration, s.
    #[arg(long, default_value_t = 60.0)]
    duration: f64,
}

/// `plant-emulator run`.
#[derive(clap::Args)]
struct RunArgs {
    #[command(flatten)]
    common: Common,
    /// Bus: socketcan:IFACE or mem:NAME.
    #[arg(long)]
    bus: String,
    /// Clock: lockstep (wait for each command) or realtime (absolute deadlines).
    #[arg(long, value_enum, default_value = "lockstep")]
    clock: ClockArg,
    /// Lockstep: longest wait for a command before the tick goes on without one, ms.
    #[arg(long, default_value_t = 1000)]
    lockstep_wait_ms: u64,
    /// Lateral actuator: semi-active (MR dampers, DamperCommand), active or ideal (force
    /// actuators beside the passive dampers, ActuatorCommand). Default: the vehicle file's.
    #[arg(long, value_parser = parse_actuator)]
    actuator: Option<ActuatorKind>,
    /// Also write the summary and the ride figures as JSON to this file (for scripts).
    #[arg(long, value_name = "FILE")]
    summary_json: Option<std::path::PathBuf>,
    /// Play an FMI 2.0/3.0 co-simulation FMU as the vehicle instead of the native model
    /// (needs --map; docs/fmi.md). The vehicle file still gives the drivers' behaviour.
    #[arg(long, value_name = "FMU", requires = "map")]
    fmu: Option<PathBuf>,
    /// The map that ties the FMU to the bus.
    #[arg(long, value_name = "MAP.toml", requires = "fmu")]
    map: Option<PathBuf>,
    /// With --fmu: check the FMU and the map against each other and the DBC, start the FMU,
    /// and exit (0 if usable, 2 with the reason if not) without opening the bus.
    #[arg(long, requires = "fmu")]
    check: bool,
    /// With --fmu: load the FMU in this process instead of a child process (faster; but a
    /// crash in the FMU's code ends the emulator, and a hang stalls it).
    #[arg(long, requires = "fmu")]
    fmu_in_process: bool,
    /// With --fmu in its child process: a doStep still running after this much wall time is
    /// a hang, and the plant fails with that reason. Default: 10 s in lockstep; in real time
    /// the deadline, ten ticks (10 ms at 1 kHz), long after the daemon's sensor timeout.
    #[arg(long, value_name = "S", requires = "fmu", conflicts_with = "fmu_in_process", allow_hyphen_values = true)]
    fmu_step_limit_s: Option<f64>,
}

/// The run-down `critical-speed` and `passive-report` use: from 500 km/h down to 50 in 25 km/h
/// steps of 8 s each, every wheelset displaced 8 mm at the start (near the 9.1 mm flange).
const RUN_DOWN: (f64, f64, f64, f64, f64) = (500.0, 50.0, 25.0, 8.0, 0.008);

#[derive(Subcommand)]
enum Command {
    /// Play the vehicle on a bus: sensor frames out, damper commands in.
    Run(RunArgs),
    /// Passive run: car-body lateral acceleration r.m.s., Sperling index, and the linear model's
    /// hunting critical speed.
    PassiveReport {
        #[command(flatten)]
        common: Common,
    },
    /// Critical speeds: the linear model's (eigenvalues) and the nonlinear model's by the
    /// run-down method (perfect track, wheelsets displaced near the flange, speed lowered in
    /// steps until the limit cycle dies).
    CriticalSpeed {
        /// Vehicle file.
        #[arg(long, default_value = "plant-emulator/vehicles/default.toml")]
        vehicle: PathBuf,
        /// Start of the run-down, km/h.
        #[arg(long, default_value_t = RUN_DOWN.0)]
        from_kmh: f64,
        /// Lowest speed tried, km/h.
        #[arg(long, default_value_t = RUN_DOWN.1)]
        to_kmh: f64,
        /// Speed step, km/h.
        #[arg(long, default_value_t = RUN_DOWN.2)]
        step_kmh: f64,
        /// Simulated time per step, s.
        #[arg(long, default_value_t = RUN_DOWN.3)]
        settle_s: f64,
        /// Initial lateral displacement of every wheelset, m.
        #[arg(long, default_value_t = RUN_DOWN.4)]
        start_m: f64,
    },
    /// Step an FMI co-simulation FMU alone, with no inputs, and print every numeric output at
    /// every communication point as CSV: to inspect a user's FMU before it plays the vehicle, and
    /// to compare this importer with another on the same FMU.
    FmuTrace {
        /// The FMU file.
        fmu: PathBuf,
        /// Communication step, s.
        #[arg(long)]
        step: f64,
        /// Start time, s (default: the FMU's default experiment, else 0).
        #[arg(long)]
        start: Option<f64>,
        /// Stop time, s (default: the FMU's default experiment, else start + 1).
        #[arg(long)]
        stop: Option<f64>,
        /// Output CSV (stdout if absent).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Write the vehicle as an FMI 3.0 co-simulation FMU (the same model, track generator, MR
    /// dampers and sensors, in the FMU's binary), and beside it the map that plays it on the bus
    /// (`OUT` with `.map.toml` for `.fmu`).
    ExportFmu {
        /// The FMU file to write.
        #[arg(long)]
        out: PathBuf,
        /// Vehicle file carried in the FMU.
        #[arg(long, default_value = "plant-emulator/vehicles/default.toml")]
        vehicle: PathBuf,
        /// The actuator the FMU's inputs command: semi-active (currents), active or ideal
        /// (forces). Default: the vehicle file's.
        #[arg(long, value_parser = parse_actuator)]
        actuator: Option<ActuatorKind>,
    },
    /// Damper test bench: force over velocity at several currents, as a CSV table.
    Characterise {
        /// Vehicle file.
        #[arg(long, default_value = "plant-emulator/vehicles/default.toml")]
        vehicle: PathBuf,
        /// Output CSV (stdout if absent).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

/// Input the command refuses (a file or an argument): exit code 2, like a usage error.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
struct BadInput(String);

/// A report whose verdict is unstable running: printed, then exit code [`hunting::EXIT_UNSTABLE`].
#[derive(Debug, thiserror::Error)]
#[error("unstable running (see the running-stability lines above)")]
struct Unstable;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some(plant_emulator::fmu_plant::host::SUBCOMMAND) {
        return ExitCode::from(plant_emulator::fmu_plant::host::serve(&args[1..]) as u8);
    }
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.is::<Unstable>() => {
            eprintln!("plant-emulator: {e}");
            ExitCode::from(hunting::EXIT_UNSTABLE)
        }
        Err(e) if e.is::<BadInput>() => {
            eprintln!("plant-emulator: error: {}", fileio::one_line(e.as_ref()));
            ExitCode::from(2)
        }
        Err(e) => {
            eprintln!("plant-emulator: error: {}", fileio::one_line(e.as_ref()));
            ExitCode::FAILURE
        }
    }
}

fn parse_actuator(s: &str) -> Result<ActuatorKind, String> {
    ActuatorKind::parse(s).ok_or_else(|| format!("unknown actuator {s:?} (semi-active, active or ideal)"))
}

fn plant_config(c: &Common, lateral: LateralDampers) -> anyhow::Result<PlantConfig> {
    let mut v = Vehicle::from_file(&c.vehicle)?;
    if let Some(kmh) = c.speed_kmh {
        anyhow::ensure!(
            kmh.is_finite() && kmh > 0.0 && kmh <= 1000.0,
            "--speed-kmh must be in (0, 1000], got {kmh:.6e}"
        );
        v.operation.speed_m_per_s = kmh / 3.6;
    }
    anyhow::ensure!(
        c.duration.is_finite() && c.duration > 0.0 && c.duration <= 86_400.0,
        "--duration must be in (0, 86400] s, got {:.6e}",
        c.duration
    );
    let track = TrackKind::parse(&c.track).map_err(anyhow::Error::msg)?;
    Ok(PlantConfig::new(v, track, c.seed, c.duration, lateral))
}

/// Opens an FMU, checks its map, and starts it as the plant of `cfg`'s run: in a child process
/// of this executable with `host`'s wall limit per step, or in this process (`None`).
fn fmu_plant(
    fmu: &std::path::Path,
    map: &std::path::Path,
    cfg: &PlantConfig,
    track: &str,
    host: Option<std::time::Duration>,
) -> anyhow::Result<plant_emulator::fmu_plant::FmuPlant> {
    use plant_emulator::fmu_map::{FmuMap, RunValues};
    let opened = plant_emulator::fmu::Fmu::open(fmu).map_err(|e| BadInput(e.to_string()))?;
    let force = cfg.lateral.is_force_commanded();
    let map = FmuMap::load(map, opened.description(), force, 1.0 / cfg.rate_hz).map_err(|e| BadInput(e.to_string()))?;
    let run = RunValues {
        speed_m_per_s: cfg.vehicle.operation.speed_m_per_s,
        track: track.to_string(),
        seed: cfg.seed,
        noise_seed: cfg.sensor_seed.unwrap_or(cfg.seed),
        duration_s: cfg.duration_s,
    };
    let started = match host {
        Some(limit) => {
            let exe = std::env::current_exe().map_err(|e| anyhow::anyhow!("this executable: {e}"))?;
            plant_emulator::fmu_plant::FmuPlant::in_child(&exe, &opened, map, &run, force, limit)
        }
        None => plant_emulator::fmu_plant::FmuPlant::new(&opened, map, &run, force),
    };
    started.map_err(|e| anyhow::Error::new(BadInput(e.to_string())))
}

/// One run on a bus, whichever plant plays the vehicle.
struct Play<'a, F> {
    rt: tokio::runtime::Runtime,
    shutdown: F,
    bus: &'a str,
    summary_json: Option<&'a std::path::Path>,
}

impl<F: std::future::Future<Output = ()>> Play<'_, F> {
    fn run<P: plant_emulator::boundary::PlantModel>(self, mut emu: Emulator<P>) -> anyhow::Result<()> {
        let Self { rt, shutdown, bus, summary_json } = self;
        rt.block_on(async {
            let mut bus = dbc::open(bus)?;
            let result = emu.run(&mut bus, shutdown).await;
            let summary = emu.summary();
            println!("{summary}");
            // The ride the controller gave (after 3 s of start-up), for comparisons.
            let lat: Vec<f64> = emu.records().iter().skip(3000).map(|r| r.body.lateral_mps2).collect();
            let drivers = emu.config().plant.vehicle.actuator.kind.name();
            let ride = (!lat.is_empty()).then(|| Ride {
                lateral_rms_mps2: plant_emulator::comfort::rms(&lat),
                lateral_max_mps2: plant_emulator::comfort::max_abs(&lat),
                ticks: lat.len() as u64,
                drivers,
                failsafe_ticks: emu.records().iter().filter(|r| r.failsafe).count() as u64,
            });
            if let Some(r) = &ride {
                println!(
                    "ride: car-body lateral acceleration r.m.s. {:.4} m/s^2, max {:.4} m/s^2 over {} ticks after 3 s; {} drivers in fail-safe {} ticks",
                    r.lateral_rms_mps2, r.lateral_max_mps2, r.ticks, r.drivers, r.failsafe_ticks
                );
            }
            if let Some(path) = summary_json {
                let text = serde_json::to_string_pretty(&RunReport { summary, ride })?;
                fileio::write_atomic(path, text + "\n")
                    .map_err(|e| anyhow::anyhow!("--summary-json {}: {e}", path.display()))?;
            }
            result?;
            anyhow::Ok(())
        })
    }
}

/// `run --summary-json`: the run's counts and the ride it gave.
#[derive(serde::Serialize)]
struct RunReport {
    #[serde(flatten)]
    summary: plant_emulator::emulator::Summary,
    /// After 3 s of start-up; absent for a run of 3 s or less.
    ride: Option<Ride>,
}

/// The car body's lateral ride after start-up.
#[derive(serde::Serialize)]
struct Ride {
    lateral_rms_mps2: f64,
    lateral_max_mps2: f64,
    /// Ticks it is computed over.
    ticks: u64,
    /// semi-active, active or ideal.
    drivers: &'static str,
    /// Of those, ticks with a driver in fail-safe.
    failsafe_ticks: u64,
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Run(a) => emulate(a),
        Command::PassiveReport { common } => passive_report(&common),
        Command::CriticalSpeed { vehicle, from_kmh, to_kmh, step_kmh, settle_s, start_m } => {
            critical_speeds(&vehicle, from_kmh, to_kmh, step_kmh, settle_s, start_m)
        }
        Command::FmuTrace { fmu, step, start, stop, out } => {
            let fmu = plant_emulator::fmu::Fmu::open(&fmu).map_err(|e| BadInput(e.to_string()))?;
            let exp = fmu.description().default_experiment;
            let start = start.or(exp.start_s).unwrap_or(0.0);
            let stop = stop.or(exp.stop_s).unwrap_or(start + 1.0);
            let trace = plant_emulator::fmu::trace::trace(&fmu, start, stop, step).map_err(|e| match e {
                plant_emulator::fmu::FmuError::Usage(m) => anyhow::Error::new(BadInput(m)),
                other => anyhow::Error::new(other),
            })?;
            if !trace.skipped.is_empty() {
                eprintln!("plant-emulator: outputs that are not numbers, not traced: {}", trace.skipped.join(", "));
            }
            if let Some(t) = trace.terminated_at_s {
                eprintln!("plant-emulator: the FMU ended the simulation at t = {t} s");
            }
            let csv = trace.to_csv();
            match out {
                Some(p) => fileio::write_atomic(&p, csv).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?,
                None => print!("{csv}"),
            }
            Ok(())
        }
        Command::ExportFmu { out, vehicle, actuator } => {
            use plant_emulator::fmu_export as fx;
            let text = fileio::read_text(&vehicle, fileio::TEXT_MAX_BYTES)
                .map_err(|e| BadInput(format!("{}: {e}", vehicle.display())))?;
            let v =
                Vehicle::from_toml_str(&text, &vehicle.display().to_string()).map_err(|e| BadInput(e.to_string()))?;
            let spec = fx::ExportSpec {
                actuator: actuator.unwrap_or(v.actuator.kind),
                speed_m_per_s: v.operation.speed_m_per_s,
                duration_s: 60.0,
                vehicle_toml: text,
            };
            let library = fx::find_library()?;
            fx::write_fmu(&spec, &library, &out)?;
            let map = out.with_extension("map.toml");
            let name = out.file_name().map_or_else(|| out.display().to_string(), |n| n.to_string_lossy().into_owned());
            fileio::write_atomic(&map, fx::map_file(&spec, &name))
                .map_err(|e| anyhow::anyhow!("{}: {e}", map.display()))?;
            println!("wrote {} ({} actuators) and {}", out.display(), spec.actuator.name(), map.display());
            Ok(())
        }
        Command::Characterise { vehicle, out } => {
            let v = Vehicle::from_file(&vehicle)?;
            let d = Damper::new(&v.mr_damper);
            let currents: Vec<f64> = (0..=8).map(|k| k as f64 * 0.25).collect();
            let velocities = [0.005, 0.01, 0.02, 0.04, 0.06, 0.08, 0.1, 0.15, 0.2, 0.3];
            let table = table_csv(&characterise(&d, &currents, &velocities));
            match out {
                Some(p) => fileio::write_atomic(&p, table).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?,
                None => print!("{table}"),
            }
            Ok(())
        }
    }
}

/// `plant-emulator run`: the vehicle (native, or an FMU with its map) on a bus until its ticks
/// are done or a signal stops it.
fn emulate(a: RunArgs) -> anyhow::Result<()> {
    let RunArgs {
        common,
        bus,
        clock,
        lockstep_wait_ms,
        actuator,
        summary_json,
        fmu,
        map,
        check,
        fmu_in_process,
        fmu_step_limit_s,
    } = a;
    let mut cfg = plant_config(&common, LateralDampers::SemiActive)?;
    if let Some(kind) = actuator {
        cfg.vehicle.actuator.kind = kind;
    }
    cfg.lateral = LateralDampers::of_vehicle(&cfg.vehicle);
    let clock = match clock {
        ClockArg::Lockstep => Clock::Lockstep,
        ClockArg::Realtime => Clock::Realtime,
    };
    anyhow::ensure!(lockstep_wait_ms > 0, "--lockstep-wait-ms must be > 0");
    let mut ecfg = EmulatorConfig::new(cfg, clock);
    ecfg.lockstep_wait = std::time::Duration::from_millis(lockstep_wait_ms);
    ecfg.record = true;
    // Signals first (in the runtime that will run the loop), so that SIGTERM while the
    // plant is set up — a long run's track takes seconds — still ends with a summary.
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    let shutdown = {
        let _in_runtime = rt.enter();
        shutdown_signal()?
    };
    let play = Play { rt, shutdown, bus: &bus, summary_json: summary_json.as_deref() };
    match (fmu, map) {
        (Some(fmu), Some(map)) => {
            let host = if fmu_in_process {
                None
            } else {
                let default_s = match clock {
                    Clock::Lockstep => 10.0,
                    Clock::Realtime => 10.0 / ecfg.plant.rate_hz,
                };
                let s = fmu_step_limit_s.unwrap_or(default_s);
                if !(s.is_finite() && s > 0.0 && s <= 86_400.0) {
                    return Err(BadInput(format!("--fmu-step-limit-s {s}: must be in (0, 86400] s")).into());
                }
                Some(std::time::Duration::from_secs_f64(s))
            };
            let plant = fmu_plant(&fmu, &map, &ecfg.plant, &common.track, host)?;
            if check {
                println!(
                    "{}: usable with {} as the vehicle (first outputs read after initialisation)",
                    map.display(),
                    fmu.display()
                );
                return Ok(());
            }
            play.run(Emulator::with_plant(ecfg, plant))
        }
        _ => play.run(Emulator::new(ecfg)),
    }
}

/// `plant-emulator passive-report`: a passive run's ride figures and running stability.
fn passive_report(common: &Common) -> anyhow::Result<()> {
    // 2 s of start-up are dropped and Sperling's index needs 5 s windows after them.
    anyhow::ensure!(common.duration >= 7.0, "--duration must be at least 7 s for a report, got {}", common.duration);
    let cfg = plant_config(common, LateralDampers::Passive)?;
    let v = cfg.vehicle.clone();
    let fs = cfg.rate_hz;
    let t0 = std::time::Instant::now();
    let mut plant = Plant::new(cfg);
    let n = (common.duration * fs).round() as usize;
    let (mut lat, mut front, mut rear) = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
    let mut stab = hunting::StabilityRecorder::with_capacity(n);
    for _ in 0..n {
        plant.step();
        let a = plant.body_accelerations();
        lat.push(a.lateral_mps2);
        front.push(a.front_mps2);
        rear.push(a.rear_mps2);
        stab.record(&plant);
    }
    let wall = t0.elapsed().as_secs_f64();
    // Skip the first 2 s (the car starts at rest on the track).
    let skip = (2.0 * fs) as usize;
    let (lat, front, rear) = (&lat[skip..], &front[skip..], &rear[skip..]);
    println!(
        "passive run: {} at {:.0} km/h, {} s ({} s evaluated), seed {}, simulated in {wall:.2} s",
        common.track,
        v.operation.speed_m_per_s * 3.6,
        common.duration,
        common.duration - 2.0,
        common.seed
    );
    for (name, x) in [("car body CG", lat), ("above front bogie", front), ("above rear bogie", rear)] {
        anyhow::ensure!(
            x.iter().all(|a| a.is_finite()),
            "the plant produced a non-finite acceleration {name} (a vehicle outside what the model can run)"
        );
        let w = comfort::sperling(x, fs, comfort::sperling_weight_lateral).ok_or_else(|| {
            anyhow::anyhow!("Sperling index {name}: the run is too short (duration {} s)", common.duration)
        })?;
        println!(
            "  lateral acceleration {name:<18} r.m.s. {:.4} m/s^2  max {:.4} m/s^2  Sperling {w:.3} ({})",
            comfort::rms(x),
            comfort::max_abs(x),
            comfort::sperling_class(w)
        );
    }
    // Both critical speeds, the one that bounds running first: above the nonlinear one the car
    // hunts after a large disturbance; the linear one is stability to small disturbances only.
    let (from, to, step, settle, start) = RUN_DOWN;
    let rd = hunting::run_down(&v, from / 3.6, to / 3.6, step / 3.6, settle, start, 4);
    match (rd.critical_speed_m_per_s, rd.hunting_at_bottom) {
        (Some(vc), _) => println!(
            "  critical speed, nonlinear (run-down from {from} km/h, wheelsets {:.0} mm off): {:.0} km/h: above it the car can hunt after a large disturbance",
            start * 1e3,
            vc * 3.6
        ),
        (None, true) => println!("  critical speed, nonlinear (run-down): below {to} km/h (still hunting there)"),
        (None, false) => println!("  critical speed, nonlinear (run-down): above {from} km/h (no limit cycle formed)"),
    }
    match critical_speed(&v, 10.0, 400.0) {
        Some(vc) => println!(
            "  critical speed, linear model (eigenvalues): {:.0} km/h: stability to small disturbances only",
            vc * 3.6
        ),
        None => println!("  critical speed, linear model (eigenvalues): above 1440 km/h"),
    }
    let report = stab.report(&v, fs, skip);
    for line in report.to_string().lines() {
        println!("  {line}");
    }
    let unstable = report.unstable();
    if unstable {
        return Err(Unstable.into());
    }
    Ok(())
}

/// `plant-emulator critical-speed`: the linear model's critical speed and the nonlinear
/// model's by run-down.
fn critical_speeds(
    vehicle: &std::path::Path,
    from_kmh: f64,
    to_kmh: f64,
    step_kmh: f64,
    settle_s: f64,
    start_m: f64,
) -> anyhow::Result<()> {
    let v = Vehicle::from_file(vehicle)?;
    anyhow::ensure!(
        from_kmh.is_finite() && to_kmh.is_finite() && to_kmh > 0.0 && from_kmh > to_kmh && from_kmh <= 1000.0,
        "--from-kmh and --to-kmh: need 0 < to < from <= 1000 (got {from_kmh}, {to_kmh})"
    );
    anyhow::ensure!(step_kmh.is_finite() && step_kmh >= 1.0, "--step-kmh must be at least 1 (got {step_kmh})");
    anyhow::ensure!(
        settle_s.is_finite() && (1.0..=120.0).contains(&settle_s),
        "--settle-s must be in [1, 120] (got {settle_s})"
    );
    anyhow::ensure!(
        start_m.is_finite() && start_m > 0.0 && start_m <= 0.05,
        "--start-m must be in (0, 0.05] m (got {start_m})"
    );
    match critical_speed(&v, 10.0, 400.0) {
        Some(vc) => println!("linear model critical speed (eigenvalues): {:.0} km/h", vc * 3.6),
        None => println!("linear model critical speed (eigenvalues): above 1440 km/h"),
    }
    let t0 = std::time::Instant::now();
    let rd = hunting::run_down(&v, from_kmh / 3.6, to_kmh / 3.6, step_kmh / 3.6, settle_s, start_m, 4);
    println!("run-down from {from_kmh} km/h, wheelsets displaced {:.1} mm, {settle_s} s per step:", start_m * 1e3);
    println!("  speed km/h   wheelset amplitude mm   frequency Hz   bogie accel max m/s^2");
    let mut pts = rd.points.clone();
    pts.sort_by(|a, b| b.speed_m_per_s.total_cmp(&a.speed_m_per_s));
    for p in &pts {
        let f = p.frequency_hz.map_or("-".to_string(), |f| format!("{f:.2}"));
        println!(
            "  {:>10.1}   {:>21.3}   {:>12}   {:>21.3}",
            p.speed_m_per_s * 3.6,
            p.amplitude_m * 1e3,
            f,
            p.bogie_accel_mps2
        );
    }
    match (rd.critical_speed_m_per_s, rd.hunting_at_bottom) {
        (Some(vc), _) => println!("nonlinear critical speed (run-down): {:.0} km/h", vc * 3.6),
        (None, true) => {
            println!("nonlinear critical speed (run-down): below {to_kmh} km/h (still hunting there)")
        }
        (None, false) => {
            println!("nonlinear critical speed (run-down): above {from_kmh} km/h (no limit cycle formed)")
        }
    }
    println!("({} steps simulated in {:.1} s)", rd.points.len(), t0.elapsed().as_secs_f64());
    Ok(())
}

/// SIGINT or SIGTERM, registered now (not when first polled): the one stop of every railrig
/// process ([`dbc::shutdown`]).
fn shutdown_signal() -> anyhow::Result<impl std::future::Future<Output = ()>> {
    let stopped = dbc::shutdown::signal()?;
    Ok(async move {
        stopped.await;
    })
}
