//! The emulator process over the in-process bus: deterministic lockstep, the damper drivers'
//! E2E checks and fail-safe, and a CLI that refuses bad input before sending anything.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use dbc::e2e::E2eTx;
use dbc::{Bus, CanFrame, DamperCommand, DamperFeedback, MemBus, MemClock, RigMode, SensorFront, TypedMessage};
use plant_emulator::emulator::{Clock, Emulator, EmulatorConfig};
use plant_emulator::track::TrackKind;
use plant_emulator::{LateralDampers, PlantConfig, Vehicle};

fn config(seed: u64, seconds: f64) -> EmulatorConfig {
    let plant = PlantConfig::new(
        Vehicle::default_vehicle(),
        TrackKind::parse("low").unwrap(),
        seed,
        seconds,
        LateralDampers::SemiActive,
    );
    EmulatorConfig::new(plant, Clock::Lockstep)
}

/// A stand-in controller: answers every SensorFront/SensorRear pair with a command whose
/// currents follow the measured body acceleration, so the loop is closed and nontrivial.
async fn controller(mut bus: MemBus, corrupt_every: Option<u64>) -> Vec<CanFrame> {
    let mut tx = E2eTx::for_message::<DamperCommand>();
    let mut seen = Vec::new();
    let mut pending_front = None;
    let mut n = 0u64;
    loop {
        let Ok(tf) = bus.recv().await else { break };
        seen.push(tf.frame);
        if tf.frame.id() == SensorFront::ID {
            pending_front = SensorFront::decode(&tf.frame).ok();
        } else if tf.frame.id() == dbc::SensorRear::ID
            && let Some(front) = pending_front.take()
        {
            let i = (0.8 + 2.0 * front.body_accel_front_mps2).clamp(0.0, 2.0);
            let mut cmd = tx
                .encode(&DamperCommand { rig_mode: RigMode::Active, current_front_a: i, current_rear_a: 2.0 - i })
                .unwrap();
            n += 1;
            if corrupt_every.is_some_and(|k| n.is_multiple_of(k)) {
                cmd.data_mut()[2] ^= 0x01;
            }
            bus.send(&cmd).await.unwrap();
        } else if tf.frame.is_empty() {
            break;
        }
    }
    seen
}

async fn run_once(
    seed: u64,
    ticks: u64,
    corrupt_every: Option<u64>,
) -> (Vec<CanFrame>, plant_emulator::emulator::Summary, [f64; 4]) {
    let mut emu_bus = MemBus::new(1 << 14, MemClock::Monotonic);
    let ctl_bus = emu_bus.join();
    let ctl = tokio::spawn(controller(ctl_bus, corrupt_every));
    let mut cfg = config(seed, ticks as f64 / 1000.0);
    cfg.ticks = ticks;
    let mut emu = Emulator::new(cfg);
    let summary = emu.run(&mut emu_bus, std::future::pending()).await.unwrap();
    emu_bus.send(&CanFrame::new(dbc::CanId::standard_const(0x7FF), &[]).unwrap()).await.unwrap();
    let frames = ctl.await.unwrap();
    let (_, xl) = emu.plant().design_states();
    (frames, summary, xl)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn same_seed_gives_identical_frames_in_lockstep() {
    let (a, sa, xa) = run_once(5, 2000, None).await;
    let (b, _, xb) = run_once(5, 2000, None).await;
    assert_eq!(sa.ticks, 2000);
    assert_eq!(sa.commands_ok, 2000);
    assert_eq!(sa.commands_missed, 0);
    assert_eq!(a.len(), b.len());
    assert!(a == b, "frames differ between two runs with the same seed");
    assert_eq!(xa, xb);
    // Another seed is another track.
    let (c, _, _) = run_once(6, 2000, None).await;
    assert!(a != c);
    // 2 sensor frames per tick, feedback every 10, status every 100.
    assert_eq!(a.len(), 2000 * 2 + 200 + 20 + 1, "plus the end marker");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn corrupted_commands_are_rejected_and_dampers_fall_back_to_failsafe() {
    // Every command corrupted: the drivers never see a valid one and stay in fail-safe.
    let (frames, s, _) = run_once(1, 500, Some(1)).await;
    assert_eq!(s.commands_ok, 0);
    assert_eq!(s.commands_rejected, 500);
    assert_eq!(s.failsafe_ticks, 500);
    let fb: Vec<DamperFeedback> =
        frames.iter().filter(|f| f.id() == DamperFeedback::ID).map(|f| DamperFeedback::decode(f).unwrap()).collect();
    assert!(fb.iter().all(|f| f.damper_failsafe_front && f.damper_failsafe_rear));
    assert!(fb.iter().skip(2).all(|f| (f.measured_current_front_a - 0.6).abs() < 0.002), "{:?}", fb.last());
    // One in four corrupted: rejected and counted; the drivers keep the last valid command.
    let (_, s, _) = run_once(1, 1000, Some(4)).await;
    assert_eq!((s.commands_ok, s.commands_rejected), (750, 250));
    // Fail-safe only until the first valid command arrives (tick 0 has none yet).
    assert!(s.failsafe_ticks <= 1, "{s:?}");
}

#[tokio::test]
async fn silence_drives_the_dampers_to_failsafe_after_the_timeout() {
    let mut bus = MemBus::new(1 << 12, MemClock::Monotonic);
    let _listener = bus.join();
    let mut cfg = config(1, 0.2);
    cfg.lockstep_wait = std::time::Duration::from_millis(1);
    let mut emu = Emulator::new(cfg);
    let s = emu.run(&mut bus, std::future::pending()).await.unwrap();
    assert_eq!(s.ticks, 200);
    assert_eq!(s.commands_missed, 200);
    assert_eq!(s.failsafe_ticks, 200);
    let i = emu.plant().damper_currents_a();
    assert!((i[0] - 0.6).abs() < 1e-3, "{i:?}");
}

#[test]
fn cli_refuses_bad_input_before_sending() {
    let exe = env!("CARGO_BIN_EXE_plant-emulator");
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let vehicle = root.join("plant-emulator/vehicles/default.toml");
    let dir = std::env::temp_dir().join(format!("railrig-pe-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, std::fs::read_to_string(&vehicle).unwrap().replace("mass_kg = 2400.0", "mass_kg = -2400.0"))
        .unwrap();
    let cases: [(&[&str], &str); 4] = [
        (&["run", "--bus", "mem:x", "--vehicle", bad.to_str().unwrap()], "wheelset.mass_kg"),
        (
            &["run", "--bus", "mem:x", "--vehicle", vehicle.to_str().unwrap(), "--track", "cobblestones"],
            "unknown track",
        ),
        (&["run", "--bus", "vcan0", "--vehicle", vehicle.to_str().unwrap()], "bad bus spec"),
        (&["run", "--bus", "mem:x", "--vehicle", vehicle.to_str().unwrap(), "--duration=-1"], "duration"),
    ];
    for (args, want) in cases {
        let out = std::process::Command::new(exe).args(args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?}");
        assert!(err.contains(want), "{args:?}: {err}");
    }
}

#[test]
fn sigterm_ends_a_run_with_a_summary_line() {
    let exe = env!("CARGO_BIN_EXE_plant-emulator");
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let child = std::process::Command::new(exe)
        .args(["run", "--bus", "mem:alone", "--clock", "realtime", "--duration", "600", "--vehicle"])
        .arg(root.join("plant-emulator/vehicles/default.toml"))
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    // SAFETY: signalling our own child process.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let out = child.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(text.contains("plant-emulator: ") && text.contains("interrupted"), "{text}");
}

/// `PlantConfig::sensor_seed`: unset, the sensors follow the track seed; set to it, nothing
/// changes; set to another seed, the same vehicle on the same track is measured through other
/// noise (no feedback here, so the motion itself is identical).
#[test]
fn sensor_seed_changes_the_noise_alone() {
    let run = |sensor_seed: Option<u64>| {
        let mut cfg = config(5, 1.0);
        cfg.plant.sensor_seed = sensor_seed;
        let mut emu = Emulator::new(cfg);
        let (mut frames, mut out) = (Vec::new(), Vec::new());
        for _ in 0..300 {
            emu.tick_frames(&mut out).unwrap();
            frames.extend(out.iter().filter(|f| f.id() == SensorFront::ID).map(|f| f.data().to_vec()));
            emu.advance().unwrap();
        }
        let (xy, xl) = emu.plant().design_states();
        (frames, xy, xl)
    };
    let (default, xy0, xl0) = run(None);
    let (same, xy1, xl1) = run(Some(5));
    let (other, xy2, xl2) = run(Some(8));
    assert_eq!(default.len(), 300);
    assert!(default == same, "sensor_seed = the track seed must change nothing");
    let differing = default.iter().zip(&other).filter(|(a, b)| a != b).count();
    assert!(differing > 250, "another sensor seed changed only {differing} of 300 front sensor frames");
    assert_eq!((xy0, xl0), (xy1, xl1));
    assert_eq!((xy0, xl0), (xy2, xl2), "the sensor seed moved the vehicle");
}
