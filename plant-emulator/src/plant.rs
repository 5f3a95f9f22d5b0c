//! The plant in time: the full right-hand side (element by element, written independently of the
//! assembled linear model so each checks the other), the MR dampers, the track, and two
//! integrators ([`Integrator`]).
//!
//! - **Exponential** (the default): the linear part exactly (Φ at the step), the residual of the
//!   full right-hand side by ETDRK4 ([`crate::exponential`]); the MR dampers' internal states by
//!   L-stable ROS2 steps along the stroke, their size set by an error estimate
//!   ([`Damper::advance`]), the coil lag and the active actuator's loop solved
//!   exactly. One step per control period costs four right-hand sides and two track
//!   evaluations (the middle and the end; the start is the last step's end).
//! - **RK4** with sub-steps, the reference: classical RK4 at `substeps` per control period; with
//!   MR dampers more, to keep the Bouc–Wen variable's |λh| ≤ 1 (up to 64). The accuracy tests
//!   of both against the matrix exponential and against each other are in `tests/model.rs` and
//!   `tests/integrator.rs`.

use std::sync::Arc;

use crate::damper::{Damper, DamperState, StrokePath};
use crate::design_body::DesignBody;
use crate::exponential::{Discretised, Discretised2, N_RES};
use crate::model::{LinearModel, N_DOF, N_STATE, N_TRACK, dof, yaw_damper_velocity};
use crate::track::{Track, TrackKind};
use crate::vehicle::{ActuatorKind, Vehicle};
use crate::wheel_rail::{CreepLaw, flange_force_n, she_factor};

/// How the secondary lateral dampers behave.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LateralDampers {
    /// The passive C2y dampers of the vehicle file (the reference vehicle).
    Passive,
    /// The semi-active MR dampers, driven by current commands.
    SemiActive,
    /// Force actuators in parallel with the passive C2y dampers, through the vehicle file's
    /// `[actuator]` lag, force and rate limits, driven by force commands.
    Active,
    /// Force exactly as commanded, in parallel with the passive dampers (the paper's setting).
    Ideal,
}

impl LateralDampers {
    /// What the vehicle file's `[actuator] kind` installs.
    pub fn of_vehicle(v: &Vehicle) -> Self {
        match v.actuator.kind {
            ActuatorKind::MrDamper => Self::SemiActive,
            ActuatorKind::Active => Self::Active,
            ActuatorKind::Ideal => Self::Ideal,
        }
    }

    /// Whether the plant takes force commands ([`Plant::set_forces`]) rather than currents.
    pub fn is_force_commanded(self) -> bool {
        matches!(self, Self::Active | Self::Ideal)
    }
}

/// Which car body the plant runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BodyModel {
    /// The 17-DOF vehicle.
    #[default]
    Full,
    /// The paper's yaw and lateral/roll design models ([`DesignBody`]), driven by the bogie
    /// motion of the 17-DOF vehicle running passive on the same track.
    DesignModels,
}

/// How the plant advances a control period.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integrator {
    /// The exponential integrator, `substeps` steps per control period. The design-model body
    /// ([`BodyModel::DesignModels`]) is outside its discretised part: with it the plant runs
    /// RK4 at 4 sub-steps instead ([`PlantConfig::effective_integrator`]).
    Exponential {
        /// Steps per control period.
        substeps: usize,
    },
    /// The exponential integrator's second-order rule, ETD2RK ([`crate::exponential::Discretised2`]):
    /// half the right-hand sides, one damper update per step, for studies that can take its
    /// accuracy (stated per track in docs/plant.md). The design-model body runs RK4 instead,
    /// as with [`Integrator::Exponential`].
    Etd2 {
        /// Steps per control period.
        substeps: usize,
    },
    /// Classical RK4 at `substeps` per control period (more when the MR dampers are stiff).
    Rk4 {
        /// Sub-steps per control period, at least.
        substeps: usize,
    },
}

impl Integrator {
    /// What `PlantConfig::new` picks: the exponential integrator, one step per period, or two
    /// with Bingham dampers — whose smoothed sign is a 6 MN·s/m viscous element around v = 0,
    /// explicit in the residual (λ ≈ 2100 1/s on a bogie; at 1 ms the forces were 3.8 % off,
    /// at 0.5 ms 0.07 %, `tests/integrator.rs`).
    pub fn default_for(v: &Vehicle) -> Self {
        match v.mr_damper.model {
            crate::vehicle::DamperModelKind::BoucWen => Self::Exponential { substeps: 1 },
            crate::vehicle::DamperModelKind::Bingham => Self::Exponential { substeps: 2 },
        }
    }

    /// The reference: RK4 at 32 sub-steps (31 µs at 1 kHz).
    pub const REFERENCE: Self = Self::Rk4 { substeps: 32 };

    /// Steps (or sub-steps) per control period.
    pub fn substeps(self) -> usize {
        match self {
            Self::Exponential { substeps } | Self::Etd2 { substeps } | Self::Rk4 { substeps } => substeps.max(1),
        }
    }

    /// Whether this integrator may run `lateral` dampers of vehicle `v`: ETD2RK is refused
    /// with Bingham MR dampers, whose smoothed sign (a 6 MN·s/m viscous element around v = 0) is
    /// explicit in its residual: 10 % off at one step per millisecond and 4.6 % at two
    /// (`tests/integrator.rs`), where ETDRK4 at two is 0.1 %.
    pub fn check(self, v: &Vehicle, lateral: LateralDampers) -> Result<(), String> {
        let bingham =
            lateral == LateralDampers::SemiActive && v.mr_damper.model == crate::vehicle::DamperModelKind::Bingham;
        match self {
            Self::Etd2 { .. } if bingham => Err(format!(
                "integrator {self}: not with Bingham MR dampers (4.6-10 % off, docs/plant.md); use exponential:2"
            )),
            _ => Ok(()),
        }
    }

    /// Parses `exponential[:N]`, `etd2[:N]` or `rk4[:N]` (N steps per control period).
    pub fn parse(s: &str) -> Result<Self, String> {
        let (name, n) = match s.split_once(':') {
            Some((a, b)) => {
                let n: usize = b.parse().map_err(|_| format!("integrator `{s}`: steps `{b}` is not a whole number"))?;
                if n == 0 || n > 1024 {
                    return Err(format!("integrator `{s}`: steps must be 1 to 1024"));
                }
                (a, Some(n))
            }
            None => (s, None),
        };
        match name {
            "exponential" => Ok(Self::Exponential { substeps: n.unwrap_or(1) }),
            "etd2" => Ok(Self::Etd2 { substeps: n.unwrap_or(1) }),
            "rk4" => Ok(Self::Rk4 { substeps: n.unwrap_or(4) }),
            _ => Err(format!("integrator `{s}`: expected exponential[:N], etd2[:N] or rk4[:N]")),
        }
    }
}

impl std::fmt::Display for Integrator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Exponential { substeps } => write!(f, "exponential:{substeps}"),
            Self::Etd2 { substeps } => write!(f, "etd2:{substeps}"),
            Self::Rk4 { substeps } => write!(f, "rk4:{substeps}"),
        }
    }
}

/// Everything a plant run needs.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantConfig {
    /// Vehicle.
    pub vehicle: Vehicle,
    /// Track.
    pub track: TrackKind,
    /// Seed of the track (and, offset, of the sensors unless `sensor_seed` is set).
    pub seed: u64,
    /// Seed of the sensor noise alone (default: `seed`): the same track under another noise
    /// realisation, for an ensemble of runs of one case.
    pub sensor_seed: Option<u64>,
    /// Longest run the track must cover, s.
    pub duration_s: f64,
    /// Control (and sensor sampling) rate, Hz.
    pub rate_hz: f64,
    /// How a control period is advanced.
    pub integrator: Integrator,
    /// Damper behaviour.
    pub lateral: LateralDampers,
    /// Car body.
    pub body: BodyModel,
}

impl PlantConfig {
    /// Defaults: 1 kHz, [`Integrator::default_for`] the vehicle.
    pub fn new(vehicle: Vehicle, track: TrackKind, seed: u64, duration_s: f64, lateral: LateralDampers) -> Self {
        let integrator = Integrator::default_for(&vehicle);
        Self {
            vehicle,
            track,
            seed,
            sensor_seed: None,
            duration_s,
            rate_hz: 1000.0,
            integrator,
            lateral,
            body: BodyModel::Full,
        }
    }

    /// The integrator the plant runs: the configured one, except RK4 at 4 sub-steps for the
    /// design-model body (outside the exponential integrator's discretised part).
    pub fn effective_integrator(&self) -> Integrator {
        match (self.integrator, self.body) {
            (Integrator::Exponential { .. } | Integrator::Etd2 { .. }, BodyModel::DesignModels) => {
                Integrator::Rk4 { substeps: 4 }
            }
            (i, _) => i,
        }
    }
}

/// Number of MR damper states per damper (y, z, i_eff); an active actuator uses the first for
/// its force.
const N_DAMPER: usize = 3;
/// Offset of the yaw-damper pistons in the full state.
const PISTON: usize = 2 * N_DOF;
/// Offset of the design-model body states [x_Y (2), x_L (4)] in the full state.
const DESIGN: usize = N_STATE + 2 * N_DAMPER;
/// Full state: linear part, two dampers (or actuators), the design-model body.
pub const N_FULL: usize = DESIGN + 6;

/// Element-by-element model parameters (what the right-hand side needs).
#[derive(Debug, Clone)]
struct Elements {
    mass: [f64; N_DOF],
    x_bogie: [f64; 2],
    x_axle: [f64; 4],
    lags: [f64; 4],
    k2y: f64,
    c2y: f64,
    roll_k: f64,
    roll_c: f64,
    yaw_k: f64,
    h1: f64,
    h2: f64,
    hts: f64,
    htd: f64,
    htw: f64,
    kpy: f64,
    cpy: f64,
    kpyaw: f64,
    kproll: f64,
    cproll: f64,
    yd: [f64; 5],
    f11: f64,
    f22: f64,
    b: f64,
    r0: f64,
    lam: f64,
    kgy: f64,
    kgpsi: f64,
    speed: f64,
    /// Creep saturation: whether on, and μN per wheel.
    saturate: bool,
    mu_n: f64,
    flange_clearance: f64,
    rail_k: f64,
}

impl Elements {
    fn new(v: &Vehicle) -> Self {
        let lin = LinearModel::new(v, true);
        let mut mass = [0.0; N_DOF];
        mass.copy_from_slice(lin.mass.as_slice());
        let g = &v.geometry;
        let wr = &v.wheel_rail;
        Self {
            mass,
            x_bogie: lin.geometry.x_bogie,
            x_axle: lin.geometry.x_axle_in_bogie,
            lags: lin.geometry.axle_lag_m,
            k2y: 2.0 * v.secondary.lat_stiffness_per_spring_n_per_m,
            c2y: v.secondary.lat_damping_per_bogie_ns_per_m,
            roll_k: 2.0 * v.secondary.vert_stiffness_per_spring_n_per_m * g.secondary_spring_half_span_m.powi(2),
            roll_c: 2.0 * v.secondary.vert_damping_per_damper_ns_per_m * g.secondary_vert_damper_half_span_m.powi(2),
            yaw_k: 2.0 * v.secondary.long_stiffness_per_spring_n_per_m * g.secondary_spring_half_span_m.powi(2),
            h1: g.body_cg_above_secondary_spring_m,
            h2: g.body_cg_above_secondary_lat_damper_m,
            hts: g.bogie_cg_below_secondary_spring_m,
            htd: g.bogie_cg_below_secondary_lat_damper_m,
            htw: g.bogie_cg_above_wheelset_centre_m,
            kpy: 2.0 * v.primary.lat_stiffness_n_per_m,
            cpy: 2.0 * v.primary.lat_damping_ns_per_m,
            kpyaw: 2.0 * v.primary.long_stiffness_n_per_m * g.primary_spring_half_span_m.powi(2),
            kproll: 2.0 * v.primary.vert_stiffness_n_per_m * g.primary_spring_half_span_m.powi(2),
            cproll: 2.0 * v.primary.vert_damping_ns_per_m * g.primary_spring_half_span_m.powi(2),
            yd: lin.yaw_damper_params,
            f11: wr.creep_long_coefficient_n,
            f22: wr.creep_lat_coefficient_n,
            b: g.half_gauge_m,
            r0: wr.wheel_radius_m,
            lam: wr.equivalent_conicity,
            kgy: wr.axle_load_n * wr.equivalent_conicity / g.half_gauge_m,
            kgpsi: wr.axle_load_n * wr.equivalent_conicity * g.half_gauge_m,
            speed: v.operation.speed_m_per_s,
            saturate: wr.creep_law == CreepLaw::ShenHedrickElkins,
            mu_n: wr.friction_coefficient * 0.5 * wr.axle_load_n,
            flange_clearance: wr.flange_clearance_m,
            rail_k: wr.rail_lateral_stiffness_n_per_m,
        }
    }

    /// Yaw damper deflection at bogie i (the lever times body minus bogie yaw), m.
    fn yaw_deflection(&self, x: &[f64], i: usize) -> f64 {
        self.yd[4] * (x[dof::PSI_C] - x[dof::psi_t(i)])
    }

    /// Secondary lateral damper stroke and stroke velocity at bogie i (body minus bogie).
    fn damper_stroke(&self, q: &[f64], qd: &[f64], i: usize) -> (f64, f64) {
        use dof::*;
        let x = self.x_bogie[i];
        let s = q[Y_C] + x * q[PSI_C] - self.h2 * q[THETA_C] - q[y_t(i)] - self.htd * q[theta_t(i)];
        let v = qd[Y_C] + x * qd[PSI_C] - self.h2 * qd[THETA_C] - qd[y_t(i)] - self.htd * qd[theta_t(i)];
        (s, v)
    }

    /// The rails' lateral force and yaw moment on wheelset `j`: Kalker creep per wheel (the
    /// longitudinal creepage ±creep_x on the two wheels, the lateral creep_y on both), saturated
    /// to μN by one factor for both components (the two wheels' resultants are equal); the
    /// gravitational stiffness; the flange beyond the clearance.
    fn wheel_rail(&self, q: &[f64], qd: &[f64], r: &[f64; 20], j: usize) -> (f64, f64) {
        use dof::*;
        let v = self.speed;
        let (ya, dya, ddya) = (r[5 * j], r[5 * j + 1], r[5 * j + 2]);
        let yrel = q[y_w(j)] - ya;
        let creep_y = (qd[y_w(j)] - dya) / v - q[psi_w(j)];
        let creep_x = self.b * (qd[psi_w(j)] - ddya / v) / v + self.lam * yrel / self.r0;
        // The resultant as √(a² + b²), not `hypot`: creep forces (≤ 1e7 N) cannot overflow a
        // square, and libm's careful `hypot` was a twentieth of the plant's instructions.
        let (lin_x, lin_y) = (self.f11 * creep_x, self.f22 * creep_y);
        let eps = if self.saturate { she_factor((lin_x * lin_x + lin_y * lin_y).sqrt(), self.mu_n) } else { 1.0 };
        let fy = -2.0 * eps * self.f22 * creep_y - self.kgy * yrel
            + flange_force_n(yrel, self.flange_clearance, self.rail_k);
        let mz = -2.0 * eps * self.f11 * self.b * creep_x + self.kgpsi * q[psi_w(j)];
        (fy, mz)
    }

    /// Generalised forces of every element. `f_lat` are the lateral damper forces on the car
    /// body (+y); `p` the yaw damper pistons; `r` the track inputs. Returns the yaw-damper piston
    /// velocities too.
    fn forces(
        &self,
        q: &[f64],
        qd: &[f64],
        p: &[f64],
        r: &[f64; 20],
        f_lat: [f64; 2],
        out: &mut [f64; N_DOF],
    ) -> [f64; 2] {
        use dof::*;
        out.fill(0.0);
        let mut pdot = [0.0; 2];
        for i in 0..2 {
            let x = self.x_bogie[i];
            // Air springs, lateral: deflection body point (h1 below CG) minus bogie point (hts above).
            let d = q[Y_C] + x * q[PSI_C] - self.h1 * q[THETA_C] - q[y_t(i)] - self.hts * q[theta_t(i)];
            let f = -self.k2y * d; // on the body
            out[Y_C] += f;
            out[PSI_C] += x * f;
            out[THETA_C] -= self.h1 * f;
            out[y_t(i)] -= f;
            out[theta_t(i)] -= self.hts * f;
            // Lateral damper: given force on the body at h2 below the CG, reaction on the bogie
            // at htd above its CG.
            let fl = f_lat[i];
            out[Y_C] += fl;
            out[PSI_C] += x * fl;
            out[THETA_C] -= self.h2 * fl;
            out[y_t(i)] -= fl;
            out[theta_t(i)] -= self.htd * fl;
            // Roll springs and dampers.
            let m = -self.roll_k * (q[THETA_C] - q[theta_t(i)]) - self.roll_c * (qd[THETA_C] - qd[theta_t(i)]);
            out[THETA_C] += m;
            out[theta_t(i)] -= m;
            // Longitudinal air-spring stiffness in yaw.
            let m = -self.yaw_k * (q[PSI_C] - q[psi_t(i)]);
            out[PSI_C] += m;
            out[psi_t(i)] -= m;
            // Yaw dampers: Maxwell element, spring ks in series with the blow-off damper.
            let [ks, c1, fb, c2, lever] = self.yd;
            let dx = lever * (q[PSI_C] - q[psi_t(i)]);
            let fs = ks * (dx - p[i]);
            pdot[i] = yaw_damper_velocity(fs, c1, fb, c2);
            let m = -2.0 * lever * fs;
            out[PSI_C] += m;
            out[psi_t(i)] -= m;
        }
        for j in 0..4 {
            let i = j / 2;
            let xa = self.x_axle[j];
            let (phw, dphw) = (r[5 * j + 3], r[5 * j + 4]);
            // Primary lateral: wheelset minus the bogie point at the axle (htw below the bogie CG).
            let d = q[y_w(j)] - q[y_t(i)] - xa * q[psi_t(i)] + self.htw * q[theta_t(i)];
            let dd = qd[y_w(j)] - qd[y_t(i)] - xa * qd[psi_t(i)] + self.htw * qd[theta_t(i)];
            let f = -self.kpy * d - self.cpy * dd; // on the wheelset
            out[y_w(j)] += f;
            out[y_t(i)] -= f;
            out[psi_t(i)] -= xa * f;
            out[theta_t(i)] += self.htw * f;
            // Primary longitudinal: yaw coupling.
            let m = -self.kpyaw * (q[psi_w(j)] - q[psi_t(i)]);
            out[psi_w(j)] += m;
            out[psi_t(i)] -= m;
            // Primary vertical: bogie roll against the wheelset roll from cross-level.
            out[theta_t(i)] += -self.kproll * (q[theta_t(i)] - phw) - self.cproll * (qd[theta_t(i)] - dphw);
            let (fy, mz) = self.wheel_rail(q, qd, r, j);
            out[y_w(j)] += fy;
            out[psi_w(j)] += mz;
        }
        pdot
    }
}

/// The plant: state, dampers, track, integrator.
#[derive(Debug, Clone)]
pub struct Plant {
    el: Elements,
    cfg: PlantConfig,
    damper: Damper,
    /// Shared with the other runs on the same track ([`Track::shared`]); never changed.
    track: Arc<Track>,
    /// Full state [q, q̇, p, (y, z, i_eff) × 2].
    x: [f64; N_FULL],
    /// Derivative at the current state (for accelerations).
    xdot: [f64; N_FULL],
    /// The design-model car body, when it replaces the 17-DOF one.
    design: Option<DesignBody>,
    /// q, q̇, q̈ as seen from outside (the design-model body in place of the 17-DOF one).
    view: [f64; 3 * N_DOF],
    /// Commands of the following ticks: coil currents (A, after clamping) or forces (N).
    commands: [f64; 2],
    tick: u64,
    forces_n: [f64; 2],
    /// The exponential integrator's matrices, when it runs.
    etd: Option<Etd>,
    /// Its residual at the current state (valid unless `res_valid` is false).
    res: [f64; N_RES],
    res_valid: bool,
    /// ETD2RK: the yaw-damper regimes `res` was taken against.
    res_regimes: usize,
    /// The track inputs at the current time.
    r_now: [f64; N_TRACK],
    /// The first ROS2 step each MR damper tries in the next period (the error control's last
    /// suggestion; a period at first).
    ros2_tau: [f64; 2],
}

/// The exponential integrator's rule and its matrices.
#[derive(Debug, Clone)]
enum Etd {
    /// ETDRK4, the default.
    Four(Discretised),
    /// ETD2RK, one discretisation per regime of the two yaw dampers ([`yaw_regime`]).
    Two(Arc<[Discretised2; 9]>),
}

/// The regime pair index (3·front + rear) of both yaw dampers below their blow-off force.
const BOTH_BELOW_BLOWOFF: usize = 4;

/// A yaw damper's regime: 0 above the blow-off force pushing −, 1 below it, 2 above it +.
fn yaw_regime(yd: &[f64; 5], spring_force_n: f64) -> usize {
    if spring_force_n.abs() <= yd[2] {
        1
    } else if spring_force_n > 0.0 {
        2
    } else {
        0
    }
}

/// How many vehicle/speed/step combinations keep their ETD2RK matrices: as many as a study's
/// runs use at once, like the tracks it keeps.
const KEPT_MATRICES: usize = 4;

/// ETD2RK's discretisations, one per pair of yaw-damper regimes (index 3·front + rear): A with
/// each piston's row at its regime's damping (c1 below the blow-off force, c2 above it), so the
/// piston's own rate — 500 1/s above blow-off for the default vehicle, hλ = 0.5 — is in the
/// exact linear part and its residual is the constant ±f_b(1/c1 − 1/c2) within a regime.
///
/// Nine matrix exponentials are about 40 M instructions, a tenth of a 30 s run: they are shared
/// with the other runs of the process on the same vehicle and speed ([`crate::memo::Kept`],
/// keyed by the bits of A, the yaw-damper parameters and the step).
fn etd2_by_regime(a: &nalgebra::DMatrix<f64>, yd: &[f64; 5], step_s: f64) -> Arc<[Discretised2; 9]> {
    type Key = Vec<u64>;
    static KEPT: crate::memo::Kept<Key, Arc<[Discretised2; 9]>> = crate::memo::Kept::new();
    let key: Key = a.iter().chain(yd).chain([&step_s]).map(|v| v.to_bits()).collect();
    KEPT.get(key, KEPT_MATRICES, || Arc::new(etd2_matrices(a, yd, step_s)))
}

fn etd2_matrices(a: &nalgebra::DMatrix<f64>, yd: &[f64; 5], step_s: f64) -> [Discretised2; 9] {
    let (c1, c2) = (yd[1], yd[3]);
    std::array::from_fn(|k| {
        let mut a = a.clone();
        for (i, regime) in [k / 3, k % 3].into_iter().enumerate() {
            if regime != 1 {
                a.row_mut(PISTON + i).scale_mut(c1 / c2);
            }
        }
        Discretised2::new(&a, step_s)
    })
}

fn dof_slices(x: &[f64; N_FULL]) -> (&[f64], &[f64], &[f64]) {
    (&x[..N_DOF], &x[N_DOF..2 * N_DOF], &x[2 * N_DOF..N_STATE])
}

impl Plant {
    /// A plant at rest at the start of the track.
    pub fn new(cfg: PlantConfig) -> Self {
        let el = Elements::new(&cfg.vehicle);
        let length = cfg.vehicle.operation.speed_m_per_s * (cfg.duration_s + 1.0) + el.lags[3] + 10.0;
        let track = Track::shared(cfg.track, length, cfg.seed);
        let damper = Damper::new(&cfg.vehicle.mr_damper);
        let fs = cfg.vehicle.mr_damper.failsafe_current_a;
        // The linear part the residual is taken against: with the passive C2y in A wherever it
        // acts (passive, and beside the active and ideal actuators); the MR dampers replace it.
        // (A viscous part of the MR damper in A, 26 or 113 kN·s/m, was measured: no change in
        // accuracy.)
        let linear = || LinearModel::new(&cfg.vehicle, cfg.lateral != LateralDampers::SemiActive).state_space();
        let step_s = 1.0 / (cfg.rate_hz * cfg.effective_integrator().substeps() as f64);
        let etd = match cfg.effective_integrator() {
            Integrator::Exponential { .. } => Some(Etd::Four(Discretised::new(&linear().a, step_s))),
            Integrator::Etd2 { .. } => Some(Etd::Two(etd2_by_regime(&linear().a, &el.yd, step_s))),
            Integrator::Rk4 { .. } => None,
        };
        let mut p = Self {
            el,
            damper,
            track,
            x: [0.0; N_FULL],
            xdot: [0.0; N_FULL],
            design: (cfg.body == BodyModel::DesignModels).then(|| DesignBody::new(&cfg.vehicle)),
            view: [0.0; 3 * N_DOF],
            commands: if cfg.lateral.is_force_commanded() { [0.0; 2] } else { [fs; 2] },
            tick: 0,
            forces_n: [0.0; 2],
            etd,
            res: [0.0; N_RES],
            res_valid: false,
            res_regimes: BOTH_BELOW_BLOWOFF,
            r_now: [0.0; N_TRACK],
            ros2_tau: [f64::INFINITY; 2],
            cfg,
        };
        if p.cfg.lateral == LateralDampers::SemiActive {
            for i in 0..2 {
                p.x[N_STATE + N_DAMPER * i + 2] = fs;
            }
        }
        p.r_now = p.track_at(0.0);
        p.xdot = p.rhs_at(&p.x, &p.r_now).0;
        p.refresh_view();
        p
    }

    /// The outside view of q, q̇, q̈ after the state or its derivative changed.
    fn refresh_view(&mut self) {
        self.view = self.view_of(&self.x, Some(&self.xdot));
    }

    /// q, q̇ (and q̈ when `dx` is given) with the design-model body in place of the 17-DOF one.
    fn view_of(&self, x: &[f64; N_FULL], dx: Option<&[f64; N_FULL]>) -> [f64; 3 * N_DOF] {
        use dof::*;
        let mut v = [0.0; 3 * N_DOF];
        v[..2 * N_DOF].copy_from_slice(&x[..2 * N_DOF]);
        if let Some(dx) = dx {
            v[2 * N_DOF..].copy_from_slice(&dx[N_DOF..2 * N_DOF]);
        }
        if let Some(d) = &self.design {
            let (xy, xl) = (&x[DESIGN..DESIGN + 2], &x[DESIGN + 2..DESIGN + 6]);
            let (yt0, yt1) = (x[y_t(0)], x[y_t(1)]);
            v[Y_C] = xl[1] + 0.5 * (yt0 + yt1);
            v[PSI_C] = (xy[1] + 0.5 * (yt0 - yt1)) / d.l_m;
            v[THETA_C] = xl[3];
            v[N_DOF + Y_C] = xl[0];
            v[N_DOF + PSI_C] = xy[0] / d.l_m;
            v[N_DOF + THETA_C] = xl[2];
            if let Some(dx) = dx {
                v[2 * N_DOF + Y_C] = dx[DESIGN + 2];
                v[2 * N_DOF + PSI_C] = dx[DESIGN] / d.l_m;
                v[2 * N_DOF + THETA_C] = dx[DESIGN + 4];
            }
        }
        v
    }

    /// Configuration.
    pub fn config(&self) -> &PlantConfig {
        &self.cfg
    }

    /// The track.
    pub fn track(&self) -> &Track {
        &self.track
    }

    /// Time, s.
    pub fn time_s(&self) -> f64 {
        self.tick as f64 / self.cfg.rate_hz
    }

    /// Ticks done.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Generalised coordinates (the car body's from the design models in that mode).
    pub fn q(&self) -> &[f64] {
        &self.view[..N_DOF]
    }

    /// Generalised velocities.
    pub fn qd(&self) -> &[f64] {
        &self.view[N_DOF..2 * N_DOF]
    }

    /// Generalised accelerations at the current state.
    pub fn qdd(&self) -> &[f64] {
        &self.view[2 * N_DOF..]
    }

    /// Lateral damper forces on the car body, N.
    pub fn damper_forces_n(&self) -> [f64; 2] {
        self.forces_n
    }

    /// Effective coil currents (what a driver would measure), A; zero without MR dampers.
    pub fn damper_currents_a(&self) -> [f64; 2] {
        if self.cfg.lateral != LateralDampers::SemiActive {
            return [0.0; 2];
        }
        [self.x[N_STATE + 2], self.x[N_STATE + N_DAMPER + 2]]
    }

    /// Forces of the active (or ideal) actuators on the car body, N (what a driver would
    /// measure); zero for passive and MR dampers.
    pub fn actuator_forces_n(&self) -> [f64; 2] {
        match self.cfg.lateral {
            LateralDampers::Active => [self.x[N_STATE], self.x[N_STATE + N_DAMPER]],
            LateralDampers::Ideal => self.commands,
            LateralDampers::Passive | LateralDampers::SemiActive => [0.0; 2],
        }
    }

    /// Whether each active actuator is held back by its force or rate limit now.
    pub fn actuator_saturated(&self) -> [bool; 2] {
        if self.cfg.lateral != LateralDampers::Active {
            return [false; 2];
        }
        let a = &self.cfg.vehicle.actuator;
        [0, 1].map(|i| {
            let f = self.x[N_STATE + N_DAMPER * i];
            let (target, rate) = actuator_target_rate(a, f, self.commands[i]);
            target.abs() >= a.max_force_n || rate.abs() >= a.max_force_rate_n_per_s
        })
    }

    /// Each wheelset's lateral displacement relative to the track centreline, m (the flange
    /// meets the rail at the vehicle's `flange_clearance_m`), and its track-shift force ΣY, N:
    /// the lateral force the wheelset puts on the track (the opposite of the rails' force on
    /// it), what EN 14363's normal method measures. One track evaluation for both.
    pub fn wheelset_contact(&self) -> [WheelsetContact; 4] {
        let mut r = [0.0; 20];
        self.track.inputs(self.el.speed * self.time_s(), self.el.speed, &self.el.lags, &mut r);
        let (q, qd, _) = dof_slices(&self.x);
        [0, 1, 2, 3].map(|j| WheelsetContact {
            offset_m: q[dof::y_w(j)] - r[5 * j],
            track_shift_n: -self.el.wheel_rail(q, qd, &r, j).0,
        })
    }

    /// Lateral damper strokes and stroke velocities (body minus bogie), m and m/s.
    pub fn damper_strokes(&self) -> [(f64, f64); 2] {
        let (q, qd) = (self.q(), self.qd());
        [self.el.damper_stroke(q, qd, 0), self.el.damper_stroke(q, qd, 1)]
    }

    /// The right-hand side of the full model.
    pub fn rhs(&self, x: &[f64; N_FULL], t: f64) -> [f64; N_FULL] {
        self.rhs_with_forces(x, t).0
    }

    fn rhs_with_forces(&self, x: &[f64; N_FULL], t: f64) -> ([f64; N_FULL], [f64; 2]) {
        self.rhs_at(x, &self.track_at(t))
    }

    /// The track's 20 inputs at time `t`: the only way the right-hand side depends on time.
    fn track_at(&self, t: f64) -> [f64; 20] {
        let mut r = [0.0; 20];
        self.track.inputs(self.el.speed * t, self.el.speed, &self.el.lags, &mut r);
        r
    }

    /// The right-hand side and the lateral damper forces with the track inputs `r` given.
    fn rhs_at(&self, x: &[f64; N_FULL], r: &[f64; 20]) -> ([f64; N_FULL], [f64; 2]) {
        let (q, qd, p) = dof_slices(x);
        let mut dx = [0.0; N_FULL];
        let mut f_lat = [0.0; 2];
        // The dampers act on the body the plant shows: the design-model one in that mode.
        let view = if self.design.is_some() { Some(self.view_of(x, None)) } else { None };
        let (qb, qdb) = match &view {
            Some(v) => (&v[..N_DOF], &v[N_DOF..2 * N_DOF]),
            None => (q, qd),
        };
        for (i, fl) in f_lat.iter_mut().enumerate() {
            let (s, v) = self.el.damper_stroke(qb, qdb, i);
            match self.cfg.lateral {
                LateralDampers::Passive => *fl = -self.el.c2y * v,
                LateralDampers::SemiActive => {
                    let o = N_STATE + N_DAMPER * i;
                    let st = DamperState { y: x[o], z: x[o + 1], i_eff: x[o + 2] };
                    let rates = self.damper.rates(&st, s, v, self.commands[i]);
                    *fl = -rates.force_n;
                    dx[o] = rates.d.y;
                    dx[o + 1] = rates.d.z;
                    dx[o + 2] = rates.d.i_eff;
                }
                LateralDampers::Active => {
                    let o = N_STATE + N_DAMPER * i;
                    let (_, rate) = actuator_target_rate(&self.cfg.vehicle.actuator, x[o], self.commands[i]);
                    *fl = -self.el.c2y * v + x[o];
                    dx[o] = rate;
                }
                LateralDampers::Ideal => *fl = -self.el.c2y * v + self.commands[i],
            }
        }
        // The 17-DOF vehicle: its own dampers, or in design-model mode the passive ones (its
        // bogies' motion is then the design models' disturbance).
        let mut f_full = f_lat;
        if let Some(d) = &self.design {
            let mut u = [0.0; 2];
            for i in 0..2 {
                let (_, v_full) = self.el.damper_stroke(q, qd, i);
                f_full[i] = -self.el.c2y * v_full;
                // What acts beside the passive C2y the design models contain.
                u[i] = f_lat[i] + self.el.c2y * self.el.damper_stroke(qb, qdb, i).1;
            }
            let w = (0.5 * (qd[dof::y_t(0)] - qd[dof::y_t(1)]), 0.5 * (qd[dof::y_t(0)] + qd[dof::y_t(1)]));
            let mut xy = [0.0; 2];
            let mut xl = [0.0; 4];
            xy.copy_from_slice(&x[DESIGN..DESIGN + 2]);
            xl.copy_from_slice(&x[DESIGN + 2..DESIGN + 6]);
            let (dy, dl) = d.rates(&xy, &xl, w, u);
            dx[DESIGN..DESIGN + 2].copy_from_slice(&dy);
            dx[DESIGN + 2..DESIGN + 6].copy_from_slice(&dl);
        }
        let mut qf = [0.0; N_DOF];
        let pdot = self.el.forces(q, qd, p, r, f_full, &mut qf);
        for k in 0..N_DOF {
            dx[k] = qd[k];
            dx[N_DOF + k] = qf[k] / self.el.mass[k];
        }
        dx[2 * N_DOF] = pdot[0];
        dx[2 * N_DOF + 1] = pdot[1];
        (dx, f_lat)
    }

    /// Sets the damper current commands (A) for the following ticks; NaN means "none" and
    /// selects the fail-safe current. Ignored by force actuators.
    pub fn set_currents(&mut self, currents_a: [f64; 2]) {
        if !self.cfg.lateral.is_force_commanded() {
            self.commands = currents_a.map(|i| self.damper.clamp_current(i));
        }
    }

    /// Sets the actuator force commands (N, on the car body, +y) for the following ticks; a
    /// non-finite command means "none": zero force. Ignored by dampers.
    pub fn set_forces(&mut self, forces_n: [f64; 2]) {
        if self.cfg.lateral.is_force_commanded() {
            self.commands = forces_n.map(|f| if f.is_finite() { f } else { 0.0 });
            // The ideal actuator's force is the command itself, so it is in the residual.
            self.res_valid &= self.cfg.lateral != LateralDampers::Ideal;
        }
    }

    /// Currents being applied (after clamping); zero for force actuators.
    pub fn commanded_currents_a(&self) -> [f64; 2] {
        if self.cfg.lateral.is_force_commanded() { [0.0; 2] } else { self.commands }
    }

    /// Sub-steps for the next period: the configured number, more when the MR dampers are
    /// stiff. The Bouc–Wen evolutionary variable has ∂ż/∂z ≈ −2(γ+β)|ẋ − ẏ||z|, which at
    /// 0.25 m/s stroke velocity reaches 1e4 1/s — at RK4's stability limit for h = 0.25 ms — so
    /// the step is chosen to keep |λ|h ≤ 1.
    fn substeps(&self) -> usize {
        let base = self.cfg.effective_integrator().substeps();
        if self.cfg.lateral != LateralDampers::SemiActive {
            return base;
        }
        let p = self.damper.params();
        let mut lam: f64 = 0.0;
        for (i, (_, v)) in self.damper_strokes().iter().enumerate() {
            let z = self.x[N_STATE + N_DAMPER * i + 1].abs();
            // Allow for the velocity growing within the period: twice the present one.
            lam = lam.max(2.0 * (p.gamma_per_m2 + p.beta_per_m2) * 2.0 * v.abs() * z.max(1e-4) + p.a_coeff * 2.0);
        }
        let needed = (lam / self.cfg.rate_hz).ceil() as usize;
        needed.clamp(base, 64)
    }

    /// Advances one control period.
    pub fn step(&mut self) {
        let steps = self.cfg.effective_integrator().substeps();
        match self.etd.take() {
            Some(etd) => {
                match &etd {
                    Etd::Four(d) => self.step_exponential(d, steps),
                    Etd::Two(by_regime) => self.step_etd2(by_regime, steps),
                }
                self.etd = Some(etd);
            }
            None => self.step_rk4(),
        }
    }

    /// One control period of the exponential integrator ([`crate::exponential`]): ETDRK4 on
    /// the 36 linear states; the damper or actuator states advanced from the step's start to its
    /// middle along the first stage and to its end along the quadratic through the stages.
    fn step_exponential(&mut self, etd: &Discretised, steps: usize) {
        let h = etd.h_s;
        let t0 = self.time_s();
        for k in 0..steps {
            let t = t0 + k as f64 * h;
            if !self.res_valid {
                let f = self.rhs_at(&self.x, &self.r_now).0;
                etd.residual(&self.x, &f, &mut self.res);
            }
            let nx = self.res;
            let (r_half, r_end) = (self.track_at(t + h / 2.0), self.track_at(t + h));
            let mut free = [0.0; N_STATE];
            etd.half_free(&self.x, &mut free);
            // a: the middle with the start's residual; its damper states from the start along
            // the straight path.
            let mut a = self.x;
            etd.half_forced(&free, &nx, &mut a);
            // (Both damper updates start from the step's start, so both try the last step's
            // suggestion; the whole step's suggestion is kept for the next one.)
            self.advance_internal(&self.x, &mut a, None, h / 2.0);
            let na = self.residual_at(etd, &a, &r_half);
            // b: the middle again with a's residual, the same damper states.
            let mut b = a;
            etd.half_forced(&free, &na, &mut b);
            let nb = self.residual_at(etd, &b, &r_half);
            // c: the end from a, with 2Nb − Nx; damper states over the whole step along the
            // quadratic through the start, b and c.
            let mut c = self.x;
            etd.half_free(&a, &mut free);
            let mut n2 = [0.0; N_RES];
            for ((o, b), x) in n2.iter_mut().zip(&nb).zip(&nx) {
                *o = 2.0 * b - x;
            }
            etd.half_forced(&free, &n2, &mut c);
            let taus = self.advance_internal(&self.x, &mut c, Some(&b), h);
            let nc = self.residual_at(etd, &c, &r_end);
            let mut nab = na;
            for (o, b) in nab.iter_mut().zip(&nb) {
                *o += b;
            }
            let mut x1 = c;
            etd.full(&self.x, &nx, &nab, &nc, &mut x1);
            self.end_step(x1, taus, r_end, |x, f, n| etd.residual(x, f, n));
        }
        self.tick += 1;
        self.refresh_view();
    }

    /// An exponential step's end: the new state, and there the residual (the next step's start,
    /// by the rule's own `residual`), the derivative and the damper forces the outside sees.
    fn end_step(
        &mut self,
        x1: [f64; N_FULL],
        taus: [f64; 2],
        r_end: [f64; N_TRACK],
        residual: impl Fn(&[f64], &[f64], &mut [f64; N_RES]),
    ) {
        self.x = x1;
        self.ros2_tau = taus;
        self.r_now = r_end;
        let (f, forces) = self.rhs_at(&self.x, &r_end);
        residual(&self.x, &f, &mut self.res);
        self.res_valid = true;
        self.xdot = f;
        self.forces_n = forces;
    }

    /// One control period of ETD2RK ([`Discretised2`]): the predictor at the step's end, the
    /// damper or actuator states advanced once along the straight path to it, the corrector
    /// from the residual there. The damper path misses the corrector's O(h²) change of the
    /// stroke velocity, which moves the damper states by O(h³): second order is kept.
    fn step_etd2(&mut self, by_regime: &[Discretised2; 9], steps: usize) {
        let h = by_regime[0].h_s;
        let t0 = self.time_s();
        for k in 0..steps {
            let t = t0 + k as f64 * h;
            let [front, rear] = [0, 1].map(|i| {
                let force = self.el.yd[0] * (self.el.yaw_deflection(&self.x, i) - self.x[PISTON + i]);
                yaw_regime(&self.el.yd, force)
            });
            let regimes = 3 * front + rear;
            let etd = &by_regime[regimes];
            if !self.res_valid {
                let f = self.rhs_at(&self.x, &self.r_now).0;
                etd.residual(&self.x, &f, &mut self.res);
            } else if self.res_regimes != regimes {
                // Taken against the step before's regimes: the same right-hand side (`xdot`, its
                // residual rows do not depend on the commands) against this step's A.
                etd.residual(&self.x, &self.xdot, &mut self.res);
            }
            let nx = self.res;
            let r_end = self.track_at(t + h);
            let mut x1 = self.x;
            etd.predict(&self.x, &nx, &mut x1);
            let taus = self.advance_internal(&self.x, &mut x1, None, h);
            let f = self.rhs_at(&x1, &r_end).0;
            let mut dn = [0.0; N_RES];
            etd.residual(&x1, &f, &mut dn);
            for (d, x) in dn.iter_mut().zip(&nx) {
                *d -= x;
            }
            etd.correct(&dn, &mut x1);
            let curvature = self.track_curvature(&x1, [&self.r_now, &self.track_at(t + h / 2.0), &r_end]);
            etd.correct_track(&curvature, &mut x1);
            self.res_regimes = regimes;
            self.end_step(x1, taus, r_end, |x, f, n| etd.residual(x, f, n));
        }
        self.tick += 1;
        self.refresh_view();
    }

    /// The curvature g(r₀) − 2g(r½) + g(r₁) of the track forcing over a step, at the state `x`
    /// (residual rows): the wheel–rail forces with their creep saturation and flange, and the
    /// primary vertical elements' cross-level terms — every place the track inputs enter.
    fn track_curvature(&self, x: &[f64; N_FULL], r: [&[f64; N_TRACK]; 3]) -> [f64; N_RES] {
        use dof::*;
        let (q, qd, _) = dof_slices(x);
        let mut c = [0.0; N_RES];
        for j in 0..4 {
            let f = r.map(|r| self.el.wheel_rail(q, qd, r, j));
            c[y_w(j)] = (f[0].0 - 2.0 * f[1].0 + f[2].0) / self.el.mass[y_w(j)];
            c[psi_w(j)] = (f[0].1 - 2.0 * f[1].1 + f[2].1) / self.el.mass[psi_w(j)];
            let i = j / 2;
            let roll = r.map(|r| self.el.kproll * r[5 * j + 3] + self.el.cproll * r[5 * j + 4]);
            c[theta_t(i)] += (roll[0] - 2.0 * roll[1] + roll[2]) / self.el.mass[theta_t(i)];
        }
        c
    }

    fn residual_at(&self, etd: &Discretised, x: &[f64; N_FULL], r: &[f64; N_TRACK]) -> [f64; N_RES] {
        let f = self.rhs_at(x, r).0;
        let mut n = [0.0; N_RES];
        etd.residual(x, &f, &mut n);
        n
    }

    /// Advances the dampers' and actuators' own states from `x0` over `h` into `end` (whose
    /// linear part is already at the end of the step), the commands held: along the straight
    /// path from `x0` to `end`, or the quadratic through `mid` when given. Returns the MR
    /// dampers' suggested first ROS2 steps for a next call.
    fn advance_internal(
        &self,
        x0: &[f64; N_FULL],
        end: &mut [f64; N_FULL],
        mid: Option<&[f64; N_FULL]>,
        h: f64,
    ) -> [f64; 2] {
        let mut taus = self.ros2_tau;
        match self.cfg.lateral {
            LateralDampers::SemiActive => {
                let (q0, qd0, _) = dof_slices(x0);
                let mut next = [DamperState::default(); 2];
                for (i, n) in next.iter_mut().enumerate() {
                    let (s0, v0) = self.el.damper_stroke(q0, qd0, i);
                    let (q1, qd1, _) = dof_slices(end);
                    let (s1, v1) = self.el.damper_stroke(q1, qd1, i);
                    let mut path = StrokePath::linear((s0, s1), (v0, v1));
                    if let Some(m) = mid {
                        let (qm, qdm, _) = dof_slices(m);
                        let (sm, vm) = self.el.damper_stroke(qm, qdm, i);
                        path.x[1] = sm;
                        path.v[1] = vm;
                    }
                    let o = N_STATE + N_DAMPER * i;
                    let st = DamperState { y: x0[o], z: x0[o + 1], i_eff: x0[o + 2] };
                    let (state, _, tau) = self.damper.advance(&st, &path, self.commands[i], h, self.ros2_tau[i]);
                    *n = state;
                    taus[i] = tau;
                }
                for (i, n) in next.iter().enumerate() {
                    let o = N_STATE + N_DAMPER * i;
                    end[o] = n.y;
                    end[o + 1] = n.z;
                    end[o + 2] = n.i_eff;
                }
            }
            LateralDampers::Active => {
                for i in 0..2 {
                    let o = N_STATE + N_DAMPER * i;
                    end[o] = actuator_advance(&self.cfg.vehicle.actuator, x0[o], self.commands[i], h);
                }
            }
            LateralDampers::Passive | LateralDampers::Ideal => {}
        }
        taus
    }

    /// One control period of RK4 with sub-steps.
    fn step_rk4(&mut self) {
        let substeps = self.substeps();
        let h = 1.0 / (self.cfg.rate_hz * substeps as f64);
        let t0 = self.time_s();
        for k in 0..substeps {
            let t = t0 + k as f64 * h;
            // The two mid-step stages share their time, so their track inputs (a third of the
            // plant's work, measured by callgrind) are computed once.
            let r_mid = self.track_at(t + h / 2.0);
            let k1 = self.rhs(&self.x, t);
            let x2 = axpy(&self.x, &k1, h / 2.0);
            let k2 = self.rhs_at(&x2, &r_mid).0;
            let x3 = axpy(&self.x, &k2, h / 2.0);
            let k3 = self.rhs_at(&x3, &r_mid).0;
            let x4 = axpy(&self.x, &k3, h);
            let k4 = self.rhs(&x4, t + h);
            for i in 0..N_FULL {
                self.x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        self.tick += 1;
        self.r_now = self.track_at(self.time_s());
        let (dx, f) = self.rhs_at(&self.x, &self.r_now);
        self.xdot = dx;
        self.forces_n = f;
        self.refresh_view();
    }

    /// Sets the state (tests: free decay from a displaced position), with the yaw-damper
    /// pistons at rest (no initial yaw-damper force).
    pub fn set_state(&mut self, q: &[f64], qd: &[f64]) {
        self.x[..N_DOF].copy_from_slice(q);
        self.x[N_DOF..2 * N_DOF].copy_from_slice(qd);
        for i in 0..2 {
            self.x[2 * N_DOF + i] = self.el.yd[4] * (q[dof::PSI_C] - q[dof::psi_t(i)]);
        }
        if let Some(d) = &self.design {
            use dof::*;
            let l = d.l_m;
            self.x[DESIGN] = l * qd[PSI_C];
            self.x[DESIGN + 1] = l * q[PSI_C] - 0.5 * (q[y_t(0)] - q[y_t(1)]);
            self.x[DESIGN + 2] = qd[Y_C];
            self.x[DESIGN + 3] = q[Y_C] - 0.5 * (q[y_t(0)] + q[y_t(1)]);
            self.x[DESIGN + 4] = qd[THETA_C];
            self.x[DESIGN + 5] = q[THETA_C];
        }
        self.r_now = self.track_at(self.time_s());
        self.xdot = self.rhs_at(&self.x, &self.r_now).0;
        self.res_valid = false;
        self.ros2_tau = [f64::INFINITY; 2];
        self.refresh_view();
    }

    /// The design-model states, true values: x_Y = [ẏ_Yc, Δy_Y], x_L = [ẏc, Δy_L, θ̇c, θc].
    pub fn design_states(&self) -> ([f64; 2], [f64; 4]) {
        use dof::*;
        let (q, qd) = (self.q(), self.qd());
        let l = self.el.x_bogie[0];
        let x_y = [l * qd[PSI_C], l * q[PSI_C] - 0.5 * (q[y_t(0)] - q[y_t(1)])];
        let x_l = [qd[Y_C], q[Y_C] - 0.5 * (q[y_t(0)] + q[y_t(1)]), qd[THETA_C], q[THETA_C]];
        (x_y, x_l)
    }

    /// The track-side disturbances of the design models: w_Y = ẏ_Yt, w_L = ẏ_Lt.
    pub fn design_disturbances(&self) -> (f64, f64) {
        let qd = self.qd();
        (0.5 * (qd[dof::y_t(0)] - qd[dof::y_t(1)]), 0.5 * (qd[dof::y_t(0)] + qd[dof::y_t(1)]))
    }

    /// Car-body lateral acceleration at the CG and above each bogie (kinematic, inertial frame),
    /// yaw and roll angular accelerations.
    pub fn body_accelerations(&self) -> BodyAccel {
        use dof::*;
        let a = self.qdd();
        let l = self.el.x_bogie[0];
        BodyAccel {
            lateral_mps2: a[Y_C],
            front_mps2: a[Y_C] + l * a[PSI_C],
            rear_mps2: a[Y_C] - l * a[PSI_C],
            yaw_radps2: a[PSI_C],
            roll_radps2: a[THETA_C],
        }
    }
}

/// One wheelset against the track ([`Plant::wheelset_contact`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelsetContact {
    /// Lateral displacement relative to the track centreline, m.
    pub offset_m: f64,
    /// Track-shift force ΣY on the track, N.
    pub track_shift_n: f64,
}

/// Car-body accelerations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyAccel {
    /// Lateral at the CG, m/s².
    pub lateral_mps2: f64,
    /// Lateral above the front bogie, m/s².
    pub front_mps2: f64,
    /// Lateral above the rear bogie, m/s².
    pub rear_mps2: f64,
    /// Yaw, rad/s².
    pub yaw_radps2: f64,
    /// Roll, rad/s².
    pub roll_radps2: f64,
}

/// The active actuator's force loop: the command limited to ±max force, and the force rate of
/// a first-order lag towards it, limited to ±max rate.
fn actuator_target_rate(a: &crate::vehicle::Actuator, force_n: f64, command_n: f64) -> (f64, f64) {
    let target = command_n.clamp(-a.max_force_n, a.max_force_n);
    let rate = std::f64::consts::TAU * a.bandwidth_hz * (target - force_n);
    (target, rate.clamp(-a.max_force_rate_n_per_s, a.max_force_rate_n_per_s))
}

/// The active actuator's force after `h` from `force_n`, the command held: the rate-limited
/// first-order lag of [`actuator_target_rate`] solved exactly (a ramp at the rate limit while
/// the lag would be faster, then the exponential approach).
fn actuator_advance(a: &crate::vehicle::Actuator, force_n: f64, command_n: f64, h: f64) -> f64 {
    let (target, _) = actuator_target_rate(a, force_n, command_n);
    let w = std::f64::consts::TAU * a.bandwidth_hz;
    let gap = target - force_n;
    let rate = a.max_force_rate_n_per_s;
    // The lag's own rate w·|gap| exceeds the limit until |gap| = rate / w.
    let knee = rate / w;
    let mut t = h;
    let mut f = force_n;
    if gap.abs() > knee {
        let ramp_s = (gap.abs() - knee) / rate;
        if ramp_s >= t {
            return f + gap.signum() * rate * t;
        }
        f = target - gap.signum() * knee;
        t -= ramp_s;
    }
    target + (f - target) * (-w * t).exp()
}

fn axpy(x: &[f64; N_FULL], d: &[f64; N_FULL], h: f64) -> [f64; N_FULL] {
    let mut o = *x;
    for i in 0..N_FULL {
        o[i] += h * d[i];
    }
    o
}

/// Car-body accelerations from the full model's element forces with the bogies' lateral motion
/// imposed (bogie roll and yaw zero) — what the paper's equations (6)–(8) describe, for the test
/// that reproduces them. The paper's car body has no longitudinal secondary stiffness and no yaw
/// dampers: `paper_elements_only` removes the first (the yaw dampers are held force-free).
pub fn body_accel_with_imposed_bogies(
    v: &Vehicle,
    body_q: [f64; 3],
    body_qd: [f64; 3],
    bogie_y: [f64; 2],
    bogie_yd: [f64; 2],
    u: [f64; 2],
    paper_elements_only: bool,
) -> [f64; 3] {
    use dof::*;
    let mut el = Elements::new(v);
    if paper_elements_only {
        el.yaw_k = 0.0;
    }
    let mut q = [0.0; N_DOF];
    let mut qd = [0.0; N_DOF];
    q[..3].copy_from_slice(&body_q);
    qd[..3].copy_from_slice(&body_qd);
    for i in 0..2 {
        q[y_t(i)] = bogie_y[i];
        qd[y_t(i)] = bogie_yd[i];
    }
    // The paper's lateral force on the body is the passive damper plus the actuator force u.
    let mut f = [0.0; 2];
    for (i, fi) in f.iter_mut().enumerate() {
        let (_, vel) = el.damper_stroke(&q, &qd, i);
        *fi = -el.c2y * vel + u[i];
    }
    let mut out = [0.0; N_DOF];
    // With the yaw-damper pistons following the body (no yaw damper force: p = Δx).
    let p = [el.yd[4] * q[PSI_C], el.yd[4] * q[PSI_C]];
    el.forces(&q, &qd, &p, &[0.0; 20], f, &mut out);
    [out[Y_C] / el.mass[Y_C], out[PSI_C] / el.mass[PSI_C], out[THETA_C] / el.mass[THETA_C]]
}
