//! The H∞ laws from the checked-in gain files, and the refusal of mismatched files.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use std::path::Path;

use gains::GainFile;
use rig::daemon::estimate::Estimate;
use rig::daemon::laws::{Demand, Law, LawError};

fn load(name: &str) -> gains::gainfile::LoadedGains {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    GainFile::load(&root.join("gains/default").join(name), None).unwrap()
}

#[test]
fn checked_in_gain_files_make_both_hinf_laws() {
    for (y, l, kind) in [
        ("hinf_yaw.toml", "hinf_lateral.toml", dbc::ControllerKind::HInf),
        ("nonfragile_yaw.toml", "nonfragile_lateral.toml", dbc::ControllerKind::NonfragileHInf),
    ] {
        let (gy, gl) = (load(y), load(l));
        let law = Law::from_gains(&gy, &gl).unwrap();
        assert_eq!(law.bus_kind(), kind);
        // The damping the designs kept: the vehicle file's design C2y, 12 kN·s/m.
        let Law::HInf { c2y, .. } = law else { panic!() };
        assert!((c2y - 12.0e3).abs() < 1e-6, "{c2y}");
        // A pure yaw velocity moves the two dampers in opposite directions by K_Y x_Y. With no
        // stroke velocity the bogies move with the body, so a comfort-weighted law (the
        // checked-in set) also sees the track-side yaw velocity w_Y = ẏ_Yc (its third state).
        let e = Estimate { x_y: [0.01, 0.0], x_l: [0.0; 4], stroke_velocity_mps: [0.0; 2], ..Default::default() };
        let Demand::Force(f) = law.demand(&e) else { panic!() };
        assert!(gy.model.shaping.is_some() && gl.model.shaping.is_some(), "the checked-in set is comfort-weighted");
        let u_y = (gy.K[(0, 0)] + gy.K[(0, 2)]) * 0.01;
        assert!((f[0] - u_y).abs() < 1e-6 && (f[1] + u_y).abs() < 1e-6, "{f:?} vs {u_y}");
        // A comfort-filter state alone: K on that state, through both dampers alike (lateral).
        let mut e = Estimate::default();
        e.comfort_l[1] = 1e-5;
        let Demand::Force(f) = law.demand(&e) else { panic!() };
        let u_l = gl.K[(0, 6)] * 1e-5;
        assert!(
            (f[0] - u_l).abs() < 1e-6 * u_l.abs().max(1.0) && (f[1] - u_l).abs() < 1e-6 * u_l.abs().max(1.0),
            "{f:?} vs {u_l}"
        );
    }
}

#[test]
fn mismatched_gain_files_are_refused() {
    let e = Law::from_gains(&load("hinf_lateral.toml"), &load("hinf_lateral.toml")).unwrap_err();
    assert_eq!(e, LawError::Subsystem { expected: "yaw", got: "lateral" });
    // Mixed laws: only the paper's pairing (conventional yaw, nonfragile lateral/roll).
    let e = Law::from_gains(&load("nonfragile_yaw.toml"), &load("hinf_lateral.toml")).unwrap_err();
    assert!(matches!(e, LawError::Mixed { .. }), "{e}");
    let paired = Law::from_gains(&load("hinf_yaw.toml"), &load("nonfragile_lateral.toml")).unwrap();
    assert_eq!(paired.bus_kind(), dbc::ControllerKind::HInfYawNonfragileLateral);
}

#[test]
fn the_lq_baseline_is_the_h2_optimum_of_the_hinf_files_models() {
    let (gy, gl) = (load("hinf_yaw.toml"), load("hinf_lateral.toml"));
    let (law, figures) = Law::lq_from_gains(&gy, &gl).unwrap();
    assert_eq!(law.bus_kind(), dbc::ControllerKind::Lq);
    let (ky, ny, kl, nl) = law.gain_rows().unwrap();
    for (g, k, n, f) in [(&gy, &ky[..], ny, figures[0]), (&gl, &kl[..], nl, figures[1])] {
        assert_eq!(n, g.K.ncols());
        let k = nalgebra::DMatrix::from_row_slice(1, n, &k[..n]);
        let h2 = |k: &nalgebra::DMatrix<f64>| {
            let (a, b, c, _) = g.model.closed_loop(k);
            gains::h2::h2_norm(&a, &b, &c).unwrap_or(f64::INFINITY)
        };
        // The law runs the gain whose loop has the reported H2 norm; no other gain of the file's
        // model does better: not the file's own mixed H2/H∞ design, and no nearby gain (checked
        // along every coordinate, both ways, without the Riccati equation that produced it).
        assert!((h2(&k) - f.h2_norm).abs() < 1e-9 * f.h2_norm, "{} vs {}", h2(&k), f.h2_norm);
        assert!(f.h2_norm <= h2(&g.K), "LQ {} vs the file's design {}", f.h2_norm, h2(&g.K));
        for i in 0..n {
            for s in [-1.0, 1.0] {
                let mut kp = k.clone();
                kp[(0, i)] += s * 1e-3 * k[(0, i)].abs().max(1.0);
                assert!(
                    h2(&kp) >= f.h2_norm * (1.0 - 1e-12),
                    "{} at state {i}: {} < {}",
                    g.model.subsystem.name(),
                    h2(&kp),
                    f.h2_norm
                );
            }
        }
        // An LQ law has no γ: its loop's H∞ norm is reported beside the H∞ design's.
        assert!(f.hinf_norm.is_finite() && f.hinf_norm > 0.0);
        println!(
            "{}: LQ H2 {:.6} (file's design {:.6}), H-inf {:.4} (file's gamma {:.4})",
            g.model.subsystem.name(),
            f.h2_norm,
            h2(&g.K),
            f.hinf_norm,
            g.gamma
        );
    }
    // The baseline takes the regular designs' models only.
    let e = Law::lq_from_gains(&load("nonfragile_yaw.toml"), &load("nonfragile_lateral.toml")).unwrap_err();
    assert!(matches!(e, LawError::Lq(_)), "{e}");
}
