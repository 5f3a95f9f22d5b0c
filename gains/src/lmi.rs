//! The bounded-real LMIs of the paper, assembled numerically and solved with Clarabel.
//!
//! One function builds each LMI's matrix from values of the decision variables
//! ([`brl_matrix`]); the solver's data are extracted from it (the LMI is affine in the
//! variables) and the certificate check after the solve evaluates the very same function. So what
//! is solved and what is verified cannot drift apart.
//!
//! Regular H∞ state feedback (X = P⁻¹, Y = K X):
//!
//! ```text
//! [ AX + XAᵀ + BY + YᵀBᵀ   B1    (CX + DY)ᵀ ]
//! [ *                      −γI   D1ᵀ        ]  < 0,  X > 0
//! [ *                      *     −γI        ]
//! ```
//!
//! Robust nonfragile, K̂ = K + H F E with FᵀF ≤ I. The bounded-real LMI of the perturbed loop is
//! M0 + ΓFΛ + (ΓFΛ)ᵀ < 0 with Γ = [BH; 0; DH], Λ = [EX, 0, 0]; Petersen's lemma makes
//! M0 + εΓΓᵀ + ε⁻¹ΛᵀΛ < 0 sufficient, and its Schur form is
//!
//! ```text
//! [ Ψ   B1    (CX + DY)ᵀ   εBH    XEᵀ ]
//! [ *   −γI   D1ᵀ          0      0   ]
//! [ *   *     −γI          εDH    0   ]  < 0.
//! [ *   *     *            −εI    0   ]
//! [ *   *     *            *      −εI ]
//! ```
//!
//! The paper prints BH and DH without ε: that form implies the true condition only for ε ≤ 1,
//! and solved as printed it returns a large ε and a "nonfragile" gain that the class it claims to
//! certify destabilises (docs/gains.md).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::DMatrix;

/// A design model in solver units (force scaled by `u_scale`).
#[allow(non_snake_case, missing_docs)]
#[derive(Debug, Clone)]
pub struct ScaledProblem {
    pub A: DMatrix<f64>,
    pub B: DMatrix<f64>,
    pub B1: DMatrix<f64>,
    pub C: DMatrix<f64>,
    pub D: DMatrix<f64>,
    pub D1: DMatrix<f64>,
    /// Perturbation class (H, E) in solver units, for the nonfragile LMI.
    pub class: Option<(DMatrix<f64>, DMatrix<f64>)>,
    /// Which nonfragile LMI.
    pub form: LmiForm,
    /// Scheduled design (LPV): the force weight ρ of z's last row at the two vertices, θ = 1
    /// (`[0]`, the low weight, used while the demand is dissipative) and θ = 0 (`[1]`), in solver
    /// units. `None`: one design at `D`'s ρ.
    pub lpv: Option<[f64; 2]>,
}

/// The nonfragile LMI as corrected here, or as the paper prints it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LmiForm {
    /// εBH and εDH in the H column: a valid sufficient condition (Petersen's lemma).
    #[default]
    Corrected,
    /// BH and DH without ε, as printed in the paper's (16)/(23). Sufficient only for ε ≤ 1;
    /// kept to demonstrate the failure in tests and docs. Never used for gain files.
    PaperAsPrinted,
}

/// Values of the decision variables.
#[allow(non_snake_case, missing_docs)]
#[derive(Debug, Clone)]
pub struct Vars {
    pub X: DMatrix<f64>,
    pub Y: DMatrix<f64>,
    /// Y of the second vertex (LPV; 0 × 0 otherwise).
    pub Y2: DMatrix<f64>,
    /// γ of the second vertex (LPV; 0 otherwise).
    pub gamma2: f64,
    pub gamma: f64,
    pub eps: f64,
    pub kappa: f64,
    /// κ of the second vertex (LPV gain-bound stage; 0 otherwise).
    pub kappa2: f64,
    /// The H2 stage's bound Z ⪰ γ(CX + DY) X⁻¹ (CX + DY)ᵀ, nz × nz (0 × 0 otherwise).
    pub Z: DMatrix<f64>,
}

/// How the flat variable vector maps onto the variables.
#[derive(Debug, Clone, Copy)]
pub struct Layout {
    /// States.
    pub n: usize,
    /// Inputs.
    pub m: usize,
    /// With ε (nonfragile).
    pub with_eps: bool,
    /// With κ (gain-bound stage).
    pub with_kappa: bool,
    /// With a second Y (LPV).
    pub lpv: bool,
    /// Outputs of the H2 stage's Z (0: no H2 stage).
    pub h2: usize,
}

impl Layout {
    fn nx(&self) -> usize {
        self.n * (self.n + 1) / 2
    }
    /// Index of γ.
    pub fn gamma(&self) -> usize {
        self.nx() + self.m * self.n * (1 + usize::from(self.lpv))
    }
    /// Index of γ₂ (LPV).
    pub fn gamma2(&self) -> usize {
        self.gamma() + 1
    }
    /// Index of ε.
    pub fn eps(&self) -> usize {
        self.gamma() + 1 + usize::from(self.lpv)
    }
    /// Index of κ.
    pub fn kappa(&self) -> usize {
        self.eps() + usize::from(self.with_eps)
    }
    /// Index of κ₂ (LPV gain-bound stage).
    pub fn kappa2(&self) -> usize {
        self.kappa() + 1
    }
    /// Index of Z's first entry (H2 stage).
    pub fn z(&self) -> usize {
        self.kappa() + usize::from(self.with_kappa) * (1 + usize::from(self.lpv))
    }
    /// Number of scalar variables.
    pub fn len(&self) -> usize {
        self.z() + self.h2 * (self.h2 + 1) / 2
    }
    /// True if there are no variables (never, for a model with states).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Variables from a flat vector.
    pub fn unpack(&self, v: &[f64]) -> Vars {
        let n = self.n;
        let x = sym(&v[..self.nx()], n);
        let k = self.nx();
        let y = DMatrix::from_row_slice(self.m, n, &v[k..k + self.m * n]);
        let y2 = if self.lpv {
            DMatrix::from_row_slice(self.m, n, &v[k + self.m * n..k + 2 * self.m * n])
        } else {
            DMatrix::zeros(0, 0)
        };
        Vars {
            X: x,
            Y: y,
            Y2: y2,
            gamma: v[self.gamma()],
            gamma2: if self.lpv { v[self.gamma2()] } else { 0.0 },
            eps: if self.with_eps { v[self.eps()] } else { 0.0 },
            kappa: if self.with_kappa { v[self.kappa()] } else { 0.0 },
            kappa2: if self.with_kappa && self.lpv { v[self.kappa2()] } else { 0.0 },
            Z: sym(&v[self.z()..self.len()], self.h2),
        }
    }
}

/// A symmetric n × n matrix from its upper triangle, column by column.
fn sym(v: &[f64], n: usize) -> DMatrix<f64> {
    let mut x = DMatrix::zeros(n, n);
    let mut k = 0;
    for j in 0..n {
        for i in 0..=j {
            x[(i, j)] = v[k];
            x[(j, i)] = v[k];
            k += 1;
        }
    }
    x
}

/// The bounded-real LMI matrix (regular, or nonfragile when the problem has a class) at `v`.
/// The design is certified when this is negative definite. For an LPV problem this is the
/// first vertex's; [`lmi_matrices`] gives all that must hold.
#[allow(non_snake_case)]
pub fn brl_matrix(p: &ScaledProblem, v: &Vars) -> DMatrix<f64> {
    match p.lpv {
        None => brl_parts(p, v, &v.Y, &(&p.C * &v.X + &p.D * &v.Y), &p.D, v.gamma),
        Some([r1, _]) => {
            let d = with_rho(&p.D, r1);
            brl_parts(p, v, &v.Y, &(&p.C * &v.X + &d * &v.Y), &d, v.gamma)
        }
    }
}

/// `D` with its last row (the force weight) set to ρ.
fn with_rho(d: &DMatrix<f64>, rho: f64) -> DMatrix<f64> {
    let mut d = d.clone();
    let last = d.nrows() - 1;
    d.row_mut(last).fill(rho);
    d
}

/// Every matrix that must be negative definite. One for a fixed design; for an LPV design with
/// K(θ) = (θY₁ + (1 − θ)Y₂)X⁻¹ and ρ(θ) = θρ₁ + (1 − θ)ρ₂ the LMI M(θ) is quadratic in θ (the
/// product ρ(θ)Y(θ)), M(θ) = θ²M₁ + 2θ(1 − θ)M₁₂ + (1 − θ)²M₂, so M₁ < 0, M₂ < 0 and the
/// cross term M₁₂ < 0 give M(θ) < 0 for every θ in [0, 1] — with one X, also for θ varying in
/// time. M₁₂ is the LMI with the linear terms at Ȳ = (Y₁ + Y₂)/2, ρ at (ρ₁ + ρ₂)/2 and the
/// product row at (ρ₁Y₂ + ρ₂Y₁)/2. γ(θ) = θγ₁ + (1 − θ)γ₂ is linear too (γ̄ in M₁₂): the frozen
/// loop at θ has norm < γ(θ), and a loop with θ varying in time has L2 gain < max(γ₁, γ₂).
#[allow(non_snake_case)]
pub fn lmi_matrices(p: &ScaledProblem, v: &Vars) -> Vec<DMatrix<f64>> {
    let Some([r1, r2]) = p.lpv else { return vec![brl_matrix(p, v)] };
    let (d1, d2) = (with_rho(&p.D, r1), with_rho(&p.D, r2));
    let m1 = brl_parts(p, v, &v.Y, &(&p.C * &v.X + &d1 * &v.Y), &d1, v.gamma);
    let m2 = brl_parts(p, v, &v.Y2, &(&p.C * &v.X + &d2 * &v.Y2), &d2, v.gamma2);
    let ybar = (&v.Y + &v.Y2) * 0.5;
    let dbar = with_rho(&p.D, 0.5 * (r1 + r2));
    let mut cxdy = &p.C * &v.X + &dbar * &ybar;
    let last = cxdy.nrows() - 1;
    let cross_row = (&v.Y2 * r1 + &v.Y * r2) * 0.5;
    cxdy.row_mut(last).copy_from(&(p.C.row(last) * &v.X + cross_row.row(0)));
    let m12 = brl_parts(p, v, &ybar, &cxdy, &dbar, 0.5 * (v.gamma + v.gamma2));
    vec![m1, m2, m12]
}

/// The bounded-real (or nonfragile) LMI matrix from its parts: `y` in the BY terms, `cxdy` = the
/// (C X + D Y) block, `d` in the εDH block.
#[allow(non_snake_case)]
fn brl_parts(
    p: &ScaledProblem,
    v: &Vars,
    y: &DMatrix<f64>,
    cxdy: &DMatrix<f64>,
    d: &DMatrix<f64>,
    gamma: f64,
) -> DMatrix<f64> {
    let (n, nw, nz) = (p.A.nrows(), p.B1.ncols(), p.C.nrows());
    let (k, q) = p.class.as_ref().map_or((0, 0), |(h, e)| (h.ncols(), e.nrows()));
    let size = n + nw + nz + k + q;
    let mut M = DMatrix::zeros(size, size);
    let psi = &p.A * &v.X + &v.X * p.A.transpose() + &p.B * y + y.transpose() * p.B.transpose();
    let (o1, o2, o3, o4, o5) = (0, n, n + nw, n + nw + nz, n + nw + nz + k);
    M.view_mut((o1, o1), (n, n)).copy_from(&psi);
    M.view_mut((o1, o2), (n, nw)).copy_from(&p.B1);
    M.view_mut((o1, o3), (n, nz)).copy_from(&cxdy.transpose());
    M.view_mut((o2, o2), (nw, nw)).copy_from(&(DMatrix::identity(nw, nw) * -gamma));
    M.view_mut((o2, o3), (nw, nz)).copy_from(&p.D1.transpose());
    M.view_mut((o3, o3), (nz, nz)).copy_from(&(DMatrix::identity(nz, nz) * -gamma));
    if let Some((H, E)) = &p.class {
        let s = if p.form == LmiForm::Corrected { v.eps } else { 1.0 };
        M.view_mut((o1, o4), (n, k)).copy_from(&(&p.B * H * s));
        M.view_mut((o3, o4), (nz, k)).copy_from(&(d * H * s));
        M.view_mut((o4, o4), (k, k)).copy_from(&(DMatrix::identity(k, k) * -v.eps));
        M.view_mut((o1, o5), (n, q)).copy_from(&(&v.X * E.transpose()));
        M.view_mut((o5, o5), (q, q)).copy_from(&(DMatrix::identity(q, q) * -v.eps));
    }
    // Mirror the upper triangle: every block above was written in the upper part.
    for j in 0..size {
        for i in 0..j {
            M[(j, i)] = M[(i, j)];
        }
    }
    M
}

/// The H2 stage's two conditions on the nominal loop (no perturbation: the H2 figure is the
/// nominal design's, the class is the H∞ LMI's business), on the Lyapunov matrix the H∞ LMI
/// certifies with, at its fixed γ:
///
/// ```text
/// L = γ(AX + XAᵀ + BY + YᵀBᵀ) + B1B1ᵀ < 0,    [ Z             γ(CX + DY) ]
///                                             [ γ(CX + DY)ᵀ   γX         ] ⪰ 0.
/// ```
///
/// The bounded-real LMI's X is γ·P⁻¹ with P its Riccati inequality's solution, so γX is the
/// H2 Lyapunov matrix: L < 0 (implied by the H∞ LMI, kept as a certificate) makes γX an upper
/// bound of the closed loop's controllability Gramian W, and
/// ‖T_wz‖₂² = tr((C + DK) W (C + DK)ᵀ) ≤ γ·tr((CX + DY) X⁻¹ (CX + DY)ᵀ) ≤ tr Z (D1 = 0 needed:
/// the stage refuses a model with a direct feedthrough). One Lyapunov matrix for both criteria is
/// Khargonekar and Rotea's mixed H2/H∞ state feedback: conservative, but every bound it states
/// holds, and as γ grows it tends to the LQ optimum. `gamma` is the stage's fixed γ (a constant,
/// so the conditions stay affine in the variables).
#[allow(non_snake_case)]
pub fn h2_matrices(p: &ScaledProblem, v: &Vars, gamma: f64) -> [DMatrix<f64>; 2] {
    let n = p.A.nrows();
    let lyap = (&p.A * &v.X + &v.X * p.A.transpose() + &p.B * &v.Y + v.Y.transpose() * p.B.transpose()) * gamma
        + &p.B1 * p.B1.transpose();
    let cxdy = (&p.C * &v.X + &p.D * &v.Y) * gamma;
    let nz = cxdy.nrows();
    let mut g = DMatrix::zeros(nz + n, nz + n);
    g.view_mut((0, 0), (nz, nz)).copy_from(&v.Z);
    g.view_mut((0, nz), (nz, n)).copy_from(&cxdy);
    g.view_mut((nz, 0), (n, nz)).copy_from(&cxdy.transpose());
    g.view_mut((nz, nz), (n, n)).copy_from(&(&v.X * gamma));
    [lyap, g]
}

/// The gain-bound matrix [[κI, Y], [Yᵀ, X]] ⪰ 0, i.e. κ ≥ K X Kᵀ.
fn gain_bound_matrix(v: &Vars) -> DMatrix<f64> {
    gain_bound_of(v.kappa, v, &v.Y)
}

fn gain_bound_of(kappa: f64, v: &Vars, y: &DMatrix<f64>) -> DMatrix<f64> {
    let (m, n) = (y.nrows(), y.ncols());
    #[allow(non_snake_case)]
    let mut G = DMatrix::zeros(m + n, m + n);
    G.view_mut((0, 0), (m, m)).copy_from(&(DMatrix::identity(m, m) * kappa));
    G.view_mut((0, m), (m, n)).copy_from(y);
    G.view_mut((m, 0), (n, m)).copy_from(&y.transpose());
    G.view_mut((m, m), (n, n)).copy_from(&v.X);
    G
}

/// Clarabel's vectorisation of a symmetric matrix: upper triangle column by column, off-diagonal
/// entries scaled by √2.
pub fn svec(s: &DMatrix<f64>) -> Vec<f64> {
    let n = s.nrows();
    let mut out = Vec::with_capacity(n * (n + 1) / 2);
    for j in 0..n {
        for i in 0..=j {
            out.push(if i == j { s[(i, j)] } else { s[(i, j)] * std::f64::consts::SQRT_2 });
        }
    }
    out
}

/// What one SDP solve returned.
#[derive(Debug, Clone)]
pub struct SolveOutcome {
    /// Clarabel's status.
    pub status: SolverStatus,
    /// Primal solution.
    pub x: Vec<f64>,
    /// Solve time reported by Clarabel, s.
    pub solve_time_s: f64,
    /// Interior-point iterations.
    pub iterations: u32,
    /// When Clarabel reports primal infeasibility: its certificate checked here
    /// ([`check_infeasibility`]), `Ok(residual)` or why it does not hold. `None` otherwise.
    pub infeasibility: Option<Result<f64, String>>,
}

/// Checks a claimed primal-infeasibility certificate (Farkas) of `b − A v ∈ cones`
/// independently of the solver: a y with Aᵀy = 0, bᵀy < 0 and y in the dual cone (each PSD
/// block's matrix positive semidefinite, by nalgebra's symmetric eigenvalues; the zero cone's
/// dual is free). Normalised to bᵀy = −1, the certificate holds when ‖Aᵀy‖∞ ≤ 1e-7·‖A‖∞·‖y‖∞
/// and every PSD block's smallest eigenvalue ≥ −1e-7·its largest. Returns the residual
/// ‖Aᵀy‖∞ / (‖A‖∞·‖y‖∞), or why the certificate fails.
pub fn check_infeasibility(
    a: &CscMatrix<f64>,
    b: &[f64],
    cones: &[SupportedConeT<f64>],
    y: &[f64],
) -> Result<f64, String> {
    let by: f64 = b.iter().zip(y).map(|(bi, yi)| bi * yi).sum();
    if by.is_nan() || by >= 0.0 {
        return Err(format!("b'y = {by:e} is not negative"));
    }
    let y: Vec<f64> = y.iter().map(|v| v / -by).collect();
    let y_max = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let a_max = a.nzval.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    // Aᵀy, column by column of the CSC matrix.
    let mut residual = 0.0f64;
    for j in 0..a.n {
        let col: f64 = (a.colptr[j]..a.colptr[j + 1]).map(|k| a.nzval[k] * y[a.rowval[k]]).sum();
        residual = residual.max(col.abs());
    }
    let relative = residual / (a_max * y_max).max(f64::MIN_POSITIVE);
    if relative.is_nan() || relative > 1e-7 {
        return Err(format!("|A'y| = {relative:.1e} of |A||y|: y is not a ray of the constraints"));
    }
    let mut row = 0;
    for cone in cones {
        match cone {
            SupportedConeT::ZeroConeT(k) => row += k,
            SupportedConeT::PSDTriangleConeT(n) => {
                let len = n * (n + 1) / 2;
                let block = unsvec(&y[row..row + len], *n);
                let eig = block.symmetric_eigen().eigenvalues;
                let (lo, hi) = eig.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &e| (lo.min(e), hi.max(e.abs())));
                if lo.is_nan() || lo < -1e-7 * hi {
                    return Err(format!(
                        "a PSD block of y has eigenvalue {lo:e} (largest {hi:e}): y is not in the dual cone"
                    ));
                }
                row += len;
            }
            other => return Err(format!("cone {other:?} is not checked here")),
        }
    }
    Ok(relative)
}

/// The symmetric matrix of a Clarabel triangle vector (inverse of [`svec`]).
fn unsvec(v: &[f64], n: usize) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(n, n);
    let mut k = 0;
    for j in 0..n {
        for i in 0..=j {
            let x = if i == j { v[k] } else { v[k] / std::f64::consts::SQRT_2 };
            m[(i, j)] = x;
            m[(j, i)] = x;
            k += 1;
        }
    }
    m
}

/// Stage of a design.
#[derive(Debug, Clone, Copy)]
pub enum Objective {
    /// Minimise γ.
    MinGamma,
    /// γ fixed at the value, minimise κ ≥ K X Kᵀ.
    MinGainBound(f64),
    /// LPV: γ₁ fixed at the value, minimise γ₂.
    MinGammaHigh(f64),
    /// LPV: γ₁ and γ₂ fixed, minimise κ ≥ K X Kᵀ of both vertices.
    MinGainBoundLpv(f64, f64),
    /// γ fixed at the value, minimise the nominal loop's H2 bound tr Z ([`h2_matrices`]).
    MinH2(f64),
}

/// One PSD constraint as a function of the variables (affine).
type PsdBlock = Box<dyn Fn(&Vars) -> DMatrix<f64>>;

/// Solves the LMI problem: constraints LMI ≤ −δI and X ≥ δI (and the gain bound in stage two).
pub fn solve(p: &ScaledProblem, objective: Objective, margin: f64) -> SolveOutcome {
    solve_with(p, objective, margin, None)
}

/// The same problem with the gain fixed (analysis, not synthesis): Y = K X added as equality
/// constraints, so X and ε are what is sought and every LMI stays linear in them. `gain` is K in
/// solver units (m × n). What a gain moved by the H2 descent is certified with
/// (`synth::descend`).
pub fn solve_at_gain(p: &ScaledProblem, objective: Objective, margin: f64, gain: &DMatrix<f64>) -> SolveOutcome {
    solve_with(p, objective, margin, Some(gain))
}

/// The conic problem Clarabel is given: minimise qᵀv subject to b − A v ∈ cones, P = 0.
#[derive(Debug, Clone)]
pub struct Assembled {
    /// Constraint matrix, rows × variables.
    pub a: CscMatrix<f64>,
    /// Right-hand side.
    pub b: Vec<f64>,
    /// Linear objective.
    pub q: Vec<f64>,
    /// Cones, in row order.
    pub cones: Vec<SupportedConeT<f64>>,
}

/// The PSD blocks of a problem: the LMIs (one per LPV vertex and the midpoint), X ≻ 0, the gain
/// bounds, and the H2 blocks, each shifted by `margin` where it must hold strictly.
fn psd_blocks(p: &ScaledProblem, objective: Objective, margin: f64, layout: &Layout) -> Vec<PsdBlock> {
    let n = layout.n;
    let mut blocks: Vec<PsdBlock> = Vec::new();
    for which in 0..if p.lpv.is_some() { 3 } else { 1 } {
        let pc = p.clone();
        blocks.push(Box::new(move |v| {
            let m = lmi_matrices(&pc, v).swap_remove(which);
            let s = m.nrows();
            -m - DMatrix::identity(s, s) * margin
        }));
    }
    blocks.push(Box::new(move |v| &v.X - DMatrix::identity(n, n) * margin));
    if layout.with_kappa {
        blocks.push(Box::new(gain_bound_matrix));
        if layout.lpv {
            blocks.push(Box::new(|v| gain_bound_of(v.kappa2, v, &v.Y2)));
        }
    }
    if let Objective::MinH2(g) = objective {
        let pc = p.clone();
        blocks.push(Box::new(move |v| {
            let [l, _] = h2_matrices(&pc, v, g);
            -l - DMatrix::identity(n, n) * margin
        }));
        let pc = p.clone();
        blocks.push(Box::new(move |v| h2_matrices(&pc, v, g)[1].clone()));
    }
    blocks
}

/// The constraint matrix in compressed sparse columns from its columns' (row, value) entries.
fn csc(nrows: usize, cols: &[Vec<(usize, f64)>]) -> CscMatrix<f64> {
    let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
    for col in cols {
        for &(r, v) in col {
            rowval.push(r);
            nzval.push(v);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(nrows, cols.len(), colptr, rowval, nzval)
}

/// Assembles the LMI problem of [`solve`] (or, with `gain`, of [`solve_at_gain`]) without
/// solving it: the data the solver is given, for setting beside CVXPY's canonicalisation of the
/// same LMI (example `lmi_problem`, `tests/interop/test_cvxpy_gains.py`).
pub fn assemble(p: &ScaledProblem, objective: Objective, margin: f64, gain: Option<&DMatrix<f64>>) -> Assembled {
    let n = p.A.nrows();
    let layout = Layout {
        n,
        m: p.B.ncols(),
        with_eps: p.class.is_some(),
        with_kappa: matches!(objective, Objective::MinGainBound(_) | Objective::MinGainBoundLpv(..)),
        lpv: p.lpv.is_some(),
        h2: if matches!(objective, Objective::MinH2(_)) { p.C.nrows() } else { 0 },
    };
    let nv = layout.len();
    let zero = vec![0.0; nv];
    // Each PSD block: S(v) = S0 + Σ v_i S_i ⪰ 0, written as s = b − A v with b = svec(S0) and
    // column i of A = −svec(S_i).
    let blocks = psd_blocks(p, objective, margin, &layout);
    let mut rows_b: Vec<f64> = Vec::new();
    let mut cols: Vec<Vec<(usize, f64)>> = vec![Vec::new(); nv];
    let mut cones = Vec::new();
    let mut row0 = 0;
    for f in &blocks {
        let s0 = f(&layout.unpack(&zero));
        let b0 = svec(&s0);
        for (i, col) in cols.iter_mut().enumerate() {
            let mut e = zero.clone();
            e[i] = 1.0;
            let si = svec(&(f(&layout.unpack(&e)) - &s0));
            for (r, val) in si.iter().enumerate() {
                if val.abs() > 0.0 {
                    col.push((row0 + r, -val));
                }
            }
        }
        cones.push(SupportedConeT::PSDTriangleConeT(s0.nrows()));
        row0 += b0.len();
        rows_b.extend(b0);
    }
    // Fixed γs: γ − g = 0.
    let fixed: Vec<(usize, f64)> = match objective {
        Objective::MinGamma => vec![],
        Objective::MinGainBound(g) | Objective::MinGammaHigh(g) | Objective::MinH2(g) => {
            vec![(layout.gamma(), g)]
        }
        Objective::MinGainBoundLpv(g1, g2) => vec![(layout.gamma(), g1), (layout.gamma2(), g2)],
    };
    for (i, g) in fixed {
        cols[i].push((row0, 1.0));
        rows_b.push(g);
        cones.push(SupportedConeT::ZeroConeT(1));
        row0 += 1;
    }
    // A fixed gain: Y_ij − Σ_k K_ik X_kj = 0 for every entry of Y (X packed as its upper
    // triangle, column by column: X_kj is entry max(k,j)(max(k,j) + 1)/2 + min(k,j)).
    if let Some(k) = gain {
        let m = layout.m;
        for i in 0..m {
            for j in 0..n {
                cols[layout.nx() + i * n + j].push((row0, 1.0));
                for kk in 0..n {
                    let (r, c) = (kk.min(j), kk.max(j));
                    let coef = k[(i, kk)];
                    if coef != 0.0 {
                        cols[c * (c + 1) / 2 + r].push((row0, -coef));
                    }
                }
                rows_b.push(0.0);
                row0 += 1;
            }
        }
        cones.push(SupportedConeT::ZeroConeT(m * n));
    }
    let a = csc(row0, &cols);
    let mut q = vec![0.0; nv];
    match objective {
        Objective::MinGamma => q[layout.gamma()] = 1.0,
        Objective::MinGammaHigh(_) => q[layout.gamma2()] = 1.0,
        Objective::MinGainBound(_) => q[layout.kappa()] = 1.0,
        // Each vertex's own bound: a shared κ would bound only the larger gain and leave the
        // gentle vertex free.
        Objective::MinGainBoundLpv(..) => {
            q[layout.kappa()] = 1.0;
            q[layout.kappa2()] = 1.0;
        }
        // tr Z: the diagonal entries of Z's upper triangle (column j's diagonal is the last of
        // its j + 1 entries).
        Objective::MinH2(_) => {
            let mut k = layout.z();
            for j in 0..layout.h2 {
                k += j;
                q[k] = 1.0;
                k += 1;
            }
        }
    }
    Assembled { a, b: rows_b, q, cones }
}

fn solve_with(p: &ScaledProblem, objective: Objective, margin: f64, gain: Option<&DMatrix<f64>>) -> SolveOutcome {
    let Assembled { a, b: rows_b, q, cones } = assemble(p, objective, margin, gain);
    let nv = q.len();
    let pmat = CscMatrix::zeros((nv, nv));
    let settings = DefaultSettings::<f64> {
        verbose: false,
        tol_gap_abs: 1e-10,
        tol_gap_rel: 1e-10,
        tol_feas: 1e-10,
        max_iter: 400,
        // Ruiz equilibration off: on these LMIs (already in solver units, `synth::scaled`) it
        // let the solver stop "Solved" up to 8e-4 above the optimum, by amounts that changed
        // with the BLAS build; without it γ_min meets the Riccati optimum to ~1e-8 from ρ = 2e-4
        // up, in half the iterations (gains/tests/comfort.rs, docs/gains.md).
        equilibrate_enable: false,
        ..Default::default()
    };
    blas_single_threaded();
    let mut solver = match DefaultSolver::new(&pmat, &q, &a, &rows_b, &cones, settings) {
        Ok(s) => s,
        Err(_) => {
            return SolveOutcome {
                status: SolverStatus::NumericalError,
                x: vec![0.0; nv],
                solve_time_s: 0.0,
                iterations: 0,
                infeasibility: None,
            };
        }
    };
    solver.solve();
    let status = solver.solution.status;
    let infeasibility = matches!(status, SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible)
        .then(|| check_infeasibility(&a, &rows_b, &cones, &solver.solution.z));
    SolveOutcome {
        status,
        x: solver.solution.x.clone(),
        solve_time_s: solver.solution.solve_time,
        iterations: solver.solution.iterations,
        infeasibility,
    }
}

/// Largest eigenvalue of a symmetric matrix.
pub fn max_eig(m: &DMatrix<f64>) -> f64 {
    m.clone().symmetric_eigen().eigenvalues.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}

/// Smallest eigenvalue of a symmetric matrix.
pub fn min_eig(m: &DMatrix<f64>) -> f64 {
    m.clone().symmetric_eigen().eigenvalues.iter().copied().fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn svec_matches_clarabel_ordering() {
        let s = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 4.0, 2.0, 3.0, 5.0, 4.0, 5.0, 6.0]);
        let r2 = std::f64::consts::SQRT_2;
        assert_eq!(svec(&s), vec![1.0, 2.0 * r2, 3.0, 4.0 * r2, 5.0 * r2, 6.0]);
    }

    /// An unstable system without control authority has no stabilising gain: the solver must not
    /// report a solution (Clarabel says infeasible or fails numerically; both become errors).
    #[test]
    fn uncontrollable_unstable_system_is_infeasible() {
        let p = ScaledProblem {
            A: DMatrix::from_row_slice(1, 1, &[1.0]),
            B: DMatrix::from_row_slice(1, 1, &[0.0]),
            B1: DMatrix::from_row_slice(1, 1, &[1.0]),
            C: DMatrix::from_row_slice(1, 1, &[1.0]),
            D: DMatrix::from_row_slice(1, 1, &[0.0]),
            D1: DMatrix::from_row_slice(1, 1, &[0.0]),
            class: None,
            form: LmiForm::Corrected,
            lpv: None,
        };
        let out = solve(&p, Objective::MinGamma, 1e-8);
        assert!(!matches!(out.status, SolverStatus::Solved | SolverStatus::AlmostSolved), "{:?}", out.status);
        // ẋ = x + w with no input: X·1 + 1·X = 2X ≤ −δ contradicts X ≥ δ. Where the solver
        // says so, its certificate holds when checked.
        if out.status == SolverStatus::PrimalInfeasible {
            let residual = out.infeasibility.clone().unwrap().unwrap();
            assert!(residual < 1e-7, "{residual:e}");
        }
    }

    /// A certificate that is not one is refused: the ray of a feasible problem's neighbour, a
    /// vector off the dual cone, and one with bᵀy ≥ 0.
    #[test]
    fn a_false_infeasibility_certificate_is_refused() {
        // 1 − v ∈ R₊ as a 1×1 PSD block and v = 0 as a zero cone: feasible (v = 0).
        let a = CscMatrix::new(2, 1, vec![0, 2], vec![0, 1], vec![1.0, 1.0]);
        let b = vec![1.0, 0.0];
        let cones = vec![SupportedConeT::PSDTriangleConeT(1), SupportedConeT::ZeroConeT(1)];
        // y = (−1, 1): Aᵀy = 0 and bᵀy = −1, but the PSD part is negative.
        assert!(check_infeasibility(&a, &b, &cones, &[-1.0, 1.0]).unwrap_err().contains("dual cone"));
        // y = (1, −1): in the cone, Aᵀy = 0, but bᵀy = 1.
        assert!(check_infeasibility(&a, &b, &cones, &[1.0, -1.0]).unwrap_err().contains("not negative"));
        // y = (0, −1): bᵀy = 0.
        assert!(check_infeasibility(&a, &b, &cones, &[0.0, -1.0]).is_err());
        // v ≤ −1 (−1 − v... as 1×1 PSD: −1 − v ≥ 0) and v = 0: infeasible; y = (1, −1) proves it.
        let b = vec![-1.0, 0.0];
        assert!(check_infeasibility(&a, &b, &cones, &[1.0, -1.0]).is_ok());
    }
}

unsafe extern "C" {
    /// OpenBLAS's own thread count setter (libopenblas, linked by `build.rs`).
    fn openblas_set_num_threads(num_threads: std::ffi::c_int);
    /// The kernel set OpenBLAS chose at load (its `DYNAMIC_ARCH` build picks one per CPU).
    fn openblas_get_corename() -> *const std::ffi::c_char;
    /// Its version, build options and kernel set, e.g. "OpenBLAS 0.3.21 DYNAMIC_ARCH ... Haswell".
    fn openblas_get_config() -> *const std::ffi::c_char;
}

/// An OpenBLAS string (static, NUL-terminated) as text; empty if absent.
fn openblas_text(p: *const std::ffi::c_char) -> String {
    if p.is_null() {
        return String::new();
    }
    // SAFETY: non-null, NUL-terminated, static (OpenBLAS's own tables).
    unsafe { std::ffi::CStr::from_ptr(p) }.to_string_lossy().trim().to_owned()
}

/// OpenBLAS's version, build options and kernel set, recorded in every gain file's `[solver]`.
pub fn blas_config() -> String {
    // SAFETY: takes no arguments, returns a pointer to a static string.
    openblas_text(unsafe { openblas_get_config() })
}

/// The kernel set the BLAS under every solve runs ("Haswell", "Zen", "SkylakeX", ...). Debian's
/// OpenBLAS picks it per CPU when it loads, and the kernels round differently: the checked-in
/// regular yaw design's K moved by 5.7e-4 (semi-active) and 4.4e-3 (active) between "Haswell"
/// and an AMD EPYC's own choice, past the regeneration test's 1e-4. The choice can only be
/// made before the library loads, by `OPENBLAS_CORETYPE` (`.cargo/config.toml` sets "Haswell"
/// for every process cargo runs; the `gains` binary re-executes itself with it, see
/// [`PINNED_BLAS_CORE`]).
pub fn blas_core() -> String {
    // SAFETY: takes no arguments, returns a pointer to a static string.
    openblas_text(unsafe { openblas_get_corename() })
}

/// The OpenBLAS kernel set the checked-in gain files were designed under (`OPENBLAS_CORETYPE`).
pub const PINNED_BLAS_CORE: &str = "Haswell";

/// One BLAS thread for every solve. The SDP blocks here are a few dozen rows: OpenBLAS's worker
/// threads cost more than they gain, and they spin, so two designs at once (tests, a study) on a
/// 2-core machine took twice as long as one after the other (`gains` test `comfort`: 26.6 s wall
/// with two test threads against 13.0 s with one BLAS thread). A fixed thread count also keeps
/// the summation order, so a design is the same whatever the machine's core count.
fn blas_single_threaded() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    // SAFETY: `openblas_set_num_threads` takes a plain int and only sets OpenBLAS's thread count;
    // it may be called at any time, and is called once.
    ONCE.call_once(|| unsafe { openblas_set_num_threads(1) });
}
