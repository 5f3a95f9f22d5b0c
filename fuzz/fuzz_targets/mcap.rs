//! Any file given to `rig decode`, `replay`, `convert` or `report` as MCAP: an error or a
//! content, never a panic or an allocation abort (a flipped length field once asked for
//! 3.7e18 bytes).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = std::env::temp_dir().join(format!("railrig-fuzz-{}.mcap", std::process::id()));
    std::fs::write(&path, data).expect("temp file");
    if let Ok(c) = rig::recording::mcapfile::read(&path) {
        assert!(c.frames.len() + c.states.len() + c.plant.len() <= data.len());
    }
});
