//! `rig run` configuration: one TOML file, validated completely before the bus is opened, so
//! that no command frame is ever sent from unvalidated data. Relative paths are relative to the
//! folder of the config file.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::daemon::laws::Law;
use crate::daemon::semiactive::{CurrentLimits, DamperTable};

/// Why a configuration was refused. Every message names the file and the field.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The config file cannot be read.
    #[error("config {path}: {error}")]
    Read {
        /// File.
        path: PathBuf,
        /// OS error.
        #[source]
        error: std::io::Error,
    },
    /// Not valid TOML, or unknown / missing / mistyped fields.
    #[error("config {path}: {message}")]
    Parse {
        /// File.
        path: PathBuf,
        /// What toml said (with line and column).
        message: String,
    },
    /// A value out of its range.
    #[error("config {path}: {field} = {value}: {reason}")]
    Value {
        /// File.
        path: PathBuf,
        /// Dotted field name.
        field: &'static str,
        /// The value.
        value: String,
        /// The rule.
        reason: std::borrow::Cow<'static, str>,
    },
    /// A file the config points to is missing or invalid (boxed: gain file errors are large,
    /// and every `Result` carries the size of its largest error).
    #[error(transparent)]
    File(Box<FileFault>),
}

/// A file named by the config, and what is wrong with it.
#[derive(Debug, thiserror::Error)]
#[error("config {path}: {field} = {file}: {problem}")]
pub struct FileFault {
    /// Config file.
    pub path: PathBuf,
    /// Dotted field name.
    pub field: &'static str,
    /// The file.
    pub file: PathBuf,
    /// What is wrong with it.
    #[source]
    pub problem: FileProblem,
}

/// What is wrong with a file the config names, by the operation that refused it.
#[derive(Debug, thiserror::Error)]
pub enum FileProblem {
    /// It cannot be read.
    #[error(transparent)]
    Read(#[from] std::io::Error),
    /// The vehicle file gives no design parameters.
    #[error(transparent)]
    Vehicle(#[from] gains::DesignError),
    /// The damper table is not a monotone grid.
    #[error(transparent)]
    DamperTable(#[from] crate::daemon::semiactive::TableError),
    /// The gain file does not load or its certificate does not hold.
    #[error(transparent)]
    Gains(#[from] gains::GainFileError),
    /// A gain file of the wrong kind for the controller.
    #[error("is a {found} gain file, the controller needs {needed} here")]
    WrongKind {
        /// The file's kind.
        found: &'static str,
        /// The controller's.
        needed: &'static str,
    },
    /// The two gain files do not make a law.
    #[error(transparent)]
    Law(#[from] crate::daemon::laws::LawError),
}

/// The law chosen for active mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControllerChoice {
    /// Fixed passive-equivalent current.
    Passive,
    /// On–off skyhook.
    SkyhookOnOff,
    /// Continuous skyhook.
    SkyhookContinuous,
    /// Conventional H∞ from gain files.
    Hinf,
    /// Nonfragile H∞ from gain files.
    NonfragileHinf,
    /// The paper's pairing: conventional H∞ for yaw, nonfragile for lateral/roll.
    PaperPairing,
    /// The LQ (H2-optimal) state feedback on the conventional H∞ files' design models.
    Lq,
    /// Hybrid skyhook–groundhook.
    HybridSkyhookGroundhook,
}

impl ControllerChoice {
    /// Whether the law runs from gain files (the LQ baseline from the conventional files' models).
    pub fn uses_gain_files(self) -> bool {
        matches!(self, Self::Hinf | Self::NonfragileHinf | Self::PaperPairing | Self::Lq)
    }
}

/// The file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    bus: BusSection,
    control: ControlSection,
    #[serde(default)]
    skyhook: SkyhookSection,
    #[serde(default)]
    limits: LimitsSection,
    #[serde(default)]
    actuator: ActuatorSection,
    #[serde(default)]
    supervision: Supervision,
    #[serde(default)]
    publish: PublishSection,
    #[serde(default)]
    realtime: Realtime,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct BusSection {
    spec: String,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ControlSection {
    #[serde(default = "default_rate")]
    rate_hz: f64,
    controller: ControllerChoice,
    vehicle: PathBuf,
    damper_table: PathBuf,
    gains_yaw: Option<PathBuf>,
    gains_lateral: Option<PathBuf>,
    #[serde(default = "default_deadline")]
    deadline_fraction: f64,
    #[serde(default)]
    clock: LoopClock,
}
fn default_rate() -> f64 {
    1000.0
}
fn default_deadline() -> f64 {
    0.5
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct SkyhookSection {
    c_on_ns_per_m: f64,
    c_off_ns_per_m: f64,
    c_sky_ns_per_m: f64,
    c_gnd_ns_per_m: f64,
    hybrid_alpha: f64,
}
impl Default for SkyhookSection {
    fn default() -> Self {
        Self {
            c_on_ns_per_m: 60_000.0,
            c_off_ns_per_m: 2_000.0,
            c_sky_ns_per_m: 60_000.0,
            c_gnd_ns_per_m: 60_000.0,
            hybrid_alpha: 0.5,
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct LimitsSection {
    min_current_a: f64,
    max_current_a: f64,
    max_current_step_a: f64,
    passive_current_a: f64,
    max_force_n: f64,
}
impl Default for LimitsSection {
    fn default() -> Self {
        Self {
            min_current_a: 0.0,
            max_current_a: 2.0,
            max_current_step_a: 0.2,
            passive_current_a: 0.6,
            max_force_n: 50_000.0,
        }
    }
}

/// Which actuator the daemon commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActuatorChoice {
    /// MR dampers: `DamperCommand` currents, dissipative clipping, passive-equivalent fail-safe.
    #[default]
    SemiActive,
    /// Force actuators beside the passive dampers: `ActuatorCommand` forces, zero-force fail-safe.
    Active,
}

impl ActuatorChoice {
    /// The gains crate's setting for this actuator (which passive damping the designs keep).
    pub fn setting(self) -> gains::params::Setting {
        match self {
            Self::SemiActive => gains::params::Setting::SemiActive,
            Self::Active => gains::params::Setting::Active,
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct ActuatorSection {
    kind: ActuatorChoice,
    max_force_n: f64,
    max_force_step_n: f64,
    divergence_window_cycles: u32,
    divergence_windows: u32,
}
impl Default for ActuatorSection {
    fn default() -> Self {
        Self {
            kind: ActuatorChoice::SemiActive,
            max_force_n: 10_000.0,
            max_force_step_n: 200.0,
            divergence_window_cycles: 500,
            divergence_windows: 2,
        }
    }
}

/// The active actuator's command limits and divergence rule (used with `kind = "active"`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActiveSettings {
    /// Range and rate of the force command.
    pub limits: crate::daemon::active::ForceLimits,
    /// The passive damper beside the actuator (the vehicle file's C2y), N·s/m.
    pub passive_damping_ns_per_m: f64,
    /// When a saturated loop counts as running away.
    pub divergence: crate::daemon::active::DivergenceSettings,
}

/// The gain-fault bound's range (`limits.max_force_n`), N.
const MAX_FORCE_RANGE_N: (f64, f64) = (100.0, 1e6);
/// Largest skyhook damping coefficient, N·s/m (40 times the passive damper).
const MAX_SKYHOOK_NS_PER_M: f64 = 1e6;

/// A number for a message: at most 6 significant digits (1e308 is not printed with 309).
pub fn short(v: f64) -> String {
    if v.is_finite() && v != 0.0 && !(1e-3..1e6).contains(&v.abs()) { format!("{v:.5e}") } else { format!("{v}") }
}

/// Whose time the daemon keeps (`control.clock`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LoopClock {
    /// The train and real-time HIL: the sensor timeout and the latency deadline in wall-clock
    /// time.
    #[default]
    Realtime,
    /// The plant waits for each command (`plant-emulator run --clock lockstep`, `rig sim`), so
    /// time is the bus's simulated time: the sensor timeout counts the emulator's ticks
    /// (`EmulatorStatus.tick`, 10 Hz), latency is measured but has no deadline (a slow cycle
    /// delays simulated time, it cannot make a command late), and wall-clock time only guards
    /// against a bus gone silent for `supervision.lockstep_silence_ms`. A paused machine then
    /// changes nothing in the run.
    Lockstep,
}

impl LoopClock {
    /// Its name in the config.
    pub fn name(self) -> &'static str {
        match self {
            Self::Realtime => "realtime",
            Self::Lockstep => "lockstep",
        }
    }
}

/// Supervision thresholds (see [`crate::daemon::supervisor`]).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Supervision {
    /// A sensor stream silent for this many cycle periods: fail-safe.
    pub sensor_timeout_cycles: u32,
    /// This many invalid cycles in a row (E2E failure, implausible value, missing frame): fail-safe.
    pub invalid_cycles_to_failsafe: u32,
    /// This many invalid cycles within the last 100: fail-safe.
    pub invalid_per_100_to_failsafe: u32,
    /// This many overruns within the last 100 cycles: fail-safe.
    pub overruns_per_100_to_failsafe: u32,
    /// Valid cycles in a row before fail-safe is left.
    pub recovery_cycles: u32,
    /// Valid cycles in passive after start before active control (estimator settling).
    pub warmup_cycles: u32,
    /// Plausible range of the body accelerometers, m/s².
    pub max_body_accel_mps2: f64,
    /// Plausible range of the bogie accelerometers, m/s².
    pub max_bogie_accel_mps2: f64,
    /// Plausible range of the stroke sensors, m.
    pub max_stroke_m: f64,
    /// Plausible range of the roll-rate gyro, rad/s.
    pub max_roll_rate_radps: f64,
    /// Largest plausible change of a body acceleration from one cycle to the next, m/s².
    pub max_body_accel_step_mps2: f64,
    /// Largest plausible change of a stroke from one cycle to the next, m.
    pub max_stroke_step_m: f64,
    /// Estimator divergence: largest plausible |velocity| state, m/s.
    pub max_state_velocity_mps: f64,
    /// Estimator divergence: largest plausible |displacement| state, m.
    pub max_state_displacement_m: f64,
    /// Estimator divergence: largest plausible |roll angle|, rad.
    pub max_state_roll_rad: f64,
    /// `control.clock = "lockstep"`: no frame at all for this long (wall clock) is a dead
    /// plant: fail-safe, then again at this period while the silence lasts, ms.
    pub lockstep_silence_ms: u32,
}
impl Default for Supervision {
    fn default() -> Self {
        Self {
            sensor_timeout_cycles: 3,
            invalid_cycles_to_failsafe: 3,
            invalid_per_100_to_failsafe: 10,
            overruns_per_100_to_failsafe: 10,
            recovery_cycles: 200,
            warmup_cycles: 1000,
            max_body_accel_mps2: 4.0,
            max_bogie_accel_mps2: 16.38,
            max_stroke_m: 0.08,
            max_roll_rate_radps: 0.2,
            max_body_accel_step_mps2: 1.0,
            max_stroke_step_m: 0.002,
            max_state_velocity_mps: 1.0,
            max_state_displacement_m: 0.1,
            max_state_roll_rad: 0.1,
            lockstep_silence_ms: 5000,
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct PublishSection {
    enabled: bool,
    service: String,
}
impl Default for PublishSection {
    fn default() -> Self {
        Self { enabled: true, service: crate::daemon::state::STATE_SERVICE.to_string() }
    }
}

/// Real-time options (both need privileges; a refusal is a warning, not an error).
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Realtime {
    /// SCHED_FIFO priority of the loop thread (1–99); 0 leaves the normal scheduler.
    pub sched_fifo_priority: u8,
    /// Lock all memory (mlockall) so the loop never page-faults.
    pub mlockall: bool,
}

/// A validated configuration with every file it names loaded.
#[derive(Debug, Clone)]
pub struct DaemonConfig {
    /// Where it came from.
    pub path: PathBuf,
    /// Bus spec (`socketcan:IFACE` or `mem:NAME`).
    pub bus: String,
    /// Control rate, Hz.
    pub rate_hz: f64,
    /// Latency above this fraction of the period is an overrun (real time only).
    pub deadline_fraction: f64,
    /// Wall-clock or simulated time.
    pub clock: LoopClock,
    /// The law of active mode.
    pub law: Law,
    /// Which law was asked for.
    pub controller: ControllerChoice,
    /// The inverse damper model.
    pub table: DamperTable,
    /// Current limits.
    pub limits: CurrentLimits,
    /// Passive-equivalent (fail-safe) current, A.
    pub passive_current_a: f64,
    /// The actuator commanded.
    pub actuator: ActuatorChoice,
    /// Its limits when it is active.
    pub active: ActiveSettings,
    /// Largest force a law may ask of a damper before it counts as a gain problem, N.
    pub max_force_n: f64,
    /// Estimator geometry: b2, h2, l in m.
    pub geometry_m: [f64; 3],
    /// Supervision thresholds.
    pub supervision: Supervision,
    /// iceoryx2 service, if publishing.
    pub publish: Option<String>,
    /// Real-time options.
    pub realtime: Realtime,
    /// Fingerprints of the gain files in use (for the logger's metadata), empty for other laws.
    pub gain_fingerprints: Vec<String>,
    /// Every file the config loaded (itself, the vehicle, the damper table, the gain files),
    /// with its fingerprint: what `rig run --check` prints and `rig sim` records as provenance.
    pub sources: Vec<SourceFile>,
    /// The config file's text (for the logger's metadata).
    pub text: String,
}

/// One file a config loaded.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct SourceFile {
    /// Its field in the config (`config` for the file itself, `control.vehicle`, …).
    pub role: String,
    /// Its path as resolved (absolute where the config's was).
    pub path: PathBuf,
    /// The content's fingerprint ([`fileio::fingerprint`]).
    pub fingerprint: String,
    /// What the loader read from it: a vehicle's design-parameter fingerprint, a gain file's
    /// kind, γ and the vehicle it was designed for.
    pub detail: String,
}

impl std::fmt::Display for SourceFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {} ({}", self.role, self.path.display(), self.fingerprint)?;
        if !self.detail.is_empty() {
            write!(f, "; {}", self.detail)?;
        }
        write!(f, ")")
    }
}

impl DaemonConfig {
    /// Reads and validates a config file and everything it names.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = fileio::read_text(path, fileio::TEXT_MAX_BYTES)
            .map_err(|error| ConfigError::Read { path: path.into(), error })?;
        Self::from_toml(&text, path)
    }

    /// The file a loaded field named (`control.vehicle`, `control.gains_yaw`, …), if any.
    pub fn source(&self, role: &str) -> Option<&SourceFile> {
        self.sources.iter().find(|s| s.role == role)
    }

    /// Reads a config file, overrides fields (`("section.field", value)`, sections created as
    /// needed) and validates the result: how `rig sim` and the tests derive their runs from one
    /// base file without a copy of it.
    pub fn load_with<K: AsRef<str>>(path: &Path, edits: &[(K, toml::Value)]) -> Result<Self, ConfigError> {
        let parse = |message: String| ConfigError::Parse { path: path.into(), message };
        let text = fileio::read_text(path, fileio::TEXT_MAX_BYTES)
            .map_err(|error| ConfigError::Read { path: path.into(), error })?;
        let mut t: toml::Table = toml::from_str(&text).map_err(|e| parse(fileio::toml_error(&text, &e)))?;
        for (key, v) in edits {
            let key = key.as_ref();
            let Some((sec, field)) = key.split_once('.') else {
                return Err(parse(format!("override {key}: not section.field")));
            };
            let entry = t.entry(sec.to_string()).or_insert_with(|| toml::Value::Table(Default::default()));
            let Some(tab) = entry.as_table_mut() else {
                return Err(parse(format!("override {key}: [{sec}] is not a table")));
            };
            tab.insert(field.to_string(), v.clone());
        }
        let edited = toml::to_string(&t).map_err(|e| parse(e.to_string()))?;
        let mut cfg = Self::from_toml(&edited, path)?;
        // The file's own fingerprint, and which of its fields the caller replaced.
        if let Some(c) = cfg.sources.iter_mut().find(|s| s.role == "config") {
            c.fingerprint = fileio::fingerprint(text.as_bytes());
            let keys: Vec<&str> = edits.iter().map(|(k, _)| k.as_ref()).collect();
            if !keys.is_empty() {
                c.detail = format!("overridden: {}", keys.join(", "));
            }
        }
        Ok(cfg)
    }

    /// Validates a config given as text; `path` names it in errors and anchors relative paths.
    pub fn from_toml(text: &str, path: &Path) -> Result<Self, ConfigError> {
        let f: File = toml::from_str(text)
            .map_err(|e| ConfigError::Parse { path: path.into(), message: fileio::toml_error(text, &e) })?;
        let ld = Loader { path, dir: path.parent().map(Path::to_path_buf).unwrap_or_default() };
        ld.check_control(&f)?;
        ld.check_limits(&f.limits)?;
        ld.check_bounds(&f.supervision.bounded())?;
        ld.check_services(&f)?;
        ld.check_actuator(&f.actuator)?;
        ld.check_skyhook(&f.skyhook)?;
        let vehicle = ld.vehicle(&f.control.vehicle, f.actuator.kind)?;
        let (table, table_source) = ld.damper_table(&f.control.damper_table)?;
        let (law, gain_fingerprints, gain_sources) = ld.law(&f, &vehicle)?;
        let mut sources = vec![
            SourceFile {
                role: "config".into(),
                path: path.into(),
                fingerprint: fileio::fingerprint(text.as_bytes()),
                detail: String::new(),
            },
            SourceFile {
                role: "control.vehicle".into(),
                path: vehicle.path.clone(),
                fingerprint: vehicle.text_fingerprint.clone(),
                detail: format!("design parameters {}", vehicle.fingerprint),
            },
            table_source,
        ];
        sources.extend(gain_sources);
        // Absolute and without `..`, so that two loaders' records compare as paths.
        for s in &mut sources {
            if let Ok(p) = std::fs::canonicalize(&s.path) {
                s.path = p;
            }
        }
        ld.check_current_range(&f.limits, &table, &vehicle, f.actuator.kind)?;
        let (c, l, a, s) = (&f.control, &f.limits, &f.actuator, f.supervision);
        let (params, passive_damping_ns_per_m) = (&vehicle.params, vehicle.passive_damping_ns_per_m);
        Ok(Self {
            path: path.into(),
            bus: f.bus.spec.clone(),
            rate_hz: c.rate_hz,
            deadline_fraction: c.deadline_fraction,
            clock: c.clock,
            law,
            controller: c.controller,
            table,
            limits: CurrentLimits { min_a: l.min_current_a, max_a: l.max_current_a, max_step_a: l.max_current_step_a },
            passive_current_a: l.passive_current_a,
            actuator: a.kind,
            active: ActiveSettings {
                limits: crate::daemon::active::ForceLimits { max_n: a.max_force_n, max_step_n: a.max_force_step_n },
                passive_damping_ns_per_m,
                divergence: crate::daemon::active::DivergenceSettings {
                    window_cycles: a.divergence_window_cycles,
                    windows: a.divergence_windows,
                },
            },
            max_force_n: l.max_force_n,
            geometry_m: [params.b2, params.h2, params.l],
            supervision: s,
            publish: f.publish.enabled.then(|| f.publish.service.clone()),
            realtime: f.realtime,
            gain_fingerprints,
            sources,
            text: text.to_string(),
        })
    }
}

/// What the checks of one config file share: its path (named in every error) and its folder
/// (relative paths resolve against it).
struct Loader<'a> {
    path: &'a Path,
    dir: PathBuf,
}

/// The vehicle file the config names, read once: the design parameters of the actuator's
/// setting (estimator geometry, the gain files' fingerprint), the passive damping an active
/// actuator keeps, the damper drivers' current range.
struct VehicleFile {
    path: PathBuf,
    params: gains::params::DesignParams,
    fingerprint: String,
    text_fingerprint: String,
    passive_damping_ns_per_m: f64,
    damper_range: Option<(f64, f64)>,
}

/// A number a config field holds and the closed range it must lie in; the message's unit and
/// reference follow the range.
struct Bound {
    field: &'static str,
    value: f64,
    lo: f64,
    hi: f64,
    why: &'static str,
}

const ENVELOPE: &str = " (docs/daemon.md, safety envelope)";
const ENVELOPE_CYCLES: &str = " cycles (docs/daemon.md, safety envelope)";

impl Supervision {
    /// Every threshold with its bounds, the one table of them. The destructuring names every
    /// field: a field added to the struct does not compile until it is given its bounds here.
    /// The lower ends of the plausibility limits only refuse zero and denormals: a tight limit
    /// is safe (it trips fail-safe), the tests use one to force an estimator-divergence fault.
    fn bounded(&self) -> [Bound; 16] {
        let Self {
            sensor_timeout_cycles,
            invalid_cycles_to_failsafe,
            invalid_per_100_to_failsafe,
            overruns_per_100_to_failsafe,
            recovery_cycles,
            warmup_cycles,
            max_body_accel_mps2,
            max_bogie_accel_mps2,
            max_stroke_m,
            max_roll_rate_radps,
            max_body_accel_step_mps2,
            max_stroke_step_m,
            max_state_velocity_mps,
            max_state_displacement_m,
            max_state_roll_rad,
            lockstep_silence_ms,
        } = *self;
        let b = |field, value: f64, lo, hi, why| Bound { field, value, lo, hi, why };
        let cycles = |field, value: u32, hi| b(field, f64::from(value), 1.0, hi, ENVELOPE_CYCLES);
        [
            cycles("supervision.sensor_timeout_cycles", sensor_timeout_cycles, 1000.0),
            cycles("supervision.invalid_cycles_to_failsafe", invalid_cycles_to_failsafe, 1000.0),
            cycles("supervision.invalid_per_100_to_failsafe", invalid_per_100_to_failsafe, 100.0),
            cycles("supervision.overruns_per_100_to_failsafe", overruns_per_100_to_failsafe, 100.0),
            cycles("supervision.recovery_cycles", recovery_cycles, 100_000.0),
            cycles("supervision.warmup_cycles", warmup_cycles, 100_000.0),
            // The dead-plant guard of a lockstep loop: long enough for a machine that pauses,
            // short enough that a vanished emulator is noticed.
            b("supervision.lockstep_silence_ms", f64::from(lockstep_silence_ms), 100.0, 600_000.0, " ms"),
            b("supervision.max_body_accel_mps2", max_body_accel_mps2, 1e-9, 50.0, ENVELOPE),
            b("supervision.max_bogie_accel_mps2", max_bogie_accel_mps2, 1e-9, 200.0, ENVELOPE),
            b("supervision.max_stroke_m", max_stroke_m, 1e-9, 0.5, ENVELOPE),
            b("supervision.max_roll_rate_radps", max_roll_rate_radps, 1e-9, 10.0, ENVELOPE),
            b("supervision.max_body_accel_step_mps2", max_body_accel_step_mps2, 1e-9, 50.0, ENVELOPE),
            b("supervision.max_stroke_step_m", max_stroke_step_m, 1e-9, 0.5, ENVELOPE),
            b("supervision.max_state_velocity_mps", max_state_velocity_mps, 1e-9, 10.0, ENVELOPE),
            b("supervision.max_state_displacement_m", max_state_displacement_m, 1e-9, 1.0, ENVELOPE),
            b("supervision.max_state_roll_rad", max_state_roll_rad, 1e-9, 1.0, ENVELOPE),
        ]
    }
}

impl Loader<'_> {
    fn value(&self, field: &'static str, v: f64, reason: &str) -> ConfigError {
        ConfigError::Value { path: self.path.into(), field, value: short(v), reason: reason.to_string().into() }
    }

    fn file_err(&self, field: &'static str, file: &Path, problem: FileProblem) -> ConfigError {
        ConfigError::File(Box::new(FileFault { path: self.path.into(), field, file: file.to_path_buf(), problem }))
    }

    fn resolve(&self, p: &Path) -> PathBuf {
        if p.is_absolute() { p.to_path_buf() } else { self.dir.join(p) }
    }

    /// Every bound of the table, the first value outside its range refused.
    fn check_bounds(&self, bounds: &[Bound]) -> Result<(), ConfigError> {
        for &Bound { field, value, lo, hi, why } in bounds {
            if !(value.is_finite() && (lo..=hi).contains(&value)) {
                return Err(ConfigError::Value {
                    path: self.path.into(),
                    field,
                    value: short(value),
                    reason: format!("must be in [{lo}, {hi}]{why}").into(),
                });
            }
        }
        Ok(())
    }

    /// `[control]` rate and deadline, `[bus]` spec.
    fn check_control(&self, f: &File) -> Result<(), ConfigError> {
        let c = &f.control;
        if !(c.rate_hz.is_finite() && (10.0..=10_000.0).contains(&c.rate_hz)) {
            return Err(self.value("control.rate_hz", c.rate_hz, "must be 10 … 10000 Hz"));
        }
        // On the wall clock a deadline past the period is none: the next cycle's frames are
        // due before the late command. Above 1 only off real time: a lockstep loop on a slow
        // (emulated) machine, where a late command delays simulated time instead.
        let deadline_max = if c.clock == LoopClock::Lockstep { 100.0 } else { 1.0 };
        if !(c.deadline_fraction.is_finite() && (0.01..=deadline_max).contains(&c.deadline_fraction)) {
            return Err(self.value(
                "control.deadline_fraction",
                c.deadline_fraction,
                if c.clock == LoopClock::Lockstep {
                    "must be in [0.01, 100] periods"
                } else {
                    "must be in [0.01, 1] periods on the real-time clock (up to 100 with control.clock = \"lockstep\")"
                },
            ));
        }
        if let Err(e) = dbc::transport::parse_spec(&f.bus.spec) {
            return Err(ConfigError::Value {
                path: self.path.into(),
                field: "bus.spec",
                value: f.bus.spec.clone(),
                reason: format!("{e} (expected socketcan:IFACE or mem:NAME)").into(),
            });
        }
        Ok(())
    }

    /// `[limits]`: currents within the DBC's range, a passive current above the damper's off
    /// state, a rate limit that limits, the gain-fault force bound.
    fn check_limits(&self, l: &LimitsSection) -> Result<(), ConfigError> {
        // (The current range itself is checked against the DBC's below.)
        for (field, v) in [
            ("limits.max_current_step_a", l.max_current_step_a),
            ("limits.passive_current_a", l.passive_current_a),
            ("limits.max_force_n", l.max_force_n),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(self.value(field, v, "must be finite and >= 0"));
            }
        }
        // The commanded current's range is the DBC's (DamperCommand.current_front_a and
        // current_rear_a); a limit outside it is refused, citing both.
        let (dbc_min, dbc_max) = dbc_current_range();
        for (field, v) in [("limits.min_current_a", l.min_current_a), ("limits.max_current_a", l.max_current_a)] {
            if !(dbc_min..=dbc_max).contains(&v) {
                return Err(ConfigError::Value {
                    path: self.path.into(),
                    field,
                    value: short(v),
                    reason: format!(
                        "outside the DBC range of DamperCommand.current_front_a/current_rear_a, [{dbc_min}, {dbc_max}] A"
                    )
                    .into(),
                });
            }
        }
        if l.min_current_a >= l.max_current_a {
            return Err(self.value("limits.min_current_a", l.min_current_a, "must be below limits.max_current_a"));
        }
        if !(l.min_current_a..=l.max_current_a).contains(&l.passive_current_a) {
            return Err(self.value(
                "limits.passive_current_a",
                l.passive_current_a,
                "must lie within the current limits",
            ));
        }
        // The passive command is the fail-safe state: the damper's softest (its off state at the
        // lowest current) rides like no passive damper and leaves the yaw and lateral modes
        // without the damping the passive design has.
        if l.passive_current_a <= l.min_current_a {
            return Err(self.value(
                "limits.passive_current_a",
                l.passive_current_a,
                "must be above limits.min_current_a: the damper's off state is no passive-equivalent (fail-safe) current",
            ));
        }
        // A step as large as the whole range is no rate limit at all; one below the bus's
        // resolution never moves the command (and 1e-320 is a subnormal, not a current).
        let step_min = dbc_current_resolution();
        if !(l.max_current_step_a >= step_min && l.max_current_step_a < l.max_current_a - l.min_current_a) {
            return Err(self.value(
                "limits.max_current_step_a",
                l.max_current_step_a,
                &format!(
                    "must be at least the DBC's current resolution ({step_min} A) and below the current range (limits.max_current_a - limits.min_current_a)"
                ),
            ));
        }
        if !(MAX_FORCE_RANGE_N.0..=MAX_FORCE_RANGE_N.1).contains(&l.max_force_n) {
            return Err(self.value(
                "limits.max_force_n",
                l.max_force_n,
                "must be in [100, 1e6] N (the gain-fault bound)",
            ));
        }
        Ok(())
    }

    /// `[realtime]` priority, `[publish]` service name.
    fn check_services(&self, f: &File) -> Result<(), ConfigError> {
        if f.realtime.sched_fifo_priority > 99 {
            return Err(self.value(
                "realtime.sched_fifo_priority",
                f64::from(f.realtime.sched_fifo_priority),
                "must be 0 … 99",
            ));
        }
        if f.publish.enabled {
            let ok = iceoryx2::prelude::ServiceName::new(&f.publish.service).is_ok();
            if !ok || f.publish.service.is_empty() {
                return Err(ConfigError::Value {
                    path: self.path.into(),
                    field: "publish.service",
                    value: f.publish.service.clone(),
                    reason: "not a valid iceoryx2 service name".into(),
                });
            }
        }
        Ok(())
    }

    /// `[actuator]`: a force range within the DBC's, a rate limit within it, the divergence rule.
    fn check_actuator(&self, a: &ActuatorSection) -> Result<(), ConfigError> {
        // The command's range is the DBC's (ActuatorCommand.force_front_n and force_rear_n).
        let (dbc_fmin, dbc_fmax) = dbc_force_range();
        if !(a.max_force_n > 0.0 && a.max_force_n <= dbc_fmax.min(-dbc_fmin)) {
            return Err(ConfigError::Value {
                path: self.path.into(),
                field: "actuator.max_force_n",
                value: short(a.max_force_n),
                reason: format!(
                    "must be > 0 and within the DBC range of ActuatorCommand.force_front_n/force_rear_n, [{dbc_fmin}, {dbc_fmax}] N"
                )
                .into(),
            });
        }
        if !(a.max_force_step_n > 0.0 && a.max_force_step_n <= a.max_force_n) {
            return Err(self.value(
                "actuator.max_force_step_n",
                a.max_force_step_n,
                "must be > 0 and <= actuator.max_force_n",
            ));
        }
        if !(10..=100_000).contains(&a.divergence_window_cycles) {
            return Err(self.value(
                "actuator.divergence_window_cycles",
                f64::from(a.divergence_window_cycles),
                "must be 10 … 100000",
            ));
        }
        if !(1..=100).contains(&a.divergence_windows) {
            return Err(self.value("actuator.divergence_windows", f64::from(a.divergence_windows), "must be 1 … 100"));
        }
        Ok(())
    }

    /// `[skyhook]` damping coefficients and the hybrid's share.
    fn check_skyhook(&self, sky: &SkyhookSection) -> Result<(), ConfigError> {
        for (field, v) in [
            ("skyhook.c_on_ns_per_m", sky.c_on_ns_per_m),
            ("skyhook.c_off_ns_per_m", sky.c_off_ns_per_m),
            ("skyhook.c_sky_ns_per_m", sky.c_sky_ns_per_m),
            ("skyhook.c_gnd_ns_per_m", sky.c_gnd_ns_per_m),
        ] {
            if !(v.is_finite() && (0.0..=MAX_SKYHOOK_NS_PER_M).contains(&v)) {
                return Err(self.value(field, v, "must be in [0, 1e6] N s/m"));
            }
        }
        if !(0.0..=1.0).contains(&sky.hybrid_alpha) {
            return Err(self.value(
                "skyhook.hybrid_alpha",
                sky.hybrid_alpha,
                "must be in [0, 1] (1 skyhook, 0 groundhook)",
            ));
        }
        if sky.c_off_ns_per_m > sky.c_on_ns_per_m {
            return Err(self.value(
                "skyhook.c_off_ns_per_m",
                sky.c_off_ns_per_m,
                "must not exceed skyhook.c_on_ns_per_m",
            ));
        }
        Ok(())
    }

    /// `control.vehicle`, read once: the design parameters of the actuator's setting (which
    /// passive damping the model keeps) and of the active one, and the drivers' current range.
    fn vehicle(&self, file: &Path, kind: ActuatorChoice) -> Result<VehicleFile, ConfigError> {
        let path = self.resolve(file);
        let bad = |e: gains::DesignError| {
            let e = match e {
                gains::DesignError::Vehicle(m) => gains::DesignError::Vehicle(format!("{}: {m}", path.display())),
                other => other,
            };
            self.file_err("control.vehicle", &path, e.into())
        };
        let text = fileio::read_text(&path, fileio::TEXT_MAX_BYTES)
            .map_err(|e| bad(gains::DesignError::Vehicle(e.to_string())))?;
        let params = gains::params::DesignParams::from_vehicle_toml_for(&text, kind.setting()).map_err(bad)?;
        let passive_damping_ns_per_m =
            gains::params::DesignParams::from_vehicle_toml_for(&text, gains::params::Setting::Active).map_err(bad)?.c2y;
        Ok(VehicleFile {
            fingerprint: params.fingerprint(),
            text_fingerprint: fileio::fingerprint(text.as_bytes()),
            params,
            passive_damping_ns_per_m,
            damper_range: damper_range_of(&text),
            path,
        })
    }

    /// `control.damper_table`: the inverse damper model, and the file it came from.
    fn damper_table(&self, file: &Path) -> Result<(DamperTable, SourceFile), ConfigError> {
        let table_path = self.resolve(file);
        let table_text = fileio::read_text(&table_path, fileio::TEXT_MAX_BYTES)
            .map_err(|e| self.file_err("control.damper_table", &table_path, e.into()))?;
        let table = DamperTable::from_csv(&table_text)
            .map_err(|e| self.file_err("control.damper_table", &table_path, e.into()))?;
        let source = SourceFile {
            role: "control.damper_table".into(),
            fingerprint: fileio::fingerprint(table_text.as_bytes()),
            path: table_path,
            detail: String::new(),
        };
        Ok((table, source))
    }

    /// The law of `control.controller`, and for the laws with gain files their fingerprints
    /// (the files loaded against the vehicle's fingerprint, their certificates re-verified).
    fn law(&self, f: &File, v: &VehicleFile) -> Result<(Law, Vec<String>, Vec<SourceFile>), ConfigError> {
        let (c, sky) = (&f.control, &f.skyhook);
        let mut gain_fingerprints = Vec::new();
        let mut gain_sources = Vec::new();
        let law = match c.controller {
            ControllerChoice::Passive => Law::Passive { current_a: f.limits.passive_current_a },
            ControllerChoice::SkyhookOnOff => {
                Law::SkyhookOnOff { c_on: sky.c_on_ns_per_m, c_off: sky.c_off_ns_per_m, h2_m: v.params.h2 }
            }
            ControllerChoice::SkyhookContinuous => {
                Law::SkyhookContinuous { c_sky: sky.c_sky_ns_per_m, h2_m: v.params.h2 }
            }
            ControllerChoice::HybridSkyhookGroundhook => Law::HybridSkyhookGroundhook {
                c_sky: sky.c_sky_ns_per_m,
                c_gnd: sky.c_gnd_ns_per_m,
                alpha: sky.hybrid_alpha,
                h2_m: v.params.h2,
            },
            ControllerChoice::Hinf
            | ControllerChoice::NonfragileHinf
            | ControllerChoice::PaperPairing
            | ControllerChoice::Lq => {
                let load = |field: &'static str, p: &Option<PathBuf>| {
                    let p = p.as_ref().map(|p| self.resolve(p)).ok_or_else(|| ConfigError::Value {
                        path: self.path.into(),
                        field,
                        value: "(missing)".into(),
                        reason: "an H-inf or LQ controller needs both gain files".into(),
                    })?;
                    // The certificate is re-verified, not trusted, and the stored model rebuilt
                    // from the vehicle file: a gain or model edited after its design is refused
                    // here, not found by the gain-fault bound at run time.
                    let g = gains::GainFile::load_for(&p, &v.params).map_err(|e| self.file_err(field, &p, e.into()))?;
                    g.reverify(&p.display().to_string()).map_err(|e| self.file_err(field, &p, e.into()))?;
                    Ok(g)
                };
                let gy = load("control.gains_yaw", &c.gains_yaw)?;
                let gl = load("control.gains_lateral", &c.gains_lateral)?;
                use gains::ControllerKind as K;
                let (want_yaw, want_lateral) = match c.controller {
                    ControllerChoice::Hinf | ControllerChoice::Lq => (K::HInf, K::HInf),
                    ControllerChoice::PaperPairing => (K::HInf, K::NonfragileHInf),
                    _ => (K::NonfragileHInf, K::NonfragileHInf),
                };
                for (field, g, p, want) in [
                    ("control.gains_yaw", &gy, &c.gains_yaw, want_yaw),
                    ("control.gains_lateral", &gl, &c.gains_lateral, want_lateral),
                ] {
                    if g.kind != want {
                        return Err(self.file_err(
                            field,
                            &self.resolve(p.as_deref().unwrap_or(Path::new(""))),
                            FileProblem::WrongKind { found: g.kind.name(), needed: want.name() },
                        ));
                    }
                }
                let law_err = |e: crate::daemon::laws::LawError| {
                    self.file_err(
                        "control.gains_lateral",
                        &self.resolve(c.gains_lateral.as_deref().unwrap_or(Path::new(""))),
                        e.into(),
                    )
                };
                let (law, lq) = if c.controller == ControllerChoice::Lq {
                    let (law, figures) = crate::daemon::laws::Law::lq_from_gains(&gy, &gl).map_err(law_err)?;
                    (law, Some(figures))
                } else {
                    (Law::from_gains(&gy, &gl).map_err(law_err)?, None)
                };
                for (k, (name, g, p)) in
                    [("yaw", &gy, &c.gains_yaw), ("lateral", &gl, &c.gains_lateral)].into_iter().enumerate()
                {
                    let resolved = p.as_deref().map(|p| self.resolve(p)).unwrap_or_default();
                    gain_sources.push(SourceFile {
                        role: format!("control.gains_{name}"),
                        path: resolved.clone(),
                        fingerprint: g.text_fingerprint.clone(),
                        detail: format!("{}, gamma {}, vehicle {}", g.kind.name(), g.gamma, g.file.vehicle.fingerprint),
                    });
                    let p = resolved.display().to_string();
                    gain_fingerprints.push(match lq {
                        None => format!("{name}: {p} ({}, gamma {}, vehicle {})", g.kind.name(), g.gamma, v.fingerprint),
                        Some(f) => format!(
                            "{name}: LQ on the model of {p} (H2 {:.6}, H-inf {:.6} against the file's gamma {}, vehicle {})",
                            f[k].h2_norm, f[k].hinf_norm, g.gamma, v.fingerprint
                        ),
                    });
                }
                law
            }
        };
        Ok((law, gain_fingerprints, gain_sources))
    }

    /// The current limits within the damper table and, for MR dampers, the drivers' range.
    fn check_current_range(
        &self,
        l: &LimitsSection,
        table: &DamperTable,
        vehicle: &VehicleFile,
        kind: ActuatorChoice,
    ) -> Result<(), ConfigError> {
        let (tmin, tmax) = table.current_range();
        if l.max_current_a > tmax + 1e-9 || l.min_current_a < tmin - 1e-9 {
            return Err(self.value(
                "limits.max_current_a",
                l.max_current_a,
                "current limits must lie within the damper table",
            ));
        }
        // The damper drivers' own range (the vehicle file's [mr_damper]): a limit outside it
        // is a command the driver clips, so the law would not get what the daemon believes.
        if kind.setting() == gains::params::Setting::SemiActive
            && let Some((dmin, dmax)) = vehicle.damper_range
        {
            for (field, v) in [("limits.min_current_a", l.min_current_a), ("limits.max_current_a", l.max_current_a)] {
                if v < dmin - 1e-9 || v > dmax + 1e-9 {
                    return Err(ConfigError::Value {
                        path: self.path.into(),
                        field,
                        value: short(v),
                        reason: format!(
                            "must lie within the vehicle's damper range [{}, {}] A ([mr_damper] of {})",
                            short(dmin),
                            short(dmax),
                            vehicle.path.display()
                        )
                        .into(),
                    });
                }
            }
        }
        Ok(())
    }
}

/// The range both force signals of `ActuatorCommand` allow, from the generated codec.
pub fn dbc_force_range() -> (f64, f64) {
    use dbc::messages::ActuatorCommand as C;
    (C::FORCE_FRONT_N_MIN.max(C::FORCE_REAR_N_MIN), C::FORCE_FRONT_N_MAX.min(C::FORCE_REAR_N_MAX))
}

/// `[mr_damper] min_current_a, max_current_a` of a vehicle file's text, if it states both (the
/// emulator's built-in range applies otherwise, which the DBC range already bounds).
fn damper_range_of(vehicle_text: &str) -> Option<(f64, f64)> {
    let t: toml::Table = toml::from_str(vehicle_text).ok()?;
    let d = t.get("mr_damper")?;
    let get = |k: &str| d.get(k).and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)));
    Some((get("min_current_a")?, get("max_current_a")?))
}

/// The coarser resolution of the two damper current signals of `DamperCommand`, A per bit.
pub fn dbc_current_resolution() -> f64 {
    use dbc::{DamperCommand, TypedMessage};
    let s = DamperCommand::spec().signals;
    s.iter().filter(|g| g.name.starts_with("current_")).map(|g| g.factor.abs()).fold(0.0, f64::max)
}

/// The range both damper current signals of `DamperCommand` allow, from the generated codec.
pub fn dbc_current_range() -> (f64, f64) {
    use dbc::messages::DamperCommand as C;
    (C::CURRENT_FRONT_A_MIN.max(C::CURRENT_REAR_A_MIN), C::CURRENT_FRONT_A_MAX.min(C::CURRENT_REAR_A_MAX))
}

/// The name used in files and tables.
pub fn controller_name(c: ControllerChoice) -> &'static str {
    match c {
        ControllerChoice::Passive => "passive",
        ControllerChoice::SkyhookOnOff => "skyhook_on_off",
        ControllerChoice::SkyhookContinuous => "skyhook_continuous",
        ControllerChoice::Hinf => "hinf",
        ControllerChoice::NonfragileHinf => "nonfragile_hinf",
        ControllerChoice::PaperPairing => "paper_pairing",
        ControllerChoice::Lq => "lq",
        ControllerChoice::HybridSkyhookGroundhook => "hybrid_skyhook_groundhook",
    }
}

/// Parses a controller name.
pub fn parse_controller(s: &str) -> Result<ControllerChoice, String> {
    Ok(match s {
        "passive" => ControllerChoice::Passive,
        "skyhook_on_off" | "skyhook-on-off" | "on-off" => ControllerChoice::SkyhookOnOff,
        "skyhook_continuous" | "skyhook-continuous" | "skyhook" => ControllerChoice::SkyhookContinuous,
        "hinf" | "h-inf" => ControllerChoice::Hinf,
        "nonfragile_hinf" | "nonfragile" => ControllerChoice::NonfragileHinf,
        "paper_pairing" | "paper-pairing" => ControllerChoice::PaperPairing,
        "lq" | "h2" => ControllerChoice::Lq,
        "hybrid_skyhook_groundhook" | "hybrid" => ControllerChoice::HybridSkyhookGroundhook,
        _ => {
            return Err(format!(
                "unknown controller {s:?} (passive, skyhook_on_off, skyhook_continuous, hybrid_skyhook_groundhook, hinf, nonfragile_hinf, paper_pairing, lq)"
            ));
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn default_toml() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("config/default.toml")
    }

    /// Every bound of the supervision table names a real key of the file: a value just past
    /// either end of its range, set under that key, is refused naming that key and the range;
    /// the ends themselves load.
    #[test]
    fn every_supervision_bound_is_the_bound_of_its_key() {
        let bounds = Supervision::default().bounded();
        for b in &bounds {
            let integer = b.why == ENVELOPE_CYCLES || b.field == "supervision.lockstep_silence_ms";
            let v = |x: f64| -> toml::Value { if integer { (x as i64).into() } else { x.into() } };
            let past = if integer { [b.lo - 1.0, b.hi + 1.0] } else { [b.lo * 0.5, b.hi * 2.0] };
            for x in past {
                let e = DaemonConfig::load_with(&default_toml(), &[(b.field, v(x))]);
                match e {
                    Err(ConfigError::Value { field, reason, .. }) => {
                        assert_eq!(field, b.field);
                        assert!(reason.contains(&format!("[{}, {}]", b.lo, b.hi)), "{field}: {reason}");
                    }
                    other => panic!("{} = {x}: {other:?}", b.field),
                }
            }
            for x in [b.lo, b.hi] {
                // The ends of one bound alone: the others keep their defaults.
                let r = DaemonConfig::load_with(&default_toml(), &[(b.field, v(x))]);
                assert!(r.is_ok(), "{} = {x}: {r:?}", b.field);
            }
        }
        // Every field of the struct is in the table once.
        let mut names: Vec<&str> = bounds.iter().map(|b| b.field).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), 16);
    }

    #[test]
    fn overrides_apply_and_are_validated() {
        let c = DaemonConfig::load_with(
            &default_toml(),
            &[
                ("bus.spec", "mem:x".into()),
                ("control.clock", "lockstep".into()),
                ("control.deadline_fraction", 20.0.into()),
            ],
        );
        let c = c.unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(c.bus, "mem:x");
        assert_eq!(c.deadline_fraction, 20.0);
        assert_eq!(c.publish.as_deref(), Some("railrig/state"));
        let e = DaemonConfig::load_with(
            &default_toml(),
            &[("control.clock", "lockstep".into()), ("control.deadline_fraction", 200.0.into())],
        );
        assert!(matches!(e, Err(ConfigError::Value { field: "control.deadline_fraction", .. })), "{e:?}");
        let e = DaemonConfig::load_with(&default_toml(), &[("spec", "mem:x".into())]);
        assert!(matches!(&e, Err(ConfigError::Parse { message, .. }) if message.contains("not section.field")));
        let e = DaemonConfig::load_with(&default_toml(), &[("bus.nonsense", 1.into())]);
        assert!(matches!(e, Err(ConfigError::Parse { .. })), "unknown fields stay refused");
    }

    /// A gain file edited after its design is refused at load by its re-verified certificate,
    /// also where the edited gain still stabilises the loop (K × 2, K × 1.001 of the checked-in
    /// nonfragile yaw file: both stable, K × 3 is not; a scaled gain was once accepted and left
    /// to the run-time gain-fault bound); the checked-in file itself passes.
    #[test]
    fn a_gain_edited_after_its_design_is_refused() {
        let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../gains/default/nonfragile_yaw.toml");
        let dir = std::env::temp_dir().join(format!("railrig-reverify-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{e}"));
        let text = std::fs::read_to_string(&src).unwrap_or_else(|e| panic!("{e}"));
        let ok = DaemonConfig::load_with(&default_toml(), &[("control.gains_yaw", src.display().to_string().into())]);
        assert!(ok.is_ok(), "{:?}", ok.err());
        for scale in [2.0, 1.001] {
            let mut v: toml::Table = toml::from_str(&text).unwrap_or_else(|e| panic!("{e}"));
            let k = v.get_mut("K").and_then(|k| k.as_array_mut()).and_then(|r| r[0].as_array_mut());
            for x in k.unwrap_or_else(|| panic!("no K")) {
                *x = (x.as_float().unwrap_or_else(|| panic!("K entry")) * scale).into();
            }
            let edited = dir.join(format!("yaw_x{scale}.toml"));
            std::fs::write(&edited, toml::to_string(&v).unwrap_or_else(|e| panic!("{e}")))
                .unwrap_or_else(|e| panic!("{e}"));
            let e =
                DaemonConfig::load_with(&default_toml(), &[("control.gains_yaw", edited.display().to_string().into())])
                    .map(|_| ())
                    .unwrap_err()
                    .to_string();
            println!("K x {scale}: {e}");
            assert!(e.contains("control.gains_yaw") && e.contains("the certificate does not hold"), "K x {scale}: {e}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// The config's current limits must lie within the damper drivers' range in the vehicle file.
    #[test]
    fn current_limits_outside_the_vehicles_damper_range_are_refused() {
        let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../plant-emulator/vehicles/default.toml");
        let text = std::fs::read_to_string(&src).unwrap_or_else(|e| panic!("{e}"));
        assert!(text.contains("\nmax_current_a = 2.0"), "the default vehicle's damper range changed");
        let narrow = std::env::temp_dir().join(format!("railrig-vehicle-{}.toml", std::process::id()));
        std::fs::write(&narrow, text.replace("\nmax_current_a = 2.0", "\nmax_current_a = 1.5"))
            .unwrap_or_else(|e| panic!("{e}"));
        let e = DaemonConfig::load_with(&default_toml(), &[("control.vehicle", narrow.display().to_string().into())])
            .map(|_| ())
            .unwrap_err()
            .to_string();
        println!("{e}");
        assert!(e.contains("limits.max_current_a") && e.contains("damper range [0, 1.5] A"), "{e}");
        let ok = DaemonConfig::load_with(
            &default_toml(),
            &[("control.vehicle", narrow.display().to_string().into()), ("limits.max_current_a", 1.5.into())],
        );
        let _ = std::fs::remove_file(&narrow);
        // The gain files' fingerprint does not cover the damper's current range: only the limit fails.
        assert!(ok.is_ok(), "{:?}", ok.err());
    }

    /// Every setting that passed a plain range check although it disarms a safeguard, or fails
    /// only later, is refused at load (what `rig run --check` does), naming the field and its
    /// range: counts that never trip, a subnormal step, a deadline past the period on the wall
    /// clock, a fail-safe current at the damper's off state.
    #[test]
    fn settings_that_disarm_the_safety_are_refused() {
        let big = toml::Value::Integer(4_294_967_295);
        let cases: Vec<(&str, toml::Value, &str)> = vec![
            ("supervision.sensor_timeout_cycles", big.clone(), "[1, 1000] cycles"),
            ("supervision.invalid_cycles_to_failsafe", big.clone(), "[1, 1000] cycles"),
            ("supervision.recovery_cycles", big.clone(), "[1, 100000] cycles"),
            ("supervision.warmup_cycles", 0.into(), "[1, 100000] cycles"),
            ("limits.max_current_step_a", 1e308.into(), "below the current range"),
            ("limits.max_force_n", 0.0.into(), "[100, 1e6] N"),
            ("limits.max_force_n", 1e308.into(), "[100, 1e6] N"),
            ("supervision.max_body_accel_mps2", 1e308.into(), "must be in [0.000000001, 50]"),
            ("supervision.max_body_accel_mps2", 5e-324.into(), "must be in [0.000000001, 50]"),
            ("supervision.max_stroke_m", 1e308.into(), "must be in"),
            ("supervision.max_state_roll_rad", 5e-324.into(), "must be in"),
            ("skyhook.c_on_ns_per_m", 1e308.into(), "[0, 1e6] N s/m"),
            ("skyhook.c_off_ns_per_m", 70_000.0.into(), "must not exceed skyhook.c_on_ns_per_m"),
            ("skyhook.c_gnd_ns_per_m", 1e308.into(), "[0, 1e6] N s/m"),
            ("skyhook.hybrid_alpha", 1.5.into(), "must be in [0, 1]"),
            ("skyhook.hybrid_alpha", f64::NAN.into(), "must be in [0, 1]"),
            ("control.deadline_fraction", 1e-300.into(), "[0.01, 1] periods on the real-time clock"),
            ("control.deadline_fraction", 2.0.into(), "[0.01, 1] periods on the real-time clock"),
            ("limits.max_current_step_a", 1e-320.into(), "at least the DBC's current resolution (0.001 A)"),
            ("limits.max_current_step_a", 0.0005.into(), "at least the DBC's current resolution (0.001 A)"),
            ("limits.passive_current_a", 0.0.into(), "the damper's off state"),
            ("limits.min_current_a", 1e308.into(), "limits.min_current_a"),
        ];
        for (field, v, want) in cases {
            let e =
                DaemonConfig::load_with(&default_toml(), &[(field, v.clone())]).map(|_| ()).unwrap_err().to_string();
            assert!(e.contains(field) && e.contains(want), "{field} = {v}: {e}");
            assert!(e.len() < 300 && !e.contains("1000000000000000000000"), "{field}: too long: {e}");
        }
    }

    /// The LQ baseline loads from the conventional files (their models, re-verified), reports
    /// its loops' norms in the gain line, and refuses nonfragile files naming the field.
    #[test]
    fn the_lq_controller_takes_the_conventional_files_models() {
        let gains = Path::new(env!("CARGO_MANIFEST_DIR")).join("../gains/default");
        let file = |n: &str| toml::Value::from(gains.join(n).display().to_string());
        let c = DaemonConfig::load_with(
            &default_toml(),
            &[
                ("control.controller", "lq".into()),
                ("control.gains_yaw", file("hinf_yaw.toml")),
                ("control.gains_lateral", file("hinf_lateral.toml")),
            ],
        )
        .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(c.law.bus_kind(), dbc::ControllerKind::Lq);
        assert!(
            c.gain_fingerprints.iter().all(|l| l.contains("LQ on the model of") && l.contains("H2 ")),
            "{:?}",
            c.gain_fingerprints
        );
        let e = DaemonConfig::load_with(&default_toml(), &[("control.controller", "lq".into())])
            .map(|_| ())
            .unwrap_err()
            .to_string();
        assert!(e.contains("control.gains_yaw") && e.contains("needs hinf here"), "{e}");
    }
}
