//! The inverse damper model calibrated from the emulated damper's test-bench table, the way the
//! daemon will use it: the table parses, is monotone, and inverting it recovers the current that
//! produced each measured force.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use plant_emulator::Vehicle;
use plant_emulator::damper::{Damper, characterise, table_csv};
use rig::daemon::semiactive::DamperTable;

#[test]
fn bench_table_of_the_emulated_damper_inverts() {
    let d = Damper::new(&Vehicle::default_vehicle().mr_damper);
    let currents: Vec<f64> = (0..=8).map(|k| k as f64 * 0.25).collect();
    let velocities = [0.01, 0.02, 0.05, 0.1, 0.2];
    let points = characterise(&d, &currents, &velocities);
    let table = DamperTable::from_csv(&table_csv(&points)).unwrap();
    assert_eq!(table.current_range(), (0.0, 2.0));
    let mut worst = 0.0f64;
    for p in &points {
        let i = table.current_for(p.velocity_mps, p.force_n);
        worst = worst.max((i - p.current_a).abs());
    }
    println!("worst current error inverting the bench points: {worst:.2e} A");
    assert!(worst < 2e-3, "{worst}");
    // Between grid currents the inverse interpolates: half-way forces give half-way currents.
    let f = 0.5 * (table.force(0.05, 0.5) + table.force(0.05, 0.75));
    let i = table.current_for(0.05, f);
    assert!((i - 0.625).abs() < 1e-6, "{i}");
}
