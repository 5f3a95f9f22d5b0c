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

/// Every option of `gains design`, with each kind: it either changes the file (beside the same
/// design without it, its prerequisites given to both), or is refused with exit 2, or is a
/// bound the design reports by name. No option is silently ignored.
#[test]
fn every_option_acts_or_is_refused_with_every_kind() {
    let dir = std::env::temp_dir().join(format!("railrig-walk-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let class = dir.join("class.toml");
    std::fs::write(&class, "H = [[300.0]]\n").unwrap();
    let class = class.to_str().unwrap().to_string();
    let vehicle = concat!(env!("CARGO_MANIFEST_DIR"), "/../plant-emulator/vehicles/default.toml");
    let n = std::sync::atomic::AtomicUsize::new(0);
    // The file without what is not the design: its recipe (the command) and solver timing.
    let design = |kind: &str, args: &[&str]| -> Result<gains::gainfile::GainFile, (Option<i32>, String)> {
        let out = dir.join(format!("{}.toml", n.fetch_add(1, std::sync::atomic::Ordering::Relaxed)));
        let r = Command::new(env!("CARGO_BIN_EXE_gains"))
            .args(["design", "--vehicle", vehicle, "--subsystem", "yaw", "--kind", kind, "--out"])
            .arg(&out)
            .args(args)
            .output()
            .unwrap();
        if !r.status.success() {
            return Err((r.status.code(), String::from_utf8_lossy(&r.stderr).into_owned()));
        }
        let mut f = gains::GainFile::load(&out, None).unwrap().file;
        f.recipe = None;
        f.solver.solve_time_s = 0.0;
        f.solver.iterations = 0;
        Ok(f)
    };
    // (prerequisites, the option): every option `gains design --help` lists but the three
    // every design needs (--vehicle, --subsystem, --out) and --kind itself.
    let comfort: &[&str] = &["--comfort", "sperling"];
    let h2: &[&str] = &["--comfort", "sperling", "--objective", "h2", "--backoff", "1"];
    let cases: Vec<(&[&str], Vec<&str>)> = vec![
        (&[], vec!["--rho", "3e-4"]),
        (&[], vec!["--backoff", "0.05"]),
        (comfort, vec!["--objective", "h2", "--backoff", "1"]),
        (h2, vec!["--h2-descent", "segment"]),
        (h2, vec!["--body-velocity-scale", "0.5"]),
        (&[], vec!["--max-typical-force", "10"]),
        (&[], vec!["--h", "300"]),
        (&[], vec!["--h-radius", "0.3"]),
        (&[], vec!["--h-relative", "0.2"]),
        (&["--h-relative", "0.2"], vec!["--reference-backoff", "0.5"]),
        (&[], vec!["--class-file", &class]),
        (&[], vec!["--e", "identity"]),
        (&[], vec!["--x-typ", "0.1,0.01"]),
        (&[], vec!["--setting", "active"]),
        (&[], vec!["--comfort", "sperling"]),
        (&[], vec!["--lpv-rho-high", "2e-3"]),
        (comfort, vec!["--design-speed-kmh", "250"]),
        (comfort, vec!["--raw-accel-weight", "0.5"]),
        (&[], vec!["--recipe"]),
        // A design option beside the recipe that fixes them all: refused.
        (&["--recipe"], vec!["--rho", "3e-4"]),
        (&["--recipe"], vec!["--h-radius", "0.3"]),
        // The same options without what they need: refused, not ignored.
        (&[], vec!["--objective", "h2"]),
        (&[], vec!["--h2-descent", "segment"]),
        (&[], vec!["--body-velocity-scale", "0.5"]),
        (&[], vec!["--reference-backoff", "0.5"]),
        (&[], vec!["--design-speed-kmh", "250"]),
        (&[], vec!["--raw-accel-weight", "0.5"]),
    ];
    let mut table = Vec::new();
    for kind in ["hinf", "nonfragile"] {
        for (pre, option) in &cases {
            let base = design(kind, pre);
            let with: Vec<&str> = pre.iter().copied().chain(option.iter().copied()).collect();
            let verdict = match (design(kind, &with), &base) {
                (Ok(f), Ok(b)) => {
                    assert_ne!(&f, b, "{kind} {option:?} (beside {pre:?}) changed nothing in the file");
                    "acts".to_string()
                }
                (Ok(_), Err(e)) => panic!("{kind} {pre:?}: the prerequisites alone fail: {e:?}"),
                (Err((Some(2), msg)), _) => {
                    // Ours on one line; clap's own refusals add their usage lines.
                    assert!(msg.starts_with("error:") || msg.trim().lines().count() == 1, "{msg}");
                    "refused (2)".to_string()
                }
                // A bound: the design fails naming the option that set it.
                (Err((Some(1), msg)), _) if msg.contains(option[0]) => "bound, named".to_string(),
                (Err(e), _) => panic!("{kind} {option:?} (beside {pre:?}): neither acted nor refused with 2: {e:?}"),
            };
            table.push(format!("{kind:<10} {:<40} {verdict}", with.join(" ")));
        }
    }
    println!("{}", table.join("\n"));
    let _ = std::fs::remove_dir_all(&dir);
}
