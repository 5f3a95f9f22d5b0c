//! The control chain without the bus: emulator sensors → estimator → law → semi-active
//! realisation → MR dampers, 30 s at 300 km/h on German low-interference track, same seed for
//! every law. (The daemon over the bus, with supervision, is the next step; this checks the
//! pieces it will wire together.)
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use std::path::Path;

use dbc::TypedMessage;
use gains::GainFile;
use plant_emulator::comfort::rms;
use plant_emulator::damper::{Damper, characterise, table_csv};
use plant_emulator::sensors::SensorModel;
use plant_emulator::track::TrackKind;
use plant_emulator::{LateralDampers, Plant, PlantConfig, Vehicle};
use rig::daemon::estimate::{Estimator, EstimatorSettings, SensorSample};
use rig::daemon::laws::{Demand, Law};
use rig::daemon::semiactive::{CurrentLimits, DamperTable, Realiser};

fn run(law: Option<&Law>, table: &DamperTable, seconds: f64) -> f64 {
    let v = Vehicle::default_vehicle();
    let g = &v.geometry;
    let lateral = if law.is_some() { LateralDampers::SemiActive } else { LateralDampers::Passive };
    let mut plant = Plant::new(PlantConfig::new(v.clone(), TrackKind::parse("low").unwrap(), 9, seconds, lateral));
    let mut sensors = SensorModel::new(&v.sensors, g.secondary_spring_half_span_m, 1000.0, 9);
    let mut es = EstimatorSettings::new(
        g.secondary_spring_half_span_m,
        g.body_cg_above_secondary_lat_damper_m,
        g.half_bogie_distance_m,
    );
    // A comfort-weighted law needs its filter run on the measured accelerations (as the daemon does).
    es.comfort = law.and_then(Law::comfort_weighting);
    let mut est = Estimator::new(es);
    let limits = CurrentLimits { min_a: 0.0, max_a: 2.0, max_step_a: 0.2 };
    let mut real = [Realiser::new(limits, 0.6), Realiser::new(limits, 0.6)];
    let mut acc = Vec::new();
    for k in 0..(seconds * 1000.0) as usize {
        let (f, r, _) = sensors.frames(&plant);
        let (f, r) = (
            dbc::SensorFront::decode(&f.encode().unwrap()).unwrap(),
            dbc::SensorRear::decode(&r.encode().unwrap()).unwrap(),
        );
        let e = est.update(&SensorSample::from_frames(&f, &r));
        if let Some(law) = law {
            let currents = match law.demand(&e) {
                Demand::Current(c) => c,
                Demand::Force(force) => {
                    [0, 1].map(|i| real[i].realise(table, force[i], e.stroke_velocity_mps[i]).current_a)
                }
            };
            plant.set_currents(currents);
        }
        plant.step();
        if k >= 3000 {
            acc.push(plant.body_accelerations().lateral_mps2);
        }
    }
    rms(&acc)
}

#[test]
#[ignore = "study: 6 plant runs of 30 s (scripts/test.sh runs it: cargo test -- --ignored)"]
fn control_chain_reduces_body_acceleration() {
    let v = Vehicle::default_vehicle();
    let d = Damper::new(&v.mr_damper);
    let currents: Vec<f64> = (0..=8).map(|k| k as f64 * 0.25).collect();
    let table =
        DamperTable::from_csv(&table_csv(&characterise(&d, &currents, &[0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.3])))
            .unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let load = |n: &str| GainFile::load(&root.join("gains/default").join(n), None).unwrap();
    let h2 = v.geometry.body_cg_above_secondary_lat_damper_m;
    let laws = [
        ("passive C2y", None),
        ("MR at 0.6 A", Some(Law::Passive { current_a: 0.6 })),
        ("skyhook on-off", Some(Law::SkyhookOnOff { c_on: 60_000.0, c_off: 2_000.0, h2_m: h2 })),
        ("skyhook continuous", Some(Law::SkyhookContinuous { c_sky: 60_000.0, h2_m: h2 })),
        ("H-inf", Some(Law::from_gains(&load("hinf_yaw.toml"), &load("hinf_lateral.toml")).unwrap())),
        (
            "nonfragile H-inf",
            Some(Law::from_gains(&load("nonfragile_yaw.toml"), &load("nonfragile_lateral.toml")).unwrap()),
        ),
    ];
    let mut out = std::collections::BTreeMap::new();
    for (name, law) in &laws {
        let r = run(law.as_ref(), &table, 30.0);
        println!("{name:<20} car-body lateral acceleration r.m.s. {r:.4} m/s^2");
        out.insert(*name, r);
    }
    let passive = out["passive C2y"];
    // The MR damper at its fail-safe current is passive-equivalent (the calibration of
    // force_scale), and continuous skyhook through the whole chain beats the passive car.
    assert!(
        (out["MR at 0.6 A"] / passive - 1.0).abs() < 0.1,
        "MR at 0.6 A {} vs passive {passive}",
        out["MR at 0.6 A"]
    );
    let skyhook = out["skyhook continuous"];
    assert!(skyhook < 0.9 * passive, "skyhook {skyhook} vs passive {passive}");
    // Both H∞ laws, designed on the damper's minimum-current damping, beat the passive car.
    for name in ["H-inf", "nonfragile H-inf"] {
        assert!(out[name] < 0.97 * passive, "{name} {} vs passive {passive}", out[name]);
        // The ranking against continuous skyhook, printed (docs/study.md).
        println!("{name} against continuous skyhook: {:+.1} % r.m.s.", 100.0 * (out[name] / skyhook - 1.0));
    }
}
