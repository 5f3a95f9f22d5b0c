//! The native vehicle as an FMI 3.0 co-simulation FMU: its variables, its
//! `modelDescription.xml`, the archive, and the map that plays it on the railrig bus.
//!
//! The FMU's binary is the `vehicle-fmu` crate (`librailrig_vehicle.so`), which runs
//! [`crate::boundary::NativePlant`] — the same model, track generator, MR dampers and sensor
//! model as the emulator, not a copy. Both sides take the variable table from here, so the
//! description and the binary cannot disagree.

use std::path::{Path, PathBuf};

use crate::vehicle::ActuatorKind;

/// The FMU's model identifier: the binary is `binaries/x86_64-linux/railrig_vehicle.so`.
pub const MODEL_IDENTIFIER: &str = "railrig_vehicle";
/// The shared library cargo builds for the FMU.
pub const LIBRARY_FILE: &str = "librailrig_vehicle.so";
/// Names the FMU's build; changes when the variables do.
pub const INSTANTIATION_TOKEN: &str = "{railrig-vehicle-3c1d2a7e-v1}";

/// A variable's role.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// Set before initialisation.
    Parameter,
    /// Set before each step.
    Input,
    /// Read after each step.
    Output,
}

/// A variable's FMI type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ty {
    /// `Float64`.
    Float64,
    /// `UInt64` (the seeds).
    UInt64,
    /// `String` (the track).
    String,
}

/// One variable of the exported FMU.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ExportVar {
    /// Variable name (the DBC signal's, for the sensor channels).
    pub name: &'static str,
    /// Value reference.
    pub vr: u32,
    /// Parameter, input or output.
    pub role: Role,
    /// FMI type.
    pub ty: Ty,
    /// SI unit, if it has one.
    pub unit: Option<&'static str>,
    /// What it is.
    pub description: &'static str,
}

const fn var(
    name: &'static str,
    vr: u32,
    role: Role,
    ty: Ty,
    unit: Option<&'static str>,
    d: &'static str,
) -> ExportVar {
    ExportVar { name, vr, role, ty, unit, description: d }
}

use Role::{Input, Output, Parameter};
use Ty::{Float64, String as Str, UInt64};

/// Parameters, value references 1–5.
pub const PARAMETERS: [ExportVar; 5] = [
    var("speed_m_per_s", 1, Parameter, Float64, Some("m/s"), "Running speed"),
    var(
        "track",
        2,
        Parameter,
        Str,
        None,
        "Track: low, high, straight, step:AMP_M@AT_M, bump:AMP_M,LEN_M@AT_M, sine:AMP_M,WAVELENGTH_M",
    ),
    var("track_seed", 3, Parameter, UInt64, None, "Seed of the random track"),
    var("noise_seed", 4, Parameter, UInt64, None, "Seed of the sensor noise"),
    var("duration_s", 5, Parameter, Float64, Some("s"), "Longest run the generated track must cover"),
];

/// Inputs of an MR-damper vehicle, value references 10–11.
pub const INPUTS_CURRENT: [ExportVar; 2] = [
    var("damper_current_front_a", 10, Input, Float64, Some("A"), "Coil current command, front lateral MR damper"),
    var("damper_current_rear_a", 11, Input, Float64, Some("A"), "Coil current command, rear lateral MR damper"),
];

/// Inputs of a force-actuator vehicle, value references 10–11.
pub const INPUTS_FORCE: [ExportVar; 2] = [
    var("actuator_force_front_n", 10, Input, Float64, Some("N"), "Force command, front lateral actuator"),
    var("actuator_force_rear_n", 11, Input, Float64, Some("N"), "Force command, rear lateral actuator"),
];

/// Outputs, value references 20–59: the sensor channels as measured (DBC signal names), then
/// the truth the report and the running-stability verdict read.
pub const OUTPUTS: [ExportVar; 27] = [
    var(
        "body_accel_front_mps2",
        20,
        Output,
        Float64,
        Some("m/s2"),
        "Sensor: car-body lateral acceleration above the front bogie",
    ),
    var("bogie_accel_front_mps2", 21, Output, Float64, Some("m/s2"), "Sensor: front bogie frame lateral acceleration"),
    var("lat_stroke_front_m", 22, Output, Float64, Some("m"), "Sensor: front lateral damper stroke"),
    var("roll_stroke_front_m", 23, Output, Float64, Some("m"), "Sensor: roll stroke at the front bogie"),
    var(
        "body_accel_rear_mps2",
        24,
        Output,
        Float64,
        Some("m/s2"),
        "Sensor: car-body lateral acceleration above the rear bogie",
    ),
    var("bogie_accel_rear_mps2", 25, Output, Float64, Some("m/s2"), "Sensor: rear bogie frame lateral acceleration"),
    var("lat_stroke_rear_m", 26, Output, Float64, Some("m"), "Sensor: rear lateral damper stroke"),
    var("body_roll_rate_radps", 27, Output, Float64, Some("rad/s"), "Sensor: car-body roll rate"),
    var("body_lateral_accel_mps2", 30, Output, Float64, Some("m/s2"), "Truth: car-body lateral acceleration at the CG"),
    var(
        "body_lateral_accel_front_mps2",
        31,
        Output,
        Float64,
        Some("m/s2"),
        "Truth: car-body lateral acceleration above the front bogie",
    ),
    var(
        "body_lateral_accel_rear_mps2",
        32,
        Output,
        Float64,
        Some("m/s2"),
        "Truth: car-body lateral acceleration above the rear bogie",
    ),
    var("body_yaw_accel_radps2", 33, Output, Float64, Some("rad/s2"), "Truth: car-body yaw acceleration"),
    var("body_roll_accel_radps2", 34, Output, Float64, Some("rad/s2"), "Truth: car-body roll acceleration"),
    var("damper_current_measured_front_a", 40, Output, Float64, Some("A"), "Front MR damper coil current"),
    var("damper_current_measured_rear_a", 41, Output, Float64, Some("A"), "Rear MR damper coil current"),
    var(
        "actuator_force_measured_front_n",
        42,
        Output,
        Float64,
        Some("N"),
        "Force of the front actuator on the car body",
    ),
    var("actuator_force_measured_rear_n", 43, Output, Float64, Some("N"), "Force of the rear actuator on the car body"),
    var(
        "actuator_saturated_front",
        44,
        Output,
        Float64,
        None,
        "1 while the front actuator is at its force or rate limit",
    ),
    var(
        "actuator_saturated_rear",
        45,
        Output,
        Float64,
        None,
        "1 while the rear actuator is at its force or rate limit",
    ),
    var(
        "bogie_lateral_accel_front_mps2",
        50,
        Output,
        Float64,
        Some("m/s2"),
        "Truth: front bogie frame lateral acceleration",
    ),
    var(
        "bogie_lateral_accel_rear_mps2",
        51,
        Output,
        Float64,
        Some("m/s2"),
        "Truth: rear bogie frame lateral acceleration",
    ),
    var(
        "wheelset_offset_1_m",
        52,
        Output,
        Float64,
        Some("m"),
        "Truth: wheelset 1 (leading) lateral offset from the track centreline",
    ),
    var("wheelset_offset_2_m", 53, Output, Float64, Some("m"), "Truth: wheelset 2 lateral offset"),
    var("wheelset_offset_3_m", 54, Output, Float64, Some("m"), "Truth: wheelset 3 lateral offset"),
    var("wheelset_offset_4_m", 55, Output, Float64, Some("m"), "Truth: wheelset 4 lateral offset"),
    var("track_shift_1_n", 56, Output, Float64, Some("N"), "Truth: wheelset 1 track-shift force"),
    var("track_shift_2_n", 57, Output, Float64, Some("N"), "Truth: wheelset 2 track-shift force"),
];

/// The wheelsets' track-shift forces 3 and 4 (value references 58–59), after [`OUTPUTS`].
pub const OUTPUTS_TAIL: [ExportVar; 2] = [
    var("track_shift_3_n", 58, Output, Float64, Some("N"), "Truth: wheelset 3 track-shift force"),
    var("track_shift_4_n", 59, Output, Float64, Some("N"), "Truth: wheelset 4 track-shift force"),
];

/// Every output, in value-reference order.
pub fn outputs() -> impl Iterator<Item = &'static ExportVar> {
    OUTPUTS.iter().chain(OUTPUTS_TAIL.iter())
}

/// The inputs for an actuator kind.
pub fn inputs(kind: ActuatorKind) -> &'static [ExportVar; 2] {
    if kind.is_force_commanded() { &INPUTS_FORCE } else { &INPUTS_CURRENT }
}

/// The FMU's outputs at the plant's present state, by value reference (indices 20–59; the
/// rest untouched): the sensors sampled — once per tick, which advances their noise and filters
/// — and the truth. The FMU's binary and the native reference trace both read them here.
pub fn sample_outputs(plant: &mut crate::boundary::NativePlant, out: &mut [f64; 60]) {
    use crate::boundary::PlantModel;
    let (sensors, _) = plant.sample_sensors();
    out[20..28].copy_from_slice(&sensors);
    let b = plant.body_accelerations();
    out[30..35].copy_from_slice(&[b.lateral_mps2, b.front_mps2, b.rear_mps2, b.yaw_radps2, b.roll_radps2]);
    let i = plant.damper_currents_a();
    let f = plant.actuator_forces_n();
    let s = plant.actuator_saturated();
    out[40..46].copy_from_slice(&[i[0], i[1], f[0], f[1], f64::from(u8::from(s[0])), f64::from(u8::from(s[1]))]);
    if let Some(st) = plant.stability_sample() {
        out[50..52].copy_from_slice(&st.bogie_accel_mps2);
        for (j, w) in st.wheelsets.iter().enumerate() {
            out[52 + j] = w.offset_m;
            out[56 + j] = w.track_shift_n;
        }
    }
}

/// Why an export failed.
pub use fmu::export::PackError as ExportError;

/// What goes into the FMU.
#[derive(Debug, Clone)]
pub struct ExportSpec {
    /// The vehicle file's text, carried as `resources/vehicle.toml`.
    pub vehicle_toml: String,
    /// The actuator the FMU's inputs command.
    pub actuator: ActuatorKind,
    /// Default speed, m/s (the vehicle file's).
    pub speed_m_per_s: f64,
    /// Default track duration, s.
    pub duration_s: f64,
}

/// The `modelDescription.xml` of the exported vehicle.
pub fn model_description(spec: &ExportSpec) -> String {
    let mut vars = String::new();
    let time =
        "    <Float64 name=\"time\" valueReference=\"0\" causality=\"independent\" variability=\"continuous\"/>\n";
    vars.push_str(time);
    let all: Vec<&ExportVar> = PARAMETERS.iter().chain(inputs(spec.actuator).iter()).chain(outputs()).collect();
    for v in &all {
        let (causality, variability, start) = match v.role {
            Role::Parameter => {
                let start = match v.name {
                    "speed_m_per_s" => format!("{:?}", spec.speed_m_per_s),
                    "track" => "low".into(),
                    "duration_s" => format!("{:?}", spec.duration_s),
                    _ => "1".into(),
                };
                ("parameter", "fixed", Some(start))
            }
            Role::Input => ("input", "continuous", Some("0".into())),
            Role::Output => ("output", "continuous", None),
        };
        let (tag, variability) = match v.ty {
            Ty::Float64 => ("Float64", variability),
            Ty::UInt64 => ("UInt64", if v.role == Role::Output { "discrete" } else { variability }),
            Ty::String => ("String", variability),
        };
        let unit = v.unit.map(|u| format!(" unit=\"{u}\"")).unwrap_or_default();
        let desc = xml_escape(v.description);
        match (v.ty, start) {
            (Ty::String, Some(s)) => vars.push_str(&format!(
                "    <String name=\"{}\" valueReference=\"{}\" causality=\"{causality}\" variability=\"{variability}\" description=\"{desc}\">\n      <Start value=\"{}\"/>\n    </String>\n",
                v.name,
                v.vr,
                xml_escape(&s)
            )),
            (_, Some(s)) => vars.push_str(&format!(
                "    <{tag} name=\"{}\" valueReference=\"{}\" causality=\"{causality}\" variability=\"{variability}\"{unit} start=\"{s}\" description=\"{desc}\"/>\n",
                v.name, v.vr
            )),
            (_, None) => vars.push_str(&format!(
                "    <{tag} name=\"{}\" valueReference=\"{}\" causality=\"{causality}\" variability=\"{variability}\"{unit} description=\"{desc}\"/>\n",
                v.name, v.vr
            )),
        }
    }
    let mut units: Vec<&str> = all.iter().filter_map(|v| v.unit).collect();
    units.sort_unstable();
    units.dedup();
    let unit_defs: String = units.iter().map(|u| format!("    <Unit name=\"{u}\"/>\n")).collect();
    let structure: String = outputs().map(|v| format!("    <Output valueReference=\"{}\"/>\n", v.vr)).collect();
    let initial: String = outputs().map(|v| format!("    <InitialUnknown valueReference=\"{}\"/>\n", v.vr)).collect();
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="railrig vehicle"
  description="railrig's lateral railway vehicle: 17-DOF multi-body model, track irregularity, {} lateral actuators, sensors; 1 kHz"
  generationTool="railrig plant-emulator {}"
  instantiationToken="{INSTANTIATION_TOKEN}"
  variableNamingConvention="flat">
  <CoSimulation
    modelIdentifier="{MODEL_IDENTIFIER}"
    canHandleVariableCommunicationStepSize="true"
    fixedInternalStepSize="0.001"
    canBeInstantiatedOnlyOncePerProcess="false"/>
  <UnitDefinitions>
{unit_defs}  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="Errors"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="{:?}" stepSize="0.001"/>
  <ModelVariables>
{vars}  </ModelVariables>
  <ModelStructure>
{structure}{initial}  </ModelStructure>
</fmiModelDescription>
"#,
        spec.actuator.name(),
        env!("CARGO_PKG_VERSION"),
        spec.duration_s,
    )
}

/// The map that plays the exported FMU on the railrig bus (`rig sim --plant fmu:… --fmu-map`).
pub fn map_file(spec: &ExportSpec, fmu_name: &str) -> String {
    let commands = if spec.actuator.is_force_commanded() {
        "force_front_n = \"actuator_force_front_n\"\nforce_rear_n = \"actuator_force_rear_n\"\n"
    } else {
        "current_front_a = \"damper_current_front_a\"\ncurrent_rear_a = \"damper_current_rear_a\"\n"
    };
    format!(
        r#"# Plays {fmu_name} (railrig's own vehicle, {actuator} actuators) on the railrig bus:
#   rig sim --plant fmu:{fmu_name} --fmu-map THIS_FILE
# docs/fmi.md describes every key.

# The FMU's communication step, s: the 1 ms control tick, or the tick divided by a whole number.
communication_step_s = 0.001

# FMU parameters set before initialisation: a number, a string, or "run.KEY" for the run's
# own value (run.speed_m_per_s, run.track, run.seed, run.noise_seed, run.duration_s).
[parameters]
speed_m_per_s = "run.speed_m_per_s"
track = "run.track"
track_seed = "run.seed"
noise_seed = "run.noise_seed"
duration_s = "run.duration_s"

# DBC sensor signal = FMU output, SI units; or {{ variable = "NAME", scale = S, offset = O }}
# for a model whose axes or units differ (signal = scale * output + offset).
[sensors]
body_accel_front_mps2 = "body_accel_front_mps2"
bogie_accel_front_mps2 = "bogie_accel_front_mps2"
lat_stroke_front_m = "lat_stroke_front_m"
roll_stroke_front_m = "roll_stroke_front_m"
body_accel_rear_mps2 = "body_accel_rear_mps2"
bogie_accel_rear_mps2 = "bogie_accel_rear_mps2"
lat_stroke_rear_m = "lat_stroke_rear_m"
body_roll_rate_radps = "body_roll_rate_radps"

# DBC command signal = FMU input (the same optional scale and offset: input = scale * signal + offset).
[commands]
{commands}
# What the report reads: car-body accelerations (lateral at the CG and above the bogies, yaw, roll).
[truth]
lateral_mps2 = "body_lateral_accel_mps2"
front_mps2 = "body_lateral_accel_front_mps2"
rear_mps2 = "body_lateral_accel_rear_mps2"
yaw_radps2 = "body_yaw_accel_radps2"
roll_radps2 = "body_roll_accel_radps2"
# Optional: the drivers' feedback frame (else the commanded values are reported).
damper_current_front_a = "damper_current_measured_front_a"
damper_current_rear_a = "damper_current_measured_rear_a"
actuator_force_front_n = "actuator_force_measured_front_n"
actuator_force_rear_n = "actuator_force_measured_rear_n"
actuator_saturated_front = "actuator_saturated_front"
actuator_saturated_rear = "actuator_saturated_rear"

# Optional, all or none: what the running-stability verdict reads (else it is not assessed).
[stability]
bogie_accel_front_mps2 = "bogie_lateral_accel_front_mps2"
bogie_accel_rear_mps2 = "bogie_lateral_accel_rear_mps2"
wheelset_offset_1_m = "wheelset_offset_1_m"
wheelset_offset_2_m = "wheelset_offset_2_m"
wheelset_offset_3_m = "wheelset_offset_3_m"
wheelset_offset_4_m = "wheelset_offset_4_m"
track_shift_1_n = "track_shift_1_n"
track_shift_2_n = "track_shift_2_n"
track_shift_3_n = "track_shift_3_n"
track_shift_4_n = "track_shift_4_n"
"#,
        actuator = spec.actuator.name(),
    )
}

/// The FMU binary: `RAILRIG_VEHICLE_FMU_LIB`, else beside the running executable (cargo puts
/// the workspace's libraries and binaries in one folder).
pub fn find_library() -> Result<PathBuf, ExportError> {
    fmu::export::find_library(LIBRARY_FILE, "RAILRIG_VEHICLE_FMU_LIB", "vehicle-fmu")
}

/// Writes the FMU archive to `out` (atomically: a temporary file renamed into place).
pub fn write_fmu(spec: &ExportSpec, library: &Path, out: &Path) -> Result<(), ExportError> {
    let resources: [(&str, &[u8]); 2] =
        [("vehicle.toml", spec.vehicle_toml.as_bytes()), ("actuator.txt", spec.actuator.name().as_bytes())];
    fmu::export::write_archive(out, &model_description(spec), MODEL_IDENTIFIER, library, &resources)
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}
