//! Set-ups shared by the plant's integration tests.
#![allow(dead_code)] // each test file uses what it needs

use nalgebra::DVector;
use plant_emulator::model::{LinearModel, N_DOF, N_STATE, dof};
use plant_emulator::plant::Plant;
use plant_emulator::{Integrator, LateralDampers, PlantConfig, Vehicle};

/// The vehicle with unbounded linear Kalker creep: the full model is then linear below the yaw
/// dampers' blow-off and inside the flange clearance, and must equal the linear model there.
pub fn linear_creep_vehicle() -> Vehicle {
    let mut v = Vehicle::default_vehicle();
    v.wheel_rail.creep_law = plant_emulator::wheel_rail::CreepLaw::Linear;
    v
}

/// Free decay of the linear-creep vehicle on straight track from a small displacement (small
/// enough that the yaw dampers stay below blow-off, so the full model is linear): the
/// displacement and the exact state e^{At}·x0 after `t_s`, the yaw-damper pistons starting at
/// their springs' rest (no force).
pub fn linear_free_decay(t_s: f64) -> ([f64; N_DOF], DVector<f64>) {
    let lin = LinearModel::new(&linear_creep_vehicle(), true);
    let a = lin.state_space().a;
    let mut q = [0.0; N_DOF];
    q[dof::Y_C] = 1e-3;
    q[dof::PSI_C] = 1e-5;
    q[dof::y_w(0)] = 2e-5;
    q[dof::psi_t(1)] = 5e-6;
    let mut x0 = DVector::zeros(N_STATE);
    for (i, v) in q.iter().enumerate() {
        x0[i] = *v;
    }
    for i in 0..2 {
        x0[2 * N_DOF + i] = lin.yaw_damper.column(i).dot(&x0.rows(0, N_DOF));
    }
    (q, (&a * t_s).exp() * &x0)
}

/// The largest deviation of a plant's (q, q̇) from `exact` after `ticks` periods from `q`, and
/// the exact state's largest entry, for a passive plant on straight track.
pub fn decay_error(integrator: Integrator, q: &[f64; N_DOF], exact: &DVector<f64>, ticks: usize) -> (f64, f64) {
    let mut cfg = PlantConfig::new(
        linear_creep_vehicle(),
        plant_emulator::track::TrackKind::Straight,
        1,
        5.0,
        LateralDampers::Passive,
    );
    cfg.integrator = integrator;
    let mut p = Plant::new(cfg);
    p.set_state(q, &[0.0; N_DOF]);
    for _ in 0..ticks {
        p.step();
    }
    let got: Vec<f64> = p.q().iter().chain(p.qd()).copied().collect();
    let err = got.iter().zip(exact.iter()).map(|(g, e)| (g - e).abs()).fold(0.0, f64::max);
    (err, exact.amax())
}
