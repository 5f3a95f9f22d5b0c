//! Every certificate true, checked by a method other than the one that made it: the norm cannot
//! miss a peak, unbounded gains are refused,
//! γ is never inflated silently, the certificate states the margin it holds with, the class is
//! the user's, the regular optimum agrees with a Riccati γ-iteration, bad arguments get clear
//! messages.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use std::process::Command;

use gains::analysis::{hinf_norm, spectral_abscissa, stability_radius, sweep_norm};
use gains::{
    ControllerKind, DesignError, DesignModel, DesignParams, PerturbationClass, Subsystem, SynthesisSettings, Weights,
    design,
};
use nalgebra::DMatrix;

/// The 34 t car of the issue (K2y, K2z doubled as in the paper), design damping 26 kN·s/m.
fn car34() -> DesignParams {
    DesignParams {
        mc: 34000.0,
        jcx: 6.8e4,
        jcz: 2e6,
        k2y: 3.6e5,
        c2y: 26e3,
        k2z: 4.8e5,
        c2z: 4e4,
        l: 8.75,
        h1: 0.8,
        h2: 0.9,
        b2: 1.0,
        b3: 1.2,
    }
}

fn default_car() -> DesignParams {
    DesignParams::from_vehicle_toml(include_str!("../../plant-emulator/vehicles/default.toml")).unwrap()
}

const UNBOUNDED: SynthesisSettings = SynthesisSettings {
    u_scale: 1e3,
    margin: 1e-7,
    backoff: 0.0,
    max_typical_force_n: 1e300,
    form: gains::lmi::LmiForm::Corrected,
    lpv_rho_high: None,
    objective: gains::SecondStage::GainBound,
    h2_descent: gains::H2Descent::Off,
    body_velocity_scale: 1.0,
};

fn regular_radius(model: &DesignModel) -> f64 {
    let reg = design(model, ControllerKind::HInf, None, SynthesisSettings::default()).unwrap();
    stability_radius(model, &reg.K, &PerturbationClass::weighting(model)).unwrap().radius
}

/// The Hamiltonian norm against a dense sweep (4000 points per decade, refined) on designs whose
/// gains reach 1e11–1e15: the closed loops have poles eight decades apart and peak on a plateau
/// between them. Before: 14.1946 at 8.1 rad/s for a true 18.0233 at 3.2e5 rad/s.
#[test]
fn norm_equals_dense_sweep_on_large_gain_designs() {
    let mut cases = Vec::new();
    for rho in [2e-4, 1e-3] {
        let model = DesignModel::new(Subsystem::Yaw, &car34(), Weights { rho });
        let class = PerturbationClass::scaled_ball(&model, 1.2 * regular_radius(&model));
        let d = design(&model, ControllerKind::NonfragileHInf, Some(&class), UNBOUNDED).unwrap();
        cases.push((format!("nonfragile yaw rho {rho:e}"), model, d));
    }
    for (sub, rho) in [(Subsystem::Lateral, 1e-5), (Subsystem::Lateral, 3e-5), (Subsystem::Yaw, 1e-4)] {
        for (car, p) in [("34t", car34()), ("default", default_car())] {
            let model = DesignModel::new(sub, &p, Weights { rho });
            match design(&model, ControllerKind::HInf, None, UNBOUNDED) {
                Ok(d) => cases.push((format!("{car} hinf {} rho {rho:e}", sub.name()), model, d)),
                // The computed gain (1e15) does not reach its certified γ: refused, as it must be.
                Err(DesignError::NormAboveGamma { norm, gamma }) => {
                    println!("{car} hinf {} rho {rho:e}: refused, norm {norm:.9} > gamma {gamma:.9}", sub.name());
                    assert!(norm > gamma);
                }
                Err(e) => panic!("{car} {} rho {rho}: {e}", sub.name()),
            }
        }
    }
    for (name, model, d) in cases {
        let (a, b, c, dd) = model.closed_loop(&d.K);
        let h = hinf_norm(&a, &b, &c, &dd).unwrap();
        let s = sweep_norm(&a, &b, &c, &dd, 4000);
        let rel = h.value / s.value - 1.0;
        println!(
            "{name}: |K| {:.1e}, Hamiltonian {:.8} at {:.4e} rad/s, sweep {:.8} at {:.4e} rad/s, rel {rel:+.1e}",
            d.K.amax(),
            h.value,
            h.peak_radps,
            s.value,
            s.peak_radps
        );
        assert!(rel.abs() < 1e-6, "{name}: Hamiltonian {} vs sweep {}", h.value, s.value);
        assert!(h.value <= d.gamma * (1.0 + 1e-9), "{name}: verified norm {} above gamma {}", h.value, d.gamma);
    }
}

/// The issue's figure, exactly: 18.0233 (dense sweep and SLICOT AB13DD), not 14.19. Its class:
/// 1.2 × the radius 771.4 N of the regular design without back-off, as the CLI sized it then.
#[test]
fn issue_case_norm_is_the_sweep_figure() {
    let model = DesignModel::new(Subsystem::Yaw, &car34(), Weights { rho: 2e-4 });
    let class = PerturbationClass::scaled_ball(&model, 1.2 * 771.4);
    let d = design(&model, ControllerKind::NonfragileHInf, Some(&class), UNBOUNDED).unwrap();
    let (a, b, c, dd) = model.closed_loop(&d.K);
    let h = hinf_norm(&a, &b, &c, &dd).unwrap();
    assert!((h.value - 18.0233).abs() < 1e-3, "{h:?}");
    assert!(h.peak_radps > 1e5, "{h:?}");
}

/// `--backoff 0` leaves the gain free to grow without bound: refused by default with the bound
/// named (before: K = [−1.86e14, −1.51e15] written without a word).
#[test]
fn unbounded_gain_is_refused_by_default() {
    let model = DesignModel::new(Subsystem::Yaw, &car34(), Weights { rho: 2e-4 });
    let class = PerturbationClass::scaled_ball(&model, 1.2 * regular_radius(&model));
    let settings = SynthesisSettings { backoff: 0.0, ..Default::default() };
    match design(&model, ControllerKind::NonfragileHInf, Some(&class), settings) {
        Err(DesignError::GainTooLarge { force_n, limit_n, .. }) => {
            assert!(force_n > 1e9 && limit_n == 1e6, "{force_n} {limit_n}");
            let msg = DesignError::GainTooLarge { force_n, limit_n, backoff: 0.0 }.to_string();
            assert!(msg.contains("back-off") && msg.contains("1.000e6 N"), "{msg}");
        }
        other => panic!("expected GainTooLarge, got {other:?}"),
    }
    // With the default back-off the same class gives a bounded gain.
    let d = design(&model, ControllerKind::NonfragileHInf, Some(&class), SynthesisSettings::default()).unwrap();
    assert!(d.typical_force_n < 1e5, "{}", d.typical_force_n);
}

/// γ is stage one's optimum times the back-off, exactly, or the design fails with a typed error:
/// never a silently widened margin that costs γ (before: 111.6 against 24.0 at the first margin).
#[test]
fn gamma_is_never_inflated_by_a_wider_margin() {
    for (car, p) in [("34t", car34()), ("default", default_car())] {
        let model = DesignModel::new(Subsystem::Lateral, &p, Weights { rho: 2e-4 });
        let r = regular_radius(&model);
        for factor in [1.0, 4.0, 12.0] {
            let class =
                PerturbationClass { H: DMatrix::from_element(1, 1, factor * r), E: DMatrix::identity(4, 4) * 0.1 };
            match design(&model, ControllerKind::NonfragileHInf, Some(&class), SynthesisSettings::default()) {
                Ok(d) => {
                    let ratio = d.gamma / d.gamma_min;
                    println!(
                        "{car} H = {factor} x radius, E = 0.1 I: gamma {:.4} gamma_min {:.4} margin {:.0e}",
                        d.gamma, d.gamma_min, d.settings.margin
                    );
                    assert!((ratio - 1.01).abs() < 1e-9, "{car} {factor}: gamma {} gamma_min {}", d.gamma, d.gamma_min);
                }
                Err(e) => {
                    println!("{car} H = {factor} x radius: {e}");
                    assert!(
                        matches!(
                            e,
                            DesignError::NotCertified { .. }
                                | DesignError::Infeasible { .. }
                                | DesignError::SolverFailed { .. }
                                | DesignError::GainTooLarge { .. }
                        ),
                        "{e:?}"
                    );
                }
            }
        }
    }
}

/// The design states the margin its certificate holds with (before: "largest LMI eigenvalue
/// −4.569e-9, margin 1e-7", a certificate 20× weaker than the margin printed).
#[test]
fn certificate_states_the_margin_it_holds_with() {
    let vehicle = std::env::temp_dir().join(format!("gains-cert-{}.toml", std::process::id()));
    std::fs::write(&vehicle, include_str!("../../plant-emulator/vehicles/default.toml")).unwrap();
    for (sub, rho) in [(Subsystem::Yaw, 1e-3), (Subsystem::Lateral, 5e-4), (Subsystem::Yaw, 2e-4)] {
        let model = DesignModel::new(sub, &default_car(), Weights { rho });
        let class = PerturbationClass::scaled_ball(&model, 0.2 * regular_radius(&model));
        let d = design(&model, ControllerKind::NonfragileHInf, Some(&class), SynthesisSettings::default()).unwrap();
        assert_eq!(d.certified_margin, (-d.lmi_max_eig).min(d.x_min_eig));
        assert!(d.certified_margin > 0.0);
    }
    let out = Command::new(env!("CARGO_BIN_EXE_gains"))
        .args(["design", "--kind", "nonfragile", "--subsystem", "yaw", "--rho", "1e-3", "--out"])
        .arg(std::env::temp_dir().join(format!("gains-cert-{}-out.toml", std::process::id())))
        .arg("--vehicle")
        .arg(&vehicle)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}{}", String::from_utf8_lossy(&out.stderr));
    // "largest LMI eigenvalue -9.611e-8, …: holds with margin 9.6e-8 (constraint margin 1e-7)"
    let line = text.lines().find(|l| l.starts_with("certified:")).unwrap();
    let eig: f64 = line.split("largest LMI eigenvalue ").nth(1).unwrap().split(',').next().unwrap().parse().unwrap();
    let held: f64 = line.split("holds with margin ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    assert!(held <= -eig * 1.05 && held > 0.0, "{line}");
}

/// The class as the user states it: a matrix H (1×2) with a matrix E (2×n); the stability radius
/// in E's norm is exactly the size of H at which the class first holds a destabilising F.
#[test]
fn class_of_any_shape_and_the_radius_in_its_norm() {
    let model = DesignModel::new(Subsystem::Lateral, &default_car(), Weights::default());
    let reg = design(&model, ControllerKind::HInf, None, SynthesisSettings::default()).unwrap();
    let e = DMatrix::from_row_slice(2, 4, &[20.0, 0.0, 50.0, 0.0, 0.0, 200.0, 0.0, 500.0]);
    let r = stability_radius(&model, &reg.K, &e).unwrap();
    let h_dir = DMatrix::from_row_slice(1, 2, &[0.6, 0.8]);
    for (scale, destabilised) in [(1.001, true), (0.999, false)] {
        let h = &h_dir * (scale * r.radius);
        // F = Hᵀ f / ‖H‖² gives H F E = f E = ΔK, with ‖F‖ = radius / ‖H‖.
        let f = h.transpose() * (&r.delta_k * e.clone().pseudo_inverse(1e-12).unwrap()) / h.norm_squared();
        let f = &f / f.norm() * (1.0 / scale).min(1.0);
        let worst = spectral_abscissa(&(&model.A + &model.B * (&reg.K + &h * &f * &e)));
        if destabilised {
            assert!(worst > -1e-6, "scale {scale}: max Re {worst}");
        } else {
            assert!(worst < 0.0, "scale {scale}: max Re {worst}");
        }
    }
    // The nonfragile design for this class, certified, with the class kept in the gain file.
    let class = PerturbationClass { H: &h_dir * (0.5 * r.radius), E: e.clone() };
    let d = design(&model, ControllerKind::NonfragileHInf, Some(&class), SynthesisSettings::default()).unwrap();
    let file = gains::GainFile::from_design(&d, "fnv1a64:0", "test", gains::params::Setting::SemiActive);
    let loaded = gains::GainFile::parse(&file.to_toml().unwrap(), "t.toml", None).unwrap();
    assert_eq!(loaded.H.unwrap(), class.H);
    assert_eq!(loaded.E.unwrap(), class.E);
    // Typical amplitudes change the solver's units, not the optimum.
    let scaled = model.clone().with_typical_state(&[0.1, 0.01, 0.02, 0.004]).unwrap();
    let d2 = design(&scaled, ControllerKind::HInf, None, SynthesisSettings::default()).unwrap();
    assert!((d2.gamma_min / reg.gamma_min - 1.0).abs() < 1e-6, "{} vs {}", d2.gamma_min, reg.gamma_min);
    assert!(model.clone().with_typical_state(&[0.1, 0.0, 1.0, 1.0]).is_err());
}

/// The regular optimum by two methods that share nothing but the model: the LMI through
/// Clarabel, and a Riccati γ-iteration whose every γ is backed by a recovered gain verified by
/// the Hamiltonian norm. Within 1e-4 (observed ≤ 7e-6) for ρ from 1e-4 to 1e-2, both subsystems,
/// both cars. Below 1e-4 see `small_rho_table` and docs/gains.md.
#[test]
fn regular_optimum_equals_riccati_gamma_iteration() {
    for (car, p) in [("default", default_car()), ("34t", car34())] {
        for sub in [Subsystem::Yaw, Subsystem::Lateral] {
            for rho in [1e-4, 3e-4, 1e-3, 3e-3, 1e-2] {
                let model = DesignModel::new(sub, &p, Weights { rho });
                let lmi = match design(&model, ControllerKind::HInf, None, UNBOUNDED) {
                    Ok(d) => d.gamma_min,
                    // The LMI's optimum, whose 1e15 gain the design refuses (norm above γ).
                    Err(DesignError::NormAboveGamma { gamma, .. }) => gamma,
                    Err(e) => panic!("{e}"),
                };
                let ric = gains::riccati::optimal_gamma(&model).unwrap();
                let rel = lmi / ric - 1.0;
                println!("{car} {} rho {rho:e}: LMI {lmi:.9} Riccati {ric:.9} rel {rel:+.2e}", sub.name());
                assert!(rel.abs() < 1e-4, "{car} {} rho {rho}: LMI {lmi} Riccati {ric}", sub.name());
            }
        }
    }
}

/// The small-ρ (cheap-control) regime, printed for docs/gains.md: both γ's are backed by
/// verified gains, the optimum needs gains beyond 1e11, and the default gain bound refuses them.
#[test]
fn small_rho_table() {
    for (car, p) in [("default", default_car()), ("34t", car34())] {
        for sub in [Subsystem::Yaw, Subsystem::Lateral] {
            for rho in [1e-5, 3e-5] {
                let model = DesignModel::new(sub, &p, Weights { rho });
                let d = design(&model, ControllerKind::HInf, None, UNBOUNDED);
                let ric = gains::riccati::optimal_gamma(&model);
                if let Ok(g) = ric {
                    let k = gains::riccati::gain_at(&model, g).unwrap();
                    let (a, b, c, dd) = model.closed_loop(&k);
                    assert!(hinf_norm(&a, &b, &c, &dd).unwrap().value <= g * (1.0 + 1e-9));
                }
                let bounded = design(
                    &model,
                    ControllerKind::HInf,
                    None,
                    SynthesisSettings { backoff: 0.0, ..Default::default() },
                );
                let lmi = d.map_or_else(
                    |e| format!("{e}"),
                    |d| format!("{:.6} (|K| {:.1e}, {})", d.gamma_min, d.K.amax(), d.status),
                );
                println!(
                    "{car} {} rho {rho:e}: LMI {lmi} Riccati {:?}; default bound: {}",
                    sub.name(),
                    ric.map(|g| format!("{g:.6}")),
                    bounded.map_or_else(
                        |e| format!("refused ({})", e.to_string().split(':').next().unwrap_or("")),
                        |_| "accepted".into()
                    )
                );
            }
        }
    }
}

fn gains(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_gains")).args(args).output().unwrap();
    (out.status.success(), format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr)))
}

#[test]
fn bad_arguments_get_one_clear_line() {
    let dir = std::env::temp_dir().join(format!("gains-args-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let vehicle = dir.join("v.toml");
    std::fs::write(&vehicle, include_str!("../../plant-emulator/vehicles/default.toml")).unwrap();
    let (v, out) = (vehicle.to_str().unwrap(), dir.join("o.toml"));
    let o = out.to_str().unwrap();
    let base = ["design", "--vehicle", v, "--subsystem", "yaw", "--out", o];
    for (extra, want) in [
        (vec!["--kind", "nonfragile", "--backoff", "101"], "back-off = 101: must be in [0, 100]"),
        (vec!["--kind", "nonfragile", "--backoff", "nan"], "back-off = NaN: must be in [0, 100]"),
        (vec!["--kind", "hinf", "--objective", "h2", "--backoff", "0"], "> 0 for an H2 second stage"),
        (vec!["--kind", "hinf", "--objective", "h2"], "needs D1 = 0"),
        (vec!["--kind", "nonfragile", "--h-radius", "-1"], "--h-radius must be finite and > 0, got -1"),
        (vec!["--kind", "nonfragile", "--h", "0"], "--h must be finite and > 0 N"),
        (vec!["--kind", "hinf", "--h", "100"], "a regular (hinf) design has none"),
        // A 1 GN class: stage one's γ_min moves from 9.97e5 to 3.4e8 across the output
        // scalings and stage two is certified at none, so the solve, not the class, is what
        // fails as far as anything here proves.
        (
            vec!["--kind", "nonfragile", "--h", "1e9"],
            "numerical trouble: no certified solution at any output scaling tried",
        ),
    ] {
        let mut args: Vec<&str> = base.to_vec();
        args.extend(extra.iter().copied());
        let (ok, text) = gains(&args);
        assert!(!ok, "{extra:?} succeeded: {text}");
        assert!(text.contains(want), "{extra:?}: {text}");
        assert_eq!(text.trim_end().lines().count(), 1, "{extra:?}: not one line: {text}");
        assert!(!text.contains("SynthesisSettings {"), "{extra:?}: debug struct: {text}");
    }
}

/// `gains fragility` and `check` print the unstable fraction beside the worst norm and say the
/// norm is over the stable samples (before: "worst H-inf norm 1902.5" with 3.9 % unstable).
#[test]
fn fragility_prints_the_unstable_fraction() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/default/hinf_lateral.toml");
    let (ok, text) = gains(&["fragility", path, "--samples", "300", "--h", "700"]);
    assert!(ok, "{text}");
    let line = text.lines().find(|l| l.contains("fragility")).unwrap();
    assert!(line.contains("% of samples") && line.contains("over the stable samples"), "{line}");
    let stable: f64 = line.split("stable ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    let unstable: f64 = line.split("unstable ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    assert!((stable + unstable - 100.0).abs() < 0.11, "{line}");
    let (ok, text) = gains(&["check", path, "--samples", "50", "--seed", "7", "--h", "50"]);
    assert!(ok, "{text}");
    assert!(text.contains("|H| = 50.0 N, 50 samples"), "{text}");
    let (ok, text) = gains(&["fragility", path, "--h", "nan"]);
    assert!(!ok && text.contains("--h must be in (0, 1e12] N"), "{text}");
}
