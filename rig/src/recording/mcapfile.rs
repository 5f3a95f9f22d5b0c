//! MCAP files of railrig: the channels, their schemas, a writer that survives being killed, and
//! a reader that recovers what a killed writer left.
//!
//! Encoding: the two 1 kHz channels are **ROS 2 CDR** with a `ros2msg` schema ([`super::cdr`]);
//! the frame channels are **JSON with a JSON Schema**. Foxglove decodes both and plots fields
//! directly (`/rig/state.x_lateral[0]`), the official `mcap` tools read both (CDR through
//! `mcap-ros2-support`), and zstd chunks take some of the size back (simulated runs' chunks are
//! left uncompressed: [`FileUse`]; `cargo bench -p rig --bench recording` prints bytes per
//! minute).
//! Channels:
//!
//! | topic | encoding | schema | one message per |
//! |---|---|---|---|
//! | `/rig/state` | cdr | `railrig/msg/RigState` | control cycle (`rig log`, `rig sim`) |
//! | `/plant/body` | cdr | `railrig/msg/PlantSample` | plant tick (`rig sim`) |
//! | `/can/raw` | json | `railrig.CanFrame` | CAN frame: interface, ID, exact bytes (`rig record`, enough to replay bit-exactly) |
//! | `/can/decoded/<Message>` | json | `railrig.<Message>` | CAN frame of a DBC message: physical values (`rig record --decoded`) |
//!
//! Older files hold JSON on `/rig/state` and `/plant/body` (before they became CDR); the reader goes by
//! each channel's message encoding and reads both.
//!
//! Log and publish times are wall-clock ns (CLOCK_REALTIME, as Foxglove and candump expect);
//! the bus's monotonic timestamps are moved to it by one offset taken at start.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use dbc::{CanFrame, CanId, MessageSpec};
use serde::{Deserialize, Serialize};

use crate::daemon::state::RigState;

/// Topic of the daemon's state.
pub const STATE_TOPIC: &str = "/rig/state";
/// Topic of raw CAN frames.
pub const RAW_TOPIC: &str = "/can/raw";
/// Prefix of the decoded topics.
pub const DECODED_PREFIX: &str = "/can/decoded/";
/// Topic of the emulated vehicle's true motion (`rig sim` only).
pub const PLANT_TOPIC: &str = "/plant/body";

/// The emulated car body's true motion in one tick (`rig sim`): what ride comfort is judged on.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PlantSample {
    /// Car-body lateral acceleration at the CG, m/s².
    pub lateral_mps2: f64,
    /// Above the front bogie, m/s².
    pub front_mps2: f64,
    /// Above the rear bogie, m/s².
    pub rear_mps2: f64,
    /// Yaw angular acceleration, rad/s².
    pub yaw_radps2: f64,
    /// Roll angular acceleration, rad/s².
    pub roll_radps2: f64,
    /// Currents the damper drivers applied, A.
    pub current_front_a: f64,
    /// Rear, A.
    pub current_rear_a: f64,
    /// The drivers were in fail-safe.
    pub failsafe: bool,
}

/// What went wrong writing an MCAP file, by the layer that refused.
#[derive(Debug, thiserror::Error)]
pub enum McapProblem {
    /// The mcap crate (records, chunks, channels, I/O under it).
    #[error(transparent)]
    Mcap(#[from] mcap::McapError),
    /// A message's JSON encoding.
    #[error("JSON encoding: {0}")]
    Json(#[from] serde_json::Error),
    /// A message's CDR encoding.
    #[error("CDR encoding: {0}")]
    Cdr(#[from] cdr_encoding::Error),
}

/// Why a file could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// OS error on the file.
    #[error("{path}: {error}")]
    Io {
        /// File.
        path: PathBuf,
        /// Error.
        #[source]
        error: std::io::Error,
    },
    /// The MCAP writer or a message's encoding refused.
    #[error("{path}: MCAP: {problem}")]
    Mcap {
        /// File.
        path: PathBuf,
        /// What refused.
        #[source]
        problem: McapProblem,
    },
    /// The file ended or broke mid-way; what came before was recovered.
    #[error("{path}: {message} after {recovered} complete messages (file is {len} bytes); those were recovered")]
    Truncated {
        /// File.
        path: PathBuf,
        /// What the reader said.
        message: String,
        /// Messages read before the fault.
        recovered: usize,
        /// File length.
        len: u64,
    },
    /// Not an MCAP file, or no railrig channel in it.
    #[error("{path}: {message}")]
    Foreign {
        /// File.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// One raw CAN frame as stored on `/can/raw`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RawFrame {
    /// Interface it was received on (`vcan0`, or the bus spec's name).
    pub iface: String,
    /// Identifier (11 or 29 bits).
    pub id: u32,
    /// 29-bit identifier.
    pub extended: bool,
    /// The payload, exactly.
    pub data: Vec<u8>,
}

impl RawFrame {
    /// From a frame.
    pub fn new(iface: &str, frame: &CanFrame) -> Self {
        let id = frame.id();
        Self { iface: iface.to_string(), id: id.raw(), extended: id.is_extended(), data: frame.data().to_vec() }
    }

    /// Back to a frame; `None` if the stored values are not a classic CAN frame.
    pub fn frame(&self) -> Option<CanFrame> {
        let id = if self.extended { CanId::extended(self.id)? } else { CanId::standard(u16::try_from(self.id).ok()?)? };
        CanFrame::new(id, &self.data)
    }
}

/// A frame with its wall-clock time and interface: what recordings hold.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Recorded {
    /// Wall-clock receive time, ns since the epoch.
    pub t_ns: u64,
    /// Interface.
    pub iface: String,
    /// The frame.
    pub frame: CanFrame,
}

/// JSON Schema of [`RigState`] (kept in step with the struct by a test).
pub fn state_schema() -> String {
    let mut props = serde_json::Map::new();
    let v = serde_json::to_value(RigState::default()).unwrap_or_default();
    if let serde_json::Value::Object(fields) = v {
        for (k, val) in fields {
            let t = match val {
                serde_json::Value::Array(a) => {
                    serde_json::json!({"type": "array", "items": {"type": "number"}, "minItems": a.len(), "maxItems": a.len()})
                }
                serde_json::Value::Number(n) if n.is_f64() => serde_json::json!({"type": "number"}),
                _ => serde_json::json!({"type": "integer"}),
            };
            props.insert(k, t);
        }
    }
    let required: Vec<String> = props.keys().cloned().collect();
    serde_json::json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "railrig.RigState",
        "description": "One control cycle of the rig daemon, SI units (rig/src/daemon/state.rs).",
        "type": "object",
        "properties": props,
        "required": required,
        "additionalProperties": false,
    })
    .to_string()
}

fn raw_schema() -> String {
    serde_json::json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "railrig.CanFrame",
        "description": "A classic CAN frame exactly as on the bus.",
        "type": "object",
        "properties": {
            "iface": {"type": "string"},
            "id": {"type": "integer"},
            "extended": {"type": "boolean"},
            "data": {"type": "array", "items": {"type": "integer", "minimum": 0, "maximum": 255}, "maxItems": 8},
        },
        "required": ["iface", "id", "extended", "data"],
        "additionalProperties": false,
    })
    .to_string()
}

fn decoded_schema(spec: &MessageSpec) -> String {
    let mut props = serde_json::Map::new();
    for s in spec.signals {
        props.insert(
            s.name.to_string(),
            serde_json::json!({"type": "number", "description": format!("{} [{}]", s.comment, s.unit)}),
        );
    }
    let required: Vec<&str> = spec.signals.iter().map(|s| s.name).collect();
    serde_json::json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": format!("railrig.{}", spec.name),
        "description": spec.comment,
        "type": "object",
        "properties": props,
        "required": required,
        "additionalProperties": false,
    })
    .to_string()
}

/// A writer that knows how far the file reaches, so that rotation by size can ask without a
/// flush (an MCAP flush closes the open chunk: asking every 50 ms made 50 ms chunks).
/// (The writer owns it; the count is shared because `mcap::Writer` does not lend it back.)
struct Counted<W> {
    inner: W,
    pos: u64,
    end: Arc<AtomicU64>,
}

impl<W> Counted<W> {
    fn new(inner: W, end: Arc<AtomicU64>) -> Self {
        Self { inner, pos: 0, end }
    }
}

impl<W: Write> Write for Counted<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.pos += n as u64;
        self.end.fetch_max(self.pos, Ordering::Relaxed);
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

impl<W: Seek> Seek for Counted<W> {
    fn seek(&mut self, to: SeekFrom) -> std::io::Result<u64> {
        self.pos = self.inner.seek(to)?;
        self.end.fetch_max(self.pos, Ordering::Relaxed);
        Ok(self.pos)
    }
}

/// The MCAP writer of railrig's recordings.
pub struct McapOut {
    path: PathBuf,
    w: mcap::Writer<Counted<BufWriter<File>>>,
    end: Arc<AtomicU64>,
    seq: u32,
    state_channel: Option<u16>,
    plant_channel: Option<u16>,
    raw_channel: Option<u16>,
    decoded: BTreeMap<u32, u16>,
    last_flush_ns: u64,
    /// Messages written.
    pub messages: u64,
    /// The encoded message being written, reused: no allocation per message.
    buf: Vec<u8>,
    file_use: FileUse,
    /// Set for a file made whole ([`McapOut::create_whole`]): the temporary file renamed into
    /// place by [`McapOut::finish`], removed if the writer is dropped before.
    pending: Option<fileio::Pending>,
}

fn mcap_err(path: &Path, e: impl Into<McapProblem>) -> FileError {
    FileError::Mcap { path: path.into(), problem: e.into() }
}

/// What a file is for, which decides how its chunks are compressed and whether closing it waits
/// for the disk. Our chunks are mostly binary floats, which compress little whatever the codec.
/// Measured on the default `rig sim` (docs/study.md): of a run's 23.5 MB of chunk data
/// zstd level 1 keeps 11.6 MB (2.01×), LZ4 13.8 MB (1.70×); a file of `/rig/state` alone
/// (records, chunks and index, as `rig log` writes it) takes 164 B a state in zstd chunks
/// against 188 B in LZ4.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileUse {
    /// What runs in real time and is kept: the train's logs, `rig record`, conversions. zstd
    /// level 1 (its fastest strategy; the default 3 had been 12 % of a `rig sim` under `perf`),
    /// the smaller file for a log budgeted by disk (16 GiB hold 29 hours of states where LZ4's
    /// would hold 25; at 1 kHz writing a minute of states takes 0.13 s, a five-hundredth of a
    /// core). [`McapOut::finish`] syncs the file to the disk: a log must survive the power going.
    Recording,
    /// Simulated runs (`rig sim`), which make a minute of messages in a third of a second.
    /// Uncompressed chunks: LZ4 at its default level, tried before, was still 16 % of
    /// the default `rig sim`'s instructions (`valgrind --tool=callgrind`, 16.95 G → 14.23 G
    /// without it; LZ4's frame checksum alone 1.5 k instructions a tick) to keep 1.70× of the
    /// bytes back: the five files are 127 MB where they were 80 MB. [`McapOut::finish`] leaves
    /// the file to the page cache: a file lost with the power is made again, bit for bit, by
    /// the same command, and the five syncs were 0.1 s of the command's 1.47 s wall.
    Simulation,
}

impl McapOut {
    /// Creates a live [`FileUse::Recording`] file (chunks of 256 KiB), written in place: what a
    /// crash or a power loss leaves is a cut MCAP that the readers take up to its last chunk.
    /// A symlink or a special file at `path` is refused.
    pub fn create(path: &Path) -> Result<Self, FileError> {
        let f = fileio::create_in_place(path).map_err(|error| FileError::Io { path: path.into(), error })?;
        Self::with_file(path, f, FileUse::Recording, None)
    }

    /// Creates a file that appears whole or not at all (a simulated run, a conversion): written
    /// to a temporary file beside `path` and renamed onto it by [`McapOut::finish`]. A symlink at
    /// `path` is replaced, never written through; an error or a full disk leaves nothing.
    pub fn create_whole(path: &Path, file_use: FileUse) -> Result<Self, FileError> {
        let (f, pending) = fileio::Pending::create(path).map_err(|error| FileError::Io { path: path.into(), error })?;
        Self::with_file(path, f, file_use, Some(pending))
    }

    fn with_file(path: &Path, f: File, file_use: FileUse, pending: Option<fileio::Pending>) -> Result<Self, FileError> {
        let end = Arc::new(AtomicU64::new(0));
        let (compression, level) = match file_use {
            FileUse::Recording => (Some(mcap::Compression::Zstd), 1),
            FileUse::Simulation => (None, 0),
        };
        let w = mcap::WriteOptions::new()
            .compression(compression)
            .compression_level(level)
            .chunk_size(Some(256 * 1024))
            .compression_threads(0)
            .profile("")
            .library(format!("railrig rig {}", env!("CARGO_PKG_VERSION")))
            .create(Counted::new(BufWriter::new(f), end.clone()))
            .map_err(|e| mcap_err(path, e))?;
        Ok(Self {
            path: path.into(),
            w,
            end,
            seq: 0,
            state_channel: None,
            plant_channel: None,
            raw_channel: None,
            decoded: BTreeMap::new(),
            last_flush_ns: 0,
            messages: 0,
            buf: Vec::with_capacity(1024),
            file_use,
            pending,
        })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// A metadata record (`railrig.*` names).
    pub fn metadata(&mut self, name: &str, values: BTreeMap<String, String>) -> Result<(), FileError> {
        self.w
            .write_metadata(&mcap::records::Metadata { name: name.into(), metadata: values })
            .map_err(|e| mcap_err(&self.path, e))
    }

    /// Writes `value` as JSON (serde_json) as a message.
    fn write_json(&mut self, channel: u16, t_ns: u64, value: &impl Serialize) -> Result<(), FileError> {
        self.write_encoded(channel, t_ns, |buf| serde_json::to_writer(buf, value).map_err(McapProblem::from))
    }

    /// Writes `value` as ROS 2 CDR as a message.
    fn write_cdr(&mut self, channel: u16, t_ns: u64, value: &impl Serialize) -> Result<(), FileError> {
        self.write_encoded(channel, t_ns, |buf| super::cdr::encode(value, buf).map_err(McapProblem::from))
    }

    /// Writes the message `encode` appends to the reused buffer (no allocation per message).
    fn write_encoded(
        &mut self,
        channel: u16,
        t_ns: u64,
        encode: impl FnOnce(&mut Vec<u8>) -> Result<(), McapProblem>,
    ) -> Result<(), FileError> {
        let mut buf = std::mem::take(&mut self.buf);
        buf.clear();
        let r = encode(&mut buf).map_err(|e| mcap_err(&self.path, e)).and_then(|()| self.write(channel, t_ns, &buf));
        self.buf = buf;
        r
    }

    fn write(&mut self, channel: u16, t_ns: u64, data: &[u8]) -> Result<(), FileError> {
        self.seq = self.seq.wrapping_add(1);
        let h = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.seq,
            log_time: t_ns,
            publish_time: t_ns,
        };
        self.w.write_to_known_channel(&h, data).map_err(|e| mcap_err(&self.path, e))?;
        self.messages += 1;
        Ok(())
    }

    /// Writes one state (CDR); `t_ns` wall clock.
    pub fn state(&mut self, t_ns: u64, s: &RigState) -> Result<(), FileError> {
        let ch = match self.state_channel {
            Some(c) => c,
            None => {
                let schema =
                    self.w.add_schema(super::cdr::STATE_SCHEMA_NAME, "ros2msg", super::cdr::STATE_MSG.as_bytes());
                let schema = schema.map_err(|e| mcap_err(&self.path, e))?;
                let meta =
                    BTreeMap::from([("state_version".to_string(), crate::daemon::state::STATE_VERSION.to_string())]);
                let c = self.w.add_channel(schema, STATE_TOPIC, "cdr", &meta).map_err(|e| mcap_err(&self.path, e))?;
                self.state_channel = Some(c);
                c
            }
        };
        self.write_cdr(ch, t_ns, s)
    }

    /// Writes one sample of the plant's true motion (CDR); `t_ns` wall clock (or simulated time).
    pub fn plant(&mut self, t_ns: u64, p: &PlantSample) -> Result<(), FileError> {
        let ch = match self.plant_channel {
            Some(c) => c,
            None => {
                let schema =
                    self.w.add_schema(super::cdr::PLANT_SCHEMA_NAME, "ros2msg", super::cdr::PLANT_MSG.as_bytes());
                let schema = schema.map_err(|e| mcap_err(&self.path, e))?;
                let c = self
                    .w
                    .add_channel(schema, PLANT_TOPIC, "cdr", &BTreeMap::new())
                    .map_err(|e| mcap_err(&self.path, e))?;
                self.plant_channel = Some(c);
                c
            }
        };
        self.write_cdr(ch, t_ns, p)
    }

    /// Writes one raw frame, and with `decoded` its physical values on the message's topic.
    pub fn frame(&mut self, r: &Recorded, decoded: bool) -> Result<(), FileError> {
        let ch = match self.raw_channel {
            Some(c) => c,
            None => {
                let schema = self.w.add_schema("railrig.CanFrame", "jsonschema", raw_schema().as_bytes());
                let schema = schema.map_err(|e| mcap_err(&self.path, e))?;
                let c = self
                    .w
                    .add_channel(schema, RAW_TOPIC, "json", &BTreeMap::new())
                    .map_err(|e| mcap_err(&self.path, e))?;
                self.raw_channel = Some(c);
                c
            }
        };
        self.write_json(ch, r.t_ns, &RawFrame::new(&r.iface, &r.frame))?;
        if decoded && let Some(spec) = dbc::message_by_id(r.frame.id()) {
            let mut values = [0.0; 16];
            let n = spec.signals.len().min(16);
            // A frame that does not decode (wrong length, out of range) stays raw only.
            if dbc::codec::decode_physical(spec, &r.frame, &mut values[..n]).is_ok() {
                let key = r.frame.id().raw();
                let ch = match self.decoded.get(&key) {
                    Some(c) => *c,
                    None => {
                        let schema = self.w.add_schema(
                            &format!("railrig.{}", spec.name),
                            "jsonschema",
                            decoded_schema(spec).as_bytes(),
                        );
                        let schema = schema.map_err(|e| mcap_err(&self.path, e))?;
                        let topic = format!("{DECODED_PREFIX}{}", spec.name);
                        let c = self
                            .w
                            .add_channel(schema, &topic, "json", &BTreeMap::new())
                            .map_err(|e| mcap_err(&self.path, e))?;
                        self.decoded.insert(key, c);
                        c
                    }
                };
                let mut obj = serde_json::Map::new();
                for (s, v) in spec.signals.iter().zip(&values[..n]) {
                    obj.insert(s.name.to_string(), serde_json::json!(v));
                }
                self.write_json(ch, r.t_ns, &obj)?;
            }
        }
        Ok(())
    }

    /// Closes the open chunk and pushes it to the file at most every `every_ns` (so a killed
    /// writer loses at most that much).
    pub fn flush_every(&mut self, now_ns: u64, every_ns: u64) -> Result<(), FileError> {
        if now_ns.saturating_sub(self.last_flush_ns) >= every_ns {
            self.w.flush().map_err(|e| mcap_err(&self.path, e))?;
            self.last_flush_ns = now_ns;
        }
        Ok(())
    }

    /// Bytes in the file so far (for rotation), without closing the open chunk: a rotated
    /// file ends at most one chunk (256 KiB before compression) past the limit.
    pub fn bytes(&self) -> u64 {
        self.end.load(Ordering::Relaxed)
    }

    /// Writes the summary and index and closes the file; a [`FileUse::Recording`] is synced to
    /// the disk before this returns.
    pub fn finish(mut self) -> Result<(), FileError> {
        self.w.finish().map_err(|e| mcap_err(&self.path, e))?;
        let mut inner = self.w.into_inner();
        inner.flush().map_err(|error| FileError::Io { path: self.path.clone(), error })?;
        let io = |error| FileError::Io { path: self.path.clone(), error };
        if self.file_use == FileUse::Recording {
            inner.inner.get_mut().sync_all().map_err(io)?;
        }
        match self.pending.take() {
            Some(p) => p.commit(None).map_err(io),
            None => Ok(()),
        }
    }
}

/// What an MCAP file held.
#[derive(Debug, Default)]
pub struct McapContent {
    /// `/rig/state` messages (log time, state).
    pub states: Vec<(u64, RigState)>,
    /// `/can/raw` messages.
    pub frames: Vec<Recorded>,
    /// `/plant/body` messages.
    pub plant: Vec<(u64, PlantSample)>,
    /// Metadata records.
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// Messages on other topics (kept out, counted).
    pub other_messages: u64,
    /// Set if the file was cut or damaged: what the reader said. The content before it is here.
    pub truncated: Option<String>,
}

/// The largest record or decompressed chunk a file of `file_len` bytes may hold: 256 times the
/// file (our zstd chunks of JSON compress 5–15×; a chunk of repeated bytes reaches a few hundred),
/// at least 16 MiB, at most 1 GiB. A length field above it is corruption, refused before anything
/// is allocated: the mcap crate sizes its buffers from the file's length fields, and one flipped
/// bit there once asked for 3.7e18 bytes (the `mcap` fuzz target's finding, docs/fuzzing.md).
pub fn record_length_limit(file_len: u64) -> usize {
    const FLOOR: u64 = 16 << 20;
    const CEILING: u64 = 1 << 30;
    usize::try_from(file_len.saturating_mul(256).clamp(FLOOR, CEILING)).unwrap_or(usize::MAX)
}

/// The reader options every railrig MCAP read uses: stop at the data end (a cut file has no end
/// magic), check each chunk's CRC — after its messages (`whole_chunks` false: a cut chunk's
/// complete messages are recovered) or before any of them (`whole_chunks`: a damaged chunk gives
/// nothing) — and bound every record by [`record_length_limit`].
fn reader_options(file_len: u64, whole_chunks: bool) -> mcap::sans_io::LinearReaderOptions {
    let o = mcap::sans_io::LinearReaderOptions::default()
        .with_skip_end_magic(true)
        .with_record_length_limit(record_length_limit(file_len));
    if whole_chunks { o.with_prevalidate_chunk_crcs(true) } else { o.with_validate_chunk_crcs(true) }
}

/// Reads a railrig MCAP file. A file cut short (a killed writer) gives back every complete
/// message before the cut, with `truncated` set; a damaged file gives back the chunks before the
/// damaged one, with `truncated` saying what was wrong; a file that is not MCAP at all is an
/// error. The file is streamed, never held whole, and no length field in it can make the reader
/// allocate more than [`record_length_limit`].
pub fn read(path: &Path) -> Result<McapContent, FileError> {
    read_topics(path, Topics::ALL)
}

/// Which of the known topics a read decodes. A topic left out is still walked (its chunks are
/// checked like any other) but its messages are not parsed: they are counted in
/// [`McapContent::other_messages`]. `rig report` needs `/plant/body` alone; parsing the
/// `/rig/state` JSON it does not use was more than half of its read (callgrind, docs/study.md;
/// the channel is CDR now, cheaper to parse, and still not parsed).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Topics {
    /// `/rig/state`.
    pub states: bool,
    /// `/can/raw`.
    pub frames: bool,
    /// `/plant/body`.
    pub plant: bool,
}

impl Topics {
    /// Every known topic.
    pub const ALL: Self = Self { states: true, frames: true, plant: true };
    /// `/plant/body` only (the report).
    pub const PLANT: Self = Self { states: false, frames: false, plant: true };
}

/// [`read`], decoding only the topics asked for.
pub fn read_topics(path: &Path, topics: Topics) -> Result<McapContent, FileError> {
    // Top-level records first: the metadata, and the first chunk the crate's reader must not be
    // given (see `scan`); the message passes read only the file in front of it.
    let scanned = scan(path)?;
    let limit = scanned.malformed.as_ref().map(|(offset, _)| *offset);
    // One pass that keeps a cut chunk's complete messages. Anything but a clean end or a cut
    // (a CRC or decompression error, a message that does not parse) means damage: then the
    // damaged chunk's messages are not to be trusted, and a second pass that checks every chunk
    // before using it stops in front of it.
    let (mut c, ending) = match read_pass(path, false, limit, topics) {
        Ok((c, Ending::CleanOrCut)) => (c, Ending::CleanOrCut),
        first @ (Ok((_, Ending::Damage)) | Err(FileError::Foreign { .. })) => {
            match read_pass(path, true, limit, topics) {
                Ok(pass) => pass,
                Err(_) => first?,
            }
        }
        Err(e) => return Err(e),
    };
    c.metadata = scanned.metadata;
    // A pass stopped in front of the malformed chunk ends as if the file were cut there; the
    // chunk is the reason. Damage found earlier is its own reason and stays.
    if let Some((offset, why)) = scanned.malformed
        && matches!(ending, Ending::CleanOrCut)
    {
        c.truncated = Some(format!("damaged chunk at byte {offset}: {why}"));
    }
    Ok(c)
}

/// What the top-level walk found.
struct Scanned {
    metadata: Vec<(String, BTreeMap<String, String>)>,
    /// The byte offset of the first chunk the message reader must not see, and why.
    malformed: Option<(u64, String)>,
}

/// Walks the top-level records: the metadata records (by the crate's reader, chunks whole), and
/// the first uncompressed chunk whose records overrun it (by our own walk, which reads only
/// record headers). The mcap crate's linear reader (0.26.0) subtracts such a record's length
/// from the bytes left in its chunk unchecked (`sans_io/linear_reader.rs:745`): a panic with
/// overflow checks, a read that runs on past the chunk without them — and it streams a chunk
/// cut short by the end of the file, so the walk does too. Found by the `mcap` fuzz target
/// (regression seed `fuzz/corpus/mcap/regression-uncompressed-chunk-overrun`).
///
/// Two reads of the file, on purpose: the crate's reader hands over only whole chunks
/// (`emit_chunks`), and a chunk cut short by the end of the file — the one a killed writer
/// leaves — is exactly the one the message pass streams, so the header walk reads the file
/// itself. Both are sequential and read headers or metadata, not message bodies.
fn scan(path: &Path) -> Result<Scanned, FileError> {
    use std::io::Read as _;
    let io_err = |error| FileError::Io { path: path.into(), error };
    let mut file = fileio::open_regular(path).map_err(io_err)?;
    let len = file.metadata().map_err(io_err)?.len();
    let mut out = Scanned { metadata: Vec::new(), malformed: None };
    let mut reader = mcap::sans_io::LinearReader::new_with_options(reader_options(len, false).with_emit_chunks(true));
    while let Some(event) = reader.next_event() {
        match event {
            Ok(mcap::sans_io::LinearReadEvent::ReadRequest(need)) => {
                let got = loop {
                    match file.read(reader.insert(need)) {
                        Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                        r => break r.map_err(io_err)?,
                    }
                };
                reader.notify_read(got);
            }
            Ok(mcap::sans_io::LinearReadEvent::Record { opcode, data }) => {
                if opcode == mcap::records::op::METADATA
                    && let Ok(mcap::records::Record::Metadata(md)) = mcap::parse_record(opcode, data)
                {
                    out.metadata.push((md.name, md.metadata));
                }
            }
            Err(_) => break,
        }
    }
    let file = fileio::open_regular(path).map_err(io_err)?;
    out.malformed = first_overrun_chunk(std::io::BufReader::new(file), len).map_err(io_err)?;
    Ok(out)
}

/// The byte offset of the first uncompressed chunk with a record that does not fit in what its
/// header says is left of it, and why; `None` if there is none before the file ends. Reads
/// record headers only (opcode, length), seeking over bodies.
fn first_overrun_chunk(mut f: std::io::BufReader<File>, file_len: u64) -> std::io::Result<Option<(u64, String)>> {
    use std::io::Seek as _;
    // To `to` (at most the file's length) within the read buffer when it is near: a seek
    // through `BufReader::seek` would drop the buffer at every record.
    fn goto(f: &mut std::io::BufReader<File>, to: u64) -> std::io::Result<()> {
        let at = f.stream_position()?;
        f.seek_relative(to as i64 - at as i64)
    }
    // Fills `buf`, or says the file ended first (a cut file ends the walk, it is no error).
    fn fill(f: &mut impl std::io::Read, buf: &mut [u8]) -> std::io::Result<bool> {
        match f.read_exact(buf) {
            Ok(()) => Ok(true),
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => Ok(false),
            Err(e) => Err(e),
        }
    }
    fn le_u64(b: &[u8]) -> u64 {
        let mut le = [0u8; 8];
        le.copy_from_slice(&b[..8]);
        u64::from_le_bytes(le)
    }
    let mut offset = mcap::MAGIC.len() as u64;
    let mut head = [0u8; 9];
    while offset < file_len {
        goto(&mut f, offset)?;
        if !fill(&mut f, &mut head)? {
            return Ok(None);
        }
        let record_len = le_u64(&head[1..]);
        if head[0] == mcap::records::op::CHUNK {
            // Start and end time, uncompressed size (8 bytes each), CRC (4), compression length (4).
            let mut fixed = [0u8; 32];
            if !fill(&mut f, &mut fixed)? {
                return Ok(None);
            }
            let compression_len = u32::from_le_bytes([fixed[28], fixed[29], fixed[30], fixed[31]]);
            let mut size = [0u8; 8];
            if compression_len == 0 {
                if !fill(&mut f, &mut size)? {
                    return Ok(None);
                }
                // What the crate's reader counts down from: the header's records size.
                let mut left = u64::from_le_bytes(size);
                let mut at = offset + 9 + 32 + 8;
                let mut k = 0u64;
                while left > 0 {
                    if left < 9 {
                        let why = format!("record {k}: {left} bytes left in the chunk, less than a record header");
                        return Ok(Some((offset, why)));
                    }
                    if !fill(&mut f, &mut head)? {
                        return Ok(None);
                    }
                    let n = le_u64(&head[1..]);
                    if n > left - 9 {
                        let why = format!("record {k}: length {n} beyond the {} bytes left in the chunk", left - 9);
                        return Ok(Some((offset, why)));
                    }
                    at = at.saturating_add(9 + n);
                    if at >= file_len {
                        return Ok(None);
                    }
                    goto(&mut f, at)?;
                    left -= 9 + n;
                    k += 1;
                }
            }
        }
        match offset.checked_add(9).and_then(|o| o.checked_add(record_len)) {
            Some(next) => offset = next,
            None => return Ok(None),
        }
    }
    Ok(None)
}

/// How a read pass ended.
enum Ending {
    /// At the data end, or at the end of a file cut short.
    CleanOrCut,
    /// At a damaged record or chunk.
    Damage,
}

/// One message pass over the first `limit` bytes of the file (all of it if `None`).
fn read_pass(
    path: &Path,
    whole_chunks: bool,
    limit: Option<u64>,
    topics: Topics,
) -> Result<(McapContent, Ending), FileError> {
    let io_err = |error| FileError::Io { path: path.into(), error };
    let open = || -> Result<(std::io::BufReader<File>, u64), FileError> {
        let f = fileio::open_regular(path).map_err(io_err)?;
        let len = f.metadata().map_err(io_err)?.len();
        Ok((std::io::BufReader::with_capacity(1 << 16, f), len))
    };
    let (mut file, len) = open()?;
    let mut magic = [0u8; 8];
    use std::io::Read as _;
    if len < 8 || file.read_exact(&mut magic).is_err() || magic != mcap::MAGIC {
        return Err(FileError::Foreign { path: path.into(), message: "not an MCAP file (bad magic)".into() });
    }
    let (file, len) = open()?;
    let len = limit.map_or(len, |l| l.min(len));
    let file = std::io::Read::take(file, len);
    let mut out = McapContent::default();
    let mut ending = Ending::CleanOrCut;
    let mut n = 0usize;
    // Linear read of the data section: needs no summary, so it works on cut files.
    for m in mcap::io::MessageReader::new_with_options(file, reader_options(len, whole_chunks)) {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                if !matches!(e, mcap::McapError::UnexpectedEof) {
                    ending = Ending::Damage;
                }
                out.truncated = Some(e.to_string());
                break;
            }
        };
        n += 1;
        match m.channel.topic.as_str() {
            STATE_TOPIC if topics.states => match decode_message::<RigState>(&m.channel.message_encoding, &m.data) {
                Ok(s) => out.states.push((m.log_time, s)),
                Err(e) => {
                    return Err(FileError::Foreign {
                        path: path.into(),
                        message: format!("message {n} on {STATE_TOPIC}: {e}"),
                    });
                }
            },
            PLANT_TOPIC if topics.plant => match decode_message::<PlantSample>(&m.channel.message_encoding, &m.data) {
                Ok(p) => out.plant.push((m.log_time, p)),
                Err(e) => {
                    return Err(FileError::Foreign {
                        path: path.into(),
                        message: format!("message {n} on {PLANT_TOPIC}: {e}"),
                    });
                }
            },
            RAW_TOPIC if topics.frames => {
                let raw: RawFrame = serde_json::from_slice(&m.data).map_err(|e| FileError::Foreign {
                    path: path.into(),
                    message: format!("message {n} on {RAW_TOPIC}: {e}"),
                })?;
                let frame = raw.frame().ok_or_else(|| FileError::Foreign {
                    path: path.into(),
                    message: format!("message {n} on {RAW_TOPIC}: not a classic CAN frame"),
                })?;
                out.frames.push(Recorded { t_ns: m.log_time, iface: raw.iface, frame });
            }
            _ => out.other_messages += 1,
        }
    }
    Ok((out, ending))
}

/// One message by its channel's encoding: `cdr` (what we write) or `json` (older files).
fn decode_message<T: serde::de::DeserializeOwned>(encoding: &str, data: &[u8]) -> Result<T, String> {
    match encoding {
        "cdr" => super::cdr::decode(data),
        "json" => serde_json::from_slice(data).map_err(|e| e.to_string()),
        other => Err(format!("message encoding {other:?}: neither cdr nor json")),
    }
}

/// The error for a cut file, if the content says so (for tools that want to report it).
pub fn truncation_error(path: &Path, c: &McapContent) -> Option<FileError> {
    let len = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    c.truncated.as_ref().map(|m| FileError::Truncated {
        path: path.into(),
        message: m.clone(),
        recovered: c.states.len() + c.frames.len() + c.plant.len(),
        len,
    })
}
