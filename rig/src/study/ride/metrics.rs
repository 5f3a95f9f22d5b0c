//! Ride-comfort figures of one acceleration record: maxima, r.m.s., Sperling (plant-emulator's
//! implementation, 5 s rectangular windows), the EN 12299 lateral comfort figure, spectra,
//! wavelet packet energies and the amplitude distribution.

use std::f64::consts::PI;

use rustfft::num_complex::Complex;
use serde::Serialize;

/// Largest single-sided FFT amplitude of the whole record (mean removed) and its frequency.
pub fn fft_max(x: &[f64], fs: f64) -> (f64, f64) {
    let n = x.len();
    if n < 2 {
        return (0.0, 0.0);
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let mut buf: Vec<Complex<f64>> = x.iter().map(|v| Complex::new(v - mean, 0.0)).collect();
    plant_emulator::fft::forward(n).process(&mut buf);
    let mut best = (0.0, 0.0);
    for (k, b) in buf.iter().enumerate().take(n / 2 + 1).skip(1) {
        let a = 2.0 * b.norm() / n as f64;
        if a > best.0 {
            best = (a, k as f64 * fs / n as f64);
        }
    }
    best
}

/// Welch PSD (Hann, 50 % overlap, segments of 8192 samples ≈ 0.12 Hz at 1 kHz), one-sided, in
/// units²/Hz over Hz.
pub fn psd_hz(x: &[f64], fs: f64) -> Vec<(f64, f64)> {
    let seg = 8192.min(x.len().next_power_of_two() / 2).max(16);
    // plant_emulator's welch works in rad/s; move to Hz: S(f) = 2π S(ω).
    plant_emulator::track::welch(x, 1.0 / fs, seg).into_iter().map(|(w, s)| (w / (2.0 * PI), s * 2.0 * PI)).collect()
}

/// Edges of the octave bands of [`octave_rms`], Hz: 0.25–0.5 … 16–32 Hz, which hold the car
/// body's modes (about 1 Hz), the bogies' kinematic and hunting motion (2–4 Hz at 300 km/h)
/// and what the suspension passes on from the wheelsets above them.
pub const OCTAVE_EDGES_HZ: [f64; 8] = [0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0];

/// R.m.s. of the record in each octave band of [`OCTAVE_EDGES_HZ`]: √∫ S(f) df over the band
/// (trapezoids on the Welch PSD of [`psd_hz`], the band's edges interpolated), so that one can see
/// in which band one law rides better than another.
pub fn octave_rms(psd: &[(f64, f64)]) -> Vec<f64> {
    let at = |f: f64| {
        let k = psd.partition_point(|(g, _)| *g < f);
        match (k.checked_sub(1).and_then(|j| psd.get(j)), psd.get(k)) {
            (Some(&(f0, s0)), Some(&(f1, s1))) if f1 > f0 => s0 + (s1 - s0) * (f - f0) / (f1 - f0),
            (_, Some(&(_, s))) | (Some(&(_, s)), None) => s,
            (None, None) => 0.0,
        }
    };
    OCTAVE_EDGES_HZ
        .windows(2)
        .map(|b| {
            let (lo, hi) = (b[0], b[1]);
            let mut pts = vec![(lo, at(lo))];
            pts.extend(psd.iter().copied().filter(|(f, _)| *f > lo && *f < hi));
            pts.push((hi, at(hi)));
            pts.windows(2).map(|w| 0.5 * (w[0].1 + w[1].1) * (w[1].0 - w[0].0)).sum::<f64>().max(0.0).sqrt()
        })
        .collect()
}

/// Maximum of the PSD above 0.2 Hz and its frequency.
pub fn psd_max(psd: &[(f64, f64)]) -> (f64, f64) {
    psd.iter().filter(|(f, _)| *f >= 0.2).fold((0.0, 0.0), |b, &(f, s)| if s > b.0 { (s, f) } else { b })
}

/// |W_d(j2πf)| of EN 12299 / ISO 2631-1 (horizontal comfort): band limits 0.4 Hz and 100 Hz
/// (second order, Q = 1/√2), acceleration–velocity transition f3 = f4 = 2 Hz, Q4 = 0.63.
pub fn wd_gain(f: f64) -> f64 {
    let s = Complex::new(0.0, 2.0 * PI * f);
    let (w1, w2, w3, w4) = (2.0 * PI * 0.4, 2.0 * PI * 100.0, 2.0 * PI * 2.0, 2.0 * PI * 2.0);
    let q = std::f64::consts::FRAC_1_SQRT_2;
    let hh = s * s / (s * s + s * (w1 / q) + w1 * w1);
    let hl = Complex::new(w2 * w2, 0.0) / (s * s + s * (w2 / q) + w2 * w2);
    let ht = (Complex::new(1.0, 0.0) + s / w3) / (Complex::new(1.0, 0.0) + s / (0.63 * w4) + s * s / (w4 * w4));
    (hh * hl * ht).norm()
}

/// The record weighted by W_d (in the frequency domain: exact magnitude, zero phase).
pub fn wd_weighted(x: &[f64], fs: f64) -> Vec<f64> {
    let n = x.len();
    let mut buf: Vec<Complex<f64>> = x.iter().map(|v| Complex::new(*v, 0.0)).collect();
    plant_emulator::fft::forward(n).process(&mut buf);
    for (k, b) in buf.iter_mut().enumerate() {
        let kk = if k <= n / 2 { k } else { n - k };
        *b *= wd_gain(kk as f64 * fs / n as f64);
    }
    plant_emulator::fft::inverse(n).process(&mut buf);
    buf.iter().map(|c| c.re / n as f64).collect()
}

/// EN 12299 lateral comfort figure N_y = 6·a_y,P95 (the lateral term of the standard method
/// N_MV: the 95th percentile of W_d-weighted r.m.s. values over consecutive 5 s windows), with
/// the standard's N_MV scale.
pub fn en12299_lateral(x: &[f64], fs: f64) -> Option<(f64, &'static str)> {
    let n = (5.0 * fs) as usize;
    let w = wd_weighted(x, fs);
    let mut rms: Vec<f64> = w.chunks_exact(n).map(plant_emulator::comfort::rms).collect();
    if rms.is_empty() {
        return None;
    }
    rms.sort_by(f64::total_cmp);
    let p95 = rms[((0.95 * rms.len() as f64).ceil() as usize).clamp(1, rms.len()) - 1];
    let v = 6.0 * p95;
    let class = match v {
        v if v < 1.0 => "very comfortable",
        v if v < 2.0 => "comfortable",
        v if v < 4.0 => "medium",
        v if v < 5.0 => "uncomfortable",
        _ => "very uncomfortable",
    };
    Some((v, class))
}

/// Daubechies-4 (db2) analysis filters.
fn db4() -> ([f64; 4], [f64; 4]) {
    let s3 = 3f64.sqrt();
    let d = 4.0 * 2f64.sqrt();
    let h = [(1.0 + s3) / d, (3.0 + s3) / d, (3.0 - s3) / d, (1.0 - s3) / d];
    let g = [h[3], -h[2], h[1], -h[0]];
    (h, g)
}

fn split(x: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let (h, g) = db4();
    let n = x.len();
    let half = n / 2;
    let mut a = vec![0.0; half];
    let mut d = vec![0.0; half];
    for k in 0..half {
        for j in 0..4 {
            let v = x[(2 * k + j) % n];
            a[k] += h[j] * v;
            d[k] += g[j] * v;
        }
    }
    (a, d)
}

fn merge(a: &[f64], d: &[f64]) -> Vec<f64> {
    let (h, g) = db4();
    let n = 2 * a.len();
    let mut x = vec![0.0; n];
    for k in 0..a.len() {
        for j in 0..4 {
            x[(2 * k + j) % n] += h[j] * a[k] + g[j] * d[k];
        }
    }
    x
}

/// Wavelet packet decomposition (db4, periodic) to `levels`: relative energy per band in
/// frequency order (Gray-code reordering of the packet tree) and the relative reconstruction
/// error max|x − x̂| / max|x|. The record is cut to a multiple of 2^levels.
pub fn wavelet_packets(x: &[f64], levels: u32) -> (Vec<f64>, f64) {
    let m = 1usize << levels;
    let n = x.len() / m * m;
    if n == 0 {
        return (vec![], 0.0);
    }
    let mut nodes = vec![x[..n].to_vec()];
    for _ in 0..levels {
        let mut next = Vec::with_capacity(nodes.len() * 2);
        for (i, v) in nodes.iter().enumerate() {
            let (a, d) = split(v);
            // Natural (Paley) order → frequency order: swap children of odd nodes.
            if i % 2 == 0 {
                next.push(a);
                next.push(d);
            } else {
                next.push(d);
                next.push(a);
            }
        }
        nodes = next;
    }
    let total: f64 = nodes.iter().flatten().map(|v| v * v).sum();
    let energies: Vec<f64> =
        nodes.iter().map(|b| b.iter().map(|v| v * v).sum::<f64>() / total.max(f64::MIN_POSITIVE)).collect();
    // Reconstruction, undoing the reordering.
    let mut level = nodes;
    for _ in 0..levels {
        let mut up = Vec::with_capacity(level.len() / 2);
        for (i, pair) in level.chunks_exact(2).enumerate() {
            let (a, d) = if i % 2 == 0 { (&pair[0], &pair[1]) } else { (&pair[1], &pair[0]) };
            up.push(merge(a, d));
        }
        level = up;
    }
    let xr = &level[0];
    let peak = x[..n].iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let err = x[..n].iter().zip(xr).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    (energies, if peak > 0.0 { err / peak } else { err })
}

/// The amplitude distribution of a record.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Distribution {
    /// Mean.
    pub mean: f64,
    /// Standard deviation.
    pub std: f64,
    /// Skewness (0 for a normal distribution).
    pub skewness: f64,
    /// Kurtosis (3 for a normal distribution).
    pub kurtosis: f64,
    /// Jarque–Bera statistic n/6·(S² + (K − 3)²/4): χ²(2) under normality (5 % critical 5.99).
    pub jarque_bera: f64,
    /// Histogram bin edges (41).
    pub edges: Vec<f64>,
    /// Counts per bin (40).
    pub counts: Vec<u64>,
}

/// Moments, Jarque–Bera and a 40-bin histogram over ±4σ.
pub fn distribution(x: &[f64]) -> Distribution {
    let n = x.len().max(1) as f64;
    let mean = x.iter().sum::<f64>() / n;
    let m = |p: i32| x.iter().map(|v| (v - mean).powi(p)).sum::<f64>() / n;
    let (m2, m3, m4) = (m(2), m(3), m(4));
    let std = m2.sqrt();
    let skewness = if m2 > 0.0 { m3 / m2.powf(1.5) } else { 0.0 };
    let kurtosis = if m2 > 0.0 { m4 / (m2 * m2) } else { 0.0 };
    let jarque_bera = n / 6.0 * (skewness * skewness + (kurtosis - 3.0).powi(2) / 4.0);
    let lo = mean - 4.0 * std;
    let w = 8.0 * std / 40.0;
    let edges: Vec<f64> = (0..=40).map(|k| lo + k as f64 * w).collect();
    let mut counts = vec![0u64; 40];
    if w > 0.0 {
        for v in x {
            let k = ((v - lo) / w).floor();
            if (0.0..40.0).contains(&k) {
                counts[k as usize] += 1;
            }
        }
    }
    Distribution { mean, std, skewness, kurtosis, jarque_bera, edges, counts }
}

/// The median (NaN for none): the middle value, or the mean of the two middle ones.
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Change against a baseline, percent, with the paper's sign (Tables 1–3: −51.22 % is a
/// reduction): (value − baseline) / baseline · 100.
pub fn change(baseline: f64, value: f64) -> f64 {
    if baseline == 0.0 { 0.0 } else { (value - baseline) / baseline * 100.0 }
}
