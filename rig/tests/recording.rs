//! Recordings: MCAP round trips bit-exactly, bad files give clear errors and never panic, and
//! record → replay → record over the in-process bus gives back the same frames in the same
//! order with the original timing (figures printed).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use std::path::PathBuf;
use std::time::Duration;

use dbc::{CanFrame, CanId, TypedMessage};
use plant_emulator::emulator::{Clock, Emulator, EmulatorConfig};
use plant_emulator::track::TrackKind;
use plant_emulator::{LateralDampers, PlantConfig, Vehicle};
use rig::daemon::state::RigState;
use rig::recording::mcapfile::{self, McapOut, Recorded};
use rig::recording::record::{RecordOptions, RecordSummary, run as record};
use rig::recording::replay::{ReplayOptions, run as replay};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("railrig-rec-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// Real bus traffic: `ticks` ms of emulator frames, plus an unknown-ID frame and an extended one.
fn traffic(ticks: u64) -> Vec<Recorded> {
    let v = Vehicle::default_vehicle();
    let plant = PlantConfig::new(
        v,
        TrackKind::parse("low").unwrap(),
        2,
        ticks as f64 / 1000.0 + 1.0,
        LateralDampers::SemiActive,
    );
    let mut emu = Emulator::new(EmulatorConfig::new(plant, Clock::Lockstep));
    let mut out = Vec::new();
    let mut frames = Vec::new();
    let t0 = 1_765_000_000_000_000_000u64;
    for tick in 0..ticks {
        emu.tick_frames(&mut frames).unwrap();
        for (k, f) in frames.iter().enumerate() {
            out.push(Recorded { t_ns: t0 + tick * 1_000_000 + k as u64 * 130_000, iface: "vcan0".into(), frame: *f });
        }
        if tick % 500 == 7 {
            out.push(Recorded {
                t_ns: t0 + tick * 1_000_000 + 600_000,
                iface: "vcan0".into(),
                frame: CanFrame::new(CanId::extended(0x1234_5678).unwrap(), &[1, 2, 3]).unwrap(),
            });
            out.push(Recorded {
                t_ns: t0 + tick * 1_000_000 + 700_000,
                iface: "vcan0".into(),
                frame: CanFrame::new(CanId::standard(0x7FF).unwrap(), &[]).unwrap(),
            });
        }
        emu.advance().unwrap();
    }
    out
}

/// Both kinds of file: zstd chunks (`McapOut::create`, the logs and recordings) and
/// uncompressed ones (`FileUse::Simulation`, the simulated runs).
#[test]
fn mcap_round_trip_is_bit_exact() {
    for (file_use, name) in [(mcapfile::FileUse::Recording, "zstd"), (mcapfile::FileUse::Simulation, "")] {
        round_trip(file_use, name);
    }
}

fn round_trip(file_use: mcapfile::FileUse, compression: &str) {
    let frames = traffic(500);
    let path = tmp(&format!("rt-{file_use:?}.mcap"));
    let mut m = McapOut::create_whole(&path, file_use).unwrap();
    let mut states = Vec::new();
    for k in 0..2000u64 {
        let x = (k as f64 * 0.7).sin() / 3.0;
        let s = RigState {
            cycle: k,
            t_sensor_ns: k * 1_000_000,
            x_lateral: [x, x * 1e-3, x / 7.0, -x * std::f64::consts::PI],
            force_demand_n: [x * 12_345.678_901, f64::MIN_POSITIVE],
            current_cmd_a: [0.1 + x, 2.0 - 1e-15],
            faults: (k % 255) as u16,
            ..RigState::default()
        };
        m.state(k, &s).unwrap();
        states.push((k, s));
    }
    for r in &frames {
        m.frame(r, true).unwrap();
    }
    let mut plant = Vec::new();
    for k in 0..700u64 {
        let x = (k as f64 * 0.3).cos() * 0.25;
        let p = mcapfile::PlantSample {
            lateral_mps2: x,
            front_mps2: -x / 3.0,
            rear_mps2: x * 1e-9,
            yaw_radps2: x * x,
            roll_radps2: -x,
            current_front_a: 0.2 + x,
            current_rear_a: 1.9 - x,
            failsafe: k % 100 == 3,
        };
        m.plant(k * 1_000_000, &p).unwrap();
        plant.push((k * 1_000_000, p));
    }
    m.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    assert!(!summary.chunk_indexes.is_empty());
    for c in &summary.chunk_indexes {
        assert_eq!(c.compression, compression, "{file_use:?}: chunks of the wrong compression");
    }
    let c = mcapfile::read(&path).unwrap();
    assert!(c.truncated.is_none());
    assert_eq!(c.states, states, "every f64 back bit for bit");
    assert_eq!(c.frames, frames);
    assert_eq!(c.plant, plant);
    // The report's read: /plant/body alone, the same samples; the rest walked and counted.
    let only = mcapfile::read_topics(&path, mcapfile::Topics::PLANT).unwrap();
    assert!(only.truncated.is_none());
    assert_eq!(only.plant, plant);
    assert!(only.states.is_empty() && only.frames.is_empty());
    assert_eq!(only.other_messages, c.other_messages + (states.len() + frames.len()) as u64);
    println!(
        "round trip, {file_use:?}: {} states, {} frames, {} bytes",
        states.len(),
        frames.len(),
        std::fs::metadata(&path).unwrap().len()
    );
}

/// A file whose `/rig/state` and `/plant/body` channels are JSON, as railrig wrote them before
/// they became CDR (the writer is the mcap crate's, the JSON serde_json's), reads as before; a channel
/// in an encoding we do not write, or a CDR message that does not parse, is a one-line error.
#[test]
fn json_recordings_of_before_cdr_still_read() {
    let write = |path: &std::path::Path, state_encoding: &str, state_payload: &dyn Fn(&RigState) -> Vec<u8>| {
        let mut w = mcap::Writer::new(std::io::BufWriter::new(std::fs::File::create(path).unwrap())).unwrap();
        let ss = w.add_schema("railrig.RigState", "jsonschema", mcapfile::state_schema().as_bytes()).unwrap();
        let sc = w.add_channel(ss, mcapfile::STATE_TOPIC, state_encoding, &Default::default()).unwrap();
        let ps = w.add_schema("railrig.PlantSample", "jsonschema", b"{}").unwrap();
        let pc = w.add_channel(ps, mcapfile::PLANT_TOPIC, "json", &Default::default()).unwrap();
        let mut want = (Vec::new(), Vec::new());
        for k in 0..300u64 {
            let s = RigState { cycle: k, x_lateral: [k as f64 / 7.0, -1e-9, 0.5, 3.0], mode: 2, ..RigState::default() };
            let p = mcapfile::PlantSample { lateral_mps2: (k as f64).sqrt(), failsafe: k == 7, ..Default::default() };
            let h = |channel_id, t| mcap::records::MessageHeader {
                channel_id,
                sequence: k as u32,
                log_time: t,
                publish_time: t,
            };
            w.write_to_known_channel(&h(sc, k * 1000), &state_payload(&s)).unwrap();
            w.write_to_known_channel(&h(pc, k * 1000), &serde_json::to_vec(&p).unwrap()).unwrap();
            want.0.push((k * 1000, s));
            want.1.push((k * 1000, p));
        }
        w.finish().unwrap();
        want
    };
    let path = tmp("json-era.mcap");
    let (states, plant) = write(&path, "json", &|s| serde_json::to_vec(s).unwrap());
    let c = mcapfile::read(&path).unwrap();
    assert!(c.truncated.is_none());
    assert_eq!((c.states, c.plant), (states, plant));

    let path = tmp("protobuf.mcap");
    write(&path, "protobuf", &|_| vec![8, 1]);
    let e = mcapfile::read(&path).unwrap_err().to_string();
    assert!(e.contains("message 1 on /rig/state") && e.contains("neither cdr nor json"), "{e}");
    assert_eq!(e.lines().count(), 1, "{e}");

    let path = tmp("bad-cdr.mcap");
    write(&path, "cdr", &|_| vec![0, 1, 0, 0, 1, 2, 3]);
    let e = mcapfile::read(&path).unwrap_err().to_string();
    assert!(e.contains("message 1 on /rig/state") && e.contains("CDR"), "{e}");
}

#[test]
fn bad_files_are_clear_errors() {
    let (frames, _) = (traffic(50), ());
    let path = tmp("good.mcap");
    let mut m = McapOut::create(&path).unwrap();
    for r in &frames {
        m.frame(r, false).unwrap();
    }
    m.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();

    let foreign = tmp("foreign.mcap");
    std::fs::write(&foreign, b"this is not an mcap file at all").unwrap();
    let e = mcapfile::read(&foreign).unwrap_err().to_string();
    assert!(e.contains("not an MCAP file"), "{e}");
    std::fs::write(&foreign, b"").unwrap();
    assert!(mcapfile::read(&foreign).is_err());

    // Cut at every 997th byte: never a panic; what is recovered is a prefix of the truth.
    let cut = tmp("cut.mcap");
    for n in (8..bytes.len()).step_by(997) {
        std::fs::write(&cut, &bytes[..n]).unwrap();
        if let Ok(c) = mcapfile::read(&cut) {
            assert_eq!(c.frames[..], frames[..c.frames.len()], "cut at {n}");
        }
    }
    // Corrupted bytes in the middle: an error or a prefix, never a panic.
    let mut bad = bytes.clone();
    for k in (200..bad.len() - 100).step_by(401) {
        bad[k] ^= 0x5A;
    }
    std::fs::write(&cut, &bad).unwrap();
    match mcapfile::read(&cut) {
        Ok(c) => assert!(c.frames.len() <= frames.len()),
        Err(e) => println!("corrupted file: {e}"),
    }
    // A candump log with a broken line: the line number.
    let log = tmp("bad.log");
    std::fs::write(&log, "(1.000000) vcan0 100#0011\n(1.001000) vcan0 10G#00\n").unwrap();
    let e = rig::recording::read_frames(&log).unwrap_err().to_string();
    println!("bad candump: {e}");
    assert!(e.contains(":2") || e.contains("line 2"), "{e}");
}

/// Offset of the first chunk record (opcode 0x06) in an MCAP file, walking the records.
fn first_chunk(bytes: &[u8]) -> usize {
    let mut at = 8;
    while bytes[at] != 0x06 {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        at += 9 + len;
    }
    at
}

/// Hostile recordings: length fields are corruption-checked before anything is allocated. Each of these
/// files aborted the process (`memory allocation of … bytes failed`, SIGABRT in the mcap crate)
/// or decoded a damaged chunk's bytes as messages before the reader was bounded.
#[test]
fn corrupt_length_fields_are_errors_not_aborts() {
    let frames = traffic(300);
    let path = tmp("lengths.mcap");
    let mut m = McapOut::create(&path).unwrap();
    for r in &frames {
        m.frame(r, true).unwrap();
    }
    m.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let chunk = first_chunk(&bytes);
    let bad = tmp("lengths-bad.mcap");
    let check = |what: &str, b: &[u8]| {
        std::fs::write(&bad, b).unwrap();
        let c = mcapfile::read(&bad).unwrap();
        let why = c.truncated.clone().unwrap_or_else(|| panic!("{what}: read as whole"));
        assert_eq!(c.frames[..], frames[..c.frames.len()], "{what}: a prefix of the truth");
        println!("{what}: {} of {} frames kept, then: {why}", c.frames.len(), frames.len());
    };
    // The chunk's uncompressed size (after opcode, length, start and end time): 3.7e18 bytes.
    let mut b = bytes.clone();
    b[chunk + 25..chunk + 33].copy_from_slice(&0x3434_3434_3434_3434u64.to_le_bytes());
    check("uncompressed size 3.7e18", &b);
    // The chunk record's own length.
    let mut b = bytes.clone();
    b[chunk + 1..chunk + 9].copy_from_slice(&(u64::MAX / 3).to_le_bytes());
    check("chunk length 6e18", &b);
    // One bit inside the compressed records: the chunk's CRC refuses it.
    let mut b = bytes.clone();
    b[chunk + 200] ^= 0x08;
    check("bit flip in the zstd data", &b);
    // One flipped bit at every 29th byte of the file (the old reader aborted on several: a
    // garbage record length inside a damaged chunk): never an abort, and what is read back is a
    // prefix of the truth.
    let (mut damaged, mut whole) = (0, 0);
    for at in (8..bytes.len()).step_by(29) {
        let mut b = bytes.clone();
        b[at] ^= 1 << (at % 8);
        std::fs::write(&bad, &b).unwrap();
        match mcapfile::read(&bad) {
            Ok(c) => {
                assert_eq!(c.frames[..], frames[..c.frames.len()], "flip at {at}: a prefix of the truth");
                if c.truncated.is_some() {
                    damaged += 1
                } else {
                    assert_eq!(c.frames.len(), frames.len(), "flip at {at}: frames lost without a word");
                    whole += 1
                }
            }
            Err(e) => assert!(!e.to_string().is_empty()),
        }
    }
    println!("single-bit flips: {damaged} reported damaged, {whole} read whole (outside the chunks' data)");
    assert!(mcapfile::record_length_limit(b.len() as u64) <= 1 << 30);
}

/// Records `mem:NAME` in a thread until `n` frames have arrived.
/// Waits until `k` parties have joined `mem:NAME` (the test's own, which holds the bus open, and
/// a recorder started on another thread): the sender may go then, on a busy machine as on an
/// idle one.
fn joined(name: &str, k: usize) {
    let t0 = std::time::Instant::now();
    while dbc::MemBus::parties(name) < k {
        assert!(t0.elapsed() < Duration::from_secs(60), "mem:{name}: {k} parties not there within 60 s");
        std::thread::sleep(Duration::from_millis(1));
    }
}

fn recorder(name: &str, out: PathBuf, n: u64) -> std::thread::JoinHandle<RecordSummary> {
    rotating_recorder(name, out, n, None, None)
}

fn gaps(f: &[Recorded]) -> Vec<i64> {
    f.windows(2).map(|w| w[1].t_ns as i64 - w[0].t_ns as i64).collect()
}

fn timing_report(name: &str, src: &[Recorded], got: &[Recorded]) {
    let mut d: Vec<u64> = gaps(src).iter().zip(gaps(got)).map(|(a, b)| (a - b).unsigned_abs()).collect();
    d.sort_unstable();
    let span = |f: &[Recorded]| f.last().unwrap().t_ns - f[0].t_ns;
    println!(
        "{name}: inter-frame gap error median {:.1} us, p99 {:.1} us; span {:.3} ms recorded vs {:.3} ms source",
        d[d.len() / 2] as f64 / 1e3,
        d[d.len() * 99 / 100] as f64 / 1e3,
        span(got) as f64 / 1e6,
        span(src) as f64 / 1e6
    );
}

#[test]
fn record_replay_record_is_bit_exact_in_frames_and_order() {
    let src = traffic(2000);
    let n = src.len() as u64;
    let name = format!("rrr{}", std::process::id());
    // Room for the whole recording: a receiver starved by a busy machine still loses nothing.
    let _room = dbc::MemBus::open_with_capacity(&name, src.len() + 16);

    let out1 = tmp("pass1.mcap");
    let rec = recorder(&name, out1.clone(), n);
    joined(&name, 2);
    let o = ReplayOptions::onto(format!("mem:{name}"));
    let s1 = replay(&src, &o).unwrap();
    println!("replay 1: {s1}");
    let sum1 = rec.join().unwrap();
    assert_eq!((sum1.frames, sum1.lost), (n, 0));
    let got1 = mcapfile::read(&out1).unwrap().frames;
    let strip = |f: &[Recorded]| f.iter().map(|r| r.frame).collect::<Vec<_>>();
    assert_eq!(strip(&got1), strip(&src), "pass 1: same frames, same order");
    assert!(got1.iter().all(|r| r.iface == name));
    timing_report("pass 1", &src, &got1);

    // The recording replays again, to a candump log this time.
    let out2 = tmp("pass2.log");
    let rec = recorder(&name, out2.clone(), n);
    joined(&name, 2);
    let s2 = replay(&got1, &o).unwrap();
    println!("replay 2: {s2}");
    rec.join().unwrap();
    let (got2, _) = rig::recording::read_frames(&out2).unwrap();
    assert_eq!(strip(&got2), strip(&src), "pass 2: same frames, same order");
    timing_report("pass 2", &src, &got2);

    // Filter, speed and ignore-timestamps.
    let out3 = tmp("pass3.log");
    let sensors = src.iter().filter(|r| r.frame.id() == dbc::SensorFront::ID).count() as u64;
    let rec = recorder(&name, out3.clone(), sensors);
    joined(&name, 2);
    let fast = ReplayOptions { speed: 4.0, filter: rig::recording::parse_filter("100").unwrap(), ..o.clone() };
    let t = std::time::Instant::now();
    let s3 = replay(&src, &fast).unwrap();
    let wall = t.elapsed();
    rec.join().unwrap();
    println!("replay 4x, filter 100: {s3}; wall {:.0} ms for a {:.0} ms recording", wall.as_secs_f64() * 1e3, 2000.0);
    assert_eq!(s3.sent, sensors);
    let (got3, _) = rig::recording::read_frames(&out3).unwrap();
    assert!(got3.iter().all(|r| r.frame.id() == dbc::SensorFront::ID) && got3.len() as u64 == sensors);
    // The speed factor: the replay never sends a frame before its deadline, so at 4x it takes
    // at least a quarter of the recording's span — a bound a busy machine cannot break (it
    // only makes the replay later). The recorded gaps, printed: 250 us apart on an idle machine.
    let front: Vec<u64> = src.iter().filter(|r| r.frame.id() == dbc::SensorFront::ID).map(|r| r.t_ns).collect();
    let span_ns = front[front.len() - 1] - front[0];
    assert!(wall.as_nanos() as u64 >= span_ns / 4, "{wall:?} for a {span_ns} ns span at 4x");
    let mut g = gaps(&got3);
    g.sort_unstable();
    let median_us = g[g.len() / 2] as f64 / 1e3;
    println!("replay 4x: median gap {median_us:.1} us between SensorFront frames (1000 us recorded)");
}

/// Chunks of an MCAP file, from its summary.
fn chunks(path: &std::path::Path) -> usize {
    let bytes = std::fs::read(path).unwrap();
    mcap::read::Summary::read(&bytes).unwrap().unwrap().chunk_indexes.len()
}

#[test]
fn mcap_size_is_known_without_closing_chunks() {
    // Rotation by size asks the size every 50 ms; asking must not close the open chunk.
    let src = traffic(4000);
    let (asked, quiet) = (tmp("asked.mcap"), tmp("quiet.mcap"));
    let mut a = McapOut::create(&asked).unwrap();
    let mut q = McapOut::create(&quiet).unwrap();
    let mut last = 0;
    for (k, r) in src.iter().enumerate() {
        a.frame(r, false).unwrap();
        q.frame(r, false).unwrap();
        if k % 50 == 0 {
            let now = a.bytes();
            assert!(now >= last, "size went back: {now} < {last}");
            last = now;
        }
    }
    let before_finish = a.bytes();
    a.finish().unwrap();
    q.finish().unwrap();
    let size = std::fs::metadata(&asked).unwrap().len();
    let (ca, cq) = (chunks(&asked), chunks(&quiet));
    println!(
        "{} frames: {ca} chunks with the size asked {} times, {cq} without; size {before_finish} B before finish, {size} B after",
        src.len(),
        src.len() / 50 + 1
    );
    assert_eq!(ca, cq, "asking the size closed chunks");
    assert!(before_finish > 0 && before_finish <= size);
    assert_eq!(mcapfile::read(&asked).unwrap().frames.len(), src.len());
}

/// Records `mem:NAME` in a thread, rotating as told, until `n` frames have arrived.
fn rotating_recorder(
    name: &str,
    out: PathBuf,
    n: u64,
    rotate_bytes: Option<u64>,
    rotate_every: Option<Duration>,
) -> std::thread::JoinHandle<RecordSummary> {
    let o = RecordOptions {
        bus: format!("mem:{name}"),
        out,
        max_frames: Some(n),
        duration: Some(Duration::from_secs(60)),
        rotate_bytes,
        rotate_every,
        ..RecordOptions::default()
    };
    std::thread::spawn(move || {
        let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
        rt.block_on(record(&o)).unwrap()
    })
}

fn back_to_back(name: &str, gap_us: u64) -> ReplayOptions {
    ReplayOptions {
        ignore_timestamps: true,
        gap: Duration::from_micros(gap_us),
        ..ReplayOptions::onto(format!("mem:{name}"))
    }
}

/// Replays `ticks` of traffic back to back (40 µs apart) into a recorder rotating at `limit`
/// bytes: the frames sent, what the recorder did (every frame, none lost), each file's size.
fn rotate_by_size(tag: &str, file: &str, ticks: u64, limit: u64) -> (Vec<Recorded>, RecordSummary, Vec<u64>) {
    let src = traffic(ticks);
    let n = src.len() as u64;
    let name = format!("{tag}{}", std::process::id());
    // Room for the whole recording: a receiver starved by a busy machine still loses nothing.
    let _room = dbc::MemBus::open_with_capacity(&name, src.len() + 16);
    let rec = rotating_recorder(&name, tmp(file), n, Some(limit), None);
    joined(&name, 2);
    replay(&src, &back_to_back(&name, 40)).unwrap();
    let s = rec.join().unwrap();
    assert_eq!((s.frames, s.lost), (n, 0));
    let sizes = s.files.iter().map(|f| std::fs::metadata(f).unwrap().len()).collect();
    (src, s, sizes)
}

/// The frames of each file of a rotation.
fn frames_per_file(files: &[PathBuf]) -> Vec<Vec<CanFrame>> {
    files.iter().map(|f| rig::recording::read_frames(f).unwrap().0.into_iter().map(|r| r.frame).collect()).collect()
}

/// The frames of a rotation's files, in file order, are the frames sent.
fn assert_same_frames(per_file: Vec<Vec<CanFrame>>, src: &[Recorded]) {
    let all: Vec<CanFrame> = per_file.into_iter().flatten().collect();
    assert_eq!(all, src.iter().map(|r| r.frame).collect::<Vec<_>>(), "same frames, same order, across the files");
}

#[test]
fn rotation_by_size_splits_mcap_files_without_losing_a_frame() {
    let limit = 48 * 1024;
    let (src, s, sizes) = rotate_by_size("rot", "rot.mcap", 8000, limit);
    let names: Vec<String> = s.files.iter().map(|f| f.file_name().unwrap().to_string_lossy().into_owned()).collect();
    println!("{} frames in {} files {names:?}, sizes {sizes:?} B (limit {limit} B)", s.frames, s.files.len());
    assert!(s.files.len() >= 3, "{names:?}");
    assert_eq!(names[0], "rot-0000.mcap");
    // Every file but the last reached the limit; each is a complete, indexed MCAP.
    assert!(sizes[..sizes.len() - 1].iter().all(|&b| b >= limit), "{sizes:?}");
    let mut per_file = Vec::new();
    for f in &s.files {
        let c = mcapfile::read(f).unwrap();
        assert!(c.truncated.is_none(), "{}: {:?}", f.display(), c.truncated);
        assert!(c.metadata.iter().any(|(k, _)| k == "railrig.recorder.counts"), "{}", f.display());
        per_file.push(c.frames.into_iter().map(|r| r.frame).collect());
    }
    assert_same_frames(per_file, &src);
}

#[test]
fn rotation_by_size_cuts_candump_logs_at_the_first_line_past_the_limit() {
    let limit = 32 * 1024;
    let (src, s, sizes) = rotate_by_size("rotc", "rotc.log", 2000, limit);
    println!("{} frames in {} candump logs, sizes {sizes:?} B (limit {limit} B)", s.frames, s.files.len());
    assert!(s.files.len() >= 3, "{sizes:?}");
    // The byte count is exact: a file is cut by the line that takes it past the limit, so it
    // ends less than one line beyond it.
    let longest =
        s.files.iter().flat_map(|f| std::fs::read_to_string(f).unwrap().lines().map(str::len).collect::<Vec<_>>());
    let line = longest.max().unwrap() as u64 + 1;
    assert!(
        sizes[..sizes.len() - 1].iter().all(|&b| (limit..limit + line).contains(&b)),
        "{sizes:?}, lines up to {line} B"
    );
    assert_same_frames(frames_per_file(&s.files), &src);
}

#[test]
fn rotation_by_time_splits_candump_logs_without_losing_a_frame() {
    let src = traffic(3000);
    let n = src.len() as u64;
    let name = format!("rott{}", std::process::id());
    // Room for the whole recording: a receiver starved by a busy machine still loses nothing.
    let _room = dbc::MemBus::open_with_capacity(&name, src.len() + 16);
    let rec = rotating_recorder(&name, tmp("rot.log"), n, None, Some(Duration::from_millis(300)));
    joined(&name, 2);
    // About 1.3 s of traffic: four or five files of 300 ms.
    replay(&src, &back_to_back(&name, 200)).unwrap();
    let s = rec.join().unwrap();
    assert_eq!((s.frames, s.lost), (n, 0));
    let per_file = frames_per_file(&s.files);
    let counts: Vec<usize> = per_file.iter().map(Vec::len).collect();
    println!("{n} frames in {} candump logs of {counts:?} frames", s.files.len());
    assert!(s.files.len() >= 2, "{counts:?}");
    assert_same_frames(per_file, &src);
}

/// A recording whose second frame is stamped before its first (the file): with two
/// passes the gap between passes wrapped to ~584 years. Now the schedule follows the running
/// maximum of the stamps: both passes end at once and the backwards frame is counted.
#[test]
fn replay_of_backwards_stamps_never_waits_into_the_past() {
    let f = |t_ns: u64, b: u8| Recorded {
        t_ns,
        iface: "vcan0".into(),
        frame: CanFrame::new(CanId::standard(0x123).unwrap(), &[b]).unwrap(),
    };
    let src = vec![f(5_000_000, 1), f(1_000_000, 2), f(6_000_000, 3)];
    let name = format!("back{}", std::process::id());
    let o = ReplayOptions { loops: 2, ..ReplayOptions::onto(format!("mem:{name}")) };
    let t = std::time::Instant::now();
    let s = replay(&src, &o).unwrap();
    println!("{s}; wall {:?}", t.elapsed());
    assert_eq!(s.sent, 6);
    assert_eq!(s.backwards, 1);
    assert!(s.to_string().contains("1 frames stamped earlier than one before them"), "{s}");
    assert!(t.elapsed() < Duration::from_secs(5), "{:?}", t.elapsed());
}

/// An uncompressed chunk whose first record claims more bytes than the chunk has left: the mcap
/// crate's reader (0.26.0) subtracts unchecked and panicked here (`attempt to subtract with
/// overflow`, found by the `mcap` fuzz target). The chunk is refused before the reader sees it.
#[test]
fn an_uncompressed_chunk_overrun_is_damage_not_a_panic() {
    let seed = concat!(env!("CARGO_MANIFEST_DIR"), "/../fuzz/corpus/mcap/regression-uncompressed-chunk-overrun");
    let path = tmp("overrun.mcap");
    std::fs::copy(seed, &path).unwrap();
    let c = mcapfile::read(&path).unwrap();
    assert!(c.frames.is_empty() && c.states.is_empty());
    assert_eq!(
        c.truncated.as_deref(),
        Some("damaged chunk at byte 101: record 0: length 32 beyond the 22 bytes left in the chunk")
    );
}

/// `rig decode` of a candump log: values at each signal's resolution (0.3 m/s², not
/// 0.30000000000000004), and the E2E column of each protected frame: in sequence, a counter
/// jump, a corrupted CRC. A `rig sim` file, which holds no bus frames, is refused (exit 2) with
/// why.
#[test]
fn decode_prints_resolution_and_e2e_and_refuses_a_sim_file() {
    let dir = std::env::temp_dir().join(format!("railrig-decode-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut tx = dbc::E2eTx::for_message::<dbc::SensorFront>();
    let m = dbc::SensorFront {
        body_accel_front_mps2: 0.3,
        bogie_accel_front_mps2: -1.2,
        lat_stroke_front_m: 0.0042,
        roll_stroke_front_m: 0.0,
    };
    let frames: Vec<dbc::CanFrame> = (0..4).map(|_| tx.encode(&m).unwrap()).collect();
    let mut bad = frames[3];
    bad.data_mut()[1] ^= 0x01; // a payload bit flipped: the CRC no longer matches
    let mut log = String::new();
    // Frames 0 and 1 in sequence, 2 dropped (a counter jump at 3), then 3 corrupted.
    for (k, f) in [frames[0], frames[1], frames[3], bad].iter().enumerate() {
        dbc::candump::format_line(&mut log, 1_000_000 * (k as u64 + 1), "vcan0", f).unwrap();
        log.push('\n');
    }
    let path = dir.join("front.log");
    std::fs::write(&path, log).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_rig")).arg("decode").arg(&path).output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 4, "{text}");
    // Each value to its signal's scale (0.001 m/s^2, 0.00001 m), nothing beyond it.
    assert!(
        lines[0].contains(":: SensorFront(") && lines[0].contains("body_accel_front_mps2: 0.300 m/s^2"),
        "{}",
        lines[0]
    );
    assert!(lines[0].contains("lat_stroke_front_m: 0.00420 m,"), "{}", lines[0]);
    assert!(!text.contains("0000001") && !text.contains("9999999"), "float noise: {text}");
    assert!(lines[0].ends_with("| e2e ok") && lines[1].ends_with("| e2e ok"), "{text}");
    assert!(lines[2].ends_with("| e2e counter jump (1 lost)"), "{}", lines[2]);
    assert!(lines[3].ends_with("| e2e CRC mismatch"), "{}", lines[3]);
    // A `rig sim` run's file.
    let sim = dir.join("sim");
    let s = std::process::Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(["sim", "--controllers", "passive", "--duration", "13", "--config"])
        .arg(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/default.toml"))
        .arg("--out")
        .arg(&sim)
        .output()
        .unwrap();
    assert!(s.status.success(), "{}", String::from_utf8_lossy(&s.stderr));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_rig"))
        .arg("decode")
        .arg(sim.join("passive.mcap"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("no bus frames to decode: a `rig sim` run") && err.trim().lines().count() == 1, "{err}");
    let _ = std::fs::remove_dir_all(dir);
}
