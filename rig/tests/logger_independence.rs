//! The loop does not depend on who reads its state: the same lockstep run gives the same
//! command sequence, bit for bit, with no subscriber, a slow one, and one killed mid-run. The
//! subscribers are real processes (`rig watch`) on the real iceoryx2 service.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is a failed check

mod common;

use std::process::{Command, Stdio};
use std::time::Duration;

use rig::publish::{StatePublisher, StateSink};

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
    assert_eq!(lonely.counts(), (alone.commands.len() as u64, 0));

    // A slow subscriber: 1 ms per sample, while lockstep runs many times faster than real time.
    let mut publisher = StatePublisher::new(&service).unwrap();
    let slow = watcher(&service, 1000);
    std::thread::sleep(Duration::from_millis(700));
    let with_slow = common::closed_loop(&cfg, seconds, 21, &mut publisher);
    let (published, failed) = publisher.counts();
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
