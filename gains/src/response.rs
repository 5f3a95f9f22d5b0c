//! The frequency response of a state-space system, G(jω) = C (jωI − A)⁻¹ B + D: what the
//! weighting filters and the norm computations both evaluate.

use nalgebra::{Complex, DMatrix};

type C64 = Complex<f64>;

/// A real matrix as a complex one.
pub(crate) fn to_c(m: &DMatrix<f64>) -> DMatrix<C64> {
    m.map(|x| C64::new(x, 0.0))
}

/// Largest singular value of G(jω) = C (jωI − A)⁻¹ B + D.
pub fn sigma_max(a: &DMatrix<f64>, b: &DMatrix<f64>, c: &DMatrix<f64>, d: &DMatrix<f64>, w: f64) -> f64 {
    let n = a.nrows();
    let m = DMatrix::<C64>::identity(n, n) * C64::new(0.0, w) - to_c(a);
    let Some(x) = m.lu().solve(&to_c(b)) else { return f64::INFINITY };
    let g = to_c(c) * x + to_c(d);
    g.svd(false, false).singular_values.iter().copied().fold(0.0, f64::max)
}
