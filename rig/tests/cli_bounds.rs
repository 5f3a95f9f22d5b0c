//! Bad command-line values are refused at once with one line naming the option and its range:
//! no panic, no allocation abort, no hang, no silent success (each once happened, docs/fuzzing.md).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use std::process::Command;

fn rig(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(args)
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .output()
        .unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn out_of_range_values_are_one_line_errors() {
    let cases: &[(&[&str], &str)] = &[
        (&["record", "--bus", "mem:x", "--out", "/tmp/never.log", "--for", "1e20"], "--for must be in [0, 31536000] s"),
        (&["record", "--bus", "mem:x", "--out", "/tmp/never.log", "--rotate-s", "0"], "--rotate-s must be in [1,"),
        (&["log", "--out", "/tmp/never.mcap", "--for", "nan"], "--for must be in"),
        (&["watch", "--for", "nan"], "--for must be in"),
        (&["watch", "--for=-1"], "--for must be in"),
        (&["sim", "--duration", "inf"], "--duration must be in [13, 3600] s"),
        (&["sim", "--duration", "1e9"], "--duration must be in [13, 3600] s"),
        (
            &["sim", "--duration", "10"],
            "--duration must be in [13, 3600] s (the report drops a 3 s settle and needs 10 s after it), got 10",
        ),
        (&["sim", "--perturb=nan"], "--perturb NaN: the gain factor d of K(1 + d) must be in [-1, 10]"),
        (&["sim", "--perturb=class:18446744073709551615"], "the number of draws must be in [1, 10000]"),
        (&["sim", "--track", "bump:1,nan@0"], "must be in"),
        (&["report", "sim-out/none.mcap", "--delta", "nan"], "--delta NaN: must be in [-1, 10]"),
        (
            &[
                "inject",
                "--from",
                "mem:a",
                "--to",
                "mem:b",
                "--message",
                "SensorFront",
                "--plan",
                "corruption*2@18446744073709551615,delay@18446744073709551615",
            ],
            "frame number must be at most",
        ),
    ];
    for (args, want) in cases {
        let t0 = std::time::Instant::now();
        let (code, err) = rig(args);
        assert!(code == 1 || code == 2, "{args:?}: exit {code}, {err}");
        assert!(err.contains(want), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(!err.contains("panicked") && err.len() < 300, "{args:?}: {err}");
        assert!(t0.elapsed().as_secs() < 20, "{args:?} took {:?}", t0.elapsed());
    }
}

/// `rig decode f | head`: the reader goes away after one line; rig stops quietly with exit 0
/// instead of ending in "rig: error: Broken pipe".
#[test]
fn a_closed_pipe_ends_decode_quietly() {
    use std::io::{BufRead, BufReader, Write};
    let log = std::env::temp_dir().join(format!("railrig-pipe-{}.log", std::process::id()));
    let mut f = std::fs::File::create(&log).unwrap();
    for i in 0..200_000u64 {
        writeln!(f, "({}.{:06}) vcan0 100#0102030405060708", 1 + i / 1000, (i % 1000) * 1000).unwrap();
    }
    drop(f);
    let mut child = Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(["decode", log.to_str().unwrap()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut first).unwrap();
    assert!(first.contains("SensorFront"), "{first}");
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(!err.contains("Broken pipe"), "{err}");
    std::fs::remove_file(&log).ok();
}

/// Nothing is not success: `rig replay` of a file with nothing recoverable, and `rig record` that got nothing,
/// exited 0 without a word.
#[test]
fn nothing_to_replay_or_recorded_is_said() {
    let dir = std::env::temp_dir().join(format!("railrig-empty-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let empty = dir.join("empty.log");
    std::fs::write(&empty, "").unwrap();
    let (code, err) = rig(&["replay", empty.to_str().unwrap(), "--bus", "mem:nothing"]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("empty.log: no frame to replay"), "{err}");
    // An MCAP whose only chunk is damaged: the warning names the damage, then the refusal.
    let mcap = dir.join("damaged.mcap");
    let mut m = rig::recording::mcapfile::McapOut::create(&mcap).unwrap();
    let frame = dbc::CanFrame::new(dbc::CanId::standard(0x100).unwrap(), &[1, 2, 3]).unwrap();
    for k in 0..100 {
        m.frame(&rig::recording::mcapfile::Recorded { t_ns: k * 1000, iface: "vcan0".into(), frame }, false).unwrap();
    }
    m.finish().unwrap();
    let mut bytes = std::fs::read(&mcap).unwrap();
    // Inside the zstd data: past the chunk header's compression name.
    let zstd = bytes.windows(4).position(|w| w == b"zstd").unwrap();
    bytes[zstd + 40] ^= 0x40;
    std::fs::write(&mcap, &bytes).unwrap();
    let (code, err) = rig(&["replay", mcap.to_str().unwrap(), "--bus", "mem:nothing"]);
    println!("{err}");
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("no frame to replay (none recovered before the damage above)"), "{err}");
    let (code, err) =
        rig(&["record", "--bus", "mem:silent", "--out", dir.join("r.log").to_str().unwrap(), "--for", "0.2"]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("0 remote or error frames not recorded"), "{err}");
    assert!(err.contains("warning: no frame recorded"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// One stop path. `rig record` on a silent bus ends on SIGINT at once (the shutdown
/// future is selected beside the bus; before, a static flag was seen on the next frame or the
/// 50 ms tick), writes its summary and exits 0. The time is printed, not asserted beyond "ends".
#[test]
fn record_stops_on_sigint_without_waiting_for_a_frame() {
    use std::io::{BufRead, BufReader};
    let out = std::env::temp_dir().join(format!("railrig-stop-{}.mcap", std::process::id()));
    let mut child = Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(["record", "--bus", "mem:silent-stop", "--out", out.to_str().unwrap()])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    err.read_line(&mut line).unwrap();
    assert!(line.starts_with("rig record: recording"), "{line}");
    let t0 = std::time::Instant::now();
    // SAFETY: a signal to our own child process.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let status = child.wait().unwrap();
    let took = t0.elapsed();
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut err, &mut rest).unwrap();
    println!("rig record stopped {took:?} after SIGINT: {}", rest.trim());
    assert_eq!(status.code(), Some(0), "{rest}");
    assert!(rest.contains("rig record: 0 frames"), "{rest}");
    assert!(took < std::time::Duration::from_secs(10), "did not end: {took:?}");
    assert!(rig::recording::mcapfile::read(&out).unwrap().truncated.is_none(), "the file is finished");
    std::fs::remove_file(&out).ok();
}
