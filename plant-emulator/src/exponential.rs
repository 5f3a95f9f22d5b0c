//! The exponential integrator of the plant's linear part: ETDRK4 (Cox and Matthews, J. Comput.
//! Phys. 176, 2002), the linear part exact, the rest by a fourth-order Runge–Kutta-like rule.
//!
//! The plant is linear apart from its dampers, the creep saturation, the flange and the
//! yaw-damper blow-off. The linear part ẋ = A x (the assembled [`crate::model::LinearModel`], 36 states) is
//! advanced exactly; everything else — track forcing, damper forces, the nonlinear corrections —
//! is the residual N = f(x, t) − A x of the element-by-element right-hand side, which stays the
//! definition of the dynamics (so an error in A costs accuracy, never consistency). With
//! φₖ = φₖ(hA) (φ₀ = e^z, φₖ₊₁ = (φₖ − 1/k!)/z) and Φ½ = e^{hA/2}:
//!
//! ```text
//! a  = Φ½ x + (h/2) φ₁(hA/2) N(x, t)
//! b  = Φ½ x + (h/2) φ₁(hA/2) N(a, t + h/2)
//! c  = Φ½ a + (h/2) φ₁(hA/2) (2 N(b, t + h/2) − N(x, t))
//! x₁ = Φ x + h [(φ₁ − 3φ₂ + 4φ₃) Nx + 2(φ₂ − 2φ₃)(Na + Nb) + (4φ₃ − φ₂) Nc]
//! ```
//!
//! Only the velocity and yaw-damper rows of N can be non-zero (q̇ = q̇ exactly), so the φ
//! matrices are kept for those 19 columns. Second order (ETD2RK, two evaluations) was measured
//! first: 2.7 % pointwise error at 1 ms on the high-interference track, where the saturated creep
//! is a large and fast part of the residual; this rule is 0.05 % there (`tests/integrator.rs`).

use nalgebra::DMatrix;

use crate::model::{N_DOF, N_STATE};

/// Rows of the residual that can be non-zero: the velocities and the yaw-damper pistons.
pub const N_RES: usize = N_STATE - N_DOF;

/// Matrices by columns (`m[col][row]`): a product is then a sum of whole-column multiply-adds,
/// which the compiler vectorises.
type Square = Box<[[f64; N_STATE]; N_STATE]>;
type Tall = Box<[[f64; N_STATE]; N_RES]>;

/// The ETDRK4 matrices at one step, and the rows of A the residual needs.
#[derive(Debug, Clone)]
pub struct Discretised {
    /// Step, s.
    pub h_s: f64,
    phi: Square,
    phi_half: Square,
    p1_half: Tall,
    /// Weights of Nx, Na + Nb and Nc in the final combination.
    w_x: Tall,
    w_ab: Tall,
    w_c: Tall,
    /// Rows N_DOF.. of A, by columns.
    a_res: Box<[[f64; N_RES]; N_STATE]>,
}

/// e^{hA} and hφ₁(hA)E … hφ₃(hA)E (E the residual rows) from one matrix exponential of the block
/// matrix [[Ah, Eh, 0, 0], [0, 0, I, 0], [0, 0, 0, I], [0, 0, 0, 0]], whose first block row is
/// [e^{hA}, hφ₁E, hφ₂E, hφ₃E] (Van Loan's method: block k of the first row is Σ Xʲ Y/(j+k)!).
fn phis(a: &DMatrix<f64>, h_s: f64) -> (DMatrix<f64>, [DMatrix<f64>; 3]) {
    let (e, [p1, p2, p3]) = phis_to::<3>(a, h_s);
    (e, [p1, p2, p3])
}

/// e^{hA} and hφ₁(hA)E … hφ_K(hA)E: [`phis`] with K blocks (a block matrix of 36 + 19K rows).
fn phis_to<const K: usize>(a: &DMatrix<f64>, h_s: f64) -> (DMatrix<f64>, [DMatrix<f64>; K]) {
    let n = N_STATE + K * N_RES;
    let mut m = DMatrix::zeros(n, n);
    m.view_mut((0, 0), (N_STATE, N_STATE)).copy_from(&(a * h_s));
    for k in 0..N_RES {
        m[(N_DOF + k, N_STATE + k)] = h_s;
        for j in 1..K {
            m[(N_STATE + (j - 1) * N_RES + k, N_STATE + j * N_RES + k)] = 1.0;
        }
    }
    let e = m.exp();
    let block = |j: usize| e.view((0, N_STATE + j * N_RES), (N_STATE, N_RES)).into_owned();
    (e.view((0, 0), (N_STATE, N_STATE)).into_owned(), std::array::from_fn(block))
}

fn square(m: &DMatrix<f64>) -> Square {
    let mut o = Box::new([[0.0; N_STATE]; N_STATE]);
    for (c, col) in o.iter_mut().enumerate() {
        for (r, v) in col.iter_mut().enumerate() {
            *v = m[(r, c)];
        }
    }
    o
}

fn tall(m: &DMatrix<f64>) -> Tall {
    let mut o = Box::new([[0.0; N_STATE]; N_RES]);
    for (c, col) in o.iter_mut().enumerate() {
        for (r, v) in col.iter_mut().enumerate() {
            *v = m[(r, c)];
        }
    }
    o
}

impl Discretised {
    /// Discretises ẋ = A x + E N at step `h_s`.
    pub fn new(a: &DMatrix<f64>, h_s: f64) -> Self {
        assert_eq!(a.shape(), (N_STATE, N_STATE), "linear part of the wrong size");
        let (phi, [p1, p2, p3]) = phis(a, h_s);
        let (phi_half, [p1_half, _, _]) = phis(a, h_s / 2.0);
        let w_x = &p1 - &p2 * 3.0 + &p3 * 4.0;
        let w_ab = (&p2 - &p3 * 2.0) * 2.0;
        let w_c = &p3 * 4.0 - &p2;
        Self {
            h_s,
            phi: square(&phi),
            phi_half: square(&phi_half),
            p1_half: tall(&p1_half),
            w_x: tall(&w_x),
            w_ab: tall(&w_ab),
            w_c: tall(&w_c),
            a_res: residual_rows(a),
        }
    }

    /// The residual N = f − A x in its non-zero rows, from the state `x` and the full
    /// right-hand side `f` there.
    pub fn residual(&self, x: &[f64], f: &[f64], out: &mut [f64; N_RES]) {
        residual(&self.a_res, x, f, out);
    }

    /// Φ½ x.
    pub fn half_free(&self, x: &[f64], out: &mut [f64; N_STATE]) {
        *out = [0.0; N_STATE];
        add_product(&self.phi_half, x, out);
    }

    /// `base` + (h/2)φ₁(hA/2) n: a half step from the free response `base`.
    pub fn half_forced(&self, base: &[f64; N_STATE], n: &[f64; N_RES], out: &mut [f64]) {
        let mut o = *base;
        add_product(&self.p1_half, n, &mut o);
        out[..N_STATE].copy_from_slice(&o);
    }

    /// The step's end: Φx + weights·(Nx, Na + Nb, Nc).
    pub fn full(&self, x: &[f64], nx: &[f64; N_RES], nab: &[f64; N_RES], nc: &[f64; N_RES], out: &mut [f64]) {
        let mut o = [0.0; N_STATE];
        add_product(&self.phi, x, &mut o);
        add_product(&self.w_x, nx, &mut o);
        add_product(&self.w_ab, nab, &mut o);
        add_product(&self.w_c, nc, &mut o);
        out[..N_STATE].copy_from_slice(&o);
    }
}

/// Rows N_DOF.. of A, by columns: what the residual subtracts from the right-hand side.
fn residual_rows(a: &DMatrix<f64>) -> Box<[[f64; N_RES]; N_STATE]> {
    let mut a_res = Box::new([[0.0; N_RES]; N_STATE]);
    for (c, col) in a_res.iter_mut().enumerate() {
        for (k, v) in col.iter_mut().enumerate() {
            *v = a[(N_DOF + k, c)];
        }
    }
    a_res
}

fn residual(a_res: &[[f64; N_RES]; N_STATE], x: &[f64], f: &[f64], out: &mut [f64; N_RES]) {
    out.copy_from_slice(&f[N_DOF..N_STATE]);
    sub_product(a_res, x, out);
}

/// The second-order rule, ETD2RK (Cox and Matthews 2002, their eq. (22)): two residual
/// evaluations a step where ETDRK4 takes four, one track evaluation, one damper update.
///
/// ```text
/// a  = Φ x + h φ₁ N(x, t)
/// x₁ = a + h φ₂ (N(a, t + h) − N(x, t))
/// ```
///
/// Exact on the linear part like ETDRK4; its error is the residual's second derivative, so it
/// is as good as ETDRK4 where the residual is small and slow (linear creep, the low track) and
/// worse where it is large and fast (saturated creep and the flange, the high track).
#[derive(Debug, Clone)]
pub struct Discretised2 {
    /// Step, s.
    pub h_s: f64,
    phi: Square,
    p1: Tall,
    p2: Tall,
    /// 2h(2φ₃ − φ₂)E: what the track forcing's curvature over the step adds
    /// ([`Discretised2::correct_track`]).
    curv: Tall,
    a_res: Box<[[f64; N_RES]; N_STATE]>,
}

impl Discretised2 {
    /// Discretises ẋ = A x + E N at step `h_s`.
    pub fn new(a: &DMatrix<f64>, h_s: f64) -> Self {
        assert_eq!(a.shape(), (N_STATE, N_STATE), "linear part of the wrong size");
        let (phi, [p1, p2, p3]) = phis_to::<3>(a, h_s);
        let curv = &p3 * 4.0 - &p2 * 2.0;
        Self { h_s, phi: square(&phi), p1: tall(&p1), p2: tall(&p2), curv: tall(&curv), a_res: residual_rows(a) }
    }

    /// The residual N = f − A x in its non-zero rows (as [`Discretised::residual`]).
    pub fn residual(&self, x: &[f64], f: &[f64], out: &mut [f64; N_RES]) {
        residual(&self.a_res, x, f, out);
    }

    /// The predictor a = Φ x + hφ₁ N(x) into `out`'s linear states.
    pub fn predict(&self, x: &[f64], nx: &[f64; N_RES], out: &mut [f64]) {
        let mut o = [0.0; N_STATE];
        add_product(&self.phi, x, &mut o);
        add_product(&self.p1, nx, &mut o);
        out[..N_STATE].copy_from_slice(&o);
    }

    /// The track forcing's curvature: the corrector takes the residual as linear in time over
    /// the step, but the track inputs (wavelengths down to 1.5 m: 55 Hz at 300 km/h) curve
    /// within it. With the forcing g at the step's start, middle and end (at one state), its
    /// quadratic part g₀ − 2g½ + g₁ integrates exactly to 2h(2φ₃ − φ₂)E (g₀ − 2g½ + g₁), added to
    /// `out`'s linear states.
    pub fn correct_track(&self, curvature: &[f64; N_RES], out: &mut [f64]) {
        add_to_linear(&self.curv, curvature, out);
    }

    /// The corrector: `out`'s linear states (the predictor) += hφ₂ (N(a) − N(x)).
    pub fn correct(&self, dn: &[f64; N_RES], out: &mut [f64]) {
        add_to_linear(&self.p2, dn, out);
    }
}

/// `out`'s linear states += M n.
fn add_to_linear(m: &Tall, n: &[f64; N_RES], out: &mut [f64]) {
    let mut o = [0.0; N_STATE];
    o.copy_from_slice(&out[..N_STATE]);
    add_product(m, n, &mut o);
    out[..N_STATE].copy_from_slice(&o);
}

/// out += M v, M by columns.
#[inline]
fn add_product<const R: usize, const C: usize>(m: &[[f64; R]; C], v: &[f64], out: &mut [f64; R]) {
    product::<R, C, false>(m, v, out)
}

/// out −= M v, M by columns.
#[inline]
fn sub_product<const R: usize, const C: usize>(m: &[[f64; R]; C], v: &[f64], out: &mut [f64; R]) {
    product::<R, C, true>(m, v, out)
}

/// out ± M v: compiled for AVX and FMA where the CPU has them, else the portable loop.
#[inline]
fn product<const R: usize, const C: usize, const SUB: bool>(m: &[[f64; R]; C], v: &[f64], out: &mut [f64; R]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU has AVX and FMA (checked just above).
        return unsafe { product_avx_fma::<R, C, SUB>(m, v, out) };
    }
    product_lanes::<R, C, SUB>(m, v, out)
}

/// Each row's multiply-adds in column order, each one fused (`mul_add`: a·v + o rounded once).
/// A fused multiply-add has one correct result, so the value does not depend on the CPU:
/// without FMA instructions `mul_add` is libm's `fma`, slower and bit-identical.
#[inline(always)]
fn product_lanes<const R: usize, const C: usize, const SUB: bool>(m: &[[f64; R]; C], v: &[f64], out: &mut [f64; R]) {
    for (col, &vj) in m.iter().zip(&v[..C]) {
        let vj = if SUB { -vj } else { vj };
        for (o, a) in out.iter_mut().zip(col) {
            *o = a.mul_add(vj, *o);
        }
    }
}

/// The products compiled for AVX and FMA: four rows per instruction, one fused multiply-add
/// each instead of a multiply and an add (half the instructions of the AVX build before).
/// Bit-identical to the portable build: the lanes are independent rows, each row's
/// multiply-adds stay in their order, and a fused multiply-add is exact before its one rounding.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,fma")]
fn product_avx_fma<const R: usize, const C: usize, const SUB: bool>(m: &[[f64; R]; C], v: &[f64], out: &mut [f64; R]) {
    product_lanes::<R, C, SUB>(m, v, out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The dispatched products (AVX where the CPU has it) equal the portable loops bit for bit,
    /// on values spread over many magnitudes and signs, so a run's figures do not depend on the
    /// CPU it ran on.
    #[test]
    fn products_are_bit_identical_to_the_portable_loops() {
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        let mut draw = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            let mantissa = (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            mantissa * 10f64.powi((seed % 13) as i32 - 6)
        };
        let mut m = Box::new([[0.0; N_STATE]; N_RES]);
        for col in m.iter_mut() {
            for v in col.iter_mut() {
                *v = draw();
            }
        }
        let v: Vec<f64> = (0..N_RES).map(|_| draw()).collect();
        let base: [f64; N_STATE] = std::array::from_fn(|_| draw());
        let (mut fast, mut slow) = (base, base);
        add_product(&m, &v, &mut fast);
        product_lanes::<N_STATE, N_RES, false>(&m, &v, &mut slow);
        assert!(fast.iter().zip(&slow).all(|(a, b)| a.to_bits() == b.to_bits()), "add: {fast:?} vs {slow:?}");
        sub_product(&m, &v, &mut fast);
        product_lanes::<N_STATE, N_RES, true>(&m, &v, &mut slow);
        assert!(fast.iter().zip(&slow).all(|(a, b)| a.to_bits() == b.to_bits()), "sub: {fast:?} vs {slow:?}");
    }
}
