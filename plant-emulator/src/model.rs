//! The 17-DOF lateral multi-body model of one car (equations and sign conventions in
//! `docs/plant.md`).
//!
//! Degrees of freedom: car body lateral y_c, yaw ψ_c, roll θ_c; bogie frames i = 1, 2 (front,
//! rear) lateral, yaw, roll; wheelsets j = 1..4 (front to rear) lateral and yaw. Conventions:
//! x forward, y lateral; yaw ψ > 0 moves points ahead of the CG toward +y; roll θ > 0 moves points
//! above the CG toward +y (so a point a depth h below the CG moves by −hθ, as in the paper).
//!
//! Every suspension element is a *connection vector* c over the DOFs: its deflection is c·q, its
//! force k·c·q (+ damping c_d·c·q̇) acts back on the DOFs through c (virtual work). Wheel–rail
//! forces are linear Kalker creep with gravitational stiffness — the small-creep limit of the
//! plant's saturating creep and flange contact (`wheel_rail`). The semi-active lateral dampers
//! enter as external forces; the yaw dampers are Maxwell elements with an internal state and a
//! blow-off (the only nonlinearity of this part).

use nalgebra::{DMatrix, DVector};

use crate::vehicle::Vehicle;

/// Number of mechanical degrees of freedom.
pub const N_DOF: usize = 17;
/// Internal states: one yaw-damper piston displacement per bogie.
pub const N_YAW_DAMPER: usize = 2;
/// Linear-part state dimension: [q, q̇, p].
pub const N_STATE: usize = 2 * N_DOF + N_YAW_DAMPER;
/// Track inputs per wheelset: alignment y_a, ẏ_a, ÿ_a; wheelset roll φ_w (cross-level / 2b), φ̇_w.
pub const N_TRACK_PER_AXLE: usize = 5;
/// All track inputs.
pub const N_TRACK: usize = 4 * N_TRACK_PER_AXLE;

/// DOF indices.
pub mod dof {
    /// Car body lateral displacement, m.
    pub const Y_C: usize = 0;
    /// Car body yaw, rad.
    pub const PSI_C: usize = 1;
    /// Car body roll, rad.
    pub const THETA_C: usize = 2;
    /// Bogie `i` (0 front, 1 rear) lateral displacement.
    pub const fn y_t(i: usize) -> usize {
        3 + 3 * i
    }
    /// Bogie `i` yaw.
    pub const fn psi_t(i: usize) -> usize {
        4 + 3 * i
    }
    /// Bogie `i` roll.
    pub const fn theta_t(i: usize) -> usize {
        5 + 3 * i
    }
    /// Wheelset `j` (0..4, front to rear) lateral displacement.
    pub const fn y_w(j: usize) -> usize {
        9 + 2 * j
    }
    /// Wheelset `j` yaw.
    pub const fn psi_w(j: usize) -> usize {
        10 + 2 * j
    }
}

/// Geometry and lumped coefficients derived from the vehicle file.
#[derive(Debug, Clone, PartialEq)]
pub struct Geometry {
    /// Longitudinal position of bogie centres from the car-body CG: [+l, −l].
    pub x_bogie: [f64; 2],
    /// Longitudinal position of each wheelset from its bogie centre: [+a, −a, +a, −a].
    pub x_axle_in_bogie: [f64; 4],
    /// Distance of each wheelset behind the leading one: [0, 2a, 2l, 2l + 2a].
    pub axle_lag_m: [f64; 4],
}

/// The linear part of the model: M q̈ = −K q − C q̇ + Y p + G r + S f, ṗ = (ks/c)(Δx − p).
#[derive(Debug, Clone)]
pub struct LinearModel {
    /// Mass matrix (diagonal).
    pub mass: DVector<f64>,
    /// Stiffness.
    pub k: DMatrix<f64>,
    /// Damping (without the semi-active lateral dampers unless `passive_lateral`).
    pub c: DMatrix<f64>,
    /// Track input matrix (generalised forces per track input).
    pub g: DMatrix<f64>,
    /// Connection vectors of the two secondary lateral dampers (columns): stroke = sᵀq, and a
    /// damper force f on the car body (+y) enters as S f.
    pub s: DMatrix<f64>,
    /// Yaw damper connection: relative longitudinal displacement of bogie i's damper = yᵢᵀ q.
    pub yaw_damper: DMatrix<f64>,
    /// Yaw damper: series stiffness, low-speed damping, blow-off force, damping above blow-off,
    /// lever (half span).
    pub yaw_damper_params: [f64; 5],
    /// Speed the creep terms were built for, m/s.
    pub speed_m_per_s: f64,
    /// Geometry.
    pub geometry: Geometry,
}

fn e(i: usize) -> DVector<f64> {
    let mut v = DVector::zeros(N_DOF);
    v[i] = 1.0;
    v
}

/// The stiffness, damping and input matrices of [`LinearModel`] while they are assembled.
struct Assembly {
    k: DMatrix<f64>,
    c: DMatrix<f64>,
    g: DMatrix<f64>,
    s: DMatrix<f64>,
    yd: DMatrix<f64>,
}

/// `m += cv·cvᵀ·coef`: one spring or damper acting along the displacement `cv`.
fn add(m: &mut DMatrix<f64>, cv: &DVector<f64>, coef: f64) {
    *m += cv * cv.transpose() * coef;
}

impl Assembly {
    /// The secondary suspension of both bogies: lateral springs and dampers, roll (air springs,
    /// vertical dampers), yaw (longitudinal air-spring stiffness, yaw dampers).
    fn secondary(&mut self, v: &Vehicle, geometry: &Geometry, passive_lateral: bool) {
        use dof::*;
        let (g, sec) = (&v.geometry, &v.secondary);
        let h1 = g.body_cg_above_secondary_spring_m;
        let h2 = g.body_cg_above_secondary_lat_damper_m;
        let hts = g.bogie_cg_below_secondary_spring_m;
        let htd = g.bogie_cg_below_secondary_lat_damper_m;
        let (b2, b3, byd) =
            (g.secondary_spring_half_span_m, g.secondary_vert_damper_half_span_m, g.yaw_damper_half_span_m);
        for i in 0..2 {
            let xi = geometry.x_bogie[i];
            // Secondary lateral springs (both of the bogie: K2y) between the points h1 below the
            // body CG and hts above the bogie CG.
            let lat = e(Y_C) + e(PSI_C) * xi - e(THETA_C) * h1 - e(y_t(i)) - e(theta_t(i)) * hts;
            add(&mut self.k, &lat, 2.0 * sec.lat_stiffness_per_spring_n_per_m);
            // Secondary lateral damper: h2 below the body CG, htd above the bogie CG.
            let dmp = e(Y_C) + e(PSI_C) * xi - e(THETA_C) * h2 - e(y_t(i)) - e(theta_t(i)) * htd;
            if passive_lateral {
                add(&mut self.c, &dmp, sec.lat_damping_per_bogie_ns_per_m);
            }
            self.s.set_column(i, &dmp);
            // Roll: air springs at ±b2, vertical dampers at ±b3.
            let roll = e(THETA_C) - e(theta_t(i));
            add(&mut self.k, &roll, 2.0 * sec.vert_stiffness_per_spring_n_per_m * b2 * b2);
            add(&mut self.c, &roll, 2.0 * sec.vert_damping_per_damper_ns_per_m * b3 * b3);
            // Yaw: longitudinal air-spring stiffness at ±b2.
            let yaw = e(PSI_C) - e(psi_t(i));
            add(&mut self.k, &yaw, 2.0 * sec.long_stiffness_per_spring_n_per_m * b2 * b2);
            // Yaw dampers (longitudinal, at ±byd): relative displacement byd·(ψc − ψt).
            self.yd.set_column(i, &(&yaw * byd));
        }
    }

    /// The primary suspension of the four wheelsets and their wheel–rail contact at `speed`.
    fn primary_and_contact(&mut self, v: &Vehicle, geometry: &Geometry, speed: f64) {
        use dof::*;
        let (g, pri, vs, wr) = (&v.geometry, &v.primary, speed, &v.wheel_rail);
        let bp = g.primary_spring_half_span_m;
        let htw = g.bogie_cg_above_wheelset_centre_m;
        let (b, r0, lam) = (g.half_gauge_m, wr.wheel_radius_m, wr.equivalent_conicity);
        let (f11, f22, w) = (wr.creep_long_coefficient_n, wr.creep_lat_coefficient_n, wr.axle_load_n);
        // Gravitational stiffness of a conical wheelset (classical linearisation): lateral
        // restoring W·λ/b, yaw destabilising W·λ·b.
        let k_gy = w * lam / b;
        let k_gpsi = w * lam * b;
        for j in 0..4 {
            let i = j / 2;
            let xa = geometry.x_axle_in_bogie[j];
            // Primary lateral (two axle boxes): wheelset minus the bogie point at the axle, htw
            // below the bogie CG.
            let lat = e(y_w(j)) - e(y_t(i)) - e(psi_t(i)) * xa + e(theta_t(i)) * htw;
            add(&mut self.k, &lat, 2.0 * pri.lat_stiffness_n_per_m);
            add(&mut self.c, &lat, 2.0 * pri.lat_damping_ns_per_m);
            // Primary longitudinal at ±bp: yaw coupling wheelset–bogie.
            let yaw = e(psi_w(j)) - e(psi_t(i));
            add(&mut self.k, &yaw, 2.0 * pri.long_stiffness_n_per_m * bp * bp);
            // Primary vertical at ±bp: bogie roll against the wheelset roll the track imposes.
            let kr = 2.0 * pri.vert_stiffness_n_per_m * bp * bp;
            let cr = 2.0 * pri.vert_damping_ns_per_m * bp * bp;
            self.k[(theta_t(i), theta_t(i))] += kr;
            self.c[(theta_t(i), theta_t(i))] += cr;
            let col = N_TRACK_PER_AXLE * j;
            self.g[(theta_t(i), col + 3)] += kr;
            self.g[(theta_t(i), col + 4)] += cr;
            // Wheel–rail: lateral creep 2f22·((ẏw − ẏa)/V − ψw), gravitational W·λ/b·(yw − ya);
            // longitudinal creep moment 2f11·b·(b(ψ̇w − ÿa/V)/V + λ(yw − ya)/r0), yaw W·λ·b·ψw.
            let (yw, pw) = (y_w(j), psi_w(j));
            self.c[(yw, yw)] += 2.0 * f22 / vs;
            self.k[(yw, pw)] += -2.0 * f22;
            self.k[(yw, yw)] += k_gy;
            self.g[(yw, col)] += k_gy;
            self.g[(yw, col + 1)] += 2.0 * f22 / vs;
            self.c[(pw, pw)] += 2.0 * f11 * b * b / vs;
            self.k[(pw, yw)] += 2.0 * f11 * b * lam / r0;
            self.k[(pw, pw)] += -k_gpsi;
            self.g[(pw, col)] += 2.0 * f11 * b * lam / r0;
            self.g[(pw, col + 2)] += 2.0 * f11 * b * b / (vs * vs);
        }
    }
}

impl LinearModel {
    /// Assembles the model at the vehicle's speed. With `passive_lateral`, the two secondary
    /// lateral dampers are the passive C2y dampers (for eigen-analysis and passive runs);
    /// otherwise they are left out of C and act through S as external forces.
    pub fn new(v: &Vehicle, passive_lateral: bool) -> Self {
        Self::at_speed(v, v.operation.speed_m_per_s, passive_lateral)
    }

    /// As [`LinearModel::new`] at another speed (for the critical-speed search).
    pub fn at_speed(v: &Vehicle, speed: f64, passive_lateral: bool) -> Self {
        let g = &v.geometry;
        let (l, a) = (g.half_bogie_distance_m, g.half_wheelbase_m);
        let geometry = Geometry {
            x_bogie: [l, -l],
            x_axle_in_bogie: [a, -a, a, -a],
            axle_lag_m: [0.0, 2.0 * a, 2.0 * l, 2.0 * l + 2.0 * a],
        };
        let mass = DVector::from_vec({
            let mut m = vec![v.car_body.mass_kg, v.car_body.yaw_inertia_kgm2, v.car_body.roll_inertia_kgm2];
            for _ in 0..2 {
                m.extend([v.bogie.mass_kg, v.bogie.yaw_inertia_kgm2, v.bogie.roll_inertia_kgm2]);
            }
            for _ in 0..4 {
                m.extend([v.wheelset.mass_kg, v.wheelset.yaw_inertia_kgm2]);
            }
            m
        });
        let mut m = Assembly {
            k: DMatrix::zeros(N_DOF, N_DOF),
            c: DMatrix::zeros(N_DOF, N_DOF),
            g: DMatrix::zeros(N_DOF, N_TRACK),
            s: DMatrix::zeros(N_DOF, 2),
            yd: DMatrix::zeros(N_DOF, 2),
        };
        m.secondary(v, &geometry, passive_lateral);
        m.primary_and_contact(v, &geometry, speed);
        let yd_p = &v.yaw_damper;
        Self {
            mass,
            k: m.k,
            c: m.c,
            g: m.g,
            s: m.s,
            yaw_damper: m.yd,
            yaw_damper_params: [
                yd_p.series_stiffness_n_per_m,
                yd_p.damping_ns_per_m,
                yd_p.blowoff_force_n,
                yd_p.damping_above_blowoff_ns_per_m,
                g.yaw_damper_half_span_m,
            ],
            speed_m_per_s: speed,
            geometry,
        }
    }

    /// The first-order system ẋ = A x + Br r + Bf f with the yaw dampers below blow-off.
    pub fn state_space(&self) -> StateSpace {
        let n = N_DOF;
        let minv = self.mass.map(|m| 1.0 / m);
        let [ks, c1, _, _, lever] = self.yaw_damper_params;
        let mut a = DMatrix::zeros(N_STATE, N_STATE);
        a.view_mut((0, n), (n, n)).fill_with_identity();
        for r in 0..n {
            for col in 0..n {
                a[(n + r, col)] = -self.k[(r, col)] * minv[r];
                a[(n + r, n + col)] = -self.c[(r, col)] * minv[r];
            }
        }
        // Yaw dampers: spring force fs = ks(Δx − p) on both dampers of a bogie: the generalised
        // force −2·fs·yd (per unit lever already in yd), and ṗ = fs/c1 below blow-off.
        for i in 0..N_YAW_DAMPER {
            let yd = self.yaw_damper.column(i);
            let pi = 2 * n + i;
            for r in 0..n {
                for col in 0..n {
                    a[(n + r, col)] += -2.0 * ks * yd[r] * yd[col] * minv[r];
                }
                a[(n + r, pi)] += 2.0 * ks * yd[r] * minv[r];
            }
            for col in 0..n {
                a[(pi, col)] = ks / c1 * yd[col];
            }
            a[(pi, pi)] = -ks / c1;
        }
        let _ = lever;
        let mut br = DMatrix::zeros(N_STATE, N_TRACK);
        let mut bf = DMatrix::zeros(N_STATE, 2);
        for r in 0..n {
            for col in 0..N_TRACK {
                br[(n + r, col)] = self.g[(r, col)] * minv[r];
            }
            for col in 0..2 {
                bf[(n + r, col)] = self.s[(r, col)] * minv[r];
            }
        }
        StateSpace { a, br, bf }
    }
}

/// ẋ = A x + Br r + Bf f.
#[derive(Debug, Clone)]
pub struct StateSpace {
    /// State matrix.
    pub a: DMatrix<f64>,
    /// Track input matrix.
    pub br: DMatrix<f64>,
    /// Lateral damper force input matrix (forces on the car body, +y).
    pub bf: DMatrix<f64>,
}

/// Yaw damper piston velocity for a spring force, with blow-off: c1 below the blow-off force,
/// c2 above it.
pub fn yaw_damper_velocity(force: f64, c1: f64, blowoff: f64, c2: f64) -> f64 {
    if force.abs() <= blowoff { force / c1 } else { force.signum() * (blowoff / c1 + (force.abs() - blowoff) / c2) }
}

/// Largest real part of the passive linear model's poles at a speed, 1/s.
pub fn stability_margin(v: &Vehicle, speed: f64) -> f64 {
    let ss = LinearModel::at_speed(v, speed, true).state_space();
    ss.a.complex_eigenvalues().iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max)
}

/// The critical (hunting) speed of the linear passive model: the lowest speed at which a pole
/// reaches the right half plane. Instability need not be monotonic in speed (car-body hunting
/// lives in a speed band), so the range is scanned in 1 m/s steps from `lo` to `hi` and the
/// first crossing refined by bisection. `None` if stable over the whole range.
pub fn critical_speed(v: &Vehicle, lo: f64, hi: f64) -> Option<f64> {
    if stability_margin(v, lo) >= 0.0 {
        return Some(lo);
    }
    let mut prev = lo;
    let mut s = lo + 1.0;
    while s <= hi {
        if stability_margin(v, s) >= 0.0 {
            let (mut a, mut b) = (prev, s);
            for _ in 0..50 {
                let m = 0.5 * (a + b);
                if stability_margin(v, m) < 0.0 { a = m } else { b = m }
            }
            return Some(0.5 * (a + b));
        }
        prev = s;
        s += 1.0;
    }
    None
}
