//! A lockstep loop on the in-process bus whose states go out on a real iceoryx2 service, for the
//! live-view cross-check (tests/interop/test_foxglove_live.py): emulator and nonfragile H∞
//! daemon, `SECONDS` simulated, every state published on `SERVICE` and written to `OUT` (one
//! JSON line each, the JSON `rig log` writes); prints one JSON line: states published, failed,
//! and a digest of the commands the emulator applied (bit for bit).
//!
//! Usage: state_loop SERVICE SECONDS OUT
#![allow(clippy::unwrap_used, clippy::expect_used)] // tool code: a panic is a failed run

use std::hash::Hasher;
use std::io::Write;
use std::path::Path;

use rig::daemon::config::ControllerChoice;
use rig::publish::{StatePublisher, StateSink};
use rig::state::RigState;

struct PublishAndKeep {
    publisher: StatePublisher,
    out: std::io::BufWriter<std::fs::File>,
}

impl StateSink for PublishAndKeep {
    fn publish(&mut self, s: &RigState) {
        self.publisher.publish(s);
        serde_json::to_writer(&mut self.out, s).unwrap();
        self.out.write_all(b"\n").unwrap();
    }
    fn counts(&self) -> rig::publish::PublishCounts {
        self.publisher.counts()
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    assert_eq!(args.len(), 4, "usage: state_loop SERVICE SECONDS OUT");
    let (service, seconds, out) = (&args[1], args[2].parse::<f64>().unwrap(), Path::new(&args[3]));
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let cfg = rig::sim::run_config(
        &root.join("rig/config/default.toml"),
        ControllerChoice::NonfragileHinf,
        plant_emulator::vehicle::ActuatorKind::MrDamper,
        &root.join("gains/default"),
    )
    .unwrap();
    let o = rig::sim::SimOptions {
        config: root.join("rig/config/default.toml"),
        controllers: vec![ControllerChoice::NonfragileHinf],
        vehicle: None,
        speed_kmh: None,
        track: "low".into(),
        duration_s: seconds,
        seed: 11,
        noise_seed: None,
        out: std::env::temp_dir(),
        perturbation: None,
        actuator: plant_emulator::vehicle::ActuatorKind::MrDamper,
        gains: None,
        body: plant_emulator::BodyModel::Full,
        integrator: None,
        jobs: 1,
    };
    let mut sink = PublishAndKeep {
        publisher: StatePublisher::new(service).unwrap(),
        out: std::io::BufWriter::new(std::fs::File::create(out).unwrap()),
    };
    let outcome = rig::sim::closed_loop(&cfg, cfg.law.clone(), o.plant().unwrap(), &mut sink).unwrap();
    sink.out.flush().unwrap();
    let mut h = std::collections::hash_map::DefaultHasher::new();
    for r in &outcome.records {
        for x in r.currents_a {
            h.write_u64(x.to_bits());
        }
    }
    let c = sink.counts();
    println!(
        "{}",
        serde_json::json!({
            "published": c.published,
            "failed": c.loan_failed + c.send_failed,
            "ticks": outcome.records.len(),
            "commands_digest": format!("{:016x}", h.finish()),
        })
    );
}
