//! Any damper bench table (CSV): parsed or refused; a parsed table gives finite forces and
//! currents inside its own range at any finite speed and force.
#![no_main]
use libfuzzer_sys::fuzz_target;
use rig::daemon::semiactive::DamperTable;

fuzz_target!(|data: &[u8]| {
    if data.len() < 16 {
        return;
    }
    let (q, csv) = data.split_at(16);
    let Ok(text) = std::str::from_utf8(csv) else { return };
    let Ok(t) = DamperTable::from_csv(text) else { return };
    let speed = f64::from(i32::from_le_bytes(q[0..4].try_into().unwrap())) * 1e-6;
    let force = f64::from(i32::from_le_bytes(q[4..8].try_into().unwrap())) * 1e-2;
    let current = f64::from(i32::from_le_bytes(q[8..12].try_into().unwrap())) * 1e-6;
    let (lo, hi) = t.current_range();
    let i = t.current_for(speed, force);
    assert!(i.is_finite() && i >= lo && i <= hi, "current {i} outside [{lo}, {hi}]");
    assert!(t.force(speed, current).is_finite());
});
