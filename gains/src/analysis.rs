//! Analysis independent of the LMIs: poles, zeros, the H∞ norm by Hamiltonian-eigenvalue
//! iteration (Boyd–Balakrishnan), the real stability radius against additive gain perturbation,
//! and fragility (sampled and worst-case gain perturbations, gain scaling).

use nalgebra::{Complex, DMatrix, DVector};

use crate::model::DesignModel;

type C64 = Complex<f64>;

/// Eigenvalues of a real square matrix, sorted by real part then imaginary part.
/// A matrix with non-finite entries gives NaN eigenvalues (nalgebra's Schur iteration does not
/// terminate on them).
pub fn eigenvalues(a: &DMatrix<f64>) -> Vec<C64> {
    if !all_finite(&[a]) {
        return vec![C64::new(f64::NAN, f64::NAN); a.nrows()];
    }
    let mut v: Vec<C64> = a.clone().complex_eigenvalues().iter().copied().collect();
    v.sort_by(|x, y| x.re.total_cmp(&y.re).then(x.im.total_cmp(&y.im)));
    v
}

/// Largest real part of the eigenvalues (negative means asymptotically stable).
/// NaN for a matrix with non-finite entries (never handed to the eigenvalue iteration, which
/// does not terminate on NaN) and if any eigenvalue is NaN: the fold keeps NaN instead of
/// dropping it.
pub fn spectral_abscissa(a: &DMatrix<f64>) -> f64 {
    if !all_finite(&[a]) {
        return f64::NAN;
    }
    eigenvalues(&balanced(a))
        .iter()
        .map(|z| z.re)
        .fold(f64::NEG_INFINITY, |m, x| if m.is_nan() || x.is_nan() { f64::NAN } else { m.max(x) })
}

/// Transmission zeros of the SISO transfer c (sI − A)⁻¹ b + d. With d ≠ 0: eig(A − b c / d).
/// With d = 0 (a strictly proper loop, e.g. a comfort-weighted design): the relative degree r is
/// the first k with c A^(k−1) b ≠ 0, and the feedback u = −(c A^(r−1) b)⁻¹ c A^r x holds the
/// output at zero — in the normal form it leaves r eigenvalues at the origin (the chain of
/// integrators of y and its derivatives) and the zero dynamics, so the zeros are the eigenvalues
/// of A − b (c A^(r−1) b)⁻¹ c A^r without the r closest to 0. `None` if the transfer is zero or
/// the data are not finite.
pub fn siso_zeros(a: &DMatrix<f64>, b: &DMatrix<f64>, c: &DMatrix<f64>, d: f64) -> Option<Vec<C64>> {
    if !all_finite(&[a, b, c]) || !d.is_finite() {
        return None;
    }
    if d != 0.0 {
        return Some(eigenvalues(&(a - b * c / d)));
    }
    let n = a.nrows();
    let scale = norm2(a).max(1e-300);
    let (nb, nc) = (norm2(b), norm2(c));
    let mut cak = c.clone(); // c A^(k−1)
    for r in 1..=n {
        let markov = (&cak * b)[(0, 0)];
        if markov.abs() > 1e-10 * nc * nb * scale.powi(r as i32 - 1) {
            let car = &cak * a;
            let mut z = eigenvalues(&(a - b * &car / markov));
            // Drop the r eigenvalues of the integrator chain (nearest the origin).
            z.sort_by(|x, y| x.norm().total_cmp(&y.norm()));
            let mut rest: Vec<C64> = z.into_iter().skip(r).collect();
            rest.sort_by(|x, y| x.re.total_cmp(&y.re).then(x.im.total_cmp(&y.im)));
            return Some(rest);
        }
        cak = &cak * a;
    }
    None
}

pub use crate::response::sigma_max;
use crate::response::to_c;

/// Largest singular value of a real matrix.
pub fn norm2(m: &DMatrix<f64>) -> f64 {
    if m.is_empty() {
        return 0.0;
    }
    m.clone().svd(false, false).singular_values.iter().copied().fold(0.0, f64::max)
}

/// Condition number κ(V) = σ_max(V)/σ_min(V) of the eigenvector matrix of a real square
/// matrix, each column of unit length. It bounds how far an eigenvalue moves per unit of
/// perturbation (Bauer–Fike): a loop whose κ is 1e12 has poles, and so norms, that rounding
/// alone can move. Each eigenvector is the right singular vector of A − λI for its smallest
/// singular value, so a defective or nearly defective matrix gives nearly parallel columns and
/// a large κ. Infinity for a matrix with non-finite entries or a rank-deficient V.
pub fn eigenvector_condition(a: &DMatrix<f64>) -> f64 {
    let n = a.nrows();
    if n == 0 {
        return 1.0;
    }
    if !all_finite(&[a]) {
        return f64::INFINITY;
    }
    let ac = to_c(a);
    let mut v = DMatrix::<C64>::zeros(n, n);
    for (j, lambda) in eigenvalues(a).into_iter().enumerate() {
        let m = &ac - DMatrix::<C64>::identity(n, n) * lambda;
        let svd = m.svd(false, true);
        let Some(v_t) = svd.v_t else { return f64::INFINITY };
        let (smallest, _) = svd
            .singular_values
            .iter()
            .enumerate()
            .fold((0, f64::INFINITY), |best, (i, &s)| if s < best.1 { (i, s) } else { best });
        // The rows of Vᴴ are the conjugated right singular vectors.
        for i in 0..n {
            v[(i, j)] = v_t[(smallest, i)].conj();
        }
    }
    let s = v.svd(false, false).singular_values;
    let (lo, hi) = s.iter().fold((f64::INFINITY, 0.0_f64), |(lo, hi), &x| (lo.min(x), hi.max(x)));
    if lo > 0.0 && hi.is_finite() { hi / lo } else { f64::INFINITY }
}

/// The relative accuracy rounding leaves to the slowest pole: κ(V)·‖A‖₂ / min|λ|, times
/// machine ε the bound (Bauer–Fike) on how far a rounding error of A moves an eigenvalue,
/// relative to the smallest one. A loop whose fast poles are 1e15 times its slow ones, or
/// whose eigenvectors are nearly parallel, gets a large figure: its slow poles, and every norm
/// that depends on them, are then not computable from the matrix. Infinity for a singular or
/// non-finite matrix.
pub fn pole_condition(a: &DMatrix<f64>) -> f64 {
    if a.is_empty() {
        return 1.0;
    }
    let slowest = eigenvalues(a).iter().map(|l| l.norm()).fold(f64::INFINITY, f64::min);
    let c = eigenvector_condition(a) * norm2(a) / slowest;
    if c.is_nan() { f64::INFINITY } else { c }
}

/// The H∞ norm and the frequency where it is reached.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HinfNorm {
    /// ‖G‖∞ (a certified upper bound within relative `tol` of the supremum).
    pub value: f64,
    /// Frequency of the peak, rad/s.
    pub peak_radps: f64,
}

/// True if every entry of every matrix is finite (eigenvalue iterations never see NaN or inf).
pub fn all_finite(ms: &[&DMatrix<f64>]) -> bool {
    ms.iter().all(|m| m.iter().all(|x| x.is_finite()))
}

/// Diagonal similarity D⁻¹ M D (powers of two, Parlett–Reinsch with the 2-norm) that makes the
/// row and column norms of M alike, so that an eigenvalue's rounding error scales with the
/// balanced norm instead of with the largest entry. Capped at 100 sweeps; a non-finite matrix is
/// returned unchanged.
pub fn balanced(m: &DMatrix<f64>) -> DMatrix<f64> {
    let mut m = m.clone();
    if !all_finite(&[&m]) {
        return m;
    }
    let n = m.nrows();
    for _ in 0..100 {
        let mut converged = true;
        for i in 0..n {
            let c = (0..n).filter(|&k| k != i).map(|k| m[(k, i)] * m[(k, i)]).sum::<f64>().sqrt();
            let r = (0..n).filter(|&k| k != i).map(|k| m[(i, k)] * m[(i, k)]).sum::<f64>().sqrt();
            if c == 0.0 || r == 0.0 || !(c.is_finite() && r.is_finite()) {
                continue;
            }
            // f = 2^round(log2 √(r/c)) equalises column (·f) and row (/f).
            let e = (0.5 * (r / c).log2()).round();
            if e.abs() < 1.0 || !e.is_finite() {
                continue;
            }
            let f = 2f64.powi(e.clamp(-1000.0, 1000.0) as i32);
            if (c * f).powi(2) + (r / f).powi(2) < 0.95 * (c * c + r * r) {
                converged = false;
                for k in 0..n {
                    m[(k, i)] *= f;
                    m[(i, k)] /= f;
                }
            }
        }
        if converged {
            break;
        }
    }
    m
}

/// The frequencies at which σ_max(G(jω)) starts the search: DC, the natural frequency and the
/// damped frequency of every pole, and a log grid (20 per decade) from a hundredth of the
/// slowest pole to a hundred times the fastest. A stiff loop (poles 8 rad/s and 1e10 rad/s) can
/// peak on a plateau between them that no pole frequency touches; the grid finds it, the
/// Hamiltonian iteration then makes it exact.
fn start_frequencies(poles: &[C64]) -> Vec<f64> {
    let mut ws = vec![0.0];
    let mut lo = f64::INFINITY;
    let mut hi = 0.0f64;
    for p in poles {
        for w in [p.norm(), p.im.abs()] {
            if w > 0.0 && w.is_finite() {
                ws.push(w);
                lo = lo.min(w);
                hi = hi.max(w);
            }
        }
    }
    if hi > 0.0 {
        let (l0, l1) = ((lo * 1e-2).log10(), (hi * 1e2).log10());
        let count = ((l1 - l0) * 20.0).ceil().clamp(1.0, 2000.0) as usize;
        ws.extend((0..=count).map(|i| 10f64.powf(l0 + (l1 - l0) * i as f64 / count as f64)));
    }
    ws
}

/// H∞ norm of a stable system by the Boyd–Balakrishnan / Bruinsma–Steinbuch iteration: at γ
/// slightly above the best lower bound, the imaginary-axis eigenvalues of the Hamiltonian are
/// the frequencies where σ_max(G(jω)) = γ; σ_max at the midpoints of those intervals raises the
/// lower bound until none remain. The start does not depend on luck: the lower bound begins at
/// the maximum over ω = 0, ω → ∞ (‖D‖), every pole frequency and a log grid across all of them
/// ([`start_frequencies`]). The Hamiltonian is balanced before its eigenvalues are taken, and an
/// eigenvalue counts as imaginary when its real part is below 1e-6 of its modulus (a spurious
/// candidate only costs one evaluation of σ_max; a missed one would cost the certificate).
/// Returns `None` for an unstable A or non-finite data.
pub fn hinf_norm(a: &DMatrix<f64>, b: &DMatrix<f64>, c: &DMatrix<f64>, d: &DMatrix<f64>) -> Option<HinfNorm> {
    const TOL: f64 = 1e-10;
    if !all_finite(&[a, b, c, d]) {
        return None;
    }
    let poles = eigenvalues(&balanced(a));
    if !poles.iter().all(|p| p.re < 0.0) {
        return None;
    }
    let (mut lb, mut peak) = (norm2(d), f64::INFINITY);
    for w in start_frequencies(&poles) {
        let s = sigma_max(a, b, c, d, w);
        if s > lb {
            lb = s;
            peak = w;
        }
    }
    if !lb.is_finite() {
        return None;
    }
    if lb == 0.0 {
        return Some(HinfNorm { value: 0.0, peak_radps: 0.0 });
    }
    for _ in 0..100 {
        let gamma = (1.0 + 2.0 * TOL) * lb;
        let Some(h) = hamiltonian(a, b, c, d, gamma) else { break };
        let hb = balanced(&h);
        let floor = 1e-14 * hb.iter().map(|x| x.abs()).fold(0.0, f64::max);
        let eig = eigenvalues(&hb);
        let mut ws: Vec<f64> =
            eig.iter().filter(|z| z.im >= 0.0 && z.re.abs() <= 1e-6 * z.norm().max(floor)).map(|z| z.im).collect();
        // In a stiff loop the Hamiltonian's eigenvalues near the axis are ill-conditioned: a
        // crossing pair can come out with real parts of a few percent of its modulus. Each
        // eigenvalue that close to the axis seeds a local maximisation of σ_max.
        let near: Vec<f64> = eig.iter().filter(|z| z.im > 0.0 && z.re.abs() <= 0.2 * z.norm()).map(|z| z.im).collect();
        let mut improved = false;
        for w0 in near {
            let (w, s) = local_max(a, b, c, d, w0);
            if s > lb * (1.0 + TOL) {
                lb = s;
                peak = w;
                improved = true;
            }
        }
        // Before stopping, climb the peak found: in a stiff loop (gains of 1e11) the crossing
        // pair at the top of a sharp peak can be lost to the eigenvalue filter, leaving the
        // bound a few 1e-6 low (34 t lateral at ρ = 1e-5, gains/tests/certificates.rs).
        let polish = |lb: &mut f64, peak: &mut f64| {
            if peak.is_finite() && *peak > 0.0 {
                let (w, s) = local_max(a, b, c, d, *peak);
                if s > *lb * (1.0 + TOL) {
                    *lb = s;
                    *peak = w;
                    return true;
                }
            }
            false
        };
        if ws.is_empty() && !improved {
            if polish(&mut lb, &mut peak) {
                continue;
            }
            return Some(HinfNorm { value: gamma, peak_radps: peak });
        }
        ws.sort_by(f64::total_cmp);
        ws.dedup();
        if ws.len() == 1 {
            ws.insert(0, 0.0);
        }
        for pair in ws.windows(2) {
            // The geometric mean for intervals spanning decades (Bruinsma–Steinbuch).
            let w = if pair[0] > 0.0 { (pair[0] * pair[1]).sqrt() } else { 0.5 * pair[1] };
            for w in [w, 0.5 * (pair[0] + pair[1])] {
                let s = sigma_max(a, b, c, d, w);
                if s > lb * (1.0 + TOL) {
                    lb = s;
                    peak = w;
                    improved = true;
                }
            }
        }
        if !improved {
            if polish(&mut lb, &mut peak) {
                continue;
            }
            // Numerically at the peak already.
            return Some(HinfNorm { value: gamma, peak_radps: peak });
        }
    }
    Some(HinfNorm { value: lb * (1.0 + 2.0 * TOL), peak_radps: peak })
}

/// The Hamiltonian of G at level γ, whose imaginary-axis eigenvalues are the frequencies where
/// σ_max(G(jω)) = γ; `None` where DᵀD − γ²I or DDᵀ − γ²I is singular or the result is not
/// finite.
fn hamiltonian(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    d: &DMatrix<f64>,
    gamma: f64,
) -> Option<DMatrix<f64>> {
    let (n, nu, ny) = (a.nrows(), d.ncols(), d.nrows());
    let r = d.transpose() * d - DMatrix::identity(nu, nu) * (gamma * gamma);
    let s = d * d.transpose() - DMatrix::identity(ny, ny) * (gamma * gamma);
    let (Some(ri), Some(si)) = (r.try_inverse(), s.try_inverse()) else { return None };
    let a11 = a - b * &ri * d.transpose() * c;
    let a12 = -(b * &ri * b.transpose()) * gamma;
    let a21 = c.transpose() * &si * c * gamma;
    let a22 = -a.transpose() + c.transpose() * d * &ri * b.transpose();
    let mut h = DMatrix::zeros(2 * n, 2 * n);
    h.view_mut((0, 0), (n, n)).copy_from(&a11);
    h.view_mut((0, n), (n, n)).copy_from(&a12);
    h.view_mut((n, 0), (n, n)).copy_from(&a21);
    h.view_mut((n, n), (n, n)).copy_from(&a22);
    all_finite(&[&h]).then_some(h)
}

/// The largest σ_max near ω0: golden section in ln ω over ω0·[1/1.5, 1.5].
fn local_max(a: &DMatrix<f64>, b: &DMatrix<f64>, c: &DMatrix<f64>, d: &DMatrix<f64>, w0: f64) -> (f64, f64) {
    let f = |x: f64| sigma_max(a, b, c, d, x.exp());
    let (mut x0, mut x1) = (w0.ln() - 0.4, w0.ln() + 0.4);
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    let (mut p, mut q) = (x1 - phi * (x1 - x0), x0 + phi * (x1 - x0));
    let (mut fp, mut fq) = (f(p), f(q));
    for _ in 0..60 {
        if fp > fq {
            x1 = q;
            q = p;
            fq = fp;
            p = x1 - phi * (x1 - x0);
            fp = f(p);
        } else {
            x0 = p;
            p = q;
            fp = fq;
            q = x0 + phi * (x1 - x0);
            fq = f(q);
        }
    }
    let x = 0.5 * (x0 + x1);
    let best = [(x, f(x)), (w0.ln(), f(w0.ln())), (p, fp), (q, fq)]
        .into_iter()
        .fold((w0.ln(), f64::NEG_INFINITY), |m, v| if v.1 > m.1 { v } else { m });
    (best.0.exp(), best.1)
}

/// A lower bound on the H∞ norm from a dense frequency sweep, independent of the Hamiltonian:
/// `per_decade` log-spaced points from a thousandth of the slowest pole to a thousand times the
/// fastest, ω = 0 and ‖D‖, then [`local_max`] around the five largest local maxima.
/// Used to cross-check [`hinf_norm`] (it cannot exceed the true norm).
pub fn sweep_norm(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    d: &DMatrix<f64>,
    per_decade: usize,
) -> HinfNorm {
    let poles = eigenvalues(&balanced(a));
    let mags: Vec<f64> = poles.iter().map(|p| p.norm()).filter(|w| *w > 0.0 && w.is_finite()).collect();
    let lo = mags.iter().copied().fold(f64::INFINITY, f64::min).min(1.0) * 1e-3;
    let hi = mags.iter().copied().fold(0.0, f64::max).max(1.0) * 1e3;
    let (l0, l1) = (lo.log10(), hi.log10());
    let count = (((l1 - l0) * per_decade as f64).ceil() as usize).clamp(2, 10_000_000);
    let grid: Vec<(f64, f64)> = (0..=count)
        .map(|i| {
            let w = 10f64.powf(l0 + (l1 - l0) * i as f64 / count as f64);
            (w, sigma_max(a, b, c, d, w))
        })
        .collect();
    let mut best = HinfNorm { value: norm2(d), peak_radps: f64::INFINITY };
    let dc = sigma_max(a, b, c, d, 0.0);
    if dc > best.value {
        best = HinfNorm { value: dc, peak_radps: 0.0 };
    }
    let mut maxima: Vec<usize> =
        (1..grid.len() - 1).filter(|&i| grid[i].1 >= grid[i - 1].1 && grid[i].1 >= grid[i + 1].1).collect();
    maxima.sort_by(|&i, &j| grid[j].1.total_cmp(&grid[i].1));
    for &i in maxima.iter().take(5) {
        let refined = local_max(a, b, c, d, grid[i].0);
        for (w, s) in [refined, grid[i]] {
            if s > best.value {
                best = HinfNorm { value: s, peak_radps: w };
            }
        }
    }
    best
}

/// The smallest additive gain perturbation ΔK = F·E (‖F‖₂ minimal) that puts a closed-loop pole
/// on the imaginary axis, for a single-input loop.
#[derive(Debug, Clone, PartialEq)]
pub struct StabilityRadius {
    /// min ‖F‖ over destabilising ΔK = F E: the perturbation class H F E with |H| below this
    /// cannot destabilise the loop. Units: those of H (newtons for our models).
    pub radius: f64,
    /// Frequency where the pole crosses, rad/s.
    pub crossing_radps: f64,
    /// The destabilising gain perturbation ΔK (SI).
    pub delta_k: DMatrix<f64>,
}

/// Real stability radius of A + B(K + F E) against F, for single-input B, by a documented
/// search: a pole at jω means F·(E g) = 1 with g = (jωI − A − BK)⁻¹B; the least-norm real F has
/// ‖F‖² = [(GᵀG)⁻¹]₁₁ with G = [Re Eg, Im Eg]. The minimum over ω comes from a log grid of 4000
/// frequencies around the loop's poles, refined by golden-section search.
#[allow(non_snake_case)]
pub fn stability_radius(model: &DesignModel, K: &DMatrix<f64>, E: &DMatrix<f64>) -> Option<StabilityRadius> {
    if model.m() != 1 {
        return None;
    }
    let acl = &model.A + &model.B * K;
    let n = model.n();
    let least_norm = |w: f64| -> Option<DMatrix<f64>> {
        let m = DMatrix::<C64>::identity(n, n) * C64::new(0.0, w) - to_c(&acl);
        let g = m.lu().solve(&to_c(&model.B))?;
        let ge = to_c(E) * g;
        let re = ge.map(|z| z.re);
        let im = ge.map(|z| z.im);
        let re_n = re.norm();
        if re_n == 0.0 {
            return None;
        }
        if w == 0.0 || im.norm() <= 1e-12 * re_n {
            if w != 0.0 {
                return None;
            }
            return Some(re.transpose() / (re_n * re_n));
        }
        let mut g2 = DMatrix::zeros(re.nrows(), 2);
        g2.set_column(0, &re.column(0));
        g2.set_column(1, &im.column(0));
        let gtg = g2.transpose() * &g2;
        if gtg.determinant().abs() <= 1e-14 * gtg.norm_squared() {
            return None;
        }
        let inv = gtg.try_inverse()?;
        let rhs = DVector::from_vec(vec![1.0, 0.0]);
        let f = g2 * (inv * rhs);
        Some(DMatrix::from_row_slice(1, f.len(), f.as_slice()))
    };
    let cost = |w: f64| least_norm(w).map_or(f64::INFINITY, |f| f.norm());
    let wmax = eigenvalues(&acl).iter().map(|z| z.norm()).fold(1.0, f64::max) * 1e3;
    let wmin = wmax * 1e-8;
    let mut best = (cost(0.0), 0.0);
    let npts = 4000;
    let mut grid = Vec::with_capacity(npts);
    for i in 0..npts {
        let w = wmin * (wmax / wmin).powf(i as f64 / (npts - 1) as f64);
        let c = cost(w);
        grid.push((w, c));
        if c < best.0 {
            best = (c, w);
        }
    }
    // Golden-section refinement around the best grid point.
    if best.1 > 0.0 {
        let i = grid.iter().position(|&(w, _)| w == best.1).unwrap_or(0);
        let (mut lo, mut hi) = (grid[i.saturating_sub(1)].0, grid[(i + 1).min(npts - 1)].0);
        let phi = 0.5 * (5f64.sqrt() - 1.0);
        for _ in 0..100 {
            let x1 = hi - phi * (hi - lo);
            let x2 = lo + phi * (hi - lo);
            if cost(x1) < cost(x2) { hi = x2 } else { lo = x1 }
        }
        let w = 0.5 * (lo + hi);
        if cost(w) < best.0 {
            best = (cost(w), w);
        }
    }
    let f = least_norm(best.1)?;
    Some(StabilityRadius { radius: best.0, crossing_radps: best.1, delta_k: &f * E })
}

/// Deterministic xorshift for reproducible sampling.
#[derive(Debug, Clone)]
pub struct Rng(pub u64);
impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    pub(crate) fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        (-2.0 * self.uniform().ln()).sqrt() * (std::f64::consts::TAU * self.uniform()).cos()
    }
    /// A matrix uniformly distributed in the unit Frobenius ball.
    pub fn in_unit_ball(&mut self, rows: usize, cols: usize) -> DMatrix<f64> {
        let m = DMatrix::from_fn(rows, cols, |_, _| self.normal());
        let r = self.uniform().powf(1.0 / (rows * cols) as f64);
        &m * (r / m.norm())
    }
}

/// Outcome of a perturbed loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopFigures {
    /// Largest pole real part.
    pub max_real: f64,
    /// H∞ norm (`None` if unstable).
    pub hinf: Option<f64>,
}

/// Poles and norm of the loop with gain K + ΔK.
#[allow(non_snake_case)]
pub fn loop_figures(model: &DesignModel, K: &DMatrix<f64>) -> LoopFigures {
    let (a, b, c, d) = model.closed_loop(K);
    let max_real = spectral_abscissa(&a);
    LoopFigures { max_real, hinf: hinf_norm(&a, &b, &c, &d).map(|h| h.value) }
}

/// Fragility of a gain under ΔK = H F E, ‖F‖ ≤ 1.
#[derive(Debug, Clone, PartialEq)]
pub struct Fragility {
    /// Samples drawn uniformly in the unit ball.
    pub samples: usize,
    /// Fraction of sampled loops that are stable.
    pub stable_fraction: f64,
    /// Worst H∞ norm found over the stable samples and both searches: a lower bound on the
    /// class's worst case, reached at `worst_norm_f`.
    pub worst_norm: f64,
    /// The F that gave `worst_norm`.
    pub worst_norm_f: DMatrix<f64>,
    /// Largest pole real part found (samples and worst-case search).
    pub worst_max_real: f64,
    /// The F that gave `worst_max_real`.
    pub worst_f: DMatrix<f64>,
}

/// Samples F in the unit ball, then searches the unit sphere for the F that moves a pole
/// furthest right (random restarts from the worst samples, pattern search with shrinking steps).
#[allow(non_snake_case)]
pub fn fragility(
    model: &DesignModel,
    K: &DMatrix<f64>,
    H: &DMatrix<f64>,
    E: &DMatrix<f64>,
    samples: usize,
    seed: u64,
) -> Fragility {
    let mut rng = Rng(seed | 1);
    let (k, q) = (H.ncols(), E.nrows());
    let figures = |F: &DMatrix<f64>| loop_figures(model, &(K + H * F * E));
    let closed_loop = |F: &DMatrix<f64>| model.closed_loop(&(K + H * F * E));
    let mut stable = 0usize;
    let mut worst = (0.0f64, DMatrix::zeros(k, q));
    let mut by_norm: Vec<(f64, DMatrix<f64>)> = Vec::with_capacity(samples);
    let mut scored: Vec<(f64, DMatrix<f64>)> = Vec::with_capacity(samples);
    for _ in 0..samples {
        let F = rng.in_unit_ball(k, q);
        let f = figures(&F);
        if let Some(h) = f.hinf {
            stable += 1;
            by_norm.push((h, F.clone()));
        }
        scored.push((f.max_real, F));
    }
    // The ball's extreme points along each axis of F join the candidates: a uniform sample of
    // a ball in several dimensions lies near its sphere but rarely near its axes.
    for i in 0..k {
        for j in 0..q {
            for sign in [-1.0, 1.0] {
                let F = DMatrix::from_fn(k, q, |r, c| if (r, c) == (i, j) { sign } else { 0.0 });
                if let Some(h) = figures(&F).hinf {
                    by_norm.push((h, F));
                }
            }
        }
    }
    by_norm.sort_by(|a, b| b.0.total_cmp(&a.0));
    // The norm's own search, from the five worst candidates: the worst case of the norm need
    // not be where the poles are worst, nor on the sphere.
    for (h, start) in by_norm.iter().take(5) {
        let (h, F) = climb_norm(model, K, H, E, start.clone(), *h, &mut rng);
        if h > worst.0 {
            worst = (h, F);
        }
    }
    let mut worst_norm = worst.0;
    scored.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut best = scored.first().cloned().unwrap_or((f64::NEG_INFINITY, DMatrix::zeros(k, q)));
    // Worst case: the sphere (poles move monotonically with the perturbation size in practice,
    // and the boundary holds every extreme point of the ball).
    for (_, start) in scored.iter().take(5) {
        let mut F = start / start.norm().max(1e-300);
        let mut cur = spectral_abscissa(&closed_loop(&F).0);
        let mut step = 0.5;
        while step > 1e-6 {
            let mut moved = false;
            for _ in 0..8 {
                let trial = &F + DMatrix::from_fn(k, q, |_, _| rng.normal()) * step;
                let trial = &trial / trial.norm();
                // The search climbs on the poles alone; the norm (a Hamiltonian iteration, most
                // of the cost) only for the points it keeps.
                let (a, b, c, d) = closed_loop(&trial);
                let max_real = spectral_abscissa(&a);
                if max_real > cur {
                    cur = max_real;
                    if let Some(h) = hinf_norm(&a, &b, &c, &d)
                        && h.value > worst_norm
                    {
                        worst_norm = h.value;
                        worst.1 = trial.clone();
                    }
                    F = trial;
                    moved = true;
                }
            }
            if !moved {
                step *= 0.5;
            }
        }
        if cur > best.0 {
            best = (cur, F);
        }
    }
    Fragility {
        samples,
        stable_fraction: stable as f64 / samples.max(1) as f64,
        worst_norm,
        worst_norm_f: worst.1,
        worst_max_real: best.0,
        worst_f: best.1,
    }
}

/// Compass search on the H∞ norm of the loop K + H F E over the unit ball ‖F‖_F ≤ 1: a step
/// along each entry of F in both directions, projected back into the ball, kept when the loop
/// is stable and its norm larger; a random direction besides, so that ridges across the axes
/// are climbed too; the step halves when none helps, from 0.25 down to 1e-4 (the norm then
/// moves by about 1e-4 of itself), at most 1500 norms a start. From `(h, F)`, a member;
/// returns the largest norm found and its F.
#[allow(non_snake_case)]
fn climb_norm(
    model: &DesignModel,
    K: &DMatrix<f64>,
    H: &DMatrix<f64>,
    E: &DMatrix<f64>,
    mut F: DMatrix<f64>,
    mut h: f64,
    rng: &mut Rng,
) -> (f64, DMatrix<f64>) {
    let (k, q) = (H.ncols(), E.nrows());
    let norm_at = |trial: &DMatrix<f64>| {
        let (a, b, c, d) = model.closed_loop(&(K + H * trial * E));
        hinf_norm(&a, &b, &c, &d).map(|n| n.value)
    };
    let into_ball = |mut m: DMatrix<f64>| {
        let n = m.norm();
        if n > 1.0 {
            m /= n;
        }
        m
    };
    let mut step = 0.25;
    let mut evaluations = 0;
    while step > 1e-4 && evaluations < 1500 {
        let mut moved = false;
        let random = DMatrix::from_fn(k, q, |_, _| rng.normal());
        let random = &random / random.norm().max(1e-300);
        let mut directions: Vec<DMatrix<f64>> = vec![random.clone(), -random];
        for idx in 0..k * q {
            let unit = DMatrix::from_fn(k, q, |r, c| if r * q + c == idx { 1.0 } else { 0.0 });
            directions.push(unit.clone());
            directions.push(-unit);
        }
        for dir in directions {
            evaluations += 1;
            let trial = into_ball(&F + dir * step);
            if let Some(t) = norm_at(&trial)
                && t > h
            {
                (h, F) = (t, trial);
                moved = true;
            }
        }
        if !moved {
            step *= 0.5;
        }
    }
    (h, F)
}

/// The loop with the gain scaled, K(1 + δ), for each δ.
#[allow(non_snake_case)]
pub fn gain_sweep(model: &DesignModel, K: &DMatrix<f64>, deltas: &[f64]) -> Vec<(f64, LoopFigures)> {
    deltas.iter().map(|&d| (d, loop_figures(model, &(K * (1.0 + d))))).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_order_lowpass_norm_and_zero() {
        // G(s) = 2 / (s + 4): ‖G‖∞ = 0.5 at ω = 0.
        let (a, b, c, d) = (
            DMatrix::from_row_slice(1, 1, &[-4.0]),
            DMatrix::from_row_slice(1, 1, &[1.0]),
            DMatrix::from_row_slice(1, 1, &[2.0]),
            DMatrix::from_row_slice(1, 1, &[0.0]),
        );
        let h = hinf_norm(&a, &b, &c, &d).unwrap();
        assert!((h.value - 0.5).abs() < 1e-8, "{h:?}");
        // G(s) + 1 = (s + 6)/(s + 4): zero at −6.
        let z = siso_zeros(&a, &b, &c, 1.0).unwrap();
        // Strictly proper: G(s) = (s + 2)/((s + 1)(s + 3)(s + 4)) = (s + 2)/(s³ + 8s² + 19s + 12),
        // relative degree 2, one zero at −2.
        let g = crate::weighting::Filter::from_tf(&[1.0, 2.0], &[1.0, 8.0, 19.0, 12.0]).unwrap();
        let zs = siso_zeros(&g.A, &g.B, &g.C, 0.0).unwrap();
        assert_eq!(zs.len(), 1, "{zs:?}");
        assert!((zs[0].re + 2.0).abs() < 1e-9 && zs[0].im.abs() < 1e-9, "{zs:?}");
        // Two zeros, complex: (s² + 2s + 5)/((s + 1)(s + 2)(s + 3)(s + 4)).
        let g = crate::weighting::Filter::from_tf(&[1.0, 2.0, 5.0], &[1.0, 10.0, 35.0, 50.0, 24.0]).unwrap();
        let zs = siso_zeros(&g.A, &g.B, &g.C, 0.0).unwrap();
        assert_eq!(zs.len(), 2, "{zs:?}");
        assert!(zs.iter().all(|z| (z.re + 1.0).abs() < 1e-8 && (z.im.abs() - 2.0).abs() < 1e-8), "{zs:?}");
        assert!((z[0].re + 6.0).abs() < 1e-12);
    }

    #[test]
    fn resonance_peak_matches_closed_form() {
        // G(s) = 1 / (s² + 2ζs + 1), ζ = 0.1: peak 1/(2ζ√(1−ζ²)) at ω = √(1−2ζ²).
        let z = 0.1f64;
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -1.0, -2.0 * z]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let c = DMatrix::from_row_slice(1, 2, &[1.0, 0.0]);
        let d = DMatrix::zeros(1, 1);
        let h = hinf_norm(&a, &b, &c, &d).unwrap();
        let want = 1.0 / (2.0 * z * (1.0 - z * z).sqrt());
        assert!((h.value - want).abs() / want < 1e-8, "{} vs {want}", h.value);
        assert!((h.peak_radps - (1.0 - 2.0 * z * z).sqrt()).abs() < 1e-3);
        assert!(hinf_norm(&(-a.clone()), &b, &c, &d).is_none());
    }
}
