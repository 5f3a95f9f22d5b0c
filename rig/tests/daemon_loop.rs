//! The daemon in closed loop with the plant emulator over the in-process bus (the same encoded
//! frames as on vcan), lockstep, 60 s at 300 km/h on German low-interference track, the same
//! track seed for every controller.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

mod common;

use common::{NoSinkKeep, closed_loop, config};

#[test]
#[ignore = "study: 7 closed loops of 60 s (scripts/test.sh runs it: cargo test -- --ignored)"]
fn every_controller_closes_the_loop_and_hinf_beats_passive() {
    let mut rows = Vec::new();
    for c in [
        "passive",
        "skyhook_on_off",
        "skyhook_continuous",
        "hinf",
        "nonfragile_hinf",
        "lq",
        "hybrid_skyhook_groundhook",
    ] {
        let cfg = config(c, &[]);
        let run = closed_loop(&cfg, 60.0, 11, &mut NoSinkKeep);
        let (rms, max) = run.lateral(3.0);
        println!(
            "{c:<20} lateral rms {rms:.4} m/s^2, max {max:.4} m/s^2; cycles {}, fail-safe entries {}, latency p50 {:.1} us p99 {:.1} us; {}",
            run.counters.cycles,
            run.failsafe_entries,
            run.latency_p50_ns as f64 / 1e3,
            run.latency_p99_ns as f64 / 1e3,
            run.emulator
        );
        // Every tick got its command from the daemon, none rejected, none fail-safe.
        assert_eq!(run.emulator.ticks, 60_000, "{c}");
        assert_eq!(run.emulator.commands_ok, 60_000, "{c}: {}", run.emulator);
        assert_eq!(run.emulator.commands_rejected, 0, "{c}");
        // The one fail-safe entry is the shutdown cycle at the end, commanding the passive current.
        assert_eq!(run.failsafe_entries, 1, "{c}");
        assert_eq!(run.commands.len(), 60_001, "{c}");
        assert_eq!(run.commands[60_000], (dbc::RigMode::FailSafe as u8, [0.6, 0.6]), "{c}");
        assert_eq!(
            run.counters.e2e_errors + run.counters.implausible + run.counters.missing,
            0,
            "{c}: {:?}",
            run.counters
        );
        // Active after the warm-up (1000 cycles); the passive law stays passive.
        let want = if c == "passive" { dbc::RigMode::Passive } else { dbc::RigMode::Active };
        assert!(run.commands[1000..60_000].iter().all(|(m, _)| *m == want as u8), "{c}");
        rows.push((c, rms, max));
    }
    let rms = |name: &str| rows.iter().find(|r| r.0 == name).map(|r| r.1).unwrap();
    let passive = rms("passive");
    let passive_max = rows.iter().find(|r| r.0 == "passive").map(|r| r.2).unwrap();
    for (c, rms, max) in rows.iter().filter(|r| r.0 != "passive") {
        println!(
            "{c:<20} vs passive: r.m.s. {:+.1} %, max {:+.1} %",
            100.0 * (rms / passive - 1.0),
            100.0 * (max / passive_max - 1.0)
        );
    }
    assert!(rms("hinf") < 0.97 * passive, "H-inf {} vs passive {passive}", rms("hinf"));
    assert!(
        rms("nonfragile_hinf") < 0.97 * passive,
        "nonfragile H-inf {} vs passive {passive}",
        rms("nonfragile_hinf")
    );
    let skyhook = rms("skyhook_continuous");
    assert!(skyhook < 0.9 * passive, "continuous skyhook {skyhook} vs passive {passive}");
    // The baselines: the LQ gains of the H∞ designs' models, through the same realisation, beat
    // the passive car; the hybrid skyhook–groundhook at α = 0.5 rides worse than the pure skyhook
    // (α = 1) — its groundhook half damps the bogie by pushing on the body, the trade the
    // literature states (measured: worse than passive too, docs/daemon.md).
    assert!(rms("lq") < 0.97 * passive, "LQ {} vs passive {passive}", rms("lq"));
    let hybrid = rms("hybrid_skyhook_groundhook");
    assert!(hybrid > skyhook, "hybrid skyhook-groundhook {hybrid} vs continuous skyhook {skyhook}");
    // The ranking against continuous skyhook, printed (docs/study.md).
    for c in ["hinf", "nonfragile_hinf", "lq", "hybrid_skyhook_groundhook"] {
        println!("{c:<26} vs continuous skyhook: r.m.s. {:+.1} %", 100.0 * (rms(c) / skyhook - 1.0));
    }
}
