//! Every commanded current goes through the configured limits, whatever law made it:
//! with limits below the DBC range, each law's commands stay in [min, max] and move at most
//! `max_current_step_a` per active cycle. Before, a law that asked for currents directly
//! (`Demand::Current`) was only clamped to the DBC's 0 … 2 A.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

mod common;

use plant_emulator::track::TrackKind;
use plant_emulator::{LateralDampers, PlantConfig, Vehicle};
use rig::daemon::config::dbc_current_range;
use rig::daemon::laws::Law;

const MIN_A: f64 = 0.1;
const MAX_A: f64 = 1.0;
const STEP_A: f64 = 0.05;

fn limited(controller: &str) -> rig::daemon::config::DaemonConfig {
    common::config(
        controller,
        &[
            ("limits.min_current_a", MIN_A.into()),
            ("limits.max_current_a", MAX_A.into()),
            ("limits.max_current_step_a", STEP_A.into()),
            ("limits.passive_current_a", 0.6.into()),
        ],
    )
}

fn commands(cfg: &rig::daemon::config::DaemonConfig, law: Law) -> Vec<(u8, [f64; 2])> {
    let plant = PlantConfig::new(
        Vehicle::default_vehicle(),
        TrackKind::parse("low").unwrap(),
        3,
        4.0,
        LateralDampers::SemiActive,
    );
    let mut keep = common::Keep::default();
    rig::study::sim::closed_loop(cfg, law, plant, &mut keep).unwrap();
    keep.0.iter().map(|s| (s.mode, s.current_cmd_a)).collect()
}

#[test]
fn every_law_is_held_to_the_configured_limits() {
    let active = dbc::RigMode::Active.raw() as u8;
    let mut laws: Vec<(String, rig::daemon::config::DaemonConfig, Law)> = Vec::new();
    for c in ["skyhook_on_off", "skyhook_continuous", "hinf", "nonfragile_hinf"] {
        let cfg = limited(c);
        let law = cfg.law.clone();
        laws.push((c.to_string(), cfg, law));
    }
    // The passive law commands its configured current (Passive mode, never Active).
    let cfg = limited("passive");
    let law = cfg.law.clone();
    laws.push(("passive".into(), cfg, law));
    for (name, cfg, law) in laws {
        let cmds = commands(&cfg, law);
        let active_cycles = cmds.iter().filter(|c| c.0 == active).count();
        if name == "passive" {
            assert!(cmds.iter().all(|c| c.1 == [0.6, 0.6]), "{name}: {:?}", &cmds[..5]);
        } else {
            assert!(active_cycles > 2000, "{name}: only {active_cycles} active cycles");
        }
        // Every command, in every mode, within the configured range.
        let (lo, hi) =
            cmds.iter().flat_map(|c| c.1).fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| (l.min(x), h.max(x)));
        let max_step = cmds
            .windows(2)
            .filter(|w| w[0].0 == active && w[1].0 == active)
            .flat_map(|w| [0, 1].map(|i| (w[1].1[i] - w[0].1[i]).abs()))
            .fold(0.0, f64::max);
        println!("{name}: {active_cycles} active cycles, current {lo:.3} … {hi:.3} A, largest step {max_step:.4} A");
        // The codec quantises to 1 mA.
        assert!(lo >= MIN_A - 1e-3 && hi <= MAX_A + 1e-3, "{name}: {lo} … {hi} outside [{MIN_A}, {MAX_A}]");
        assert!(max_step <= STEP_A + 1e-3, "{name}: step {max_step} > {STEP_A}");
    }
}

#[test]
fn a_limit_outside_the_dbc_range_is_refused_citing_both() {
    let (lo, hi) = dbc_current_range();
    assert_eq!((lo, hi), (dbc::DamperCommand::CURRENT_FRONT_A_MIN, dbc::DamperCommand::CURRENT_FRONT_A_MAX));
    for (field, v) in
        [("limits.max_current_a", hi + 0.5), ("limits.min_current_a", lo - 0.1), ("limits.max_current_a", f64::NAN)]
    {
        let err = rig::daemon::config::DaemonConfig::load_with(
            &common::root().join("rig/config/default.toml"),
            &[(field, v.into())],
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains(field) && err.contains(&format!("[{lo}, {hi}] A")) && err.contains("DamperCommand"),
            "{err}"
        );
    }
}

/// An installed binary must not point into the tree it was built in: no
/// `CARGO_MANIFEST_DIR` path in the `rig` binary, and defaults relative to the working directory.
#[test]
fn the_binary_holds_no_source_tree_path() {
    let bin = std::fs::read(env!("CARGO_BIN_EXE_rig")).unwrap();
    let dir = env!("CARGO_MANIFEST_DIR").as_bytes();
    let found = bin.windows(dir.len()).position(|w| w == dir);
    assert!(found.is_none(), "{} found in the rig binary at byte {found:?}", env!("CARGO_MANIFEST_DIR"));
    let help = std::process::Command::new(env!("CARGO_BIN_EXE_rig")).args(["sim", "--help"]).output().unwrap();
    let help = String::from_utf8_lossy(&help.stdout);
    assert!(help.contains("[default: rig/config/default.toml]"), "{help}");
}

/// The one path every commanded current takes: clamped to the range, rate-limited, and a
/// non-finite request holds the last current. (A law that asks for currents directly in Active
/// mode goes through it too: `core.rs`, `Demand::Current`.)
#[test]
fn realiser_command_applies_range_and_rate() {
    use rig::daemon::semiactive::{CurrentLimits, Realiser};
    let mut r = Realiser::new(CurrentLimits { min_a: MIN_A, max_a: MAX_A, max_step_a: STEP_A }, 0.6);
    let mut last = 0.6;
    for target in [1.9, 1.9, 5.0, f64::NAN, f64::INFINITY, 0.0, -3.0, 0.6] {
        for _ in 0..30 {
            let c = r.command(target);
            assert!((MIN_A..=MAX_A).contains(&c), "{target}: {c}");
            assert!((c - last).abs() <= STEP_A + 1e-12, "{target}: {last} -> {c}");
            if !target.is_finite() {
                assert_eq!(c, last);
            }
            last = c;
        }
    }
    assert_eq!(last, 0.6);
}
