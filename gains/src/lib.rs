//! Offline design of the railrig controllers: the paper's LMI conditions, solved with Clarabel,
//! certified, and checked by analysis that does not use the LMIs.
//!
//! - [`model`]: the yaw (2-state) and lateral/roll (4-state) design models of the paper;
//! - [`synth`]: regular and robust nonfragile H∞ state feedback (the corrected LMI, see
//!   [`lmi`] and `docs/gains.md`);
//! - [`analysis`]: poles, zeros, H∞ norm by Hamiltonian iteration, stability radius, fragility;
//! - [`riccati`]: the regular state-feedback optimum by a Riccati γ-iteration (no LMI, no solver);
//! - [`h2`]: the LQ optimum and the H2 norm (Gramian, frequency integral) of mixed H2/H∞ designs;
//! - [`gainfile`]: the versioned TOML gain files the daemon loads.
//!
//! The solver (Clarabel, which links OpenBLAS) sits behind the default feature `synthesis`;
//! users that only load and analyse gain files, like the daemon, build without it.
//!
//! ```
//! use gains::{ControllerKind, DesignModel, DesignParams, Subsystem, SynthesisSettings, Weights};
//!
//! let p = DesignParams::from_vehicle_toml(include_str!("../../plant-emulator/vehicles/default.toml")).unwrap();
//! let model = DesignModel::new(Subsystem::Yaw, &p, Weights::default());
//! let d = gains::design(&model, ControllerKind::HInf, None, SynthesisSettings::default()).unwrap();
//! let (a, b, c, dd) = model.closed_loop(&d.K);
//! let norm = gains::analysis::hinf_norm(&a, &b, &c, &dd).unwrap();
//! assert!(norm.value <= d.gamma);
//! ```
#![deny(missing_docs)]

pub mod analysis;
pub mod class;
#[cfg(feature = "synthesis")]
pub mod commands;
pub mod gainfile;
pub mod h2;
#[cfg(feature = "synthesis")]
pub mod lmi;
pub mod model;
pub mod params;
pub mod response;
pub mod riccati;
pub mod subsystem;
#[cfg(feature = "synthesis")]
pub mod synth;
pub mod weighting;

pub use class::{ControllerKind, PerturbationClass};
pub use gainfile::{GainFile, GainFileError, LoadedGains, Reverified};
pub use model::{DesignModel, Subsystem, Weights};
pub use params::DesignParams;
#[cfg(feature = "synthesis")]
pub use synth::{Design, H2Descent, SecondStage, SynthesisSettings, design};

/// The largest back-off: γ up to 101 × γ_min (an H2 design that lets the H∞ bound go far to
/// approach the LQ optimum; beyond that the H∞ certificate says nothing).
pub const MAX_BACKOFF: f64 = 100.0;

/// Stage one's γ may rise by at most this fraction when its margin is widened for a certificate
/// (back-off 0 only: with a back-off, stage one's γ is kept and only stage two is re-solved).
pub const GAMMA_LOSS_TOL: f64 = 1e-4; // keep in step with the message of DesignError::GammaInflated

/// The largest γ a gain file may certify, as a multiple of its loop's own verified H∞ norm.
/// Designs measure 1.0 to 8 (the checked-in set; ρ = 1 with classes of 1 to 10 kN: 1.1 to 2.7),
/// and the largest back-off (γ = 101·γ_min) stays below it; a bound a thousand times the loop's
/// norm certifies nothing the nominal figure does not, so a file claiming one is refused.
pub const MAX_GAMMA_OVER_NORM: f64 = 1e3;

/// The default bound on ‖K·diag(x_typ)‖₂, N: the force the gain makes at the typical state
/// amplitudes (`gains design --max-typical-force`). Files written before the bound was recorded
/// were designed under it.
pub const DEFAULT_MAX_TYPICAL_FORCE_N: f64 = 1e6;

/// Why a design failed. The CLI prints these and writes no file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignError {
    /// The vehicle file could not be read or parsed.
    #[error("vehicle file: {0}")]
    Vehicle(String),
    /// A physical parameter is not finite and positive.
    #[error("parameter {name} = {value}: must be finite and > 0")]
    BadParameter {
        /// Paper symbol.
        name: &'static str,
        /// Offending value.
        value: f64,
    },
    /// A model matrix has NaN or infinite entries.
    #[error("model matrix {0} has non-finite entries")]
    NonFinite(&'static str),
    /// Matrix shapes do not fit.
    #[error("dimension mismatch: {0}")]
    Dimensions(String),
    /// Nonfragile design without a perturbation class.
    #[error("a nonfragile design needs a perturbation class (H, E)")]
    MissingClass,
    /// The H2 norm of the loop with the gain as written is above the bound the LMIs certified.
    #[error("the closed loop's H2 norm {norm:.6} (Gramian) is above the certified bound {bound:.6}")]
    H2AboveBound {
        /// Measured.
        norm: f64,
        /// Certified.
        bound: f64,
    },
    /// Settings out of range.
    #[error("bad synthesis settings: {0}")]
    BadSettings(String),
    /// The LMIs have no solution: no controller of this kind achieves any γ (for this class).
    #[error(
        "infeasible ({stage}): the solver returned {status}; for a nonfragile design, try a smaller perturbation class"
    )]
    Infeasible {
        /// Which stage.
        stage: &'static str,
        /// Clarabel's status.
        status: String,
    },
    /// No output scaling gave the solver a solution: numerical trouble, not a verdict on the
    /// problem (only a verified infeasibility of stage one is that).
    #[error(
        "numerical trouble: no certified solution at any output scaling tried (not proven infeasible: the class or gamma may well be achievable; try another --rho, --backoff or --typical-state): {attempts}"
    )]
    Numerical {
        /// Each scaling and its outcome.
        attempts: String,
    },
    /// The solver stopped without a solution.
    #[error("solver failed ({stage}): {status}")]
    SolverFailed {
        /// Which stage.
        stage: &'static str,
        /// Clarabel's status.
        status: String,
    },
    /// The solution does not satisfy the LMI when checked.
    #[error(
        "solution not certified: largest LMI eigenvalue {lmi_max_eig:e} (must be < 0), smallest eigenvalue of X {x_min_eig:e} (must be > 0)"
    )]
    Uncertified {
        /// Largest eigenvalue of the rebuilt LMI.
        lmi_max_eig: f64,
        /// Smallest eigenvalue of X.
        x_min_eig: f64,
    },
    /// X is singular: K = Y X⁻¹ does not exist.
    #[error("X is singular: no gain")]
    SingularX,
    /// Widening the margin for a certificate raised γ above γ_min by more than the tolerance.
    #[error(
        "gamma {gamma:.6} at margin {margin:.0e} is above gamma_min {gamma_min:.6} by more than {tol:e}: the certificate would cost performance unnoticed; use a back-off (--backoff 0.01)",
        tol = 1e-4
    )]
    GammaInflated {
        /// Stage one's optimum.
        gamma_min: f64,
        /// γ where the certificate held.
        gamma: f64,
        /// That margin.
        margin: f64,
    },
    /// No margin gave a certified solution of the final stage; stage one's γ is reported.
    #[error("no certified solution (gamma_min {gamma_min:.6} kept, not widened): {attempts}")]
    NotCertified {
        /// Stage one's optimum.
        gamma_min: f64,
        /// Each attempt's margin and outcome.
        attempts: String,
    },
    /// The gain as computed (K = Y X⁻¹ in floating point) does not reach the certified γ.
    #[error(
        "the computed gain's verified H-inf norm {norm:.9} is above the certified gamma {gamma:.9}: X is too ill-conditioned for K = Y X^-1 (use a back-off or a larger rho)"
    )]
    NormAboveGamma {
        /// Hamiltonian norm of the closed loop with the computed gain (inf if unstable).
        norm: f64,
        /// The certified γ.
        gamma: f64,
    },
    /// The gain's force at the typical state amplitudes exceeds the bound.
    #[error(
        "the gain makes {force_n:.3e} N at the typical state amplitudes, above the bound {limit_n:.3e} N (back-off {backoff}): at gamma_min the gain is not unique and grows without bound; use a back-off > 0 (default 0.01), a larger rho, or raise --max-typical-force"
    )]
    GainTooLarge {
        /// ‖K·diag(x_typ)‖₂.
        force_n: f64,
        /// The bound.
        limit_n: f64,
        /// Back-off used.
        backoff: f64,
    },
}

impl DesignError {
    /// Whether the solver, not the problem, stopped the design: a stop without a solution, a
    /// solution that is not certified, or an infeasibility of a stage whose γ came from stage
    /// one's uncertified optimum (a γ_min below the true one makes stage two infeasible at its
    /// back-off). These a design retries at another output scaling. Stage one's verified
    /// infeasibility (no γ at all) is the problem's.
    pub fn is_numerical(&self) -> bool {
        match self {
            DesignError::SolverFailed { .. }
            | DesignError::NotCertified { .. }
            | DesignError::Uncertified { .. }
            | DesignError::SingularX => true,
            DesignError::Infeasible { stage, .. } => *stage != "minimise gamma",
            _ => false,
        }
    }

    /// Whether the problem itself has no solution: stage one infeasible with its certificate
    /// checked.
    pub fn is_infeasible(&self) -> bool {
        matches!(self, DesignError::Infeasible { stage: "minimise gamma", .. })
    }
}
