//! Any `modelDescription.xml` text (an FMU is somebody else's archive): read or refused, never a
//! panic or an expansion; a read description's array sizes are numbers or errors, and its
//! nearest-name search ends.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(md) = plant_emulator::fmu::ModelDescription::parse(text) else { return };
    for v in &md.variables {
        if let Ok(n) = md.value_count(v) {
            assert!(n <= 1 << 24, "{} values", n);
        }
    }
    let _ = md.nearest_names("body_accel_front_mps2", |_| true, 3);
});
