//! The loop does not depend on who reads its state: the same lockstep run gives the same
//! command sequence, bit for bit, with no subscriber, a slow one, one killed mid-run, and a
//! `rig log` killed and restarted mid-run. The subscribers are real processes (`rig watch`,
//! `rig log`) on the real iceoryx2 service; cycle latencies are printed side by side.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

mod common;

use std::process::{Command, Stdio};
use std::time::Duration;

use rig::daemon::publish::{StatePublisher, StateSink};

fn watcher(service: &str, slow_us: u64) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(["watch", "--service", service, "--for", "60", "--slow-us", &slow_us.to_string()])
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap()
}

#[test]
fn commands_are_identical_with_no_slow_or_killed_subscriber() {
    let seconds = 20.0;
    let cfg = common::config("nonfragile_hinf", &[]);
    let service = format!("railrig/test/independence/{}", std::process::id());

    // No subscriber: a publisher nobody listens to.
    let mut lonely = StatePublisher::new(&format!("{service}/nobody")).unwrap();
    let alone = common::closed_loop(&cfg, seconds, 21, &mut lonely);
    assert_eq!(
        lonely.counts(),
        rig::daemon::publish::PublishCounts { published: alone.commands.len() as u64, loan_failed: 0, send_failed: 0 }
    );

    // A slow subscriber: 1 ms per sample, while lockstep runs many times faster than real time.
    let mut publisher = StatePublisher::new(&service).unwrap();
    let slow = watcher(&service, 1000);
    std::thread::sleep(Duration::from_millis(700));
    let with_slow = common::closed_loop(&cfg, seconds, 21, &mut publisher);
    let rig::daemon::publish::PublishCounts { published, loan_failed, send_failed } = publisher.counts();
    let failed = loan_failed + send_failed;
    let _ = Command::new("kill").args(["-INT", &slow.id().to_string()]).status();
    let out = slow.wait_with_output().unwrap();
    let slow_report = String::from_utf8_lossy(&out.stdout).lines().last().unwrap_or_default().to_string();
    println!("slow subscriber: {slow_report}; publisher: {published} published, {failed} failed");

    // A subscriber killed with SIGKILL while the loop runs.
    let mut killed = watcher(&service, 0);
    std::thread::sleep(Duration::from_millis(700));
    let pid = killed.id();
    let killer = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(300));
        let _ = Command::new("kill").args(["-KILL", &pid.to_string()]).status();
    });
    let with_killed = common::closed_loop(&cfg, seconds, 21, &mut publisher);
    killer.join().unwrap();
    let status = killed.wait().unwrap();
    println!("killed subscriber exit: {status}; publisher now {:?}", publisher.counts());

    // `rig log` killed with SIGKILL and a new one started, while the loop runs.
    let dir = std::env::temp_dir().join(format!("railrig-indep-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let log = |name: &str| {
        Command::new(env!("CARGO_BIN_EXE_rig"))
            .args(["log", "--service", &service, "--out", dir.join(name).to_str().unwrap()])
            .env("RUST_LOG", "warn")
            .stderr(Stdio::null())
            .spawn()
            .unwrap()
    };
    let first = log("first.mcap");
    std::thread::sleep(Duration::from_millis(700));
    let svc = service.clone();
    let dir2 = dir.clone();
    let restarter = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(300));
        let mut first = first;
        first.kill().unwrap();
        first.wait().unwrap();
        Command::new(env!("CARGO_BIN_EXE_rig"))
            .args(["log", "--service", &svc, "--out", dir2.join("second.mcap").to_str().unwrap()])
            .env("RUST_LOG", "warn")
            .stderr(Stdio::null())
            .spawn()
            .unwrap()
    });
    let with_restart = common::closed_loop(&cfg, seconds, 21, &mut publisher);
    let second = restarter.join().unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let _ = Command::new("kill").args(["-INT", &second.id().to_string()]).status();
    let _ = second.wait_with_output();
    let first_states = rig::recording::mcapfile::read(&dir.join("first.mcap")).map(|c| c.states.len()).unwrap_or(0);
    let second_states = rig::recording::mcapfile::read(&dir.join("second.mcap")).map(|c| c.states.len()).unwrap_or(0);
    println!("rig log killed after {first_states} states on disk, its successor logged {second_states}");
    assert_eq!(with_restart.commands, alone.commands, "logger kill and restart changed the commands");
    for (name, r) in [("alone", &alone), ("slow", &with_slow), ("killed", &with_killed), ("log restart", &with_restart)]
    {
        println!(
            "cycle latency {name:<12} p50 {:>6.1} us  p99 {:>6.1} us",
            r.latency_p50_ns as f64 / 1e3,
            r.latency_p99_ns as f64 / 1e3
        );
    }

    let n = alone.commands.len();
    assert_eq!(n, (seconds * 1000.0) as usize + 1);
    assert_eq!(with_slow.commands, alone.commands, "slow subscriber changed the commands");
    assert_eq!(with_killed.commands, alone.commands, "killed subscriber changed the commands");
    assert_eq!(failed, 0, "the publisher never fails to hand out a sample");
    assert_eq!(published, n as u64);
    // The slow one did lose samples (it cannot keep up), and said so.
    let missed: u64 = slow_report.split("missed ").nth(1).and_then(|t| t.split(',').next()).unwrap().parse().unwrap();
    assert!(missed > 0, "{slow_report}");
    assert!(!status.success());
}
