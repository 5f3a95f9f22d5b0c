//! The emulator's reports on the command line: bad values refused in one line, and unstable
//! running a verdict with its figures and exit code 3, never NaN.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use std::process::Command;

fn emu(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_plant-emulator"))
        .args(args)
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn bad_values_are_refused() {
    for (args, want) in [
        (&["passive-report", "--track", "sine:1,nan"][..], "wavelength (m) NaN must be in"),
        (&["passive-report", "--duration", "1"][..], "--duration must be at least 7 s"),
        (&["passive-report", "--duration", "1e30"][..], "--duration must be in (0, 86400] s"),
        (&["passive-report", "--speed-kmh", "inf"][..], "--speed-kmh must be in (0, 1000]"),
    ] {
        let (code, _, err) = emu(args);
        assert_eq!(code, 1, "{args:?}: {err}");
        assert!(err.contains(want) && err.trim().lines().count() == 1, "{args:?}: {err}");
    }
}

/// A file that cannot be read is named once with its reason once (the reason is not repeated
/// after the message that already quotes it).
#[test]
fn a_missing_vehicle_file_is_said_once() {
    let (code, _, err) = emu(&["passive-report", "--vehicle", "no/such/vehicle.toml"]);
    assert_eq!(code, 1, "{err}");
    assert_eq!(err.trim(), "plant-emulator: error: no/such/vehicle.toml: No such file or directory (os error 2)");
}

/// Exit 3 is EN 14363's verdict: the car on worn wheels (conicity 0.15) hunts at 4 Hz at
/// 300 km/h past both of the standard's limits. The default car at 350 km/h, above its nonlinear
/// critical speed (332 km/h, docs/plant.md), rides a 2–3 Hz flange-to-flange cycle below them:
/// railrig's flange-contact warning, exit 0. At 250 km/h neither.
#[test]
fn unstable_running_is_the_standards_verdict_with_exit_code_3() {
    let worn = concat!(env!("CARGO_MANIFEST_DIR"), "/vehicles/worn-wheels.toml");
    let (code, out, err) = emu(&["passive-report", "--vehicle", worn, "--speed-kmh", "300", "--duration", "20"]);
    assert_eq!(code, 3, "{out}{err}");
    assert!(out.contains("verdict: UNSTABLE RUNNING at 300 km/h") && out.contains("EXCEEDED"), "{out}");
    assert!(err.contains("unstable running") && !out.contains("NaN"), "{err}");
    let (code, out, err) = emu(&["passive-report", "--speed-kmh", "350", "--duration", "30"]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("verdict: stable") && out.contains("WARNING, sustained flange contact"), "{out}");
    let (code, out, err) = emu(&["passive-report", "--speed-kmh", "250", "--duration", "30"]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("verdict: stable") && out.contains("100 m window (warning at 50 %): ok"), "{out}");
    assert!(!out.contains("NaN"), "{out}");
}
