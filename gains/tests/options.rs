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

/// A designed file records the command that designed it and the version that ran it, and
/// `gains check` prints them.
#[test]
fn a_design_records_its_command() {
    let out = std::env::temp_dir().join(format!("railrig-recipe-{}.toml", std::process::id()));
    let vehicle = concat!(env!("CARGO_MANIFEST_DIR"), "/../plant-emulator/vehicles/default.toml");
    let args = ["design", "--vehicle", vehicle, "--subsystem", "yaw", "--kind", "hinf", "--rho", "3e-4", "--out"];
    let r = Command::new(env!("CARGO_BIN_EXE_gains")).args(args).arg(&out).output().unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let g = gains::GainFile::load(&out, None).unwrap();
    let recipe = g.file.recipe.clone().unwrap();
    assert_eq!(recipe.command, format!("gains {} {}", args.join(" "), out.display()));
    assert_eq!(recipe.version, env!("CARGO_PKG_VERSION"));
    let check =
        Command::new(env!("CARGO_BIN_EXE_gains")).args(["check", "--samples", "10"]).arg(&out).output().unwrap();
    let text = String::from_utf8_lossy(&check.stdout);
    assert!(text.contains(&format!("designed by           {} (railrig {})", recipe.command, recipe.version)), "{text}");
    let _ = std::fs::remove_file(out);
}

#[test]
fn a_recipe_quotes_what_the_shell_would_split() {
    let r = gains::gainfile::RecipeSection::of_command(
        ["/usr/local/bin/gains", "design", "--vehicle", "my car.toml", "--h", "it's"].map(String::from),
    );
    assert_eq!(r.command, "gains design --vehicle 'my car.toml' --h 'it'\\''s'");
}
