//! The regular state-feedback H∞ optimum by a Riccati γ-iteration: an answer for the regular
//! design that uses neither the LMIs nor the SDP solver, to check γ_min against.
//!
//! The bounded-real LMI of the closed loop (X = P⁻¹, Y = K X) is affine in Y through
//! U Y V + (U Y V)ᵀ with U = [B; 0; D], V = [I, 0, 0]. The elimination lemma removes Y exactly:
//! a gain exists iff γ > ‖D1‖ and, with D⊥ an orthonormal basis of ker Dᵀ,
//!
//! ```text
//! Ā = A − B (DᵀD)⁻¹ Dᵀ C,  B̄1 = B1 − B (DᵀD)⁻¹ Dᵀ D1,  C̄ = D⊥ᵀ C,  D̄1 = D⊥ᵀ D1,
//! [ ĀX + XĀᵀ − γ B (DᵀD)⁻¹ Bᵀ   B̄1    X C̄ᵀ ]
//! [ *                            −γI   D̄1ᵀ  ]  < 0,   X > 0.
//! [ *                            *     −γI  ]
//! ```
//!
//! A Schur complement on the lower block (W = [[γI, −D̄1ᵀ], [−D̄1, γI]]⁻¹) and P = X⁻¹ turn this
//! into the Riccati inequality Fᵀ P + P F + P Q P + S < 0 with F = Ā + B̄1 W₁₂ C̄,
//! Q = B̄1 W₁₁ B̄1ᵀ − γ B (DᵀD)⁻¹ Bᵀ, S = C̄ᵀ W₂₂ C̄ ⪰ 0 — the state-feedback form of Doyle, Glover,
//! Khargonekar and Francis (IEEE TAC 34(8), 1989): it holds for some P > 0 iff the Hamiltonian
//! [[F, Q], [−S, −Fᵀ]] has no imaginary-axis eigenvalue and its stabilising solution is ⪰ 0.
//! The stable invariant subspace comes from the matrix sign function (Newton iteration with
//! determinant scaling), not from an eigen-decomposition.

use nalgebra::DMatrix;

use crate::analysis::norm2;
use crate::model::DesignModel;

/// Why the Riccati test could not answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RiccatiError {
    /// The model has non-finite entries or D without full column rank.
    #[error("the model is not of the form the Riccati test needs: {0}")]
    Model(&'static str),
    /// No γ up to the search bound admits a stabilising solution.
    #[error("no stabilising state feedback found up to gamma = {0:e}")]
    NoFeasibleGamma(f64),
}

/// The stabilising solution of Fᵀ P + P F + P Q P + S = 0, if it exists and is ⪰ 0.
#[allow(non_snake_case)]
pub(crate) fn stabilising_psd_solution(F: &DMatrix<f64>, Q: &DMatrix<f64>, S: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = F.nrows();
    let mut h = DMatrix::zeros(2 * n, 2 * n);
    h.view_mut((0, 0), (n, n)).copy_from(F);
    h.view_mut((0, n), (n, n)).copy_from(Q);
    h.view_mut((n, 0), (n, n)).copy_from(&(-S));
    h.view_mut((n, n), (n, n)).copy_from(&(-F.transpose()));
    let z = matrix_sign(&h)?;
    // (I + Z) projects onto the unstable subspace, so (I + Z)[I; P] = 0:
    // [Z12; I + Z22] P = −[I + Z11; Z21].
    let mut lhs = DMatrix::zeros(2 * n, n);
    lhs.view_mut((0, 0), (n, n)).copy_from(&z.view((0, n), (n, n)));
    lhs.view_mut((n, 0), (n, n)).copy_from(&(z.view((n, n), (n, n)) + DMatrix::identity(n, n)));
    let mut rhs = DMatrix::zeros(2 * n, n);
    rhs.view_mut((0, 0), (n, n)).copy_from(&(-(z.view((0, 0), (n, n)) + DMatrix::identity(n, n))));
    rhs.view_mut((n, 0), (n, n)).copy_from(&(-z.view((n, 0), (n, n))));
    let p = lhs.svd(true, true).solve(&rhs, 1e-13).ok()?;
    if p.iter().any(|x| !x.is_finite()) {
        return None;
    }
    let mut p = (&p + p.transpose()) * 0.5;
    // Near the optimal γ the Hamiltonian's eigenvalues approach the imaginary axis and the sign
    // function loses digits; Newton steps on the equation itself (each a Lyapunov equation in
    // the closed-loop matrix) restore them where a stabilising solution exists, and cannot
    // produce one where none does.
    let residual = |p: &DMatrix<f64>| F.transpose() * p + p * F + p * Q * p + S;
    let scale =
        |p: &DMatrix<f64>| (2.0 * norm2(F) * norm2(p) + norm2(Q) * norm2(p).powi(2) + norm2(S)).max(f64::MIN_POSITIVE);
    for _ in 0..8 {
        let res = residual(&p);
        if norm2(&res) <= 1e-13 * scale(&p) {
            break;
        }
        let acl = F + Q * &p;
        let step = lyapunov(&acl, &res)?;
        p -= step;
        p = (&p + p.transpose()) * 0.5;
        if p.iter().any(|x| !x.is_finite()) {
            return None;
        }
    }
    if norm2(&residual(&p)) > 1e-10 * scale(&p) {
        return None;
    }
    // Stabilising: F + Q P Hurwitz.
    let stable = crate::analysis::spectral_abscissa(&(F + Q * &p)) < 0.0;
    if !stable {
        return None;
    }
    // Positive semidefinite.
    let eig = p.clone().symmetric_eigen().eigenvalues;
    let pmax = eig.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    (eig.iter().all(|&e| e >= -1e-9 * pmax.max(1e-300))).then_some(p)
}

/// Solves Aᵀ X + X A = R for X (Kronecker form; the models have at most a handful of states).
#[allow(non_snake_case)]
pub(crate) fn lyapunov(A: &DMatrix<f64>, R: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = A.nrows();
    let at = A.transpose();
    let i = DMatrix::<f64>::identity(n, n);
    // vec(Aᵀ X) = (I ⊗ Aᵀ) vec X, vec(X A) = (Aᵀ ⊗ I) vec X (column-major vec).
    let big = i.kronecker(&at) + at.kronecker(&i);
    let rhs = DMatrix::from_column_slice(n * n, 1, R.as_slice());
    let x = big.lu().solve(&rhs)?;
    Some(DMatrix::from_column_slice(n, n, x.as_slice()))
}

/// sign(H) by the scaled Newton iteration Z ← (cZ + (cZ)⁻¹)/2; `None` when H has (numerically)
/// imaginary-axis eigenvalues: the iteration then does not converge or meets a singular Z.
pub fn matrix_sign(h: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = h.nrows();
    let mut z = h.clone();
    let mut change = f64::INFINITY;
    let mut polish = 0;
    for _ in 0..200 {
        let lu = z.clone().lu();
        let det = lu.determinant();
        if !(det.is_finite() && det != 0.0) {
            return None;
        }
        let inv = lu.try_inverse()?;
        // Determinant scaling speeds up the start; near convergence it would only add rounding.
        let c = if change > 1e-2 { det.abs().powf(-1.0 / n as f64) } else { 1.0 };
        let next = (&z * c + inv / c) * 0.5;
        let size = next.norm();
        if !size.is_finite() {
            return None;
        }
        change = (&next - &z).norm() / size;
        z = next;
        // Quadratic convergence: two more steps after 1e-8 reach the rounding floor.
        if change <= 1e-8 {
            polish += 1;
            if polish == 3 {
                let err = (&z * &z - DMatrix::identity(n, n)).norm();
                return (err <= 1e-6 * size * size).then_some(z);
            }
        }
    }
    None
}

/// The Riccati data at γ, or `None` where γ ≤ ‖D1‖ (no gain reaches it).
#[allow(non_snake_case)]
pub fn solution_at(model: &DesignModel, gamma: f64) -> Option<DMatrix<f64>> {
    let (A, B, B1, C, D, D1) = (&model.A, &model.B, &model.B1, &model.C, &model.D, &model.D1);
    if gamma <= norm2(D1) {
        return None;
    }
    let dtd_inv = (D.transpose() * D).try_inverse()?;
    let dp = D * &dtd_inv; // D (DᵀD)⁻¹
    let Abar = A - B * dp.transpose() * C;
    let B1bar = B1 - B * dp.transpose() * D1;
    // Orthonormal basis of ker Dᵀ from the full SVD of D.
    let (nz, m) = (D.nrows(), D.ncols());
    let svd = D.clone().svd(true, false);
    let u = svd.u?;
    // svd(true, …) gives the thin U; complete it by projecting the identity.
    let proj = DMatrix::identity(nz, nz) - &u * u.transpose();
    let pcols = proj.svd(true, false);
    let pu = pcols.u?;
    let dperp = pu.columns(0, nz - m).into_owned();
    let Cbar = dperp.transpose() * C;
    let D1bar = dperp.transpose() * D1;
    let (k, nw) = (D1bar.nrows(), D1bar.ncols());
    let mut r = DMatrix::zeros(nw + k, nw + k);
    r.view_mut((0, 0), (nw, nw)).copy_from(&(DMatrix::identity(nw, nw) * gamma));
    r.view_mut((0, nw), (nw, k)).copy_from(&(-D1bar.transpose()));
    r.view_mut((nw, 0), (k, nw)).copy_from(&(-&D1bar));
    r.view_mut((nw, nw), (k, k)).copy_from(&(DMatrix::identity(k, k) * gamma));
    let w = r.try_inverse()?;
    let w11 = w.view((0, 0), (nw, nw)).into_owned();
    let w12 = w.view((0, nw), (nw, k)).into_owned();
    let w22 = w.view((nw, nw), (k, k)).into_owned();
    let F = &Abar + &B1bar * &w12 * &Cbar;
    let Q = &B1bar * &w11 * B1bar.transpose() - B * &dtd_inv * B.transpose() * gamma;
    let S = Cbar.transpose() * &w22 * &Cbar;
    let p = stabilising_psd_solution(&F, &Q, &S)?;
    p.clone().try_inverse().map(|_| p)
}

/// A gain that reaches γ, recovered from the Riccati solution P (X = P⁻¹): with X fixed the
/// bounded-real condition is a convex quadratic in Y whose minimiser is
/// Y = −(DᵀW₂₂D)⁻¹ Gᵀ, G = B + B1 W₁₂ D + X Cᵀ W₂₂ D, W = −[[−γI, D1ᵀ], [D1, −γI]]⁻¹; K = Y X⁻¹.
#[allow(non_snake_case)]
pub fn gain_at(model: &DesignModel, gamma: f64) -> Option<DMatrix<f64>> {
    let p = solution_at(model, gamma)?;
    let x = p.clone().try_inverse()?;
    let (B, B1, C, D, D1) = (&model.B, &model.B1, &model.C, &model.D, &model.D1);
    let (nw, nz) = (D1.ncols(), D1.nrows());
    let mut l = DMatrix::zeros(nw + nz, nw + nz);
    l.view_mut((0, 0), (nw, nw)).copy_from(&(DMatrix::identity(nw, nw) * -gamma));
    l.view_mut((0, nw), (nw, nz)).copy_from(&D1.transpose());
    l.view_mut((nw, 0), (nz, nw)).copy_from(D1);
    l.view_mut((nw, nw), (nz, nz)).copy_from(&(DMatrix::identity(nz, nz) * -gamma));
    let w = -l.try_inverse()?;
    let w12 = w.view((0, nw), (nw, nz)).into_owned();
    let w22 = w.view((nw, nw), (nz, nz)).into_owned();
    let g = B + B1 * &w12 * D + &x * C.transpose() * &w22 * D;
    let y = -(D.transpose() * &w22 * D).try_inverse()? * g.transpose();
    Some(y * p)
}

/// γ counts as reached only if the gain recovered from the Riccati solution reaches it by the
/// Hamiltonian norm: every γ this module reports is backed by a gain that was checked.
fn feasible_at(model: &DesignModel, gamma: f64) -> bool {
    gain_at(model, gamma).is_some_and(|k| {
        let (a, b, c, d) = model.closed_loop(&k);
        crate::analysis::hinf_norm(&a, &b, &c, &d).is_some_and(|h| h.value <= gamma * (1.0 + 1e-9))
    })
}

/// The optimal γ of regular state-feedback H∞ (the infimum over stabilising K of ‖T_wz‖∞) by
/// bisection on the Riccati test to relative `1e-10`.
pub fn optimal_gamma(model: &DesignModel) -> Result<f64, RiccatiError> {
    let all = [&model.A, &model.B, &model.B1, &model.C, &model.D, &model.D1];
    if all.iter().any(|m| m.iter().any(|x| !x.is_finite())) {
        return Err(RiccatiError::Model("non-finite entries"));
    }
    let dtd = model.D.transpose() * &model.D;
    if dtd.iter().all(|&x| x == 0.0) || dtd.clone().try_inverse().is_none() {
        return Err(RiccatiError::Model("D has no full column rank (a weight on the force is needed)"));
    }
    let floor = norm2(&model.D1);
    let mut hi = (2.0 * floor).max(1e-6);
    while !feasible_at(model, hi) {
        hi *= 2.0;
        if hi > 1e12 {
            return Err(RiccatiError::NoFeasibleGamma(hi));
        }
    }
    let mut lo = floor;
    while hi - lo > 1e-10 * hi {
        let mid = 0.5 * (lo + hi);
        if feasible_at(model, mid) { hi = mid } else { lo = mid }
    }
    Ok(hi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Subsystem;

    /// ẋ = −x + u + w, z = [x; u]: state feedback u = kx gives |T(jω)|² = (1 + k²)/(ω² + (1 − k)²),
    /// largest at ω = 0: (1 + k²)/(1 − k)² for k < 1, minimal at k = −1: γ = 1/√2.
    #[test]
    fn scalar_problem_has_closed_form_optimum() {
        let one = |x: f64| DMatrix::from_element(1, 1, x);
        let model = DesignModel {
            subsystem: Subsystem::Yaw,
            A: one(-1.0),
            B: one(1.0),
            B1: one(1.0),
            C: DMatrix::from_row_slice(2, 1, &[1.0, 0.0]),
            D: DMatrix::from_row_slice(2, 1, &[0.0, 1.0]),
            D1: DMatrix::zeros(2, 1),
            x_typ: vec![1.0],
            shaping: None,
        };
        let g = optimal_gamma(&model).unwrap();
        assert!((g - 0.5f64.sqrt()).abs() < 1e-8, "{g}");
    }

    #[test]
    fn sign_of_a_split_matrix() {
        let h = DMatrix::from_row_slice(2, 2, &[-3.0, 1.0, 0.0, 2.0]);
        let z = matrix_sign(&h).unwrap();
        // Eigenvalues −3 and 2: Z has eigenvalues −1, 1 and commutes with H.
        assert!((&z * &h - &h * &z).norm() < 1e-10);
        assert!((z.trace()).abs() < 1e-10);
        // Imaginary-axis eigenvalues (a rotation): no sign.
        assert!(matrix_sign(&DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -1.0, 0.0])).is_none());
    }
}
