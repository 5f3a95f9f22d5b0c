//! The vehicle file (`vehicles/*.toml`): parameters of one car, SI units, validated on load.
//!
//! The schema, with units and the paper's symbols, is `vehicles/README.md`.

use std::path::Path;

use serde::Deserialize;

/// Why a vehicle file was refused. Every variant names the file and the key.
#[derive(Debug, thiserror::Error)]
pub enum VehicleError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// File path.
        path: String,
        /// The error.
        #[source]
        source: std::io::Error,
    },
    /// Not valid TOML, or a key is missing, unknown or of the wrong type (the message names
    /// the key and the line).
    #[error("{path}: {message}")]
    Parse {
        /// File path.
        path: String,
        /// What the TOML parser said.
        message: String,
    },
    /// A value that no physical car has: non-finite, zero or negative.
    #[error(
        "{path}: {key} = {value}: must be finite and > 0 (>= 0 for offsets and noise; currents within their limits)"
    )]
    NonPhysical {
        /// File path.
        path: String,
        /// Dotted key.
        key: String,
        /// Offending value.
        value: f64,
    },
    /// A value outside what any rail vehicle has (the range is per unit, from the key's name).
    #[error("{path}: {key} = {value}: outside the plausible range [{lo}, {hi}] for this quantity")]
    OutOfRange {
        /// File path.
        path: String,
        /// Dotted key.
        key: String,
        /// Offending value (shortened).
        value: String,
        /// Lowest accepted.
        lo: f64,
        /// Highest accepted.
        hi: f64,
    },
    /// A schema version this code does not read.
    #[error("{path}: schema_version {found} is not supported (expected {expected})")]
    SchemaVersion {
        /// File path.
        path: String,
        /// Version in the file.
        found: i64,
        /// Version this code reads.
        expected: i64,
    },
}

/// Schema version this code reads.
pub const SCHEMA_VERSION: i64 = 1;

/// A car, as the vehicle file describes it.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)] // every field is documented in vehicles/README.md, unit in the name
pub struct Vehicle {
    pub schema_version: i64,
    pub name: String,
    pub car_body: BodyInertia,
    pub bogie: BodyInertia,
    pub wheelset: Wheelset,
    pub primary: Primary,
    pub secondary: Secondary,
    pub yaw_damper: YawDamper,
    pub geometry: Geometry,
    pub wheel_rail: WheelRail,
    pub operation: Operation,
    pub mr_damper: MrDamper,
    /// What acts in the secondary lateral suspension beside the springs; absent means the MR
    /// damper with the default active-actuator parameters.
    #[serde(default)]
    pub actuator: Actuator,
    pub sensors: Sensors,
    /// Read by `gains` only (typical state amplitudes of the design models); optional.
    #[serde(default)]
    pub design: Option<DesignSection>,
}

/// `[design]`: what the controller design needs beyond the physics (read by `gains`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignSection {
    /// Typical amplitudes of the yaw design model's states [ẏ_Yc m/s, Δy_Y m].
    pub typical_state_yaw: Option<Vec<f64>>,
    /// Typical amplitudes of the lateral/roll design model's states [ẏc m/s, Δy_L m, θ̇c rad/s, θc rad].
    pub typical_state_lateral: Option<Vec<f64>>,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
/// Mass and inertias of a rigid body with lateral, roll and yaw freedom (car body, bogie frame).
pub struct BodyInertia {
    pub mass_kg: f64,
    pub roll_inertia_kgm2: f64,
    pub yaw_inertia_kgm2: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
/// One wheelset.
pub struct Wheelset {
    pub mass_kg: f64,
    pub yaw_inertia_kgm2: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
/// Primary suspension, per axle box.
pub struct Primary {
    pub long_stiffness_n_per_m: f64,
    pub lat_stiffness_n_per_m: f64,
    pub vert_stiffness_n_per_m: f64,
    pub lat_damping_ns_per_m: f64,
    pub vert_damping_ns_per_m: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
/// Secondary suspension.
pub struct Secondary {
    pub long_stiffness_per_spring_n_per_m: f64,
    pub lat_stiffness_per_spring_n_per_m: f64,
    pub vert_stiffness_per_spring_n_per_m: f64,
    pub vert_damping_per_damper_ns_per_m: f64,
    pub lat_damping_per_bogie_ns_per_m: f64,
    /// C2y of the controller design models (the semi-active damper at minimum current); read by
    /// the gains crate, absent means `lat_damping_per_bogie_ns_per_m`.
    #[serde(default)]
    pub design_lat_damping_per_bogie_ns_per_m: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
/// Yaw damper (Maxwell element with blow-off).
pub struct YawDamper {
    pub series_stiffness_n_per_m: f64,
    pub damping_ns_per_m: f64,
    pub blowoff_force_n: f64,
    pub damping_above_blowoff_ns_per_m: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
/// Geometry.
pub struct Geometry {
    pub half_gauge_m: f64,
    pub primary_spring_half_span_m: f64,
    pub secondary_spring_half_span_m: f64,
    pub secondary_vert_damper_half_span_m: f64,
    pub yaw_damper_half_span_m: f64,
    pub body_cg_above_secondary_spring_m: f64,
    pub body_cg_above_secondary_lat_damper_m: f64,
    pub bogie_cg_below_secondary_spring_m: f64,
    pub bogie_cg_above_wheelset_centre_m: f64,
    pub bogie_cg_below_secondary_lat_damper_m: f64,
    pub half_bogie_distance_m: f64,
    pub half_wheelbase_m: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
/// Wheel-rail contact.
pub struct WheelRail {
    pub wheel_radius_m: f64,
    pub equivalent_conicity: f64,
    pub creep_long_coefficient_n: f64,
    pub creep_lat_coefficient_n: f64,
    pub axle_load_n: f64,
    /// `linear` (Kalker, unbounded) or `shen_hedrick_elkins` (saturating at μN).
    pub creep_law: crate::wheel_rail::CreepLaw,
    pub friction_coefficient: f64,
    pub flange_clearance_m: f64,
    pub rail_lateral_stiffness_n_per_m: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
/// Operating point.
pub struct Operation {
    pub speed_m_per_s: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
/// Semi-active MR damper (see the comments in `vehicles/default.toml`).
pub struct MrDamper {
    pub model: DamperModelKind,
    pub force_scale: f64,
    pub alpha_a_n_per_m: f64,
    pub alpha_b_n_per_m_a: f64,
    pub c0a_ns_per_m: f64,
    pub c0b_ns_per_m_a: f64,
    pub c1a_ns_per_m: f64,
    pub c1b_ns_per_m_a: f64,
    pub k0_n_per_m: f64,
    pub k1_n_per_m: f64,
    pub x0_m: f64,
    pub gamma_per_m2: f64,
    pub beta_per_m2: f64,
    pub a_coeff: f64,
    pub n_exp: f64,
    pub coil_rate_per_s: f64,
    pub min_current_a: f64,
    pub max_current_a: f64,
    pub failsafe_current_a: f64,
    pub command_timeout_s: f64,
    pub bingham_c0_ns_per_m: f64,
    pub bingham_fc_a_n: f64,
    pub bingham_fc_b_n_per_a: f64,
}

/// `[actuator]`: the lateral actuator of each bogie and, for an active one, its driver.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Actuator {
    /// `mr_damper` (semi-active, replaces the passive damper), `active` (a force actuator in
    /// parallel with the passive damper) or `ideal` (the paper's assumption: force as commanded,
    /// no lag, no limit).
    pub kind: ActuatorKind,
    /// Active: bandwidth of the first-order force loop, Hz.
    pub bandwidth_hz: f64,
    /// Active: largest force, N.
    pub max_force_n: f64,
    /// Active: largest force rate, N/s.
    pub max_force_rate_n_per_s: f64,
    /// Active: driver timeout before it goes to zero force, s.
    pub command_timeout_s: f64,
}

impl Default for Actuator {
    fn default() -> Self {
        Self {
            kind: ActuatorKind::MrDamper,
            bandwidth_hz: 10.0,
            max_force_n: 10.0e3,
            max_force_rate_n_per_s: 200.0e3,
            command_timeout_s: 0.02,
        }
    }
}

/// Which lateral actuator the vehicle has.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActuatorKind {
    /// Semi-active MR damper, current-commanded.
    MrDamper,
    /// Force actuator with lag, force and rate limits, beside the passive damper.
    Active,
    /// Force exactly as commanded, beside the passive damper.
    Ideal,
}

impl ActuatorKind {
    /// Parses the name used in files and on the command line (`semi-active` is the MR damper).
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "mr_damper" | "semi-active" | "semi_active" => Some(Self::MrDamper),
            "active" => Some(Self::Active),
            "ideal" => Some(Self::Ideal),
            _ => None,
        }
    }

    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::MrDamper => "semi-active",
            Self::Active => "active",
            Self::Ideal => "ideal",
        }
    }

    /// Whether the actuator takes force commands (`ActuatorCommand`) rather than currents.
    pub fn is_force_commanded(self) -> bool {
        !matches!(self, Self::MrDamper)
    }
}

/// Which MR damper model the emulator runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DamperModelKind {
    /// Spencer's modified Bouc–Wen model.
    BoucWen,
    /// Viscous plus current-dependent yield force.
    Bingham,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
/// Sensor imperfections.
pub struct Sensors {
    pub seed_offset: u64,
    pub body_accel_noise_mps2: f64,
    pub body_accel_bias_mps2: f64,
    pub bogie_accel_noise_mps2: f64,
    pub bogie_accel_bias_mps2: f64,
    pub stroke_noise_m: f64,
    pub roll_rate_noise_radps: f64,
    pub roll_rate_bias_radps: f64,
    pub anti_alias_hz: f64,
}

/// Keys that may be zero (offsets, biases, noise levels, the lower current limit).
const MAY_BE_ZERO: &[&str] = &[
    "mr_damper.x0_m",
    "mr_damper.min_current_a",
    "sensors.seed_offset",
    "sensors.body_accel_noise_mps2",
    "sensors.body_accel_bias_mps2",
    "sensors.bogie_accel_noise_mps2",
    "sensors.bogie_accel_bias_mps2",
    "sensors.stroke_noise_m",
    "sensors.roll_rate_noise_radps",
    "sensors.roll_rate_bias_radps",
];

/// Every numeric leaf must be finite and strictly positive; returns the first that is not.
fn first_non_physical(prefix: &str, v: &toml::Value) -> Option<(String, f64)> {
    match v {
        toml::Value::Table(t) => t.iter().find_map(|(k, v)| {
            let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
            if key == "schema_version" { None } else { first_non_physical(&key, v) }
        }),
        toml::Value::Float(f) if !f.is_finite() || *f < 0.0 || (*f == 0.0 && !MAY_BE_ZERO.contains(&prefix)) => {
            Some((prefix.to_string(), *f))
        }
        toml::Value::Integer(i) if *i < 0 || (*i == 0 && !MAY_BE_ZERO.contains(&prefix)) => {
            Some((prefix.to_string(), *i as f64))
        }
        _ => None,
    }
}

/// Plausible ranges by key (exact) or by the unit suffix of the key's name (longest first):
/// wide enough for any rail vehicle, narrow enough that no value makes the model's arithmetic
/// overflow or its eigen-analysis meaningless (a 1e300 half-span, a 1e-300 mass).
const RANGES: &[(&str, f64, f64)] = &[
    ("wheel_rail.equivalent_conicity", 1e-3, 1.0),
    ("wheel_rail.friction_coefficient", 0.01, 1.0),
    ("mr_damper.n_exp", 1.0, 10.0),
    ("wheel_rail.wheel_radius_m", 0.1, 1.5),
    ("wheel_rail.flange_clearance_m", 1e-4, 0.1),
    ("geometry.", 1e-3, 100.0),
    ("_ns_per_m_a", 0.0, 1e8),
    ("_n_per_m_a", 0.0, 1e9),
    ("_kgm2", 1.0, 1e8),
    ("_kg", 1.0, 1e6),
    ("_ns_per_m", 1.0, 1e9),
    ("_n_per_m", 1.0, 1e10),
    ("_n_per_s", 1.0, 1e9),
    ("_n_per_a", 0.0, 1e7),
    ("_per_m2", 1.0, 1e12),
    ("_m_per_s", 0.1, 300.0),
    ("_per_s", 1e-3, 1e6),
    ("_mps2", 0.0, 100.0),
    ("_radps", 0.0, 100.0),
    ("_hz", 0.01, 1e5),
    ("_m", 0.0, 100.0),
    ("_n", 1.0, 1e9),
    ("_a", 0.0, 100.0),
    ("_s", 1e-4, 100.0),
];

/// Dimensionless keys without an entry above.
const DIMENSIONLESS_RANGE: (f64, f64) = (1e-6, 1e6);

fn range_of(key: &str) -> (f64, f64) {
    RANGES
        .iter()
        .find(|(k, _, _)| {
            if k.starts_with('_') {
                key.ends_with(k)
            } else if k.ends_with('.') {
                key.starts_with(k)
            } else {
                key == *k
            }
        })
        .map_or(DIMENSIONLESS_RANGE, |&(_, lo, hi)| (lo, hi))
}

/// The first numeric leaf outside its plausible range.
fn first_out_of_range(prefix: &str, v: &toml::Value) -> Option<(String, f64, f64, f64)> {
    match v {
        toml::Value::Table(t) => t.iter().find_map(|(k, v)| {
            let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
            if key == "schema_version" || key == "sensors.seed_offset" { None } else { first_out_of_range(&key, v) }
        }),
        toml::Value::Float(f) => {
            let (lo, hi) = range_of(prefix);
            (!(lo..=hi).contains(f)).then(|| (prefix.to_string(), *f, lo, hi))
        }
        _ => None,
    }
}

impl Vehicle {
    /// Parses and validates a vehicle file's text; `path` appears in errors.
    pub fn from_toml_str(text: &str, path: &str) -> Result<Self, VehicleError> {
        let parse =
            |e: toml::de::Error| VehicleError::Parse { path: path.into(), message: fileio::toml_error(text, &e) };
        let value: toml::Value = toml::from_str(text).map_err(parse)?;
        if let Some(found) = value.get("schema_version").and_then(toml::Value::as_integer)
            && found != SCHEMA_VERSION
        {
            return Err(VehicleError::SchemaVersion { path: path.into(), found, expected: SCHEMA_VERSION });
        }
        let vehicle: Vehicle = toml::from_str(text).map_err(parse)?;
        if let Some((key, value)) = first_non_physical("", &value) {
            return Err(VehicleError::NonPhysical { path: path.into(), key, value });
        }
        if let Some((key, v, lo, hi)) = first_out_of_range("", &value) {
            let value = if (1e-3..1e6).contains(&v.abs()) { format!("{v}") } else { format!("{v:.5e}") };
            return Err(VehicleError::OutOfRange { path: path.into(), key, value, lo, hi });
        }
        let d = &vehicle.mr_damper;
        if !(d.min_current_a < d.max_current_a && (d.min_current_a..=d.max_current_a).contains(&d.failsafe_current_a)) {
            return Err(VehicleError::NonPhysical {
                path: path.into(),
                key: "mr_damper.failsafe_current_a".into(),
                value: d.failsafe_current_a,
            });
        }
        Ok(vehicle)
    }

    /// Reads and validates a vehicle file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, VehicleError> {
        let path = path.as_ref();
        let shown = path.display().to_string();
        let text = fileio::read_text(path, fileio::TEXT_MAX_BYTES)
            .map_err(|source| VehicleError::Io { path: shown.clone(), source })?;
        Self::from_toml_str(&text, &shown)
    }

    /// The default vehicle shipped with railrig.
    pub fn default_vehicle() -> Self {
        // The file is compiled in and range-checked like any vehicle file; that it loads is
        // tested (`default_vehicle_loads_with_the_notes_values`), so this panic is a build defect caught by the tests,
        // never a path for input.
        #[allow(clippy::panic)]
        Self::from_toml_str(DEFAULT_VEHICLE_TOML, "vehicles/default.toml").unwrap_or_else(|e| panic!("{e}"))
    }
}

/// The text of `vehicles/default.toml`.
pub const DEFAULT_VEHICLE_TOML: &str = include_str!("../vehicles/default.toml");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_vehicle_loads_with_the_notes_values() {
        let v = Vehicle::default_vehicle();
        assert_eq!(v.car_body.mass_kg, 28000.0);
        assert_eq!(v.secondary.lat_damping_per_bogie_ns_per_m, 26.0e3);
        assert_eq!(v.geometry.half_bogie_distance_m, 8.75);
        assert!((v.operation.speed_m_per_s * 3.6 - 300.0).abs() < 1e-4);
    }

    fn with(replace: &str, by: &str) -> Result<Vehicle, VehicleError> {
        assert!(DEFAULT_VEHICLE_TOML.contains(replace), "{replace}");
        Vehicle::from_toml_str(&DEFAULT_VEHICLE_TOML.replacen(replace, by, 1), "test.toml")
    }

    /// Every numeric key at 1e300 and at 1e-300 (where zero is not allowed) is refused with its
    /// name and range — the vehicle files that made the eigen-analysis hang or report NaN.
    #[test]
    fn values_far_outside_any_vehicle_are_refused_naming_the_key() {
        let value: toml::Value = toml::from_str(DEFAULT_VEHICLE_TOML).unwrap();
        let mut keys = Vec::new();
        for (section, t) in value.as_table().unwrap() {
            if let Some(t) = t.as_table() {
                for (k, v) in t {
                    if v.is_float() {
                        keys.push((section.clone(), k.clone()));
                    }
                }
            }
        }
        assert!(keys.len() > 60, "{}", keys.len());
        for (section, k) in &keys {
            for bad in ["1e300", "1e-300"] {
                let key = format!("{section}.{k}");
                if bad == "1e-300" && range_of(&key).0 == 0.0 {
                    continue; // increments, noise levels, offsets: a tiny value is harmless
                }
                let mut v = value.clone();
                v[section.as_str()][k.as_str()] = toml::Value::Float(bad.parse().unwrap());
                let text = toml::to_string(&v).unwrap();
                let e = Vehicle::from_toml_str(&text, "t.toml").unwrap_err().to_string();
                assert!(e.contains(&key) && e.len() < 200, "{key} = {bad}: {e}");
            }
        }
    }

    #[test]
    fn bad_values_name_the_key() {
        let e = with("mass_kg = 28000.0", "mass_kg = -28000.0").unwrap_err().to_string();
        assert!(e.starts_with("test.toml: car_body.mass_kg = -28000: must be finite and > 0"), "{e}");
        let e = with("equivalent_conicity = 0.05", "equivalent_conicity = nan").unwrap_err().to_string();
        assert!(e.contains("wheel_rail.equivalent_conicity = NaN"), "{e}");
        let e = with("half_gauge_m = 0.7465", "half_gauge_m = 0.0").unwrap_err().to_string();
        assert!(e.contains("geometry.half_gauge_m"), "{e}");
    }

    #[test]
    fn missing_unknown_and_mistyped_keys_are_named() {
        let e = with("axle_load_n = 1.117e5", "").unwrap_err().to_string();
        assert!(e.contains("missing field `axle_load_n`"), "{e}");
        let e = with("axle_load_n = 1.117e5", "axle_load_n = 1.117e5\naxle_lod_n = 1.0").unwrap_err().to_string();
        assert!(e.contains("unknown field `axle_lod_n`"), "{e}");
        let e = with("speed_m_per_s = 83.333333", "speed_m_per_s = \"fast\"").unwrap_err().to_string();
        assert!(e.contains("speed_m_per_s") || e.contains("line"), "{e}");
        let e = with("schema_version = 1", "schema_version = 7").unwrap_err().to_string();
        assert!(e.contains("schema_version 7 is not supported"), "{e}");
    }
}
