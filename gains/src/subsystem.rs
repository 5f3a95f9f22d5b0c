//! The paper's two decoupled motions, by which the models, the designs and the gain files are
//! named.

/// Which of the paper's two decoupled motions a model describes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Subsystem {
    /// Head-shaking: x_Y = [ẏ_Yc, Δy_Y], u_Y = (u1 − u2)/2, w_Y = ẏ_Yt.
    Yaw,
    /// Lateral and roll: x_L = [ẏc, Δy_L, θ̇c, θc], u_L = (u1 + u2)/2, w_L = ẏ_Lt.
    Lateral,
}

impl Subsystem {
    /// Name used in gain files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Subsystem::Yaw => "yaw",
            Subsystem::Lateral => "lateral",
        }
    }

    /// Parses a name.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "yaw" => Some(Self::Yaw),
            "lateral" => Some(Self::Lateral),
            _ => None,
        }
    }

    /// State names with units, in model order.
    pub fn states(self) -> &'static [&'static str] {
        match self {
            Subsystem::Yaw => &["ydot_Yc_mps", "dy_Y_m"],
            Subsystem::Lateral => &["ydot_c_mps", "dy_L_m", "thetadot_c_radps", "theta_c_rad"],
        }
    }

    /// Typical amplitudes of the states in ride (used to make the gain-perturbation class and the
    /// stability radius unit-consistent: a gain error of h newtons at these amplitudes).
    pub fn typical_state(self) -> &'static [f64] {
        match self {
            Subsystem::Yaw => &[0.02, 0.002],
            Subsystem::Lateral => &[0.05, 0.005, 0.01, 0.002],
        }
    }
}
