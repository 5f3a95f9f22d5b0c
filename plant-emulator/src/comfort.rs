//! Ride comfort figures of an acceleration record: r.m.s. and the Sperling index.
//!
//! Sperling (lateral), spectral form: per spectral line W_i = 3.57·(A_i³/f_i·F(f_i))^0.1 with
//! A_i the amplitude in m/s² (3.57 = 0.896·100^0.3, the cm/s² form converted), F(f) = 0.8 f² for
//! 0.5–5.4 Hz, 650/f² for 5.4–26 Hz and 1 above; W = (Σ W_i¹⁰)^0.1 over 0.5–40 Hz. Window: 5 s
//! segments, rectangular (amplitudes of periodic components are exact; a Hann window would split
//! a line over three bins and inflate W), mean removed, W averaged over the segments.

use rustfft::num_complex::Complex;

/// Root mean square.
pub fn rms(x: &[f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
}

/// Largest absolute value.
pub fn max_abs(x: &[f64]) -> f64 {
    x.iter().fold(0.0, |m, v| m.max(v.abs()))
}

/// Sperling's frequency weighting F(f), lateral.
pub fn sperling_weight_lateral(f: f64) -> f64 {
    if f < 5.4 {
        0.8 * f * f
    } else if f < 26.0 {
        650.0 / (f * f)
    } else {
        1.0
    }
}

/// Sperling's frequency weighting F(f), vertical.
pub fn sperling_weight_vertical(f: f64) -> f64 {
    if f < 5.9 {
        0.325 * f * f
    } else if f < 20.0 {
        400.0 / (f * f)
    } else {
        1.0
    }
}

/// Segment length of the Sperling evaluation, s.
pub const SPERLING_SEGMENT_S: f64 = 5.0;

/// Sperling index of an acceleration record sampled at `fs` Hz, with the given weighting.
/// Returns `None` if the record is shorter than one segment.
pub fn sperling(x: &[f64], fs: f64, weight: fn(f64) -> f64) -> Option<f64> {
    let n = (SPERLING_SEGMENT_S * fs).round() as usize;
    if n == 0 || x.len() < n {
        return None;
    }
    let fft = crate::fft::forward(n);
    let mut buf = vec![Complex::new(0.0, 0.0); n];
    let (mut sum, mut count) = (0.0, 0usize);
    for seg in x.chunks_exact(n) {
        let mean = seg.iter().sum::<f64>() / n as f64;
        for (b, v) in buf.iter_mut().zip(seg) {
            *b = Complex::new(v - mean, 0.0);
        }
        fft.process(&mut buf);
        let mut acc = 0.0;
        for (k, b) in buf.iter().enumerate().take(n / 2 + 1).skip(1) {
            let f = k as f64 * fs / n as f64;
            if !(0.5..=40.0).contains(&f) {
                continue;
            }
            let amp = 2.0 * b.norm() / n as f64;
            let wi = 3.57 * (amp.powi(3) / f * weight(f)).powf(0.1);
            acc += wi.powi(10);
        }
        sum += acc.powf(0.1);
        count += 1;
    }
    Some(sum / count as f64)
}

/// Sperling's verbal scale.
pub fn sperling_class(w: f64) -> &'static str {
    match w {
        w if w < 1.0 => "below just noticeable",
        w if w < 2.0 => "just noticeable",
        w if w < 2.5 => "clearly noticeable",
        w if w < 3.0 => "more pronounced but not unpleasant",
        w if w < 3.25 => "strong, irregular, but still tolerable",
        w if w < 3.5 => "very irregular",
        w if w < 4.0 => "extremely irregular, unpleasant",
        _ => "harmful for long exposure",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One sinusoid of amplitude A at f (integer periods per segment): W = 3.57(A³ F(f)/f)^0.1.
    #[test]
    fn sperling_of_a_sinusoid_matches_the_hand_computation() {
        let fs = 1000.0;
        for (amp, f) in [(0.3, 1.0), (0.1, 2.0), (0.5, 8.0), (0.2, 30.0)] {
            let x: Vec<f64> = (0..20_000).map(|i| amp * (std::f64::consts::TAU * f * i as f64 / fs).sin()).collect();
            let w = sperling(&x, fs, sperling_weight_lateral).unwrap();
            let hand = 3.57 * (amp * amp * amp / f * sperling_weight_lateral(f)).powf(0.1);
            assert!((w - hand).abs() < 1e-9, "A {amp} f {f}: {w} vs {hand}");
        }
        // 0.3 m/s² at 1 Hz: 3.57·(0.027·0.8)^0.1 = 2.4328 (worked by hand).
        let x: Vec<f64> = (0..5000).map(|i| 0.3 * (std::f64::consts::TAU * i as f64 / 1000.0).sin()).collect();
        assert!((sperling(&x, 1000.0, sperling_weight_lateral).unwrap() - 2.4328).abs() < 1e-4);
    }

    #[test]
    fn rms_and_short_records() {
        assert!((rms(&[3.0, -4.0]) - (12.5f64).sqrt()).abs() < 1e-12);
        assert!(sperling(&[0.0; 10], 1000.0, sperling_weight_lateral).is_none());
    }
}
