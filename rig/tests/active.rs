//! The daemon with an active actuator (the paper's setting): force commands within the configured range
//! and rate, zero force outside Active, the active setting's gain files only, and the
//! divergence rule catching an unstable gain on the in-process bus within its stated cycles.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

mod common;

use dbc::RigMode;
use plant_emulator::track::TrackKind;
use plant_emulator::vehicle::ActuatorKind;
use plant_emulator::{LateralDampers, PlantConfig, Vehicle};
use rig::daemon::config::{ConfigError, DaemonConfig};
use rig::daemon::laws::Law;
use rig::daemon::state::fault;

fn active_config(controller: &str, extra: &[(&str, toml::Value)]) -> Result<DaemonConfig, ConfigError> {
    let kind = if controller == "hinf" { "hinf" } else { "nonfragile" };
    let mut edits: Vec<(&str, toml::Value)> = vec![
        ("bus.spec", "mem:test".into()),
        ("publish.enabled", false.into()),
        ("control.controller", controller.into()),
        ("actuator.kind", "active".into()),
        ("control.gains_yaw", format!("../../gains/active/{kind}_yaw.toml").into()),
        ("control.gains_lateral", format!("../../gains/active/{kind}_lateral.toml").into()),
    ];
    edits.extend(rig::study::sim::lockstep_edits());
    edits.extend(extra.iter().cloned());
    DaemonConfig::load_with(&common::root().join("rig/config/default.toml"), &edits)
}

fn active_plant(seconds: f64) -> PlantConfig {
    let mut v = Vehicle::default_vehicle();
    v.actuator.kind = ActuatorKind::Active;
    PlantConfig::new(v, TrackKind::parse("low").unwrap(), 3, seconds, LateralDampers::Active)
}

#[test]
fn the_config_takes_the_active_setting_and_refuses_what_does_not_fit() {
    let c = active_config("hinf", &[]).unwrap();
    assert_eq!(c.actuator, rig::daemon::config::ActuatorChoice::Active);
    // The passive damper the actuator works beside is the vehicle file's C2y.
    assert_eq!(c.active.passive_damping_ns_per_m, 26_000.0);
    // Semi-active gain files keep another C2y: refused, with the reason.
    let e = active_config("hinf", &[("control.gains_yaw", "../../gains/default/hinf_yaw.toml".into())]).unwrap_err();
    assert!(e.to_string().contains("other actuator setting"), "{e}");
    // A force range beyond the DBC's, citing both.
    let e = active_config("hinf", &[("actuator.max_force_n", 40_000.0.into())]).unwrap_err().to_string();
    assert!(e.contains("actuator.max_force_n = 40000") && e.contains("[-32767, 32767] N"), "{e}");
    let e = active_config("hinf", &[("actuator.max_force_step_n", 0.0.into())]).unwrap_err().to_string();
    assert!(e.contains("actuator.max_force_step_n"), "{e}");
    let e = active_config("hinf", &[("actuator.divergence_window_cycles", 1.into())]).unwrap_err().to_string();
    assert!(e.contains("divergence_window_cycles"), "{e}");
}

#[test]
fn forces_stay_in_range_and_rate_and_are_zero_outside_active() {
    let max_n = 3000.0;
    let step_n = 50.0;
    let cfg = active_config(
        "skyhook_continuous",
        &[("actuator.max_force_n", max_n.into()), ("actuator.max_force_step_n", step_n.into())],
    )
    .unwrap();
    let mut keep = common::Keep::default();
    let out = rig::study::sim::closed_loop(&cfg, cfg.law.clone(), active_plant(4.0), &mut keep).unwrap();
    let active = RigMode::Active as u8;
    let states = &keep.0;
    assert!(states.iter().filter(|s| s.mode == active).count() > 2000);
    let mut saturated = 0;
    for w in states.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        assert_eq!(b.current_cmd_a, [0.0, 0.0], "no current with an active actuator");
        if b.mode != active {
            assert_eq!(b.force_cmd_n, [0.0, 0.0], "cycle {}: mode {}", b.cycle, b.mode);
            continue;
        }
        for i in 0..2 {
            assert!(b.force_cmd_n[i].abs() <= max_n, "cycle {}: {:?}", b.cycle, b.force_cmd_n);
            if a.mode == active {
                assert!((b.force_cmd_n[i] - a.force_cmd_n[i]).abs() <= step_n + 1e-9, "cycle {}", b.cycle);
            }
            saturated += usize::from(b.force_cmd_n[i].abs() == max_n);
        }
    }
    assert!(saturated > 0, "the limit was never reached: the test would not see a bypass");
    // The emulator applied what was sent (the drivers saw every command).
    assert_eq!(out.emulator.commands_rejected, 0);
    assert!(out.records.iter().skip(1500).all(|r| r.force_commands_n.iter().all(|f| f.abs() <= max_n)));
}

#[test]
fn an_unstable_gain_is_caught_by_the_divergence_rule_within_its_cycles() {
    let cfg = active_config("hinf", &[]).unwrap();
    let Law::HInf { kind, yaw_kind, k_yaw, c2y, .. } = cfg.law.clone() else { panic!("an H-inf law") };
    // Positive feedback of the body's lateral velocity, twice the passive damping: the loop
    // injects energy at the body mode, as a badly broken gain would.
    let unstable = Law::HInf {
        kind,
        yaw_kind,
        k_yaw,
        k_lateral: [4.0 * c2y, 0.0, 0.0, 0.0],
        c2y,
        shaped: None,
        lpv: None,
        lq: false,
    };
    let mut keep = common::Keep::default();
    rig::study::sim::closed_loop(&cfg, unstable, active_plant(8.0), &mut keep).unwrap();
    let s = &keep.0;
    let max_n = cfg.active.limits.max_n;
    let first_saturated = s.iter().position(|x| x.force_cmd_n.iter().any(|f| f.abs() == max_n)).expect("saturates");
    // A first touch of the limit starts the clock: the rule then has its stated cycles.
    let caught = s.iter().position(|x| x.faults & fault::DIVERGENCE != 0).expect("the divergence rule fires");
    let d = cfg.active.divergence;
    let bound = ((d.windows + 1) * d.window_cycles) as usize;
    println!(
        "first saturated command at cycle {first_saturated}, divergence fault at {caught}: {} cycles later (bound {bound})",
        caught.saturating_sub(first_saturated)
    );
    assert!(
        caught > first_saturated && caught - first_saturated <= bound,
        "saturated at {first_saturated}, caught at {caught}, bound {bound}"
    );
    // It is the cause of the fail-safe entry, and the actuator goes to zero force at once.
    assert_eq!(s[caught].mode, RigMode::FailSafe as u8, "{:?}", s[caught]);
    assert_eq!(s[caught].force_cmd_n, [0.0, 0.0]);
    assert!(s[..caught].iter().all(|x| x.mode != RigMode::FailSafe as u8), "an earlier fault went first");
}
