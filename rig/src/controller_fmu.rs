//! The controller as an FMI 3.0 co-simulation FMU: its variables, its model description and
//! its archive (`rig export-fmu`).
//!
//! The FMU's binary (the `controller-fmu` crate) runs the daemon's own control cycle
//! ([`crate::daemon::core::Controller`]) on the configuration packed in its `resources/`:
//! each communication point's eight sensor inputs are put into the two sensor frames as the
//! plant emulator puts them on the bus (saturated at the DBC range, E2E-protected), the cycle
//! runs — decoding, plausibility, estimator, law, realisation, limits, supervision — and the
//! command frame it sends is decoded into the outputs, so a master sees what the damper
//! drivers would receive, quantisation included.
//!
//! Timing: a cycle answers the sensor values of its own instant (the daemon's command follows
//! its sensor frames within the tick). The outputs depend directly on the inputs: set the
//! inputs at t, read the outputs (this runs the cycle of t), then step. A master that steps
//! the controller before the vehicle (Gauss–Seidel) closes the loop exactly as `rig sim` does;
//! one that reads every output before setting any input (Jacobi) gets the previous command
//! at t, one period of delay more.

use crate::daemon::config::ActuatorChoice;

/// `modelIdentifier`: the binary's name inside the FMU.
pub const MODEL_IDENTIFIER: &str = "railrig_controller";
/// The file cargo builds for the `controller-fmu` crate.
pub const LIBRARY_FILE: &str = "librailrig_controller.so";
/// Ties the model description to the binary's variable layout.
pub const INSTANTIATION_TOKEN: &str = "{railrig-controller-8f41c0d2-v1}";
/// The configuration inside `resources/`.
pub const CONFIG_FILE: &str = "controller.toml";

/// Value references of the sensor inputs, in [`dbc::sensors::CHANNELS`] order.
pub const INPUT_VRS: std::ops::RangeInclusive<u32> = 1..=8;
/// The front and rear command outputs (currents or forces, [`command_names`]).
pub const VR_COMMAND: [u32; 2] = [10, 11];
/// The demanded forces before realisation.
pub const VR_FORCE_DEMAND: [u32; 2] = [12, 13];
/// The supervision mode (Int32: `RigMode`).
pub const VR_MODE: u32 = 14;
/// The cycle's fault bits (Int32: `RigState::faults`).
pub const VR_FAULTS: u32 = 15;

/// The command outputs' names and unit: the vehicle FMU's input names
/// (`plant-emulator export-fmu`), so the two couple by name.
pub fn command_names(actuator: ActuatorChoice) -> ([&'static str; 2], &'static str) {
    match actuator {
        ActuatorChoice::SemiActive => (["damper_current_front_a", "damper_current_rear_a"], "A"),
        ActuatorChoice::Active => (["actuator_force_front_n", "actuator_force_rear_n"], "N"),
    }
}

/// The SI unit of each sensor channel, in [`dbc::sensors::CHANNELS`] order.
const INPUT_UNITS: [&str; 8] = ["m/s2", "m/s2", "m", "m", "m/s2", "m/s2", "m", "rad/s"];

/// What the model description says of the packed controller.
#[derive(Debug, Clone)]
pub struct Described {
    /// The actuator the outputs command.
    pub actuator: ActuatorChoice,
    /// The control rate, Hz (the communication step is a whole number of its periods).
    pub rate_hz: f64,
    /// The controller's name (`control.controller`).
    pub controller: String,
    /// The passive-equivalent output before the first cycle: current, A, or force 0 N.
    pub initial_command: f64,
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// The `modelDescription.xml` of the controller FMU.
pub fn model_description(d: &Described) -> String {
    let mut vars = String::from(
        "    <Float64 name=\"time\" valueReference=\"0\" causality=\"independent\" variability=\"continuous\"/>\n",
    );
    for ((name, unit), vr) in dbc::sensors::CHANNELS.iter().zip(INPUT_UNITS).zip(INPUT_VRS) {
        vars.push_str(&format!(
            "    <Float64 name=\"{name}\" valueReference=\"{vr}\" causality=\"input\" variability=\"continuous\" unit=\"{unit}\" start=\"0\" description=\"Sensor signal {name}, SI (saturated at the DBC range on the bus)\"/>\n"
        ));
    }
    let (names, unit) = command_names(d.actuator);
    let what = match d.actuator {
        ActuatorChoice::SemiActive => "MR damper coil current command (DamperCommand, as decoded by the driver)",
        ActuatorChoice::Active => "Actuator force command (ActuatorCommand, as decoded by the driver)",
    };
    for (k, (name, vr)) in names.iter().zip(VR_COMMAND).enumerate() {
        let end = if k == 0 { "front" } else { "rear" };
        vars.push_str(&format!(
            "    <Float64 name=\"{name}\" valueReference=\"{vr}\" causality=\"output\" variability=\"discrete\" unit=\"{unit}\" initial=\"exact\" start=\"{:?}\" description=\"{what}, {end}\"/>\n",
            d.initial_command
        ));
    }
    for (end, vr) in ["front", "rear"].iter().zip(VR_FORCE_DEMAND) {
        vars.push_str(&format!(
            "    <Float64 name=\"force_demand_{end}_n\" valueReference=\"{vr}\" causality=\"output\" variability=\"discrete\" unit=\"N\" initial=\"exact\" start=\"0\" description=\"Force the law demands of the {end} actuator, before realisation and limits\"/>\n"
        ));
    }
    vars.push_str(&format!(
        "    <Int32 name=\"mode\" valueReference=\"{VR_MODE}\" causality=\"output\" variability=\"discrete\" initial=\"exact\" start=\"0\" description=\"Supervision mode: 0 Startup, 1 Passive, 2 Active, 3 FailSafe\"/>\n"
    ));
    vars.push_str(&format!(
        "    <Int32 name=\"faults\" valueReference=\"{VR_FAULTS}\" causality=\"output\" variability=\"discrete\" initial=\"exact\" start=\"0\" description=\"Fault bits of the cycle (docs/daemon.md)\"/>\n"
    ));
    let deps: Vec<String> = INPUT_VRS.map(|v| v.to_string()).collect();
    let deps = deps.join(" ");
    let outputs = VR_COMMAND.iter().chain(&VR_FORCE_DEMAND).chain(&[VR_MODE, VR_FAULTS]).copied().collect::<Vec<_>>();
    let structure: String =
        outputs.iter().map(|vr| format!("    <Output valueReference=\"{vr}\" dependencies=\"{deps}\"/>\n")).collect();
    let mut units: Vec<&str> = INPUT_UNITS.iter().copied().chain([unit, "N"]).collect();
    units.sort_unstable();
    units.dedup();
    let unit_defs: String = units.iter().map(|u| format!("    <Unit name=\"{u}\"/>\n")).collect();
    let period = 1.0 / d.rate_hz;
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="railrig controller"
  description="railrig's control cycle ({controller}, {actuator}): sensor frames decoded and checked, estimator, law, realisation, limits, supervision; {rate} Hz"
  generationTool="railrig rig {version}"
  instantiationToken="{INSTANTIATION_TOKEN}"
  variableNamingConvention="flat">
  <CoSimulation
    modelIdentifier="{MODEL_IDENTIFIER}"
    canHandleVariableCommunicationStepSize="true"
    fixedInternalStepSize="{period:?}"
    canBeInstantiatedOnlyOncePerProcess="false"/>
  <UnitDefinitions>
{unit_defs}  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusWarning" description="Warnings"/>
    <Category name="logStatusError" description="Errors"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stepSize="{period:?}"/>
  <ModelVariables>
{vars}  </ModelVariables>
  <ModelStructure>
{structure}  </ModelStructure>
</fmiModelDescription>
"#,
        controller = xml_escape(&d.controller),
        actuator = match d.actuator {
            ActuatorChoice::SemiActive => "MR dampers",
            ActuatorChoice::Active => "force actuators",
        },
        rate = d.rate_hz,
        version = env!("CARGO_PKG_VERSION"),
    )
}

#[cfg(feature = "study")]
pub use export::{ExportError, Packed, find_library, pack, write_fmu};

#[cfg(feature = "study")]
mod export {
    use std::path::{Path, PathBuf};

    use super::{CONFIG_FILE, Described, LIBRARY_FILE, MODEL_IDENTIFIER, model_description};
    use crate::daemon::config::{ActuatorChoice, DaemonConfig};

    /// Why the controller FMU could not be written.
    #[derive(Debug, thiserror::Error)]
    pub enum ExportError {
        /// Finding the binary, reading it or writing the archive failed.
        #[error(transparent)]
        Pack(#[from] fmu::export::PackError),
        /// A file could not be read or written.
        #[error("{}: {source}", path.display())]
        Io {
            /// The file.
            path: PathBuf,
            /// Why.
            source: std::io::Error,
        },
        /// The configuration does not name a file the FMU needs, or its packed copy does not
        /// load as the original did.
        #[error("{0}")]
        Config(String),
    }

    /// A configuration with every file it names, ready for `resources/`.
    #[derive(Debug, Clone)]
    pub struct Packed {
        /// `resources/` entries: name and content ([`CONFIG_FILE`] first).
        pub files: Vec<(String, Vec<u8>)>,
        /// What the model description says.
        pub described: Described,
    }

    /// The files of `cfg` renamed into one folder: `control.vehicle`, `control.damper_table`
    /// and, when set, the gain files, with the configuration pointing at the copies. The
    /// copy is loaded back from a temporary folder and must give the same law, limits and
    /// supervision as `cfg` (the FMU then runs what was checked here).
    pub fn pack(cfg: &DaemonConfig) -> Result<Packed, ExportError> {
        let mut table: toml::Table = toml::from_str(&cfg.text).map_err(|e| ExportError::Config(e.to_string()))?;
        let dir = cfg.path.parent().map(Path::to_path_buf).unwrap_or_default();
        let control = table
            .get_mut("control")
            .and_then(toml::Value::as_table_mut)
            .ok_or_else(|| ExportError::Config(format!("{}: no [control] table", cfg.path.display())))?;
        let mut files = Vec::new();
        for (key, packed_name) in [
            ("vehicle", "vehicle.toml"),
            ("damper_table", "damper_table.csv"),
            ("gains_yaw", "gains_yaw.toml"),
            ("gains_lateral", "gains_lateral.toml"),
        ] {
            let Some(p) = control.get(key).and_then(toml::Value::as_str) else { continue };
            let path = if Path::new(p).is_absolute() { PathBuf::from(p) } else { dir.join(p) };
            let bytes = fileio::read_text(&path, fileio::TEXT_MAX_BYTES)
                .map_err(|e| ExportError::Config(format!("control.{key} = {}: {e}", path.display())))?;
            files.push((packed_name.to_string(), bytes.into_bytes()));
            control.insert(key.to_string(), packed_name.into());
        }
        let text = toml::to_string(&table).map_err(|e| ExportError::Config(e.to_string()))?;
        files.insert(0, (CONFIG_FILE.to_string(), text.into_bytes()));
        // Loaded back as the FMU will load it.
        let tmp = std::env::temp_dir().join(format!("railrig-controller-fmu-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&tmp);
        std::fs::create_dir_all(&tmp).map_err(|source| ExportError::Io { path: tmp.clone(), source })?;
        let loaded = (|| {
            for (name, data) in &files {
                std::fs::write(tmp.join(name), data)
                    .map_err(|source| ExportError::Io { path: tmp.join(name), source })?;
            }
            DaemonConfig::load(&tmp.join(CONFIG_FILE)).map_err(|e| ExportError::Config(format!("the packed copy: {e}")))
        })();
        let _ = std::fs::remove_dir_all(&tmp);
        let copy = loaded?;
        let same = format!("{:?}", copy.law) == format!("{:?}", cfg.law)
            && format!("{:?} {:?} {:?}", copy.limits, copy.supervision, copy.active)
                == format!("{:?} {:?} {:?}", cfg.limits, cfg.supervision, cfg.active)
            && copy.rate_hz == cfg.rate_hz
            && copy.actuator == cfg.actuator;
        if !same {
            return Err(ExportError::Config("the packed copy of the configuration loads differently".into()));
        }
        let initial_command = match cfg.actuator {
            ActuatorChoice::SemiActive => cfg.passive_current_a,
            ActuatorChoice::Active => 0.0,
        };
        let described = Described {
            actuator: cfg.actuator,
            rate_hz: cfg.rate_hz,
            controller: crate::daemon::config::controller_name(cfg.controller).to_string(),
            initial_command,
        };
        Ok(Packed { files, described })
    }

    /// The FMU binary: `RAILRIG_CONTROLLER_FMU_LIB`, else beside the running executable (cargo
    /// puts the workspace's libraries and binaries in one folder).
    pub fn find_library() -> Result<PathBuf, ExportError> {
        Ok(fmu::export::find_library(LIBRARY_FILE, "RAILRIG_CONTROLLER_FMU_LIB", "controller-fmu")?)
    }

    /// Writes the FMU archive to `out` (atomically).
    pub fn write_fmu(packed: &Packed, library: &Path, out: &Path) -> Result<(), ExportError> {
        let resources: Vec<(&str, &[u8])> = packed.files.iter().map(|(n, d)| (n.as_str(), d.as_slice())).collect();
        let md = model_description(&packed.described);
        Ok(fmu::export::write_archive(out, &md, MODEL_IDENTIFIER, library, &resources)?)
    }
}
