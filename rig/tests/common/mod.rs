//! Shared by the daemon tests: configs derived from rig/config/default.toml, and the closed
//! loop of emulator and daemon over the in-process bus in lockstep.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};

use plant_emulator::emulator::TickRecord;
use plant_emulator::track::TrackKind;
use plant_emulator::{LateralDampers, PlantConfig, Vehicle};
use rig::daemon::config::DaemonConfig;
use rig::daemon::core::Counters;
use rig::daemon::publish::StateSink;
use rig::daemon::state::RigState;

pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

/// The default config with `edits` applied (dotted keys), publishing off, on `mem:`.
pub fn config(controller: &str, edits: &[(&str, toml::Value)]) -> DaemonConfig {
    // The LQ baseline takes the conventional designs' models.
    let kind = if matches!(controller, "hinf" | "lq") { "hinf" } else { "nonfragile" };
    let mut all: Vec<(&str, toml::Value)> = vec![
        ("bus.spec", "mem:test".into()),
        ("publish.enabled", false.into()),
        ("control.controller", controller.into()),
        ("control.gains_yaw", format!("../../gains/default/{kind}_yaw.toml").into()),
        ("control.gains_lateral", format!("../../gains/default/{kind}_lateral.toml").into()),
    ];
    all.extend(rig::study::sim::lockstep_edits());
    all.extend(edits.iter().cloned());
    DaemonConfig::load_with(&root().join("rig/config/default.toml"), &all).unwrap()
}

/// A sink that keeps every state.
#[derive(Default)]
pub struct Keep(pub Vec<RigState>);
impl StateSink for Keep {
    fn publish(&mut self, s: &RigState) {
        self.0.push(*s);
    }
    fn counts(&self) -> rig::daemon::publish::PublishCounts {
        rig::daemon::publish::PublishCounts { published: self.0.len() as u64, ..Default::default() }
    }
}

/// A sink that keeps nothing: the library's own.
#[allow(unused_imports)] // not every test file uses it
pub use rig::daemon::publish::NoSink as NoSinkKeep;

/// What a closed-loop run gave.
pub struct LoopRun {
    pub records: Vec<TickRecord>,
    pub commands: Vec<(u8, [f64; 2])>,
    pub counters: Counters,
    pub failsafe_entries: u32,
    pub latency_p50_ns: u64,
    pub latency_p99_ns: u64,
    pub emulator: plant_emulator::emulator::Summary,
}

impl LoopRun {
    /// r.m.s. and max |.| of the car-body lateral acceleration after `skip_s`.
    pub fn lateral(&self, skip_s: f64) -> (f64, f64) {
        let a: Vec<f64> = self.records.iter().skip((skip_s * 1000.0) as usize).map(|r| r.body.lateral_mps2).collect();
        (plant_emulator::comfort::rms(&a), plant_emulator::comfort::max_abs(&a))
    }
}

/// Emulator and daemon in one thread over the in-process bus, lockstep, `seconds` at 300 km/h
/// on German low-interference track (`rig::study::sim::closed_loop`, which `rig sim` runs).
pub fn closed_loop<S: StateSink>(cfg: &DaemonConfig, seconds: f64, seed: u64, sink: &mut S) -> LoopRun {
    let v = Vehicle::default_vehicle();
    let plant = PlantConfig::new(v, TrackKind::parse("low").unwrap(), seed, seconds, LateralDampers::SemiActive);
    let mut commands = Vec::new();
    let mut tap = CommandTap { inner: sink, commands: &mut commands };
    let o = rig::study::sim::closed_loop(cfg, cfg.law.clone(), plant, &mut tap).unwrap();
    LoopRun {
        records: o.records,
        commands,
        counters: o.counters,
        failsafe_entries: o.failsafe_entries,
        latency_p50_ns: o.latency_p50_ns,
        latency_p99_ns: o.latency_p99_ns,
        emulator: o.emulator,
    }
}

struct CommandTap<'a, S: StateSink> {
    inner: &'a mut S,
    commands: &'a mut Vec<(u8, [f64; 2])>,
}
impl<S: StateSink> StateSink for CommandTap<'_, S> {
    fn publish(&mut self, s: &RigState) {
        self.commands.push((s.mode, s.current_cmd_a));
        self.inner.publish(s);
    }
    fn counts(&self) -> rig::daemon::publish::PublishCounts {
        self.inner.counts()
    }
}
