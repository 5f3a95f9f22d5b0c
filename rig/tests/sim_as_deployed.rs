//! `rig sim --config C` validates the controller `rig run --config C` deploys: the same gain
//! files (by path and content fingerprint), the same vehicle file and design-parameter
//! fingerprint, for the default config and for the train's (`deploy/rig.toml` with its files
//! installed beside it, as the deployment installs them). The daemon's `--check` lines are set
//! beside the provenance `rig sim` writes into `report.json`.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").canonicalize().unwrap()
}

fn rig(args: &[&str]) -> (Option<i32>, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_rig")).args(args).current_dir(std::env::temp_dir()).output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `role -> (path, fingerprint, detail)` from `rig run --check`'s lines
/// (`  control.gains_yaw: PATH (FINGERPRINT; DETAIL)`).
fn check_sources(config: &Path) -> BTreeMap<String, (String, String, String)> {
    let (code, out, err) = rig(&["run", "--config", &config.display().to_string(), "--check"]);
    assert_eq!(code, Some(0), "{out}{err}");
    out.lines()
        .skip(1)
        .map(|l| {
            let (role, rest) = l.trim().split_once(": ").unwrap();
            let (path, inner) = rest.split_once(" (").unwrap();
            let inner = inner.strip_suffix(')').unwrap();
            let (fp, detail) = inner.split_once("; ").unwrap_or((inner, ""));
            (role.to_string(), (path.to_string(), fp.to_string(), detail.to_string()))
        })
        .collect()
}

/// The same from `rig sim --config C --controllers <its law>`'s report.json.
fn sim_sources(config: &Path, controller: &str) -> BTreeMap<String, (String, String, String)> {
    let tag = config.parent().and_then(Path::file_name).unwrap().to_string_lossy().to_string();
    let out = std::env::temp_dir().join(format!("railrig-as-deployed-{}-{tag}-{controller}", std::process::id()));
    let (code, stdout, err) = rig(&[
        "sim",
        "--config",
        &config.display().to_string(),
        "--controllers",
        controller,
        "--duration",
        "13",
        "--out",
        &out.display().to_string(),
    ]);
    assert_eq!(code, Some(0), "{stdout}{err}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let p = &json["provenance"];
    let entry = |v: &serde_json::Value| {
        (
            v["path"].as_str().unwrap().to_string(),
            v["fingerprint"].as_str().unwrap().to_string(),
            v["detail"].as_str().unwrap().to_string(),
        )
    };
    let mut m = BTreeMap::new();
    m.insert("control.vehicle".to_string(), entry(&p["vehicle"]));
    assert_eq!(p["vehicle_from"], "config");
    let law = &p["laws"][0];
    assert_eq!(law["run"], controller);
    assert_eq!(law["gains_from"], "config", "{law}");
    for f in law["gain_files"].as_array().unwrap() {
        m.insert(f["role"].as_str().unwrap().to_string(), entry(f));
    }
    let _ = std::fs::remove_dir_all(out);
    m
}

fn same_files(config: &Path, controller: &str) {
    let check = check_sources(config);
    let sim = sim_sources(config, controller);
    for role in ["control.vehicle", "control.gains_yaw", "control.gains_lateral"] {
        let (c, s) = (&check[role], &sim[role]);
        assert_eq!(c, s, "{role}: rig run --check {c:?}, rig sim {s:?}");
        assert!(c.1.starts_with("fnv1a64:") && !c.2.is_empty(), "{c:?}");
    }
    assert!(check["control.vehicle"].2.starts_with("design parameters fnv1a64:"));
}

#[test]
fn the_default_config_is_simulated_with_the_files_it_deploys() {
    same_files(&root().join("rig/config/default.toml"), "nonfragile_hinf");
}

/// The train's config names its files by bare names next to it (`/etc/railrig`). Here its
/// gain files have other names than the gain folder's fixed ones, and those fixed names hold
/// other files (the active setting's nonfragile designs): only a loader that reads the
/// config's own names simulates what the train runs.
#[test]
fn the_train_config_is_simulated_with_the_files_it_deploys() {
    let dir = std::env::temp_dir().join(format!("railrig-etc-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let r = root();
    let config = std::fs::read_to_string(r.join("deploy/rig.toml")).unwrap();
    assert!(config.contains("gains_yaw = \"nonfragile_yaw.toml\""), "deploy/rig.toml changed");
    let config = config
        .replace("gains_yaw = \"nonfragile_yaw.toml\"", "gains_yaw = \"train-yaw.toml\"")
        .replace("gains_lateral = \"nonfragile_lateral.toml\"", "gains_lateral = \"train-lateral.toml\"");
    std::fs::write(dir.join("rig.toml"), config).unwrap();
    std::fs::copy(r.join("plant-emulator/vehicles/default.toml"), dir.join("vehicle.toml")).unwrap();
    std::fs::copy(r.join("rig/config/damper_table.csv"), dir.join("damper_table.csv")).unwrap();
    for sub in ["yaw", "lateral"] {
        std::fs::copy(r.join(format!("gains/default/nonfragile_{sub}.toml")), dir.join(format!("train-{sub}.toml")))
            .unwrap();
        std::fs::copy(
            r.join(format!("gains/active/nonfragile_{sub}.toml")),
            dir.join(format!("nonfragile_{sub}.toml")),
        )
        .unwrap();
    }
    // The report's pole tables are those of the folder's four fixed-name files.
    for sub in ["yaw", "lateral"] {
        std::fs::copy(r.join(format!("gains/default/hinf_{sub}.toml")), dir.join(format!("hinf_{sub}.toml"))).unwrap();
    }
    same_files(&dir.join("rig.toml"), "nonfragile_hinf");
    let _ = std::fs::remove_dir_all(dir);
}
