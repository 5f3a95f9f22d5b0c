//! A lockstep loop on the in-process bus whose states go out on a real iceoryx2 service, for the
//! live-view cross-check (tests/interop/test_foxglove_live.py): emulator and nonfragile H∞
//! daemon, `SECONDS` simulated, every state published on `SERVICE` and written to `OUT` (one
//! JSON line each, the JSON `rig log` writes); prints one JSON line: states published, failed,
//! and a digest of the commands the emulator applied (bit for bit).
//!
//! With `--paced`, each state is published no earlier than its cycle's time after the start
//! (1 kHz, as a daemon publishes), instead of as fast as the lockstep loop runs.
//!
//! Usage: state_loop SERVICE SECONDS OUT [--paced]
#![allow(clippy::unwrap_used, clippy::expect_used)] // tool code: a panic is a failed run

use std::hash::Hasher;
use std::io::Write;
use std::path::Path;

use rig::daemon::config::ControllerChoice;
use rig::daemon::publish::{StatePublisher, StateSink};
use rig::daemon::state::RigState;

struct PublishAndKeep {
    publisher: StatePublisher,
    out: std::io::BufWriter<std::fs::File>,
    /// `(start, states so far)` when paced.
    paced: Option<(std::time::Instant, u32)>,
}

impl StateSink for PublishAndKeep {
    fn publish(&mut self, s: &RigState) {
        if let Some((t0, n)) = &mut self.paced {
            let due = *t0 + std::time::Duration::from_millis(u64::from(*n));
            if let Some(wait) = due.checked_duration_since(std::time::Instant::now()) {
                std::thread::sleep(wait);
            }
            *n += 1;
        }
        self.publisher.publish(s);
        serde_json::to_writer(&mut self.out, s).unwrap();
        self.out.write_all(b"\n").unwrap();
    }
    fn counts(&self) -> rig::daemon::publish::PublishCounts {
        self.publisher.counts()
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    assert!(
        args.len() == 4 || (args.len() == 5 && args[4] == "--paced"),
        "usage: state_loop SERVICE SECONDS OUT [--paced]"
    );
    let (service, seconds, out) = (&args[1], args[2].parse::<f64>().unwrap(), Path::new(&args[3]));
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let cfg = rig::study::sim::run_config(
        &root.join("rig/config/default.toml"),
        ControllerChoice::NonfragileHinf,
        plant_emulator::vehicle::ActuatorKind::MrDamper,
        &root.join("gains/default"),
    )
    .unwrap();
    let o = rig::study::sim::SimOptions {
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
        fmu: None,
    };
    let mut sink = PublishAndKeep {
        publisher: StatePublisher::new(service).unwrap(),
        out: std::io::BufWriter::new(std::fs::File::create(out).unwrap()),
        paced: (args.len() == 5).then(|| (std::time::Instant::now(), 0)),
    };
    let outcome = rig::study::sim::closed_loop(&cfg, cfg.law.clone(), o.plant().unwrap(), &mut sink).unwrap();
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
