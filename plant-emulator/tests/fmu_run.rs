//! `plant-emulator run --fmu` with an FMU that crashes or hangs: the FMU runs in a child process
//! by default, so the emulator survives it, says why its plant failed, and exits 1 after its
//! summary; in process (`--fmu-in-process`), the same FMU's error ends the run the same way.
//! No controller is on the bus: every tick waits the lockstep wait for a command, which is
//! what a dead controller looks like to the plant.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use std::process::Command;
use std::time::{Duration, Instant};

#[path = "../../rig/tests/fmu/support.rs"]
mod support;

fn run(fault: i32, extra: &[&str]) -> (Option<i32>, String, String, Duration) {
    let t0 = Instant::now();
    let bus = format!("mem:fmu-run-{fault}-{}", extra.len());
    let out = Command::new(env!("CARGO_BIN_EXE_plant-emulator"))
        .args(["run", "--bus", &bus, "--duration", "1", "--lockstep-wait-ms", "5", "--track", "straight", "--vehicle"])
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/vehicles/default.toml"))
        .arg("--fmu")
        .arg(support::faulty_fmu())
        .arg("--map")
        .arg(support::map(fault))
        .args(extra)
        .output()
        .unwrap();
    let (o, e) = (String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned());
    (out.status.code(), o, e, t0.elapsed())
}

#[test]
fn a_healthy_fmu_plays_every_tick() {
    let (code, out, err, _) = run(0, &[]);
    assert_eq!(code, Some(0), "{out}{err}");
    assert!(out.contains("1000 ticks"), "{out}");
}

#[test]
fn a_crash_in_the_fmu_ends_the_run_with_the_signal_named() {
    let (code, out, err, _) = run(5, &[]);
    assert_eq!(code, Some(1), "{out}{err}");
    assert!(err.contains("the plant failed at t = 0.05"), "{err}");
    assert!(err.contains("its process died of signal 11 (SIGSEGV)"), "{err}");
    // The summary of the ticks played is still printed.
    assert!(out.contains("50 ticks"), "{out}");
}

#[test]
fn a_hang_in_the_fmu_ends_the_run_at_the_step_limit() {
    let (code, out, err, took) = run(4, &["--fmu-step-limit-s", "0.3"]);
    assert_eq!(code, Some(1), "{out}{err}");
    assert!(err.contains("did not return within 0.300 s of wall time (a hang)"), "{err}");
    assert!(took < Duration::from_secs(20), "{took:?}");
}

#[test]
fn in_real_time_a_hang_ends_the_run_at_the_deadline() {
    let (code, out, err, took) = run(4, &["--clock", "realtime"]);
    assert_eq!(code, Some(1), "{out}{err}");
    assert!(err.contains("did not return within 0.010 s of wall time (a hang)"), "{err}");
    assert!(took < Duration::from_secs(20), "{took:?}");
}

#[test]
fn in_process_an_fmu_error_ends_the_run_with_its_reason() {
    let (code, out, err, _) = run(1, &["--fmu-in-process"]);
    assert_eq!(code, Some(1), "{out}{err}");
    assert!(err.contains("the plant failed at t = 0.05"), "{err}");
    assert!(err.contains("the solver did not converge"), "{err}");
}

#[test]
fn a_step_limit_out_of_range_is_refused() {
    for bad in ["0", "-1", "nan", "1e9"] {
        let (code, _, err, _) = run(0, &["--fmu-step-limit-s", bad]);
        assert_eq!(code, Some(2), "{bad}: {err}");
        assert!(err.contains("--fmu-step-limit-s"), "{bad}: {err}");
    }
}
