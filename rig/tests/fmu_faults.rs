//! An FMU plant that fails: a step that returns Error (with the FMU's own logged reason), an
//! output that turns NaN, a model that ends the simulation. Each ends its run with a clear
//! message; the emulator says `Fault` on the bus and the controller goes fail-safe, as for a
//! dead plant; in `rig sim` the other runs are still made and the failure names its run.
//!
//! A crash (SIGSEGV in the FMU's code) or a hang in `doStep` can only be survived with the FMU
//! in a child process (`rig sim`'s default): the run ends with the signal or the wall limit
//! named, and the other runs complete.
//!
//! The FMU is `tests/fmu/faulty.c`, built here with the system C compiler.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use std::path::{Path, PathBuf};
use std::process::Command;

use rig::daemon::config::ControllerChoice;
use rig::daemon::publish::{PublishCounts, StateSink};
use rig::daemon::state::RigState;

#[path = "fmu/support.rs"]
mod support;
use support::{faulty_fmu, map};

struct States(Vec<RigState>);
impl StateSink for States {
    fn publish(&mut self, s: &RigState) {
        self.0.push(*s);
    }
    fn counts(&self) -> PublishCounts {
        PublishCounts::default()
    }
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

/// One closed loop of the passive law on the faulty FMU, in this process: its outcome and the
/// daemon's states.
fn run(fault: i32) -> (rig::study::sim::LoopOutcome, Vec<RigState>) {
    run_hosted(fault, None)
}

/// [`run`], with the FMU in a child process (the `rig` binary as its host) if `limit` is given.
fn run_hosted(fault: i32, limit: Option<std::time::Duration>) -> (rig::study::sim::LoopOutcome, Vec<RigState>) {
    let config = root().join("rig/config/default.toml");
    let kind = plant_emulator::vehicle::ActuatorKind::MrDamper;
    let gains = rig::study::sim::gain_dir_for(&config, kind).unwrap();
    let cfg = rig::study::sim::run_config(&config, ControllerChoice::Passive, kind, &gains).unwrap();
    let choice = rig::study::sim::FmuChoice { fmu: faulty_fmu(), map: map(fault), isolate: None };
    let mut setup = choice.open(false, "low").unwrap();
    setup.host = limit.map(|l| (PathBuf::from(env!("CARGO_BIN_EXE_rig")), l));
    let vehicle = plant_emulator::Vehicle::default_vehicle();
    let lateral = plant_emulator::LateralDampers::of_vehicle(&vehicle);
    let plant = plant_emulator::PlantConfig::new(vehicle, plant_emulator::track::TrackKind::Straight, 1, 2.0, lateral);
    let mut sink = States(Vec::new());
    let out = rig::study::sim::closed_loop_fmu(&cfg, cfg.law.clone(), plant, &setup, &mut sink).unwrap();
    (out, sink.0)
}

#[test]
fn a_healthy_fmu_runs_to_the_end() {
    let (out, states) = run(0);
    assert!(out.plant_fault.is_none());
    assert_eq!(out.records.len(), 2000);
    assert!(
        states.iter().all(
            |s| s.mode != dbc::RigMode::FailSafe.raw() as u8 || s.faults & rig::daemon::state::fault::SHUTDOWN != 0
        )
    );
}

fn assert_failed_at_50_ms_and_failsafe(out: &rig::study::sim::LoopOutcome, states: &[RigState], reason: &str) {
    let f = out.plant_fault.as_ref().expect("the run should have failed");
    assert!((f.time_s - 0.05).abs() < 1.5e-3, "failed at {} s", f.time_s);
    assert!(f.to_string().contains(reason), "{f}");
    // Stopped there: about 50 ticks recorded, not 2000.
    assert!((49..=51).contains(&out.records.len()), "{} ticks", out.records.len());
    // The controller met a dead plant: its last cycle before the shutdown one is fail-safe
    // for a sensor timeout.
    let last = states.iter().rev().find(|s| s.faults & rig::daemon::state::fault::SHUTDOWN == 0).unwrap();
    assert_eq!(last.mode, dbc::RigMode::FailSafe.raw() as u8, "{last:?}");
    assert_ne!(last.faults & rig::daemon::state::fault::SENSOR_TIMEOUT, 0);
}

#[test]
fn a_step_that_returns_error_ends_the_run_with_the_fmus_reason() {
    let (out, states) = run(1);
    assert_failed_at_50_ms_and_failsafe(&out, &states, "fmi2DoStep returned Error");
    assert!(out.plant_fault.unwrap().reason.contains("the solver did not converge"), "the FMU's logged reason is lost");
}

#[test]
fn a_nan_output_ends_the_run() {
    let (out, states) = run(2);
    assert_failed_at_50_ms_and_failsafe(&out, &states, "the FMU's output s0 is NaN");
}

#[test]
fn a_model_that_ends_the_simulation_ends_the_run() {
    let (out, states) = run(3);
    assert_failed_at_50_ms_and_failsafe(&out, &states, "the FMU ended the simulation at t = 0.05");
}

#[test]
fn in_a_child_process_the_same_faults_end_the_run_the_same_way() {
    let limit = Some(std::time::Duration::from_secs(10));
    let (out, states) = run_hosted(1, limit);
    assert_failed_at_50_ms_and_failsafe(&out, &states, "the solver did not converge");
    let (out, states) = run_hosted(2, limit);
    assert_failed_at_50_ms_and_failsafe(&out, &states, "the FMU's output s0 is NaN");
    let (healthy, _) = run_hosted(0, limit);
    let (local, _) = run(0);
    assert_eq!(healthy.records, local.records, "the child process changed the plant's figures");
}

#[test]
fn a_crash_in_the_fmu_ends_its_run_with_the_signal_named() {
    let (out, states) = run_hosted(5, Some(std::time::Duration::from_secs(10)));
    assert_failed_at_50_ms_and_failsafe(&out, &states, "the FMU crashed: its process died of signal 11 (SIGSEGV)");
}

#[test]
fn a_hang_in_do_step_ends_its_run_at_the_wall_limit() {
    let t0 = std::time::Instant::now();
    let (out, states) = run_hosted(4, Some(std::time::Duration::from_millis(500)));
    assert_failed_at_50_ms_and_failsafe(
        &out,
        &states,
        "the FMU's doStep did not return within 0.500 s of wall time (a hang): its process was killed",
    );
    assert!(t0.elapsed() < std::time::Duration::from_secs(30), "{:?}", t0.elapsed());
}

/// `rig sim` of the passive and continuous skyhook laws on the faulty FMU with `map`, from
/// another working directory: its exit code, its standard error, and whether the passive run's
/// file was written.
fn rig_sim_on(map: PathBuf, name: &str) -> (Option<i32>, String, bool) {
    let out_dir = std::env::temp_dir().join(format!("railrig-{name}-{}", std::process::id()));
    let r = Command::new(env!("CARGO_BIN_EXE_rig"))
        .current_dir(std::env::temp_dir())
        .args(["sim", "--controllers", "passive,skyhook_continuous", "--duration", "13", "--config"])
        .arg(root().join("rig/config/default.toml"))
        .arg("--plant")
        .arg(format!("fmu:{}", faulty_fmu().display()))
        .arg("--fmu-map")
        .arg(map)
        .arg("--out")
        .arg(&out_dir)
        .output()
        .unwrap();
    let passive_written = out_dir.join("passive.mcap").is_file();
    let _ = std::fs::remove_dir_all(out_dir);
    (r.status.code(), String::from_utf8_lossy(&r.stderr).into_owned(), passive_written)
}

#[test]
fn rig_sim_makes_the_other_runs_when_one_fmu_crashes() {
    let (code, err, passive_written) = rig_sim_on(map(6), "crash-sim");
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("1 of 2 runs failed (the others completed): skyhook_continuous: the plant failed"), "{err}");
    assert!(err.contains("SIGSEGV"), "{err}");
    assert!(passive_written, "the passive run's file is missing");
}

#[test]
fn rig_sim_names_the_failed_runs_and_exits_non_zero() {
    let (code, err, _) = rig_sim_on(map(1), "faulty-sim");
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("passive: the plant failed at t = 0.05"), "{err}");
    assert!(err.contains("the solver did not converge"), "{err}");
}

/// `rig study` on the faulty FMU that crashes under any law but the passive one: the passive
/// runs are made and written, the others fail with the signal named, and the study exits 1
/// naming them; the runs already made are not run again when the study is started again.
#[test]
fn rig_study_makes_the_other_runs_when_fmus_crash() {
    let dir = std::env::temp_dir().join(format!("railrig-crash-study-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let spec = dir.join("study.toml");
    std::fs::write(
        &spec,
        format!(
            "config = {:?}\nduration_s = 13\ncontrollers = [\"passive\", \"skyhook_continuous\"]\ntracks = [\"low\"]\nseeds = [1, 2]\nfmu = {:?}\nfmu_map = {:?}\n",
            root().join("rig/config/default.toml"),
            faulty_fmu(),
            map(6)
        ),
    )
    .unwrap();
    let study = |out: &Path| {
        let r = Command::new(env!("CARGO_BIN_EXE_rig")).arg("study").arg(&spec).arg("--out").arg(out).output().unwrap();
        (
            r.status.code(),
            String::from_utf8_lossy(&r.stdout).into_owned(),
            String::from_utf8_lossy(&r.stderr).into_owned(),
        )
    };
    let out = dir.join("out");
    let (code, stdout, err) = study(&out);
    assert_eq!(code, Some(1), "{stdout}{err}");
    assert!(err.contains("2 of 4 runs failed"), "{err}");
    assert!(err.contains("skyhook_continuous") && err.contains("SIGSEGV"), "{err}");
    let files: Vec<String> = std::fs::read_dir(out.join("runs"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(files.iter().filter(|f| f.contains("-passive-") && f.ends_with(".json")).count(), 2, "{files:?}");
    // Again: the two passive runs are found done; only the failed ones run (and fail) again.
    let (code, stdout, err) = study(&out);
    assert_eq!(code, Some(1), "{stdout}{err}");
    assert!(stdout.contains("2 done before (skipped), 2 run now"), "{stdout}");
    // A spec with the FMU but no map is refused before any run, exit 2.
    std::fs::write(&spec, std::fs::read_to_string(&spec).unwrap().replace("fmu_map", "# fmu_map")).unwrap();
    let (code, _, err) = study(&dir.join("out2"));
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("fmu and fmu_map: give both"), "{err}");
    let _ = std::fs::remove_dir_all(dir);
}
