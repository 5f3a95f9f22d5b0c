//! The daemon in closed loop with the plant emulator over the in-process bus (the same encoded
//! frames as on vcan), lockstep, 60 s at 300 km/h on German low-interference track, the same
//! track seed for every controller.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is a failed check

mod common;

use common::{NoSinkKeep, closed_loop, config};

#[test]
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
    let passive = rows[0].1;
    for (c, rms, max) in &rows[1..] {
        println!(
            "{c:<20} vs passive: r.m.s. {:+.1} %, max {:+.1} %",
            100.0 * (rms / passive - 1.0),
            100.0 * (max / rows[0].2 - 1.0)
        );
    }
    assert!(rows[3].1 < 0.97 * passive, "H-inf {} vs passive {passive}", rows[3].1);
    assert!(rows[4].1 < 0.97 * passive, "nonfragile H-inf {} vs passive {passive}", rows[4].1);
    assert!(rows[2].1 < 0.9 * passive, "continuous skyhook {} vs passive {passive}", rows[2].1);
    // The baselines: the LQ gains of the H∞ designs' models, through the same realisation, beat
    // the passive car; the hybrid skyhook–groundhook at α = 0.5 rides worse than the pure skyhook
    // (α = 1) — its groundhook half damps the bogie by pushing on the body, the trade the
    // literature states (measured: worse than passive too, docs/daemon.md).
    assert!(rows[5].1 < 0.97 * passive, "LQ {} vs passive {passive}", rows[5].1);
    assert!(rows[6].1 > rows[2].1, "hybrid skyhook-groundhook {} vs continuous skyhook {}", rows[6].1, rows[2].1);
    // The ranking against continuous skyhook, printed (docs/study.md).
    for (c, rms, _) in &rows[3..] {
        println!("{c:<26} vs continuous skyhook: r.m.s. {:+.1} %", 100.0 * (rms / rows[2].1 - 1.0));
    }
}
