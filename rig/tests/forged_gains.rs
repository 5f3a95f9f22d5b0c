//! `rig run --check` refuses a gain file edited after its design (exit 2, the reason named),
//! as `gains check` does: the daemon's loader rebuilds the model from the config's vehicle
//! file, holds the gain to its recorded force bound, and bounds the class and γ.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// `rig run --check` of the default config with its lateral gain file edited by `edit`.
fn check_with_lateral(tag: &str, edit: impl FnOnce(&mut toml::Table)) -> (Option<i32>, String) {
    let dir = std::env::temp_dir().join(format!("railrig-forged-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let gains = root().join("gains/default");
    let mut lateral: toml::Table =
        std::fs::read_to_string(gains.join("nonfragile_lateral.toml")).unwrap().parse().unwrap();
    edit(&mut lateral);
    let forged = dir.join("nonfragile_lateral.toml");
    std::fs::write(&forged, toml::to_string(&lateral).unwrap()).unwrap();
    let mut config: toml::Table =
        std::fs::read_to_string(root().join("rig/config/default.toml")).unwrap().parse().unwrap();
    let control = config.get_mut("control").unwrap().as_table_mut().unwrap();
    let abs = |p: PathBuf| toml::Value::String(p.display().to_string());
    control.insert("vehicle".into(), abs(root().join("plant-emulator/vehicles/default.toml")));
    control.insert("gains_yaw".into(), abs(gains.join("nonfragile_yaw.toml")));
    control.insert("gains_lateral".into(), abs(forged));
    control.insert("damper_table".into(), abs(root().join("rig/config/damper_table.csv")));
    let cfg = dir.join("rig.toml");
    std::fs::write(&cfg, toml::to_string(&config).unwrap()).unwrap();
    let started = std::time::Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_rig")).args(["run", "--check", "--config"]).arg(&cfg).output().unwrap();
    println!("{tag}: refused in {:.3} s", started.elapsed().as_secs_f64());
    let _ = std::fs::remove_dir_all(&dir);
    (out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn scale(t: &mut toml::Table, section: Option<&str>, key: &str, factor: f64) {
    let t = match section {
        None => t,
        Some(s) => t.get_mut(s).unwrap().as_table_mut().unwrap(),
    };
    for row in t.get_mut(key).unwrap().as_array_mut().unwrap() {
        for x in row.as_array_mut().unwrap() {
            *x = toml::Value::Float(x.as_float().unwrap() * factor);
        }
    }
}

#[test]
fn the_unedited_files_pass() {
    let (code, err) = check_with_lateral("none", |_| {});
    assert_eq!(code, Some(0), "{err}");
}

#[test]
fn a_gain_times_1000_is_refused_by_its_force_bound() {
    let (code, err) = check_with_lateral("k1000", |t| scale(t, None, "K", 1000.0));
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("control.gains_lateral") && err.contains("force bound"), "{err}");
}

#[test]
fn one_changed_entry_is_refused_by_the_recorded_norm() {
    let (code, err) = check_with_lateral("entry", |t| {
        let k = t.get_mut("K").unwrap().as_array_mut().unwrap()[0].as_array_mut().unwrap();
        k[0] = toml::Value::Float(k[0].as_float().unwrap() * 1.1);
    });
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("the file recorded"), "{err}");
}

#[test]
fn a_gain_with_its_model_scaled_back_is_refused_by_the_model() {
    let (code, err) = check_with_lateral("model", |t| {
        scale(t, None, "K", 1000.0);
        scale(t, Some("model"), "B", 1e-3);
        scale(t, Some("model"), "D", 1e-3);
        let s = t.get_mut("synthesis").unwrap().as_table_mut().unwrap();
        s.insert("max_typical_force_n".into(), toml::Value::Float(1e12));
    });
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("model mismatch") && err.contains("model.B"), "{err}");
}

#[test]
fn an_oversized_class_and_a_meaningless_gamma_are_refused() {
    let (code, err) = check_with_lateral("bigh", |t| {
        let h = t.get_mut("H").unwrap().as_array_mut().unwrap();
        let x = h[0].as_array().unwrap()[0].clone();
        h[0] = toml::Value::Array(vec![x; 100_000]);
    });
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("H is 100000 directions"), "{err}");
    let (code, err) = check_with_lateral("gamma", |t| {
        t.insert("gamma".into(), toml::Value::Float(1e308));
    });
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("gamma = 1e308"), "{err}");
}
