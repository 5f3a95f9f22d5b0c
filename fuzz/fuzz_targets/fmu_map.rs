//! Any map file against railrig's own vehicle FMU's description (both actuator kinds): checked
//! or refused with the key, never a panic; a checked map's step divides the tick and its
//! scales are finite and non-zero.
#![no_main]
use libfuzzer_sys::fuzz_target;
use plant_emulator::fmu_export::{ExportSpec, model_description};
use plant_emulator::fmu_map::FmuMap;
use plant_emulator::vehicle::ActuatorKind;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    for actuator in [ActuatorKind::MrDamper, ActuatorKind::Active] {
        let spec = ExportSpec { vehicle_toml: String::new(), actuator, speed_m_per_s: 83.3, duration_s: 60.0 };
        let Ok(md) = plant_emulator::fmu::ModelDescription::parse(&model_description(&spec)) else {
            panic!("the exported description does not parse")
        };
        let force = actuator.is_force_commanded();
        if let Ok(map) = FmuMap::parse(text, std::path::Path::new("fuzz.map.toml"), &md, force, 1e-3) {
            assert!(map.steps_per_tick >= 1);
            assert!((map.step_s * f64::from(map.steps_per_tick) - 1e-3).abs() < 1e-12);
            for b in map.sensors.iter().chain(&map.commands).chain(&map.truth) {
                assert!(b.scale.is_finite() && b.scale != 0.0 && b.offset.is_finite());
            }
        }
    }
});
