//! The plant model checked with numbers: linear model against a finite-difference linearisation
//! of the full right-hand side, integrator against the exact solution, free decay against
//! eigenvalues, the paper's car-body equations, track spectra, axle delays, dampers.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

mod common;

use common::linear_creep_vehicle;
use nalgebra::DMatrix;
use plant_emulator::damper::{Damper, characterise, loop_energy, sine_loop};
use plant_emulator::model::{LinearModel, N_DOF, N_STATE, critical_speed, dof};
use plant_emulator::plant::{N_FULL, body_accel_with_imposed_bogies};
use plant_emulator::track::{GERMAN_LOW, Track, TrackKind, welch};
use plant_emulator::{Integrator, LateralDampers, Plant, PlantConfig, Vehicle};

fn vehicle() -> Vehicle {
    Vehicle::default_vehicle()
}

fn straight_plant() -> Plant {
    Plant::new(PlantConfig::new(vehicle(), TrackKind::Straight, 1, 30.0, LateralDampers::Passive))
}

#[test]
fn linear_model_matches_finite_difference_linearisation_of_the_full_rhs() {
    // With linear creep at 1e-7 steps; with the saturating creep law (whose correction is of
    // second order in the creepage: F − F|F|/(3μN)) at 1e-10 steps, where the correction is
    // below the comparison's precision — the same Jacobian.
    for (v, h) in [(linear_creep_vehicle(), 1e-7), (vehicle(), 1e-10)] {
        let plant = Plant::new(PlantConfig::new(v.clone(), TrackKind::Straight, 1, 30.0, LateralDampers::Passive));
        jacobian_matches(&plant, &v, h);
    }
}

fn jacobian_matches(plant: &Plant, v: &Vehicle, h: f64) {
    let a = LinearModel::new(v, true).state_space().a;
    let x0 = [0.0; N_FULL];
    let mut jac = DMatrix::zeros(N_STATE, N_STATE);
    for j in 0..N_STATE {
        // Small enough to stay below the yaw dampers' blow-off, large enough for precision.
        let (mut xp, mut xm) = (x0, x0);
        xp[j] += h;
        xm[j] -= h;
        let (fp, fm) = (plant.rhs(&xp, 0.0), plant.rhs(&xm, 0.0));
        for i in 0..N_STATE {
            jac[(i, j)] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    let scale = a.amax();
    let err = (&jac - &a).amax();
    println!("{:?}, step {h:e}: max |J_fd - A| = {err:.3e} (max |A| = {scale:.3e})", v.wheel_rail.creep_law);
    assert!(err <= 1e-7 * scale, "linear model and full RHS disagree: {err:e}");
}

/// The exact solution of the linear model, x(t) = e^{At} x0, against RK4 with sub-steps.
#[test]
fn rk4_substeps_match_the_exact_solution() {
    let (q, exact) = common::linear_free_decay(1.0);
    let mut errs = Vec::new();
    for substeps in [2, 4, 8] {
        let (err, norm) = common::decay_error(Integrator::Rk4 { substeps }, &q, &exact, 1000);
        println!("RK4, {substeps} sub-steps per ms: max error after 1 s {err:.3e} (state max {norm:.3e})");
        errs.push(err / norm);
    }
    assert!(errs[1] < 1e-9, "4 sub-steps: relative error {:e}", errs[1]);
    // Fourth order: halving the step from 2 to 4 sub-steps divides the error by ~16 (beyond that
    // the comparison reaches the precision of the matrix exponential itself).
    assert!(errs[0] / errs[1] > 8.0, "{errs:?}");
}

#[test]
fn passive_free_decay_agrees_with_the_eigenvalues() {
    let v = vehicle();
    let a = LinearModel::new(&v, true).state_space().a;
    let eig: Vec<_> = a.complex_eigenvalues().iter().copied().collect();
    // The least-damped oscillatory pair dominates the late free response.
    let slow = eig.iter().filter(|z| z.im > 0.1).max_by(|x, y| x.re.total_cmp(&y.re)).copied().unwrap();
    let mut p = straight_plant();
    let mut q = [0.0; N_DOF];
    q[dof::Y_C] = 0.01;
    p.set_state(&q, &[0.0; N_DOF]);
    let mut y = Vec::new();
    for _ in 0..30_000 {
        p.step();
        y.push(p.q()[dof::Y_C]);
    }
    // Peaks between 8 s and 30 s: period and logarithmic decrement.
    let peaks: Vec<(f64, f64)> = (8_001..29_999)
        .filter(|&k| y[k] > y[k - 1] && y[k] >= y[k + 1] && y[k] > 0.0)
        .map(|k| (k as f64 * 1e-3, y[k]))
        .collect();
    assert!(peaks.len() > 5, "{peaks:?}");
    let (t0, a0) = peaks[0];
    let (t1, a1) = *peaks.last().unwrap();
    let n = (peaks.len() - 1) as f64;
    let omega = 2.0 * std::f64::consts::PI * n / (t1 - t0);
    let sigma = (a1 / a0).ln() / (t1 - t0);
    println!("free decay: sigma {sigma:.4} 1/s, omega {omega:.4} rad/s; eigenvalue {:.4} ± {:.4}i", slow.re, slow.im);
    assert!((omega - slow.im).abs() < 0.01 * slow.im);
    assert!((sigma - slow.re).abs() < 0.03 * slow.re.abs());
}

/// With the bogies' lateral motion imposed (roll and yaw zero), the full model's car body obeys
/// the paper's equations (6)–(8) exactly (the paper omits the longitudinal secondary stiffness
/// and the yaw dampers, removed here).
#[test]
fn car_body_reduces_to_the_papers_equations() {
    let v = vehicle();
    let (m, jz, jx) = (v.car_body.mass_kg, v.car_body.yaw_inertia_kgm2, v.car_body.roll_inertia_kgm2);
    let k2y = 2.0 * v.secondary.lat_stiffness_per_spring_n_per_m;
    let c2y = v.secondary.lat_damping_per_bogie_ns_per_m;
    let k2z = 2.0 * v.secondary.vert_stiffness_per_spring_n_per_m;
    let c2z = 2.0 * v.secondary.vert_damping_per_damper_ns_per_m;
    let g = &v.geometry;
    let (l, h1, h2, b2, b3) = (
        g.half_bogie_distance_m,
        g.body_cg_above_secondary_spring_m,
        g.body_cg_above_secondary_lat_damper_m,
        g.secondary_spring_half_span_m,
        g.secondary_vert_damper_half_span_m,
    );
    let mut seed = 7u64;
    let mut r = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for _ in 0..200 {
        let (yc, phi, th) = (0.02 * r(), 0.002 * r(), 0.01 * r());
        let (dyc, dphi, dth) = (0.1 * r(), 0.01 * r(), 0.05 * r());
        let (yt1, yt2, dyt1, dyt2) = (0.02 * r(), 0.02 * r(), 0.1 * r(), 0.1 * r());
        let (u1, u2) = (5000.0 * r(), 5000.0 * r());
        let got = body_accel_with_imposed_bogies(
            &v,
            [yc, phi, th],
            [dyc, dphi, dth],
            [yt1, yt2],
            [dyt1, dyt2],
            [u1, u2],
            true,
        );
        // (6), (7), (8) of the paper, restored.
        let ydd = (u1 + u2 - 2.0 * k2y * (yc - h1 * th) + k2y * (yt1 + yt2) - 2.0 * c2y * (dyc - h2 * dth)
            + c2y * (dyt1 + dyt2))
            / m;
        let phidd = (u1 * l - u2 * l - 2.0 * k2y * l * l * phi + k2y * l * (yt1 - yt2) - 2.0 * c2y * l * l * dphi
            + c2y * l * (dyt1 - dyt2))
            / jz;
        let thdd = (-u1 * h2 - u2 * h2 + 2.0 * k2y * h1 * yc
            - 2.0 * (k2y * h1 * h1 + k2z * b2 * b2) * th
            - k2y * h1 * (yt1 + yt2)
            + 2.0 * c2y * h2 * dyc
            - 2.0 * (c2y * h2 * h2 + c2z * b3 * b3) * dth
            - c2y * h2 * (dyt1 + dyt2))
            / jx;
        for (g, w) in got.iter().zip([ydd, phidd, thdd]) {
            assert!((g - w).abs() <= 1e-9 * (1.0 + w.abs()), "{got:?} vs {:?}", [ydd, phidd, thdd]);
        }
    }
}

/// The generated alignment's Welch PSD matches the German low-interference formula: averaged
/// over each octave of the band, within 15 %.
#[test]
fn generated_track_has_the_german_spectrum() {
    let track = Track::generate(TrackKind::Random(GERMAN_LOW), 20_000.0, 42);
    let ds = track.alignment.spacing();
    let psd = welch(track.alignment.values(), ds, 1 << 13);
    let (wmin, wmax) = (2.0 * std::f64::consts::PI / 200.0, 2.0 * std::f64::consts::PI / 2.0);
    let mut lo = wmin;
    while lo * 2.0 <= wmax {
        let hi = lo * 2.0;
        let band: Vec<&(f64, f64)> = psd.iter().filter(|(w, _)| *w >= lo && *w < hi).collect();
        let est = band.iter().map(|(_, s)| s).sum::<f64>() / band.len() as f64;
        let want = band.iter().map(|(w, _)| GERMAN_LOW.alignment(*w)).sum::<f64>() / band.len() as f64;
        println!("octave {lo:.3}-{hi:.3} rad/m: Welch {est:.3e}, formula {want:.3e}, ratio {:.3}", est / want);
        assert!((est / want - 1.0).abs() < 0.15, "octave {lo}..{hi}: {est} vs {want}");
        lo = hi;
    }
}

#[test]
fn every_axle_sees_the_same_track_delayed() {
    let v = vehicle();
    let track = Track::generate(TrackKind::Random(GERMAN_LOW), 3_000.0, 3);
    let geo = LinearModel::new(&v, true).geometry;
    let speed = v.operation.speed_m_per_s;
    let mut at = [0.0; 20];
    let mut lead = [0.0; 20];
    for k in 0..200 {
        let t = 1.0 + k as f64 * 0.0137;
        track.inputs(speed * t, speed, &geo.axle_lag_m, &mut at);
        for j in 1..4 {
            let dt = geo.axle_lag_m[j] / speed;
            track.inputs(speed * (t - dt), speed, &geo.axle_lag_m, &mut lead);
            assert!((at[5 * j] - lead[0]).abs() < 1e-12, "axle {j}");
            assert!((at[5 * j + 3] - lead[3]).abs() < 1e-12, "axle {j} cross-level");
        }
    }
    assert_eq!(geo.axle_lag_m, [0.0, 2.5, 17.5, 20.0]);
}

#[test]
fn damper_loops_are_dissipative_and_grow_with_current() {
    let d = Damper::new(&vehicle().mr_damper);
    let mut last_energy = 0.0;
    let mut last_peak = 0.0;
    for i in [0.0, 0.5, 1.0, 1.5, 2.0] {
        let lp = sine_loop(&d, i, 0.01, 1.5, 1e-4);
        let e = loop_energy(&lp);
        let peak = lp.iter().map(|s| s.2.abs()).fold(0.0, f64::max);
        println!("current {i} A: dissipated {e:.1} J per cycle, peak force {peak:.0} N");
        assert!(e > 0.0, "not dissipative at {i} A");
        assert!(e > last_energy && peak > last_peak, "no growth with current at {i} A");
        last_energy = e;
        last_peak = peak;
    }
    // The bench table is monotone in velocity and current.
    let t = characterise(&d, &[0.0, 1.0, 2.0], &[0.02, 0.05, 0.1]);
    for w in t.windows(2) {
        if w[0].current_a == w[1].current_a {
            assert!(w[1].force_n > w[0].force_n);
        }
    }
    assert!(t[3].force_n > t[0].force_n && t[6].force_n > t[3].force_n);
}

#[test]
fn critical_speed_is_above_the_operating_speed() {
    let v = vehicle();
    let vc = critical_speed(&v, 10.0, 300.0).unwrap();
    println!("linear critical speed {:.0} km/h", vc * 3.6);
    assert!(vc > 1.5 * v.operation.speed_m_per_s);
    // With the bogie's published primary longitudinal stiffness the model hunts below 300 km/h
    // (docs/plant.md): the search sees it.
    let mut stiff = v.clone();
    stiff.primary.long_stiffness_n_per_m = 85e6;
    assert!(critical_speed(&stiff, 10.0, 300.0).unwrap() < v.operation.speed_m_per_s);
}

/// At 350 km/h on the German low-interference track, unbounded Kalker creep lets the vehicle's
/// hunting grow without bound (the NaN `rig sim --speed 350` reported); with the saturating
/// creep law and the flange the same run stays bounded. On perfect track at 400 km/h, started
/// near the flange, the saturating model settles on a limit cycle of constant amplitude.
#[test]
fn hunting_settles_on_a_bounded_limit_cycle() {
    let random = |v: Vehicle| {
        let mut v = v;
        v.operation.speed_m_per_s = 350.0 / 3.6;
        let mut p = Plant::new(PlantConfig::new(v, TrackKind::Random(GERMAN_LOW), 1, 20.0, LateralDampers::Passive));
        let mut worst: f64 = 0.0;
        for _ in 0..20_000 {
            p.step();
            let off = p.wheelset_contact().iter().fold(0.0_f64, |m, w| m.max(w.offset_m.abs()));
            worst = if off.is_finite() { worst.max(off) } else { f64::INFINITY };
            if worst > 1.0 {
                break;
            }
        }
        worst
    };
    // The model as it was: linear creep, no flange.
    let mut old = linear_creep_vehicle();
    old.wheel_rail.flange_clearance_m = 10.0;
    let linear = random(old);
    let sat = random(vehicle());
    println!("350 km/h, German low: largest wheelset offset, linear creep {linear:e} m, saturating {sat:e} m");
    assert!(linear > 1.0, "unbounded creep was expected to diverge: {linear}");
    let clearance = vehicle().wheel_rail.flange_clearance_m;
    assert!(sat.is_finite() && sat < clearance + 0.005, "{sat}");

    let mut v = vehicle();
    v.operation.speed_m_per_s = 400.0 / 3.6;
    let mut p = Plant::new(PlantConfig::new(v, TrackKind::Straight, 1, 10.0, LateralDampers::Passive));
    let mut q = [0.0; N_DOF];
    for j in 0..4 {
        q[dof::y_w(j)] = 0.008;
    }
    p.set_state(&q, &[0.0; N_DOF]);
    let mut amp = vec![0.0_f64; 8];
    for k in 0..8000 {
        p.step();
        let a = (0..4).map(|j| p.q()[dof::y_w(j)].abs()).fold(0.0, f64::max);
        amp[k / 1000] = amp[k / 1000].max(a);
    }
    println!("400 km/h, perfect track, per-second wheelset amplitude: {amp:?}");
    // On the flange, a little beyond the clearance (the rail's stiffness), and no longer growing.
    let last = amp[7];
    assert!(last > clearance && last < clearance + 0.003, "{amp:?}");
    assert!((amp[7] - amp[5]).abs() < 2e-4, "still growing: {amp:?}");
}

/// The run-down finds the speed where the limit cycle dies: above it a large disturbance keeps
/// the vehicle hunting, below it the motion decays — checked by separate runs from rest.
#[test]
fn run_down_brackets_the_nonlinear_critical_speed() {
    use plant_emulator::hunting::run_down;
    let v = vehicle();
    let rd = run_down(&v, 450.0 / 3.6, 200.0 / 3.6, 50.0 / 3.6, 6.0, 0.008, 3);
    let vc = rd.critical_speed_m_per_s.expect("a limit cycle at 450 km/h that dies on the way down");
    println!("nonlinear critical speed {:.1} km/h; points {:?}", vc * 3.6, rd.points);
    // Below the linear critical speed (the bistable range exists) ...
    let linear = critical_speed(&v, 10.0, 400.0).unwrap();
    assert!(vc < linear, "{vc} vs linear {linear}");
    // ... and consistent with the points: every point above vc (within the bisection's
    // resolution) hunted, every point below decayed.
    for p in &rd.points {
        if p.speed_m_per_s > vc + 1.0 {
            assert!(p.hunting(), "{p:?}");
        }
        if p.speed_m_per_s < vc - 1.0 {
            assert!(!p.hunting(), "{p:?}");
        }
    }
}
