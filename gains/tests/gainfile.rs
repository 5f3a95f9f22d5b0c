//! Gain files: round trip, every validation failure, the checked-in set, and the CLI's refusal
//! to write a file on error.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use std::path::Path;

use gains::commands::{DEFAULT_SET, run_check};
use gains::gainfile::GainFileError;
use gains::{
    ControllerKind, DesignModel, DesignParams, GainFile, PerturbationClass, Subsystem, SynthesisSettings, Weights,
    design,
};

const VEHICLE: &str = include_str!("../../plant-emulator/vehicles/default.toml");

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap()
}

fn nonfragile_file() -> (GainFile, String) {
    let p = DesignParams::from_vehicle_toml(VEHICLE).unwrap();
    let model = DesignModel::new(Subsystem::Yaw, &p, Weights::default());
    let class = PerturbationClass::scaled_ball(&model, 500.0);
    let d = design(&model, ControllerKind::NonfragileHInf, Some(&class), SynthesisSettings::default()).unwrap();
    (GainFile::from_design(&d, &p.fingerprint(), "default.toml", gains::params::Setting::SemiActive), p.fingerprint())
}

#[test]
fn round_trip_is_exact() {
    let (f, fp) = nonfragile_file();
    let text = f.to_toml().unwrap();
    let loaded = GainFile::parse(&text, "x.toml", Some(&fp)).unwrap();
    assert_eq!(loaded.file, f);
    assert_eq!(loaded.kind, ControllerKind::NonfragileHInf);
    assert_eq!(loaded.K[(0, 1)], f.k[0][1]);
    assert!(loaded.H.is_some() && loaded.E.is_some());
}

fn refused(edit: impl Fn(&mut toml::Value)) -> GainFileError {
    let (f, fp) = nonfragile_file();
    let mut v: toml::Value = toml::from_str(&f.to_toml().unwrap()).unwrap();
    edit(&mut v);
    GainFile::parse(&toml::to_string(&v).unwrap(), "bad.toml", Some(&fp)).unwrap_err()
}

#[test]
fn every_validation_failure_is_typed() {
    let e = refused(|v| v["schema_version"] = toml::Value::Integer(2));
    assert!(matches!(e, GainFileError::SchemaVersion { found: 2, .. }), "{e}");
    let e = refused(|v| v["kind"] = toml::Value::String("lqr".into()));
    assert!(matches!(e, GainFileError::Unknown { field: "kind", .. }), "{e}");
    let e = refused(|v| v["subsystem"] = toml::Value::String("pitch".into()));
    assert!(matches!(e, GainFileError::Unknown { field: "subsystem", .. }), "{e}");
    let e = refused(|v| v["K"] = toml::Value::try_from(vec![vec![1.0, 2.0, 3.0]]).unwrap());
    assert!(matches!(e, GainFileError::Shape { field: "K", .. }), "{e}");
    assert!(e.to_string().contains("1×3, expected 1×2"), "{e}");
    let e = refused(|v| v["model"]["A"] = toml::Value::try_from(vec![vec![f64::NAN, 0.0], vec![1.0, 0.0]]).unwrap());
    assert!(matches!(e, GainFileError::NonFinite { field: "model.A", .. }), "{e}");
    // A positive gain on the displacement undoes the spring: unstable.
    let e = refused(|v| v["K"] = toml::Value::try_from(vec![vec![0.0, 2.0e6]]).unwrap());
    assert!(matches!(e, GainFileError::Unstable { .. }), "{e}");
    let e = refused(|v| v["vehicle"]["fingerprint"] = toml::Value::String("fnv1a64:0000000000000000".into()));
    assert!(matches!(e, GainFileError::Fingerprint { .. }), "{e}");
    let e = refused(|v| {
        v.as_table_mut().unwrap().remove("H");
    });
    assert!(matches!(e, GainFileError::Shape { field: "H", .. }), "{e}");
    let e = refused(|v| {
        v.as_table_mut().unwrap().remove("gamma");
    });
    assert!(matches!(e, GainFileError::Parse { ref message, .. } if message.contains("gamma")), "{e}");
    let e = refused(|v| v["gamma"] = toml::Value::Float(-1.0));
    assert!(matches!(e, GainFileError::NonFinite { field: "gamma", .. }), "{e}");
    let e = refused(|v| v["states"] = toml::Value::try_from(vec!["a", "b"]).unwrap());
    assert!(matches!(e, GainFileError::Shape { field: "states", .. }), "{e}");
}

#[test]
fn checked_in_semi_active_gain_files_are_valid_and_reproducible() {
    checked_in_set_is_valid_and_reproducible(gains::params::Setting::SemiActive, "gains/default");
}

#[test]
fn checked_in_active_gain_files_are_valid_and_reproducible() {
    checked_in_set_is_valid_and_reproducible(gains::params::Setting::Active, "gains/active");
}

/// One set per test, so the two (the slowest in this file) run side by side.
fn checked_in_set_is_valid_and_reproducible(setting: gains::params::Setting, folder: &str) {
    use gains::params::Setting;
    let vehicle = root().join("plant-emulator/vehicles/default.toml");
    // The set reproduces on one OpenBLAS kernel set only (gains::lmi::blas_core); cargo runs the
    // tests on it (.cargo/config.toml).
    assert_eq!(
        gains::lmi::blas_core(),
        gains::lmi::PINNED_BLAS_CORE,
        "OpenBLAS runs another kernel set: run with OPENBLAS_CORETYPE={}",
        gains::lmi::PINNED_BLAS_CORE
    );
    {
        let fp = DesignParams::from_vehicle_file_for(&vehicle, setting).unwrap().fingerprint();
        let dir = tempdir();
        gains::commands::run_regenerate(&vehicle, &dir, setting).unwrap();
        for (name, kind, subsystem) in DEFAULT_SET {
            let path = root().join(folder).join(name);
            let checked_in = GainFile::load(&path, Some(&fp)).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!((checked_in.kind, checked_in.model.subsystem), (kind, subsystem));
            // What the daemon checks at load: the certificate, recomputed without the LMIs.
            let r = checked_in.reverify(&path.display().to_string()).unwrap_or_else(|e| panic!("{e}"));
            assert!(r.hinf_norm <= checked_in.gamma && r.sweep_norm <= r.hinf_norm * (1.0 + 1e-6), "{name}: {r:?}");
            assert_eq!(checked_in.file.vehicle.setting, setting.name());
            // Both say how they are made: the regenerate command of their setting.
            for g in [&checked_in.file, &GainFile::load(&dir.join(name), Some(&fp)).unwrap().file] {
                let command = &g.recipe.as_ref().unwrap().command;
                assert!(
                    command.starts_with("gains regenerate --vehicle ")
                        && command.ends_with(&format!("--setting {}", setting.name())),
                    "{command}"
                );
            }
            let fresh = GainFile::load(&dir.join(name), Some(&fp)).unwrap();
            // The file names the BLAS it was designed under, kernel set included.
            let blas = fresh.file.solver.blas.clone().unwrap_or_default();
            assert!(blas.starts_with("OpenBLAS") && blas.contains(gains::lmi::PINNED_BLAS_CORE), "{name}: {blas:?}");
            let rel = (&fresh.K - &checked_in.K).amax() / checked_in.K.amax();
            assert!(rel < 1e-4, "{folder}/{name}: regenerated K differs by {rel:e}; run `gains regenerate`");
            assert!((fresh.gamma - checked_in.gamma).abs() < 1e-6 * checked_in.gamma, "{folder}/{name}");
            let report = run_check(&path, Some(&vehicle), 100, 1, None, None).unwrap();
            // Each file in its own class (the nonfragile file's, or 0.2 x a regular design's
            // radius): both stay stable and the nonfragile design keeps its certified gamma. A
            // regular gain-bound design (the active set) sits at gamma_min and loses it; a mixed
            // H2/H-inf one (the semi-active set, gamma = 2 gamma_min) keeps it in so small a class.
            let worst = worst_norm(&report);
            assert!(report.contains("valid") && report.contains("stable 100.0 %"), "{report}");
            match (kind, checked_in.file.synthesis.objective.as_deref()) {
                (ControllerKind::NonfragileHInf, _) | (ControllerKind::HInf, Some("h2")) => {
                    assert!(worst <= checked_in.gamma, "{name}: {report}")
                }
                (ControllerKind::HInf, _) => assert!(worst > checked_in.gamma, "{name}: {report}"),
            }
            if checked_in.file.synthesis.objective.as_deref() == Some("h2") {
                assert!(report.contains("H2 norm (verified)"), "{name}: {report}");
            }
        }
        // Every class is sized past its regular design's stability radius (active: 2x the
        // radius; semi-active: yaw, relative errors of 0.6 of each regular gain, past the regular
        // yaw design's radius of 0.36 of its gains; lateral, 1.5x the radius): each holds gain
        // errors that destabilise the regular design (docs/gains.md), none that destabilise the
        // nonfragile one (checked above). The regular file is drawn in its nonfragile sibling's
        // class (H and E, `gains check --class-of`). For the active set and the semi-active yaw
        // design some of 2000 uniform draws already do; for the semi-active lateral design none
        // of the draws does, and the worst-case search on the class's sphere finds one.
        {
            for sub in ["yaw", "lateral"] {
                let nf_path = root().join(folder).join(format!("nonfragile_{sub}.toml"));
                let reg = root().join(folder).join(format!("hinf_{sub}.toml"));
                let report = run_check(&reg, Some(&vehicle), 2000, 1, None, Some(&nf_path)).unwrap();
                let figure = |after: &str| -> f64 {
                    report
                        .split(after)
                        .nth(1)
                        .and_then(|t| t.split_whitespace().next())
                        .and_then(|t| t.trim_end_matches(',').parse().ok())
                        .unwrap_or_else(|| panic!("no {after:?} in {report}"))
                };
                let (unstable, worst_pole) = (figure("unstable "), figure("worst pole real part "));
                println!(
                    "{folder} hinf_{sub} in the nonfragile class: unstable {unstable} % of draws, worst pole {worst_pole:+}"
                );
                assert!(worst_pole > 0.0, "{sub}: {report}");
                if setting == Setting::Active || sub == "yaw" {
                    assert!(unstable > 0.0, "{sub}: {report}");
                }
            }
        }
    }
}

fn worst_norm(report: &str) -> f64 {
    report
        .split("worst H-inf norm ")
        .nth(1)
        .and_then(|t| t.split_whitespace().next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no worst norm in {report}"))
}

fn tempdir() -> std::path::PathBuf {
    static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let k = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let d = std::env::temp_dir().join(format!("railrig-gains-{}-{k}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn cli_fails_without_writing_a_file() {
    let exe = env!("CARGO_BIN_EXE_gains");
    let dir = tempdir();
    let bad_vehicle = dir.join("bad.toml");
    std::fs::write(&bad_vehicle, VEHICLE.replace("mass_kg = 28000.0", "mass_kg = 0.0")).unwrap();
    let out = dir.join("never.toml");
    let run = std::process::Command::new(exe)
        .args(["design", "--vehicle"])
        .arg(&bad_vehicle)
        .args(["--kind", "hinf", "--subsystem", "yaw", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!run.status.success());
    assert!(String::from_utf8_lossy(&run.stderr).contains("Mc = 0"), "{}", String::from_utf8_lossy(&run.stderr));
    assert!(!out.exists());
    // An infeasible class: also non-zero, also no file.
    let run = std::process::Command::new(exe)
        .args(["design", "--vehicle"])
        .arg(root().join("plant-emulator/vehicles/default.toml"))
        .args(["--kind", "nonfragile", "--subsystem", "yaw", "--h", "1e9", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!run.status.success());
    assert!(!out.exists());
    // Bad arguments print usage and exit non-zero.
    let run = std::process::Command::new(exe).args(["design", "--kind", "lqr"]).output().unwrap();
    assert!(!run.status.success());
}

/// `--h-relative`: the class is each entry of the reference regular design's gain off by the
/// fraction of itself (E = diag(|K_ref|)/1 kN, H = fraction × 1 kN, K_ref the regular design at
/// `--reference-backoff`); the file it writes is certified by `gains check`; `--class-of` draws
/// a regular file in that class and refuses a file without one.
#[test]
fn cli_relative_class_is_the_reference_gain_itself() {
    let exe = env!("CARGO_BIN_EXE_gains");
    let dir = tempdir();
    let vehicle = root().join("plant-emulator/vehicles/default.toml");
    let design = |extra: &[&str], out: &Path| {
        std::process::Command::new(exe)
            .args(["design", "--vehicle"])
            .arg(&vehicle)
            .args(["--subsystem", "yaw", "--rho", "1e-4"])
            .args(extra)
            .arg("--out")
            .arg(out)
            .output()
            .unwrap()
    };
    let reg = dir.join("hinf.toml");
    let run = design(&["--kind", "hinf", "--backoff", "0.5"], &reg);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let nf = dir.join("nonfragile.toml");
    let run =
        design(&["--kind", "nonfragile", "--backoff", "1", "--h-relative", "0.3", "--reference-backoff", "0.5"], &nf);
    let text = String::from_utf8_lossy(&run.stdout);
    assert!(run.status.success(), "{text}{}", String::from_utf8_lossy(&run.stderr));
    assert!(text.contains("each entry off by up to 0.3 of |K_ref|"), "{text}");
    let k_ref = GainFile::load(&reg, None).unwrap().K;
    let f = GainFile::load(&nf, None).unwrap();
    let (h, e) = (f.H.clone().unwrap(), f.E.clone().unwrap());
    assert!((h[(0, 0)] - 300.0).abs() < 1e-9, "{h}");
    for j in 0..k_ref.ncols() {
        for i in 0..k_ref.ncols() {
            let want = if i == j { k_ref[(0, j)].abs() / 1e3 } else { 0.0 };
            assert!((e[(i, j)] - want).abs() <= 1e-9 * want.abs().max(1e-12), "E[{i},{j}] = {} not {want}", e[(i, j)]);
        }
    }
    let report = run_check(&nf, Some(&vehicle), 200, 1, None, None).unwrap();
    assert!(report.contains("— valid") && report.contains("stable 100.0 %"), "{report}");
    // The regular reference in the nonfragile file's class: drawn, reported with its worst norm.
    let report = run_check(&reg, Some(&vehicle), 200, 1, None, Some(&nf)).unwrap();
    assert!(worst_norm(&report).is_finite(), "{report}");
    let err = run_check(&nf, Some(&vehicle), 200, 1, None, Some(&reg)).unwrap_err().to_string();
    assert!(err.contains("needs a nonfragile file"), "{err}");
    // Refusals: a non-positive fraction, a class on a regular design; no file either way.
    let never = dir.join("never.toml");
    for args in [
        &["--kind", "nonfragile", "--h-relative", "0"][..],
        &["--kind", "nonfragile", "--h-relative", "nan"][..],
        &["--kind", "hinf", "--h-relative", "0.3"][..],
    ] {
        let run = design(args, &never);
        assert!(!run.status.success(), "{args:?}");
        assert!(!never.exists(), "{args:?}");
    }
}

/// The `gains` binary started without `OPENBLAS_CORETYPE` (as a user's shell starts it) runs
/// itself again on the pinned kernel set, so `gains regenerate` reproduces the checked-in
/// regular yaw file, the one that moves with the kernel set; a value the user sets is kept.
#[test]
fn the_binary_pins_the_blas_kernel_set_itself() {
    let exe = env!("CARGO_BIN_EXE_gains");
    let vehicle = root().join("plant-emulator/vehicles/default.toml");
    let dir = tempdir();
    let run = std::process::Command::new(exe)
        .env_remove("OPENBLAS_CORETYPE")
        .args(["regenerate", "--setting", "active", "--vehicle"])
        .arg(&vehicle)
        .arg("--out-dir")
        .arg(&dir)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let fresh = GainFile::load(&dir.join("hinf_yaw.toml"), None).unwrap();
    let checked_in = GainFile::load(&root().join("gains/active/hinf_yaw.toml"), None).unwrap();
    let rel = (&fresh.K - &checked_in.K).amax() / checked_in.K.amax();
    assert!(rel < 1e-4, "regenerated without OPENBLAS_CORETYPE: K differs by {rel:e}");
}

/// `gains design` with the semi-active recipe's arguments for the yaw nonfragile design and no
/// `--design-speed-kmh` writes the checked-in file: the track shaping is fitted at the vehicle
/// file's run speed, as `gains regenerate` fits it (at 300 km/h rounded the same solve reached a
/// gamma 3 % off and gains 7e-3 apart, docs/gains.md).
#[test]
fn cli_design_defaults_to_the_vehicle_speed_as_regenerate_does() {
    let exe = env!("CARGO_BIN_EXE_gains");
    let dir = tempdir();
    let vehicle = root().join("plant-emulator/vehicles/default.toml");
    let out = dir.join("nonfragile_yaw.toml");
    let run = std::process::Command::new(exe)
        .args(["design", "--vehicle"])
        .arg(&vehicle)
        .args(["--kind", "nonfragile", "--subsystem", "yaw", "--rho", "3e-5", "--backoff", "4"])
        .args(["--objective", "h2", "--h2-descent", "segment", "--comfort", "sperling", "--raw-accel-weight", "1"])
        .args(["--h-relative", "0.6", "--reference-backoff", "1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let fresh = GainFile::load(&out, None).unwrap();
    let checked_in = GainFile::load(&root().join("gains/default/nonfragile_yaw.toml"), None).unwrap();
    let rel = (&fresh.K - &checked_in.K).amax() / checked_in.K.amax();
    assert!(rel < 1e-4, "command-line design K differs from the checked-in file by {rel:e}");
    assert!(
        (fresh.gamma - checked_in.gamma).abs() < 1e-6 * checked_in.gamma,
        "{} vs {}",
        fresh.gamma,
        checked_in.gamma
    );
}
