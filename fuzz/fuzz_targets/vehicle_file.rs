//! Any vehicle file (`--vehicle`): loaded or refused, never a panic, a hang or a NaN model; a
//! loaded vehicle's critical-speed search (the hang of issue 16 at 1e300 geometry) ends.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(v) = plant_emulator::Vehicle::from_toml_str(text, "fuzz.toml") {
        if let Some(speed) = plant_emulator::model::critical_speed(&v, 1.0, 200.0) {
            assert!(speed.is_finite(), "critical speed {speed}");
        }
    }
});
