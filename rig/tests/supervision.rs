//! Supervision: every fail-safe trigger reaches fail-safe within its stated number of cycles,
//! the daemon commands the passive-equivalent current meanwhile, and recovers after
//! `recovery_cycles` valid cycles. Faults are injected into the emulator's real frames.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

mod common;

use std::time::Duration;

use dbc::{CanFrame, MemBus, MemClock, RigMode, SensorFront, TimedFrame, TypedMessage};
use plant_emulator::emulator::{Clock, Emulator, EmulatorConfig};
use plant_emulator::track::TrackKind;
use plant_emulator::{LateralDampers, PlantConfig, Vehicle};
use rig::daemon::config::DaemonConfig;
use rig::daemon::core::{Controller, CoreSettings, CycleOutput};
use rig::daemon::laws::Law;
use rig::daemon::state::fault;

const WARMUP: i64 = 200;
const RECOVERY: u64 = 200;

fn cfg(edits: &[(&str, toml::Value)]) -> DaemonConfig {
    let mut e = vec![
        ("supervision.warmup_cycles", toml::Value::from(WARMUP)),
        ("supervision.recovery_cycles", toml::Value::from(RECOVERY as i64)),
        ("supervision.sensor_timeout_cycles", toml::Value::from(3)),
    ];
    e.extend_from_slice(edits);
    common::config("nonfragile_hinf", &e)
}

fn emulator(seconds: f64) -> Emulator {
    let v = Vehicle::default_vehicle();
    let plant = PlantConfig::new(v, TrackKind::parse("low").unwrap(), 5, seconds, LateralDampers::SemiActive);
    Emulator::new(EmulatorConfig::new(plant, Clock::Lockstep))
}

/// One cycle as the daemon reported it.
#[derive(Debug, Clone, Copy)]
struct Seen {
    tick: u64,
    mode: RigMode,
    faults: u16,
    currents: [f64; 2],
}

/// Emulator and core driven tick by tick (the runtime's job done by hand, deterministically).
/// `mutate` edits the tick's frames before the daemon sees them; after `sensor_timeout_cycles`
/// silent ticks the driver runs a timeout cycle, as the runtime's timer does.
fn drive(core: &mut Controller, ticks: u64, mut mutate: impl FnMut(u64, &mut Vec<TimedFrame>)) -> Vec<Seen> {
    let mut emu = emulator(ticks as f64 / 1000.0 + 1.0);
    let mut frames: Vec<CanFrame> = Vec::new();
    let mut seen = Vec::new();
    let mut silent = 0;
    for tick in 0..ticks {
        emu.tick_frames(&mut frames).unwrap();
        let t = tick * 1_000_000;
        let mut list: Vec<TimedFrame> = frames.iter().map(|&frame| TimedFrame { t_ns: t, frame }).collect();
        mutate(tick, &mut list);
        let mut any = false;
        for tf in &list {
            if core.offer(tf) {
                let out = core.run_cycle(t);
                any = true;
                report(core, out, &mut emu, tick, t, &mut seen);
            }
        }
        silent = if any { 0 } else { silent + 1 };
        if silent >= 3 {
            let out = core.timeout_cycle(t);
            report(core, out, &mut emu, tick, t, &mut seen);
            silent = 0;
        }
        emu.advance().unwrap();
    }
    seen
}

fn report(core: &mut Controller, out: CycleOutput, emu: &mut Emulator, tick: u64, t: u64, seen: &mut Vec<Seen>) {
    let cmd = out.command.unwrap();
    let st = core.after_send(t + 10_000).state;
    assert!(emu.offer(&TimedFrame { t_ns: t, frame: cmd }));
    let d = dbc::DamperCommand::decode(&cmd).unwrap();
    assert_eq!(d.rig_mode as u8, st.mode);
    seen.push(Seen {
        tick,
        mode: RigMode::from_raw(i64::from(st.mode)).unwrap(),
        faults: st.faults,
        currents: [d.current_front_a, d.current_rear_a],
    });
}

/// First tick at or after `from` in `mode`.
fn first(seen: &[Seen], from: u64, mode: RigMode) -> Option<Seen> {
    seen.iter().find(|s| s.tick >= from && s.mode == mode).copied()
}

/// Checks fail-safe between `start` and `stop`: reached within `within` cycles of `start`
/// (with `cause` among the faults), passive current while in it, and recovery exactly
/// `RECOVERY` valid cycles after `stop`.
fn check(seen: &[Seen], name: &str, start: u64, stop: u64, within: u64, cause: u16) {
    // The first clean cycle (tick 0) counts toward the warm-up.
    assert_eq!(
        first(seen, 0, RigMode::Active).map(|s| s.tick),
        Some(WARMUP as u64 - 1),
        "{name}: active after warm-up"
    );
    let fs = first(seen, start, RigMode::FailSafe).unwrap_or_else(|| panic!("{name}: never fail-safe"));
    let cycles = fs.tick - start + 1;
    println!("{name}: fail-safe {cycles} cycle(s) after the fault began (cause bits {:#06x})", fs.faults);
    assert!(cycles <= within, "{name}: fail-safe after {cycles} cycles, stated {within}");
    assert!(fs.faults & cause != 0, "{name}: cause {:#x} not in {:#x}", cause, fs.faults);
    assert!(seen.iter().filter(|s| s.tick < start).all(|s| s.mode != RigMode::FailSafe), "{name}: early fail-safe");
    for s in seen.iter().filter(|s| s.mode == RigMode::FailSafe) {
        assert_eq!(s.currents, [0.6, 0.6], "{name}: fail-safe current at tick {}", s.tick);
    }
    let back = first(seen, stop, RigMode::Active).unwrap_or_else(|| panic!("{name}: no recovery"));
    let after = back.tick - stop;
    println!("{name}: active again {after} cycles after the fault ended");
    assert!(seen.iter().filter(|s| s.tick >= fs.tick && s.tick < back.tick).all(|s| s.mode == RigMode::FailSafe));
    assert!((RECOVERY - 1..=RECOVERY + 1).contains(&after), "{name}: recovered after {after}");
}

fn front(list: &mut [TimedFrame]) -> Option<&mut TimedFrame> {
    list.iter_mut().find(|f| f.frame.id() == SensorFront::ID)
}

#[test]
fn corrupt_crc_goes_failsafe_on_the_third_bad_cycle_and_recovers() {
    let c = cfg(&[]);
    let mut core = rig::daemon::controller(&c).unwrap();
    let seen = drive(&mut core, 1200, |tick, list| {
        if (500..600).contains(&tick)
            && let Some(f) = front(list)
        {
            let mut d = *f.frame.padded();
            d[5] ^= 0x10;
            f.frame = CanFrame::from_padded(f.frame.id(), 8, d).unwrap();
        }
    });
    check(&seen, "corrupt CRC", 500, 600, 3, fault::E2E);
    assert_eq!(core.counters().e2e_errors, 100);
}

#[test]
fn a_single_bad_frame_is_held_over_not_failsafe() {
    let c = cfg(&[]);
    let mut core = rig::daemon::controller(&c).unwrap();
    let seen = drive(&mut core, 800, |tick, list| {
        if (tick == 500 || tick == 600)
            && let Some(f) = front(list)
        {
            let mut d = *f.frame.padded();
            d[0] ^= 0xFF;
            f.frame = CanFrame::from_padded(f.frame.id(), 8, d).unwrap();
        }
    });
    assert!(seen.iter().filter(|s| s.tick >= WARMUP as u64).all(|s| s.mode == RigMode::Active));
    assert_eq!(seen.iter().filter(|s| s.faults & fault::E2E != 0).count(), 2);
    assert_eq!(core.counters().e2e_errors, 2);
}

#[test]
fn repeated_counter_goes_failsafe_on_the_third_repeat() {
    let c = cfg(&[]);
    let mut core = rig::daemon::controller(&c).unwrap();
    let mut last_front: Option<CanFrame> = None;
    let seen = drive(&mut core, 1200, |tick, list| {
        if let Some(f) = front(list) {
            if (500..600).contains(&tick) {
                // The sender is stuck: the same frame again (same counter, valid CRC).
                f.frame = last_front.unwrap();
            } else {
                last_front = Some(f.frame);
            }
        }
    });
    check(&seen, "repeated counter", 500, 600, 3, fault::E2E);
    // Every replay is refused as a repetition, except that after a silence longer than the
    // timeout the E2E receiver restarts its sequence and takes the next one as "late".
    let [fr, _] = core.e2e_counters();
    println!("repeated counter: {} refused as repeated, {} accepted as late", fr.repeated, fr.late);
    assert_eq!(fr.repeated + fr.late, 100);
    assert!(fr.repeated >= 70);
}

#[test]
fn out_of_range_value_goes_failsafe_on_the_third_sample() {
    let c = cfg(&[]);
    let mut core = rig::daemon::controller(&c).unwrap();
    let spec = SensorFront::spec();
    let sig = spec.signal("body_accel_front_mps2").unwrap();
    let seen = drive(&mut core, 1200, |tick, list| {
        if (500..600).contains(&tick)
            && let Some(f) = front(list)
        {
            // The sensor reports SNA; the frame itself is valid (re-protected, same counter).
            let mut d = *f.frame.padded();
            dbc::codec::set_raw(sig, &mut d, -4096).unwrap();
            let mut nf = CanFrame::from_padded(f.frame.id(), 8, d).unwrap();
            let counter = d[1] & 0x0F;
            dbc::e2e::protect(spec, spec.e2e.unwrap(), &mut nf, counter);
            f.frame = nf;
        }
    });
    check(&seen, "SNA value", 500, 600, 3, fault::IMPLAUSIBLE);
    assert_eq!(core.counters().implausible, 100);
    assert_eq!(core.counters().e2e_errors, 0);
}

#[test]
fn one_stream_stopping_is_a_sensor_timeout_after_three_cycles() {
    let c = cfg(&[]);
    let mut core = rig::daemon::controller(&c).unwrap();
    let seen = drive(&mut core, 1200, |tick, list| {
        if (500..600).contains(&tick) {
            list.retain(|f| f.frame.id() != SensorFront::ID);
        }
    });
    check(&seen, "front stream stops", 500, 600, 4, fault::SENSOR_TIMEOUT);
}

#[test]
fn all_sensor_frames_stopping_is_a_timeout_cycle() {
    let c = cfg(&[]);
    let mut core = rig::daemon::controller(&c).unwrap();
    let seen = drive(&mut core, 1200, |tick, list| {
        if (500..600).contains(&tick) {
            list.retain(|f| f.frame.id() != SensorFront::ID && f.frame.id() != dbc::SensorRear::ID);
        }
    });
    check(&seen, "all sensors stop", 500, 600, 3, fault::SENSOR_TIMEOUT);
    assert!(core.counters().timeouts >= 30);
}

#[test]
fn estimator_divergence_is_immediate() {
    // Bounds below the ride's real velocities make every estimate "diverged".
    let c = cfg(&[("supervision.max_state_velocity_mps", toml::Value::from(1e-6))]);
    let mut core = rig::daemon::controller(&c).unwrap();
    let seen = drive(&mut core, 300, |_, _| {});
    assert!(seen.iter().all(|s| s.mode != RigMode::Active));
    let fs = first(&seen, 0, RigMode::FailSafe).unwrap();
    assert!(fs.faults & fault::ESTIMATOR != 0 && fs.tick <= 1, "{fs:?}");
}

#[test]
fn a_law_with_broken_gains_never_acts() {
    let c = cfg(&[]);
    let Law::HInf { kind, yaw_kind, k_yaw, mut k_lateral, c2y, .. } = c.law.clone() else { panic!() };
    k_lateral[0] = f64::NAN;
    let law = Law::HInf { kind, yaw_kind, k_yaw, k_lateral, c2y, shaped: None, lpv: None, lq: false };
    let mut core = Controller::new(CoreSettings::from_config(&c), law, c.table.clone(), c.limits).unwrap();
    let seen = drive(&mut core, 600, |_, _| {});
    let fs = first(&seen, 0, RigMode::FailSafe).unwrap();
    println!("NaN gain: fail-safe at cycle {} (cause {:#x})", fs.tick, fs.faults);
    assert!(fs.tick <= 1 && fs.faults & fault::GAIN != 0);
    assert!(seen.iter().all(|s| s.mode != RigMode::Active && s.currents == [0.6, 0.6]));
}

fn with_k(text: &str, k: &str) -> String {
    text.lines().map(|l| if l.starts_with("K = ") { k } else { l }).collect::<Vec<_>>().join("\n")
}

#[test]
fn bad_gain_files_are_refused_at_start() {
    let dir = std::env::temp_dir().join(format!("railrig-sup-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let good = common::root().join("gains/default/nonfragile_lateral.toml");
    let text = std::fs::read_to_string(&good).unwrap();
    let cases = [
        ("missing", None, "No such file"),
        ("not toml", Some("K = [[".to_string()), "lateral"),
        ("unstable", Some(with_k(&text, "K = [[0.0, 5.0e6, 0.0, 0.0]]")), "unstable"),
        ("other vehicle", Some(text.replace("fnv1a64:", "fnv1a64:0")), "fingerprint"),
    ];
    for (name, content, needle) in cases {
        let p = dir.join(format!("{}.toml", name.replace(' ', "_")));
        let _ = std::fs::remove_file(&p);
        if let Some(c) = &content {
            std::fs::write(&p, c).unwrap();
        }
        let path = common::root().join("rig/config/default.toml");
        let cfg_text = std::fs::read_to_string(&path)
            .unwrap()
            .replace("../../gains/default/nonfragile_lateral.toml", &p.display().to_string());
        let e = DaemonConfig::from_toml(&cfg_text, &path).unwrap_err();
        let msg = e.to_string();
        println!("{name}: {msg}");
        assert!(msg.contains("control.gains_lateral") && msg.contains(needle), "{name}: {msg}");
    }
}

/// What the relay between emulator and daemon does with a frame from the emulator.
#[derive(Clone, Copy, PartialEq)]
enum Relay {
    Forward,
    Drop,
    /// Hold the whole loop this long (wall clock), then forward: a paused machine.
    PauseMs(u64),
    /// Hold this frame and everything behind it this long while the daemon runs on, then
    /// forward: a plant that stopped (a descheduled or hung emulator).
    HoldMs(u64),
}

/// Emulator and daemon runtime over two in-process buses joined by a relay that applies
/// `what(sensor tick, frame)` to each frame from the emulator; the lockstep emulator waits
/// `wait_ms` per tick for a command. Returns the states and the core.
fn relayed(
    c: &DaemonConfig,
    seconds: f64,
    wait_ms: u64,
    what: impl Fn(u64, &TimedFrame) -> Relay,
) -> (Vec<rig::daemon::state::RigState>, Controller) {
    let mut core = rig::daemon::controller(c).unwrap();
    let v = Vehicle::default_vehicle();
    let plant = PlantConfig::new(v, TrackKind::parse("low").unwrap(), 5, seconds, LateralDampers::SemiActive);
    let mut ecfg = EmulatorConfig::new(plant, Clock::Lockstep);
    ecfg.lockstep_wait = Duration::from_millis(wait_ms);
    let mut emu = Emulator::new(ecfg);
    let mut bus_e = MemBus::new(4096, MemClock::Monotonic);
    let mut relay_e = bus_e.join();
    let mut bus_d = MemBus::new(4096, MemClock::Monotonic);
    let mut relay_d = bus_d.join();
    let mut keep = common::Keep::default();
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    let done = tokio::sync::Notify::new();
    rt.block_on(async {
        use dbc::Bus;
        let e = async {
            emu.run(&mut bus_e, std::future::pending()).await.unwrap();
            done.notify_waiters();
        };
        let relay = async {
            let mut sensor_frames = 0u64;
            // Created once, before the emulator can finish: notify_waiters reaches it.
            let stop = done.notified();
            tokio::pin!(stop);
            loop {
                tokio::select! {
                    () = &mut stop => break,
                    r = relay_e.recv() => {
                        let tf = r.unwrap();
                        if tf.frame.id() == SensorFront::ID { sensor_frames += 1; }
                        match what(sensor_frames, &tf) {
                            Relay::Forward => relay_d.send(&tf.frame).await.unwrap(),
                            Relay::Drop => {}
                            Relay::PauseMs(ms) => {
                                // The whole thread stops, as a paused VM or a busy machine does.
                                std::thread::sleep(Duration::from_millis(ms));
                                relay_d.send(&tf.frame).await.unwrap();
                            }
                            Relay::HoldMs(ms) => {
                                tokio::time::sleep(Duration::from_millis(ms)).await;
                                relay_d.send(&tf.frame).await.unwrap();
                            }
                        }
                    }
                    r = relay_d.recv() => relay_e.send(&r.unwrap().frame).await.unwrap(),
                }
            }
        };
        let mut hooks = rig::daemon::run::NoHooks;
        let d = rig::daemon::run::run(&mut core, &mut bus_d, &mut keep, &mut hooks, done.notified());
        tokio::join!(e, relay, d);
    });
    (keep.0, core)
}

fn is_sensor(tf: &TimedFrame) -> bool {
    tf.frame.id() == SensorFront::ID || tf.frame.id() == dbc::SensorRear::ID
}

/// Sensor frames withheld for 200 ticks while the emulator goes on (its lockstep wait of 5 ms
/// per tick passes): fail-safe on a sensor timeout, fail-safe commanded meanwhile, recovery.
/// Real time: the runtime's wall-clock timer (timeout 100 cycles = 100 ms: a busy machine's
/// scheduling gaps above the default 3 ms once tripped it before the silence). Lockstep: the
/// emulator's status frames, in simulated time, with the default 3-cycle timeout.
fn silent_sensors_go_failsafe(clock: &str, timeout_cycles: i64) {
    let c = cfg(&[
        ("control.clock", clock.into()),
        ("supervision.sensor_timeout_cycles", toml::Value::from(timeout_cycles)),
    ]);
    let (states, core) =
        relayed(
            &c,
            1.5,
            5,
            |tick, tf| {
                if is_sensor(tf) && (500..700).contains(&tick) { Relay::Drop } else { Relay::Forward }
            },
        );
    let modes: Vec<u8> = states.iter().map(|s| s.mode).collect();
    let fs = states.iter().position(|s| s.mode == RigMode::FailSafe as u8).unwrap();
    let timeouts = core.counters().timeouts;
    println!(
        "{clock}, silent sensors: fail-safe at state {fs} with faults {:#x}; {timeouts} timeout cycles; recovered: {}",
        states[fs].faults,
        modes[fs..].contains(&(RigMode::Active as u8))
    );
    assert!(states[fs].faults & fault::SENSOR_TIMEOUT != 0);
    // Fail-safe only once the silence began (about state 500), not before.
    assert!((490..720).contains(&fs), "{clock}: fail-safe at state {fs}");
    assert!(timeouts >= 1 && core.counters().cycles > 1000);
    assert!(modes[fs..].contains(&(RigMode::Active as u8)), "recovered after the silence");
    assert!(states.iter().filter(|s| s.mode == RigMode::FailSafe as u8).all(|s| s.current_cmd_a == [0.6, 0.6]));
}

#[test]
fn runtime_timer_commands_failsafe_when_the_bus_goes_silent() {
    silent_sensors_go_failsafe("realtime", 100);
}

#[test]
fn lockstep_sensor_timeout_counts_the_emulators_ticks() {
    silent_sensors_go_failsafe("lockstep", 3);
}

/// The daemon's one silence timer, in real time on tokio's paused clock (so the times are exact
/// on any machine): sensors for 200 ms, silent 250 ms (a timeout cycle after the 20 ms sensor
/// timeout, then one per 100 ms status period, the last arming the timer 100 ms ahead), back for
/// 20 ms, silent again: the next timeout cycle comes 20 ms after the last frame, not when the
/// status period's timer would have fired.
#[test]
fn the_silence_timer_follows_the_sensor_timeout_after_a_silence() {
    struct Stamped(Vec<(tokio::time::Instant, rig::daemon::state::RigState)>);
    impl rig::daemon::publish::StateSink for Stamped {
        fn publish(&mut self, s: &rig::daemon::state::RigState) {
            self.0.push((tokio::time::Instant::now(), *s));
        }
        fn counts(&self) -> rig::daemon::publish::PublishCounts {
            rig::daemon::publish::PublishCounts { published: self.0.len() as u64, ..Default::default() }
        }
    }
    let c = cfg(&[("control.clock", "realtime".into()), ("supervision.sensor_timeout_cycles", 20.into())]);
    let mut core = rig::daemon::controller(&c).unwrap();
    let mut emu = emulator(1.0);
    let mut frames = Vec::new();
    let mut ticks = Vec::new();
    for _ in 0..800 {
        emu.tick_frames(&mut frames).unwrap();
        ticks.push(frames.clone());
        emu.advance().unwrap();
    }
    let silent = |tick: usize| (200..450).contains(&tick) || tick >= 470;
    let mut bus_d = MemBus::new(4096, MemClock::Monotonic);
    let mut bus_s = bus_d.join();
    let mut sink = Stamped(Vec::new());
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().start_paused(true).build().unwrap();
    let t0 = rt.block_on(async {
        use dbc::Bus;
        let t0 = tokio::time::Instant::now();
        let sensors = async {
            for (tick, f) in ticks.iter().enumerate() {
                tokio::time::sleep_until(t0 + Duration::from_millis(tick as u64)).await;
                if !silent(tick) {
                    for f in f {
                        bus_s.send(f).await.unwrap();
                    }
                }
            }
        };
        let mut hooks = rig::daemon::run::NoHooks;
        let d = rig::daemon::run::run(&mut core, &mut bus_d, &mut sink, &mut hooks, sensors);
        d.await;
        t0
    });
    let ms = |t: tokio::time::Instant| (t - t0).as_secs_f64() * 1e3;
    // Timeout cycles are the states published while no sensor frame is due.
    let timeouts: Vec<f64> = sink
        .0
        .iter()
        .filter(|(_, s)| s.faults & fault::SENSOR_TIMEOUT != 0)
        .map(|(t, _)| ms(*t))
        .filter(|&t| silent(t as usize - 1) && silent(t as usize))
        .collect();
    println!("timeout cycles at {timeouts:?} ms");
    let near = |want: f64| timeouts.iter().any(|t| (t - want).abs() <= 2.0);
    // First silence: after the sensor timeout, then a status period apart.
    assert!(near(219.0) && near(319.0) && near(419.0), "{timeouts:?}");
    // Second silence: the last frame at 469 ms, its timeout 20 ms later, nothing in between.
    assert!(near(489.0), "{timeouts:?}");
    assert!(!timeouts.iter().any(|&t| (471.0..487.0).contains(&t)), "{timeouts:?}");
    assert!(!near(519.0), "{timeouts:?}: the status period's timer, not the sensor timeout");
}

/// A paused machine (the whole loop held 300 ms at tick 500) or a stopped plant (its frames held
/// 300 ms while the daemon runs on), with the default 3-cycle sensor timeout: in lockstep
/// nothing happens — no timeout, no fail-safe, no overrun, the same commands as the run without
/// it; in real time the stopped plant is a sensor timeout and fail-safe. And in lockstep a bus
/// silent past `lockstep_silence_ms` (a dead plant) still goes fail-safe.
#[test]
fn lockstep_does_not_see_a_paused_machine_as_a_dead_sensor() {
    let run = |clock: &str, silence_ms: i64, stop: Relay| {
        let c = cfg(&[("control.clock", clock.into()), ("supervision.lockstep_silence_ms", silence_ms.into())]);
        relayed(
            &c,
            1.0,
            2000,
            move |tick, tf| {
                if tick == 500 && tf.frame.id() == SensorFront::ID { stop } else { Relay::Forward }
            },
        )
    };
    let cmds =
        |s: &[rig::daemon::state::RigState]| s.iter().map(|s| (s.cycle, s.mode, s.current_cmd_a)).collect::<Vec<_>>();
    let (plain, _) = run("lockstep", 5000, Relay::Forward);
    for stop in [Relay::PauseMs(300), Relay::HoldMs(300)] {
        let (paused, core) = run("lockstep", 5000, stop);
        let c = core.counters();
        let what = if stop == Relay::PauseMs(300) { "machine paused" } else { "plant stopped" };
        println!(
            "lockstep, {what} 300 ms: timeouts {}, overruns {}, fail-safe entries {}",
            c.timeouts,
            c.overruns,
            core.failsafe_entries()
        );
        assert_eq!((c.timeouts, c.overruns), (0, 0), "{what}");
        // The one fail-safe entry is the shutdown cycle's, the last state.
        assert_eq!(core.failsafe_entries(), 1, "{what}");
        assert!(paused[..paused.len() - 1].iter().all(|s| s.mode != RigMode::FailSafe as u8), "{what}");
        assert!(cmds(&plain) == cmds(&paused), "lockstep, {what}: the commands changed");
    }
    let (rt, core) = run("realtime", 5000, Relay::HoldMs(300));
    println!(
        "realtime, plant stopped 300 ms: timeouts {}, fail-safe entries {}",
        core.counters().timeouts,
        core.failsafe_entries()
    );
    assert!(core.counters().timeouts >= 1);
    assert!(rt.iter().any(|s| s.mode == RigMode::FailSafe as u8 && s.faults & fault::SENSOR_TIMEOUT != 0));
    let (dead, core) = run("lockstep", 200, Relay::HoldMs(300));
    println!("lockstep, plant stopped 300 ms, 200 ms dead-plant guard: timeouts {}", core.counters().timeouts);
    assert!(core.counters().timeouts >= 1);
    assert!(dead.iter().any(|s| s.mode == RigMode::FailSafe as u8 && s.faults & fault::SENSOR_TIMEOUT != 0));
}

/// The runtime behind the EN 50159 injection gateway (`rig inject`'s logic, in process): every
/// threat lands in its E2E category, single bad frames are ignored, a delay past the sensor
/// timeout and a burst of corruption go fail-safe and recover, and the lockstep pairing that a
/// withheld frame shifts never makes the loop skip commands. The vcan case runs the same plan
/// with the real processes. Real time: a delay is a wall-clock threat (the emulator's short wait
/// lets the plant go on without commands meanwhile), and the skipped commands a shifted pairing
/// draws are not to count as a loop behind its deadline (overrun budget 100).
#[test]
fn runtime_behind_the_injection_gateway_sees_every_threat() {
    use rig::tools::inject::{Injector, Threat, parse_plan};
    let c = cfg(&[
        ("control.clock", "realtime".into()),
        ("supervision.overruns_per_100_to_failsafe", toml::Value::from(100)),
        ("supervision.warmup_cycles", toml::Value::from(1000)),
        ("supervision.sensor_timeout_cycles", toml::Value::from(200)),
    ]);
    let mut core = rig::daemon::controller(&c).unwrap();
    let v = Vehicle::default_vehicle();
    let plant = PlantConfig::new(v, TrackKind::parse("low").unwrap(), 7, 4.6, LateralDampers::SemiActive);
    let mut ecfg = EmulatorConfig::new(plant, Clock::Lockstep);
    ecfg.lockstep_wait = Duration::from_millis(30);
    let mut emu = Emulator::new(ecfg);
    let mut bus_e = MemBus::new(4096, MemClock::Monotonic);
    let mut gw_up = bus_e.join();
    let mut bus_d = MemBus::new(4096, MemClock::Monotonic);
    let mut gw_down = bus_d.join();
    let plan = parse_plan(
        "repetition@1500,deletion@1800,insertion@2100,resequencing@2400,corruption@2700,masquerade@3000,delay@3300,corruption*5@3900",
    )
    .unwrap();
    // Each threat waits for the daemon to be Active (5 statuses in a row), as the vcan case does.
    let mut inj = Injector::new(SensorFront::spec(), plan, Duration::from_millis(400)).unwrap().waiting_for_active(5);
    let mut keep = common::Keep::default();
    let mut applied = Vec::new();
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    let done = tokio::sync::Notify::new();
    let summary = rt.block_on(async {
        let e = async {
            let s = emu.run(&mut bus_e, std::future::pending()).await.unwrap();
            done.notify_waiters();
            s
        };
        let g = rig::tools::inject::run(&mut inj, &mut gw_up, &mut gw_down, done.notified(), |i, t| {
            applied.push((i.threat, t))
        });
        let mut hooks = rig::daemon::run::NoHooks;
        let d = rig::daemon::run::run(&mut core, &mut bus_d, &mut keep, &mut hooks, done.notified());
        tokio::join!(e, g, d).0
    });
    assert!(inj.done());
    let [f, r] = core.e2e_counters();
    let k = |a: u64, b: u64| a + b;
    let n = core.counters();
    println!(
        "{summary}\ncrc {}, repeated {}, out of order {}, lost {}, late {}; fail-safe entries {}, skipped {}, timeouts {}",
        k(f.crc_mismatch, r.crc_mismatch),
        k(f.repeated, r.repeated),
        k(f.out_of_order, r.out_of_order),
        k(f.lost, r.lost),
        k(f.late, r.late),
        core.failsafe_entries(),
        n.skipped,
        n.timeouts
    );
    for w in keep.0.windows(2).filter(|w| w[0].mode != w[1].mode) {
        println!("cycle {}: mode {} -> {}, faults {:#x}", w[1].cycle, w[0].mode, w[1].mode, w[1].faults);
    }
    assert_eq!(applied.len(), 12);
    assert_eq!(applied.iter().filter(|(t, _)| *t == Threat::Corruption).count(), 6);
    assert_eq!(k(f.crc_mismatch, r.crc_mismatch), 8);
    assert_eq!(k(f.repeated, r.repeated), 1);
    assert_eq!(k(f.out_of_order, r.out_of_order), 1);
    assert_eq!(k(f.lost, r.lost), 9);
    // The delay holds both streams back: each comes back late.
    assert_eq!(k(f.late, r.late), 2);
    // The delay, the burst and the shutdown; the single bad frames are held over.
    assert_eq!(core.failsafe_entries(), 3);
    // Every state around a single-frame threat is Active; each fail-safe ends in Active again.
    let t_of = |name: Threat| applied.iter().find(|(t, _)| *t == name).unwrap().1;
    let idx = |t: u64| keep.0.iter().position(|s| s.t_sensor_ns >= t).unwrap();
    for threat in [Threat::Repetition, Threat::Deletion, Threat::Insertion, Threat::Resequencing, Threat::Masquerade] {
        let i = idx(t_of(threat));
        assert!(keep.0[i - 1..i + 100].iter().all(|s| s.mode == RigMode::Active as u8), "{threat}");
    }
    // Before the delay's backlog, commands were skipped only to absorb the extra command a
    // repetition or insertion drew (the emulator then runs one tick ahead); the pairing shift a
    // withheld frame leaves must not make the loop skip (it skipped ~5 % of cycles before).
    let before_delay = &keep.0[idx(t_of(Threat::Delay)) - 1];
    assert!(before_delay.skipped_cycles <= 3, "skipped {}", before_delay.skipped_cycles);
    // Fail-safe for the delay (sensor timeout) and the burst (E2E), Active again after each.
    let changes: Vec<(u8, u16)> =
        keep.0.windows(2).filter(|w| w[0].mode != w[1].mode).map(|w| (w[1].mode, w[1].faults)).collect();
    let (a, fs) = (RigMode::Active as u8, RigMode::FailSafe as u8);
    assert_eq!(changes.len(), 6, "{changes:?}");
    assert_eq!(changes[1], (fs, fault::SENSOR_TIMEOUT), "{changes:?}");
    assert_eq!(changes[2].0, a);
    assert_eq!(changes[3], (fs, fault::E2E), "{changes:?}");
    assert_eq!(changes[4].0, a);
    assert_eq!(changes[5], (fs, fault::SHUTDOWN), "{changes:?}");
}

/// The latency path ends at the command: `run_cycle` gives the command alone; the 10 Hz status
/// frames, the latency and the next cycle's early frame come after the send (`after_send`), and
/// the timing frame's window already holds the cycle just sent.
#[test]
fn the_command_comes_first_and_the_status_after_the_send() {
    let mut core = rig::daemon::controller(&cfg(&[])).unwrap();
    let mut emu = emulator(1.0);
    let mut frames = Vec::new();
    let mut with_status = Vec::new();
    for tick in 0..250u64 {
        emu.tick_frames(&mut frames).unwrap();
        let t = tick * 1_000_000;
        for &frame in &frames {
            if !core.offer(&TimedFrame { t_ns: t, frame }) {
                continue;
            }
            let out = core.run_cycle(t);
            let cmd = out.command.unwrap();
            assert_eq!(cmd.id(), dbc::DamperCommand::ID);
            let after = *core.after_send(t + 50_000 + tick * 10);
            assert_eq!(after.state.latency_ns, 50_000 + tick * 10);
            assert_eq!(after.state.t_command_ns, t + 50_000 + tick * 10);
            if !after.status_frames().is_empty() {
                let ids: Vec<_> = after.status_frames().iter().map(|f| f.id()).collect();
                assert_eq!(ids, [dbc::RigStatus::ID, dbc::RigTiming::ID]);
                let timing = dbc::RigTiming::decode(&after.status_frames()[1]).unwrap();
                let this_cycle_s = (50_000 + tick * 10) as f64 * 1e-9;
                assert!((timing.cycle_latency_max_s - this_cycle_s).abs() < 2e-6, "{timing:?} vs {this_cycle_s}");
                with_status.push(after.state.cycle);
            }
            assert!(emu.offer(&TimedFrame { t_ns: t, frame: cmd }));
        }
        emu.advance().unwrap();
    }
    assert_eq!(with_status, [0, 100, 200]);
}
