//! `cargo bench -p gains`: median wall time per design (regular and nonfragile, each subsystem)
//! next to CVXPY (Clarabel backend) solving the same problem, in the same run, and the ratio.
//! The problems are those of the checked-in gain files. CVXPY comes from `.venv-test` (made by
//! `scripts/test.sh`); without it, only our times are printed.
#![allow(clippy::unwrap_used, clippy::expect_used)] // benchmark code

use std::path::Path;
use std::time::Instant;

use gains::commands::DEFAULT_SET;
use gains::{GainFile, PerturbationClass, SynthesisSettings, design};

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
        let class = g.H.as_ref().map(|h| PerturbationClass { H: h.clone(), E: g.E.clone().unwrap() });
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
        ours.push((name, path, stage1, full));
    }
    let py = root.join(".venv-test/bin/python");
    let script = root.join("tests/interop/gains_cvxpy.py");
    let cvxpy: Vec<Option<f64>> = if py.exists() {
        let out = std::process::Command::new(&py)
            .arg(&script)
            .args(["--bench", "10"])
            .args(ours.iter().map(|o| o.1.as_os_str()))
            .output()
            .unwrap();
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .map(|l| l.split("\"median_s\": ").nth(1).and_then(|r| r.split(',').next()).and_then(|x| x.parse().ok()))
            .collect()
    } else {
        eprintln!("(no .venv-test: run scripts/test.sh once to get CVXPY for the comparison)");
        vec![None; ours.len()]
    };
    println!(
        "{:<26} {:>16} {:>18} {:>16} {:>8}",
        "design", "ours: min gamma", "ours: + stage two", "cvxpy/clarabel", "ratio"
    );
    for ((name, _, s1, full), cv) in ours.iter().zip(cvxpy.iter().chain(std::iter::repeat(&None))) {
        let (c, ratio) = match cv {
            Some(c) => (format!("{:.3} ms", c * 1e3), format!("{:.1}x", c / s1)),
            None => ("-".into(), "-".into()),
        };
        println!("{name:<26} {:>13.3} ms {:>15.3} ms {c:>16} {ratio:>8}", s1 * 1e3, full * 1e3);
    }
    println!(
        "(medians of {runs} runs for ours, 10 for CVXPY; ratio = CVXPY time / our min-gamma solve of the same problem)"
    );
}
