//! Control laws: from the estimate to the desired damper forces (or a fixed current).
//!
//! One enum holds every law, so adding a law touches this module only. All laws produce the
//! lateral force each damper should put on the car body (+y), front and rear; the semi-active
//! realisation ([`crate::semiactive`]) decides what of it a damper can make.
//!
//! The H∞ laws come from gain files: u_Y = K_Y x_Y, u_L = K_L x_L, u1 = u_L + u_Y,
//! u2 = u_L − u_Y. The design models keep a lateral damping C2y in the plant (the paper's actuator
//! force acts *in addition* to it; for the semi-active damper, C2y is what it gives at minimum
//! current, docs/gains.md), so the damper's desired force is −C2y·v + u.

use gains::ControllerKind as GainKind;
use gains::gainfile::LoadedGains;
use gains::model::Subsystem;

use crate::estimate::Estimate;

/// What a law asks of the dampers this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Demand {
    /// Desired damper forces on the car body, front and rear, N.
    Force([f64; 2]),
    /// Fixed coil currents, A (passive operation).
    Current([f64; 2]),
}

/// The control laws.
#[derive(Debug, Clone, PartialEq)]
pub enum Law {
    /// Passive-equivalent fixed current.
    Passive {
        /// Current, A.
        current_a: f64,
    },
    /// On–off skyhook: high damping when the body velocity and the stroke velocity agree in sign.
    SkyhookOnOff {
        /// Damping when on, N·s/m.
        c_on: f64,
        /// Damping when off, N·s/m.
        c_off: f64,
        /// Depth of the damper below the car-body CG, m (for the body velocity at the damper).
        h2_m: f64,
    },
    /// Continuous skyhook: force −c·v_body when dissipative, else none.
    SkyhookContinuous {
        /// Skyhook damping, N·s/m.
        c_sky: f64,
        /// Depth of the damper below the car-body CG, m.
        h2_m: f64,
    },
    /// H∞ state feedback (conventional or nonfragile) from a yaw and a lateral gain file.
    HInf {
        /// Which design, lateral/roll.
        kind: GainKind,
        /// Which design, yaw (the paper pairs a conventional yaw law with a nonfragile lateral one).
        yaw_kind: GainKind,
        /// K_Y, N per state unit.
        k_yaw: [f64; 2],
        /// K_L, N per state unit.
        k_lateral: [f64; 4],
        /// Passive lateral damping kept in the design model, N·s/m.
        c2y: f64,
    },
}

/// Why a pair of gain files cannot make a law.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LawError {
    /// A file for the wrong subsystem.
    #[error("expected a {expected} gain file, got one for {got}")]
    Subsystem {
        /// Expected subsystem.
        expected: &'static str,
        /// The file's subsystem.
        got: &'static str,
    },
    /// The two files are of different laws.
    #[error(
        "the yaw gain file is {yaw}, the lateral one {lateral}: they must be the same law, or hinf for yaw with nonfragile_hinf for lateral (the paper's pairing)"
    )]
    Mixed {
        /// Law of the yaw file.
        yaw: &'static str,
        /// Law of the lateral file.
        lateral: &'static str,
    },
    /// The two designs kept different passive damping in their models.
    #[error(
        "the yaw design kept C2y = {yaw} N·s/m, the lateral one {lateral} N·s/m: design both from one vehicle file"
    )]
    Damping {
        /// C2y of the yaw model.
        yaw: f64,
        /// C2y of the lateral model.
        lateral: f64,
    },
}

impl Law {
    /// The H∞ law of a yaw and a lateral gain file (validated by their loader). The damping
    /// C2y the design kept in its plant comes from the files' models (B1 = C2y·B in the first
    /// row of both), so the law always adds the controller force to the damping it was designed on.
    pub fn from_gains(yaw: &LoadedGains, lateral: &LoadedGains) -> Result<Self, LawError> {
        for (g, want) in [(yaw, Subsystem::Yaw), (lateral, Subsystem::Lateral)] {
            if g.model.subsystem != want {
                return Err(LawError::Subsystem { expected: want.name(), got: g.model.subsystem.name() });
            }
        }
        // One law, or the paper's pairing (conventional yaw, nonfragile lateral/roll).
        let paired = yaw.kind == GainKind::HInf && lateral.kind == GainKind::NonfragileHInf;
        if yaw.kind != lateral.kind && !paired {
            return Err(LawError::Mixed { yaw: yaw.kind.name(), lateral: lateral.kind.name() });
        }
        let c2y_of = |g: &LoadedGains| g.model.B1[(0, 0)] / g.model.B[(0, 0)];
        let (c2y, c2y_yaw) = (c2y_of(lateral), c2y_of(yaw));
        if !(c2y.is_finite() && c2y >= 0.0 && (c2y - c2y_yaw).abs() <= 1e-6 * c2y.max(1.0)) {
            return Err(LawError::Damping { yaw: c2y_yaw, lateral: c2y });
        }
        let mut k_yaw = [0.0; 2];
        let mut k_lateral = [0.0; 4];
        k_yaw.iter_mut().zip(yaw.K.iter()).for_each(|(d, s)| *d = *s);
        k_lateral.iter_mut().zip(lateral.K.iter()).for_each(|(d, s)| *d = *s);
        Ok(Law::HInf { kind: lateral.kind, yaw_kind: yaw.kind, k_yaw, k_lateral, c2y })
    }

    /// The controller kind as the bus reports it.
    pub fn bus_kind(&self) -> dbc::ControllerKind {
        match self {
            Law::Passive { .. } => dbc::ControllerKind::Passive,
            Law::SkyhookOnOff { .. } => dbc::ControllerKind::SkyhookOnOff,
            Law::SkyhookContinuous { .. } => dbc::ControllerKind::SkyhookContinuous,
            Law::HInf { kind: GainKind::HInf, .. } => dbc::ControllerKind::HInf,
            Law::HInf { kind: GainKind::NonfragileHInf, yaw_kind: GainKind::HInf, .. } => {
                dbc::ControllerKind::HInfYawNonfragileLateral
            }
            Law::HInf { kind: GainKind::NonfragileHInf, .. } => dbc::ControllerKind::NonfragileHInf,
        }
    }

    /// This cycle's demand. Allocation-free.
    pub fn demand(&self, e: &Estimate) -> Demand {
        let v_rel = e.stroke_velocity_mps;
        // Absolute lateral body velocity at each damper: ẏc ± ẏ_Yc − h2·θ̇c.
        let body = |h2: f64| [e.x_l[0] + e.x_y[0] - h2 * e.x_l[2], e.x_l[0] - e.x_y[0] - h2 * e.x_l[2]];
        match *self {
            Law::Passive { current_a } => Demand::Current([current_a; 2]),
            Law::SkyhookOnOff { c_on, c_off, h2_m } => {
                let vb = body(h2_m);
                Demand::Force([0, 1].map(|i| if vb[i] * v_rel[i] > 0.0 { -c_on * v_rel[i] } else { -c_off * v_rel[i] }))
            }
            Law::SkyhookContinuous { c_sky, h2_m } => {
                let vb = body(h2_m);
                Demand::Force([0, 1].map(|i| if vb[i] * v_rel[i] > 0.0 { -c_sky * vb[i] } else { 0.0 }))
            }
            Law::HInf { k_yaw, k_lateral, c2y, .. } => {
                let u_y = k_yaw[0] * e.x_y[0] + k_yaw[1] * e.x_y[1];
                let u_l = k_lateral.iter().zip(e.x_l.iter()).map(|(k, x)| k * x).sum::<f64>();
                let u = [u_l + u_y, u_l - u_y];
                Demand::Force([0, 1].map(|i| -c2y * v_rel[i] + u[i]))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn est() -> Estimate {
        Estimate { x_y: [0.01, 0.002], x_l: [0.02, -0.003, 0.004, 0.001], stroke_velocity_mps: [0.03, -0.05] }
    }

    #[test]
    fn hinf_composes_yaw_and_lateral_forces() {
        let law = Law::HInf {
            kind: GainKind::HInf,
            yaw_kind: GainKind::HInf,
            k_yaw: [-1000.0, -2000.0],
            k_lateral: [10.0, 20.0, 30.0, 40.0],
            c2y: 26000.0,
        };
        let Demand::Force(f) = law.demand(&est()) else { panic!() };
        let u_y = -1000.0 * 0.01 - 2000.0 * 0.002;
        let u_l = 10.0 * 0.02 + 20.0 * -0.003 + 30.0 * 0.004 + 40.0 * 0.001;
        assert!((f[0] - (-26000.0 * 0.03 + u_l + u_y)).abs() < 1e-9);
        assert!((f[1] - (-26000.0 * -0.05 + u_l - u_y)).abs() < 1e-9);
    }

    #[test]
    fn skyhook_switches_on_the_sign_condition() {
        // Front: body velocity 0.03 (0.02 + 0.01), stroke +0.03: same sign -> on.
        // Rear: body velocity 0.01, stroke −0.05: opposite -> off.
        let on_off = Law::SkyhookOnOff { c_on: 50_000.0, c_off: 5_000.0, h2_m: 0.0 };
        let Demand::Force(f) = on_off.demand(&est()) else { panic!() };
        assert_eq!(f, [-50_000.0 * 0.03, -5_000.0 * -0.05]);
        let cont = Law::SkyhookContinuous { c_sky: 40_000.0, h2_m: 0.0 };
        let Demand::Force(f) = cont.demand(&est()) else { panic!() };
        assert!((f[0] + 40_000.0 * 0.03).abs() < 1e-9 && f[1] == 0.0);
        assert_eq!(Law::Passive { current_a: 0.6 }.demand(&est()), Demand::Current([0.6, 0.6]));
    }
}
