//! Frequency weights of the comfort-weighted designs: the comfort weighting on the car body's
//! acceleration (EN 12299 / ISO 2631-1 W_d, or Sperling's weighting) and the shaping of the
//! track-side velocity, as SISO state-space filters the design models are augmented with.
//!
//! - **W_d** (EN 12299 lateral comfort, ISO 2631-1 / ISO 8041 Table 3.1): band limiting
//!   f1 = 0.4 Hz, f2 = 100 Hz (second-order Butterworth each, Q = 1/√2) and the
//!   acceleration–velocity transition f3 = f4 = 2 Hz, Q4 = 0.63; K = 1. These are rational
//!   transfer functions, so the realisation is exact. The design uses it without the 100 Hz
//!   low-pass ([`ComfortWeighting::Wd`], 4 states: a 628 rad/s pole would only stiffen the LMIs;
//!   its effect below 50 Hz is under 3 %); [`wd_full`] keeps it, for the test against the table.
//! - **Sperling** (lateral): Sperling's frequency-correction B(f) in its rational form,
//!   B_v(f) = 0.588·√((1.911 f² + (0.25 f²)²) / ((1 − 0.277 f²)² + (1.563 f − 0.0368 f³)²)),
//!   B_lateral = 1.25·B_v (Garg & Dukkipati, *Dynamics of Railway Vehicle Systems*, 1984, §12):
//!   |N(jf)/D(jf)| with N(p) = √1.911 p + 0.25 p², D(p) = 1 + 1.563 p + 0.277 p² + 0.0368 p³,
//!   p = s/2π. Exact, 3 states.
//! - **Track velocity**: the German spectra of the alignment (`plant-emulator/src/track.rs`),
//!   S(Ω) = A Ωc² / ((Ω² + Ωr²)(Ω² + Ωc²)), give at speed v a lateral velocity PSD
//!   ∝ ω² / ((ω² + ωr²)(ω² + ωc²)) with ωr = vΩr, ωc = vΩc. [`TrackShaping`] is its first-order
//!   fit ωc/(s + ωc): exact above ωr (0.27 Hz at 300 km/h), with the low-frequency roll-off
//!   below it dropped (its error is stated by [`TrackShaping::fit_error_db`]). Its single state
//!   *is* the track-side velocity, which the controller estimates (body velocity minus stroke
//!   velocity), so the augmented state feedback stays implementable.

use nalgebra::DMatrix;

/// A SISO filter ẋ = A x + B u, y = C x + D u (continuous time).
#[allow(non_snake_case)]
#[derive(Debug, Clone, PartialEq)]
pub struct Filter {
    /// State matrix (n × n).
    pub A: DMatrix<f64>,
    /// Input (n × 1).
    pub B: DMatrix<f64>,
    /// Output (1 × n).
    pub C: DMatrix<f64>,
    /// Feed-through.
    pub D: f64,
}

impl Filter {
    /// The controllable canonical realisation of num(s)/den(s), coefficients in descending
    /// powers, deg num ≤ deg den, den monic after normalisation. `None` if improper or den has a
    /// zero leading coefficient.
    #[allow(non_snake_case)]
    pub fn from_tf(num: &[f64], den: &[f64]) -> Option<Self> {
        let lead = *den.first()?;
        if lead == 0.0 || num.len() > den.len() {
            return None;
        }
        let n = den.len() - 1;
        let a: Vec<f64> = den.iter().map(|x| x / lead).collect();
        let mut b = vec![0.0; den.len() - num.len()];
        b.extend(num.iter().map(|x| x / lead));
        let d = b[0];
        let mut A = DMatrix::zeros(n, n);
        for i in 0..n.saturating_sub(1) {
            A[(i, i + 1)] = 1.0;
        }
        for j in 0..n {
            A[(n - 1, j)] = -a[n - j];
        }
        let mut B = DMatrix::zeros(n, 1);
        if n > 0 {
            B[(n - 1, 0)] = 1.0;
        }
        // y = Σ (b_k − a_k d) s^k part: C_j = b_{n−j} − a_{n−j}·d.
        let C = DMatrix::from_fn(1, n, |_, j| b[n - j] - a[n - j] * d);
        Some(Self { A, B, C, D: d })
    }

    /// This filter followed by `next` (y = next(self(u))).
    #[allow(non_snake_case)]
    pub fn then(&self, next: &Filter) -> Filter {
        let (n1, n2) = (self.n(), next.n());
        let mut A = DMatrix::zeros(n1 + n2, n1 + n2);
        A.view_mut((0, 0), (n1, n1)).copy_from(&self.A);
        A.view_mut((n1, n1), (n2, n2)).copy_from(&next.A);
        A.view_mut((n1, 0), (n2, n1)).copy_from(&(&next.B * &self.C));
        let mut B = DMatrix::zeros(n1 + n2, 1);
        B.view_mut((0, 0), (n1, 1)).copy_from(&self.B);
        B.view_mut((n1, 0), (n2, 1)).copy_from(&(&next.B * self.D));
        let mut C = DMatrix::zeros(1, n1 + n2);
        C.view_mut((0, 0), (1, n1)).copy_from(&(&self.C * next.D));
        C.view_mut((0, n1), (1, n2)).copy_from(&next.C);
        Filter { A, B, C, D: self.D * next.D }
    }

    /// State dimension.
    pub fn n(&self) -> usize {
        self.A.nrows()
    }

    /// |G(j2πf)|.
    pub fn gain_at_hz(&self, f_hz: f64) -> f64 {
        let d = DMatrix::from_element(1, 1, self.D);
        crate::response::sigma_max(&self.A, &self.B, &self.C, &d, std::f64::consts::TAU * f_hz)
    }

    /// Exact zero-order-hold discretisation at step `dt_s`: x⁺ = Ad x + Bd u.
    #[allow(non_snake_case)]
    pub fn discretise(&self, dt_s: f64) -> (DMatrix<f64>, DMatrix<f64>) {
        let n = self.n();
        let mut m = DMatrix::zeros(n + 1, n + 1);
        m.view_mut((0, 0), (n, n)).copy_from(&(&self.A * dt_s));
        m.view_mut((0, n), (n, 1)).copy_from(&(&self.B * dt_s));
        let e = m.exp();
        (e.view((0, 0), (n, n)).into_owned(), e.view((0, n), (n, 1)).into_owned())
    }

    /// Per-state amplitude when the input is a sinusoid of amplitude `u_amp` at `f_hz`:
    /// |((j2πf)I − A)⁻¹ B|·u_amp. The typical amplitudes of the filter's states in ride.
    pub fn state_amplitudes(&self, f_hz: f64, u_amp: f64) -> Vec<f64> {
        use nalgebra::Complex;
        let n = self.n();
        let w = std::f64::consts::TAU * f_hz;
        let m = DMatrix::<Complex<f64>>::identity(n, n) * Complex::new(0.0, w) - self.A.map(|x| Complex::new(x, 0.0));
        let b = self.B.map(|x| Complex::new(x, 0.0));
        match m.lu().solve(&b) {
            Some(x) => x.iter().map(|z| z.norm() * u_amp).collect(),
            None => vec![f64::NAN; n],
        }
    }
}

/// Which comfort weighting the acceleration output of a design carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ComfortWeighting {
    /// EN 12299 / ISO 2631-1 W_d without the 100 Hz band limit (4 states).
    Wd,
    /// Sperling's lateral frequency correction B(f) (3 states).
    Sperling,
}

impl ComfortWeighting {
    /// Name on the command line and in gain files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Wd => "wd",
            Self::Sperling => "sperling",
        }
    }

    /// Parses a name.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "wd" => Some(Self::Wd),
            "sperling" => Some(Self::Sperling),
            _ => None,
        }
    }

    /// The filter.
    pub fn filter(self) -> Filter {
        match self {
            Self::Wd => wd_high_pass().then(&wd_transition()),
            Self::Sperling => sperling_lateral(),
        }
    }
}

const TAU: f64 = std::f64::consts::TAU;

/// The standard weights below are built from constant coefficients whose denominators lead with
/// a non-zero term and are at least the numerators' degree, so `Filter::from_tf` cannot refuse
/// them; the tests `wd_full_matches_the_iso_table…` and `sperling_realisation_equals_the_formula`
/// build every one.
const PROPER: &str = "constant proper transfer function";

/// Band-limiting high-pass of W_d: s²/(s² + ω1/Q1 s + ω1²), f1 = 0.4 Hz, Q1 = 1/√2.
#[allow(clippy::expect_used)] // see PROPER
fn wd_high_pass() -> Filter {
    let w1 = TAU * 0.4;
    Filter::from_tf(&[1.0, 0.0, 0.0], &[1.0, w1 * std::f64::consts::SQRT_2, w1 * w1]).expect(PROPER)
}

/// Acceleration–velocity transition of W_d: (1 + s/ω3)/(1 + s/(Q4ω4) + s²/ω4²), 2 Hz, Q4 0.63.
#[allow(clippy::expect_used)] // see PROPER
fn wd_transition() -> Filter {
    let (w3, w4, q4) = (TAU * 2.0, TAU * 2.0, 0.63);
    let k = w4 * w4 / w3;
    Filter::from_tf(&[k, k * w3], &[1.0, w4 / q4, w4 * w4]).expect(PROPER)
}

/// The complete W_d of ISO 2631-1, with the 100 Hz low-pass band limit (6 states).
#[allow(clippy::expect_used)] // see PROPER
pub fn wd_full() -> Filter {
    let w2 = TAU * 100.0;
    let low = Filter::from_tf(&[w2 * w2], &[1.0, w2 * std::f64::consts::SQRT_2, w2 * w2]).expect(PROPER);
    low.then(&wd_high_pass()).then(&wd_transition())
}

/// Sperling's lateral frequency correction B(f) = 1.25 · 0.588 · |N(jf)/D(jf)| (see the module
/// documentation) as a filter in s = 2π p.
#[allow(clippy::expect_used)] // see PROPER
pub fn sperling_lateral() -> Filter {
    // N(p) = 0.25 p² + √1.911 p, D(p) = 0.0368 p³ + 0.277 p² + 1.563 p + 1, p = s/(2π).
    let k = 1.25 * 0.588;
    let (t, t2, t3) = (1.0 / TAU, 1.0 / (TAU * TAU), 1.0 / (TAU * TAU * TAU));
    let num = [k * 0.25 * t2, k * 1.911f64.sqrt() * t, 0.0];
    let den = [0.0368 * t3, 0.277 * t2, 1.563 * t, 1.0];
    Filter::from_tf(&num, &den).expect(PROPER)
}

/// Sperling's B(f), lateral, by the published formula.
pub fn sperling_lateral_formula(f: f64) -> f64 {
    let f2 = f * f;
    1.25 * 0.588
        * ((1.911 * f2 + (0.25 * f2).powi(2)) / ((1.0 - 0.277 * f2).powi(2) + (1.563 * f - 0.0368 * f * f2).powi(2)))
            .sqrt()
}

/// ISO 2631-1:1997 Table 3, W_d, the tabled factors at the one-third-octave centre frequencies
/// (Hz, factor).
pub const WD_TABLE: [(f64, f64); 30] = [
    (0.1, 0.0624),
    (0.125, 0.0973),
    (0.16, 0.158),
    (0.2, 0.243),
    (0.25, 0.365),
    (0.315, 0.530),
    (0.4, 0.713),
    (0.5, 0.853),
    (0.63, 0.944),
    (0.8, 0.992),
    (1.0, 1.011),
    (1.25, 1.008),
    (1.6, 0.968),
    (2.0, 0.890),
    (2.5, 0.776),
    (3.15, 0.642),
    (4.0, 0.512),
    (5.0, 0.409),
    (6.3, 0.323),
    (8.0, 0.253),
    (10.0, 0.202),
    (12.5, 0.161),
    (16.0, 0.125),
    (20.0, 0.100),
    (25.0, 0.0800),
    (31.5, 0.0632),
    (40.0, 0.0494),
    (50.0, 0.0388),
    (63.0, 0.0295),
    (80.0, 0.0211),
];

/// The shaping filter of the track-side lateral velocity: ωc/(s + ωc), ωc = v·Ωc.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackShaping {
    /// Corner, rad/s.
    pub corner_radps: f64,
}

/// The German spectra's corner wavenumbers Ωr, Ωc, rad/m (as in `plant-emulator/src/track.rs`).
pub const GERMAN_OMEGA_R: f64 = 0.0206;
/// See [`GERMAN_OMEGA_R`].
pub const GERMAN_OMEGA_C: f64 = 0.8246;

impl TrackShaping {
    /// The fit at a speed.
    pub fn at_speed(speed_mps: f64) -> Self {
        Self { corner_radps: speed_mps * GERMAN_OMEGA_C }
    }

    /// The filter (one state: the shaped velocity itself).
    pub fn filter(&self) -> Filter {
        let w = self.corner_radps;
        Filter {
            A: DMatrix::from_element(1, 1, -w),
            B: DMatrix::from_element(1, 1, w),
            C: DMatrix::identity(1, 1),
            D: 0.0,
        }
    }

    /// The spectrum's velocity PSD shape at speed v, normalised to 1 at ω → ωr ≪ ω ≪ ωc:
    /// ω²·ωc² / ((ω² + ωr²)(ω² + ωc²)).
    pub fn spectrum_shape(speed_mps: f64, omega: f64) -> f64 {
        let (wr, wc) = (speed_mps * GERMAN_OMEGA_R, speed_mps * GERMAN_OMEGA_C);
        let w2 = omega * omega;
        w2 * wc * wc / ((w2 + wr * wr) * (w2 + wc * wc))
    }

    /// Largest |10·log10(fit PSD / spectrum PSD)| over f in [f_lo, f_hi] Hz (200 log points).
    pub fn fit_error_db(&self, speed_mps: f64, f_lo: f64, f_hi: f64) -> f64 {
        (0..200)
            .map(|i| f_lo * (f_hi / f_lo).powf(i as f64 / 199.0))
            .map(|f| {
                let fit = self.filter().gain_at_hz(f).powi(2);
                (10.0 * (fit / Self::spectrum_shape(speed_mps, TAU * f)).log10()).abs()
            })
            .fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wd_full_matches_the_iso_table_and_the_design_filter_does_below_50_hz() {
        for (f, want) in WD_TABLE {
            let got = wd_full().gain_at_hz(f);
            assert!((got / want - 1.0).abs() < 0.02, "W_d at {f} Hz: {got} vs table {want}");
            if f <= 50.0 {
                let reduced = ComfortWeighting::Wd.filter().gain_at_hz(f);
                assert!((reduced / want - 1.0).abs() < 0.05, "design W_d at {f} Hz: {reduced} vs {want}");
            }
        }
    }

    #[test]
    fn sperling_realisation_equals_the_formula() {
        for f in [0.1, 0.5, 1.0, 2.0, 3.15, 5.0, 5.4, 8.0, 12.5, 20.0, 40.0] {
            let (got, want) = (sperling_lateral().gain_at_hz(f), sperling_lateral_formula(f));
            assert!((got / want - 1.0).abs() < 1e-9, "B({f}) = {got} vs {want}");
        }
        assert_eq!(ComfortWeighting::Sperling.filter().n(), 3);
        assert_eq!(ComfortWeighting::Wd.filter().n(), 4);
    }

    #[test]
    fn track_shaping_is_exact_above_the_low_corner() {
        let v = 300.0 / 3.6;
        let s = TrackShaping::at_speed(v);
        for f in [1.0, 3.0, 10.0, 30.0] {
            let fit = s.filter().gain_at_hz(f).powi(2);
            let want = TrackShaping::spectrum_shape(v, TAU * f);
            assert!((fit / want - 1.0).abs() < 0.10, "{f} Hz: {fit} vs {want}");
        }
        // The dropped roll-off below ωr = vΩr (0.27 Hz) shows at the band's lower edge: stated
        // (1.15 dB at 0.5 Hz, 300 km/h; docs/gains.md), not hidden.
        let (in_band, wide) = (s.fit_error_db(v, 0.5, 20.0), s.fit_error_db(v, 0.1, 20.0));
        println!("track shaping fit error at 300 km/h: {in_band:.2} dB over 0.5-20 Hz, {wide:.2} dB over 0.1-20 Hz");
        assert!((1.0..1.3).contains(&in_band), "{in_band}");
        assert!(wide > 3.0);
    }

    #[test]
    fn discretisation_matches_the_continuous_step_response() {
        let f = ComfortWeighting::Wd.filter();
        let (ad, bd) = f.discretise(1e-3);
        // Fine-step Euler reference over 0.5 s of a unit step.
        let mut x = DMatrix::zeros(f.n(), 1);
        let mut xr = DMatrix::zeros(f.n(), 1);
        for _ in 0..500 {
            x = &ad * &x + &bd;
            for _ in 0..100 {
                xr = &xr + (&f.A * &xr + &f.B) * 1e-5;
            }
        }
        let (y, yr) = ((&f.C * &x)[(0, 0)], (&f.C * &xr)[(0, 0)]);
        assert!((y - yr).abs() < 1e-3 * yr.abs().max(1e-3), "{y} vs {yr}");
    }
}
