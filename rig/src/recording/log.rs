//! `rig log`: the `railrig/state` stream into MCAP. Starts before or after the daemon, follows
//! it across restarts (a cycle number going back), counts lost samples and records the count,
//! pushes a chunk to disk every second (a killed logger loses at most that), and on SIGINT or
//! SIGTERM writes the summary and index. On a train it runs for months: `--rotate-mb`/`--rotate-s`
//! start a new complete, indexed file, a restarted logger continues the numbering, and `--keep`
//! bounds the disk it uses.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use super::mcapfile::McapOut;
use super::rotation;
use crate::daemon::publish::StateSubscriber;

/// What a logging run did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LogSummary {
    /// States written.
    pub written: u64,
    /// Samples lost (gaps in the cycle number).
    pub missed: u64,
    /// Daemon restarts seen.
    pub restarts: u64,
    /// Files written (1 unless rotating).
    pub files: u64,
    /// Old files removed to stay within `keep`.
    pub removed: u64,
}

/// Options of `rig log`.
#[derive(Debug, Clone)]
pub struct LogOptions<'a> {
    /// Output file.
    pub out: &'a Path,
    /// iceoryx2 service; `None`: the config's `publish.service`, else `railrig/state`.
    pub service: Option<&'a str>,
    /// The daemon's config, recorded as metadata (with the gain files it names).
    pub config: Option<&'a Path>,
    /// The daemon's `--set` overrides of that config (recorded as the daemon ran it).
    pub set: &'a [(String, toml::Value)],
    /// Stop after this long.
    pub duration: Option<Duration>,
    /// Stop after this many states.
    pub max_states: Option<u64>,
    /// Start a new file after this many bytes.
    pub rotate_bytes: Option<u64>,
    /// Start a new file after this long.
    pub rotate_every: Option<Duration>,
    /// Keep at most this many files of the rotation (the oldest go first).
    pub keep: Option<usize>,
}

impl LogOptions<'_> {
    fn rotating(&self) -> bool {
        self.rotate_bytes.is_some() || self.rotate_every.is_some()
    }
}

/// The open file of a run and what went into it.
struct OpenFile {
    out: McapOut,
    path: PathBuf,
    index: usize,
    opened: Instant,
    written_before: u64,
}

/// Runs until SIGINT/SIGTERM, the duration or the count.
pub fn run(o: &LogOptions<'_>) -> anyhow::Result<LogSummary> {
    let stop = dbc::shutdown::stop_flag()?;
    let cfg =
        o.config.map(|c| crate::daemon::config::DaemonConfig::load_with(c, o.set).map(|cfg| (c, cfg))).transpose()?;
    // The daemon this logger is for publishes where its config says: follow it unless told.
    let service = o
        .service
        .or_else(|| cfg.as_ref().and_then(|(_, c)| c.publish.as_deref()))
        .unwrap_or(crate::daemon::state::STATE_SERVICE)
        .to_string();
    let mut sub = StateSubscriber::new(&service, "rig-log")?;
    let mut meta = BTreeMap::from([
        ("rig_version".to_string(), env!("CARGO_PKG_VERSION").to_string()),
        ("state_version".to_string(), crate::daemon::state::STATE_VERSION.to_string()),
        ("service".to_string(), service.clone()),
        ("started_unix_ns".to_string(), dbc::realtime_ns().to_string()),
    ]);
    if let Some((c, cfg)) = &cfg {
        meta.insert("config_path".into(), c.display().to_string());
        meta.insert("config".into(), cfg.text.clone());
        meta.insert("controller".into(), cfg.law.bus_kind().name().to_string());
        for (k, g) in cfg.gain_fingerprints.iter().enumerate() {
            meta.insert(format!("gains_{k}"), g.clone());
        }
    }
    let first = if o.rotating() { rotation::next_free(o.out) } else { 0 };
    let mut file = open(o, &meta, first, 0)?;
    // Scripts start the daemon on this line: from here on no state is missed.
    eprintln!("rig log: subscribed to {service}, writing {}", file.path.display());
    let mut summary = LogSummary { files: 1, ..Default::default() };
    if let Some(keep) = o.keep {
        summary.removed += rotation::prune(o.out, keep) as u64;
    }
    let offset = super::wall_offset_ns();
    // The log time never decreases (readers sort by it, and a recording's stamps must never go back).
    let mut last_log_ns = 0u64;
    let start = Instant::now();
    let mut written = 0u64;
    tracing::info!(out = %file.path.display(), service = o.service, "rig log started");
    let cap = o.max_states.unwrap_or(u64::MAX);
    while written < cap && !stop.is_set() && o.duration.is_none_or(|d| start.elapsed() < d) {
        let got = take(&mut sub, &mut file.out, offset, &mut written, cap, &mut last_log_ns)?;
        file.out.flush_every(dbc::monotonic_ns(), 1_000_000_000)?;
        // A new file only when this one holds a state and more are to come: a file ended by
        // the clock just after the last state (the count reached), or while the daemon is
        // silent, would be an empty file, and `--keep` would count it against real ones.
        let due = o.rotate_bytes.is_some_and(|b| file.out.bytes() >= b)
            || o.rotate_every.is_some_and(|d| file.opened.elapsed() >= d);
        if due && written > file.written_before && written < cap {
            let next = open(o, &meta, file.index + 1, written)?;
            finish(std::mem::replace(&mut file, next), &sub, written)?;
            summary.files += 1;
            if let Some(keep) = o.keep {
                summary.removed += rotation::prune(o.out, keep) as u64;
            }
        }
        if got == 0 {
            std::thread::sleep(Duration::from_micros(500));
        }
    }
    // Told to stop: what is already queued was published before the stop and belongs in the
    // file (the daemon's last states, taken even after its process is gone). At most one
    // buffer's worth, so a daemon still publishing cannot keep the logger from finishing.
    let queued = written.saturating_add(crate::daemon::publish::SUBSCRIBER_BUFFER as u64);
    take(&mut sub, &mut file.out, offset, &mut written, cap.min(queued), &mut last_log_ns)?;
    finish(file, &sub, written)?;
    let (_, missed, restarts) = sub.counts();
    Ok(LogSummary { written, missed, restarts, ..summary })
}

/// Creates file number `index` (the base name itself when not rotating) with the logger's metadata.
fn open(o: &LogOptions<'_>, meta: &BTreeMap<String, String>, index: usize, written: u64) -> anyhow::Result<OpenFile> {
    let path = rotation::numbered(o.out, index, o.rotating());
    let mut out = McapOut::create(&path)?;
    let mut meta = meta.clone();
    meta.insert("file_started_unix_ns".into(), dbc::realtime_ns().to_string());
    out.metadata("railrig.logger", meta)?;
    Ok(OpenFile { out, path, index, opened: Instant::now(), written_before: written })
}

/// Records the counts (this file's states; the run's totals so far) and closes the file indexed.
fn finish(f: OpenFile, sub: &StateSubscriber, written: u64) -> anyhow::Result<()> {
    let (received, missed, restarts) = sub.counts();
    let mut out = f.out;
    out.metadata(
        "railrig.logger.counts",
        BTreeMap::from([
            ("received".to_string(), received.to_string()),
            ("written".to_string(), (written - f.written_before).to_string()),
            ("written_total".to_string(), written.to_string()),
            ("missed".to_string(), missed.to_string()),
            ("daemon_restarts".to_string(), restarts.to_string()),
        ]),
    )?;
    out.finish()?;
    tracing::info!(file = %f.path.display(), states = written - f.written_before, "recording closed");
    Ok(())
}

/// Writes queued states until the queue is empty or `written` reaches `cap`; returns how many.
///
/// A state's log time is its sensor time on the wall clock, held at the last one written if it
/// is earlier: a timeout cycle is stamped when it starts, and a sensor frame that reached the
/// socket just before it but was taken after it carries the earlier kernel stamp (seen in the
/// vcan suite under load: cycles 8936/8937 swapped by a reader's log-time order). The state
/// itself keeps its own times.
fn take(
    sub: &mut StateSubscriber,
    out: &mut McapOut,
    offset: i128,
    written: &mut u64,
    cap: u64,
    last_log_ns: &mut u64,
) -> anyhow::Result<u64> {
    let first = *written;
    while *written < cap
        && let Some(s) = sub.try_next()?
    {
        *last_log_ns = super::to_wall(s.t_sensor_ns, offset).max(*last_log_ns);
        out.state(*last_log_ns, &s)?;
        *written += 1;
    }
    Ok(*written - first)
}
