//! The names every user of a gain file needs, without the solver: the controller kinds and the
//! gain-perturbation class.

use nalgebra::DMatrix;

use crate::model::DesignModel;

/// Which law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ControllerKind {
    /// Conventional (regular) H∞ state feedback.
    HInf,
    /// Robust nonfragile H∞ state feedback against ΔK = H F E, FᵀF ≤ I.
    NonfragileHInf,
}

impl ControllerKind {
    /// Name in gain files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::HInf => "hinf",
            Self::NonfragileHInf => "nonfragile_hinf",
        }
    }

    /// Parses a name (`hinf`, `nonfragile_hinf` or `nonfragile`).
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "hinf" => Some(Self::HInf),
            "nonfragile_hinf" | "nonfragile" => Some(Self::NonfragileHInf),
            _ => None,
        }
    }
}

/// The additive gain-perturbation class ΔK = H F E, FᵀF ≤ I (SI: H in N, E per state unit).
#[allow(non_snake_case)]
#[derive(Debug, Clone, PartialEq)]
pub struct PerturbationClass {
    /// m × k.
    pub H: DMatrix<f64>,
    /// k' × n.
    pub E: DMatrix<f64>,
}

impl PerturbationClass {
    /// ΔK = h·F·diag(1/x_typ): gain errors that produce up to about h newtons at the typical state
    /// amplitudes of the subsystem — unit-consistent across states.
    pub fn scaled_ball(model: &DesignModel, h: f64) -> Self {
        let x = &model.x_typ;
        Self {
            H: DMatrix::from_element(model.m(), 1, h),
            E: DMatrix::from_fn(x.len(), x.len(), |i, j| if i == j { 1.0 / x[i] } else { 0.0 }),
        }
    }

    /// The weighting E of [`PerturbationClass::scaled_ball`] alone (for stability radii in the
    /// class's own norm).
    pub fn weighting(model: &DesignModel) -> DMatrix<f64> {
        Self::scaled_ball(model, 1.0).E
    }

    /// ΔK = H F E with H = h (one column) and E = I: gain errors of up to h newtons per SI state
    /// unit in any direction (mixes units; for comparison with papers that state it so).
    pub fn identity_ball(model: &DesignModel, h: f64) -> Self {
        Self { H: DMatrix::from_element(model.m(), 1, h), E: DMatrix::identity(model.n(), model.n()) }
    }

    /// ‖H‖₂, N: the class's size. For single-input loops the class holds a destabilising gain
    /// error exactly when this reaches the stability radius in E's norm
    /// ([`crate::analysis::stability_radius`] with this E): ΔK = H F E puts a pole at jω iff
    /// (H F) E g(jω) = 1, and the least ‖F‖ doing so is the least ‖f‖ with f E g = 1 over ‖H‖.
    pub fn size_n(&self) -> f64 {
        crate::analysis::norm2(&self.H)
    }

    /// Checks shapes against the model and that every entry is finite.
    pub fn check(&self, model: &DesignModel) -> Result<(), crate::DesignError> {
        let ok = self.H.nrows() == model.m()
            && self.H.ncols() >= 1
            && self.E.ncols() == model.n()
            && self.E.nrows() >= 1
            && self.H.iter().chain(self.E.iter()).all(|x| x.is_finite());
        if ok && self.size_n() > 0.0 && crate::analysis::norm2(&self.E) > 0.0 {
            return Ok(());
        }
        Err(crate::DesignError::Dimensions(format!(
            "H must be {}×k and E k'×{}, finite and nonzero; got H {}×{}, E {}×{}",
            model.m(),
            model.n(),
            self.H.nrows(),
            self.H.ncols(),
            self.E.nrows(),
            self.E.ncols()
        )))
    }
}
