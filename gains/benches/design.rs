//! `cargo bench -p gains`: median wall time per design (regular and nonfragile, each subsystem)
//! next to CVXPY (Clarabel backend) solving the same problem, in the same run, and the ratio.
//! The problems are those of the checked-in gain files. CVXPY comes from `.venv-test` (made by
//! `scripts/test.sh`); without it, only our times are printed.
#![allow(clippy::unwrap_used, clippy::expect_used)] // benchmark code

use std::path::Path;
use std::time::Instant;

use gains::commands::DEFAULT_SET;
use gains::{GainFile, SynthesisSettings, design};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let runs = 30;
    let mut ours = Vec::new();
    for (name, kind, _) in DEFAULT_SET {
        let path = root.join("gains/default").join(name);
        let g = GainFile::load(&path, None).unwrap();
        let class = g.class();
        // Stage one alone (back-off 0) is what CVXPY solves; at the checked-in semi-active ρ it
        // need not certify at γ_min (docs/gains.md), so its time is taken whatever it returns.
        // The full design is the file's own recipe (its back-off and second stage).
        let time = |settings: SynthesisSettings, must_succeed: bool| {
            median(
                (0..runs)
                    .map(|_| {
                        let t0 = Instant::now();
                        let r = design(&g.model, kind, class.as_ref(), settings);
                        assert!(!must_succeed || r.is_ok(), "{name}: {r:?}");
                        t0.elapsed().as_secs_f64()
                    })
                    .collect(),
            )
        };
        let stage1 = time(SynthesisSettings { backoff: 0.0, max_typical_force_n: 1e300, ..Default::default() }, false);
        let objective = match g.file.synthesis.objective.as_deref() {
            Some(o) => gains::SecondStage::parse(o).unwrap(),
            None => gains::SecondStage::GainBound,
        };
        let recipe = SynthesisSettings {
            backoff: g.file.synthesis.backoff,
            objective,
            h2_descent: g.file.synthesis.h2_descent.as_deref().and_then(gains::H2Descent::parse).unwrap_or_default(),
            ..Default::default()
        };
        let full = time(recipe, true);
        // One solve of the min-γ problem at the margin γ_min was taken at, as CVXPY solves it:
        // our wall time (problem assembly included), Clarabel's own time and its iterations.
        let margin = g.gamma_min_margin();
        let p = gains::synth::scaled(&g.model, class.as_ref(), &SynthesisSettings::default());
        let mut one = (Vec::new(), Vec::new(), 0);
        for _ in 0..runs {
            let t0 = Instant::now();
            let s = gains::lmi::solve(&p, gains::lmi::Objective::MinGamma, margin);
            one.0.push(t0.elapsed().as_secs_f64());
            one.1.push(s.solve_time_s);
            one.2 = s.iterations;
        }
        ours.push((name, path, stage1, full, (median(one.0), median(one.1), one.2)));
    }
    let py = root.join(".venv-test/bin/python");
    let script = root.join("tests/interop/gains_cvxpy.py");
    let cvxpy: Vec<Option<(f64, f64, u64)>> = if py.exists() {
        let out = std::process::Command::new(&py)
            .arg(&script)
            .args(["--bench", "10"])
            .args(ours.iter().map(|o| o.1.as_os_str()))
            .output()
            .unwrap();
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .map(|l| {
                let v: serde_json::Value = serde_json::from_str(l).ok()?;
                Some((v["median_s"].as_f64()?, v["solver_s"].as_f64()?, v["iterations"].as_u64()?))
            })
            .collect()
    } else {
        eprintln!("(no .venv-test: run scripts/test.sh once to get CVXPY for the comparison)");
        vec![None; ours.len()]
    };
    println!(
        "{:<26} {:>14} {:>17} {:>13} {:>15} {:>8} | {:>13} {:>15} {:>8} | {:>7} {:>7}",
        "design",
        "min gamma",
        "+ stage two",
        "one solve",
        "clarabel in it",
        "iters",
        "cvxpy whole",
        "clarabel in it",
        "iters",
        "whole",
        "solver"
    );
    for ((name, _, s1, full, (w, c, it)), cv) in ours.iter().zip(cvxpy.iter().chain(std::iter::repeat(&None))) {
        let ms = |x: f64| format!("{:.3} ms", x * 1e3);
        let (cw, cc, ci, r1, r2) = match cv {
            Some((cw, cc, ci)) => {
                (ms(*cw), ms(*cc), ci.to_string(), format!("{:.1}x", cw / w), format!("{:.1}x", cc / c))
            }
            None => ("-".into(), "-".into(), "-".into(), "-".into(), "-".into()),
        };
        println!(
            "{name:<26} {:>14} {:>17} {:>13} {:>15} {it:>8} | {cw:>13} {cc:>15} {ci:>8} | {r1:>7} {r2:>7}",
            ms(*s1),
            ms(*full),
            ms(*w),
            ms(*c)
        );
    }
    println!(
        "(medians of {runs} runs for ours, 10 for CVXPY. min gamma: our stage one as `design` runs it, certificate \
         and margin widening included; one solve: the same LMI problem solved once at the file's gamma_min margin, \
         as CVXPY solves it; ratios: CVXPY / ours for the whole solve and for Clarabel's own time)"
    );
}
