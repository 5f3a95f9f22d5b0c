//! `rig export-fmu`: the controller as an FMI 3.0 co-simulation FMU ([`crate::controller_fmu`]).

use std::path::PathBuf;

use crate::cli::BadInput;
use crate::controller_fmu as spec;
use crate::daemon::config::{ControllerChoice, DaemonConfig};
use plant_emulator::vehicle::ActuatorKind;

/// Write the controller as an FMI 3.0 co-simulation FMU: the daemon's control cycle (sensor
/// frames decoded and checked, estimator, law, realisation, limits, supervision) with the
/// configuration and every file it names inside. Inputs: the eight sensor signals in SI;
/// outputs: the damper currents or actuator forces as the drivers decode them, the demanded
/// forces, the mode and the fault bits. docs/fmi.md says how to couple it.
///
/// Example: rig export-fmu --controller nonfragile_hinf --out railrig-controller.fmu
#[derive(Debug, clap::Args)]
pub struct ExportFmuArgs {
    /// Daemon config: its law, limits and supervision (its bus, clock and publishing do not
    /// apply: the FMU runs on the master's time).
    #[arg(long, default_value = "rig/config/default.toml")]
    pub config: PathBuf,
    /// The law instead of the config's `control.controller`, with the gain files `rig sim`
    /// takes for it (the config's gain folder).
    #[arg(long, value_parser = crate::study::sim::parse_controller)]
    pub controller: Option<ControllerChoice>,
    /// The actuator instead of the config's `actuator.kind`: semi-active (MR dampers) or
    /// active (force actuators; the gain files of the active setting).
    #[arg(long, value_parser = parse_actuator)]
    pub actuator: Option<ActuatorKind>,
    /// The FMU file to write.
    #[arg(long)]
    pub out: PathBuf,
}

fn parse_actuator(s: &str) -> Result<ActuatorKind, String> {
    match ActuatorKind::parse(s) {
        Some(k @ (ActuatorKind::MrDamper | ActuatorKind::Active)) => Ok(k),
        _ => Err(format!("unknown actuator {s:?} (semi-active or active)")),
    }
}

/// The configuration the FMU runs: the file as it is, or with `rig sim`'s edits for another
/// law or actuator.
fn config_of(a: &ExportFmuArgs) -> anyhow::Result<DaemonConfig> {
    let bad = |e: anyhow::Error| BadInput::from_error(&e);
    let base = DaemonConfig::load(&a.config).map_err(|e| bad(e.into()))?;
    if a.controller.is_none() && a.actuator.is_none() {
        return Ok(base);
    }
    let controller = a.controller.unwrap_or(base.controller);
    let actuator = a.actuator.unwrap_or(match base.actuator {
        crate::daemon::config::ActuatorChoice::SemiActive => ActuatorKind::MrDamper,
        crate::daemon::config::ActuatorChoice::Active => ActuatorKind::Active,
    });
    let gain_dir = crate::study::sim::gain_dir_for(&a.config, actuator).map_err(bad)?;
    crate::study::sim::run_config(&a.config, controller, actuator, &gain_dir).map_err(bad)
}

/// `rig export-fmu`.
pub fn export_fmu(a: ExportFmuArgs) -> anyhow::Result<()> {
    let cfg = config_of(&a)?;
    let packed = spec::pack(&cfg).map_err(|e| BadInput::from_error(&e.into()))?;
    let library = spec::find_library()?;
    spec::write_fmu(&packed, &library, &a.out)?;
    let d = &packed.described;
    let (names, unit) = spec::command_names(d.actuator);
    println!(
        "wrote {}: FMI 3.0 co-simulation, controller {}, {} Hz; inputs the 8 sensor signals (SI), outputs {} and {} ({unit}), force_demand_front_n, force_demand_rear_n, mode, faults",
        a.out.display(),
        d.controller,
        d.rate_hz,
        names[0],
        names[1],
    );
    Ok(())
}
