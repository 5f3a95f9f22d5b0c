//! `rig sim`: emulator and controller in one process over the in-process bus (the same encoded
//! frames as on vcan), lockstep, one run per controller on the same track seed; an MCAP per run
//! (`/rig/state` every cycle, `/plant/body` every tick, simulated time as log time).

use std::path::{Path, PathBuf};

use dbc::{MemBus, MemClock};
use plant_emulator::emulator::{Clock, Emulator, EmulatorConfig, Summary, TickRecord};
use plant_emulator::track::TrackKind;
use plant_emulator::vehicle::ActuatorKind;
use plant_emulator::{LateralDampers, PlantConfig, Vehicle};

use crate::daemon::config::{ControllerChoice, DaemonConfig};
use crate::daemon::core::Counters;
use crate::daemon::laws::Law;
use crate::daemon::publish::StateSink;
use crate::daemon::run::NoHooks;
use crate::daemon::state::RigState;
use crate::recording::mcapfile::{FileUse, McapOut, PlantSample};

/// The cycles in which the daemon was not running its law, from its published states: a run's
/// figures with the controller in fail-safe are the passive car's, and must not read as the
/// law's. The shutdown cycle (the loop ending) is not counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DaemonModes {
    /// Cycles in fail-safe (RigMode 3).
    pub failsafe_cycles: u64,
    /// Cycles in Active with a fault short of fail-safe (a sensor value refused and the last
    /// valid one held, a stream missing): the law ran on held inputs.
    pub degraded_cycles: u64,
    /// Fault bits seen in those cycles ([`crate::daemon::state::fault`]).
    pub causes: u16,
}

impl DaemonModes {
    /// Counts one cycle's state.
    pub fn add(&mut self, s: &RigState) {
        use dbc::RigMode;
        if s.faults & crate::daemon::state::fault::SHUTDOWN != 0 {
            return;
        }
        let cause = s.faults & !crate::daemon::state::fault::SHUTDOWN;
        if s.mode == RigMode::FailSafe.raw() as u8 {
            self.failsafe_cycles += 1;
            self.causes |= cause;
        } else if s.mode == RigMode::Active.raw() as u8 && cause != 0 {
            self.degraded_cycles += 1;
            self.causes |= cause;
        }
    }

    /// The counts of a run's states.
    pub fn of(states: &[RigState]) -> Self {
        let mut m = Self::default();
        for s in states {
            m.add(s);
        }
        m
    }

    /// The causes by name (`gain`, `sensor_timeout,e2e`; `none`).
    pub fn causes_text(&self) -> String {
        let mut s = String::new();
        crate::daemon::state::fault::describe(self.causes, &mut s);
        s
    }
}

/// What a closed-loop run gave.
pub struct LoopOutcome {
    /// Every tick of the plant.
    pub records: Vec<TickRecord>,
    /// The running-stability verdict after the 3 s start-up.
    pub stability: plant_emulator::hunting::StabilityReport,
    /// Daemon counters.
    pub counters: Counters,
    /// Entries into fail-safe (the shutdown cycle is one).
    pub failsafe_entries: u32,
    /// Latency quantiles, ns.
    pub latency_p50_ns: u64,
    /// p99, ns.
    pub latency_p99_ns: u64,
    /// The emulator's account.
    pub emulator: Summary,
    /// The plant failed and the run ended there (an FMU plant: a step's error, a non-finite
    /// output): the records stop at that tick.
    pub plant_fault: Option<plant_emulator::boundary::PlantFault>,
}

/// Emulator and daemon on one thread over a private in-process bus, lockstep; every tick of the
/// plant recorded.
pub fn closed_loop<S: StateSink>(
    cfg: &DaemonConfig,
    law: Law,
    plant: PlantConfig,
    sink: &mut S,
) -> anyhow::Result<LoopOutcome> {
    closed_loop_with(cfg, law, plant, sink, true)
}

/// [`closed_loop`], with the plant's ticks recorded or not (`records` then empty): the
/// no-allocation test runs the loop without the recording's growing vector.
pub fn closed_loop_with<S: StateSink>(
    cfg: &DaemonConfig,
    law: Law,
    plant: PlantConfig,
    sink: &mut S,
    record: bool,
) -> anyhow::Result<LoopOutcome> {
    let mut ecfg = EmulatorConfig::new(plant, Clock::Lockstep);
    ecfg.record = record;
    closed_loop_on(cfg, law, Emulator::new(ecfg), sink)
}

/// [`closed_loop`] with the vehicle played by a user's FMU ([`FmuSetup`]): the same loop,
/// frames and records.
pub fn closed_loop_fmu<S: StateSink>(
    cfg: &DaemonConfig,
    law: Law,
    plant: PlantConfig,
    fmu: &FmuSetup,
    sink: &mut S,
) -> anyhow::Result<LoopOutcome> {
    let run = plant_emulator::fmu_map::RunValues {
        speed_m_per_s: plant.vehicle.operation.speed_m_per_s,
        track: fmu.track.clone(),
        seed: plant.seed,
        noise_seed: plant.sensor_seed.unwrap_or(plant.seed),
        duration_s: plant.duration_s,
    };
    let force = plant.lateral.is_force_commanded();
    let model = match &fmu.host {
        Some((exe, limit)) => {
            plant_emulator::fmu_plant::FmuPlant::in_child(exe, &fmu.fmu, fmu.map.clone(), &run, force, *limit)?
        }
        None => plant_emulator::fmu_plant::FmuPlant::new(&fmu.fmu, fmu.map.clone(), &run, force)?,
    };
    let mut ecfg = EmulatorConfig::new(plant, Clock::Lockstep);
    ecfg.record = true;
    closed_loop_on(cfg, law, Emulator::with_plant(ecfg, model), sink)
}

/// A user's FMU opened and its map checked, once for all the runs of a study.
#[derive(Clone)]
pub struct FmuSetup {
    /// The FMU.
    pub fmu: plant_emulator::fmu::Fmu,
    /// Its checked map.
    pub map: plant_emulator::fmu_map::FmuMap,
    /// The track text the runs pass as `run.track`.
    pub track: String,
    /// Each run's FMU in a child process of this executable, with this wall limit per tick;
    /// `None`: in this process.
    pub host: Option<(PathBuf, std::time::Duration)>,
}

/// Which FMU plays the vehicle, and its map (`rig sim --plant fmu:PATH --fmu-map MAP`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FmuChoice {
    /// The FMU file.
    pub fmu: PathBuf,
    /// The map file.
    pub map: PathBuf,
    /// Run each FMU in a child process (a crash or a hang there ends that run only), with this
    /// wall limit per tick; `None`: in this process (faster, but the FMU's crash is ours).
    pub isolate: Option<std::time::Duration>,
}

impl FmuChoice {
    /// Opens the FMU and checks the map for a vehicle whose drivers take forces or currents;
    /// every mismatch is [`crate::cli::BadInput`] (exit 2).
    pub fn open(&self, force_commanded: bool, track: &str) -> anyhow::Result<FmuSetup> {
        let bad = |e: String| anyhow::Error::new(crate::cli::BadInput(e));
        let fmu = plant_emulator::fmu::Fmu::open(&self.fmu).map_err(|e| bad(e.to_string()))?;
        let map = plant_emulator::fmu_map::FmuMap::load(&self.map, fmu.description(), force_commanded, 1e-3)
            .map_err(|e| bad(e.to_string()))?;
        let host = match self.isolate {
            Some(limit) => Some((std::env::current_exe().map_err(|e| anyhow::anyhow!("this executable: {e}"))?, limit)),
            None => None,
        };
        Ok(FmuSetup { fmu, map, track: track.to_string(), host })
    }
}

/// The closed loop on an emulator of any plant.
fn closed_loop_on<P: plant_emulator::boundary::PlantModel, S: StateSink>(
    cfg: &DaemonConfig,
    law: Law,
    mut emu: Emulator<P>,
    sink: &mut S,
) -> anyhow::Result<LoopOutcome> {
    let settings = crate::daemon::core::CoreSettings::from_config(cfg);
    let mut core = crate::daemon::core::Controller::new(settings, law, cfg.table.clone(), cfg.limits)?;
    let mut bus_e = MemBus::new(4096, MemClock::Monotonic);
    let mut bus_d = bus_e.join();
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    let done = tokio::sync::Notify::new();
    let emulator = lockstep_block_on(&rt, async {
        let e = async {
            let s = emu.run(&mut bus_e, std::future::pending()).await;
            done.notify_one();
            s
        };
        let mut hooks = NoHooks;
        let d = crate::daemon::run::run(&mut core, &mut bus_d, sink, &mut hooks, done.notified());
        tokio::join!(e, d).0
    });
    let (emulator, plant_fault) = match emulator {
        Ok(summary) => (summary, None),
        Err(plant_emulator::emulator::RunError::Plant(f)) => (emu.summary(), Some(f)),
        Err(e) => return Err(e.into()),
    };
    Ok(LoopOutcome {
        records: emu.records().to_vec(),
        stability: emu.stability(3.0),
        counters: core.counters(),
        failsafe_entries: core.failsafe_entries(),
        latency_p50_ns: core.latency().quantile_ns(0.5),
        latency_p99_ns: core.latency().quantile_ns(0.99),
        emulator,
        plant_fault,
    })
}

/// Drives the lockstep loop `fut` to its end on `rt`. While the loop wakes itself — the
/// emulator's frames wake the daemon and its commands wake the emulator, over the in-process
/// bus — it is polled here directly; only when it waits for something else (a wall-clock
/// timeout: a silent daemon, a lost command) does `rt.block_on` park on the OS until that
/// fires. The runtime parked on `epoll_wait` at every hand-over, 40 000 system calls in a 20 s
/// run (`strace -c`); the figures do not change, since a lockstep run does not depend on time.
fn lockstep_block_on<F: std::future::Future>(rt: &tokio::runtime::Runtime, fut: F) -> F::Output {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::task::{Context, Poll, Wake, Waker};
    struct Flag(AtomicBool);
    impl Wake for Flag {
        fn wake(self: Arc<Self>) {
            self.0.store(true, Ordering::Release);
        }
        fn wake_by_ref(self: &Arc<Self>) {
            self.0.store(true, Ordering::Release);
        }
    }
    // Timers and the bus find the runtime through its context.
    let _context = rt.enter();
    let mut fut = std::pin::pin!(fut);
    let woken = Arc::new(Flag(AtomicBool::new(true)));
    let waker = Waker::from(woken.clone());
    let mut cx = Context::from_waker(&waker);
    loop {
        if woken.0.swap(false, Ordering::Acquire) {
            if let Poll::Ready(v) = fut.as_mut().poll(&mut cx) {
                return v;
            }
            continue;
        }
        // Nothing of ours woke it: the runtime waits for the timer (or whatever it awaits), and
        // polls once more after the first wake; then back to polling here.
        let mut polls = 0;
        let out = rt.block_on(std::future::poll_fn(|rcx| {
            polls += 1;
            match fut.as_mut().poll(rcx) {
                Poll::Ready(v) => Poll::Ready(Some(v)),
                Poll::Pending if polls == 1 => Poll::Pending,
                Poll::Pending => Poll::Ready(None),
            }
        }));
        if let Some(v) = out {
            return v;
        }
        // Its wakers are the runtime's now: poll with ours again to register them.
        woken.0.store(true, Ordering::Release);
    }
}

/// How the gains of the H∞ laws are perturbed in a fragility study.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Perturbation {
    /// K(1 + δ).
    Scale(f64),
    /// ΔK = H F E with F drawn in the unit ball (seeded), the nonfragile files' class: one draw.
    Class(u64),
    /// N draws of the class (seeds 1..=N), one run each: the closed-loop fragility study.
    ClassDraws(u64),
}

/// `rig sim --perturb`: a gain scale factor or `class:N` draws (ranges checked by
/// [`SimOptions::validate`]).
pub fn parse_perturbation(p: &str) -> anyhow::Result<Perturbation> {
    match p.strip_prefix("class:") {
        Some(n) => n
            .parse()
            .map(Perturbation::ClassDraws)
            .map_err(|_| anyhow::anyhow!("--perturb {p}: class:N with N the number of draws")),
        None => p.parse().map(Perturbation::Scale).map_err(|_| anyhow::anyhow!("--perturb {p}: a number or class:N")),
    }
}

/// Options of `rig sim`.
#[derive(Debug, Clone)]
pub struct SimOptions {
    /// Daemon config the runs start from (bus and publishing are overridden).
    pub config: PathBuf,
    /// Controllers, one run each.
    pub controllers: Vec<ControllerChoice>,
    /// Vehicle file (default: the config's `control.vehicle`, [`vehicle_of`]).
    pub vehicle: Option<PathBuf>,
    /// Speed, km/h (default: the vehicle file's).
    pub speed_kmh: Option<f64>,
    /// Track (`low`, `high`, `straight`, `step:…`, `bump:…`, `sine:…`).
    pub track: String,
    /// Simulated seconds per run.
    pub duration_s: f64,
    /// Track seed, the same for every run.
    pub seed: u64,
    /// Sensor-noise seed (default: the track seed), the same for every run: another noise
    /// realisation on the same track, for an ensemble of one case.
    pub noise_seed: Option<u64>,
    /// Output folder.
    pub out: PathBuf,
    /// Gain perturbation of the H∞ laws.
    pub perturbation: Option<Perturbation>,
    /// The lateral actuator: semi-active (MR dampers), active (lag and limits) or ideal.
    pub actuator: ActuatorKind,
    /// Gain-file folder (default: [`gain_dir_for`]).
    pub gains: Option<PathBuf>,
    /// The car body: the 17-DOF vehicle, or the paper's design models.
    pub body: plant_emulator::BodyModel,
    /// The plant's integrator (default: [`plant_emulator::Integrator::default_for`] the
    /// vehicle).
    pub integrator: Option<plant_emulator::Integrator>,
    /// Runs at a time (0: one per core). The figures do not depend on it: each run is
    /// deterministic and alone on its thread.
    pub jobs: usize,
    /// A user's FMU plays the vehicle instead of the native model.
    pub fmu: Option<FmuChoice>,
}

/// Slowest and fastest run speed, km/h. Below walking pace the track's spectra (per metre)
/// put nothing in the band the comfort figures weigh, and a speed of 1e-300 km/h passed a
/// positivity check only to make the run's time scales overflow to NaN; above 1000 km/h no
/// wheel-rail model here holds.
pub const SPEED_RANGE_KMH: (f64, f64) = (1.0, 1000.0);

/// A run speed within [`SPEED_RANGE_KMH`], or why not.
pub fn check_speed_kmh(v: f64) -> Result<(), String> {
    let (lo, hi) = SPEED_RANGE_KMH;
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(format!("{v} km/h: a speed must be in [{lo}, {hi}] km/h"))
    }
}

impl SimOptions {
    /// Checks the options that bound the work (duration, perturbation, speed) before any is done.
    pub fn validate(&self) -> anyhow::Result<()> {
        if let Some(v) = self.speed_kmh {
            check_speed_kmh(v).map_err(|e| anyhow::anyhow!("--speed {e}"))?;
        }
        anyhow::ensure!(
            self.duration_s.is_finite() && (MIN_DURATION_S..=MAX_DURATION_S).contains(&self.duration_s),
            "--duration must be in [{MIN_DURATION_S}, {MAX_DURATION_S}] s (the report drops a 3 s settle and needs 10 s after it), got {}",
            crate::daemon::config::short(self.duration_s)
        );
        match self.perturbation {
            Some(Perturbation::Scale(d)) => anyhow::ensure!(
                d.is_finite() && (-1.0..=10.0).contains(&d),
                "--perturb {d}: the gain factor d of K(1 + d) must be in [-1, 10]"
            ),
            Some(Perturbation::ClassDraws(n)) => anyhow::ensure!(
                (1..=MAX_CLASS_DRAWS).contains(&n),
                "--perturb class:{n}: the number of draws must be in [1, {MAX_CLASS_DRAWS}]"
            ),
            _ => {}
        }
        Ok(())
    }

    /// The plant of one run.
    pub fn plant(&self) -> anyhow::Result<PlantConfig> {
        let mut vehicle = match &self.vehicle {
            Some(p) => Vehicle::from_file(p)?,
            None => Vehicle::from_file(&vehicle_of(&self.config)?)?,
        };
        if let Some(v) = self.speed_kmh {
            check_speed_kmh(v).map_err(|e| anyhow::anyhow!("--speed {e}"))?;
            vehicle.operation.speed_m_per_s = v / 3.6;
        }
        anyhow::ensure!(
            self.body == plant_emulator::BodyModel::Full || self.actuator.is_force_commanded(),
            "--plant design-models is the paper's setting: it needs a force actuator (--actuator ideal or active)"
        );
        vehicle.actuator.kind = self.actuator;
        let lateral = LateralDampers::of_vehicle(&vehicle);
        let track = TrackKind::parse(&self.track).map_err(|e| anyhow::anyhow!(e))?;
        let mut plant = PlantConfig::new(vehicle, track, self.seed, self.duration_s, lateral);
        plant.sensor_seed = self.noise_seed;
        plant.body = self.body;
        if let Some(i) = self.integrator {
            i.check(&plant.vehicle, lateral).map_err(anyhow::Error::msg)?;
            plant.integrator = i;
        }
        Ok(plant)
    }
}

/// One finished run.
#[derive(Debug, Clone)]
pub struct SimRun {
    /// Controller.
    pub controller: ControllerChoice,
    /// Its MCAP file.
    pub mcap: PathBuf,
    /// The emulator's account.
    pub emulator: Summary,
    /// Fail-safe entries before the shutdown cycle.
    pub failsafe_entries: u32,
    /// The running-stability verdict of the run.
    pub stability: plant_emulator::hunting::StabilityReport,
    /// Its figures and its samples after the settle time, evaluated from memory on the run's
    /// thread: the same as `rig report` computes from the MCAP file.
    pub evaluated: (crate::study::ride::Run, Vec<PlantSample>),
}

pub use crate::daemon::config::{controller_name, parse_controller};

/// A config's `[section] field` as text, read without validating the rest (`None`: not set).
fn config_field(config: &Path, section: &str, field: &str) -> anyhow::Result<Option<String>> {
    let text =
        fileio::read_text(config, fileio::TEXT_MAX_BYTES).map_err(|e| anyhow::anyhow!("{}: {e}", config.display()))?;
    let v: toml::Value = toml::from_str(&text)
        .map_err(|e| anyhow::anyhow!("{}: {}", config.display(), fileio::toml_error(&text, &e)))?;
    Ok(v.get(section).and_then(|c| c.get(field)).and_then(toml::Value::as_str).map(str::to_string))
}

/// A path the config names, resolved next to the config (as the daemon resolves it).
fn next_to(config: &Path, p: &str) -> PathBuf {
    config.parent().unwrap_or(Path::new(".")).join(p)
}

/// The vehicle file a config names (`control.vehicle`, resolved next to the config): the
/// vehicle `rig run --config` estimates with is the one `rig sim --config` plays.
pub fn vehicle_of(config: &Path) -> anyhow::Result<PathBuf> {
    let v = config_field(config, "control", "vehicle")?
        .ok_or_else(|| anyhow::anyhow!("{}: control.vehicle is not set", config.display()))?;
    Ok(next_to(config, &v))
}

/// The gain-file folder a study uses: the folder of the config's `control.gains_yaw` (resolved
/// next to the config, as the daemon resolves it), so an installed binary never points into the
/// tree it was built in.
pub fn gain_dir_of(config: &Path) -> anyhow::Result<PathBuf> {
    let yaw = config_field(config, "control", "gains_yaw")?.ok_or_else(|| {
        anyhow::anyhow!(
            "{}: control.gains_yaw is not set: the study takes its gain files from its folder",
            config.display()
        )
    })?;
    let path = next_to(config, &yaw);
    let dir = config.parent().unwrap_or(Path::new("."));
    Ok(path.parent().map_or_else(|| dir.to_path_buf(), Path::to_path_buf))
}

/// Whether a run of `c` on `actuator` is the config's own law: the config's controller on its
/// actuator. That run uses the config's gain files as named, as `rig run --config` does.
pub fn is_config_law(config: &Path, c: ControllerChoice, actuator: ActuatorKind) -> anyhow::Result<bool> {
    let controller = config_field(config, "control", "controller")?;
    let kind = config_field(config, "actuator", "kind")?.unwrap_or_else(|| "semi_active".into());
    let wanted = if actuator.is_force_commanded() { "active" } else { "semi_active" };
    Ok(controller.as_deref() == Some(controller_name(c)) && kind == wanted)
}

/// The daemon config of one `rig sim` run: the config's own law with the config's gain files
/// (exactly what `rig run --config` loads), every other H∞ law with the files of the gain folder
/// (`--gains`, else [`gain_dir_for`]); `--gains` given replaces the config's files too.
pub fn sim_config(
    base: &Path,
    c: ControllerChoice,
    actuator: ActuatorKind,
    gains: Option<&Path>,
) -> anyhow::Result<DaemonConfig> {
    if gains.is_none() && is_config_law(base, c, actuator)? {
        let mut edits: Vec<(&str, toml::Value)> =
            vec![("bus.spec", "mem:sim".into()), ("publish.enabled", false.into())];
        edits.extend(lockstep_edits());
        return Ok(DaemonConfig::load_with(base, &edits)?);
    }
    let dir = match gains {
        Some(d) => d.to_path_buf(),
        None => gain_dir_for(base, actuator)?,
    };
    run_config(base, c, actuator, &dir)
}

/// The gain files of an actuator: the config's folder for the MR damper (semi-active designs),
/// its sibling `active` for force actuators (designs that keep the passive damper, `gains
/// regenerate --setting active`).
pub fn gain_dir_for(config: &Path, actuator: ActuatorKind) -> anyhow::Result<PathBuf> {
    let dir = gain_dir_of(config)?;
    Ok(if actuator.is_force_commanded() { dir.parent().unwrap_or(Path::new(".")).join("active") } else { dir })
}

/// Config overrides for a lockstep loop: simulated time ([`crate::daemon::config::LoopClock`]),
/// so that a paused or busy machine changes nothing in the run; the sensor timeout and the
/// supervision budgets stay the config's.
pub fn lockstep_edits() -> [(&'static str, toml::Value); 1] {
    [("control.clock", "lockstep".into())]
}

/// The daemon config of one run: `base` with the controller, the actuator, the gain files in
/// `gain_dir`, an in-process bus, no publishing, and lockstep-tolerant timeouts.
pub fn run_config(
    base: &Path,
    c: ControllerChoice,
    actuator: ActuatorKind,
    gain_dir: &Path,
) -> anyhow::Result<DaemonConfig> {
    let kind = if actuator.is_force_commanded() { "active" } else { "semi_active" };
    let mut edits: Vec<(&str, toml::Value)> = vec![
        ("bus.spec", "mem:sim".into()),
        ("publish.enabled", false.into()),
        ("control.controller", controller_name(c).into()),
        ("actuator.kind", kind.into()),
    ];
    edits.extend(lockstep_edits());
    if is_hinf(c) {
        // Absolute: the config resolves relative paths against its own folder, while `gain_dir`
        // is relative to the working directory.
        let file = |sub: &str| -> anyhow::Result<toml::Value> {
            let p = std::path::absolute(gain_dir.join(gain_file_name(c, sub)))?;
            Ok(p.display().to_string().into())
        };
        edits.push(("control.gains_yaw", file("yaw")?));
        edits.push(("control.gains_lateral", file("lateral")?));
    }
    Ok(DaemonConfig::load_with(base, &edits)?)
}

/// The nonfragile files of a gain folder: their class (H, E) is the one perturbations draw from.
pub fn class_files(gain_dir: &Path) -> anyhow::Result<(gains::gainfile::LoadedGains, gains::gainfile::LoadedGains)> {
    law_files(gain_dir, ControllerChoice::NonfragileHinf)
}

/// Whether a controller runs from gain files (the LQ baseline from the conventional files' models).
pub fn is_hinf(c: ControllerChoice) -> bool {
    c.uses_gain_files()
}

/// The checked-in gain file of an H∞ controller for a subsystem (`yaw` or `lateral`).
pub fn gain_file_name(c: ControllerChoice, subsystem: &str) -> String {
    let kind = match (c, subsystem) {
        (ControllerChoice::Hinf | ControllerChoice::Lq, _) | (ControllerChoice::PaperPairing, "yaw") => "hinf",
        _ => "nonfragile",
    };
    format!("{kind}_{subsystem}.toml")
}

/// The yaw and lateral gain files of an H∞ law in a gain folder.
pub fn law_files(
    gain_dir: &Path,
    c: ControllerChoice,
) -> anyhow::Result<(gains::gainfile::LoadedGains, gains::gainfile::LoadedGains)> {
    let y = gains::GainFile::load(&gain_dir.join(gain_file_name(c, "yaw")), None)?;
    let l = gains::GainFile::load(&gain_dir.join(gain_file_name(c, "lateral")), None)?;
    Ok((y, l))
}

/// Applies a perturbation to an H∞ law (others are returned unchanged).
pub fn perturb(
    law: Law,
    p: Option<Perturbation>,
    class_files: Option<(&gains::gainfile::LoadedGains, &gains::gainfile::LoadedGains)>,
) -> Law {
    let Some((mut k_yaw, ny, mut k_lateral, nl)) = law.gain_rows() else { return law };
    let (mut d_yaw, mut d_lateral) = ([0.0; crate::daemon::laws::MAX_GAINS], [0.0; crate::daemon::laws::MAX_GAINS]);
    let mut scale = 1.0;
    match p {
        None | Some(Perturbation::ClassDraws(_)) => {}
        Some(Perturbation::Scale(d)) => {
            k_yaw.iter_mut().for_each(|k| *k *= 1.0 + d);
            k_lateral.iter_mut().for_each(|k| *k *= 1.0 + d);
            scale = 1.0 + d;
        }
        Some(Perturbation::Class(seed)) => {
            if let Some((gy, gl)) = class_files {
                // xorshift needs a non-zero state.
                let mut rng = gains::analysis::Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1);
                for (k, dd, g) in [(&mut k_yaw[..ny], &mut d_yaw, gy), (&mut k_lateral[..nl], &mut d_lateral, gl)] {
                    if let (Some(h), Some(e)) = (&g.H, &g.E) {
                        let f = rng.in_unit_ball(h.ncols(), e.nrows());
                        let dk = h * f * e;
                        for (j, kj) in k.iter_mut().enumerate().take(dk.ncols()) {
                            *kj += dk[(0, j)];
                            dd[j] = dk[(0, j)];
                        }
                    }
                }
            }
        }
    }
    // A scheduled law's second vertex gets the same error (ΔK acts on K(θ) for every θ).
    law.with_gain_rows(&k_yaw[..ny], &k_lateral[..nl])
        .with_high_rows_scaled(scale)
        .with_high_rows_shifted(&d_yaw, &d_lateral)
}

struct Collect<'a, F: FnMut(u64)> {
    states: Vec<RigState>,
    progress: &'a mut F,
}
impl<F: FnMut(u64)> StateSink for Collect<'_, F> {
    fn publish(&mut self, s: &RigState) {
        self.states.push(*s);
        if s.cycle.is_multiple_of(1000) {
            (self.progress)(s.cycle);
        }
    }
    fn counts(&self) -> crate::daemon::publish::PublishCounts {
        crate::daemon::publish::PublishCounts { published: self.states.len() as u64, ..Default::default() }
    }
}

/// Shortest run the report can evaluate: a 3 s settle and 10 s after it.
pub const MIN_DURATION_S: f64 = 13.0;
/// Longest run: an hour simulated (3.6 M ticks recorded per controller, about 1 GB for five).
pub const MAX_DURATION_S: f64 = 3600.0;
/// Most class draws per law (`--perturb class:N`).
pub const MAX_CLASS_DRAWS: u64 = 10_000;

/// Runs every controller, `o.jobs` at a time (one thread and one current-thread runtime per
/// run); `progress(run, cycle)` is called every 1000 cycles of each run, from its thread. The
/// runs come back in the controllers' order, the same whatever `o.jobs`.
pub fn run(o: &SimOptions, progress: impl Fn(usize, u64) + Sync) -> anyhow::Result<Vec<SimRun>> {
    o.validate()?;
    TrackKind::parse(&o.track).map_err(|e| anyhow::anyhow!(e))?;
    std::fs::create_dir_all(&o.out).map_err(|e| anyhow::anyhow!("{}: {e}", o.out.display()))?;
    let gain_dir = match &o.gains {
        Some(d) => d.clone(),
        None => gain_dir_for(&o.config, o.actuator)?,
    };
    // Every law's config, its gain files re-verified against the vehicle, before any run: a
    // refused file is the command's bad input (exit 2), not one failed run among others.
    let configs: Vec<DaemonConfig> = o
        .controllers
        .iter()
        .map(|&c| sim_config(&o.config, c, o.actuator, o.gains.as_deref()))
        .collect::<anyhow::Result<_>>()?;
    let nf_files = class_files(&gain_dir)?;
    let fmu = match &o.fmu {
        Some(choice) => Some(choice.open(o.actuator.is_force_commanded(), &o.track)?),
        None => None,
    };
    let jobs: Vec<(usize, ControllerChoice)> = o.controllers.iter().copied().enumerate().collect();
    // A run is two jobs: the closed loop, then its file and figures. Every loop is taken before
    // any file, so the cores stay busy to the end (five runs on two cores: 3 + 2 whole runs
    // before; now the files fill the gap).
    let simulate = |&(k, c): &(usize, ControllerChoice)| -> anyhow::Result<Simulated> {
        let cfg = &configs[k];
        let plant = o.plant()?;
        let speed_kmh = plant.vehicle.operation.speed_m_per_s * 3.6;
        let integrator = plant.effective_integrator().to_string();
        let law = perturb(cfg.law.clone(), o.perturbation, Some((&nf_files.0, &nf_files.1)));
        let mut p = |cycle: u64| progress(k, cycle);
        let mut sink = Collect { states: Vec::with_capacity((o.duration_s * 1000.0) as usize + 2), progress: &mut p };
        let outcome = match &fmu {
            Some(f) => closed_loop_fmu(cfg, law.clone(), plant, f, &mut sink)?,
            None => closed_loop(cfg, law.clone(), plant, &mut sink)?,
        };
        if let Some(fault) = &outcome.plant_fault {
            anyhow::bail!("{}: {fault}", controller_name(c));
        }
        let states = sink.states;
        let provenance = run_provenance(o, c, cfg, &integrator)?;
        Ok(Simulated {
            c,
            speed_kmh,
            integrator,
            law,
            gain_fingerprints: cfg.gain_fingerprints.clone(),
            provenance,
            outcome,
            states,
        })
    };
    let write = |simulated: anyhow::Result<Simulated>| write_run(o, simulated?);
    // Every run is made before any failure is reported: one plant that fails does not stop the
    // others, and the message names each failed run.
    let results = crate::study::jobs::on_cores_staged(&jobs, o.jobs, simulate, write);
    all_or_reasons(results)
}

/// A run's MCAP file (its plant samples and daemon states) and its evaluation.
fn write_run(o: &SimOptions, simulated: Simulated) -> anyhow::Result<SimRun> {
    let meta = run_metadata(o, &simulated);
    let Simulated { c, outcome, states, .. } = simulated;
    let path = o.out.join(format!("{}.mcap", controller_name(c)));
    // Uncompressed chunks, not synced: the same command makes the file again
    // (`FileUse::Simulation`).
    let mut m = McapOut::create_whole(&path, FileUse::Simulation)?;
    m.metadata("railrig.sim", meta.clone())?;
    let samples: Vec<PlantSample> = outcome
        .records
        .iter()
        .map(|r| PlantSample {
            lateral_mps2: r.body.lateral_mps2,
            front_mps2: r.body.front_mps2,
            rear_mps2: r.body.rear_mps2,
            yaw_radps2: r.body.yaw_radps2,
            roll_radps2: r.body.roll_radps2,
            current_front_a: r.currents_a[0],
            current_rear_a: r.currents_a[1],
            failsafe: r.failsafe,
        })
        .collect();
    for (tick, p) in samples.iter().enumerate() {
        m.plant(tick as u64 * 1_000_000, p)?;
    }
    for s in &states {
        m.state(s.cycle * 1_000_000, s)?;
    }
    m.finish()?;
    let evaluated = crate::study::ride::run_of(&path, &meta, samples)?;
    Ok(SimRun {
        controller: c,
        mcap: path,
        emulator: outcome.emulator,
        failsafe_entries: outcome.failsafe_entries.saturating_sub(1),
        stability: outcome.stability,
        evaluated,
    })
}

/// The runs, or one error: a refused input (the same for every run) or all runs failed give the
/// first error as it is; otherwise the message names each failed run.
fn all_or_reasons(results: Vec<anyhow::Result<SimRun>>) -> anyhow::Result<Vec<SimRun>> {
    let total = results.len();
    let (ok, failed): (Vec<_>, Vec<_>) = results.into_iter().partition(Result::is_ok);
    if !failed.is_empty() {
        let mut errors: Vec<anyhow::Error> = failed.into_iter().filter_map(Result::err).collect();
        // Input refused (a file, an option) is the same for every run: the first says it.
        if let Some(k) = errors.iter().position(|e| e.is::<crate::cli::BadInput>()) {
            return Err(errors.swap_remove(k));
        }
        if errors.len() == total {
            return Err(errors.swap_remove(0));
        }
        let reasons: Vec<String> = errors.iter().map(crate::cli::one_line).collect();
        anyhow::bail!("{} of {total} runs failed (the others completed): {}", reasons.len(), reasons.join("; "));
    }
    Ok(ok.into_iter().filter_map(Result::ok).collect())
}

/// The perturbation of a run's gain as text (`x1.3`, `class #17`), `None` where it has none
/// (laws without gain files are not perturbed).
fn perturbation_text(c: ControllerChoice, p: Option<Perturbation>) -> Option<String> {
    match p {
        Some(Perturbation::Scale(d)) if is_hinf(c) => Some(format!("x{}", crate::daemon::config::short(1.0 + d))),
        Some(Perturbation::Class(seed)) if is_hinf(c) => Some(format!("class #{seed}")),
        _ => None,
    }
}

/// A run's name in tables and plots: the controller, and the perturbation of its gain where it
/// has one (`hinf x1.3`, `nonfragile_hinf class #17`).
pub fn run_label(c: ControllerChoice, p: Option<Perturbation>) -> String {
    match perturbation_text(c, p) {
        Some(t) => format!("{} {t}", controller_name(c)),
        None => controller_name(c).to_string(),
    }
}

/// The `railrig.sim` metadata of a run's MCAP file: what was run (controller, track, seeds,
/// speed, plant, law, integrator, gain files) and how the daemon fared.
fn run_metadata(o: &SimOptions, s: &Simulated) -> std::collections::BTreeMap<String, String> {
    let Simulated { c, speed_kmh, integrator, law, gain_fingerprints, provenance, outcome, states } = s;
    let mut meta = std::collections::BTreeMap::from([
        ("controller".to_string(), controller_name(*c).to_string()),
        ("track".to_string(), o.track.clone()),
        ("seed".to_string(), o.seed.to_string()),
        ("noise_seed".to_string(), o.noise_seed.unwrap_or(o.seed).to_string()),
        ("speed_kmh".to_string(), format!("{speed_kmh:.1}")),
        ("duration_s".to_string(), o.duration_s.to_string()),
        ("time_base".to_string(), "simulated time, ns from the start of the run".to_string()),
        ("perturbation".to_string(), format!("{:?}", o.perturbation)),
        ("actuator".to_string(), o.actuator.name().to_string()),
        ("plant".to_string(), plant_name(o)),
        ("law".to_string(), format!("{law:?}")),
        ("integrator".to_string(), integrator.clone()),
        ("emulator".to_string(), outcome.emulator.to_string()),
    ]);
    meta.insert("label".to_string(), run_label(*c, o.perturbation));
    meta.insert("provenance".to_string(), serde_json::to_string(provenance).unwrap_or_default());
    let verdict = crate::study::ride::verdict::Verdict::of(&outcome.stability);
    meta.insert("verdict".to_string(), serde_json::to_string(&verdict).unwrap_or_default());
    let modes = DaemonModes::of(states);
    meta.insert("daemon_failsafe_cycles".to_string(), modes.failsafe_cycles.to_string());
    meta.insert("daemon_degraded_cycles".to_string(), modes.degraded_cycles.to_string());
    meta.insert("daemon_causes".to_string(), modes.causes_text());
    for (i, g) in gain_fingerprints.iter().enumerate() {
        meta.insert(format!("gains_{i}"), g.clone());
    }
    meta
}

/// A closed loop done, its file not yet written.
struct Simulated {
    c: ControllerChoice,
    speed_kmh: f64,
    integrator: String,
    law: Law,
    gain_fingerprints: Vec<String>,
    provenance: crate::study::provenance::RunProvenance,
    outcome: LoopOutcome,
    states: Vec<RigState>,
}

/// The vehicle a run plays, as a source file: the config's (`control.vehicle`, as its loader
/// recorded it) or `--vehicle`'s, with the design-parameter fingerprint gain files are checked
/// against.
fn vehicle_source(o: &SimOptions, cfg: &DaemonConfig) -> anyhow::Result<(crate::daemon::config::SourceFile, String)> {
    let Some(p) = &o.vehicle else {
        let v = cfg.source("control.vehicle").cloned().ok_or_else(|| anyhow::anyhow!("config without a vehicle"))?;
        return Ok((v, "config".into()));
    };
    let text = fileio::read_text(p, fileio::TEXT_MAX_BYTES).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?;
    let setting = if o.actuator.is_force_commanded() {
        gains::params::Setting::Active
    } else {
        gains::params::Setting::SemiActive
    };
    let detail = gains::params::DesignParams::from_vehicle_toml_for(&text, setting)
        .map(|d| format!("design parameters {}", d.fingerprint()))
        .unwrap_or_default();
    let path = std::fs::canonicalize(p).unwrap_or_else(|_| p.clone());
    let source = crate::daemon::config::SourceFile {
        role: "vehicle".into(),
        path,
        fingerprint: fileio::fingerprint(text.as_bytes()),
        detail,
    };
    Ok((source, "--vehicle".into()))
}

/// A run's provenance ([`crate::study::provenance::RunProvenance`]).
fn run_provenance(
    o: &SimOptions,
    c: ControllerChoice,
    cfg: &DaemonConfig,
    integrator: &str,
) -> anyhow::Result<crate::study::provenance::RunProvenance> {
    let (vehicle, vehicle_from) = vehicle_source(o, cfg)?;
    let gains_from = match (&o.gains, is_hinf(c)) {
        (_, false) => "none".to_string(),
        (Some(d), true) => format!("--gains {}", d.display()),
        (None, true) if is_config_law(&o.config, c, o.actuator)? => "config".to_string(),
        (None, true) => {
            let dir = gain_dir_for(&o.config, o.actuator)?;
            format!("gain folder {}", std::fs::canonicalize(&dir).unwrap_or(dir).display())
        }
    };
    let perturbation = perturbation_text(c, o.perturbation).unwrap_or_else(|| "none".into());
    Ok(crate::study::provenance::RunProvenance {
        railrig_version: crate::study::provenance::VERSION.into(),
        git_commit: crate::study::provenance::GIT_COMMIT.into(),
        command: crate::study::provenance::command_line(),
        config: std::fs::canonicalize(&o.config).unwrap_or_else(|_| o.config.clone()),
        vehicle,
        vehicle_from,
        gains_from,
        actuator: o.actuator.name().into(),
        plant: plant_name(o),
        integrator: integrator.into(),
        perturbation,
        sources: cfg.sources.clone(),
    })
}

/// The plant of a run by name (`17-DOF`, `design models`, `fmu:PATH`).
fn plant_name(o: &SimOptions) -> String {
    match (&o.fmu, o.body) {
        (Some(f), _) => format!("fmu:{}", f.fmu.display()),
        (None, plant_emulator::BodyModel::Full) => "17-DOF".to_string(),
        (None, plant_emulator::BodyModel::DesignModels) => "design models".to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Fail-safe cycles and Active cycles with a fault are counted with their causes; passive
    /// and clean Active cycles are not, nor is the shutdown cycle.
    #[test]
    fn daemon_modes_count_fail_safe_and_degraded_cycles_by_cause() {
        use crate::daemon::state::fault;
        use dbc::RigMode;
        let st = |mode: RigMode, faults: u16| RigState { mode: mode.raw() as u8, faults, ..RigState::default() };
        let m = DaemonModes::of(&[
            st(RigMode::Passive, 0),
            st(RigMode::Active, 0),
            st(RigMode::Active, fault::IMPLAUSIBLE),
            st(RigMode::FailSafe, fault::GAIN),
            st(RigMode::FailSafe, fault::GAIN),
            st(RigMode::FailSafe, fault::SHUTDOWN),
        ]);
        assert_eq!((m.failsafe_cycles, m.degraded_cycles), (2, 1));
        assert_eq!(m.causes_text(), "implausible,gain");
    }
}
