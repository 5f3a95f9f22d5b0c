//! Gain files: versioned TOML with everything needed to use and to re-verify a design.
//!
//! The daemon loads these. The loader refuses, with a typed error, a file of another schema
//! version, an unknown law or subsystem, wrong shapes, non-finite numbers, a closed loop that is
//! unstable on the stored design model, or a vehicle fingerprint other than the one expected.

use std::path::Path;

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::analysis;
use crate::class::ControllerKind;
use crate::model::{DesignModel, Subsystem};
#[cfg(feature = "synthesis")]
use crate::synth::Design;

/// Schema version written and read.
pub const SCHEMA_VERSION: u32 = 1;

/// The largest pole condition κ(V)·‖A‖/min|λ| ([`analysis::pole_condition`]) a loaded closed
/// loop A + B K may have, in the design's state units (x = diag(x_typ)·x_s). Times machine ε it
/// bounds the relative error rounding leaves in the slowest pole: 2.2e-7 at the limit, below the
/// 1e-6 to which the loader compares a recomputed norm with the recorded one. The checked-in
/// designs measure 3e3 to 1.1e5, their gains × 1000 5e6 to 7e7, × 1e6 5e9 to 7e10, × 1e15
/// beyond 4e20 (`cargo test -p gains --test forgery -- --ignored --nocapture`).
pub const MAX_POLE_CONDITION: f64 = 1e9;

/// Why a gain file was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GainFileError {
    /// Could not read or write the file.
    #[error("{path}: {message}")]
    Io {
        /// File path.
        path: String,
        /// The OS error.
        message: String,
    },
    /// Not TOML of the gain-file schema (the message names the key and line).
    #[error("{path}: {message}")]
    Parse {
        /// File path.
        path: String,
        /// Parser message.
        message: String,
    },
    /// Another schema version.
    #[error("{path}: schema_version {found} is not supported (expected {SCHEMA_VERSION})")]
    SchemaVersion {
        /// File path.
        path: String,
        /// Version in the file.
        found: u32,
    },
    /// Unknown law or subsystem name.
    #[error("{path}: unknown {field} {value:?}")]
    Unknown {
        /// File path.
        path: String,
        /// `kind` or `subsystem`.
        field: &'static str,
        /// The value.
        value: String,
    },
    /// A matrix of the wrong shape.
    #[error("{path}: {field} is {got}, expected {expected}")]
    Shape {
        /// File path.
        path: String,
        /// Key.
        field: &'static str,
        /// Expected shape.
        expected: String,
        /// Found shape.
        got: String,
    },
    /// NaN or infinite numbers.
    #[error("{path}: {field} has non-finite entries")]
    NonFinite {
        /// File path.
        path: String,
        /// Key.
        field: &'static str,
    },
    /// The stored gain does not stabilise the stored design model.
    #[error("{path}: the closed loop A + B K is unstable (largest pole real part {max_real:.4})")]
    Unstable {
        /// File path.
        path: String,
        /// Largest real part.
        max_real: f64,
    },
    /// The stored certificate does not hold for the stored gain and model.
    #[error("{path}: the certificate does not hold: {reason} (re-design it, or check it with `gains check`)")]
    Certificate {
        /// File path.
        path: String,
        /// What was measured against what the file claims.
        reason: String,
    },
    /// The stored design model is not the one the vehicle's parameters give.
    #[error(
        "{path}: model mismatch: the stored model's {field}[{row},{col}] is {stored:e}, the vehicle's parameters give {rebuilt:e} (the model was edited after the design, or the file was designed for another vehicle)"
    )]
    ModelMismatch {
        /// File path.
        path: String,
        /// Matrix.
        field: &'static str,
        /// Row of the first differing entry.
        row: usize,
        /// Column of the first differing entry.
        col: usize,
        /// The file's entry.
        stored: f64,
        /// The entry rebuilt from the vehicle.
        rebuilt: f64,
    },
    /// The gain makes more force at the typical state amplitudes than the design allowed.
    #[error(
        "{path}: {gain} makes {force_n:.4e} N at the typical state amplitudes, above the force bound {limit_n:.4e} N the design enforced (synthesis.max_typical_force_n): the gain was edited after the design"
    )]
    ForceBound {
        /// File path.
        path: String,
        /// `K` or `lpv.K_high`.
        gain: &'static str,
        /// ‖K·diag(x_typ)‖₂, N.
        force_n: f64,
        /// The recorded bound, N.
        limit_n: f64,
    },
    /// The closed loop's poles are too sensitive for any figure computed from it to be trusted.
    #[error(
        "{path}: ill-conditioned gain: the closed loop's pole condition is {cond:.3e} in the design's state units, above the limit {limit:.0e} (its slow poles, and every norm, cannot be computed from it to a stated accuracy)"
    )]
    IllConditioned {
        /// File path.
        path: String,
        /// κ(V)·‖A‖/min|λ| of A + B K in the design's state units.
        cond: f64,
        /// [`MAX_POLE_CONDITION`].
        limit: f64,
    },
    /// A figure outside the range a design can produce.
    #[error("{path}: {field} = {value} is outside {allowed}")]
    OutOfRange {
        /// File path.
        path: String,
        /// Key.
        field: &'static str,
        /// The value.
        value: String,
        /// The allowed range and why.
        allowed: String,
    },
    /// Designed for other vehicle parameters.
    #[error(
        "{path}: vehicle fingerprint {found} does not match {expected} (the gain was designed for another vehicle, or for the other actuator setting: semi-active and active designs keep different passive damping)"
    )]
    Fingerprint {
        /// File path.
        path: String,
        /// What the caller expects.
        expected: String,
        /// What the file says.
        found: String,
    },
}

/// The file, as stored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainFile {
    /// Must be [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// `hinf` or `nonfragile_hinf`.
    pub kind: String,
    /// `yaw` or `lateral`.
    pub subsystem: String,
    /// State names with units, in the order of K's columns.
    pub states: Vec<String>,
    /// u = K x, N per state unit, one row per input.
    #[serde(rename = "K")]
    pub k: Vec<Vec<f64>>,
    /// Certified bound on ‖T_wz‖∞.
    pub gamma: f64,
    /// Minimal γ before back-off.
    pub gamma_min: f64,
    /// A mixed H2/H∞ design (`[synthesis] objective = "h2"`): the certified bound on the nominal
    /// loop's ‖T_wz‖₂ (white track input of unit intensity).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub h2_bound: Option<f64>,
    /// Petersen multiplier (nonfragile).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub epsilon: Option<f64>,
    /// Perturbation class H (nonfragile), N.
    #[serde(rename = "H", skip_serializing_if = "Option::is_none", default)]
    pub h: Option<Vec<Vec<f64>>>,
    /// Perturbation class E (nonfragile), per state unit.
    #[serde(rename = "E", skip_serializing_if = "Option::is_none", default)]
    pub e: Option<Vec<Vec<f64>>>,
    /// Output weights.
    pub weights: WeightsSection,
    /// A scheduled (LPV) design's second vertex (absent: one gain).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub lpv: Option<LpvSection>,
    /// Frequency shaping of a comfort-weighted design (absent: the paper's unweighted models).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub shaping: Option<ShapingSection>,
    /// Synthesis settings.
    pub synthesis: SynthesisSection,
    /// Vehicle the model came from.
    pub vehicle: VehicleSection,
    /// The design model.
    pub model: ModelSection,
    /// Solver outcome.
    pub solver: SolverSection,
    /// Independent verification figures.
    pub verification: VerificationSection,
    /// What designed the file: the command and the railrig version (absent in files written
    /// before it was recorded).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub recipe: Option<RecipeSection>,
}

/// `[recipe]`: the command line that designed the file, so that it can be designed again.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecipeSection {
    /// The command as typed (`gains design …`, or `gains regenerate …` for the checked-in sets),
    /// each argument quoted where the shell needs it.
    pub command: String,
    /// The railrig version that ran it.
    pub version: String,
}

impl RecipeSection {
    /// The recipe of a command line (`args` from the program name on).
    pub fn of_command(args: impl IntoIterator<Item = String>) -> Self {
        let quoted: Vec<String> = args
            .into_iter()
            .enumerate()
            .map(|(i, a)| {
                // The program as the user would type it, not the path it ran from.
                let a = if i == 0 {
                    Path::new(&a).file_name().map_or(a.clone(), |n| n.to_string_lossy().into_owned())
                } else {
                    a
                };
                if !a.is_empty() && a.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c)) {
                    a
                } else {
                    format!("'{}'", a.replace('\'', "'\\''"))
                }
            })
            .collect();
        Self { command: quoted.join(" "), version: env!("CARGO_PKG_VERSION").into() }
    }
}

/// `[weights]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WeightsSection {
    /// ρ, (m/s²) per N.
    pub rho: f64,
}

/// `[shaping]`: the filters the model is augmented with (`docs/gains.md`). The daemon runs the
/// same comfort filter on the measured acceleration; the loader checks that the stored model's
/// filter blocks are the filters named here.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShapingSection {
    /// `wd` or `sperling`.
    pub weighting: String,
    /// Corner of the track-velocity shaping filter, rad/s.
    pub track_corner_radps: f64,
    /// Weight of the unweighted-acceleration output z₃ (absent or 0: z = [W a, ρu]).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub raw_accel_weight: f64,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

/// `[lpv]`: K(θ) = θ·K + (1 − θ)·K_high, the force weight ρ(θ) = θ·ρ + (1 − θ)·rho_high; γ
/// certifies every θ in [0, 1], also varying in time (one Lyapunov matrix, `docs/gains.md`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LpvSection {
    /// The force weight of the vertex θ = 0, (m/s²)/N.
    pub rho_high: f64,
    /// Certified bound at θ = 0; γ(θ) = θ·gamma + (1 − θ)·gamma_high, and max of the two for θ
    /// varying in time.
    pub gamma_high: f64,
    /// The gain of the vertex θ = 0, N per state unit.
    #[serde(rename = "K_high")]
    pub k_high: Vec<Vec<f64>>,
    /// Verified H∞ norms of the frozen loops at θ = 0, 0.25, 0.5, 0.75, 1.
    pub frozen_norms: Vec<f64>,
}

/// `[synthesis]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SynthesisSection {
    /// N per solver force unit.
    pub u_scale: f64,
    /// Strictness margin δ.
    pub margin: f64,
    /// γ back-off fraction.
    pub backoff: f64,
    /// The margin stage one's γ_min was solved at (`margin` is the final stage's). Absent in
    /// files written before it was recorded.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub gamma_min_margin: Option<f64>,
    /// What stage two minimised at the fixed γ: `h2` (a mixed H2/H∞ design); absent: the gain
    /// bound (`gain_bound`).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub objective: Option<String>,
    /// After the H2 stage the gain was moved on by the certified H2 descent (`synth::descend`):
    /// the recorded H2 bound is then the gain-fixed LMI's. Absent: no descent.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub h2_descent: Option<String>,
    /// The body-velocity gain was derated after the H2 stage (`synth::derate`) to this fraction
    /// of its value, certified at the same γ: the recorded H2 bound is then the gain-fixed
    /// LMI's. Absent: no derating.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub body_velocity_scale: Option<f64>,
    /// The solver's state units: x = diag(state_scale)·x_s (typical amplitudes).
    pub state_scale: Vec<f64>,
    /// The bound the design enforced on ‖K·diag(state_scale)‖₂, N (`--max-typical-force`);
    /// the loader holds the file's gains to it. Files written before it was recorded were
    /// designed under the default.
    #[serde(default = "default_force_bound")]
    pub max_typical_force_n: f64,
    /// The outputs were solved in units of this (`synth::design` retries a numerically hard
    /// problem with z / s); absent: unscaled. `epsilon` and `[solver]`'s eigenvalues are in
    /// those units.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub output_scale: Option<f64>,
}

fn default_force_bound() -> f64 {
    crate::DEFAULT_MAX_TYPICAL_FORCE_N
}

/// `[vehicle]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleSection {
    /// Fingerprint of the design parameters.
    pub fingerprint: String,
    /// Where they came from.
    pub source: String,
    /// The actuator setting the model was built for (`semi-active` or `active`).
    #[serde(default = "semi_active")]
    pub setting: String,
}

fn semi_active() -> String {
    crate::params::Setting::SemiActive.name().into()
}

/// `[model]`: ẋ = A x + B u + B1 w, z = C x + D u + D1 w.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct ModelSection {
    #[serde(rename = "A")]
    pub a: Vec<Vec<f64>>,
    #[serde(rename = "B")]
    pub b: Vec<Vec<f64>>,
    #[serde(rename = "B1")]
    pub b1: Vec<Vec<f64>>,
    #[serde(rename = "C")]
    pub c: Vec<Vec<f64>>,
    #[serde(rename = "D")]
    pub d: Vec<Vec<f64>>,
    #[serde(rename = "D1")]
    pub d1: Vec<Vec<f64>>,
}

/// `[solver]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverSection {
    /// Solver name and version.
    pub name: String,
    /// Final status.
    pub status: String,
    /// Solve time, s.
    pub solve_time_s: f64,
    /// Iterations.
    pub iterations: u32,
    /// Largest eigenvalue of the rebuilt LMI (< 0).
    pub lmi_max_eig: f64,
    /// Smallest eigenvalue of X (> 0).
    pub x_min_eig: f64,
    /// The BLAS under the solves and its kernel set (`openblas_get_config`): a design reproduces
    /// on the same one only (docs/gains.md). Absent in files written before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub blas: Option<String>,
}

/// `[verification]`: figures computed without the LMIs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VerificationSection {
    /// H∞ norm of the nominal closed loop (Hamiltonian iteration).
    pub hinf_norm: f64,
    /// Frequency of its peak, rad/s.
    pub peak_radps: f64,
    /// Closed-loop poles, [re, im].
    pub poles: Vec<[f64; 2]>,
    /// Smallest destabilising gain error in the class's E-norm (ΔK = f E, least ‖f‖), N; for a
    /// regular design E = diag(1/x_typ) (unit-consistent stability radius).
    pub stability_radius_n: f64,
    /// H2 norm of the nominal closed loop by its controllability Gramian (with `h2_bound`).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub h2_norm: Option<f64>,
}

#[cfg(feature = "synthesis")]
fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows()).map(|i| m.row(i).iter().copied().collect()).collect()
}

/// A figure as a reader wants it: plain in the range designs produce, in exponent form beyond.
fn shown(v: f64) -> String {
    if v != 0.0 && !(1e-4..1e6).contains(&v.abs()) { format!("{v:e}") } else { v.to_string() }
}

/// The pole condition ([`analysis::pole_condition`]) of T⁻¹(A + B K)T, T = diag(x_typ): the
/// loop in the solver's state units, where states of different units weigh alike.
pub fn pole_condition(model: &DesignModel, k: &DMatrix<f64>) -> f64 {
    let t = &model.x_typ;
    let a = &model.A + &model.B * k;
    analysis::pole_condition(&DMatrix::from_fn(a.nrows(), a.ncols(), |i, j| a[(i, j)] * t[j] / t[i]))
}

/// The closed loop A + B K in the design's state units (T⁻¹(A + B K)T, T = diag(x_typ)) has
/// a pole condition within [`MAX_POLE_CONDITION`].
fn check_conditioning(path: &str, model: &DesignModel, k: &DMatrix<f64>) -> Result<(), GainFileError> {
    let cond = pole_condition(model, k);
    if cond.is_nan() || cond > MAX_POLE_CONDITION {
        return Err(GainFileError::IllConditioned { path: path.into(), cond, limit: MAX_POLE_CONDITION });
    }
    Ok(())
}

fn matrix(path: &str, field: &'static str, v: &[Vec<f64>], r: usize, c: usize) -> Result<DMatrix<f64>, GainFileError> {
    let got_c = v.first().map_or(0, Vec::len);
    if v.len() != r || v.iter().any(|row| row.len() != c) {
        return Err(GainFileError::Shape {
            path: path.into(),
            field,
            expected: format!("{r}×{c}"),
            got: format!("{}×{}", v.len(), got_c),
        });
    }
    if v.iter().flatten().any(|x| !x.is_finite()) {
        return Err(GainFileError::NonFinite { path: path.into(), field });
    }
    Ok(DMatrix::from_fn(r, c, |i, j| v[i][j]))
}

/// The stored model's filter blocks must be the named filters: the track filter's pole, and the
/// comfort filter's A_c (to 1e-9 relative), so that the filter the daemon runs is the one
/// certified.
fn check_filter_blocks(path: &str, m: &DesignModel, s: &crate::model::Shaping) -> Result<(), GainFileError> {
    let (v, c) = (s.track.filter(), s.weighting.filter());
    let (n0, nv, nc) = (m.base_n(), v.n(), c.n());
    let stored_v = m.A.view((n0, n0), (nv, nv));
    let stored_c = m.A.view((n0 + nv, n0 + nv), (nc, nc));
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0);
    let ok = stored_v.iter().zip(v.A.iter()).all(|(a, b)| close(*a, *b))
        && stored_c.iter().zip(c.A.iter()).all(|(a, b)| close(*a, *b));
    if ok {
        Ok(())
    } else {
        Err(GainFileError::Shape {
            path: path.into(),
            field: "model.A",
            expected: format!("the {} and track filters named in [shaping]", s.weighting.name()),
            got: "other filter blocks".into(),
        })
    }
}

/// A validated gain file, ready to use.
#[allow(non_snake_case)]
#[derive(Debug, Clone, PartialEq)]
pub struct LoadedGains {
    /// Law.
    pub kind: ControllerKind,
    /// The stored design model.
    pub model: DesignModel,
    /// u = K x.
    pub K: DMatrix<f64>,
    /// Certified γ.
    pub gamma: f64,
    /// LPV: the vertex θ = 0's gain and force weight.
    pub K_high: Option<(DMatrix<f64>, f64)>,
    /// Perturbation class (nonfragile).
    pub H: Option<DMatrix<f64>>,
    /// Perturbation class (nonfragile).
    pub E: Option<DMatrix<f64>>,
    /// The file as stored.
    pub file: GainFile,
    /// The file text's fingerprint ([`fileio::fingerprint`]): which version of the file was
    /// loaded, for reports and `rig run --check`.
    pub text_fingerprint: String,
}

/// What [`LoadedGains::reverify`] measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reverified {
    /// The closed loop's H∞ norm (Hamiltonian), recomputed from the stored K and model.
    pub hinf_norm: f64,
    /// The frequency sweep's maximum, the independent check of that norm.
    pub sweep_norm: f64,
    /// A mixed H2/H∞ file: the nominal loop's H2 norm by its Gramian (≤ the certified bound)
    /// and by integration over frequency (the check that shares nothing with it).
    pub h2: Option<(f64, f64)>,
}

impl LoadedGains {
    /// The perturbation class ΔK = H F E the file certifies (nonfragile files).
    pub fn class(&self) -> Option<crate::PerturbationClass> {
        match (&self.H, &self.E) {
            (Some(h), Some(e)) => Some(crate::PerturbationClass { H: h.clone(), E: e.clone() }),
            _ => None,
        }
    }

    /// The eigenvector condition number of the closed loop in the design's state units (the
    /// figure held to [`MAX_POLE_CONDITION`] at load).
    pub fn loop_condition(&self) -> f64 {
        pole_condition(&self.model, &self.K)
    }

    /// The file was designed for `params`: their fingerprint, and the stored model
    /// ([`LoadedGains::check_model`]).
    pub fn check_vehicle(&self, path: &str, params: &crate::DesignParams) -> Result<(), GainFileError> {
        let expected = params.fingerprint();
        if expected != self.file.vehicle.fingerprint {
            return Err(GainFileError::Fingerprint {
                path: path.into(),
                expected,
                found: self.file.vehicle.fingerprint.clone(),
            });
        }
        self.check_model(path, params)
    }

    /// The stored design model is the one `params` give with the file's ρ, typical amplitudes
    /// and shaping, entry by entry (relative 1e-9). A fingerprint says only which vehicle the
    /// file names; this says the matrices are that vehicle's: a gain scaled with its model's B
    /// and D scaled back (K × 1000, B and D ÷ 1000) keeps every norm and every pole, and only
    /// the model itself gives it away.
    pub fn check_model(&self, path: &str, params: &crate::DesignParams) -> Result<(), GainFileError> {
        let shape_err = |e: crate::DesignError| GainFileError::Shape {
            path: path.into(),
            field: "synthesis.state_scale",
            expected: "amplitudes the design model accepts".into(),
            got: e.to_string(),
        };
        let m = &self.model;
        let base = DesignModel::new(m.subsystem, params, crate::Weights { rho: self.file.weights.rho })
            .with_typical_state(&m.x_typ[..m.base_n().min(m.x_typ.len())])
            .map_err(shape_err)?;
        let rebuilt = match m.shaping {
            None => base,
            Some(s) => base.shaped(s).map_err(shape_err)?,
        };
        let typ = |v: &[f64]| DMatrix::from_row_slice(1, v.len(), v);
        let pairs = [
            ("model.A", &m.A, &rebuilt.A),
            ("model.B", &m.B, &rebuilt.B),
            ("model.B1", &m.B1, &rebuilt.B1),
            ("model.C", &m.C, &rebuilt.C),
            ("model.D", &m.D, &rebuilt.D),
            ("model.D1", &m.D1, &rebuilt.D1),
            ("synthesis.state_scale", &typ(&m.x_typ), &typ(&rebuilt.x_typ)),
        ];
        for (field, stored, want) in pairs {
            if stored.shape() != want.shape() {
                return Err(GainFileError::Shape {
                    path: path.into(),
                    field,
                    expected: format!("{}×{}", want.nrows(), want.ncols()),
                    got: format!("{}×{}", stored.nrows(), stored.ncols()),
                });
            }
            // Entries that are zero in the rebuilt model are held to the matrix's own scale.
            let floor = 1e-6 * want.amax();
            for ((i, j), r) in want.iter().enumerate().map(|(k, r)| ((k % want.nrows(), k / want.nrows()), *r)) {
                let s = stored[(i, j)];
                let diff = (s - r).abs();
                if diff.is_nan() || diff > 1e-9 * r.abs().max(floor) {
                    return Err(GainFileError::ModelMismatch {
                        path: path.into(),
                        field,
                        row: i,
                        col: j,
                        stored: s,
                        rebuilt: r,
                    });
                }
            }
        }
        Ok(())
    }

    /// The LMI margin stage one (minimum γ) was solved at: `gamma_min_margin`, or the file's
    /// one margin when the stages shared it.
    pub fn gamma_min_margin(&self) -> f64 {
        self.file.synthesis.gamma_min_margin.unwrap_or(self.file.synthesis.margin)
    }

    /// Re-verifies the certificate from the stored gain and model, without the LMIs, as `gains
    /// check` does: the closed loop's H∞ norm by the Hamiltonian method must be below the
    /// certified γ, a 200-point frequency sweep (which shares nothing with it but σ_max(G(jω)))
    /// must not find more, and the norm must be the one `[verification]` recorded when the file
    /// was written (relative 1e-6) — so a gain or model edited after the design (K × 1000, a
    /// changed row) is refused at load even where it would still be stable. For a scheduled
    /// file the θ = 1 loop is checked here; its frozen loops are `gains check`'s.
    pub fn reverify(&self, path: &str) -> Result<Reverified, GainFileError> {
        let bad = |reason: String| GainFileError::Certificate { path: path.into(), reason };
        // False for NaN: a figure that is not a number never passes.
        let within = |x: f64, bound: f64| x <= bound;
        let (a, b, c, d) = self.model.closed_loop(&self.K);
        let norm = analysis::hinf_norm(&a, &b, &c, &d)
            .ok_or_else(|| bad("the closed loop's H-inf norm cannot be computed (unstable or singular)".into()))?;
        if !within(norm.value, self.gamma * (1.0 + 1e-9)) {
            return Err(bad(format!(
                "its H-inf norm is {:.6}, above the certified gamma {:.6}",
                norm.value, self.gamma
            )));
        }
        let sweep = analysis::sweep_norm(&a, &b, &c, &d, 200);
        if !within(sweep.value, norm.value * (1.0 + 1e-6)) {
            return Err(bad(format!(
                "a frequency sweep finds {:.6} at {:.3} rad/s, above the Hamiltonian norm {:.6}",
                sweep.value, sweep.peak_radps, norm.value
            )));
        }
        let recorded = self.file.verification.hinf_norm;
        if !within((norm.value - recorded).abs(), 1e-6 * recorded.abs().max(norm.value)) {
            return Err(bad(format!(
                "its loop's H-inf norm is {:.6}, the file recorded {recorded:.6} when it was verified: K or the model was changed after the design",
                norm.value
            )));
        }
        let h2 = match self.file.h2_bound {
            None => None,
            Some(bound) => {
                let gramian = crate::h2::h2_norm(&a, &b, &c)
                    .ok_or_else(|| bad("the closed loop's H2 norm cannot be computed".into()))?;
                if !within(gramian, bound * (1.0 + 1e-9)) {
                    return Err(bad(format!("its H2 norm is {gramian:.6}, above the certified bound {bound:.6}")));
                }
                let by_frequency = crate::h2::h2_norm_by_frequency(&a, &b, &c, 400);
                if !within((by_frequency / gramian - 1.0).abs(), 1e-3) {
                    return Err(bad(format!(
                        "its H2 norm is {gramian:.6} by the Gramian but {by_frequency:.6} by integration over frequency"
                    )));
                }
                let recorded = self.file.verification.h2_norm.unwrap_or(f64::NAN);
                if !within((gramian - recorded).abs(), 1e-6 * gramian) {
                    return Err(bad(format!(
                        "its loop's H2 norm is {gramian:.6}, the file recorded {recorded:.6}: K or the model was changed after the design"
                    )));
                }
                Some((gramian, by_frequency))
            }
        };
        Ok(Reverified { hinf_norm: norm.value, sweep_norm: sweep.value, h2 })
    }
}

impl GainFile {
    /// The file for a certified design, with its verification figures computed here.
    #[cfg(feature = "synthesis")]
    pub fn from_design(d: &Design, fingerprint: &str, source: &str, setting: crate::params::Setting) -> Self {
        let (a, b, c, dd) = d.model.closed_loop(&d.K);
        let norm = analysis::hinf_norm(&a, &b, &c, &dd);
        let poles = analysis::eigenvalues(&a).iter().map(|z| [z.re, z.im]).collect();
        // The radius in the class's own norm (its E), the default weighting for a regular design.
        let e = d.class.as_ref().map_or_else(|| crate::class::PerturbationClass::weighting(&d.model), |c| c.E.clone());
        let radius = analysis::stability_radius(&d.model, &d.K, &e).map_or(f64::INFINITY, |r| r.radius);
        Self {
            schema_version: SCHEMA_VERSION,
            kind: d.kind.name().into(),
            subsystem: d.model.subsystem.name().into(),
            states: d.model.state_names(),
            k: rows(&d.K),
            gamma: d.gamma,
            gamma_min: d.gamma_min,
            h2_bound: d.h2_bound,
            epsilon: d.epsilon,
            h: d.class.as_ref().map(|c| rows(&c.H)),
            lpv: d.K_high.as_ref().map(|k| LpvSection {
                rho_high: d.settings.lpv_rho_high.unwrap_or(f64::NAN),
                gamma_high: d.gamma_high.unwrap_or(f64::NAN),
                k_high: rows(k),
                frozen_norms: d.lpv_norms.clone(),
            }),
            e: d.class.as_ref().map(|c| rows(&c.E)),
            weights: WeightsSection { rho: d.model.D[(1, 0)] },
            shaping: d.model.shaping.map(|s| ShapingSection {
                weighting: s.weighting.name().into(),
                track_corner_radps: s.track.corner_radps,
                raw_accel_weight: s.raw_accel_weight,
            }),
            synthesis: SynthesisSection {
                u_scale: d.settings.u_scale,
                margin: d.settings.margin,
                backoff: d.settings.backoff,
                gamma_min_margin: Some(d.gamma_min_margin),
                objective: (d.settings.objective != crate::synth::SecondStage::GainBound)
                    .then(|| d.settings.objective.name().into()),
                h2_descent: (d.settings.h2_descent != crate::synth::H2Descent::Off)
                    .then(|| d.settings.h2_descent.name().into()),
                body_velocity_scale: d.derate.map(|r| r.reached),
                state_scale: d.model.x_typ.clone(),
                max_typical_force_n: d.settings.max_typical_force_n,
                output_scale: (d.output_scale != 1.0).then_some(d.output_scale),
            },
            vehicle: VehicleSection {
                fingerprint: fingerprint.into(),
                source: source.into(),
                setting: setting.name().into(),
            },
            model: ModelSection {
                a: rows(&d.model.A),
                b: rows(&d.model.B),
                b1: rows(&d.model.B1),
                c: rows(&d.model.C),
                d: rows(&d.model.D),
                d1: rows(&d.model.D1),
            },
            solver: SolverSection {
                name: "clarabel 0.11.1".into(),
                status: d.status.clone(),
                solve_time_s: d.solve_time_s,
                iterations: d.iterations,
                lmi_max_eig: d.lmi_max_eig,
                x_min_eig: d.x_min_eig,
                blas: Some(crate::lmi::blas_config()),
            },
            verification: VerificationSection {
                hinf_norm: norm.map_or(f64::INFINITY, |n| n.value),
                peak_radps: norm.map_or(0.0, |n| n.peak_radps),
                poles,
                stability_radius_n: radius,
                h2_norm: d.h2_norm,
            },
            recipe: None,
        }
    }

    /// TOML text with a header comment.
    pub fn to_toml(&self) -> Result<String, GainFileError> {
        let body = toml::to_string(self)
            .map_err(|e| GainFileError::Parse { path: "<gain file>".into(), message: e.to_string() })?;
        Ok(format!(
            "# railrig gain file: {} for the {} subsystem. Written by `gains design`; re-verify with `gains check`.\n\
             # u = K x in newtons; states and units in `states`. gamma certifies ||T_wz||inf < gamma.\n{body}",
            self.kind, self.subsystem
        ))
    }

    /// Writes the file (only after everything above succeeded: no partial files), and only if
    /// the loader accepts it: a design the daemon would refuse (an ill-conditioned loop, a
    /// force beyond its bound) is refused here with the loader's reason, not written.
    pub fn save(&self, path: &Path) -> Result<(), GainFileError> {
        let text = self.to_toml()?;
        Self::parse(&text, &path.display().to_string(), None)?;
        fileio::write_atomic(path, text)
            .map_err(|e| GainFileError::Io { path: path.display().to_string(), message: e.to_string() })
    }

    /// Parses and validates gain-file text; `expected_fingerprint` checks the vehicle.
    pub fn parse(text: &str, path: &str, expected_fingerprint: Option<&str>) -> Result<LoadedGains, GainFileError> {
        if let Ok(v) = toml::from_str::<toml::Value>(text)
            && let Some(found) = v.get("schema_version").and_then(toml::Value::as_integer)
            && found != i64::from(SCHEMA_VERSION)
        {
            return Err(GainFileError::SchemaVersion { path: path.into(), found: found.max(0) as u32 });
        }
        let f: GainFile = toml::from_str(text)
            .map_err(|e| GainFileError::Parse { path: path.into(), message: fileio::toml_error(text, &e) })?;
        let mut g = f.validate(path, expected_fingerprint)?;
        g.text_fingerprint = fileio::fingerprint(text.as_bytes());
        Ok(g)
    }

    /// Reads and validates a gain file.
    pub fn load(path: &Path, expected_fingerprint: Option<&str>) -> Result<LoadedGains, GainFileError> {
        let shown = path.display().to_string();
        let text = fileio::read_text(path, fileio::TEXT_MAX_BYTES)
            .map_err(|e| GainFileError::Io { path: shown.clone(), message: e.to_string() })?;
        Self::parse(&text, &shown, expected_fingerprint)
    }

    /// Reads a file that must have been designed for `params` (the vehicle in the file's
    /// actuator setting): their fingerprint, and the stored design model rebuilt from them
    /// entry by entry ([`LoadedGains::check_model`]).
    pub fn load_for(path: &Path, params: &crate::DesignParams) -> Result<LoadedGains, GainFileError> {
        let g = Self::load(path, None)?;
        g.check_vehicle(&path.display().to_string(), params)?;
        Ok(g)
    }

    /// The comfort shaping the file records, checked (`None`: an unshaped design).
    fn shaping_of(&self, path: &str) -> Result<Option<crate::model::Shaping>, GainFileError> {
        let unknown = |field, value: &str| GainFileError::Unknown { path: path.into(), field, value: value.into() };
        Ok(match &self.shaping {
            None => None,
            Some(s) => {
                let weighting = crate::weighting::ComfortWeighting::parse(&s.weighting)
                    .ok_or_else(|| unknown("shaping.weighting", &s.weighting))?;
                if !(s.track_corner_radps.is_finite() && s.track_corner_radps > 0.0) {
                    return Err(GainFileError::NonFinite { path: path.into(), field: "shaping.track_corner_radps" });
                }
                if !crate::model::Shaping::raw_accel_weight_ok(s.raw_accel_weight) {
                    return Err(GainFileError::Shape {
                        path: path.into(),
                        field: "shaping.raw_accel_weight",
                        expected: "a weight in [0, 100]".into(),
                        got: s.raw_accel_weight.to_string(),
                    });
                }
                Some(crate::model::Shaping {
                    weighting,
                    track: crate::weighting::TrackShaping { corner_radps: s.track_corner_radps },
                    raw_accel_weight: s.raw_accel_weight,
                })
            }
        })
    }

    /// The synthesis options the file records agree with each other and with the model: an H2
    /// bound exactly for an H2 objective (on a model with D1 = 0), the descent and the derating
    /// only after an H2 stage.
    fn check_synthesis(&self, path: &str, model: &DesignModel) -> Result<(), GainFileError> {
        let unknown = |field, value: &str| GainFileError::Unknown { path: path.into(), field, value: value.into() };
        match (self.synthesis.objective.as_deref(), self.h2_bound) {
            (None | Some("gain_bound"), None) => {}
            (Some("h2"), Some(b)) if b.is_finite() && b > 0.0 && model.D1.iter().all(|x| *x == 0.0) => {}
            (Some("h2"), _) => {
                return Err(GainFileError::Shape {
                    path: path.into(),
                    field: "h2_bound",
                    expected: "a finite bound > 0 on a model with D1 = 0 (objective = \"h2\")".into(),
                    got: format!("{:?}", self.h2_bound),
                });
            }
            (None | Some("gain_bound"), Some(_)) => {
                return Err(GainFileError::Shape {
                    path: path.into(),
                    field: "h2_bound",
                    expected: "absent (synthesis.objective is not \"h2\")".into(),
                    got: "present".into(),
                });
            }
            (Some(other), _) => return Err(unknown("synthesis.objective", other)),
        }
        if let Some(d) = &self.synthesis.h2_descent {
            if !matches!(d.as_str(), "segment" | "gradient") {
                return Err(unknown("synthesis.h2_descent", d));
            }
            if self.synthesis.objective.as_deref() != Some("h2") {
                return Err(GainFileError::Shape {
                    path: path.into(),
                    field: "synthesis.h2_descent",
                    expected: "only with objective = \"h2\" (the descent starts from an H2 stage)".into(),
                    got: d.clone(),
                });
            }
        }
        if let Some(scale) = self.synthesis.body_velocity_scale {
            if !(scale.is_finite() && scale > 0.0 && scale <= 1.0) {
                return Err(GainFileError::Shape {
                    path: path.into(),
                    field: "synthesis.body_velocity_scale",
                    expected: "in (0, 1]".into(),
                    got: scale.to_string(),
                });
            }
            if self.synthesis.objective.as_deref() != Some("h2") {
                return Err(GainFileError::Shape {
                    path: path.into(),
                    field: "synthesis.body_velocity_scale",
                    expected: "only with objective = \"h2\" (the derating moves an H2 stage's gain)".into(),
                    got: scale.to_string(),
                });
            }
        }
        Ok(())
    }

    /// A nonfragile file's class matrices H (1 × k) and E (k × n), both required; none for a
    /// regular file.
    #[allow(non_snake_case, clippy::type_complexity)]
    fn class_matrices(
        &self,
        path: &str,
        kind: ControllerKind,
        n: usize,
    ) -> Result<(Option<DMatrix<f64>>, Option<DMatrix<f64>>), GainFileError> {
        Ok(match kind {
            ControllerKind::HInf => (None, None),
            ControllerKind::NonfragileHInf => {
                let missing = |field| GainFileError::Shape {
                    path: path.into(),
                    field,
                    expected: "present".into(),
                    got: "missing".into(),
                };
                let h = self.h.as_ref().ok_or_else(|| missing("H"))?;
                let e = self.e.as_ref().ok_or_else(|| missing("E"))?;
                let k = h.first().map_or(0, Vec::len);
                // ΔK = H F E has at most n independent directions: a larger class adds nothing
                // but work (a 1 × 100 000 H would make every fragility figure take minutes).
                for (field, size) in [("H", k), ("E", e.len())] {
                    if !(1..=n).contains(&size) {
                        return Err(GainFileError::Shape {
                            path: path.into(),
                            field,
                            expected: format!("a class of 1 to {n} directions (the state count)"),
                            got: format!("{size} directions"),
                        });
                    }
                }
                let H = matrix(path, "H", h, 1, k.max(1))?;
                let E = matrix(path, "E", e, e.len().max(1), n)?;
                (Some(H), Some(E))
            }
        })
    }

    /// γ as a design makes it: finite, at most [`MAX_GAMMA_OVER_NORM`](crate::MAX_GAMMA_OVER_NORM)
    /// times the loop's recorded norm, and the recorded back-off above γ_min (exactly (1 + back-off)·γ_min; with no back-off, at most
    /// [`GAMMA_LOSS_TOL`](crate::GAMMA_LOSS_TOL) above it).
    fn check_gamma(&self, path: &str) -> Result<(), GainFileError> {
        let out = |field, value: f64, allowed: String| GainFileError::OutOfRange {
            path: path.into(),
            field,
            value: shown(value),
            allowed,
        };
        let norm = self.verification.hinf_norm;
        for (field, v) in [("gamma", self.gamma), ("gamma_min", self.gamma_min), ("verification.hinf_norm", norm)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(GainFileError::NonFinite { path: path.into(), field });
            }
        }
        // Against the recorded norm, which `reverify` holds to the recomputed one.
        let cap = crate::MAX_GAMMA_OVER_NORM * norm;
        if self.gamma > cap {
            return Err(out(
                "gamma",
                self.gamma,
                format!(
                    "(0, {}] = {:e} x the loop's H-inf norm {norm}: a larger bound certifies nothing",
                    shown(cap),
                    crate::MAX_GAMMA_OVER_NORM
                ),
            ));
        }
        let b = self.synthesis.backoff;
        if !(b.is_finite() && (0.0..=crate::MAX_BACKOFF).contains(&b)) {
            return Err(out("synthesis.backoff", b, format!("[0, {}]", crate::MAX_BACKOFF)));
        }
        // Stage two's γ is the solver's variable held at (1 + back-off)·γ_min by an equality it
        // meets to its tolerance (2e-6 of γ measured on outputs scaled by 1e4).
        let slack = if b > 0.0 { 1e-5 } else { crate::GAMMA_LOSS_TOL };
        let (lo, hi) = (self.gamma_min * (1.0 - 1e-5), self.gamma_min * (1.0 + b) * (1.0 + slack));
        if !(lo..=hi).contains(&self.gamma) {
            return Err(out(
                "gamma",
                self.gamma,
                format!("[{lo}, {hi}]: gamma_min {} with back-off {b}", self.gamma_min),
            ));
        }
        if let Some(l) = &self.lpv
            && !(l.gamma_high.is_finite() && l.gamma_high > 0.0 && l.gamma_high <= cap)
        {
            return Err(out("lpv.gamma_high", l.gamma_high, format!("(0, {}]", shown(cap))));
        }
        Ok(())
    }

    /// ‖K·diag(x_typ)‖₂ within the bound the design enforced: a gain scaled after the design
    /// is refused by the physical figure it changes, before any norm is computed.
    fn check_force(
        &self,
        path: &str,
        gain: &'static str,
        model: &DesignModel,
        k: &DMatrix<f64>,
    ) -> Result<(), GainFileError> {
        let limit_n = self.synthesis.max_typical_force_n;
        if !(limit_n.is_finite() && limit_n > 0.0) {
            return Err(GainFileError::OutOfRange {
                path: path.into(),
                field: "synthesis.max_typical_force_n",
                value: shown(limit_n),
                allowed: "finite and > 0 N".into(),
            });
        }
        let force_n =
            analysis::norm2(&(k * DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&model.x_typ))));
        if force_n.is_nan() || force_n > limit_n * (1.0 + 1e-9) {
            return Err(GainFileError::ForceBound { path: path.into(), gain, force_n, limit_n });
        }
        Ok(())
    }

    #[allow(non_snake_case)]
    fn validate(self, path: &str, expected_fingerprint: Option<&str>) -> Result<LoadedGains, GainFileError> {
        let unknown = |field, value: &str| GainFileError::Unknown { path: path.into(), field, value: value.into() };
        let kind = ControllerKind::parse(&self.kind).ok_or_else(|| unknown("kind", &self.kind))?;
        let subsystem = Subsystem::parse(&self.subsystem).ok_or_else(|| unknown("subsystem", &self.subsystem))?;
        let shaping = self.shaping_of(path)?;
        let names = {
            let probe = DesignModel {
                subsystem,
                A: DMatrix::zeros(0, 0),
                B: DMatrix::zeros(0, 0),
                B1: DMatrix::zeros(0, 0),
                C: DMatrix::zeros(0, 0),
                D: DMatrix::zeros(0, 0),
                D1: DMatrix::zeros(0, 0),
                x_typ: Vec::new(),
                shaping,
            };
            probe.state_names()
        };
        let n = names.len();
        if self.states != names {
            return Err(GainFileError::Shape {
                path: path.into(),
                field: "states",
                expected: format!("{names:?}"),
                got: format!("{:?}", self.states),
            });
        }
        let K = matrix(path, "K", &self.k, 1, n)?;
        let nz = shaping.map_or(2, |s| s.z_rows());
        let model = DesignModel {
            subsystem,
            A: matrix(path, "model.A", &self.model.a, n, n)?,
            B: matrix(path, "model.B", &self.model.b, n, 1)?,
            B1: matrix(path, "model.B1", &self.model.b1, n, 1)?,
            C: matrix(path, "model.C", &self.model.c, nz, n)?,
            D: matrix(path, "model.D", &self.model.d, nz, 1)?,
            D1: matrix(path, "model.D1", &self.model.d1, nz, 1)?,
            x_typ: self.synthesis.state_scale.clone(),
            shaping,
        };
        if let Some(sh) = &shaping {
            check_filter_blocks(path, &model, sh)?;
        }
        if model.x_typ.len() != n || model.x_typ.iter().any(|x| !(x.is_finite() && *x > 0.0)) {
            return Err(GainFileError::Shape {
                path: path.into(),
                field: "synthesis.state_scale",
                expected: format!("{n} finite values > 0"),
                got: format!("{:?}", model.x_typ),
            });
        }
        self.check_synthesis(path, &model)?;
        self.check_gamma(path)?;
        let (H, E) = self.class_matrices(path, kind, n)?;
        // The force first: it is what an edited gain changes for certain, stable or not.
        self.check_force(path, "K", &model, &K)?;
        // Conditioning before stability: on an ill-conditioned loop the poles themselves are
        // rounding, and "stable" would be a guess.
        check_conditioning(path, &model, &K)?;
        let max_real = analysis::spectral_abscissa(&(&model.A + &model.B * &K));
        if max_real.is_nan() || max_real >= 0.0 {
            return Err(GainFileError::Unstable { path: path.into(), max_real });
        }
        let K_high = match &self.lpv {
            None => None,
            Some(l) => {
                let k2 = matrix(path, "lpv.K_high", &l.k_high, 1, n)?;
                self.check_force(path, "lpv.K_high", &model, &k2)?;
                if !(l.rho_high.is_finite() && l.rho_high > self.weights.rho) {
                    return Err(GainFileError::NonFinite { path: path.into(), field: "lpv.rho_high" });
                }
                // The vertex and the midpoint must be stable on the stored model too.
                for k in [k2.clone(), (&K + &k2) * 0.5] {
                    check_conditioning(path, &model, &k)?;
                    let max_real = analysis::spectral_abscissa(&(&model.A + &model.B * &k));
                    if max_real.is_nan() || max_real >= 0.0 {
                        return Err(GainFileError::Unstable { path: path.into(), max_real });
                    }
                }
                Some((k2, l.rho_high))
            }
        };
        if let Some(expected) = expected_fingerprint
            && expected != self.vehicle.fingerprint
        {
            return Err(GainFileError::Fingerprint {
                path: path.into(),
                expected: expected.into(),
                found: self.vehicle.fingerprint.clone(),
            });
        }
        Ok(LoadedGains { kind, model, K, gamma: self.gamma, K_high, H, E, file: self, text_fingerprint: String::new() })
    }
}
