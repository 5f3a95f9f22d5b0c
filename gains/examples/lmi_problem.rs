//! `cargo run -p gains --example lmi_problem -- FILE.toml`: the conic problem our stage one hands
//! Clarabel for a gain file (minimise γ at the file's γ_min margin), as one JSON object — so the
//! very same data can be given to Clarabel under Python and set beside CVXPY's own
//! canonicalisation of the problem (docs/gains.md, "Design time beside CVXPY").
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // example code

use clarabel::solver::SupportedConeT;
use gains::{GainFile, SynthesisSettings};

fn main() {
    let path = std::env::args().nth(1).expect("usage: lmi_problem FILE.toml");
    let g = GainFile::load(std::path::Path::new(&path), None).unwrap();
    let margin = g.gamma_min_margin();
    let p = gains::synth::scaled(&g.model, g.class().as_ref(), &SynthesisSettings::default());
    let a = gains::lmi::assemble(&p, gains::lmi::Objective::MinGamma, margin, None);
    let cones: Vec<serde_json::Value> = a
        .cones
        .iter()
        .map(|c| match c {
            SupportedConeT::PSDTriangleConeT(n) => serde_json::json!(["psd", n]),
            SupportedConeT::ZeroConeT(n) => serde_json::json!(["zero", n]),
            SupportedConeT::NonnegativeConeT(n) => serde_json::json!(["nonneg", n]),
            other => panic!("cone {other:?} not exported"),
        })
        .collect();
    let out = serde_json::json!({
        "file": path,
        "margin": margin,
        "m": a.a.m,
        "n": a.a.n,
        "colptr": a.a.colptr,
        "rowval": a.a.rowval,
        "nzval": a.a.nzval,
        "b": a.b,
        "q": a.q,
        "cones": cones,
    });
    println!("{out}");
}
