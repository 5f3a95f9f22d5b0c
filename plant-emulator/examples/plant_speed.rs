//! Steps the MR-damper plant for a while (profiling: `perf record`, `valgrind --tool=callgrind`):
//! `cargo run --release -p plant-emulator --example plant_speed -- exponential:2 10`.
#![allow(clippy::unwrap_used)]
use plant_emulator::track::TrackKind;
use plant_emulator::{Integrator, LateralDampers, Plant, PlantConfig, Vehicle};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let integ = Integrator::parse(args.get(1).map(String::as_str).unwrap_or("exponential:2")).unwrap();
    let secs: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(10.0);
    let mut cfg = PlantConfig::new(
        Vehicle::default_vehicle(),
        TrackKind::parse("low").unwrap(),
        1,
        secs,
        LateralDampers::SemiActive,
    );
    cfg.integrator = integ;
    let mut p = Plant::new(cfg);
    let t0 = std::time::Instant::now();
    let mut acc = 0.0;
    for _ in 0..(secs * 1000.0) as usize {
        p.set_currents([0.8, 0.8]);
        p.step();
        acc += p.body_accelerations().lateral_mps2.powi(2);
    }
    let wall = t0.elapsed().as_secs_f64();
    println!(
        "{integ}: {secs} s in {wall:.3} s = {:.0}x real time (rms {:.4})",
        secs / wall,
        (acc / (secs * 1000.0)).sqrt()
    );
}
