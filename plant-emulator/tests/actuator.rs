//! The active actuator: its force loop against the first-order lag it claims, its force and
//! rate limits, the passive damper beside it, and its driver's timeout to zero force.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use dbc::e2e::E2eTx;
use dbc::{ActuatorCommand, ActuatorFeedback, Bus, CanFrame, MemBus, MemClock, RigMode, TimedFrame, TypedMessage};
use plant_emulator::emulator::{Clock, Emulator, EmulatorConfig};
use plant_emulator::track::TrackKind;
use plant_emulator::vehicle::ActuatorKind;
use plant_emulator::{LateralDampers, Plant, PlantConfig, Vehicle};

fn plant(kind: ActuatorKind) -> Plant {
    let mut v = Vehicle::default_vehicle();
    v.actuator.kind = kind;
    let lateral = LateralDampers::of_vehicle(&v);
    Plant::new(PlantConfig::new(v, TrackKind::Straight, 1, 2.0, lateral))
}

#[test]
fn a_small_step_follows_the_first_order_lag() {
    let mut p = plant(ActuatorKind::Active);
    let bw = p.config().vehicle.actuator.bandwidth_hz;
    p.set_forces([1000.0, -500.0]);
    for k in 1..=100 {
        p.step();
        let t = k as f64 / 1000.0;
        let expect = 1.0 - (-std::f64::consts::TAU * bw * t).exp();
        let f = p.actuator_forces_n();
        assert!((f[0] - 1000.0 * expect).abs() < 1e-6 * 1000.0, "t {t}: {f:?} vs {}", 1000.0 * expect);
        assert!((f[1] + 500.0 * expect).abs() < 1e-6 * 500.0, "t {t}: {f:?}");
    }
    // The force acts on the car body: a +y force on both actuators pushes the body to +y.
    assert!(p.q()[0] > 0.0 || p.qd()[0] > 0.0);
    assert!(p.actuator_saturated().iter().all(|s| !s));
}

#[test]
fn a_large_step_is_rate_limited_then_force_limited() {
    let mut p = plant(ActuatorKind::Active);
    let a = p.config().vehicle.actuator.clone();
    p.set_forces([5.0 * a.max_force_n, -5.0 * a.max_force_n]);
    // While the lag would ask more than the rate limit, the force ramps at exactly the limit.
    for k in 1..=20 {
        p.step();
        let f = p.actuator_forces_n();
        let ramp = a.max_force_rate_n_per_s * k as f64 / 1000.0;
        assert!((f[0] - ramp).abs() < 1e-6 * ramp, "tick {k}: {f:?} vs {ramp}");
        assert!((f[1] + ramp).abs() < 1e-6 * ramp, "tick {k}: {f:?}");
        assert_eq!(p.actuator_saturated(), [true, true]);
    }
    for _ in 0..500 {
        p.step();
    }
    let f = p.actuator_forces_n();
    assert!((f[0] - a.max_force_n).abs() < 1e-3 && (f[1] + a.max_force_n).abs() < 1e-3, "{f:?}");
}

#[test]
fn the_passive_damper_stays_beside_the_actuator_and_ideal_has_no_lag() {
    // Zero force command: the active car rides exactly like the passive one.
    let mut v = Vehicle::default_vehicle();
    let passive = PlantConfig::new(v.clone(), TrackKind::parse("low").unwrap(), 3, 1.0, LateralDampers::Passive);
    v.actuator.kind = ActuatorKind::Active;
    let active = PlantConfig::new(v, TrackKind::parse("low").unwrap(), 3, 1.0, LateralDampers::Active);
    let (mut p, mut a) = (Plant::new(passive), Plant::new(active));
    a.set_forces([0.0; 2]);
    for _ in 0..1000 {
        p.step();
        a.step();
    }
    assert_eq!(p.q(), a.q());
    // The ideal actuator applies its command at once, with no limit.
    let mut i = plant(ActuatorKind::Ideal);
    i.set_forces([50_000.0, f64::NAN]);
    i.step();
    assert_eq!(i.actuator_forces_n(), [50_000.0, 0.0], "a non-finite command is no force");
}

fn frame(tx: &mut E2eTx, f: [f64; 2]) -> TimedFrame {
    let frame =
        tx.encode(&ActuatorCommand { rig_mode: RigMode::Active, force_front_n: f[0], force_rear_n: f[1] }).unwrap();
    TimedFrame { frame, t_ns: dbc::monotonic_ns() }
}

#[tokio::test]
async fn the_driver_takes_force_commands_and_goes_to_zero_force_when_they_stop() {
    let mut v = Vehicle::default_vehicle();
    v.actuator.kind = ActuatorKind::Active;
    let timeout_ticks = (v.actuator.command_timeout_s * 1000.0).round() as u64;
    let plant = PlantConfig::new(v, TrackKind::Straight, 1, 1.0, LateralDampers::Active);
    let mut emu = Emulator::new(EmulatorConfig::new(plant, Clock::Lockstep));
    let mut tx = E2eTx::for_message::<ActuatorCommand>();
    // A current command is not the actuator's frame.
    let mut dtx = E2eTx::for_message::<dbc::DamperCommand>();
    let d = dtx
        .encode(&dbc::DamperCommand { rig_mode: RigMode::Active, current_front_a: 1.0, current_rear_a: 1.0 })
        .unwrap();
    assert!(!emu.offer(&TimedFrame { frame: d, t_ns: dbc::monotonic_ns() }));
    for _ in 0..300 {
        assert!(emu.offer(&frame(&mut tx, [2000.0, -2000.0])));
        emu.advance().unwrap();
    }
    let f = emu.plant().actuator_forces_n();
    assert!((f[0] - 2000.0).abs() < 1.0 && (f[1] + 2000.0).abs() < 1.0, "{f:?}");
    // Silence: the last command holds for the timeout, then zero force.
    for k in 0..300u64 {
        emu.advance().unwrap();
        if k < timeout_ticks {
            assert_eq!(emu.summary().failsafe_ticks, 0, "tick {k}");
        }
    }
    assert_eq!(emu.summary().failsafe_ticks, 300 - timeout_ticks);
    let f = emu.plant().actuator_forces_n();
    assert!(f[0].abs() < 1.0 && f[1].abs() < 1.0, "{f:?}");
    // The feedback frame is the actuator's, and says fail-safe.
    let mut out = Vec::new();
    emu.tick_frames(&mut out).unwrap();
    let fb = out.iter().find(|f| f.id() == ActuatorFeedback::ID).map(|f| ActuatorFeedback::decode(f).unwrap());
    let fb = fb.expect("feedback at a tick divisible by 10");
    assert!(fb.actuator_failsafe_front && fb.actuator_failsafe_rear);
    assert!(fb.measured_force_front_n.abs() <= 1.0);
}

#[tokio::test]
async fn an_active_vehicle_on_the_bus_answers_to_actuator_commands_only() {
    let mut v = Vehicle::default_vehicle();
    v.actuator.kind = ActuatorKind::Active;
    let plant = PlantConfig::new(v, TrackKind::parse("low").unwrap(), 2, 0.3, LateralDampers::Active);
    let mut cfg = EmulatorConfig::new(plant, Clock::Lockstep);
    cfg.lockstep_wait = std::time::Duration::from_millis(200);
    let mut emu_bus = MemBus::new(1 << 12, MemClock::Monotonic);
    let mut ctl = emu_bus.join();
    let task = tokio::spawn(async move {
        let mut tx = E2eTx::for_message::<ActuatorCommand>();
        let mut feedback = 0;
        while let Ok(tf) = ctl.recv().await {
            if tf.frame.id() == dbc::SensorRear::ID {
                ctl.send(&frame(&mut tx, [500.0, 500.0]).frame).await.unwrap();
            } else if tf.frame.id() == ActuatorFeedback::ID {
                feedback += 1;
            } else if tf.frame.id() == dbc::DamperFeedback::ID || tf.frame.is_empty() {
                break;
            }
        }
        feedback
    });
    let mut emu = Emulator::new(cfg);
    let s = emu.run(&mut emu_bus, std::future::pending()).await.unwrap();
    emu_bus.send(&CanFrame::new(dbc::CanId::standard_const(0x7FF), &[]).unwrap()).await.unwrap();
    assert_eq!((s.ticks, s.commands_ok, s.commands_missed, s.failsafe_ticks), (300, 300, 0, 0));
    assert_eq!(task.await.unwrap(), 30, "one ActuatorFeedback per 10 ticks, no DamperFeedback");
}
