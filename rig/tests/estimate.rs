//! The estimator against the plant emulator's true states: 30 s at 300 km/h on German
//! low-interference track, sensors with noise, bias and DBC quantisation.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use dbc::TypedMessage;
use plant_emulator::sensors::SensorModel;
use plant_emulator::track::TrackKind;
use plant_emulator::{LateralDampers, Plant, PlantConfig, Vehicle};
use rig::daemon::estimate::{Estimator, EstimatorSettings, SensorSample};

#[test]
fn estimates_track_the_true_design_states() {
    let v = Vehicle::default_vehicle();
    let g = &v.geometry;
    let mut est = Estimator::new(EstimatorSettings::new(
        g.secondary_spring_half_span_m,
        g.body_cg_above_secondary_lat_damper_m,
        g.half_bogie_distance_m,
    ));
    let mut sensors = SensorModel::new(&v.sensors, g.secondary_spring_half_span_m, 1000.0, 3);
    let mut plant =
        Plant::new(PlantConfig::new(v.clone(), TrackKind::parse("low").unwrap(), 3, 30.0, LateralDampers::Passive));
    let names = ["ydot_Yc", "dy_Y", "ydot_c", "dy_L", "thetadot_c", "theta_c", "v_stroke_front", "v_stroke_rear"];
    let (mut err2, mut true2) = ([0.0f64; 8], [0.0f64; 8]);
    for k in 0..30_000 {
        plant.step();
        // Through the codec, as on the bus: quantised.
        let (f, r, _) = sensors.frames(&plant);
        let (f, r) = (
            dbc::SensorFront::decode(&f.encode().unwrap()).unwrap(),
            dbc::SensorRear::decode(&r.encode().unwrap()).unwrap(),
        );
        let e = est.update(&SensorSample::from_frames(&f, &r));
        if k < 10_000 {
            continue; // let the slow filters settle (bias estimates, τ = 20 s is the slowest)
        }
        let (xy, xl) = plant.design_states();
        let st = plant.damper_strokes();
        let truth = [xy[0], xy[1], xl[0], xl[1], xl[2], xl[3], st[0].1, st[1].1];
        let got = [
            e.x_y[0],
            e.x_y[1],
            e.x_l[0],
            e.x_l[1],
            e.x_l[2],
            e.x_l[3],
            e.stroke_velocity_mps[0],
            e.stroke_velocity_mps[1],
        ];
        for i in 0..8 {
            err2[i] += (got[i] - truth[i]).powi(2);
            true2[i] += truth[i].powi(2);
        }
    }
    for i in 0..8 {
        let rel = (err2[i] / true2[i]).sqrt();
        println!(
            "{:<11} r.m.s. error {:.3e}, r.m.s. true {:.3e}, relative {:.1} %",
            names[i],
            (err2[i] / 20_000.0).sqrt(),
            (true2[i] / 20_000.0).sqrt(),
            100.0 * rel
        );
        assert!(rel < 0.2, "{}: relative r.m.s. error {rel}", names[i]);
    }
}
