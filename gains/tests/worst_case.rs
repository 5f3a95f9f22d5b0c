//! The class's worst case as `gains check` prints it: the LMI's γ is an upper bound on the H∞
//! norm of every member K + H F E (‖F‖ ≤ 1) of a nonfragile file's class, and the largest norm
//! the search finds is a lower bound that no independent sample beats by more than rounding.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use std::path::Path;

use gains::GainFile;
use gains::analysis::{fragility, hinf_norm};
use nalgebra::DMatrix;

/// SplitMix64: a generator that shares nothing with the analysis module's.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Standard normal by Box–Muller.
    fn normal(&mut self) -> f64 {
        let (u, v) = (self.next().max(1e-300), self.next());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
    /// Uniform in the unit Frobenius ball of r × c matrices.
    fn in_ball(&mut self, r: usize, c: usize) -> DMatrix<f64> {
        let g = DMatrix::from_fn(r, c, |_, _| self.normal());
        let radius = self.next().powf(1.0 / (r * c) as f64);
        &g / g.norm() * radius
    }
}

#[test]
fn the_certified_bound_is_above_every_norm_found_in_the_class() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut rng = SplitMix(20_261_225);
    for folder in ["default", "active"] {
        for name in ["nonfragile_yaw.toml", "nonfragile_lateral.toml"] {
            let g = GainFile::load(&root.join(folder).join(name), None).unwrap();
            let (h, e) = (g.H.clone().unwrap(), g.E.clone().unwrap());
            // 1000 members drawn here, and the extreme points of the ball along each axis.
            let mut sampled = 0.0f64;
            let mut members: Vec<DMatrix<f64>> = (0..1000).map(|_| rng.in_ball(h.ncols(), e.nrows())).collect();
            for j in 0..e.nrows() {
                for s in [-1.0, 1.0] {
                    members.push(DMatrix::from_fn(h.ncols(), e.nrows(), |_, c| if c == j { s } else { 0.0 }));
                }
            }
            for f in &members {
                let (a, b, c, d) = g.model.closed_loop(&(&g.K + &h * f * &e));
                let norm = hinf_norm(&a, &b, &c, &d).unwrap_or_else(|| panic!("{folder}/{name}: a member is unstable"));
                sampled = sampled.max(norm.value);
            }
            let searched = fragility(&g.model, &g.K, &h, &e, 1000, 7);
            println!(
                "{folder}/{name}: upper bound (gamma) {:.4}, search {:.4}, independent samples {sampled:.4}; gap {:.1} %",
                g.gamma,
                searched.worst_norm,
                100.0 * (g.gamma / searched.worst_norm - 1.0)
            );
            assert!(sampled <= g.gamma, "{folder}/{name}: a member's norm {sampled} is above gamma {}", g.gamma);
            assert!(searched.worst_norm <= g.gamma, "{folder}/{name}: {} above gamma {}", searched.worst_norm, g.gamma);
            assert!(searched.stable_fraction == 1.0, "{folder}/{name}");
            // The search's lower bound is the best found: no independent sample beats it.
            assert!(
                searched.worst_norm >= sampled * (1.0 - 1e-9),
                "{folder}/{name}: the search found {} where a sample has {sampled}",
                searched.worst_norm
            );
        }
    }
}
