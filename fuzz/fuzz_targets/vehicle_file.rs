//! Any vehicle file (`--vehicle`): loaded or refused, never a panic, a hang or a NaN model; a
//! loaded vehicle's linear stability (a vehicle of 1e300 geometry once hung in its
//! eigenvalues) is a number, and the critical-speed search over a 10 m/s band ends. (The full
//! 1–200 m/s scan of `passive-report` costs up to 200 eigen-decompositions: 20 s per input under
//! the sanitizer, so the campaign found it "slow", not wrong.)
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(v) = plant_emulator::Vehicle::from_toml_str(text, "fuzz.toml") {
        let margin = plant_emulator::model::stability_margin(&v, 83.3);
        assert!(margin.is_finite(), "stability margin {margin} at 300 km/h");
        if let Some(speed) = plant_emulator::model::critical_speed(&v, 80.0, 90.0) {
            assert!(speed.is_finite() && (80.0..=90.0).contains(&speed), "critical speed {speed}");
        }
    }
});
