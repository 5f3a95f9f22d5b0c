//! `gains design` options that a kind does not use, or that need another option, are refused
//! with exit 2 and a line that says why, not silently ignored.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use std::process::Command;

fn design(extra: &[&str]) -> (Option<i32>, String) {
    let out = std::env::temp_dir().join(format!("railrig-options-{}.toml", std::process::id()));
    let r = Command::new(env!("CARGO_BIN_EXE_gains"))
        .args(["design", "--vehicle", concat!(env!("CARGO_MANIFEST_DIR"), "/../plant-emulator/vehicles/default.toml")])
        .args(["--subsystem", "yaw", "--out"])
        .arg(&out)
        .args(extra)
        .output()
        .unwrap();
    let _ = std::fs::remove_file(out);
    (r.status.code(), String::from_utf8_lossy(&r.stderr).into_owned())
}

#[test]
fn options_of_the_nonfragile_class_are_refused_for_a_regular_design() {
    for extra in [
        &["--kind", "hinf", "--e", "identity"][..],
        &["--kind", "hinf", "--e", "typical"],
        &["--kind", "hinf", "--h", "1000"],
        &["--kind", "hinf", "--h-radius", "0.2"],
        &["--kind", "hinf", "--h-relative", "0.1"],
    ] {
        let (code, err) = design(extra);
        assert_eq!(code, Some(2), "{extra:?}: {err}");
        assert!(err.contains("a regular (hinf) design has none"), "{extra:?}: {err}");
    }
}

#[test]
fn a_reference_backoff_without_a_relative_class_is_refused() {
    for extra in [
        &["--kind", "nonfragile", "--h", "1000", "--reference-backoff", "0.1"][..],
        &["--kind", "nonfragile", "--h-radius", "0.2", "--reference-backoff", "0.1"],
        &["--kind", "nonfragile", "--reference-backoff", "0.1"],
    ] {
        let (code, err) = design(extra);
        assert_eq!(code, Some(2), "{extra:?}: {err}");
        // clap's own `requires` says it when no other class option is given; the check after
        // parsing says it beside --h or --h-radius.
        assert!(
            err.contains("--reference-backoff is the back-off of --h-relative's reference design")
                || err.contains("required arguments were not provided:\n  --h-relative"),
            "{err}"
        );
    }
}

#[test]
fn two_class_sizes_are_refused() {
    let (code, err) = design(&["--kind", "nonfragile", "--h", "1000", "--h-radius", "0.2"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("cannot be used with"), "{err}");
}

/// The same options where they apply: a nonfragile design with E = I and a fixed H is made.
#[test]
fn the_class_options_act_for_a_nonfragile_design() {
    let (code, err) = design(&["--kind", "nonfragile", "--e", "identity", "--h", "1000"]);
    assert_eq!(code, Some(0), "{err}");
}
