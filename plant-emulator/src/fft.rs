//! FFT plans shared by every run of a process: `rig sim`'s five runs planned the same lengths
//! thirty times over (the stability verdict's six signals, the report's records), and planning
//! a length with a large prime factor (Bluestein's twiddles, a sine and a cosine per point) costs
//! more than the transforms (`valgrind --tool=callgrind`: 578 M of a default `rig sim`'s 18.6 G
//! instructions). A plan is a pure function of its length and direction, so a shared one
//! transforms bit for bit as a fresh planner's does.

use std::sync::Arc;

use crate::memo::Kept;

/// A planned transform.
pub type Plan = Arc<dyn rustfft::Fft<f64>>;

/// How many plans are kept per direction: the lengths a study at one speed and duration asks
/// for (record, record after start-up, Welch and Sperling segments, the track grid), with room.
const KEPT_PLANS: usize = 12;

/// The forward transform of length `n`, planned once per process for each of the last
/// [`KEPT_PLANS`] lengths.
pub fn forward(n: usize) -> Plan {
    static PLANNED: Kept<usize, Plan> = Kept::new();
    PLANNED.get(n, KEPT_PLANS, || rustfft::FftPlanner::<f64>::new().plan_fft_forward(n))
}

/// The inverse transform of length `n` (unnormalised), planned once per process like
/// [`forward`].
pub fn inverse(n: usize) -> Plan {
    static PLANNED: Kept<usize, Plan> = Kept::new();
    PLANNED.get(n, KEPT_PLANS, || rustfft::FftPlanner::<f64>::new().plan_fft_inverse(n))
}

#[cfg(test)]
mod tests {
    use rustfft::num_complex::Complex;

    /// A kept plan transforms as a fresh planner's plan does, bit for bit, for a power of two, a
    /// mixed-radix length and one with a large prime factor (Bluestein), in both directions.
    #[test]
    fn kept_plans_transform_as_fresh_ones() {
        for n in [4096, 6000, 59_001] {
            let x: Vec<Complex<f64>> =
                (0..n).map(|k| Complex::new((k as f64 * 0.37).sin(), (k as f64 * 0.011).cos())).collect();
            for inverse in [false, true] {
                let run = |plan: &dyn rustfft::Fft<f64>| {
                    let mut b = x.clone();
                    plan.process(&mut b);
                    b
                };
                let mut planner = rustfft::FftPlanner::<f64>::new();
                let fresh = if inverse { planner.plan_fft_inverse(n) } else { planner.plan_fft_forward(n) };
                // Twice: planned here, then taken from the list.
                for _ in 0..2 {
                    let kept = if inverse { super::inverse(n) } else { super::forward(n) };
                    let (a, b) = (run(&*kept), run(&*fresh));
                    assert!(
                        a.iter()
                            .zip(&b)
                            .all(|(p, q)| p.re.to_bits() == q.re.to_bits() && p.im.to_bits() == q.im.to_bits()),
                        "n {n}, inverse {inverse}: the kept plan differs"
                    );
                }
            }
        }
    }
}
