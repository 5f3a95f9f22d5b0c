//! The design-model plant (`rig sim --plant design-models`) against the gains crate's design
//! models: the same matrices from two independent derivations, and the plant's car body moving
//! as those matrices say under a force, with its bogies' motion as the disturbance.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use gains::model::{DesignModel, Subsystem, Weights};
use gains::params::{DesignParams, Setting};
use plant_emulator::design_body::DesignBody;
use plant_emulator::track::TrackKind;
use plant_emulator::vehicle::ActuatorKind;
use plant_emulator::{BodyModel, LateralDampers, Plant, PlantConfig, Vehicle};

fn models() -> (DesignModel, DesignModel) {
    let p =
        DesignParams::from_vehicle_toml_for(plant_emulator::vehicle::DEFAULT_VEHICLE_TOML, Setting::Active).unwrap();
    (
        DesignModel::new(Subsystem::Yaw, &p, Weights::default()),
        DesignModel::new(Subsystem::Lateral, &p, Weights::default()),
    )
}

#[test]
fn the_plant_builds_the_matrices_the_gains_crate_designs_on() {
    let d = DesignBody::new(&Vehicle::default_vehicle());
    let (y, l) = models();
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1.0);
    for i in 0..2 {
        for j in 0..2 {
            assert!(close(d.a_yaw[i][j], y.A[(i, j)]), "A_Y[{i}][{j}]");
        }
        assert!(close(d.b_yaw[i], y.B[(i, 0)]) && close(d.b1_yaw[i], y.B1[(i, 0)]), "B_Y row {i}");
    }
    for i in 0..4 {
        for j in 0..4 {
            assert!(close(d.a_lat[i][j], l.A[(i, j)]), "A_L[{i}][{j}]: {} vs {}", d.a_lat[i][j], l.A[(i, j)]);
        }
        assert!(close(d.b_lat[i], l.B[(i, 0)]) && close(d.b1_lat[i], l.B1[(i, 0)]), "B_L row {i}");
    }
}

#[test]
fn the_design_body_moves_as_the_models_say_with_the_bogies_as_disturbance() {
    let mut v = Vehicle::default_vehicle();
    v.actuator.kind = ActuatorKind::Ideal;
    let mut cfg = PlantConfig::new(v.clone(), TrackKind::parse("low").unwrap(), 2, 3.0, LateralDampers::Ideal);
    cfg.body = BodyModel::DesignModels;
    let mut p = Plant::new(cfg);
    let (y, l) = models();
    let u = [1500.0, -400.0];
    p.set_forces(u);
    let mut worst: f64 = 0.0;
    for _ in 0..2000 {
        p.step();
        // ÿc, l·ψ̈c and θ̈c from the plant against A x + B u + B1 w of the gains crate's models.
        let (xy, xl) = p.design_states();
        let (wy, wl) = p.design_disturbances();
        let dy = &y.A * nalgebra::DVector::from_row_slice(&xy) + &y.B * (0.5 * (u[0] - u[1])) + &y.B1 * wy;
        let dl = &l.A * nalgebra::DVector::from_row_slice(&xl) + &l.B * (0.5 * (u[0] + u[1])) + &l.B1 * wl;
        let a = p.body_accelerations();
        let lm = v.geometry.half_bogie_distance_m;
        for (got, want) in [(a.lateral_mps2, dl[0]), (lm * a.yaw_radps2, dy[0]), (a.roll_radps2, dl[2])] {
            worst = worst.max((got - want).abs() / want.abs().max(1e-3));
        }
    }
    assert!(worst < 1e-9, "relative mismatch {worst:e}");
    // The bogies ride as in the passive 17-DOF vehicle: the force on the design body does not reach them.
    // Integrated as the design-model plant is (RK4, which that body runs), so equal to 1e-12.
    let mut passive_cfg = PlantConfig::new(v, TrackKind::parse("low").unwrap(), 2, 3.0, LateralDampers::Passive);
    passive_cfg.integrator = p.config().effective_integrator();
    let mut passive = Plant::new(passive_cfg);
    for _ in 0..2000 {
        passive.step();
    }
    let yt = plant_emulator::model::dof::y_t(0);
    assert!((passive.q()[yt] - p.q()[yt]).abs() < 1e-12, "{} vs {}", passive.q()[yt], p.q()[yt]);
}
