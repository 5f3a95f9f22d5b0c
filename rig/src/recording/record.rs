//! `rig record`: every frame of a bus, with its timestamp, to MCAP (`/can/raw`, and physical
//! values with `--decoded`) or a candump log. ID filters, rotation by size or time, receive
//! overflow reported (and recorded) with the exact number of frames the kernel dropped.

use std::collections::BTreeMap;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

use dbc::{Bus, BusError};

use super::mcapfile::{McapOut, Recorded};
use super::rotation::numbered;
use super::{Format, passes};

/// Options of `rig record`.
#[derive(Debug, Clone, Default)]
pub struct RecordOptions {
    /// Bus spec.
    pub bus: String,
    /// Output file (the first of a rotation gets `-0000` before the extension).
    pub out: PathBuf,
    /// Also write decoded physical values (MCAP only).
    pub decoded: bool,
    /// ID filter (empty: everything).
    pub filter: Vec<(u32, u32)>,
    /// Start a new file after this many bytes.
    pub rotate_bytes: Option<u64>,
    /// Start a new file after this long.
    pub rotate_every: Option<Duration>,
    /// Stop after this long.
    pub duration: Option<Duration>,
    /// Stop after this many frames.
    pub max_frames: Option<u64>,
    /// Receive buffer of the socket, bytes (SocketCAN only; 0: the kernel's default).
    pub rcvbuf: i32,
}

/// What a recording did (also `rig record --summary-json`).
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct RecordSummary {
    /// Frames written.
    pub frames: u64,
    /// Frames the filter dropped.
    pub filtered: u64,
    /// Frames the receive path lost (kernel overflow), exactly.
    pub lost: u64,
    /// Remote (RTR) and error frames received: not recorded (both formats here keep data frames).
    pub not_data: u64,
    /// Stamps that would have gone backwards, written as the previous one instead.
    pub held_stamps: u64,
    /// Set when the interface was down at the start (nothing arrives until it is up).
    pub link_down: bool,
    /// Files written.
    pub files: Vec<PathBuf>,
}

enum Sink {
    Mcap(Box<McapOut>),
    Candump(dbc::candump::CandumpWriter<BufWriter<std::fs::File>>, PathBuf),
}

impl Sink {
    fn open(path: &Path, bus: &str) -> anyhow::Result<Self> {
        Ok(match Format::of(path) {
            Format::Mcap => {
                let mut m = McapOut::create(path)?;
                m.metadata(
                    "railrig.recorder",
                    BTreeMap::from([
                        ("bus".to_string(), bus.to_string()),
                        ("rig_version".to_string(), env!("CARGO_PKG_VERSION").to_string()),
                        ("started_unix_ns".to_string(), dbc::realtime_ns().to_string()),
                    ]),
                )?;
                Sink::Mcap(Box::new(m))
            }
            Format::Candump => {
                let f = fileio::create_in_place(path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
                Sink::Candump(dbc::candump::CandumpWriter::new(BufWriter::new(f)), path.to_path_buf())
            }
        })
    }

    fn write(&mut self, r: &Recorded, decoded: bool) -> anyhow::Result<()> {
        match self {
            Sink::Mcap(m) => m.frame(r, decoded)?,
            Sink::Candump(w, p) => {
                w.write(r.t_ns, &r.iface, &r.frame).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?
            }
        }
        Ok(())
    }

    fn flush(&mut self, now_ns: u64) -> anyhow::Result<()> {
        match self {
            Sink::Mcap(m) => m.flush_every(now_ns, 1_000_000_000)?,
            Sink::Candump(w, p) => w.flush().map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?,
        }
        Ok(())
    }

    fn bytes(&self) -> u64 {
        match self {
            Sink::Mcap(m) => m.bytes(),
            Sink::Candump(w, _) => w.bytes(),
        }
    }

    fn finish(self, lost: u64, frames: u64) -> anyhow::Result<()> {
        match self {
            Sink::Mcap(mut m) => {
                m.metadata(
                    "railrig.recorder.counts",
                    BTreeMap::from([
                        ("frames".to_string(), frames.to_string()),
                        ("lost".to_string(), lost.to_string()),
                    ]),
                )?;
                m.finish()?;
            }
            Sink::Candump(w, p) => {
                let mut inner = w.into_inner().map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?;
                inner.flush()?;
            }
        }
        Ok(())
    }
}

/// The interface name a bus spec stands for in recordings.
pub fn iface_name(spec: &str) -> String {
    match dbc::transport::parse_spec(spec) {
        Ok(dbc::transport::Spec::SocketCan(n) | dbc::transport::Spec::Mem(n)) => n.to_string(),
        Err(_) => spec.to_string(),
    }
}

/// Records until SIGINT/SIGTERM, the duration or the count.
pub async fn run(o: &RecordOptions) -> anyhow::Result<RecordSummary> {
    // Registered before the bus opens: a stop sent right after the ready line is not lost.
    let stopped = dbc::shutdown::signal()?;
    tokio::pin!(stopped);
    let mut bus = match dbc::transport::parse_spec(&o.bus) {
        Ok(dbc::transport::Spec::SocketCan(name)) if o.rcvbuf > 0 => {
            dbc::AnyBus::SocketCan(dbc::SocketCanBus::open_with_rcvbuf(name, o.rcvbuf)?)
        }
        _ => dbc::open(&o.bus)?,
    };
    let iface = iface_name(&o.bus);
    let link_down =
        matches!(dbc::transport::parse_spec(&o.bus), Ok(dbc::transport::Spec::SocketCan(n)) if !link_is_up(n));
    if link_down {
        tracing::warn!(iface, "interface is down: nothing will be recorded until it is up");
        eprintln!("rig record: warning: {iface} is down; nothing arrives until it is up");
    }
    let rotating = o.rotate_bytes.is_some() || o.rotate_every.is_some();
    let first = numbered(&o.out, 0, rotating);
    let mut sink = Sink::open(&first, &o.bus)?;
    let offset = super::wall_offset_ns();
    // Scripts start the sender on this line: from here on no frame is missed.
    eprintln!("rig record: recording {iface} to {}", first.display());
    let mut s = RecordSummary { files: vec![first], link_down, ..Default::default() };
    // The last stamp written: a file's log times never decrease (the official mcap reader sorts
    // by log time, and a candump log is read as a time series).
    let mut last_t = 0u64;
    let mut stamp = |t_mono: u64, s: &mut RecordSummary| {
        let t = super::to_wall(t_mono, offset);
        if t < last_t {
            s.held_stamps += 1;
        }
        last_t = last_t.max(t);
        last_t
    };
    let start = tokio::time::Instant::now();
    let mut file = FileCounts { start, frames: 0, lost: 0 };
    let mut tick = tokio::time::interval(Duration::from_millis(50));
    loop {
        if o.duration.is_some_and(|d| start.elapsed() >= d) || o.max_frames.is_some_and(|m| s.frames >= m) {
            break;
        }
        tokio::select! {
            // A stop ends the recording at once, not on the next frame or tick.
            _ = &mut stopped => break,
            r = bus.recv() => match r {
                Ok(tf) => {
                    if !passes(&o.filter, tf.frame.id()) {
                        s.filtered += 1;
                        continue;
                    }
                    let rec = Recorded { t_ns: stamp(tf.t_ns, &mut s), iface: iface.clone(), frame: tf.frame };
                    sink.write(&rec, o.decoded)?;
                    s.frames += 1;
                    file.frames += 1;
                    // Checked per frame (a counter read): a file ends with the frame that took
                    // it past the limit, however busy the bus.
                    if o.rotate_bytes.is_some_and(|b| sink.bytes() >= b) {
                        next_file(o, &mut sink, &mut s, &mut file)?;
                    }
                }
                Err(BusError::RxOverflow { dropped, .. }) => {
                    s.lost += dropped;
                    file.lost += dropped;
                    tracing::warn!(dropped, total = s.lost, "receive overflow: frames lost before they reached rig record");
                }
                Err(e) => return Err(e.into()),
            },
            _ = tick.tick() => {
                sink.flush(dbc::monotonic_ns())?;
                if o.rotate_every.is_some_and(|d| file.start.elapsed() >= d) {
                    next_file(o, &mut sink, &mut s, &mut file)?;
                }
            }
        }
    }
    // Frames still queued in the socket when told to stop are part of the recording.
    while let Ok(Some(tf)) = bus.try_recv() {
        if passes(&o.filter, tf.frame.id()) {
            let rec = Recorded { t_ns: stamp(tf.t_ns, &mut s), iface: iface.clone(), frame: tf.frame };
            sink.write(&rec, o.decoded)?;
            s.frames += 1;
            file.frames += 1;
        }
    }
    sink.finish(file.lost, file.frames)?;
    s.not_data = bus.stats().rx_ignored;
    Ok(s)
}

/// Whether a network interface is administratively up (`IFF_UP` in sysfs); true when that
/// cannot be read (not Linux sysfs, or no such interface: the open reports that).
fn link_is_up(iface: &str) -> bool {
    std::fs::read_to_string(format!("/sys/class/net/{iface}/flags"))
        .ok()
        .and_then(|f| u32::from_str_radix(f.trim().trim_start_matches("0x"), 16).ok())
        .is_none_or(|flags| flags & 1 != 0)
}

/// What the open file of a rotation holds (its counts go into its own metadata).
struct FileCounts {
    start: tokio::time::Instant,
    frames: u64,
    lost: u64,
}

/// Finishes the open file and opens the next number.
fn next_file(o: &RecordOptions, sink: &mut Sink, s: &mut RecordSummary, file: &mut FileCounts) -> anyhow::Result<()> {
    let next = numbered(&o.out, s.files.len(), true);
    let fresh = Sink::open(&next, &o.bus)?;
    std::mem::replace(sink, fresh).finish(file.lost, file.frames)?;
    s.files.push(next);
    *file = FileCounts { start: tokio::time::Instant::now(), frames: 0, lost: 0 };
    Ok(())
}
