//! Gain files edited after their design are refused, each by the figure the edit changes: a
//! scaled gain by the force bound the design enforced, one changed entry by the norm the file
//! recorded, a gain scaled with its model scaled back by the model the vehicle gives, a gain
//! scaled beyond computation as ill-conditioned, and an oversized class or a meaningless γ by
//! their bounds. `gains check` exits 2 for each.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use std::path::{Path, PathBuf};
use std::process::Command;

use gains::params::{DesignParams, Setting};
use gains::{GainFile, GainFileError};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn vehicle() -> PathBuf {
    root().join("plant-emulator/vehicles/default.toml")
}

/// The checked-in file with `edit` applied to its TOML, written to a fresh temporary file.
fn forged(name: &str, tag: &str, edit: impl FnOnce(&mut toml::Table)) -> PathBuf {
    let text = std::fs::read_to_string(root().join("gains/default").join(name)).unwrap();
    let mut t: toml::Table = text.parse().unwrap();
    edit(&mut t);
    let dir = std::env::temp_dir().join(format!("railrig-forgery-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(format!("{tag}-{name}"));
    std::fs::write(&p, toml::to_string(&t).unwrap()).unwrap();
    p
}

fn rows_mut<'a>(t: &'a mut toml::Table, section: Option<&str>, key: &str) -> &'a mut Vec<toml::Value> {
    let t = match section {
        None => t,
        Some(s) => t.get_mut(s).unwrap().as_table_mut().unwrap(),
    };
    t.get_mut(key).unwrap().as_array_mut().unwrap()
}

fn scale(t: &mut toml::Table, section: Option<&str>, key: &str, factor: f64) {
    for row in rows_mut(t, section, key) {
        for x in row.as_array_mut().unwrap() {
            *x = toml::Value::Float(x.as_float().unwrap() * factor);
        }
    }
}

fn params() -> DesignParams {
    DesignParams::from_vehicle_file_for(&vehicle(), Setting::SemiActive).unwrap()
}

fn check(path: &Path) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_gains"))
        .args(["check", "--vehicle"])
        .arg(vehicle())
        .arg(path)
        .output()
        .unwrap();
    (out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn every_checked_in_file_fits_the_vehicle_it_names() {
    for setting in [Setting::SemiActive, Setting::Active] {
        let p = DesignParams::from_vehicle_file_for(&vehicle(), setting).unwrap();
        let folder = if setting == Setting::Active { "gains/active" } else { "gains/default" };
        for name in ["hinf_yaw.toml", "hinf_lateral.toml", "nonfragile_yaw.toml", "nonfragile_lateral.toml"] {
            let g = GainFile::load_for(&root().join(folder).join(name), &p).unwrap_or_else(|e| panic!("{e}"));
            g.reverify(name).unwrap();
        }
    }
}

#[test]
fn a_gain_times_1000_is_refused_by_the_force_bound() {
    let p = forged("nonfragile_lateral.toml", "k1000", |t| scale(t, None, "K", 1000.0));
    let err = GainFile::load_for(&p, &params()).unwrap_err();
    match &err {
        GainFileError::ForceBound { force_n, limit_n, .. } => {
            assert_eq!(*limit_n, 1e6);
            assert!(*force_n > 1e6, "{err}");
        }
        other => panic!("expected the force bound, got {other}"),
    }
    let (code, msg) = check(&p);
    assert_eq!(code, Some(2), "{msg}");
    assert!(msg.contains("force bound"), "{msg}");
}

#[test]
fn one_entry_changed_by_ten_percent_is_refused_by_the_recorded_norm() {
    let p = forged("nonfragile_lateral.toml", "entry", |t| {
        let k = rows_mut(t, None, "K")[0].as_array_mut().unwrap();
        let x = k[0].as_float().unwrap();
        k[0] = toml::Value::Float(x * 1.1);
    });
    // Stable, well-conditioned and within the force bound: only the certificate tells.
    let g = GainFile::load_for(&p, &params()).unwrap();
    let err = g.reverify("entry").unwrap_err().to_string();
    assert!(err.contains("the file recorded") && err.contains("changed after the design"), "{err}");
    let (code, msg) = check(&p);
    assert_eq!(code, Some(2), "{msg}");
    assert!(msg.contains("the file recorded"), "{msg}");
}

#[test]
fn a_gain_scaled_with_its_model_scaled_back_is_refused_by_the_model() {
    let p = forged("nonfragile_lateral.toml", "model", |t| {
        scale(t, None, "K", 1000.0);
        scale(t, Some("model"), "B", 1e-3);
        scale(t, Some("model"), "D", 1e-3);
        // The force bound would tell too; raise it as a forger would, so that the model must.
        let s = t.get_mut("synthesis").unwrap().as_table_mut().unwrap();
        s.insert("max_typical_force_n".into(), toml::Value::Float(1e12));
    });
    // The loop is the same loop: every norm the file records still holds.
    let g = GainFile::load(&p, Some(&params().fingerprint())).unwrap();
    g.reverify("model").unwrap();
    let err = GainFile::load_for(&p, &params()).unwrap_err();
    assert!(matches!(err, GainFileError::ModelMismatch { field: "model.B", .. }), "{err}");
    let (code, msg) = check(&p);
    assert_eq!(code, Some(2), "{msg}");
    assert!(msg.contains("model mismatch"), "{msg}");
}

#[test]
fn a_gain_times_1e15_is_refused_as_ill_conditioned() {
    let p = forged("nonfragile_lateral.toml", "k1e15", |t| {
        scale(t, None, "K", 1e15);
        let s = t.get_mut("synthesis").unwrap().as_table_mut().unwrap();
        s.insert("max_typical_force_n".into(), toml::Value::Float(1e300));
    });
    let err = GainFile::load(&p, None).unwrap_err();
    match &err {
        GainFileError::IllConditioned { cond, limit, .. } => assert!(*cond > 1e20 && *limit == 1e9, "{err}"),
        other => panic!("expected ill-conditioned, got {other}"),
    }
    let (code, msg) = check(&p);
    assert_eq!(code, Some(2), "{msg}");
    assert!(msg.contains("ill-conditioned gain"), "{msg}");
    // No norm is printed for a loop that cannot be computed.
    assert!(!msg.contains("H-inf norm is"), "{msg}");
}

#[test]
fn an_oversized_class_is_refused_before_any_figure_is_computed() {
    let p = forged("nonfragile_lateral.toml", "bigh", |t| {
        let h = rows_mut(t, None, "H");
        let x = h[0].as_array().unwrap()[0].clone();
        h[0] = toml::Value::Array(vec![x; 100_000]);
    });
    let err = GainFile::load(&p, None).unwrap_err().to_string();
    assert!(err.contains("H is 100000 directions") && err.contains("1 to 8 directions"), "{err}");
    let (code, msg) = check(&p);
    assert_eq!(code, Some(2), "{msg}");
}

#[test]
fn a_gamma_no_design_makes_is_refused() {
    // γ alone raised; γ and γ_min raised together, consistent with the back-off 4; γ off the
    // back-off by a little.
    for (tag, gamma, gamma_min) in [("huge", 1e308, None), ("both", 1e308, Some(2e307)), ("off", 16.0, None)] {
        let p = forged("nonfragile_lateral.toml", tag, |t| {
            t.insert("gamma".into(), toml::Value::Float(gamma));
            if let Some(g) = gamma_min {
                t.insert("gamma_min".into(), toml::Value::Float(g));
            }
        });
        let err = GainFile::load(&p, None).unwrap_err();
        assert!(matches!(err, GainFileError::OutOfRange { field: "gamma", .. }), "{tag}: {err}");
        let (code, msg) = check(&p);
        assert_eq!(code, Some(2), "{tag}: {msg}");
    }
}

#[test]
#[ignore = "prints figures"]
fn print_conditioning() {
    for folder in ["gains/default", "gains/active"] {
        for name in ["hinf_yaw.toml", "hinf_lateral.toml", "nonfragile_yaw.toml", "nonfragile_lateral.toml"] {
            let g = GainFile::load(&root().join(folder).join(name), None).unwrap();
            let mut s = vec![];
            for f in [1.0, 10.0, 1e3, 1e6, 1e15] {
                let mut h = g.clone();
                h.K *= f;
                s.push(format!("{f:e}: {:.3e}", h.loop_condition()));
            }
            println!("{folder}/{name}: {}", s.join("  "));
        }
    }
}
