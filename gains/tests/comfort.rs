//! Comfort-weighted and scheduled (LPV) designs, checked with numbers: the augmented models
//! against the frequency responses of their parts composed by hand, the LPV certificate
//! against frozen-θ eigenvalue and norm checks that do not use the LMIs.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use gains::analysis::{hinf_norm, sigma_max, spectral_abscissa};
use gains::model::Shaping;
use gains::weighting::{ComfortWeighting, TrackShaping};
use gains::{
    ControllerKind, DesignModel, DesignParams, PerturbationClass, Subsystem, SynthesisSettings, Weights, design,
};
use nalgebra::DMatrix;

const VEHICLE: &str = include_str!("../../plant-emulator/vehicles/default.toml");

fn base(sub: Subsystem, rho: f64) -> DesignModel {
    DesignModel::new(sub, &DesignParams::from_vehicle_toml(VEHICLE).unwrap(), Weights { rho })
}

fn shaping(w: ComfortWeighting) -> Shaping {
    Shaping::new(w, TrackShaping::at_speed(300.0 / 3.6))
}

fn siso(a: &DMatrix<f64>, b: &DMatrix<f64>, c: &DMatrix<f64>, d: f64, w: f64) -> f64 {
    sigma_max(a, b, c, &DMatrix::from_element(1, 1, d), w)
}

/// |z₁/n| of the augmented model = |W|·|G_aw|·|V| and |z₁/u| = |W|·|G_au|, with G the paper's
/// model's acceleration transfers: the augmentation composes the filters as stated.
#[test]
fn the_shaped_models_compose_their_filters() {
    for sub in [Subsystem::Yaw, Subsystem::Lateral] {
        for w in [ComfortWeighting::Wd, ComfortWeighting::Sperling] {
            let m = base(sub, 5e-4);
            let s = m.shaped(shaping(w)).unwrap();
            assert_eq!(s.n(), m.n() + 1 + w.filter().n());
            assert_eq!(s.state_names().len(), s.n());
            let c1 = m.C.rows(0, 1).into_owned();
            let c1s = s.C.rows(0, 1).into_owned();
            for f in [0.3, 0.8, 1.5, 3.0, 8.0] {
                let om = std::f64::consts::TAU * f;
                let g_aw = siso(&m.A, &m.B1, &c1, m.D1[(0, 0)], om);
                let g_au = siso(&m.A, &m.B, &c1, m.D[(0, 0)], om);
                let wf = w.filter().gain_at_hz(f);
                let vf = shaping(w).track.filter().gain_at_hz(f);
                let z_n = siso(&s.A, &s.B1, &c1s, s.D1[(0, 0)], om);
                let z_u = siso(&s.A, &s.B, &c1s, s.D[(0, 0)], om);
                assert!((z_n / (wf * g_aw * vf) - 1.0).abs() < 1e-9, "{sub:?} {w:?} {f} Hz: z/n {z_n}");
                assert!((z_u / (wf * g_au) - 1.0).abs() < 1e-9, "{sub:?} {w:?} {f} Hz: z/u {z_u}");
            }
            // The force row is unchanged: z₂ = ρ u.
            assert_eq!(s.D[(1, 0)], 5e-4);
            assert!(s.C.row(1).iter().all(|x| *x == 0.0) && s.D1.iter().all(|x| *x == 0.0));
        }
    }
}

/// The mixed criterion's third output is α × the unweighted acceleration: |z₃/n| = α·|G_aw|·|V|
/// and |z₃/u| = α·|G_au|; the first two rows are those of the comfort-only model.
#[test]
fn the_unweighted_acceleration_output_is_the_acceleration_times_its_weight() {
    for sub in [Subsystem::Yaw, Subsystem::Lateral] {
        let m = base(sub, 3e-4);
        let alpha = 1.5;
        let plain = m.shaped(shaping(ComfortWeighting::Sperling)).unwrap();
        let mixed = m.shaped(Shaping { raw_accel_weight: alpha, ..shaping(ComfortWeighting::Sperling) }).unwrap();
        assert_eq!((plain.C.nrows(), mixed.C.nrows(), mixed.D.nrows(), mixed.D1.nrows()), (2, 3, 3, 3));
        assert_eq!(mixed.C.rows(0, 2), plain.C.rows(0, 2));
        assert_eq!(mixed.D.rows(0, 2), plain.D.rows(0, 2));
        assert_eq!(mixed.A, plain.A);
        let c1 = m.C.rows(0, 1).into_owned();
        let c3 = mixed.C.rows(2, 1).into_owned();
        for f in [0.3, 0.8, 1.5, 3.0, 8.0] {
            let om = std::f64::consts::TAU * f;
            let g_aw = siso(&m.A, &m.B1, &c1, m.D1[(0, 0)], om);
            let g_au = siso(&m.A, &m.B, &c1, m.D[(0, 0)], om);
            let vf = shaping(ComfortWeighting::Sperling).track.filter().gain_at_hz(f);
            let z_n = siso(&mixed.A, &mixed.B1, &c3, mixed.D1[(2, 0)], om);
            let z_u = siso(&mixed.A, &mixed.B, &c3, mixed.D[(2, 0)], om);
            assert!((z_n / (alpha * g_aw * vf) - 1.0).abs() < 1e-9, "{sub:?} {f} Hz: z3/n {z_n}");
            assert!((z_u / (alpha * g_au) - 1.0).abs() < 1e-9, "{sub:?} {f} Hz: z3/u {z_u}");
        }
        // A design on it is certified and its file round-trips the weight.
        let d = design(&mixed, ControllerKind::HInf, None, SynthesisSettings::default()).unwrap();
        let file = gains::GainFile::from_design(&d, "fnv1a64:test", "test", gains::params::Setting::SemiActive);
        let text = toml::to_string(&file).unwrap();
        assert!(text.contains("raw_accel_weight = 1.5"), "{text}");
        let back: gains::GainFile = toml::from_str(&text).unwrap();
        assert_eq!(back, file);
    }
}

/// An LPV design: all three LMIs certified (the design refuses otherwise), and, independently of
/// them, every frozen loop on a fine θ grid is stable with its Hamiltonian norm ≤ γ(θ), for the
/// nominal gains and for the nonfragile design under samples of its class.
#[test]
fn a_scheduled_design_holds_its_bound_across_theta() {
    scheduled_design_holds_its_bound(ControllerKind::HInf);
}

/// The slowest design of the suite (about 15 s of solver time: three LMIs with the class over
/// three stages, not a checked-in design): `#[ignore]`d so that `cargo test` stays quick, run by
/// `scripts/test.sh` with the long tests.
#[test]
#[ignore = "a 15 s LPV design; scripts/test.sh runs it"]
fn a_scheduled_nonfragile_design_holds_its_bound_across_theta_and_class() {
    scheduled_design_holds_its_bound(ControllerKind::NonfragileHInf);
}

/// One kind per test, so the two designs (the slowest in this file) run side by side.
fn scheduled_design_holds_its_bound(kind: ControllerKind) {
    let m = base(Subsystem::Lateral, 1e-4).shaped(shaping(ComfortWeighting::Sperling)).unwrap();
    let settings = SynthesisSettings { lpv_rho_high: Some(2e-3), ..Default::default() };
    {
        let class = PerturbationClass::scaled_ball(&m, 50.0);
        let d = design(&m, kind, Some(&class), settings).unwrap();
        let (k1, k2) = (d.K.clone(), d.K_high.clone().unwrap());
        let (g1, g2) = (d.gamma, d.gamma_high.unwrap());
        assert!(g2 >= g1, "the gentle vertex cannot do better than the design point: {g2} < {g1}");
        let mut rng = gains::analysis::Rng(7);
        let mut worst: f64 = 0.0;
        for i in 0..=20 {
            let th = i as f64 / 20.0;
            let mut mt = m.clone();
            mt.D[(1, 0)] = th * 1e-4 + (1.0 - th) * 2e-3;
            let k = &k1 * th + &k2 * (1.0 - th);
            let samples = if kind == ControllerKind::NonfragileHInf { 20 } else { 0 };
            for j in 0..=samples {
                let dk =
                    if j == 0 { DMatrix::zeros(1, m.n()) } else { &class.H * rng.in_unit_ball(1, m.n()) * &class.E };
                let (a, b, c, dd) = mt.closed_loop(&(&k + dk));
                assert!(spectral_abscissa(&a) < 0.0, "{kind:?} theta {th}: unstable");
                let norm = hinf_norm(&a, &b, &c, &dd).unwrap().value;
                let bound = th * g1 + (1.0 - th) * g2;
                assert!(norm <= bound * (1.0 + 1e-9), "{kind:?} theta {th}: norm {norm} > gamma(theta) {bound}");
                worst = worst.max(norm / bound);
            }
        }
        println!("{kind:?}: gamma {g1:.4} .. {g2:.4}; worst frozen norm / gamma(theta) over 21 thetas: {worst:.4}");
    }
}

/// An LPV request whose second weight is not above the model's is refused, named.
#[test]
fn a_scheduled_design_needs_a_higher_second_weight() {
    let m = base(Subsystem::Yaw, 5e-4);
    let e =
        design(&m, ControllerKind::HInf, None, SynthesisSettings { lpv_rho_high: Some(1e-4), ..Default::default() })
            .unwrap_err();
    assert!(e.to_string().contains("rho_high"), "{e}");
}

/// The regular comfort-weighted optimum by the Riccati γ-iteration (no LMI, no solver) against
/// the LMI's γ_min: equal (1e-6) from ρ = 2e-4 up; below it the LMI solve stops short of the
/// optimum (cheap-control regime, printed; docs/gains.md): there γ_min is only the smallest γ
/// the solver reached, which is why the checked-in mixed H2/H∞ set at ρ = 3e-5 uses it only as
/// the reference of its certified γ = 2·γ_min, never as a minimum it claims.
#[test]
fn comfort_weighted_gamma_min_against_riccati() {
    for rho in [1e-5, 3e-5, 1e-4, 2e-4, 3e-4, 5e-4] {
        for sub in [Subsystem::Yaw, Subsystem::Lateral] {
            let m = base(sub, rho).shaped(shaping(ComfortWeighting::Sperling)).unwrap();
            let d = design(&m, ControllerKind::HInf, None, SynthesisSettings::default()).unwrap();
            let ric = gains::riccati::optimal_gamma(&m).unwrap();
            let rel = (d.gamma_min - ric).abs() / ric;
            println!(
                "rho {rho:e} {sub:?}: LMI gamma_min {:.6} ({}, margin {:e}, {} iterations), Riccati {ric:.6}, rel {rel:.1e}",
                d.gamma_min, d.status, d.gamma_min_margin, d.iterations
            );
            if rho >= 2e-4 {
                assert!(rel < 1e-6, "rho {rho:e} {sub:?}: LMI {} vs Riccati {ric}", d.gamma_min);
            }
        }
    }
}

fn mixed(sub: Subsystem) -> DesignModel {
    base(sub, 3e-5).shaped(Shaping { raw_accel_weight: 1.0, ..shaping(ComfortWeighting::Sperling) }).unwrap()
}

fn h2_settings(backoff: f64) -> SynthesisSettings {
    SynthesisSettings { backoff, objective: gains::SecondStage::H2, ..Default::default() }
}

/// The semi-active recipe's class: 1.5 × the stability radius of the reference regular design
/// (default back-off), in E = diag(1/x_typ); and that radius.
fn recipe_class(m: &DesignModel) -> (PerturbationClass, f64) {
    let e = PerturbationClass::weighting(m);
    let reg = design(m, ControllerKind::HInf, None, SynthesisSettings::default()).unwrap();
    let radius = gains::analysis::stability_radius(m, &reg.K, &e).unwrap().radius;
    (PerturbationClass { H: DMatrix::from_element(1, 1, 1.5 * radius), E: e }, radius)
}

fn lq_norm(m: &DesignModel) -> f64 {
    let k = gains::h2::lq_gain(m).expect("an LQ gain");
    let (a, b, c, _) = m.closed_loop(&k);
    gains::h2::h2_norm(&a, &b, &c).expect("stable")
}

/// A mixed H2/H∞ design (regular kind) on the checked-in semi-active models: the H2 norm of the
/// loop with the gain as written, by the Gramian and by integration over frequency, is below the
/// bound the LMIs certify and above the LQ optimum (Riccati, no LMI); the H∞ norm is below γ;
/// relaxing γ lowers the bound, and at γ = 11·γ_min the design is the LQ law to 0.1 %.
#[test]
fn a_mixed_design_certifies_its_h2_bound_and_tends_to_the_lq_optimum() {
    for sub in [Subsystem::Yaw, Subsystem::Lateral] {
        let m = mixed(sub);
        let lq = lq_norm(&m);
        let mut last_bound = f64::INFINITY;
        for backoff in [0.3, 1.0, 10.0] {
            let d = design(&m, ControllerKind::HInf, None, h2_settings(backoff)).unwrap();
            let (bound, norm) = (d.h2_bound.unwrap(), d.h2_norm.unwrap());
            let (a, b, c, dd) = m.closed_loop(&d.K);
            let by_frequency = gains::h2::h2_norm_by_frequency(&a, &b, &c, 400);
            let hinf = hinf_norm(&a, &b, &c, &dd).unwrap().value;
            println!(
                "{sub:?} back-off {backoff}: gamma {:.4}, H-inf {hinf:.4}; H2 {norm:.6} (by frequency {by_frequency:.6}) <= bound {bound:.6}; LQ {lq:.6}",
                d.gamma
            );
            assert!(hinf <= d.gamma, "{sub:?}: H-inf norm {hinf} above gamma {}", d.gamma);
            assert!(norm <= bound * (1.0 + 1e-9), "{sub:?}: H2 {norm} above its bound {bound}");
            assert!((by_frequency / norm - 1.0).abs() < 1e-3, "{sub:?}: Gramian {norm}, by frequency {by_frequency}");
            assert!(norm >= lq * (1.0 - 1e-9), "{sub:?}: H2 {norm} below the LQ optimum {lq}");
            assert!(
                bound <= last_bound * (1.0 + 1e-6),
                "{sub:?}: a larger gamma raised the bound: {bound} > {last_bound}"
            );
            last_bound = bound;
            if backoff == 10.0 {
                assert!(norm <= lq * 1.001, "{sub:?}: at gamma = 11 gamma_min the H2 norm {norm} is not the LQ {lq}");
            }
        }
    }
}

/// The nonfragile mixed design: its γ holds for gain errors drawn from the class and for the
/// worst one the search finds (Hamiltonian norms, no LMI), its H2 norm is below its bound, and
/// it pays for the nonfragility in H2 against the regular design at the same back-off (printed).
#[test]
fn a_nonfragile_mixed_design_keeps_gamma_over_its_class() {
    for sub in [Subsystem::Yaw, Subsystem::Lateral] {
        let m = mixed(sub);
        let (class, _) = recipe_class(&m);
        let d = design(&m, ControllerKind::NonfragileHInf, Some(&class), h2_settings(1.0)).unwrap();
        let r = design(&m, ControllerKind::HInf, None, h2_settings(1.0)).unwrap();
        let (bound, norm) = (d.h2_bound.unwrap(), d.h2_norm.unwrap());
        assert!(norm <= bound * (1.0 + 1e-9), "{sub:?}: H2 {norm} above its bound {bound}");
        let f = gains::analysis::fragility(&m, &d.K, &class.H, &class.E, 300, 1);
        assert!(f.stable_fraction == 1.0 && f.worst_max_real < 0.0, "{sub:?}: {f:?}");
        assert!(f.worst_norm <= d.gamma, "{sub:?}: a class member's norm {} is above gamma {}", f.worst_norm, d.gamma);
        let fr = gains::analysis::fragility(&m, &r.K, &class.H, &class.E, 300, 1);
        println!(
            "{sub:?}: nonfragile H2 {norm:.4} (bound {bound:.4}, gamma {:.4}, worst class norm {:.4}); regular H2 {:.4}, worst pole in the class {:+.4}; LQ {:.4}",
            d.gamma,
            f.worst_norm,
            r.h2_norm.unwrap(),
            fr.worst_max_real,
            lq_norm(&m)
        );
        assert!(norm >= r.h2_norm.unwrap() * (1.0 - 1e-6), "{sub:?}: nonfragility came free in H2?");
    }
}

/// The H2 descent on the checked-in recipe's nonfragile designs (back-off 4, class 1.5 × the
/// reference radius), both modes: the gain each ends at has a lower H2 norm than the mixed
/// stage's (the gradient mode's no higher than the segment's); it is certified at the same γ by
/// the rebuilt LMI (the design's certificate) and, independently of any LMI, keeps γ for gain
/// errors drawn from the class and for the worst one the search finds, with its stability radius
/// past the class; its H2 norm is below its bound and above the LQ optimum; the file records the
/// descent and re-verifies at load.
#[test]
fn the_h2_descent_lowers_the_h2_norm_and_keeps_the_certificate_over_the_class_yaw() {
    h2_descent_lowers_the_h2_norm_and_keeps_the_certificate(Subsystem::Yaw);
}

#[test]
fn the_h2_descent_lowers_the_h2_norm_and_keeps_the_certificate_over_the_class_lateral() {
    h2_descent_lowers_the_h2_norm_and_keeps_the_certificate(Subsystem::Lateral);
}

/// One subsystem per test, so the two run side by side.
fn h2_descent_lowers_the_h2_norm_and_keeps_the_certificate(sub: Subsystem) {
    {
        let m = mixed(sub);
        let (class, radius) = recipe_class(&m);
        let e = class.E.clone();
        let plain = design(&m, ControllerKind::NonfragileHInf, Some(&class), h2_settings(4.0)).unwrap();
        let mut last = plain.h2_norm.unwrap();
        for mode in [gains::H2Descent::Segment, gains::H2Descent::Gradient] {
            let settings = SynthesisSettings { h2_descent: mode, ..h2_settings(4.0) };
            let d = design(&m, ControllerKind::NonfragileHInf, Some(&class), settings).unwrap();
            let s = d.descent.expect("a descent report");
            let (bound, norm) = (d.h2_bound.unwrap(), d.h2_norm.unwrap());
            println!(
                "{sub:?} {mode:?}: H2 {:.4} -> {norm:.4} (segment t {:.4}, {} steps, {} solves), bound {bound:.4}, gamma {:.4} (mixed {:.4}), LQ {:.4}",
                plain.h2_norm.unwrap(),
                s.segment_t,
                s.steps,
                s.solves,
                d.gamma,
                plain.gamma,
                lq_norm(&m)
            );
            // γ is fixed by an equality row of each solve: met to the solver's tolerance.
            assert!((d.gamma / plain.gamma - 1.0).abs() < 1e-9, "{sub:?}: gamma {} against {}", d.gamma, plain.gamma);
            assert!((s.h2_start - plain.h2_norm.unwrap()).abs() <= 1e-9 * s.h2_start, "{sub:?}: {s:?}");
            // The gain as written (Y X⁻¹ of the last solve) is the candidate to the solver's tolerance.
            assert!((norm / s.h2_end - 1.0).abs() < 1e-6, "{sub:?}: written gain's H2 {norm}, descent's {s:?}");
            assert!(norm < plain.h2_norm.unwrap() * 0.99, "{sub:?} {mode:?}: no H2 gained: {s:?}");
            assert!(
                norm <= last * (1.0 + 1e-6),
                "{sub:?}: the gradient mode ended above the segment's: {norm} > {last}"
            );
            last = norm;
            assert!(norm <= bound * (1.0 + 1e-9) && norm >= lq_norm(&m) * (1.0 - 1e-9), "{sub:?}");
            assert!(d.lmi_max_eig < 0.0 && d.x_min_eig > 0.0, "{sub:?}: not certified");
            let f = gains::analysis::fragility(&m, &d.K, &class.H, &class.E, 300, 2);
            assert!(f.stable_fraction == 1.0 && f.worst_max_real < 0.0, "{sub:?}: {f:?}");
            assert!(f.worst_norm <= d.gamma, "{sub:?}: a class member's norm {} is above {}", f.worst_norm, d.gamma);
            let r = gains::analysis::stability_radius(&m, &d.K, &e).unwrap().radius;
            assert!(r >= 1.5 * radius, "{sub:?}: stability radius {r} inside the class {}", 1.5 * radius);
            let file = gains::GainFile::from_design(&d, "fp", "v.toml", gains::params::Setting::SemiActive);
            assert_eq!(file.synthesis.h2_descent.as_deref(), Some(mode.name()));
            let g = gains::GainFile::parse(&file.to_toml().unwrap(), "t.toml", None).unwrap();
            g.reverify("t.toml").unwrap();
        }
    }
}

/// The body-velocity derating on the checked-in recipe's nonfragile lateral design (back-off 4,
/// class 1.5 × the reference radius, segment descent), asked for half the gain: the gain it ends
/// at has its body-velocity entry scaled by exactly the reported factor and every other entry
/// moved only along the segment; it is certified at the same γ by the rebuilt LMI and,
/// independently of any LMI, keeps γ for gain errors drawn from the class, with its stability
/// radius past the class; the file records the reached scale and re-verifies at load. The
/// certificate stops the segment short of the request on this model (docs/study.md): the test
/// prints how far, and the reached scale must lie strictly between the request and 1.
#[test]
fn the_body_velocity_derating_scales_the_gain_and_keeps_the_certificate() {
    let m = mixed(Subsystem::Lateral);
    let (class, radius) = recipe_class(&m);
    let base = SynthesisSettings { h2_descent: gains::H2Descent::Segment, ..h2_settings(4.0) };
    let plain = design(&m, ControllerKind::NonfragileHInf, Some(&class), base).unwrap();
    let settings = SynthesisSettings { body_velocity_scale: 0.5, ..base };
    let d = design(&m, ControllerKind::NonfragileHInf, Some(&class), settings).unwrap();
    let r = d.derate.expect("a derating report");
    println!("lateral: {r:?}; gamma {:.4} (without derating {:.4})", d.gamma, plain.gamma);
    assert!(r.reached > 0.5 && r.reached < 1.0, "{r:?}");
    // γ is an equality row of each gain-fixed solve, met to the solver's residual: the two
    // designs' last solves land 1.9e-8 apart (relative) on this model.
    assert!((d.gamma / plain.gamma - 1.0).abs() < 1e-7, "gamma {} against {}", d.gamma, plain.gamma);
    // K = K₀ + t(K_target − K₀): the body-velocity entry is scaled by `reached`, the rest kept.
    let t = (1.0 - r.reached) / (1.0 - 0.5);
    for j in 0..m.n() {
        let want = if j == 0 { plain.K[(0, 0)] * r.reached } else { plain.K[(0, j)] };
        let tol = 1e-6 * plain.K[(0, j)].abs().max(1.0);
        assert!((d.K[(0, j)] - want).abs() <= tol, "K[{j}] = {} against {want} (t {t})", d.K[(0, j)]);
    }
    assert!((d.K[(0, 0)] - r.gain_after).abs() <= 1e-6 * r.gain_after.abs(), "{r:?}");
    assert!(d.lmi_max_eig < 0.0 && d.x_min_eig > 0.0, "not certified");
    let f = gains::analysis::fragility(&m, &d.K, &class.H, &class.E, 300, 3);
    assert!(f.stable_fraction == 1.0 && f.worst_max_real < 0.0, "{f:?}");
    assert!(f.worst_norm <= d.gamma, "a class member's norm {} is above {}", f.worst_norm, d.gamma);
    let sr = gains::analysis::stability_radius(&m, &d.K, &class.E).unwrap().radius;
    assert!(sr >= 1.5 * radius, "stability radius {sr} inside the class {}", 1.5 * radius);
    let file = gains::GainFile::from_design(&d, "fp", "v.toml", gains::params::Setting::SemiActive);
    assert_eq!(file.synthesis.body_velocity_scale, Some(r.reached));
    let g = gains::GainFile::parse(&file.to_toml().unwrap(), "t.toml", None).unwrap();
    g.reverify("t.toml").unwrap();
}

/// The derating moves an H2 stage's gain and takes a scale in (0, 1].
#[test]
fn the_body_velocity_derating_needs_an_h2_stage_and_a_scale_in_range() {
    let m = mixed(Subsystem::Yaw);
    let e =
        design(&m, ControllerKind::HInf, None, SynthesisSettings { body_velocity_scale: 0.5, ..Default::default() })
            .unwrap_err();
    assert!(e.to_string().contains("--objective h2"), "{e}");
    for bad in [0.0, -0.5, 1.5, f64::NAN] {
        let e =
            design(&m, ControllerKind::HInf, None, SynthesisSettings { body_velocity_scale: bad, ..h2_settings(1.0) })
                .unwrap_err();
        assert!(e.to_string().contains("body-velocity scale"), "{bad}: {e}");
    }
}

/// The descent needs an H2 stage to start from.
#[test]
fn the_h2_descent_needs_an_h2_stage() {
    let m = mixed(Subsystem::Yaw);
    let settings = SynthesisSettings { h2_descent: gains::H2Descent::Segment, ..Default::default() };
    let e = design(&m, ControllerKind::HInf, None, settings).unwrap_err();
    assert!(e.to_string().contains("H2 second stage"), "{e}");
}

/// A mixed file round-trips, re-verifies at load with its H2 figures, and is refused when its
/// certified bound is edited below the loop's norm or its objective is dropped.
#[test]
fn a_mixed_gain_file_reverifies_its_h2_bound() {
    let m = mixed(Subsystem::Yaw);
    let d = design(&m, ControllerKind::HInf, None, h2_settings(1.0)).unwrap();
    let f = gains::GainFile::from_design(&d, "fp", "v.toml", gains::params::Setting::SemiActive);
    let text = f.to_toml().unwrap();
    let g = gains::GainFile::parse(&text, "t.toml", None).unwrap();
    let r = g.reverify("t.toml").unwrap();
    let (gramian, by_frequency) = r.h2.unwrap();
    assert!((gramian - d.h2_norm.unwrap()).abs() <= 1e-9 * gramian && (by_frequency / gramian - 1.0).abs() < 1e-3);
    let mut low = f.clone();
    low.h2_bound = Some(gramian * 0.99);
    let e = gains::GainFile::parse(&low.to_toml().unwrap(), "t.toml", None).unwrap().reverify("t.toml").unwrap_err();
    assert!(e.to_string().contains("above the certified bound"), "{e}");
    let mut dropped = f.clone();
    dropped.synthesis.objective = None;
    let e = gains::GainFile::parse(&dropped.to_toml().unwrap(), "t.toml", None).unwrap_err();
    assert!(e.to_string().contains("h2_bound"), "{e}");
}
