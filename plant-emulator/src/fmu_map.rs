//! The map file that ties an FMU to the railrig bus: which FMU parameters are set from what,
//! which FMU outputs are the DBC sensor signals and the report's truth, which FMU inputs take
//! the DBC command signals, and the communication step.
//!
//! Everything is checked before the first step, against the FMU's model description (the
//! variable exists, its causality, type and variability) and against the DBC (the signal
//! exists in the vehicle's messages): a mismatch is one line naming the file, the key, and the
//! nearest names the FMU offers. `docs/fmi.md` describes the format.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use dbc::TypedMessage;
use fmu::{Causality, ModelDescription, VarType, Variability, Variable};

use crate::sensors::CHANNELS;

/// Largest map file read, bytes.
pub const MAP_MAX_BYTES: u64 = 1 << 20;

/// Keys of `[truth]` the report needs: the car-body accelerations (as [`crate::plant::BodyAccel`]).
pub const TRUTH_KEYS: [&str; 5] = ["lateral_mps2", "front_mps2", "rear_mps2", "yaw_radps2", "roll_radps2"];
/// Optional keys of `[truth]`: the drivers' feedback (front, rear).
pub const FEEDBACK_KEYS: [&str; 6] = [
    "damper_current_front_a",
    "damper_current_rear_a",
    "actuator_force_front_n",
    "actuator_force_rear_n",
    "actuator_saturated_front",
    "actuator_saturated_rear",
];
/// Keys of `[stability]`, all or none.
pub const STABILITY_KEYS: [&str; 10] = [
    "bogie_accel_front_mps2",
    "bogie_accel_rear_mps2",
    "wheelset_offset_1_m",
    "wheelset_offset_2_m",
    "wheelset_offset_3_m",
    "wheelset_offset_4_m",
    "track_shift_1_n",
    "track_shift_2_n",
    "track_shift_3_n",
    "track_shift_4_n",
];
/// Run values a parameter can take (`"run.KEY"`).
pub const RUN_KEYS: [&str; 5] = ["speed_m_per_s", "track", "seed", "noise_seed", "duration_s"];

/// A map file that cannot be used: the file, the key, and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}: {key}: {why}", path.display())]
pub struct MapError {
    /// The map file.
    pub path: PathBuf,
    /// The key (`[sensors].body_accel_front_mps2`), or `-` for the whole file.
    pub key: String,
    /// Why, with the nearest names where there are any.
    pub why: String,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct MapText {
    communication_step_s: f64,
    #[serde(default)]
    parameters: BTreeMap<String, toml::Value>,
    sensors: BTreeMap<String, BindingText>,
    commands: BTreeMap<String, BindingText>,
    truth: BTreeMap<String, BindingText>,
    #[serde(default)]
    stability: BTreeMap<String, BindingText>,
}

#[derive(serde::Deserialize)]
#[serde(untagged)]
enum BindingText {
    Name(String),
    Scaled(ScaledText),
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct ScaledText {
    variable: String,
    #[serde(default = "one")]
    scale: f64,
    #[serde(default)]
    offset: f64,
}

fn one() -> f64 {
    1.0
}

/// One FMU variable with its linear map: `to = scale · from + offset`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Binding {
    /// The FMU variable's value reference.
    pub vr: u32,
    /// Scale.
    pub scale: f64,
    /// Offset.
    pub offset: f64,
}

impl Binding {
    /// `scale · x + offset`.
    pub fn apply(&self, x: f64) -> f64 {
        self.scale * x + self.offset
    }
}

/// Where a parameter's value comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamSource {
    /// Written in the map.
    Literal(fmu::Value),
    /// The run's value of this key ([`RUN_KEYS`]).
    Run(&'static str),
}

/// The run values `run.KEY` parameters take.
#[derive(Debug, Clone, PartialEq)]
pub struct RunValues {
    /// Speed, m/s.
    pub speed_m_per_s: f64,
    /// Track text (`low`, `high`, `step:…`).
    pub track: String,
    /// Track seed.
    pub seed: u64,
    /// Sensor-noise seed.
    pub noise_seed: u64,
    /// Run duration, s.
    pub duration_s: f64,
}

impl RunValues {
    /// The value of a run key.
    pub fn get(&self, key: &str) -> fmu::Value {
        match key {
            "speed_m_per_s" => fmu::Value::Float(self.speed_m_per_s),
            "track" => fmu::Value::Str(self.track.clone()),
            "seed" => fmu::Value::Int(i128::from(self.seed)),
            "noise_seed" => fmu::Value::Int(i128::from(self.noise_seed)),
            _ => fmu::Value::Float(self.duration_s),
        }
    }
}

/// A checked map.
#[derive(Debug, Clone, PartialEq)]
pub struct FmuMap {
    /// The map file.
    pub path: PathBuf,
    /// Communication step, s.
    pub step_s: f64,
    /// FMU steps per 1 ms tick.
    pub steps_per_tick: u32,
    /// Parameters to set before initialisation.
    pub parameters: Vec<(Variable, ParamSource)>,
    /// The sensor channels, in [`CHANNELS`] order: signal = scale · output + offset.
    pub sensors: [Binding; 8],
    /// The commands, front and rear: input = scale · signal + offset.
    pub commands: [Binding; 2],
    /// The DBC command signals, front and rear.
    pub command_signals: [&'static str; 2],
    /// The report's truth, in [`TRUTH_KEYS`] order.
    pub truth: [Binding; 5],
    /// The drivers' feedback, in [`FEEDBACK_KEYS`] order, where mapped.
    pub feedback: [Option<Binding>; 6],
    /// The running-stability channels, in [`STABILITY_KEYS`] order, if mapped.
    pub stability: Option<[Binding; 10]>,
}

impl FmuMap {
    /// Reads and checks the map at `path` against the FMU's description, for a vehicle whose
    /// drivers take forces (`force_commanded`) or currents, at the tick `tick_s`.
    pub fn load(path: &Path, md: &ModelDescription, force_commanded: bool, tick_s: f64) -> Result<Self, MapError> {
        let whole = |why: String| MapError { path: path.into(), key: "-".into(), why };
        let text = fileio::read_text(path, MAP_MAX_BYTES).map_err(|e| whole(e.to_string()))?;
        Self::parse(&text, path, md, force_commanded, tick_s)
    }

    /// [`Self::load`] of a map's text; `path` names it in errors.
    pub fn parse(
        text: &str,
        path: &Path,
        md: &ModelDescription,
        force_commanded: bool,
        tick_s: f64,
    ) -> Result<Self, MapError> {
        let raw: MapText =
            fileio::parse_toml(text).map_err(|why| MapError { path: path.into(), key: "-".into(), why })?;
        Checker { path, md }.check(raw, force_commanded, tick_s)
    }
}

struct Checker<'a> {
    path: &'a Path,
    md: &'a ModelDescription,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Want {
    Output,
    Input,
}

impl Checker<'_> {
    fn err(&self, key: String, why: String) -> MapError {
        MapError { path: self.path.into(), key, why }
    }

    fn check(&self, raw: MapText, force_commanded: bool, tick_s: f64) -> Result<FmuMap, MapError> {
        let h = raw.communication_step_s;
        let n = tick_s / h;
        if !(h.is_finite() && h > 0.0 && n.round() >= 1.0 && (n - n.round()).abs() <= 1e-9 * n && n.round() <= 1e6) {
            return Err(self.err(
                "communication_step_s".into(),
                format!("{h} s: must be the {tick_s} s tick divided by a whole number (1 to 1e6)"),
            ));
        }
        let sensors = self.table("sensors", &raw.sensors, &CHANNELS, &[], Want::Output)?;
        let (spec, command_signals) = if force_commanded {
            (dbc::ActuatorCommand::spec(), ["force_front_n", "force_rear_n"])
        } else {
            (dbc::DamperCommand::spec(), ["current_front_a", "current_rear_a"])
        };
        for s in command_signals {
            if spec.signal(s).is_none() {
                return Err(self.err(format!("[commands].{s}"), format!("the DBC's {} has no signal {s}", spec.name)));
            }
        }
        let commands = self.table("commands", &raw.commands, &command_signals, &[], Want::Input).map_err(|e| {
            if raw.commands.keys().any(|k| k.starts_with(if force_commanded { "current" } else { "force" })) {
                self.err(
                    e.key.clone(),
                    format!(
                        "{}; this vehicle's drivers take {} (the map is for the other actuator kind)",
                        e.why,
                        if force_commanded { "forces (ActuatorCommand)" } else { "currents (DamperCommand)" }
                    ),
                )
            } else {
                e
            }
        })?;
        let truth = self.table("truth", &raw.truth, &TRUTH_KEYS, &FEEDBACK_KEYS, Want::Output)?;
        let mut fb = [None; 6];
        for (slot, key) in fb.iter_mut().zip(FEEDBACK_KEYS) {
            if let Some(b) = raw.truth.get(key) {
                *slot = Some(self.binding("truth", key, b, Want::Output)?);
            }
        }
        let stability = if raw.stability.is_empty() {
            None
        } else {
            let t = self.table("stability", &raw.stability, &STABILITY_KEYS, &[], Want::Output)?;
            Some(std::array::from_fn(|k| t[k]))
        };
        let mut parameters = Vec::new();
        for (key, value) in &raw.parameters {
            parameters.push(self.parameter(key, value)?);
        }
        Ok(FmuMap {
            path: self.path.into(),
            step_s: h,
            steps_per_tick: n.round() as u32,
            parameters,
            sensors: std::array::from_fn(|k| sensors[k]),
            commands: [commands[0], commands[1]],
            command_signals,
            truth: std::array::from_fn(|k| truth[k]),
            feedback: fb,
            stability,
        })
    }

    /// The bindings of `required` keys in order; `optional` keys may also appear.
    fn table(
        &self,
        section: &str,
        entries: &BTreeMap<String, BindingText>,
        required: &[&str],
        optional: &[&str],
        want: Want,
    ) -> Result<Vec<Binding>, MapError> {
        for key in entries.keys() {
            if !required.contains(&key.as_str()) && !optional.contains(&key.as_str()) {
                let known: Vec<&str> = required.iter().chain(optional).copied().collect();
                return Err(self.err(
                    format!("[{section}].{key}"),
                    format!("not a key of [{section}] (keys: {})", nearest_of(key, &known).join(", ")),
                ));
            }
        }
        required
            .iter()
            .map(|&k| match entries.get(k) {
                Some(b) => self.binding(section, k, b, want),
                None => Err(self.err(format!("[{section}].{k}"), "missing: every one of these keys is needed".into())),
            })
            .collect()
    }

    fn binding(&self, section: &str, key: &str, b: &BindingText, want: Want) -> Result<Binding, MapError> {
        let (name, scale, offset) = match b {
            BindingText::Name(n) => (n.as_str(), 1.0, 0.0),
            BindingText::Scaled(s) => (s.variable.as_str(), s.scale, s.offset),
        };
        let at = format!("[{section}].{key}");
        if !(scale.is_finite() && scale != 0.0 && offset.is_finite()) {
            return Err(self.err(
                at,
                format!("scale {scale} and offset {offset}: need a finite, non-zero scale and a finite offset"),
            ));
        }
        let causality = match want {
            Want::Output => Causality::Output,
            Want::Input => Causality::Input,
        };
        let var = self.variable(&at, name, |v| v.causality == causality)?;
        if var.causality != causality {
            return Err(self.err(
                at,
                format!(
                    "\"{name}\" has causality {}, not {causality}{}",
                    var.causality,
                    self.nearest_hint(name, |v| v.causality == causality)
                ),
            ));
        }
        if var.var_type != VarType::Float64 {
            return Err(self.err(
                at,
                format!("\"{name}\" is of type {}: signals are Float64 (Real)", var.var_type.name(self.md.version)),
            ));
        }
        if !var.dimensions.is_empty() {
            return Err(self.err(at, format!("\"{name}\" is an array: map a scalar")));
        }
        if want == Want::Input && !matches!(var.variability, Variability::Continuous | Variability::Discrete) {
            return Err(self.err(
                at,
                format!(
                    "\"{name}\" has variability {}: an input set every step must be continuous or discrete",
                    var.variability
                ),
            ));
        }
        Ok(Binding { vr: var.value_reference, scale, offset })
    }

    fn parameter(&self, key: &str, value: &toml::Value) -> Result<(Variable, ParamSource), MapError> {
        let at = format!("[parameters].{key}");
        let settable = |v: &Variable| {
            matches!(v.causality, Causality::Parameter | Causality::StructuralParameter)
                && matches!(v.variability, Variability::Fixed | Variability::Tunable)
        };
        let var = self.variable(&at, key, settable)?;
        if !settable(var) {
            return Err(self.err(
                at,
                format!(
                    "\"{key}\" has causality {} and variability {}: only fixed or tunable parameters are set{}",
                    var.causality,
                    var.variability,
                    self.nearest_hint(key, settable)
                ),
            ));
        }
        let source = match value {
            toml::Value::String(s) if s.starts_with("run.") => {
                let k = &s[4..];
                match RUN_KEYS.iter().find(|r| **r == k) {
                    Some(r) => ParamSource::Run(r),
                    None => {
                        return Err(self.err(at, format!("\"{s}\": not a run value (run.{})", RUN_KEYS.join(", run."))));
                    }
                }
            }
            toml::Value::String(s) => ParamSource::Literal(fmu::Value::Str(s.clone())),
            toml::Value::Integer(i) => ParamSource::Literal(fmu::Value::Int(i128::from(*i))),
            toml::Value::Float(x) if x.is_finite() => ParamSource::Literal(fmu::Value::Float(*x)),
            toml::Value::Boolean(b) => ParamSource::Literal(fmu::Value::Bool(*b)),
            other => {
                return Err(self.err(at, format!("{other}: a number, a string, a boolean or \"run.KEY\" is needed")));
            }
        };
        let kind_ok = match (&source, var.var_type) {
            (ParamSource::Run("track"), t) | (ParamSource::Literal(fmu::Value::Str(_)), t) => t == VarType::String,
            (ParamSource::Run("seed" | "noise_seed"), t) => t.is_numeric() && t != VarType::Boolean,
            (ParamSource::Run(_), t) => matches!(t, VarType::Float64 | VarType::Float32),
            (ParamSource::Literal(fmu::Value::Bool(_)), t) => t == VarType::Boolean,
            (ParamSource::Literal(_), t) => t.is_numeric() && t != VarType::Boolean,
        };
        if !kind_ok {
            return Err(
                self.err(at, format!("{value} does not fit \"{key}\" of type {}", var.var_type.name(self.md.version)))
            );
        }
        Ok((var.clone(), source))
    }

    fn variable(&self, at: &str, name: &str, filter: impl Fn(&Variable) -> bool) -> Result<&Variable, MapError> {
        self.md.variable(name).ok_or_else(|| {
            self.err(at.into(), format!("the FMU has no variable \"{name}\"{}", self.nearest_hint(name, filter)))
        })
    }

    fn nearest_hint(&self, name: &str, filter: impl Fn(&Variable) -> bool) -> String {
        let near = self.md.nearest_names(name, filter, 3);
        if near.is_empty() { String::new() } else { format!(" (nearest it has: {})", near.join(", ")) }
    }
}

fn nearest_of<'a>(key: &str, known: &[&'a str]) -> Vec<&'a str> {
    let mut v: Vec<(usize, &str)> = known.iter().map(|k| (fmu::description::edit_distance(key, k), *k)).collect();
    v.sort();
    v.into_iter().map(|(_, k)| k).collect()
}
