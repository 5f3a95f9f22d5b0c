//! `cargo bench -p rig --bench recording`: MCAP write throughput, file size per minute of 1 kHz
//! operation, and replay timing error, side by side in one run.
#![allow(clippy::unwrap_used, clippy::expect_used)] // bench code: a panic is a failed run

use std::time::Instant;

use plant_emulator::emulator::{Clock, Emulator, EmulatorConfig};
use plant_emulator::track::TrackKind;
use plant_emulator::{LateralDampers, PlantConfig, Vehicle};
use rig::daemon::state::RigState;
use rig::recording::mcapfile::{McapOut, Recorded};

fn traffic(ms: u64) -> Vec<Recorded> {
    let v = Vehicle::default_vehicle();
    let plant =
        PlantConfig::new(v, TrackKind::parse("low").unwrap(), 2, ms as f64 / 1000.0 + 1.0, LateralDampers::SemiActive);
    let mut emu = Emulator::new(EmulatorConfig::new(plant, Clock::Lockstep));
    let mut out = Vec::new();
    let mut frames = Vec::new();
    let cmd = dbc::TypedMessage::encode(&dbc::DamperCommand::default()).unwrap();
    for tick in 0..ms {
        emu.tick_frames(&mut frames).unwrap();
        frames.push(cmd);
        for (k, f) in frames.iter().enumerate() {
            out.push(Recorded { t_ns: tick * 1_000_000 + k as u64 * 130_000, iface: "vcan0".into(), frame: *f });
        }
        emu.advance().unwrap();
    }
    out
}

fn main() {
    let dir = std::env::temp_dir().join(format!("railrig-bench-rec-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let minute = traffic(60_000);
    println!("one minute of bus traffic: {} frames", minute.len());

    for decoded in [false, true] {
        let p = dir.join("raw.mcap");
        let t = Instant::now();
        let mut m = McapOut::create(&p).unwrap();
        for r in &minute {
            m.frame(r, decoded).unwrap();
        }
        m.finish().unwrap();
        let s = t.elapsed().as_secs_f64();
        let size = std::fs::metadata(&p).unwrap().len();
        println!(
            "MCAP raw frames{}: {:>9.0} frames/s, {:.2} MB per minute of bus traffic",
            if decoded { " + decoded" } else { "          " },
            minute.len() as f64 / s,
            size as f64 / 1e6
        );
    }
    let p = dir.join("state.mcap");
    let t = Instant::now();
    let mut m = McapOut::create(&p).unwrap();
    for k in 0..60_000u64 {
        let x = (k as f64 * 0.01).sin();
        let s = RigState {
            cycle: k,
            t_sensor_ns: k * 1_000_000,
            x_lateral: [x, x * 1e-3, x * 0.1, x * 1e-3],
            current_cmd_a: [0.6 + x * 0.1; 2],
            ..RigState::default()
        };
        m.state(k * 1_000_000, &s).unwrap();
    }
    m.finish().unwrap();
    let s = t.elapsed().as_secs_f64();
    println!(
        "MCAP RigState:            {:>9.0} states/s, {:.2} MB per minute at 1 kHz",
        60_000.0 / s,
        std::fs::metadata(&p).unwrap().len() as f64 / 1e6
    );
    let p = dir.join("minute.log");
    let t = Instant::now();
    let mut w = dbc::candump::CandumpWriter::new(std::io::BufWriter::new(std::fs::File::create(&p).unwrap()));
    for r in &minute {
        w.write(r.t_ns, &r.iface, &r.frame).unwrap();
    }
    drop(w.into_inner().unwrap());
    println!(
        "candump log:              {:>9.0} frames/s, {:.2} MB per minute of bus traffic",
        minute.len() as f64 / t.elapsed().as_secs_f64(),
        std::fs::metadata(&p).unwrap().len() as f64 / 1e6
    );

    // Replay 5 s of traffic to an in-process bus nobody reads (the schedule is what is timed).
    let five: Vec<Recorded> = minute.iter().take_while(|r| r.t_ns < 5_000_000_000).cloned().collect();
    let o = rig::recording::replay::ReplayOptions::onto("mem:bench-replay");
    let s = rig::recording::replay::run(&five, &o).unwrap();
    println!("replay 5 s at 1x:         {s}");
}
