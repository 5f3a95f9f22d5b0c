//! The H2 (LQ) state feedback on the design models, and the H2 norm by two independent routes:
//! the optimum a mixed H2/H∞ design is measured against (`gains design` prints it), and the
//! checks of a mixed design's certified bound (at design, in `gains check` and at load).
//!
//! With z = C x + D u and w white of unit intensity, the H2-optimal state feedback minimises
//! ‖T_wz‖₂² = E[zᵀz]: u = K x, K = −R⁻¹(Bᵀ P + Nᵀ) with R = DᵀD, N = CᵀD and P the stabilising
//! solution of Aᵀ P + P A − (P B + N) R⁻¹ (Bᵀ P + Nᵀ) + CᵀC = 0 (needs D1 = 0, true of the
//! shaped models).

use nalgebra::DMatrix;

use crate::model::DesignModel;
use crate::riccati::{lyapunov, stabilising_psd_solution};

/// The H2-optimal gain of `model` (`None`: D without full column rank, D1 ≠ 0, or no stabilising
/// solution).
#[allow(non_snake_case)]
pub fn lq_gain(model: &DesignModel) -> Option<DMatrix<f64>> {
    if model.D1.iter().any(|x| *x != 0.0) {
        return None;
    }
    let (A, B, C, D) = (&model.A, &model.B, &model.C, &model.D);
    let R = D.transpose() * D;
    let Ri = R.clone().try_inverse()?;
    let N = C.transpose() * D;
    // In the form Fᵀ P + P F + P Q P + S = 0 of the Riccati module.
    let F = A - B * &Ri * N.transpose();
    let Q = -(B * &Ri * B.transpose());
    let S = C.transpose() * C - &N * &Ri * N.transpose();
    let S = (&S + S.transpose()) * 0.5;
    let P = stabilising_psd_solution(&F, &Q, &S)?;
    Some(-(&Ri * (B.transpose() * &P + N.transpose())))
}

/// ‖C (sI − A)⁻¹ B‖₂ by the controllability Gramian: A W + W Aᵀ + B Bᵀ = 0, ‖·‖₂² = tr(C W Cᵀ).
/// `None` if A is not Hurwitz.
#[allow(non_snake_case)]
pub fn h2_norm(A: &DMatrix<f64>, B: &DMatrix<f64>, C: &DMatrix<f64>) -> Option<f64> {
    if crate::analysis::spectral_abscissa(A) >= 0.0 {
        return None;
    }
    // The module's solver takes Aᵀ X + X A = R; with A → Aᵀ it solves A W + W Aᵀ = −B Bᵀ.
    let w = lyapunov(&A.transpose(), &(-(B * B.transpose())))?;
    let t = (C * w * C.transpose()).trace();
    (t.is_finite() && t >= 0.0).then(|| t.sqrt())
}

/// The same norm by integrating ‖G(jω)‖_F² over frequency (a log grid, trapezoids, the tails
/// to 0 and ∞ by their asymptotes): a check that shares nothing with [`h2_norm`].
#[allow(non_snake_case)]
pub fn h2_norm_by_frequency(A: &DMatrix<f64>, B: &DMatrix<f64>, C: &DMatrix<f64>, per_decade: usize) -> f64 {
    use nalgebra::Complex;
    let n = A.nrows();
    let g2 = |w: f64| -> f64 {
        let m = DMatrix::<Complex<f64>>::from_fn(n, n, |i, j| {
            Complex::new(0.0, if i == j { w } else { 0.0 }) - Complex::new(A[(i, j)], 0.0)
        });
        let bc = B.map(|x| Complex::new(x, 0.0));
        let x = m.lu().solve(&bc).unwrap_or_else(|| DMatrix::from_element(n, B.ncols(), Complex::new(f64::NAN, 0.0)));
        let g = C.map(|x| Complex::new(x, 0.0)) * x;
        g.iter().map(|z| z.norm_sqr()).sum()
    };
    let (lo, hi) = (-4.0f64, 6.0f64);
    let steps = ((hi - lo) * per_decade as f64) as usize;
    let mut sum = 0.0;
    let mut prev = (10f64.powf(lo), g2(10f64.powf(lo)));
    for k in 1..=steps {
        let w = 10f64.powf(lo + (hi - lo) * k as f64 / steps as f64);
        let g = g2(w);
        sum += 0.5 * (prev.1 + g) * (w - prev.0);
        prev = (w, g);
    }
    // Tails: flat below the grid, ~1/ω² above it (strictly proper).
    sum += 10f64.powf(lo) * g2(10f64.powf(lo));
    sum += prev.1 * prev.0;
    // ‖G‖₂² = (1/2π) ∫_{−∞}^{∞} = (1/π) ∫_0^∞.
    (sum / std::f64::consts::PI).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Shaping;
    use crate::weighting::{ComfortWeighting, TrackShaping};
    use crate::{DesignParams, Subsystem, Weights};

    const VEHICLE: &str = include_str!("../../plant-emulator/vehicles/default.toml");

    fn shaped(sub: Subsystem, rho: f64, alpha: f64) -> DesignModel {
        let m = DesignModel::new(sub, &DesignParams::from_vehicle_toml(VEHICLE).unwrap(), Weights { rho });
        let s = Shaping {
            raw_accel_weight: alpha,
            ..Shaping::new(ComfortWeighting::Sperling, TrackShaping::at_speed(300.0 / 3.6))
        };
        m.shaped(s).unwrap()
    }

    /// The LQ gain is stabilising, its H2 norm agrees by both routes, and it is a minimum: no
    /// perturbed gain does better.
    #[test]
    fn the_lq_gain_is_the_h2_optimum() {
        for sub in [Subsystem::Yaw, Subsystem::Lateral] {
            for alpha in [0.0, 1.0] {
                let m = shaped(sub, 3e-5, alpha);
                let k = lq_gain(&m).expect("a stabilising LQ gain");
                let (a, b, c, _) = m.closed_loop(&k);
                let n1 = h2_norm(&a, &b, &c).expect("stable");
                let n2 = h2_norm_by_frequency(&a, &b, &c, 400);
                assert!((n1 / n2 - 1.0).abs() < 1e-3, "{sub:?} alpha {alpha}: {n1} vs {n2}");
                let mut rng = crate::analysis::Rng(7);
                for _ in 0..50 {
                    let dk = DMatrix::from_fn(1, m.n(), |_, j| k[(0, j)] * 0.05 * (2.0 * rng.uniform() - 1.0));
                    let (a, b, c, _) = m.closed_loop(&(&k + dk));
                    if let Some(n) = h2_norm(&a, &b, &c) {
                        assert!(n >= n1 * (1.0 - 1e-9), "{sub:?}: a perturbed gain does better: {n} < {n1}");
                    }
                }
            }
        }
    }
}
