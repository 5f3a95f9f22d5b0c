//! Any daemon config text (`rig run --config`): loaded or refused with an error, never a panic
//! or a hang, and a loaded config is inside the documented safety envelope. The path sits
//! beside the checked-in config so that its relative vehicle and gain-file paths resolve.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let path = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../rig/config/fuzz.toml"));
    if let Ok(c) = rig::daemon::config::DaemonConfig::from_toml(text, path) {
        let s = &c.supervision;
        assert!(s.sensor_timeout_cycles >= 1 && s.sensor_timeout_cycles <= 100_000, "{s:?}");
        let l = &c.limits;
        assert!(l.max_a.is_finite() && l.max_a >= l.min_a && l.max_step_a > 0.0 && l.max_step_a.is_finite(), "{l:?}");
    }
});
