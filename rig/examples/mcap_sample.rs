//! Writes a sample recording for the Python cross-check (tests/interop/test_mcap.py):
//! `OUT/sample.mcap` (RigState, raw and decoded frames from a real closed-loop second),
//! `OUT/sample.jsonl` (what our reader reads back: topic, log time, message JSON),
//! `OUT/cut.mcap` (the same file cut at 60 % of its bytes, as a killed writer leaves it) and
//! `OUT/cut.jsonl` (what our reader recovers from it). `mcap_sample --read FILE OUT.jsonl` only
//! reads FILE (one another tool wrote) and dumps what our reader reads, `/plant/body` included.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tool code: a panic is a failed run

use std::io::Write;
use std::path::PathBuf;

use dbc::TypedMessage;
use plant_emulator::emulator::{Clock, Emulator, EmulatorConfig};
use plant_emulator::track::TrackKind;
use plant_emulator::{LateralDampers, PlantConfig, Vehicle};
use rig::daemon::state::RigState;
use rig::recording::mcapfile::{self, McapOut, RawFrame, Recorded};

fn dump(path: &std::path::Path, c: &mcapfile::McapContent) {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    for (t, s) in &c.states {
        writeln!(f, "{}", serde_json::json!({"topic": mcapfile::STATE_TOPIC, "log_time": t, "message": s})).unwrap();
    }
    for (t, p) in &c.plant {
        writeln!(f, "{}", serde_json::json!({"topic": mcapfile::PLANT_TOPIC, "log_time": t, "message": p})).unwrap();
    }
    for r in &c.frames {
        let raw = RawFrame::new(&r.iface, &r.frame);
        writeln!(f, "{}", serde_json::json!({"topic": mcapfile::RAW_TOPIC, "log_time": r.t_ns, "message": raw}))
            .unwrap();
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() == 4 && args[1] == "--read" {
        let c = mcapfile::read(std::path::Path::new(&args[2])).unwrap();
        assert!(c.truncated.is_none(), "{:?}", c.truncated);
        dump(std::path::Path::new(&args[3]), &c);
        return;
    }
    let out = PathBuf::from(args.get(1).expect("usage: mcap_sample OUT_DIR | --read FILE OUT.jsonl"));
    std::fs::create_dir_all(&out).unwrap();
    let v = Vehicle::default_vehicle();
    let plant = PlantConfig::new(v, TrackKind::parse("low").unwrap(), 1, 3.0, LateralDampers::SemiActive);
    let mut emu = Emulator::new(EmulatorConfig::new(plant, Clock::Lockstep));
    let path = out.join("sample.mcap");
    let mut m = McapOut::create(&path).unwrap();
    m.metadata("railrig.sample", [("what".to_string(), "interop sample".to_string())].into()).unwrap();
    let mut frames = Vec::new();
    let t0 = 1_765_000_000_000_000_000u64;
    for tick in 0..3000u64 {
        emu.tick_frames(&mut frames).unwrap();
        let t = t0 + tick * 1_000_000;
        for f in &frames {
            m.frame(&Recorded { t_ns: t, iface: "vcan0".into(), frame: *f }, true).unwrap();
        }
        let b = emu.plant().body_accelerations();
        let s = RigState {
            cycle: tick,
            t_sensor_ns: t,
            t_command_ns: t + 2000,
            body_accel_front_mps2: b.front_mps2,
            body_accel_rear_mps2: b.rear_mps2,
            x_lateral: [b.lateral_mps2, 1e-3, -2e-4, 3.5e-5],
            current_cmd_a: [0.6, 0.6 + tick as f64 * 1e-4],
            mode: 2,
            controller_kind: 4,
            faults: (tick % 7) as u16,
            version: rig::daemon::state::STATE_VERSION,
            ..RigState::default()
        };
        m.state(t, &s).unwrap();
        let cmd = dbc::DamperCommand { rig_mode: dbc::RigMode::Active, current_front_a: 0.6, current_rear_a: 0.7 };
        m.frame(&Recorded { t_ns: t + 2000, iface: "vcan0".into(), frame: cmd.encode().unwrap() }, true).unwrap();
        emu.advance().unwrap();
    }
    m.finish().unwrap();
    let full = mcapfile::read(&path).unwrap();
    assert!(full.truncated.is_none());
    dump(&out.join("sample.jsonl"), &full);

    let bytes = std::fs::read(&path).unwrap();
    let cut = out.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 6 / 10]).unwrap();
    let part = mcapfile::read(&cut).unwrap();
    dump(&out.join("cut.jsonl"), &part);
    println!(
        "{}",
        serde_json::json!({
            "states": full.states.len(), "frames": full.frames.len(),
            "cut_states": part.states.len(), "cut_frames": part.frames.len(),
            "cut_error": part.truncated,
        })
    );
}
