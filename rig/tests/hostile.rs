//! Hostile and mistaken inputs to the commands that run without a CAN bus: each is refused with
//! one line, or handled, without a hang, an abort, a destroyed file or a silent wrong result.
//! The commands are run as a user runs them (the `rig` binary), so what is checked is what the
//! user gets: the exit code, the message, the files left behind.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("railrig-hostile-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// What a finished `rig` run left: exit code, stderr, its own peak RSS (KiB), wall time.
struct Ran {
    code: i32,
    stderr: String,
    max_rss_kib: i64,
    wall: Duration,
}

/// Runs `rig ARGS` in `dir` and waits for it with `wait4`, which reports this child's own
/// peak RSS (not the test process's other children).
fn rig_in(dir: &Path, args: &[&str]) -> Ran {
    let t0 = Instant::now();
    finish(spawn_in(dir, args), t0)
}

/// `rig ARGS` started in `dir`, its stderr piped, stdin and stdout closed.
fn spawn_in(dir: &Path, args: &[&str]) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn finish(mut child: std::process::Child, t0: Instant) -> Ran {
    use std::io::Read;
    let mut stderr = String::new();
    let mut pipe = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        pipe.read_to_string(&mut stderr).unwrap();
        stderr
    });
    let mut status = 0;
    // SAFETY: an all-zero rusage is a valid value; wait4 fills it for the child we spawned.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: waits for our own child by its pid; `status` and `usage` outlive the call.
    let pid = unsafe { libc::wait4(child.id() as i32, &mut status, 0, &mut usage) };
    assert_eq!(pid, child.id() as i32);
    let code = if libc::WIFEXITED(status) { libc::WEXITSTATUS(status) } else { -libc::WTERMSIG(status) };
    Ran { code, stderr: reader.join().unwrap(), max_rss_kib: usage.ru_maxrss, wall: t0.elapsed() }
}

/// A study spec whose four lists of 65 536 distinct entries multiply to 2^64 runs: a `usize`
/// product wraps to 0 and passed the run limit, and the process then allocated until it
/// aborted. Refused with exit 2 at once (here: by the spec's size, before parsing it).
#[test]
fn a_study_spec_whose_run_count_wraps_is_refused_at_once() {
    let d = scratch("wrap");
    let n = 65_536;
    let list = |f: &dyn Fn(usize) -> String| (0..n).map(f).collect::<Vec<_>>().join(",");
    let vehicles: String = (0..n).map(|i| format!("[[vehicles]]\nname = \"v{i}\"\n")).collect();
    let spec = format!(
        "config = \"{}\"\nduration_s = 20\ncontrollers = [\"passive\"]\ntracks = [\"low\"]\nseeds = [{}]\nnoise_seeds = [{}]\nspeeds_kmh = [{}]\n{vehicles}",
        root().join("rig/config/default.toml").display(),
        list(&|i| i.to_string()),
        list(&|i| i.to_string()),
        list(&|i| format!("{:.2}", 1.0 + i as f64 * 0.01)),
    );
    std::fs::write(d.join("wrap.toml"), spec).unwrap();
    let r = rig_in(&d, &["study", "wrap.toml", "--out", "out"]);
    eprintln!("study: exit {} in {:?}, {} KiB: {}", r.code, r.wall, r.max_rss_kib, r.stderr.trim());
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("wrap.toml") && r.stderr.contains("more than the 1048576"), "{}", r.stderr);
    assert!(r.max_rss_kib < 100 * 1024, "{} KiB", r.max_rss_kib);
    assert!(!d.join("out").exists(), "nothing written for a refused spec");
}

/// The same product in a shard folder's saved spec (`study-spec.json`, small enough to be read):
/// `rig study merge` must refuse it by its run count, not allocate 2^64 runs.
#[test]
fn a_merge_of_a_crafted_saved_spec_is_refused_by_its_run_count() {
    let d = scratch("merge-wrap");
    let n = 65_536;
    let nums = (0..n).map(|i| i.to_string()).collect::<Vec<_>>().join(",");
    let speeds = (0..n).map(|i| format!("{:.2}", 1.0 + i as f64 * 0.01)).collect::<Vec<_>>().join(",");
    let vehicles = (0..n).map(|i| format!("{{\"name\":\"v{i}\"}}")).collect::<Vec<_>>().join(",");
    let saved = format!(
        "{{\"schema\":\"railrig.study.spec/1\",\"name\":\"x.toml\",\"fingerprint\":\"fnv1a64:0\",\"spec\":{{\"config\":\"/\",\"duration_s\":20.0,\"controllers\":[\"passive\"],\"tracks\":[\"low\"],\"seeds\":[{nums}],\"noise_seeds\":[{nums}],\"speeds_kmh\":[{speeds}],\"vehicles\":[{vehicles}],\"draws\":0}}}}"
    );
    std::fs::create_dir_all(d.join("shard")).unwrap();
    std::fs::write(d.join("shard/study-spec.json"), saved).unwrap();
    let r = rig_in(&d, &["study", "merge", "shard", "--out", "merged"]);
    eprintln!("merge: exit {} in {:?}, {} KiB: {}", r.code, r.wall, r.max_rss_kib, r.stderr.trim());
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("study-spec.json") && r.stderr.contains("more than 1000000 runs"), "{}", r.stderr);
    assert!(r.max_rss_kib < 100 * 1024, "{} KiB", r.max_rss_kib);
}

/// `--speed 1e-300` passed a positivity check and failed the run with NaN later (in a study,
/// the whole invocation): refused before any run, exit 2.
#[test]
fn a_speed_below_walking_pace_is_refused_before_any_run() {
    let d = scratch("speed");
    let cfg = root().join("rig/config/default.toml");
    for v in ["1e-300", "0.5", "1e9"] {
        let r = rig_in(&d, &["sim", "--config", cfg.to_str().unwrap(), "--speed", v, "--out", "out"]);
        assert_eq!(r.code, 2, "--speed {v}: {}", r.stderr);
        assert!(r.stderr.contains("--speed") && r.stderr.contains("[1, 1000] km/h"), "{}", r.stderr);
    }
    assert!(!d.join("out").join("report.json").exists());
}

/// Devices and FIFOs are not inputs: `/dev/zero` as a config grew the reader to gigabytes, a
/// FIFO named `.mcap` hung every reader. Both are refused at once with the file's kind.
#[test]
fn special_files_are_refused_as_inputs_without_reading_them() {
    let d = scratch("special");
    let r = rig_in(&d, &["run", "--config", "/dev/zero", "--check"]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("/dev/zero") && r.stderr.contains("a character device"), "{}", r.stderr);
    assert!(r.max_rss_kib < 100 * 1024, "{} KiB", r.max_rss_kib);

    let fifo = d.join("drive.mcap");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: a NUL-terminated path this test owns.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    for args in
        [&["decode", "drive.mcap"][..], &["report", "drive.mcap", "--out", "rep"], &["convert", "drive.mcap", "x.log"]]
    {
        let child = Command::new(env!("CARGO_BIN_EXE_rig"))
            .args(args)
            .current_dir(&d)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let pid = child.id() as i32;
        // A hung reader is killed after 20 s so that the failure is reported, not waited for.
        let killer = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_secs(20));
            // SAFETY: a signal to a pid; at worst it has exited already.
            unsafe { libc::kill(pid, libc::SIGKILL) };
        });
        let r = finish(child, Instant::now());
        drop(killer);
        assert!(r.code > 0, "{args:?}: exit {} (a hang is -9): {}", r.code, r.stderr);
        assert!(r.stderr.contains("a FIFO"), "{args:?}: {}", r.stderr);
    }
}

/// A parse error names the file, line and column and never echoes the file: `--vehicle
/// /etc/shadow` printed its first line.
#[test]
fn a_parse_error_does_not_echo_the_file() {
    let d = scratch("echo");
    std::fs::write(d.join("secret"), "root:$6$s3cr3tHash:19000:0:99999:7:::\n").unwrap();
    let cfg = root().join("rig/config/default.toml");
    let r = rig_in(&d, &["sim", "--config", cfg.to_str().unwrap(), "--vehicle", "secret", "--out", "out"]);
    assert_ne!(r.code, 0);
    assert!(r.stderr.contains("secret") && r.stderr.contains("line 1, column"), "{}", r.stderr);
    assert!(!r.stderr.contains("s3cr3tHash"), "the file's content is echoed: {}", r.stderr);
    let r = rig_in(&d, &["run", "--config", "secret", "--check"]);
    assert_eq!(r.code, 2);
    assert!(!r.stderr.contains("s3cr3tHash"), "{}", r.stderr);
}

/// Writes a candump log of `lines` (`(secs) iface id#data`).
fn candump(path: &Path, lines: &[(f64, &str)]) {
    let text: String = lines.iter().map(|(t, f)| format!("({t:.6}) vcan0 {f}\n")).collect();
    std::fs::write(path, text).unwrap();
}

/// `rig convert same.mcap ./same.mcap` compared path strings and erased its input; the paths
/// are compared by device and inode now (a hard link is the same file too).
#[test]
fn converting_a_file_onto_itself_is_refused_and_the_file_kept() {
    let d = scratch("same");
    candump(&d.join("drive.log"), &[(1.0, "100#0011223344556677"), (1.001, "101#0011223344556677")]);
    let r = rig_in(&d, &["convert", "drive.log", "drive.mcap"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let before = std::fs::read(d.join("drive.mcap")).unwrap();
    std::fs::hard_link(d.join("drive.mcap"), d.join("link.mcap")).unwrap();
    for out in ["./drive.mcap", "link.mcap"] {
        let r = rig_in(&d, &["convert", "drive.mcap", out]);
        assert_ne!(r.code, 0, "{out}");
        assert!(r.stderr.contains("the same file"), "{}", r.stderr);
    }
    assert_eq!(std::fs::read(d.join("drive.mcap")).unwrap(), before, "the input is untouched");
}

/// A symlink where an output goes is replaced, never written through (`rig sim --out out`
/// with `out/passive.mcap -> victim.txt` overwrote the victim).
#[test]
fn an_output_never_follows_a_symlink() {
    let d = scratch("symlink");
    std::fs::create_dir_all(d.join("out")).unwrap();
    std::fs::write(d.join("victim.txt"), "precious").unwrap();
    std::os::unix::fs::symlink(d.join("victim.txt"), d.join("out/passive.mcap")).unwrap();
    std::os::unix::fs::symlink(d.join("victim.txt"), d.join("out/report.json")).unwrap();
    let cfg = root().join("rig/config/default.toml");
    let r = rig_in(
        &d,
        &["sim", "--config", cfg.to_str().unwrap(), "--controllers", "passive", "--duration", "13", "--out", "out"],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(std::fs::read_to_string(d.join("victim.txt")).unwrap(), "precious");
    for f in ["passive.mcap", "report.json"] {
        let m = std::fs::symlink_metadata(d.join("out").join(f)).unwrap();
        assert!(m.file_type().is_file() && m.len() > 1000, "{f} is the run's own file");
    }
    // `rig record` writes in place (a log must survive a crash under its name): a symlink
    // there is refused.
    std::os::unix::fs::symlink(d.join("victim.txt"), d.join("drive.log")).unwrap();
    let r = rig_in(&d, &["record", "--bus", "mem:hostile-record", "--out", "drive.log", "--for", "0.1"]);
    assert_ne!(r.code, 0);
    assert!(r.stderr.contains("drive.log") && r.stderr.contains("symlink"), "{}", r.stderr);
    assert_eq!(std::fs::read_to_string(d.join("victim.txt")).unwrap(), "precious");
}

/// A write that fails (here the file-size limit, which fails a write as a full disk does)
/// leaves no cut file and no temporary file, and the error names the file.
#[test]
fn a_failed_write_leaves_nothing_behind_and_names_the_file() {
    use std::os::unix::process::CommandExt;
    let d = scratch("full");
    let cfg = root().join("rig/config/default.toml");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_rig"));
    cmd.args([
        "sim",
        "--config",
        cfg.to_str().unwrap(),
        "--controllers",
        "passive",
        "--duration",
        "13",
        "--out",
        "out",
    ])
    .current_dir(&d)
    .stdin(Stdio::null())
    .stdout(Stdio::null())
    .stderr(Stdio::piped());
    // SAFETY: async-signal-safe calls only, between fork and exec: the limit and SIGXFSZ
    // ignored, so a write past 1 MiB fails with EFBIG as a full disk fails with ENOSPC.
    unsafe {
        cmd.pre_exec(|| {
            let lim = libc::rlimit { rlim_cur: 1 << 20, rlim_max: 1 << 20 };
            if libc::setrlimit(libc::RLIMIT_FSIZE, &lim) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
            Ok(())
        });
    }
    let r = finish(cmd.spawn().unwrap(), Instant::now());
    assert_ne!(r.code, 0, "{}", r.stderr);
    assert!(r.stderr.contains("passive.mcap"), "{}", r.stderr);
    let left: Vec<String> = std::fs::read_dir(d.join("out"))
        .map(|rd| rd.filter_map(|e| e.ok()).map(|e| e.file_name().to_string_lossy().into_owned()).collect())
        .unwrap_or_default();
    assert!(left.iter().all(|f| !f.ends_with(".mcap") && !f.ends_with(".tmp")), "{left:?}");
}

/// True once process `pid` has a handler for SIGTERM (`SigCgt` in /proc): a signal sent before
/// would kill it by default action and test nothing.
fn catches_sigterm(pid: i32) -> bool {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    let mask = status.lines().find_map(|l| l.strip_prefix("SigCgt:")).map(str::trim).unwrap_or("0");
    u64::from_str_radix(mask, 16).is_ok_and(|m| m & (1 << (libc::SIGTERM - 1)) != 0)
}

/// Sends SIGTERM to a running `rig replay` `after` its handler is in place and returns how
/// long it took to end.
fn replay_until_sigterm(d: &Path, args: &[&str], after: Duration) -> (Ran, Duration) {
    let child = spawn_in(d, &[&["replay"][..], args].concat());
    let pid = child.id() as i32;
    let signalled = std::sync::Arc::new(std::sync::Mutex::new(None));
    let at = signalled.clone();
    let killer = std::thread::spawn(move || {
        let t0 = Instant::now();
        while !catches_sigterm(pid) && t0.elapsed() < Duration::from_secs(60) {
            std::thread::sleep(Duration::from_millis(10));
        }
        std::thread::sleep(after);
        *at.lock().unwrap() = Some(Instant::now());
        // SAFETY: a signal to our child's pid.
        unsafe { libc::kill(pid, libc::SIGTERM) };
        std::thread::sleep(Duration::from_secs(30));
        // SAFETY: as above; a replay still alive 30 s after SIGTERM is killed so the test ends.
        unsafe { libc::kill(pid, libc::SIGKILL) };
    });
    let r = finish(child, Instant::now());
    let took = signalled.lock().unwrap().map_or(Duration::ZERO, |t| t.elapsed());
    drop(killer);
    (r, took)
}

/// `rig replay --speed 1e-300` slept in one `nanosleep` and outlived SIGTERM by ten minutes; a
/// recording with an hour's gap would have done the same. Both end within a second of SIGTERM
/// now, and the speed outside [0.001, 1000] is refused.
#[test]
fn replay_ends_within_a_second_of_sigterm() {
    let d = scratch("replay");
    candump(&d.join("gap.log"), &[(1.0, "100#0011223344556677"), (3601.0, "100#0011223344556677")]);
    let r = rig_in(&d, &["replay", "gap.log", "--bus", "mem:hostile-a", "--speed", "1e-300"]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("--speed") && r.stderr.contains("[0.001, 1000]"), "{}", r.stderr);
    let r = rig_in(&d, &["replay", "gap.log", "--bus", "mem:hostile-a", "--long-gap", "refuse"]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("gap of 3600.000 s"), "{}", r.stderr);

    for args in [
        &["gap.log", "--bus", "mem:hostile-b", "--long-gap", "keep"][..],
        &["gap.log", "--bus", "mem:hostile-c", "--speed", "0.001"],
    ] {
        let (r, took) = replay_until_sigterm(&d, args, Duration::from_millis(700));
        eprintln!("replay {args:?}: exit {} {:?} after SIGTERM: {}", r.code, took, r.stderr.trim());
        assert!(r.code >= 0, "killed, not ended: {}", r.stderr);
        assert!(took < Duration::from_secs(1), "{args:?}: {took:?} after SIGTERM");
        assert!(r.stderr.contains("stopped by a signal"), "{}", r.stderr);
    }
}

/// The default config with absolute paths and `edits` applied (`key = value` lines replaced),
/// written into `dir`.
fn config_in(dir: &Path, edits: &[(&str, &str)]) -> PathBuf {
    let cfg_dir = root().join("rig/config");
    let mut text = std::fs::read_to_string(cfg_dir.join("default.toml")).unwrap();
    for rel in ["../../plant-emulator/vehicles/default.toml", "../../gains/default/", "damper_table.csv"] {
        text = text.replace(&format!("\"{rel}"), &format!("\"{}/{rel}", cfg_dir.display()));
    }
    for (key, value) in edits {
        let line = text.lines().find(|l| l.starts_with(&format!("{key} ="))).unwrap().to_string();
        text = text.replace(&line, &format!("{key} = {value}"));
    }
    let path = dir.join("rig.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// [`config_in`] with its gain files taken from `gains` instead of gains/default.
fn config_on_gains(dir: &Path, gains: &Path) -> PathBuf {
    let cfg = config_in(dir, &[]);
    let text = std::fs::read_to_string(&cfg).unwrap().replace(
        &format!("{}/../../gains/default/", root().join("rig/config").display()),
        &format!("{}/", gains.display()),
    );
    std::fs::write(&cfg, text).unwrap();
    cfg
}

/// A run whose controller went fail-safe read as a result: the row equal to passive (+0.00 %),
/// `failsafe_ticks 0` in report.json (the plant's flag, not the daemon's mode), exit 0. Here the
/// law's forces trip the daemon's runtime force guard (`limits.max_force_n` at its floor, as a
/// gain file with K scaled up would): the row is marked with the cycles and the cause, report.json
/// carries the daemon's counters beside the plant's, and `rig sim` exits 4.
#[test]
fn a_run_whose_controller_went_fail_safe_is_marked_and_exits_non_zero() {
    let d = scratch("failsafe");
    let cfg = config_in(&d, &[("max_force_n", "100.0")]);
    let out = Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(["sim", "--config", cfg.to_str().unwrap(), "--controllers", "passive,nonfragile_hinf"])
        .args(["--duration", "13", "--out", d.join("out").to_str().unwrap()])
        .output()
        .unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert_eq!(out.status.code(), Some(4), "{stdout}\n{stderr}");
    let row = stdout.lines().find(|l| l.starts_with("| nonfragile_hinf")).unwrap();
    assert!(row.contains("(FAIL-SAFE ") && row.contains(" cycles: gain)"), "{row}");
    assert!(stdout.lines().any(|l| l.starts_with("| passive |")), "passive is not marked: {stdout}");
    assert!(stderr.contains("went fail-safe in nonfragile_hinf (FAIL-SAFE"), "{stderr}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("out/report.json")).unwrap()).unwrap();
    let runs = json["runs"].as_array().unwrap();
    let nf = runs.iter().find(|r| r["controller"] == "nonfragile_hinf").unwrap();
    let cycles = nf["daemon_failsafe_cycles"].as_u64().unwrap();
    // Fail-safe from its first active cycle after the 1000-cycle warm-up to the end: nearly all
    // of the 13 000 cycles after it (a recovery is tried every recovery_cycles and trips again).
    assert!(cycles > 10_000, "{cycles}");
    assert_eq!(nf["daemon_causes"], "gain");
    assert!(nf.get("failsafe_ticks").is_some(), "the plant's counter stays beside the daemon's");
    let passive = runs.iter().find(|r| r["controller"] == "passive").unwrap();
    assert_eq!(passive["daemon_failsafe_cycles"], 0);
    assert_eq!(passive["daemon_causes"], "none");
}

/// FNV-1a 64 as the run files' content hash is defined (length-prefixed parts), written out
/// here so that the test forges a hash the way someone editing a file on purpose would.
fn fnv1a64(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in (bytes.len() as u64).to_le_bytes().iter().chain(bytes) {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01B3);
    }
    format!("fnv1a64:{h:016x}")
}

/// A run file with `field` set to `value` and its content hash recomputed: a second, different
/// result of the same run that passes the hash. Edited as text, so the fields keep their order.
fn forged(run: &Path, field: &str, value: f64) -> String {
    let text = std::fs::read_to_string(run).unwrap();
    let set = |text: &str, key: &str, to: &str| -> String {
        let line = text.lines().find(|l| l.trim_start().starts_with(&format!("\"{key}\": "))).unwrap();
        let comma = if line.ends_with(',') { "," } else { "" };
        let indent = &line[..line.len() - line.trim_start().len()];
        text.replace(line, &format!("{indent}\"{key}\": {to}{comma}"))
    };
    let bare = set(&set(&text, field, &value.to_string()), "content", "\"\"");
    let hash = fnv1a64(bare.trim_end().as_bytes());
    set(&bare, "content", &format!("\"{hash}\""))
}

fn study_spec(d: &Path, config: &Path, controllers: &str) -> PathBuf {
    let p = d.join("spec.toml");
    std::fs::write(
        &p,
        format!(
            "config = {:?}\nduration_s = 13\ncontrollers = [{controllers}]\ntracks = [\"low\"]\nseeds = [1, 2]\n",
            config.to_str().unwrap()
        ),
    )
    .unwrap();
    p
}

fn rig_out(dir: &Path, args: &[&str]) -> (i32, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_rig")).args(args).current_dir(dir).output().unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into(),
        String::from_utf8_lossy(&o.stderr).into(),
    )
}

/// An edited run file was taken as done (a passive mean moved from 0.1443 to 0.0708), and of two
/// differing copies of a run the merge kept whichever folder came first. Now: an edited file is
/// reported and run again (the aggregate back to its true bytes); a merge refuses an edited file
/// and two copies of one run that differ, naming the files.
#[test]
fn an_edited_or_conflicting_run_file_is_reported_not_taken() {
    let d = scratch("edited");
    study_spec(&d, &root().join("rig/config/default.toml"), "\"passive\"");
    let (code, _, err) = rig_out(&d, &["study", "spec.toml", "--out", "a"]);
    assert_eq!(code, 0, "{err}");
    let truth = std::fs::read_to_string(d.join("a/study.json")).unwrap();
    let run = d.join("a/runs/000000-passive-low-s1-vnom-nominal-d0.json");
    let original = std::fs::read_to_string(&run).unwrap();
    std::fs::write(&run, original.replace("\"lateral_rms_mps2\": 0.", "\"lateral_rms_mps2\": 0.0")).unwrap();
    assert_ne!(std::fs::read_to_string(&run).unwrap(), original, "the edit took");

    // Merge: the edited file is refused with its name.
    let (code, _, err) = rig_out(&d, &["study", "merge", "a", "--out", "m"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("000000-passive-low-s1-vnom-nominal-d0.json") && err.contains("edited or damaged"), "{err}");

    // Resume: reported, run again, the aggregate its true self.
    let (code, out, err) = rig_out(&d, &["study", "spec.toml", "--out", "a"]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("edited or damaged") && err.contains("not taken, run again"), "{err}");
    assert!(out.contains("1 done before (skipped), 1 run now"), "{out}");
    assert_eq!(std::fs::read_to_string(&run).unwrap(), original);
    assert_eq!(std::fs::read_to_string(d.join("a/study.json")).unwrap(), truth);

    // Two copies of one run that differ, each with a valid hash: neither is taken.
    std::fs::create_dir_all(d.join("b/runs")).unwrap();
    std::fs::copy(d.join("a/study-spec.json"), d.join("b/study-spec.json")).unwrap();
    std::fs::write(d.join("b/runs").join(run.file_name().unwrap()), forged(&run, "lateral_rms_mps2", 0.0708)).unwrap();
    let (code, _, err) = rig_out(&d, &["study", "merge", "b", "a", "--out", "m"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("are two different results of one run"), "{err}");
    assert!(!d.join("m/study.json").exists());
    // An identical copy is no conflict.
    std::fs::copy(&run, d.join("b/runs").join(run.file_name().unwrap())).unwrap();
    let (code, out, err) = rig_out(&d, &["study", "merge", "b", "a", "--out", "m"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("merged 2 runs from 2 folders"), "{out}");
    assert_eq!(std::fs::read_to_string(d.join("m/study.json")).unwrap(), truth);
}

/// Two `rig study` processes on one folder both ran everything. Now the second is refused at
/// once, naming the holder; once the holder is gone the folder is free again.
#[test]
fn a_second_study_on_a_folder_in_use_is_refused() {
    let d = scratch("lock");
    study_spec(&d, &root().join("rig/config/default.toml"), "\"passive\"");
    std::fs::create_dir_all(d.join("out")).unwrap();
    let held = fileio::FolderLock::take(&d.join("out")).unwrap();
    let (code, _, err) = rig_out(&d, &["study", "spec.toml", "--out", "out"]);
    assert_ne!(code, 0);
    assert!(
        err.contains("in use by another process") && err.contains(&format!("(pid {})", std::process::id())),
        "{err}"
    );
    assert!(!d.join("out/runs").exists(), "nothing was run");
    drop(held);
    let (code, _, err) = rig_out(&d, &["study", "spec.toml", "--out", "out"]);
    assert_eq!(code, 0, "{err}");
    // A merge into a folder in use is refused the same way.
    let held = fileio::FolderLock::take(&d.join("out")).unwrap();
    let (code, _, err) = rig_out(&d, &["study", "merge", "out", "--out", "out"]);
    assert!(code != 0 && err.contains("in use by another process"), "{err}");
    drop(held);
}

/// One run that fails (here: its law's gain files are missing from the gains folder) stopped
/// the whole invocation. Now that run is marked failed (its error in runs/ID.failed), the others
/// complete, and the study exits non-zero at the end with the list and no report.
#[test]
fn a_failed_run_is_marked_and_the_others_complete() {
    let d = scratch("failedrun");
    let gains = d.join("gains");
    std::fs::create_dir_all(&gains).unwrap();
    for f in ["nonfragile_yaw.toml", "nonfragile_lateral.toml"] {
        std::fs::copy(root().join("gains/default").join(f), gains.join(f)).unwrap();
    }
    let cfg = config_on_gains(&d, &gains);
    study_spec(&d, &cfg, "\"passive\", \"hinf\"");
    let (code, out, err) = rig_out(&d, &["study", "spec.toml", "--out", "out"]);
    eprintln!("{out}\n{err}");
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("2 of 4 runs failed: 000001-hinf-low-s1-vnom-nominal-d0 ("), "{err}");
    assert!(err.contains("hinf_yaw.toml"), "the error says what is missing: {err}");
    assert!(out.contains("4 run now") && out.contains("2 failed, no report"), "{out}");
    for id in ["000000-passive-low-s1-vnom-nominal-d0", "000002-passive-low-s2-vnom-nominal-d0"] {
        assert!(d.join(format!("out/runs/{id}.json")).exists(), "{id} completed");
    }
    let failed = std::fs::read_to_string(d.join("out/runs/000003-hinf-low-s2-vnom-nominal-d0.failed")).unwrap();
    assert!(failed.contains("hinf_yaw.toml"), "{failed}");
    assert!(!d.join("out/study.json").exists(), "no report over half the runs");
    // Again: the done runs are skipped, the failed ones tried again.
    let (code, out, _) = rig_out(&d, &["study", "spec.toml", "--out", "out"]);
    assert_eq!(code, 1);
    assert!(out.contains("2 done before (skipped), 2 run now"), "{out}");
}

/// A forged pair of gain files: `K × 1000` with the stored model's `B` and `D` ÷ 1000 keeps
/// every recorded norm and pole. `rig sim` refuses them before any run (exit 2): by the force
/// bound the design recorded, and, with that bound raised too, by the stored model, which the
/// loader rebuilds from the config's vehicle file. (The daemon's runtime force guard behind the
/// loader is `a_run_whose_controller_went_fail_safe_is_marked_and_exits_non_zero`'s.)
#[test]
fn a_forged_gain_file_that_keeps_its_norms_is_refused_before_the_study() {
    for (tag, bound, names) in [("forged", None, "force bound"), ("forged-bound", Some(1e12), "model mismatch")] {
        let d = scratch(tag);
        let gains = d.join("gains");
        std::fs::create_dir_all(&gains).unwrap();
        for e in std::fs::read_dir(root().join("gains/default")).unwrap() {
            let p = e.unwrap().path();
            std::fs::copy(&p, gains.join(p.file_name().unwrap())).unwrap();
        }
        let scale = |m: &mut toml::Value, by: f64| {
            for row in m.as_array_mut().unwrap() {
                for x in row.as_array_mut().unwrap() {
                    *x = (x.as_float().unwrap() * by).into();
                }
            }
        };
        // Both files, so that the two stay consistent with each other.
        for name in ["nonfragile_yaw.toml", "nonfragile_lateral.toml"] {
            let path = gains.join(name);
            let mut v: toml::Value = toml::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
            scale(&mut v["K"], 1000.0);
            scale(&mut v["model"]["B"], 1e-3);
            scale(&mut v["model"]["D"], 1e-3);
            if let Some(b) = bound {
                v["synthesis"]["max_typical_force_n"] = b.into();
            }
            std::fs::write(&path, toml::to_string(&v).unwrap()).unwrap();
        }
        let cfg = config_on_gains(&d, &gains);
        let (code, out, err) = rig_out(
            &d,
            &["sim", "--config", cfg.to_str().unwrap(), "--controllers", "passive,nonfragile_hinf", "--duration", "13"],
        );
        assert_eq!(code, 2, "{tag}: {out}\n{err}");
        assert!(err.contains(names) && err.contains("nonfragile_yaw.toml"), "{tag}: {err}");
        assert!(!d.join("sim-out/report.json").exists(), "{tag}: no report from refused files");
    }
}
