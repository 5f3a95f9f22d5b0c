//! The hard design cases, on the default vehicle and on a heavier one (`heavy.toml`: 40 t car
//! body, stiffer air springs): nonfragile designs with back-offs of 1e-4 to 1e-3, and ρ = 1 with
//! classes of 1 to 100 kN, where γ reaches 1e5 to 1e7 and the unscaled LMI stops the solver.
//! Each either gives a file that its vehicle's loader accepts (certificate re-verified, model
//! rebuilt) or fails with one of the three reasons, said as such: infeasible (the solver's
//! certificate checked), numerical trouble (every output scaling tried), or a bound the options
//! set (the force at the typical amplitudes).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use std::path::{Path, PathBuf};
use std::process::Command;

use gains::GainFile;
use gains::params::{DesignParams, Setting};

fn vehicle(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../plant-emulator/vehicles").join(name)
}

#[derive(Debug, PartialEq)]
enum Outcome {
    Certified { output_scale: f64 },
    Infeasible,
    Numerical,
    Bound,
}

fn design(car: &str, subsystem: &str, extra: &[&str]) -> Outcome {
    let out = std::env::temp_dir().join(format!(
        "railrig-hard-{}-{car}-{subsystem}-{}.toml",
        std::process::id(),
        extra.join("_")
    ));
    let v = vehicle(car);
    let r = Command::new(env!("CARGO_BIN_EXE_gains"))
        .args(["design", "--kind", "nonfragile", "--subsystem", subsystem, "--vehicle"])
        .arg(&v)
        .arg("--out")
        .arg(&out)
        .args(extra)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr).into_owned();
    if r.status.success() {
        // The file as every loader takes it: its vehicle's model, its certificate re-verified.
        let params = DesignParams::from_vehicle_file_for(&v, Setting::SemiActive).unwrap();
        let g = GainFile::load_for(&out, &params).unwrap_or_else(|e| panic!("{car} {subsystem} {extra:?}: {e}"));
        g.reverify("hard case").unwrap_or_else(|e| panic!("{car} {subsystem} {extra:?}: {e}"));
        let _ = std::fs::remove_file(&out);
        return Outcome::Certified { output_scale: g.file.synthesis.output_scale.unwrap_or(1.0) };
    }
    assert!(!out.exists(), "{car} {subsystem} {extra:?}: a failed design wrote its file");
    let line = err.trim();
    assert_eq!(line.lines().count(), 1, "{line}");
    if line.contains("error: infeasible:") {
        assert!(line.contains("certificate checked"), "{line}");
        Outcome::Infeasible
    } else if line.contains("error: numerical trouble:") {
        // Not a verdict on the class: the message must not blame it.
        assert!(line.contains("not proven infeasible") && line.contains("outputs / 1e6"), "{line}");
        assert!(!line.contains("too large"), "{line}");
        Outcome::Numerical
    } else if line.contains("above the bound") {
        Outcome::Bound
    } else {
        panic!("{car} {subsystem} {extra:?}: a failure that names none of the three reasons: {line}");
    }
}

#[test]
fn small_backoffs_give_certified_nonfragile_designs() {
    for car in ["default.toml", "heavy.toml"] {
        for subsystem in ["yaw", "lateral"] {
            for backoff in ["1e-4", "3e-4", "1e-3"] {
                let o = design(car, subsystem, &["--backoff", backoff]);
                assert_eq!(o, Outcome::Certified { output_scale: 1.0 }, "{car} {subsystem} back-off {backoff}");
            }
        }
    }
}

/// ρ = 1: the force weighs as much as the acceleration, so γ is of the order of the class's
/// force. Measured: every case up to 30 kN certified (the lateral ones only with the outputs
/// scaled, by 10 to 1e5); 100 kN lateral stops the solver at every scaling on both cars, as it
/// stops CVXPY with Clarabel ("optimal_inaccurate" at best, docs/gains.md).
#[test]
fn rho_one_with_large_classes_is_certified_or_says_why_not() {
    let mut table = Vec::new();
    for car in ["default.toml", "heavy.toml"] {
        for subsystem in ["yaw", "lateral"] {
            for h in ["1e3", "1e4", "3e4", "1e5"] {
                let o = design(car, subsystem, &["--rho", "1", "--h", h]);
                println!("{car} {subsystem} |H| {h}: {o:?}");
                table.push(((car, subsystem, h), o));
            }
        }
    }
    for ((car, subsystem, h), o) in &table {
        let certified = matches!(o, Outcome::Certified { .. });
        if *subsystem == "lateral" && *h == "1e5" {
            // Certified, numerical trouble or the force bound, each checked in `design`; never
            // "infeasible", which nothing here proves.
            assert_ne!(*o, Outcome::Infeasible, "{car} {subsystem} {h}");
        } else {
            assert!(certified, "{car} {subsystem} |H| {h}: {o:?}");
        }
    }
}
