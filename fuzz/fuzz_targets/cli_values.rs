//! Every command-line value parsed beyond a clap type: bus URIs, ID filters, replay maps,
//! controller names, track specs, EN 50159 threat plans, `--set`, `--perturb`, durations. Each
//! is a value or an error; none panics, overflows or wraps.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if data.len() >= 8 {
        let s = f64::from_le_bytes(data[..8].try_into().unwrap());
        for min in [0.0, 1.0] {
            if let Ok(d) = rig::cli::secs_in("--for", s, min) {
                assert!(d.as_secs_f64() <= rig::cli::MAX_DURATION_S + 1.0);
                let _ = std::time::Instant::now() + d;
            }
        }
    }
    let Ok(text) = std::str::from_utf8(data) else { return };
    let _ = dbc::transport::parse_spec(text);
    let _ = rig::recording::parse_filter(text);
    let _ = rig::recording::replay::parse_map(text);
    let _ = rig::study::sim::parse_controller(text);
    let _ = rig::cli::parse_set(text);
    let _ = rig::study::sim::parse_perturbation(text);
    if let Ok(track) = plant_emulator::track::TrackKind::parse(text) {
        let _ = format!("{track:?}");
    }
    if let Ok(plan) = rig::tools::inject::parse_plan(text) {
        assert!(plan.len() <= 1_000_000, "plan of {} steps", plan.len());
    }
});
