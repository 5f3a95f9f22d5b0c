//! Every exit code of the README's table, provoked as a user would: `rig` run on inputs that end
//! in each (the table itself is checked against `Failure::exit_code` in `cmd::failure`).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use std::path::Path;
use std::process::Command;

fn rig(args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_rig")).args(args).current_dir(std::env::temp_dir()).output().unwrap();
    (out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn root(p: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(p).display().to_string()
}

#[test]
fn zero_when_done() {
    assert_eq!(rig(&["busload"]).0, Some(0));
}

#[test]
fn one_when_a_file_is_not_what_it_should_be() {
    let (code, err) = rig(&["report", &root("README.md"), "--out", "/nonexistent-railrig-out"]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("not an MCAP file") && err.trim().lines().count() == 1, "{err}");
}

#[test]
fn two_for_input_refused_before_anything_ran() {
    let (code, err) = rig(&["run", "--config", "/nonexistent-railrig.toml", "--check"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("/nonexistent-railrig.toml"), "{err}");
}

/// The car on worn wheels (conicity 0.15) hunts at 300 km/h past EN 14363's limits
/// (docs/stability.md): `rig sim` writes its report and exits 3.
#[test]
fn three_when_a_run_hunted() {
    let out = std::env::temp_dir().join(format!("railrig-exit3-{}", std::process::id()));
    let (code, err) = rig(&[
        "sim",
        "--controllers",
        "passive",
        "--vehicle",
        &root("plant-emulator/vehicles/worn-wheels.toml"),
        "--speed",
        "300",
        "--duration",
        "13",
        "--config",
        &root("rig/config/default.toml"),
        "--out",
        &out.display().to_string(),
    ]);
    assert_eq!(code, Some(3), "{err}");
    assert!(err.contains("unstable running in the runs of passive"), "{err}");
    assert!(out.join("report.json").is_file(), "the report is written");
    let _ = std::fs::remove_dir_all(out);
}
