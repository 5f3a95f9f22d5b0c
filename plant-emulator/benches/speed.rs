//! `cargo bench -p plant-emulator`: simulated seconds per wall second in lockstep, median of five
//! runs of 5 simulated seconds each: the plant alone (passive and semi-active dampers) with the
//! default exponential integrator (ETDRK4), with RK4 at 4 sub-steps (the integrator before it)
//! and with ETD2RK (`etd2`, second order: docs/plant.md), side by side in one run, and the
//! emulator with codec, E2E and the in-process bus against a minimal controller task.
#![allow(clippy::unwrap_used, clippy::expect_used)] // benchmark code

use std::time::Instant;

use dbc::e2e::E2eTx;
use dbc::{Bus, CanFrame, DamperCommand, MemBus, MemClock, RigMode, SensorRear, TypedMessage};
use plant_emulator::emulator::{Clock, Emulator, EmulatorConfig};
use plant_emulator::track::TrackKind;
use plant_emulator::{Integrator, LateralDampers, Plant, PlantConfig, Vehicle};

const SIM_S: f64 = 5.0;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn cfg(lateral: LateralDampers) -> PlantConfig {
    PlantConfig::new(Vehicle::default_vehicle(), TrackKind::parse("low").unwrap(), 1, SIM_S, lateral)
}

fn main() {
    for (name, lateral, integrator) in [
        ("plant alone, passive dampers", LateralDampers::Passive, None),
        ("plant alone, passive dampers, rk4:4", LateralDampers::Passive, Some(Integrator::Rk4 { substeps: 4 })),
        ("plant alone, MR dampers", LateralDampers::SemiActive, None),
        ("plant alone, MR dampers, rk4:4", LateralDampers::SemiActive, Some(Integrator::Rk4 { substeps: 4 })),
        ("plant alone, passive dampers, etd2", LateralDampers::Passive, Some(Integrator::Etd2 { substeps: 1 })),
        ("plant alone, MR dampers, etd2", LateralDampers::SemiActive, Some(Integrator::Etd2 { substeps: 1 })),
    ] {
        let r = median(
            (0..5)
                .map(|_| {
                    let mut c = cfg(lateral);
                    if let Some(i) = integrator {
                        c.integrator = i;
                    }
                    let mut p = Plant::new(c);
                    let t0 = Instant::now();
                    for _ in 0..(SIM_S * 1000.0) as usize {
                        p.step();
                    }
                    SIM_S / t0.elapsed().as_secs_f64()
                })
                .collect(),
        );
        println!("{name:<52} {r:>7.1} simulated s per wall s");
    }
    // One thread: the two tasks hand frames over without cross-thread wake-ups, as `rig sim` will.
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    let r = median(
        (0..5)
            .map(|_| {
                rt.block_on(async {
                    let mut emu_bus = MemBus::new(1 << 12, MemClock::Monotonic);
                    let mut ctl = emu_bus.join();
                    let ctl = tokio::spawn(async move {
                        let mut tx = E2eTx::for_message::<DamperCommand>();
                        while let Ok(tf) = ctl.recv().await {
                            if tf.frame.is_empty() {
                                break;
                            }
                            if tf.frame.id() == SensorRear::ID {
                                let c = DamperCommand {
                                    rig_mode: RigMode::Active,
                                    current_front_a: 0.8,
                                    current_rear_a: 0.8,
                                };
                                ctl.send(&tx.encode(&c).unwrap()).await.unwrap();
                            }
                        }
                    });
                    let mut emu = Emulator::new(EmulatorConfig::new(cfg(LateralDampers::SemiActive), Clock::Lockstep));
                    let t0 = Instant::now();
                    emu.run(&mut emu_bus, std::future::pending()).await.unwrap();
                    let wall = t0.elapsed().as_secs_f64();
                    emu_bus.send(&CanFrame::new(dbc::CanId::standard_const(0x7FF), &[]).unwrap()).await.unwrap();
                    ctl.await.unwrap();
                    SIM_S / wall
                })
            })
            .collect(),
    );
    println!("{:<52} {r:>7.1} simulated s per wall s", "emulator + codec + in-process bus (lockstep)");
}
