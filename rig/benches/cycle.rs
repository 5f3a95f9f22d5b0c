//! `cargo bench -p rig --bench cycle`: what a control cycle costs, measured side by side in one
//! run (timings on shared machines are comparable only within a run).
//!
//! - sensor in -> command out per cycle for every controller, semi-active and active: offer
//!   both sensor frames (E2E check, decode, plausibility) + harvest, estimate, law, supervise,
//!   realise, encode of the command, on 20 000 real frames from the emulator; median and p99
//!   over single cycles; beside it what comes after the send (the next cycle's early frame,
//!   latency, the 10 Hz status frames with the latency window's quantiles);
//! - end-to-end in-process latency: last sensor frame in → command handed to the bus, the
//!   emulator and the daemon as two tasks on one thread (lockstep, `rig sim`) and on two
//!   worker threads (the shape of two processes).
#![allow(clippy::unwrap_used, clippy::expect_used)] // bench code: a panic is a failed run

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::Instant;

use dbc::{CanFrame, MemBus, MemClock, TimedFrame};
use plant_emulator::emulator::{Clock, Emulator, EmulatorConfig};
use plant_emulator::track::TrackKind;
use plant_emulator::{LateralDampers, PlantConfig, Vehicle};

fn frames(n: usize) -> Vec<Vec<CanFrame>> {
    let v = Vehicle::default_vehicle();
    let plant =
        PlantConfig::new(v, TrackKind::parse("low").unwrap(), 3, n as f64 / 1000.0 + 1.0, LateralDampers::SemiActive);
    let mut emu = Emulator::new(EmulatorConfig::new(plant, Clock::Lockstep));
    let mut out = Vec::with_capacity(n);
    let mut f = Vec::new();
    for _ in 0..n {
        emu.tick_frames(&mut f).unwrap();
        out.push(f.clone());
        emu.advance().unwrap();
    }
    out
}

fn q(sorted: &[u64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize] as f64
}

fn main() {
    let ticks = frames(20_000);
    println!(
        "sensor in -> command out per cycle (offer 2 frames + harvest, estimate, law, supervise, realise, encode), 20000 cycles each:"
    );
    // The active cycle: the same frames, force commands (ActuatorCommand) through the active
    // realisation and the divergence rule, the active setting's gain files.
    let active: [(&str, toml::Value); 3] = [
        ("actuator.kind", "active".into()),
        ("control.gains_yaw", "../../gains/active/hinf_yaw.toml".into()),
        ("control.gains_lateral", "../../gains/active/nonfragile_lateral.toml".into()),
    ];
    type Edits<'a> = &'a [(&'a str, toml::Value)];
    let cases: [(&str, &str, Edits<'_>); 7] = [
        ("passive", "passive", &[]),
        ("skyhook_on_off", "skyhook_on_off", &[]),
        ("skyhook_continuous", "skyhook_continuous", &[]),
        ("hinf", "hinf", &[]),
        ("nonfragile_hinf", "nonfragile_hinf", &[]),
        ("active skyhook", "skyhook_continuous", &active[..1]),
        ("active paper_pairing", "paper_pairing", &active),
    ];
    for (name, c, extra) in cases {
        let mut edits = vec![("supervision.warmup_cycles", toml::Value::from(100))];
        edits.extend(extra.iter().cloned());
        let cfg = common::config(c, &edits);
        let mut core = rig::daemon::controller(&cfg).unwrap();
        // Sensor in -> command out: the frames offered and the cycle up to its command. After
        // the send (next frame, latency, 10 Hz status frames, state): timed apart.
        let mut per = Vec::with_capacity(ticks.len());
        let mut post = Vec::with_capacity(ticks.len());
        for (k, fs) in ticks.iter().enumerate() {
            let t = k as u64 * 1_000_000;
            let t0 = Instant::now();
            let mut ran = false;
            for f in fs {
                if core.offer(&TimedFrame { t_ns: t, frame: *f }) {
                    std::hint::black_box(core.run_cycle(t).command);
                    ran = true;
                }
            }
            per.push(t0.elapsed().as_nanos() as u64);
            if ran {
                let t1 = Instant::now();
                std::hint::black_box(core.after_send(t + 1000).status_frames().len());
                post.push(t1.elapsed().as_nanos() as u64);
            }
        }
        per.sort_unstable();
        post.sort_unstable();
        println!(
            "  {name:<20} to command: median {:>6.0} ns  p99 {:>6.0} ns   after send: median {:>5.0} ns  p99 {:>5.0} ns  max {:>6.0} ns   (mode at end: {})",
            q(&per, 0.5),
            q(&per, 0.99),
            q(&post, 0.5),
            q(&post, 0.99),
            q(&post, 1.0),
            core.mode().name()
        );
    }

    println!("end-to-end in-process latency, last sensor frame in -> command out (20 s lockstep, nonfragile H-inf):");
    let cfg = common::config("nonfragile_hinf", &[]);
    let run = common::closed_loop(&cfg, 20.0, 3, &mut common::NoSinkKeep);
    println!(
        "  one thread (rig sim)   p50 {:>7.1} us   p99 {:>7.1} us   over {} cycles",
        run.latency_p50_ns as f64 / 1e3,
        run.latency_p99_ns as f64 / 1e3,
        run.counters.cycles
    );
    let (p50, p99, n) = two_threads(&cfg, 20.0);
    println!("  two threads            p50 {:>7.1} us   p99 {:>7.1} us   over {n} cycles", p50 / 1e3, p99 / 1e3);

    // The loop's own figure: the whole lockstep loop of `rig sim` on one thread, without its
    // recording (emulator with the MR-damper plant, codec, E2E, in-process bus, daemon core).
    // Runs of 10 and 20 s: the whole run's rate, and the loop's own from their difference (the
    // set-up — track, integrator matrices, gain-file checks — is the same in both).
    println!("closed loop, emulator + codec + E2E + bus + daemon core in lockstep on one thread (medians of 5 runs):");
    for controller in ["passive", "skyhook_continuous", "nonfragile_hinf"] {
        let cfg = common::config(controller, &[]);
        let wall = |seconds: f64| {
            let mut t: Vec<f64> = (0..5)
                .map(|_| {
                    let plant = PlantConfig::new(
                        Vehicle::default_vehicle(),
                        TrackKind::parse("low").unwrap(),
                        3,
                        seconds,
                        LateralDampers::SemiActive,
                    );
                    let t0 = Instant::now();
                    let sink = &mut common::NoSinkKeep;
                    let out = rig::study::sim::closed_loop_with(&cfg, cfg.law.clone(), plant, sink, false).unwrap();
                    assert!(out.counters.cycles as f64 >= seconds * 1000.0);
                    t0.elapsed().as_secs_f64()
                })
                .collect();
            t.sort_by(f64::total_cmp);
            t[2]
        };
        let (t10, t20) = (wall(10.0), wall(20.0));
        println!(
            "  {controller:<20} whole 20 s run {:>6.1}, the loop alone {:>6.1} simulated s per wall s",
            20.0 / t20,
            10.0 / (t20 - t10)
        );
    }
}

/// Emulator and daemon on two runtime threads (two processes in shape).
fn two_threads(cfg: &rig::daemon::config::DaemonConfig, seconds: f64) -> (f64, f64, u64) {
    let v = Vehicle::default_vehicle();
    let plant = PlantConfig::new(v, TrackKind::parse("low").unwrap(), 3, seconds, LateralDampers::SemiActive);
    let mut emu = Emulator::new(EmulatorConfig::new(plant, Clock::Lockstep));
    let mut bus_e = MemBus::new(4096, MemClock::Monotonic);
    let mut bus_d = bus_e.join();
    let mut core = rig::daemon::controller(cfg).unwrap();
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    let emu_thread = std::thread::spawn(move || {
        let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
        rt.block_on(emu.run(&mut bus_e, std::future::pending())).unwrap();
        let _ = tx.send(());
    });
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    let mut hooks = rig::daemon::run::NoHooks;
    rt.block_on(rig::daemon::run::run(&mut core, &mut bus_d, &mut common::NoSinkKeep, &mut hooks, async {
        let _ = rx.await;
    }));
    emu_thread.join().unwrap();
    let l = core.latency();
    (l.quantile_ns(0.5) as f64, l.quantile_ns(0.99) as f64, l.count())
}
