//! Synthesis and analysis, checked with real numbers: models against hand derivation, γ against
//! the independent Hamiltonian norm, certificates against worst-case searches, every error path.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use gains::analysis::{self, eigenvalues, fragility, hinf_norm, spectral_abscissa, stability_radius};
use gains::{
    ControllerKind, DesignError, DesignModel, DesignParams, PerturbationClass, Subsystem, SynthesisSettings, Weights,
    design,
};
use nalgebra::DMatrix;

const VEHICLE: &str = include_str!("../../plant-emulator/vehicles/default.toml");

fn params() -> DesignParams {
    DesignParams::from_vehicle_toml(VEHICLE).unwrap()
}

fn small() -> DesignParams {
    DesignParams {
        mc: 2.0,
        jcx: 3.0,
        jcz: 5.0,
        k2y: 7.0,
        c2y: 11.0,
        k2z: 13.0,
        c2z: 17.0,
        l: 2.0,
        h1: 0.5,
        h2: 0.25,
        b2: 1.5,
        b3: 1.25,
    }
}

fn assert_mat(got: &DMatrix<f64>, want: &[f64], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}");
    let w = DMatrix::from_row_slice(got.nrows(), got.ncols(), want);
    assert!((got - &w).amax() < 1e-12, "{what}: got {got} want {w}");
}

#[test]
fn yaw_model_equals_hand_derivation() {
    // l²/Jcz = 4/5. A = [[-2·11·0.8, -2·7·0.8], [1, 0]], B = [1.6, 0], B1 = [17.6, -1].
    let m = DesignModel::new(Subsystem::Yaw, &small(), Weights { rho: 0.5 });
    assert_mat(&m.A, &[-17.6, -11.2, 1.0, 0.0], "A_Y");
    assert_mat(&m.B, &[1.6, 0.0], "B_Y");
    assert_mat(&m.B1, &[17.6, -1.0], "B_Y1");
    assert_mat(&m.C, &[-17.6, -11.2, 0.0, 0.0], "C_Y");
    assert_mat(&m.D, &[1.6, 0.5], "D_Y");
    assert_mat(&m.D1, &[17.6, 0.0], "D_Y1");
}

#[test]
fn lateral_model_equals_hand_derivation() {
    // Mc = 2, Jcx = 3: row 1 = [-2·11/2, -2·7/2, 2·11·0.25/2, 2·7·0.5/2] = [-11, -7, 2.75, 3.5];
    // row 3 = [2·11·0.25/3, 2·7·0.5/3, -2(11·0.0625 + 17·1.5625)/3, -2(7·0.25 + 13·2.25)/3].
    let m = DesignModel::new(Subsystem::Lateral, &small(), Weights { rho: 0.5 });
    #[rustfmt::skip]
    assert_mat(&m.A, &[
        -11.0, -7.0, 2.75, 3.5,
        1.0, 0.0, 0.0, 0.0,
        5.5 / 3.0, 7.0 / 3.0, -2.0 * (0.6875 + 26.5625) / 3.0, -2.0 * (1.75 + 29.25) / 3.0,
        0.0, 0.0, 1.0, 0.0,
    ], "A_L");
    assert_mat(&m.B, &[1.0, 0.0, -0.5 / 3.0, 0.0], "B_L");
    assert_mat(&m.B1, &[11.0, -1.0, -5.5 / 3.0, 0.0], "B_L1");
    assert_mat(&m.C, &[-11.0, -7.0, 2.75, 3.5, 0.0, 0.0, 0.0, 0.0], "C_L");
    assert_mat(&m.D, &[1.0, 0.5], "D_L");
    assert_mat(&m.D1, &[11.0, 0.0], "D_L1");
}

#[test]
fn regular_gamma_equals_independent_hamiltonian_norm() {
    for sub in [Subsystem::Yaw, Subsystem::Lateral] {
        // ρ = 1e-4 (yaw) needs 1e15 N/m at the optimum, and the computed gain no longer reaches
        // its γ: refused since (tests/certificates.rs).
        for rho in [2e-4, 5e-4, 1e-3] {
            let model = DesignModel::new(sub, &params(), Weights { rho });
            // The optimum itself is studied here: its gain may be unbounded, so lift the bound.
            let settings = SynthesisSettings { backoff: 0.0, max_typical_force_n: 1e300, ..Default::default() };
            let d = match design(&model, ControllerKind::HInf, None, settings) {
                Ok(d) => d,
                // At γ_min the computed gain can miss its γ by rounding; the design refuses it,
                // and the two figures still agree.
                Err(DesignError::NormAboveGamma { norm, gamma }) => {
                    println!("{sub:?} rho {rho:e}: refused, norm {norm:.9} above gamma {gamma:.9}");
                    assert!((norm - gamma).abs() / norm < 1e-5, "{norm} vs {gamma}");
                    continue;
                }
                Err(e) => panic!("{e}"),
            };
            let (a, b, c, dd) = model.closed_loop(&d.K);
            let norm = hinf_norm(&a, &b, &c, &dd).unwrap().value;
            let rel = (d.gamma - norm).abs() / norm;
            println!("{sub:?} rho {rho:e}: LMI gamma {:.9}, Hamiltonian norm {norm:.9}, rel {rel:.2e}", d.gamma);
            assert!(rel < 1e-5, "{sub:?} rho {rho}: gamma {} vs norm {norm}", d.gamma);
            // Without back-off γ sits at the optimum: the norm may touch it to solver accuracy.
            assert!(norm <= d.gamma * (1.0 + 1e-6), "{sub:?} rho {rho}: norm {norm} > gamma {}", d.gamma);
        }
    }
}

#[test]
fn control_beats_passive_and_the_weight_matters() {
    for sub in [Subsystem::Yaw, Subsystem::Lateral] {
        let model = DesignModel::new(sub, &params(), Weights::default());
        let passive = hinf_norm(&model.A, &model.B1, &model.C, &model.D1).unwrap().value;
        let d = design(&model, ControllerKind::HInf, None, SynthesisSettings::default()).unwrap();
        // With the semi-active design damping (12 kN·s/m) the passive loop is already softer
        // than the 26 kN·s/m car; control still cuts the peak gain by more than 10 %.
        assert!(d.gamma < 0.9 * passive, "{sub:?}: {} vs passive {passive}", d.gamma);
        // The lower bound ‖D1‖ holds.
        assert!(d.gamma_min >= analysis::norm2(&model.D1));
    }
}

#[test]
fn every_certified_design_has_verified_norm_below_gamma() {
    for sub in [Subsystem::Yaw, Subsystem::Lateral] {
        let model = DesignModel::new(sub, &params(), Weights::default());
        let reg = design(&model, ControllerKind::HInf, None, SynthesisSettings::default()).unwrap();
        let r = stability_radius(&model, &reg.K, &PerturbationClass::weighting(&model)).unwrap();
        let mut designs = vec![reg];
        for f in [0.5, 1.2] {
            let class = PerturbationClass::scaled_ball(&model, f * r.radius);
            designs.push(
                design(&model, ControllerKind::NonfragileHInf, Some(&class), SynthesisSettings::default()).unwrap(),
            );
        }
        for d in designs {
            assert!(d.lmi_max_eig < 0.0 && d.x_min_eig > 0.0);
            let (a, b, c, dd) = model.closed_loop(&d.K);
            let norm = hinf_norm(&a, &b, &c, &dd).unwrap().value;
            assert!(norm <= d.gamma, "{sub:?} {:?}: norm {norm} > gamma {}", d.kind, d.gamma);
        }
    }
}

/// The perturbation class: ΔK = h·F·diag(1/x_typ), ‖F‖ ≤ 1, h = 1.2 × the regular design's
/// stability radius. The regular design has members of the class that destabilise it; the
/// nonfragile design stays stable, and within its certified γ, for every sampled and
/// worst-case F.
#[test]
fn nonfragile_survives_the_class_that_breaks_the_regular_design() {
    for sub in [Subsystem::Yaw, Subsystem::Lateral] {
        let model = DesignModel::new(sub, &params(), Weights::default());
        let reg = design(&model, ControllerKind::HInf, None, SynthesisSettings::default()).unwrap();
        let r = stability_radius(&model, &reg.K, &PerturbationClass::weighting(&model)).unwrap();
        let class = PerturbationClass::scaled_ball(&model, 1.2 * r.radius);
        let nf = design(&model, ControllerKind::NonfragileHInf, Some(&class), SynthesisSettings::default()).unwrap();
        let fr_reg = fragility(&model, &reg.K, &class.H, &class.E, 1000, 11);
        let fr_nf = fragility(&model, &nf.K, &class.H, &class.E, 1000, 11);
        println!(
            "{sub:?}: h = {:.1} N; regular stable {:.1} %, worst Re {:+.4}; nonfragile stable {:.1} %, worst Re {:+.4}, worst norm {:.4} <= gamma {:.4}",
            class.H[(0, 0)],
            100.0 * fr_reg.stable_fraction,
            fr_reg.worst_max_real,
            100.0 * fr_nf.stable_fraction,
            fr_nf.worst_max_real,
            fr_nf.worst_norm,
            nf.gamma
        );
        assert!(fr_reg.worst_max_real > 0.0, "{sub:?}: the worst case must destabilise the regular design");
        assert_eq!(fr_nf.stable_fraction, 1.0);
        assert!(fr_nf.worst_max_real < 0.0);
        assert!(fr_nf.worst_norm <= nf.gamma, "{sub:?}: {} > {}", fr_nf.worst_norm, nf.gamma);
        // The radius's own perturbation is inside the class (1/1.2 of its edge) and destabilises.
        let dk = &r.delta_k;
        assert!(spectral_abscissa(&(&model.A + &model.B * (&reg.K + dk))) > -1e-6);
        let inside = &nf.K + dk;
        assert!(spectral_abscissa(&(&model.A + &model.B * inside)) < 0.0);
    }
}

#[test]
fn stability_radius_is_tight() {
    for sub in [Subsystem::Yaw, Subsystem::Lateral] {
        let model = DesignModel::new(sub, &params(), Weights::default());
        let reg = design(&model, ControllerKind::HInf, None, SynthesisSettings::default()).unwrap();
        let e = PerturbationClass::weighting(&model);
        let r = stability_radius(&model, &reg.K, &e).unwrap();
        // At the radius a pole sits on the imaginary axis at the crossing frequency...
        let on_axis = eigenvalues(&(&model.A + &model.B * (&reg.K + &r.delta_k)));
        let closest = on_axis.iter().map(|z| z.re.abs()).fold(f64::INFINITY, f64::min);
        assert!(closest < 1e-6, "{sub:?}: {on_axis:?}");
        assert!(on_axis.iter().any(|z| (z.im.abs() - r.crossing_radps).abs() < 1e-4 * (1.0 + r.crossing_radps)));
        // ...1 % less of it leaves the loop stable, and its class norm is the radius.
        assert!(spectral_abscissa(&(&model.A + &model.B * (&reg.K + &r.delta_k * 0.99))) < 0.0);
        let f = &r.delta_k * e.clone().try_inverse().unwrap();
        assert!((f.norm() - r.radius).abs() < 1e-9 * r.radius);
        // No random perturbation of smaller class norm destabilises the loop.
        let mut rng = analysis::Rng(5);
        for _ in 0..2000 {
            let f = rng.in_unit_ball(1, model.n()) * (0.999 * r.radius);
            assert!(spectral_abscissa(&(&model.A + &model.B * (&reg.K + &f * &e))) < 0.0);
        }
    }
}

#[test]
fn error_paths() {
    let model = DesignModel::new(Subsystem::Yaw, &params(), Weights::default());
    // A class far too large is refused: infeasible where stage one's infeasibility is proven,
    // else (stage one reaches some huge, inaccurate γ) numerical trouble at every output
    // scaling, which does not claim the class is too large.
    let huge = PerturbationClass::scaled_ball(&model, 1e9);
    let e = design(&model, ControllerKind::NonfragileHInf, Some(&huge), SynthesisSettings::default()).unwrap_err();
    let said = e.is_infeasible()
        || matches!(&e, DesignError::Numerical { attempts } if attempts.matches("outputs / ").count() == 7);
    assert!(said, "{e}");
    assert_eq!(
        design(&model, ControllerKind::NonfragileHInf, None, SynthesisSettings::default()).unwrap_err(),
        DesignError::MissingClass
    );
    let bad_dims = PerturbationClass { H: DMatrix::from_element(1, 1, 1.0), E: DMatrix::identity(3, 3) };
    assert!(matches!(
        design(&model, ControllerKind::NonfragileHInf, Some(&bad_dims), SynthesisSettings::default()),
        Err(DesignError::Dimensions(_))
    ));
    let mut nan = model.clone();
    nan.A[(0, 1)] = f64::NAN;
    assert_eq!(
        design(&nan, ControllerKind::HInf, None, SynthesisSettings::default()).unwrap_err(),
        DesignError::NonFinite("A")
    );
    let bad = SynthesisSettings { backoff: -0.1, ..Default::default() };
    assert!(matches!(design(&model, ControllerKind::HInf, None, bad), Err(DesignError::BadSettings(_))));
    // Non-physical parameters.
    let text = VEHICLE.replace("mass_kg = 28000.0", "mass_kg = -1.0");
    assert_eq!(
        DesignParams::from_vehicle_toml(&text).unwrap_err(),
        DesignError::BadParameter { name: "Mc", value: -1.0 }
    );
    let text = VEHICLE.replace("half_bogie_distance_m = 8.75", "half_bogie_distance_m = nan");
    assert!(matches!(DesignParams::from_vehicle_toml(&text), Err(DesignError::BadParameter { name: "l", .. })));
    let text = VEHICLE.replace("[geometry]", "[geometri]");
    assert!(matches!(DesignParams::from_vehicle_toml(&text), Err(DesignError::Vehicle(m)) if m.contains("geometry")));
}

#[test]
fn designs_are_fast_and_deterministic() {
    let model = DesignModel::new(Subsystem::Lateral, &params(), Weights::default());
    let a = design(&model, ControllerKind::HInf, None, SynthesisSettings::default()).unwrap();
    let b = design(&model, ControllerKind::HInf, None, SynthesisSettings::default()).unwrap();
    assert_eq!(a.K, b.K);
}

/// The paper's LMI (16)/(23) as printed (BH, DH without ε) is not a valid sufficient condition:
/// solved for the same class, its "certified" gain is destabilised by members of that class, or
/// breaks its γ. The corrected form's gain is not (previous test).
#[test]
fn the_printed_lmi_certifies_a_fragile_gain() {
    let mut broken = 0;
    for sub in [Subsystem::Yaw, Subsystem::Lateral] {
        let model = DesignModel::new(sub, &params(), Weights::default());
        let reg = design(&model, ControllerKind::HInf, None, SynthesisSettings::default()).unwrap();
        let r = stability_radius(&model, &reg.K, &PerturbationClass::weighting(&model)).unwrap();
        let class = PerturbationClass::scaled_ball(&model, 1.2 * r.radius);
        let printed = SynthesisSettings { form: gains::lmi::LmiForm::PaperAsPrinted, ..Default::default() };
        let Ok(d) = design(&model, ControllerKind::NonfragileHInf, Some(&class), printed) else { continue };
        let f = fragility(&model, &d.K, &class.H, &class.E, 1000, 3);
        println!(
            "{sub:?} printed form: gamma {:.4}, epsilon {:.3e}, K {}: stable {:.1} %, worst Re {:+.4}, worst norm {:.4}",
            d.gamma,
            d.epsilon.unwrap(),
            d.K,
            100.0 * f.stable_fraction,
            f.worst_max_real,
            f.worst_norm
        );
        if f.worst_max_real >= 0.0 || f.worst_norm > d.gamma {
            broken += 1;
        }
    }
    assert!(broken >= 1, "the printed form should certify at least one gain that its class breaks");
}

/// A relative class: the error H·F·E along each unit F is the fraction of that gain entry
/// itself, jointly bounded by ‖F‖ ≤ 1; a reference gain with a zero or non-finite entry is
/// refused (the class would hold no error of that entry).
#[test]
fn a_relative_class_scales_each_gain_by_itself() {
    let k = DMatrix::from_row_slice(1, 3, &[-2.0e4, 5.0e5, 3.0]);
    let (e, h) = gains::commands::relative_class(&k, 0.6).unwrap();
    for j in 0..3 {
        let mut f = DMatrix::zeros(1, 3);
        f[(0, j)] = 1.0;
        let dk = &h * &f * &e;
        assert!((dk[(0, j)] - 0.6 * k[(0, j)].abs()).abs() <= 1e-12 * k[(0, j)].abs(), "{j}: {dk}");
        assert_eq!(dk.iter().filter(|x| **x != 0.0).count(), 1, "{j}: {dk}");
    }
    // Jointly: F = (1, 1, 1)/√3 moves each entry by 0.6/√3 of itself.
    let f = DMatrix::from_element(1, 3, 1.0 / 3f64.sqrt());
    let dk = &h * &f * &e;
    for j in 0..3 {
        assert!((dk[(0, j)] / k[(0, j)].abs() - 0.6 / 3f64.sqrt()).abs() < 1e-12, "{dk}");
    }
    for bad in [0.0, f64::NAN] {
        let k = DMatrix::from_row_slice(1, 2, &[1.0, bad]);
        let err = gains::commands::relative_class(&k, 0.6).unwrap_err().to_string();
        assert!(err.contains("entry 1"), "{err}");
    }
}
