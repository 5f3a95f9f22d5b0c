//! The part of the vehicle file that the design models need, read by this crate itself (it
//! depends on no other workspace crate), and its fingerprint.

use serde::Deserialize;

use crate::DesignError;

/// What the controller's force acts with: the design model keeps the passive damping the
/// actuator leaves in the car.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Setting {
    /// An MR damper in place of the passive damper: the model keeps what the damper gives at
    /// minimum current (`design_lat_damping_per_bogie_ns_per_m`), the controller supplies the rest.
    #[default]
    SemiActive,
    /// A force actuator beside the passive damper (the paper's setting): the model keeps the
    /// passive C2y (`lat_damping_per_bogie_ns_per_m`), u is a force in addition.
    Active,
}

impl Setting {
    /// Parses `semi-active` or `active`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "semi-active" | "semi_active" => Some(Self::SemiActive),
            "active" => Some(Self::Active),
            _ => None,
        }
    }

    /// The name in gain files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::SemiActive => "semi-active",
            Self::Active => "active",
        }
    }
}

/// Car-body and secondary-suspension parameters of the design models, SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DesignParams {
    /// Mc, kg.
    pub mc: f64,
    /// Jcx, kg·m².
    pub jcx: f64,
    /// Jcz, kg·m².
    pub jcz: f64,
    /// K2y: secondary lateral stiffness of one bogie (both springs), N/m.
    pub k2y: f64,
    /// C2y: secondary lateral damping of one bogie kept in the design model, N·s/m (the vehicle
    /// file's `design_lat_damping_per_bogie_ns_per_m`, else its passive damper).
    pub c2y: f64,
    /// K2z: secondary vertical stiffness of one bogie (both springs), N/m.
    pub k2z: f64,
    /// C2z: secondary vertical damping of one bogie (both dampers), N·s/m.
    pub c2z: f64,
    /// l: half the bogie centre distance, m.
    pub l: f64,
    /// h1: car-body CG above the air-spring connection, m.
    pub h1: f64,
    /// h2: car-body CG above the lateral damper, m.
    pub h2: f64,
    /// b2: half span of the air springs, m.
    pub b2: f64,
    /// b3: half span of the vertical dampers, m.
    pub b3: f64,
}

#[derive(Deserialize)]
struct File {
    car_body: CarBody,
    secondary: Secondary,
    geometry: Geometry,
}
#[derive(Deserialize)]
struct CarBody {
    mass_kg: f64,
    roll_inertia_kgm2: f64,
    yaw_inertia_kgm2: f64,
}
#[derive(Deserialize)]
struct Secondary {
    lat_stiffness_per_spring_n_per_m: f64,
    vert_stiffness_per_spring_n_per_m: f64,
    vert_damping_per_damper_ns_per_m: f64,
    lat_damping_per_bogie_ns_per_m: f64,
    design_lat_damping_per_bogie_ns_per_m: Option<f64>,
}
#[derive(Deserialize)]
struct Geometry {
    secondary_spring_half_span_m: f64,
    secondary_vert_damper_half_span_m: f64,
    body_cg_above_secondary_spring_m: f64,
    body_cg_above_secondary_lat_damper_m: f64,
    half_bogie_distance_m: f64,
}

/// The typical state amplitudes of a subsystem from the vehicle file's optional `[design]`
/// section (`typical_state_yaw`, `typical_state_lateral`), if it states them.
pub fn typical_state_from_vehicle_file(
    path: &std::path::Path,
    subsystem: crate::subsystem::Subsystem,
) -> Result<Option<Vec<f64>>, DesignError> {
    #[derive(Deserialize)]
    struct WithDesign {
        design: Option<DesignSection>,
    }
    #[derive(Deserialize)]
    struct DesignSection {
        typical_state_yaw: Option<Vec<f64>>,
        typical_state_lateral: Option<Vec<f64>>,
    }
    let text = fileio::read_text(path, fileio::TEXT_MAX_BYTES)
        .map_err(|e| DesignError::Vehicle(format!("{}: {e}", path.display())))?;
    let f: WithDesign =
        fileio::parse_toml(&text).map_err(|e| DesignError::Vehicle(format!("{}: {e}", path.display())))?;
    Ok(f.design.and_then(|d| match subsystem {
        crate::subsystem::Subsystem::Yaw => d.typical_state_yaw,
        crate::subsystem::Subsystem::Lateral => d.typical_state_lateral,
    }))
}

impl DesignParams {
    /// Reads the semi-active design parameters from a vehicle file's text (see
    /// `plant-emulator/vehicles/README.md`); other sections are ignored.
    pub fn from_vehicle_toml(text: &str) -> Result<Self, DesignError> {
        Self::from_vehicle_toml_for(text, Setting::SemiActive)
    }

    /// Reads the design parameters of a setting from a vehicle file's text.
    pub fn from_vehicle_toml_for(text: &str, setting: Setting) -> Result<Self, DesignError> {
        let f: File = fileio::parse_toml(text).map_err(DesignError::Vehicle)?;
        let p = Self {
            mc: f.car_body.mass_kg,
            jcx: f.car_body.roll_inertia_kgm2,
            jcz: f.car_body.yaw_inertia_kgm2,
            k2y: 2.0 * f.secondary.lat_stiffness_per_spring_n_per_m,
            // The semi-active damper replaces the passive one: the design keeps only what it
            // gives at minimum current, the controller supplies the rest (docs/gains.md). An
            // active actuator leaves the passive damper in place.
            c2y: match setting {
                Setting::SemiActive => f
                    .secondary
                    .design_lat_damping_per_bogie_ns_per_m
                    .unwrap_or(f.secondary.lat_damping_per_bogie_ns_per_m),
                Setting::Active => f.secondary.lat_damping_per_bogie_ns_per_m,
            },
            k2z: 2.0 * f.secondary.vert_stiffness_per_spring_n_per_m,
            c2z: 2.0 * f.secondary.vert_damping_per_damper_ns_per_m,
            l: f.geometry.half_bogie_distance_m,
            h1: f.geometry.body_cg_above_secondary_spring_m,
            h2: f.geometry.body_cg_above_secondary_lat_damper_m,
            b2: f.geometry.secondary_spring_half_span_m,
            b3: f.geometry.secondary_vert_damper_half_span_m,
        };
        p.validate()?;
        Ok(p)
    }

    /// Reads a vehicle file (semi-active setting).
    pub fn from_vehicle_file(path: &std::path::Path) -> Result<Self, DesignError> {
        Self::from_vehicle_file_for(path, Setting::SemiActive)
    }

    /// Reads a vehicle file for a setting.
    pub fn from_vehicle_file_for(path: &std::path::Path, setting: Setting) -> Result<Self, DesignError> {
        let text = fileio::read_text(path, fileio::TEXT_MAX_BYTES)
            .map_err(|e| DesignError::Vehicle(format!("{}: {e}", path.display())))?;
        Self::from_vehicle_toml_for(&text, setting).map_err(|e| match e {
            DesignError::Vehicle(m) => DesignError::Vehicle(format!("{}: {m}", path.display())),
            other => other,
        })
    }

    /// Every parameter must be finite and positive.
    pub fn validate(&self) -> Result<(), DesignError> {
        for (name, v) in self.named() {
            if !(v.is_finite() && v > 0.0) {
                return Err(DesignError::BadParameter { name, value: v });
            }
        }
        Ok(())
    }

    fn named(&self) -> [(&'static str, f64); 12] {
        [
            ("Mc", self.mc),
            ("Jcx", self.jcx),
            ("Jcz", self.jcz),
            ("K2y", self.k2y),
            ("C2y", self.c2y),
            ("K2z", self.k2z),
            ("C2z", self.c2z),
            ("l", self.l),
            ("h1", self.h1),
            ("h2", self.h2),
            ("b2", self.b2),
            ("b3", self.b3),
        ]
    }

    /// FNV-1a 64 over the parameters' bit patterns: a gain file designed for other parameters
    /// is refused.
    pub fn fingerprint(&self) -> String {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for (name, v) in self.named() {
            for b in name.bytes().chain(v.to_bits().to_le_bytes()) {
                h ^= u64::from(b);
                h = h.wrapping_mul(0x0000_0100_0000_01B3);
            }
        }
        format!("fnv1a64:{h:016x}")
    }
}
