//! The paper's own car body: its yaw (2-state) and lateral/roll (4-state) design models, as a
//! plant (`rig sim --plant design-models`). Written here from the vehicle file and NOTES.md §2,
//! independently of the gains crate, which builds the same matrices for the synthesis; a test
//! (`rig/tests/design_plant.rs`) holds the two against each other.
//!
//! The car body of these models has no longitudinal air-spring stiffness in yaw, no yaw
//! dampers and no bogie roll; the force u acts beside the passive C2y damper (the paper's
//! active setting). The bogies are not modelled: their lateral motion is the disturbance,
//! taken from the 17-DOF vehicle running on the same track with passive dampers.

use crate::vehicle::Vehicle;

/// x_Y' = A_Y x_Y + B_Y u_Y + B_Y1 w_Y and x_L' = A_L x_L + B_L u_L + B_L1 w_L.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignBody {
    /// A_Y, 2×2.
    pub a_yaw: [[f64; 2]; 2],
    /// B_Y (u_Y = (u1 − u2)/2).
    pub b_yaw: [f64; 2],
    /// B_Y1 (w_Y = ẏ_Yt).
    pub b1_yaw: [f64; 2],
    /// A_L, 4×4.
    pub a_lat: [[f64; 4]; 4],
    /// B_L (u_L = (u1 + u2)/2).
    pub b_lat: [f64; 4],
    /// B_L1 (w_L = ẏ_Lt).
    pub b1_lat: [f64; 4],
    /// l, m: ẏ_Yc = l·ψ̇c.
    pub l_m: f64,
}

impl DesignBody {
    /// The models of a vehicle, with its passive lateral damper (C2y of one bogie) kept.
    pub fn new(v: &Vehicle) -> Self {
        let (mc, jcx, jcz) = (v.car_body.mass_kg, v.car_body.roll_inertia_kgm2, v.car_body.yaw_inertia_kgm2);
        let s = &v.secondary;
        let g = &v.geometry;
        let k2y = 2.0 * s.lat_stiffness_per_spring_n_per_m;
        let c2y = s.lat_damping_per_bogie_ns_per_m;
        let k2z = 2.0 * s.vert_stiffness_per_spring_n_per_m;
        let c2z = 2.0 * s.vert_damping_per_damper_ns_per_m;
        let (l, h1, h2) =
            (g.half_bogie_distance_m, g.body_cg_above_secondary_spring_m, g.body_cg_above_secondary_lat_damper_m);
        let (b2, b3) = (g.secondary_spring_half_span_m, g.secondary_vert_damper_half_span_m);
        let yl = 2.0 * l * l / jcz;
        Self {
            a_yaw: [[-c2y * yl, -k2y * yl], [1.0, 0.0]],
            b_yaw: [yl, 0.0],
            b1_yaw: [c2y * yl, -1.0],
            a_lat: [
                [-2.0 * c2y / mc, -2.0 * k2y / mc, 2.0 * c2y * h2 / mc, 2.0 * k2y * h1 / mc],
                [1.0, 0.0, 0.0, 0.0],
                [
                    2.0 * c2y * h2 / jcx,
                    2.0 * k2y * h1 / jcx,
                    -2.0 * (c2y * h2 * h2 + c2z * b3 * b3) / jcx,
                    -2.0 * (k2y * h1 * h1 + k2z * b2 * b2) / jcx,
                ],
                [0.0, 0.0, 1.0, 0.0],
            ],
            b_lat: [2.0 / mc, 0.0, -2.0 * h2 / jcx, 0.0],
            b1_lat: [2.0 * c2y / mc, -1.0, -2.0 * c2y * h2 / jcx, 0.0],
            l_m: l,
        }
    }

    /// Derivatives of both models. `u` are the actuator forces on the car body, front and rear.
    pub fn rates(&self, x_y: &[f64; 2], x_l: &[f64; 4], w: (f64, f64), u: [f64; 2]) -> ([f64; 2], [f64; 4]) {
        let (u_y, u_l) = (0.5 * (u[0] - u[1]), 0.5 * (u[0] + u[1]));
        let mut dy = [0.0; 2];
        for (i, d) in dy.iter_mut().enumerate() {
            *d = self.a_yaw[i][0] * x_y[0] + self.a_yaw[i][1] * x_y[1] + self.b_yaw[i] * u_y + self.b1_yaw[i] * w.0;
        }
        let mut dl = [0.0; 4];
        for (i, d) in dl.iter_mut().enumerate() {
            *d = (0..4).map(|j| self.a_lat[i][j] * x_l[j]).sum::<f64>() + self.b_lat[i] * u_l + self.b1_lat[i] * w.1;
        }
        (dy, dl)
    }
}
