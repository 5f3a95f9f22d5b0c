//! `rig log` as a process: 60 s of 1 kHz RigState with zero lost samples, and a logger killed
//! with SIGKILL leaves a file whose complete records are all recoverable.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use std::io::{BufRead, BufReader, Read};
use std::process::{Child, ChildStderr, Command, Stdio};
use std::time::{Duration, Instant};

use rig::daemon::publish::{StatePublisher, StateSink};
use rig::daemon::state::RigState;
use rig::recording::mcapfile;

/// A `rig log` child, returned once it says it has subscribed (no state published after that
/// can be missed), with the rest of its stderr to read.
fn logger(service: &str, out: &std::path::Path, extra: &[&str]) -> (Child, BufReader<ChildStderr>) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(["log", "--service", service, "--out", out.to_str().unwrap()])
        .args(extra)
        .env("RUST_LOG", "warn")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    while !line.starts_with("rig log: subscribed") {
        line.clear();
        assert!(err.read_line(&mut line).unwrap() > 0, "rig log exited before subscribing");
    }
    (child, err)
}

/// Publishes `n` states at `rate_hz` on absolute deadlines (sleep, then spin the last 200 µs).
fn publish(p: &mut StatePublisher, first: u64, n: u64, rate_hz: f64) -> Duration {
    let period = Duration::from_secs_f64(1.0 / rate_hz);
    let start = Instant::now();
    let mut late_max = Duration::ZERO;
    for k in 0..n {
        let deadline = start + period * k as u32;
        while Instant::now() + Duration::from_micros(200) < deadline {
            std::thread::sleep(Duration::from_micros(100));
        }
        while Instant::now() < deadline {
            std::hint::spin_loop();
        }
        late_max = late_max.max(Instant::now() - deadline);
        let c = first + k;
        p.publish(&RigState {
            cycle: c,
            t_sensor_ns: dbc::monotonic_ns(),
            x_lateral: [c as f64 * 1e-6; 4],
            ..Default::default()
        });
    }
    late_max
}

fn dir() -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("railrig-log-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
#[ignore = "soak: 60 s of wall-clock time (scripts/test.sh runs it: cargo test -- --ignored)"]
fn sixty_seconds_at_one_kilohertz_lose_nothing() {
    let service = format!("railrig/test/log60/{}", std::process::id());
    let out = dir().join("sixty.mcap");
    let mut p = StatePublisher::new(&service).unwrap();
    let (mut child, mut err) = logger(&service, &out, &["--count", "60000"]);
    let late = publish(&mut p, 0, 60_000, 1000.0);
    let mut log = String::new();
    err.read_to_string(&mut log).unwrap();
    println!("{}", log.trim());
    assert!(child.wait().unwrap().success());
    let c = mcapfile::read(&out).unwrap();
    assert!(c.truncated.is_none(), "a finished file");
    let counts = &c.metadata.iter().find(|(n, _)| n == "railrig.logger.counts").unwrap().1;
    println!(
        "60 s at 1 kHz: {} states in the file, logger counts {counts:?}, publisher max lateness {late:?}",
        c.states.len()
    );
    assert_eq!(c.states.len(), 60_000);
    assert_eq!(counts["missed"], "0");
    assert!(c.states.iter().enumerate().all(|(k, (_, s))| s.cycle == k as u64));
    assert_eq!(p.counts(), rig::daemon::publish::PublishCounts { published: 60_000, loan_failed: 0, send_failed: 0 });
}

#[test]
fn a_killed_logger_leaves_every_complete_record() {
    let service = format!("railrig/test/logkill/{}", std::process::id());
    let out = dir().join("killed.mcap");
    let mut p = StatePublisher::new(&service).unwrap();
    let (mut child, _err) = logger(&service, &out, &[]);
    publish(&mut p, 0, 2500, 1000.0);
    child.kill().unwrap(); // SIGKILL mid-stream
    child.wait().unwrap();
    let c = mcapfile::read(&out).unwrap();
    let len = std::fs::metadata(&out).unwrap().len();
    println!(
        "killed logger: {len} bytes, {} states recovered (of 2500 published), reader: {:?}",
        c.states.len(),
        c.truncated
    );
    // Chunks are pushed to disk every second: at least the first 1.5 s survive, in order.
    assert!(c.states.len() >= 1000, "{}", c.states.len());
    assert!(c.states.iter().enumerate().all(|(k, (_, s))| s.cycle == k as u64));
    assert!(c.truncated.is_some(), "no summary: the reader says where it stopped");
}

/// The daemon's last states are published just before its process exits, and a script stops
/// the logger right after: whatever was queued for the logger must still reach the file. After
/// half a second of normal logging the logger is frozen (SIGSTOP) while 3000 more states are
/// published and the publisher is dropped, then told to stop and thawed, so nothing of this is
/// left to timing.
#[test]
fn states_queued_when_the_logger_stops_reach_the_file() {
    let service = format!("railrig/test/logdrain/{}", std::process::id());
    let out = dir().join("drain.mcap");
    let (mut child, _err) = logger(&service, &out, &[]);
    let pid = child.id().to_string();
    let signal = |sig: &str| assert!(Command::new("kill").args([sig, &pid]).status().unwrap().success());
    let mut p = StatePublisher::new(&service).unwrap();
    publish(&mut p, 0, 500, 1000.0);
    signal("-STOP");
    publish(&mut p, 500, 3000, 20_000.0);
    assert_eq!(p.counts(), rig::daemon::publish::PublishCounts { published: 3500, loan_failed: 0, send_failed: 0 });
    drop(p); // the publisher's process is gone
    signal("-INT");
    signal("-CONT");
    assert!(child.wait().unwrap().success());
    let c = mcapfile::read(&out).unwrap();
    let counts = &c.metadata.iter().find(|(n, _)| n == "railrig.logger.counts").unwrap().1;
    println!(
        "stopped with 3000 queued after the publisher left: {} of 3500 in the file, counts {counts:?}",
        c.states.len()
    );
    assert_eq!(c.states.len(), 3500, "{counts:?}");
    assert!(c.states.iter().enumerate().all(|(k, (_, s))| s.cycle == k as u64));
    assert_eq!(counts["missed"], "0");
}

/// On a train the logger runs for months: files rotate (here by time), each complete and indexed, the
/// states run on across them without a gap, a restarted logger continues the numbering instead
/// of overwriting, and `--keep` deletes the oldest so the directory stays within its budget.
#[test]
fn a_rotated_log_is_complete_across_files_restarts_and_its_budget() {
    let service = format!("railrig/test/logrotate/{}", std::process::id());
    let d = dir().join("rotate");
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let out = d.join("state.mcap");
    let mut p = StatePublisher::new(&service).unwrap();
    let files = |d: &std::path::Path| {
        let mut v: Vec<String> =
            std::fs::read_dir(d).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
        v.sort();
        v
    };
    // One logger run: `n` states from cycle `first` at 2 kHz; its summary line.
    let mut run = |args: &[&str], first: u64, n: u64| {
        let (mut child, mut err) = logger(&service, &out, args);
        publish(&mut p, first, n, 2000.0);
        let mut log = String::new();
        err.read_to_string(&mut log).unwrap();
        assert!(child.wait().unwrap().success(), "{log}");
        log
    };
    // 1 s files: 12 000 states at 2 kHz make about six.
    let log = run(&["--rotate-s", "1", "--count", "12000"], 0, 12_000);
    let first_run = files(&d);
    println!("first run: {first_run:?}; {}", log.trim());
    assert!(first_run.len() >= 4, "{first_run:?}");
    assert_eq!(first_run[0], "state-0000.mcap");
    let mut cycles = Vec::new();
    for f in &first_run {
        let c = mcapfile::read(&d.join(f)).unwrap();
        assert!(c.truncated.is_none(), "{f} is finished and indexed");
        let counts = &c.metadata.iter().find(|(n, _)| n == "railrig.logger.counts").unwrap().1;
        assert_eq!(counts["written"], c.states.len().to_string(), "{f}: its own count");
        cycles.extend(c.states.iter().map(|(_, s)| s.cycle));
    }
    assert_eq!(cycles, (0..12_000).collect::<Vec<u64>>(), "every state once, in order, across the files");
    // A restart continues the numbering; with --keep 2 only the newest two files remain.
    let log = run(&["--rotate-s", "1", "--keep", "2", "--count", "6000"], 12_000, 6000);
    let second_run = files(&d);
    println!("second run (--keep 2): {second_run:?}; {}", log.trim());
    assert_eq!(second_run.len(), 2, "{second_run:?}");
    let last_first: usize = first_run.last().unwrap()[6..10].parse().unwrap();
    let newest: usize = second_run.last().unwrap()[6..10].parse().unwrap();
    assert!(newest > last_first, "numbering continued: {second_run:?} after {first_run:?}");
    let c = mcapfile::read(&d.join(second_run.last().unwrap())).unwrap();
    assert!(c.truncated.is_none());
    assert_eq!(c.states.last().unwrap().1.cycle, 17_999);
}

#[test]
fn keep_without_rotation_is_refused() {
    let out = dir().join("keep.mcap");
    let o = Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(["log", "--out", out.to_str().unwrap(), "--keep", "3"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("--keep needs --rotate-mb or --rotate-s"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}

/// A state stamped earlier than the one before it (a timeout cycle stamps its start; a sensor
/// frame taken after it carries its earlier kernel stamp) keeps its own time, but its log time
/// is held at the last one: readers that sort by log time keep the cycles in order.
#[test]
fn log_times_never_decrease_though_sensor_stamps_may() {
    let service = format!("railrig/test/logorder/{}", std::process::id());
    let out = dir().join("order.mcap");
    let (mut child, _err) = logger(&service, &out, &[]);
    let mut p = StatePublisher::new(&service).unwrap();
    let t0 = dbc::monotonic_ns();
    // Cycle 2 is stamped 5 ms before cycle 1.
    for (cycle, t) in [(0u64, t0), (1, t0 + 10_000_000), (2, t0 + 5_000_000), (3, t0 + 20_000_000)] {
        p.publish(&RigState { cycle, t_sensor_ns: t, ..Default::default() });
    }
    std::thread::sleep(Duration::from_millis(200));
    let pid = child.id().to_string();
    assert!(Command::new("kill").args(["-INT", &pid]).status().unwrap().success());
    assert!(child.wait().unwrap().success());
    let c = mcapfile::read(&out).unwrap();
    let cycles: Vec<u64> = c.states.iter().map(|(_, s)| s.cycle).collect();
    assert_eq!(cycles, [0, 1, 2, 3]);
    let log: Vec<u64> = c.states.iter().map(|(t, _)| *t).collect();
    assert!(log.windows(2).all(|w| w[0] <= w[1]), "{log:?}");
    assert_eq!(log[2], log[1], "the earlier stamp is held at the one before it");
    assert_eq!(c.states[2].1.t_sensor_ns, t0 + 5_000_000, "the state keeps its own time");
}
