//! Control laws: from the estimate to the desired damper forces (or a fixed current).
//!
//! One enum holds every law, so adding a law touches this module only. All laws produce the
//! lateral force each damper should put on the car body (+y), front and rear; the semi-active
//! realisation ([`crate::daemon::semiactive`]) decides what of it a damper can make.
//!
//! The H∞ laws come from gain files: u_Y = K_Y x_Y, u_L = K_L x_L, u1 = u_L + u_Y,
//! u2 = u_L − u_Y. The design models keep a lateral damping C2y in the plant (the paper's actuator
//! force acts *in addition* to it; for the semi-active damper, C2y is what it gives at minimum
//! current, docs/gains.md), so the damper's desired force is −C2y·v + u.

use gains::ControllerKind as GainKind;
use gains::gainfile::LoadedGains;
use gains::model::Subsystem;

use crate::daemon::estimate::{Estimate, MAX_COMFORT_STATES};

/// The longest gain row of an H∞ law: 4 lateral states, w and the comfort states.
pub const MAX_GAINS: usize = 5 + MAX_COMFORT_STATES;

/// What a law asks of the dampers this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Demand {
    /// Desired damper forces on the car body, front and rear, N.
    Force([f64; 2]),
    /// Fixed coil currents, A (passive operation).
    Current([f64; 2]),
}

/// The control laws.
// One Law per controller, never in collections: the H∞ variant's fixed-size gain rows stay inline
// (no pointer chase per cycle) rather than boxed.
#[allow(clippy::large_enum_variant)]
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
    /// Hybrid skyhook–groundhook (continuous): the body-side force
    /// α·(−c_sky·v_body) + (1 − α)·(c_gnd·v_bogie) when dissipative, else none. α = 1 is the
    /// continuous skyhook, α = 0 groundhook (damps the bogie, whose motion the body then feels
    /// less of through the secondary springs).
    HybridSkyhookGroundhook {
        /// Skyhook damping, N·s/m.
        c_sky: f64,
        /// Groundhook damping, N·s/m.
        c_gnd: f64,
        /// Skyhook share α in [0, 1].
        alpha: f64,
        /// Depth of the damper below the car-body CG, m.
        h2_m: f64,
    },
    /// H∞ state feedback (conventional or nonfragile) from a yaw and a lateral gain file, or
    /// the LQ (H2-optimal) gains on the same design models.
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
        /// The gains on the shaped states of a comfort-weighted design (both files shaped alike).
        shaped: Option<ShapedGains>,
        /// A scheduled (LPV) design's second vertex.
        lpv: Option<LpvGains>,
        /// The gains are the LQ (H2-optimal) ones of the files' design models, not the files'
        /// certified H∞ gains (the `lq` baseline, [`Law::lq_from_gains`]).
        lq: bool,
    },
}

/// The vertex θ = 0 of a scheduled design, in [`Law::gain_rows`]' layout. The law uses
/// K(θ) = θK + (1 − θ)K_high with, per cycle, the largest θ in [0, 1] for which both dampers'
/// demands are dissipative (force against stroke velocity), else θ = 0: it asks for the
/// aggressive design only where a semi-active damper can make it (`docs/gains.md`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LpvGains {
    /// Yaw row at θ = 0.
    pub yaw: [f64; MAX_GAINS],
    /// Lateral row at θ = 0.
    pub lateral: [f64; MAX_GAINS],
}

/// The part of a comfort-weighted law on its shaped states (`gains::model::Shaping`): the
/// track-side velocity w (estimated as body velocity at the dampers minus stroke velocity) and
/// the comfort filter's states (run by the estimator on the measured accelerations).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapedGains {
    /// The comfort weighting (the estimator must run this filter).
    pub weighting: gains::weighting::ComfortWeighting,
    /// Gain on w_Y, w_L, N per m/s.
    pub k_w: [f64; 2],
    /// Gains on the yaw comfort-filter states.
    pub k_c_yaw: [f64; MAX_COMFORT_STATES],
    /// Gains on the lateral comfort-filter states.
    pub k_c_lateral: [f64; MAX_COMFORT_STATES],
    /// Number of comfort-filter states (kept here: the filter is not rebuilt in the loop).
    pub n_c: usize,
    /// Depth of the damper below the CG, m, from the lateral model (A₀₂ / A₀w = h2).
    pub h2_m: f64,
}

/// The largest θ in [0, 1] for which both forces θ·f1 + (1 − θ)·f0 oppose their stroke
/// velocities (are dissipative), or 0 if none is: F_i(θ)·v_i = a_i + θ·b_i ≤ 0 is a half-line in θ.
pub fn dissipative_theta(f0: [f64; 2], f1: [f64; 2], v: [f64; 2]) -> f64 {
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for i in 0..2 {
        let (a, b) = (f0[i] * v[i], (f1[i] - f0[i]) * v[i]);
        if b > 0.0 {
            hi = hi.min(-a / b);
        } else if b < 0.0 {
            lo = lo.max(-a / b);
        } else if a > 0.0 {
            return 0.0;
        }
    }
    if lo <= hi && hi.is_finite() { hi } else { 0.0 }
}

/// The closed-loop norms of an LQ baseline's design loop.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LqFigures {
    /// H2 norm (controllability Gramian).
    pub h2_norm: f64,
    /// H∞ norm (Hamiltonian), to compare with the H∞ design's γ.
    pub hinf_norm: f64,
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
    /// One file is comfort-weighted and the other not, or with other weightings.
    #[error(
        "the yaw gain file is shaped {yaw}, the lateral one {lateral}: design both with the same --comfort weighting"
    )]
    Shaping {
        /// The yaw file's weighting.
        yaw: String,
        /// The lateral file's weighting.
        lateral: String,
    },
    /// A shaped model the law cannot run.
    #[error("comfort-weighted gain file: {0}")]
    Shaped(String),
    /// The LQ baseline cannot be built from these files.
    #[error("LQ baseline: {0}")]
    Lq(String),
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
        // The track-side velocity's column: B1 of the paper's model, or, in a shaped model, the
        // column of A on w (the track filter's output is its state).
        let w_col = |g: &LoadedGains, row: usize| match g.model.shaping {
            None => g.model.B1[(row, 0)],
            Some(_) => g.model.A[(row, g.model.base_n())],
        };
        let c2y_of = |g: &LoadedGains| w_col(g, 0) / g.model.B[(0, 0)];
        let (c2y, c2y_yaw) = (c2y_of(lateral), c2y_of(yaw));
        if !(c2y.is_finite() && c2y >= 0.0 && (c2y - c2y_yaw).abs() <= 1e-6 * c2y.max(1.0)) {
            return Err(LawError::Damping { yaw: c2y_yaw, lateral: c2y });
        }
        let name = |g: &LoadedGains| g.model.shaping.map_or("none".to_string(), |s| s.weighting.name().to_string());
        if yaw.model.shaping.map(|s| s.weighting) != lateral.model.shaping.map(|s| s.weighting) {
            return Err(LawError::Shaping { yaw: name(yaw), lateral: name(lateral) });
        }
        let mut k_yaw = [0.0; 2];
        let mut k_lateral = [0.0; 4];
        k_yaw.iter_mut().zip(yaw.K.iter()).for_each(|(d, s)| *d = *s);
        k_lateral.iter_mut().zip(lateral.K.iter()).for_each(|(d, s)| *d = *s);
        let shaped = match lateral.model.shaping {
            None => None,
            Some(sh) => {
                let nc = sh.weighting.filter().n();
                if nc > MAX_COMFORT_STATES {
                    return Err(LawError::Shaped(format!("{nc} comfort states, at most {MAX_COMFORT_STATES}")));
                }
                let h2_m = lateral.model.A[(0, 2)] / w_col(lateral, 0);
                if !(h2_m.is_finite() && (0.0..=5.0).contains(&h2_m)) {
                    return Err(LawError::Shaped(format!(
                        "damper depth h2 = {h2_m} m from the lateral model: must be in [0, 5] m (needs C2y > 0)"
                    )));
                }
                let mut out = ShapedGains {
                    weighting: sh.weighting,
                    k_w: [yaw.K[(0, 2)], lateral.K[(0, 4)]],
                    k_c_yaw: [0.0; MAX_COMFORT_STATES],
                    k_c_lateral: [0.0; MAX_COMFORT_STATES],
                    n_c: nc,
                    h2_m,
                };
                for i in 0..nc {
                    out.k_c_yaw[i] = yaw.K[(0, 3 + i)];
                    out.k_c_lateral[i] = lateral.K[(0, 5 + i)];
                }
                Some(out)
            }
        };
        if yaw.K_high.is_some() != lateral.K_high.is_some() {
            return Err(LawError::Shaped("one gain file is scheduled (LPV) and the other is not".into()));
        }
        let lpv = match (&yaw.K_high, &lateral.K_high) {
            (Some((ky, _)), Some((kl, _))) => {
                let mut g = LpvGains { yaw: [0.0; MAX_GAINS], lateral: [0.0; MAX_GAINS] };
                g.yaw.iter_mut().zip(ky.iter()).for_each(|(d, s)| *d = *s);
                g.lateral.iter_mut().zip(kl.iter()).for_each(|(d, s)| *d = *s);
                Some(g)
            }
            _ => None,
        };
        Ok(Law::HInf { kind: lateral.kind, yaw_kind: yaw.kind, k_yaw, k_lateral, c2y, shaped, lpv, lq: false })
    }

    /// The LQ baseline: the H2-optimal state feedback of the two files' design models (the same
    /// comfort weighting, track filter and control weight ρ as the H∞ designs), realised exactly
    /// as the H∞ law is. The files must be regular, unscheduled designs; the LQ loops' norms are
    /// returned (H2 by the Gramian, H∞ by the Hamiltonian), yaw then lateral, for the record.
    pub fn lq_from_gains(yaw: &LoadedGains, lateral: &LoadedGains) -> Result<(Self, [LqFigures; 2]), LawError> {
        let mut figures = [LqFigures::default(); 2];
        let mut lq_of = |g: &LoadedGains, slot: usize| -> Result<LoadedGains, LawError> {
            if g.kind != GainKind::HInf || g.K_high.is_some() {
                return Err(LawError::Lq(format!(
                    "the {} file is a {}{} design: the LQ baseline takes the regular H-inf files' models",
                    g.model.subsystem.name(),
                    if g.K_high.is_some() { "scheduled " } else { "" },
                    g.kind.name()
                )));
            }
            let k = gains::h2::lq_gain(&g.model).ok_or_else(|| {
                LawError::Lq(format!(
                    "the {} model has no LQ gain (control weight D not of full rank, D1 not zero, or no stabilising Riccati solution)",
                    g.model.subsystem.name()
                ))
            })?;
            let (a, b, c, d) = g.model.closed_loop(&k);
            let h2 = gains::h2::h2_norm(&a, &b, &c);
            let hinf = gains::analysis::hinf_norm(&a, &b, &c, &d).map(|n| n.value);
            let (Some(h2_norm), Some(hinf_norm)) = (h2, hinf) else {
                return Err(LawError::Lq(format!("the {} LQ loop is not stable", g.model.subsystem.name())));
            };
            figures[slot] = LqFigures { h2_norm, hinf_norm };
            let mut out = g.clone();
            out.K = k;
            Ok(out)
        };
        let (y, l) = (lq_of(yaw, 0)?, lq_of(lateral, 1)?);
        let mut law = Law::from_gains(&y, &l)?;
        if let Law::HInf { lq, .. } = &mut law {
            *lq = true;
        }
        Ok((law, figures))
    }

    /// An H∞ law's full gain rows, yaw then lateral, in the gain files' state order (the paper's
    /// states, then w and the comfort states of a shaped design), with their lengths.
    pub fn gain_rows(&self) -> Option<([f64; MAX_GAINS], usize, [f64; MAX_GAINS], usize)> {
        let Law::HInf { k_yaw, k_lateral, shaped, .. } = self else { return None };
        let (mut y, mut l) = ([0.0; MAX_GAINS], [0.0; MAX_GAINS]);
        y[..2].copy_from_slice(k_yaw);
        l[..4].copy_from_slice(k_lateral);
        let Some(s) = shaped else { return Some((y, 2, l, 4)) };
        let nc = s.n_c;
        y[2] = s.k_w[0];
        l[4] = s.k_w[1];
        y[3..3 + nc].copy_from_slice(&s.k_c_yaw[..nc]);
        l[5..5 + nc].copy_from_slice(&s.k_c_lateral[..nc]);
        Some((y, 3 + nc, l, 5 + nc))
    }

    /// The gain rows (zeros for a law without gains): allocation-free.
    fn rows_or_zero(&self) -> ([f64; MAX_GAINS], [f64; MAX_GAINS]) {
        self.gain_rows().map_or(([0.0; MAX_GAINS], [0.0; MAX_GAINS]), |(y, _, l, _)| (y, l))
    }

    /// The same H∞ law with other gain rows (as [`Law::gain_rows`] lays them out); other laws
    /// are returned unchanged.
    pub fn with_gain_rows(mut self, yaw: &[f64], lateral: &[f64]) -> Law {
        if let Law::HInf { k_yaw, k_lateral, shaped, .. } = &mut self {
            k_yaw.iter_mut().zip(yaw).for_each(|(d, s)| *d = *s);
            k_lateral.iter_mut().zip(lateral).for_each(|(d, s)| *d = *s);
            if let Some(s) = shaped {
                let nc = s.n_c;
                if let (Some(w), Some(cy)) = (yaw.get(2), yaw.get(3..3 + nc)) {
                    s.k_w[0] = *w;
                    s.k_c_yaw[..nc].copy_from_slice(cy);
                }
                if let (Some(w), Some(cl)) = (lateral.get(4), lateral.get(5..5 + nc)) {
                    s.k_w[1] = *w;
                    s.k_c_lateral[..nc].copy_from_slice(cl);
                }
            }
        }
        self
    }

    /// Adds the same gain error to the second vertex of a scheduled law (a class perturbation
    /// ΔK acts on K(θ) for every θ).
    pub fn with_high_rows_shifted(mut self, d_yaw: &[f64], d_lateral: &[f64]) -> Law {
        if let Law::HInf { lpv: Some(g), .. } = &mut self {
            g.yaw.iter_mut().zip(d_yaw).for_each(|(k, d)| *k += d);
            g.lateral.iter_mut().zip(d_lateral).for_each(|(k, d)| *k += d);
        }
        self
    }

    /// Scales the second vertex of a scheduled law.
    pub fn with_high_rows_scaled(mut self, factor: f64) -> Law {
        if let Law::HInf { lpv: Some(g), .. } = &mut self {
            g.yaw.iter_mut().chain(g.lateral.iter_mut()).for_each(|k| *k *= factor);
        }
        self
    }

    /// The comfort filter the estimator must run for this law, if any.
    pub fn comfort_weighting(&self) -> Option<gains::weighting::ComfortWeighting> {
        match self {
            Law::HInf { shaped: Some(s), .. } => Some(s.weighting),
            _ => None,
        }
    }

    /// The controller kind as the bus reports it.
    pub fn bus_kind(&self) -> dbc::ControllerKind {
        match self {
            Law::Passive { .. } => dbc::ControllerKind::Passive,
            Law::SkyhookOnOff { .. } => dbc::ControllerKind::SkyhookOnOff,
            Law::SkyhookContinuous { .. } => dbc::ControllerKind::SkyhookContinuous,
            Law::HybridSkyhookGroundhook { .. } => dbc::ControllerKind::HybridSkyhookGroundhook,
            Law::HInf { lq: true, .. } => dbc::ControllerKind::Lq,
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
            Law::HybridSkyhookGroundhook { c_sky, c_gnd, alpha, h2_m } => {
                let vb = body(h2_m);
                // Stroke velocity is body minus bogie at the damper.
                Demand::Force([0, 1].map(|i| {
                    let f = -alpha * c_sky * vb[i] + (1.0 - alpha) * c_gnd * (vb[i] - v_rel[i]);
                    if f * v_rel[i] < 0.0 { f } else { 0.0 }
                }))
            }
            Law::HInf { c2y, shaped, lpv, .. } => {
                // The states in the gain rows' layout: the paper's, then w and the comfort states.
                let (mut xy, mut xl) = ([0.0; MAX_GAINS], [0.0; MAX_GAINS]);
                xy[..2].copy_from_slice(&e.x_y);
                xl[..4].copy_from_slice(&e.x_l);
                if let Some(s) = shaped {
                    // Track-side velocities of the two models: body at the dampers minus stroke.
                    xy[2] = e.x_y[0] - 0.5 * (v_rel[0] - v_rel[1]);
                    xl[4] = e.x_l[0] - s.h2_m * e.x_l[2] - 0.5 * (v_rel[0] + v_rel[1]);
                    xy[3..3 + MAX_COMFORT_STATES].copy_from_slice(&e.comfort_y);
                    xl[5..].copy_from_slice(&e.comfort_l);
                }
                let dot = |k: &[f64], x: &[f64; MAX_GAINS]| k.iter().zip(x.iter()).map(|(k, x)| k * x).sum::<f64>();
                let forces = |ky: &[f64], kl: &[f64]| {
                    let (u_y, u_l) = (dot(ky, &xy), dot(kl, &xl));
                    let u = [u_l + u_y, u_l - u_y];
                    [0, 1].map(|i| -c2y * v_rel[i] + u[i])
                };
                let (ky1, kl1) = self.rows_or_zero();
                let f1 = forces(&ky1, &kl1);
                let Some(g) = lpv else { return Demand::Force(f1) };
                let f0 = forces(&g.yaw, &g.lateral);
                let theta = dissipative_theta(f0, f1, v_rel);
                Demand::Force([0, 1].map(|i| theta * f1[i] + (1.0 - theta) * f0[i]))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn est() -> Estimate {
        Estimate {
            x_y: [0.01, 0.002],
            x_l: [0.02, -0.003, 0.004, 0.001],
            stroke_velocity_mps: [0.03, -0.05],
            ..Default::default()
        }
    }

    #[test]
    fn hinf_composes_yaw_and_lateral_forces() {
        let law = Law::HInf {
            kind: GainKind::HInf,
            yaw_kind: GainKind::HInf,
            k_yaw: [-1000.0, -2000.0],
            k_lateral: [10.0, 20.0, 30.0, 40.0],
            c2y: 26000.0,
            shaped: None,
            lpv: None,
            lq: false,
        };
        let Demand::Force(f) = law.demand(&est()) else { panic!() };
        let u_y = -1000.0 * 0.01 - 2000.0 * 0.002;
        let u_l = 10.0 * 0.02 + 20.0 * -0.003 + 30.0 * 0.004 + 40.0 * 0.001;
        assert!((f[0] - (-26000.0 * 0.03 + u_l + u_y)).abs() < 1e-9);
        assert!((f[1] - (-26000.0 * -0.05 + u_l - u_y)).abs() < 1e-9);
    }

    #[test]
    fn the_schedule_takes_the_largest_dissipative_theta() {
        // Both dissipative at θ = 1: θ = 1.
        assert_eq!(dissipative_theta([-1.0, 1.0], [-2.0, 2.0], [0.1, -0.1]), 1.0);
        // Front: F(θ) = −1 + 3θ against v = +0.1: dissipative for θ ≤ 1/3.
        assert!((dissipative_theta([-1.0, 1.0], [2.0, 2.0], [0.1, -0.1]) - 1.0 / 3.0).abs() < 1e-12);
        // Neither vertex dissipative at the front: θ = 0 (the realisation clips).
        assert_eq!(dissipative_theta([1.0, 1.0], [2.0, 2.0], [0.1, -0.1]), 0.0);
        // Rear needs θ ≥ 0.5 (F = 1 − 2θ against v = +0.1... ≤ 0 for θ ≥ 0.5), front θ ≤ 0.25: none.
        assert_eq!(dissipative_theta([-1.0, 1.0], [3.0, -1.0], [0.1, 0.1]), 0.0);
        // At rest every θ is dissipative: the aggressive vertex.
        assert_eq!(dissipative_theta([1.0, -1.0], [2.0, 3.0], [0.0, 0.0]), 1.0);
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

    #[test]
    fn hybrid_blends_skyhook_and_groundhook() {
        // Body at the dampers 0.03 / 0.01 m/s, strokes 0.03 / −0.05: bogies 0 / 0.06 m/s.
        let hybrid = |alpha| Law::HybridSkyhookGroundhook { c_sky: 40_000.0, c_gnd: 40_000.0, alpha, h2_m: 0.0 };
        let sky = Law::SkyhookContinuous { c_sky: 40_000.0, h2_m: 0.0 };
        assert_eq!(hybrid(1.0).demand(&est()), sky.demand(&est()));
        // Groundhook: the front bogie is at rest (no force); the rear one gets +2400 N on the
        // body side (−c_gnd·v_bogie on the bogie), dissipative against the −0.05 m/s stroke.
        let Demand::Force(f) = hybrid(0.0).demand(&est()) else { panic!() };
        assert_eq!(f, [0.0, 2400.0]);
        let Demand::Force(f) = hybrid(0.5).demand(&est()) else { panic!() };
        assert!((f[0] + 600.0).abs() < 1e-9 && (f[1] - 1000.0).abs() < 1e-9, "{f:?}");
    }
}
