//! `rig log`: the `railrig/state` stream into MCAP. Starts before or after the daemon, follows
//! it across restarts (a cycle number going back), counts lost samples and records the count,
//! pushes a chunk to disk every second (a killed logger loses at most that), and on SIGINT or
//! SIGTERM writes the summary and index.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use super::mcapfile::McapOut;
use crate::publish::StateSubscriber;

/// What a logging run did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LogSummary {
    /// States written.
    pub written: u64,
    /// Samples lost (gaps in the cycle number).
    pub missed: u64,
    /// Daemon restarts seen.
    pub restarts: u64,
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
    /// Stop after this long.
    pub duration: Option<Duration>,
    /// Stop after this many states.
    pub max_states: Option<u64>,
}

/// Runs until SIGINT/SIGTERM, the duration or the count.
pub fn run(o: &LogOptions<'_>) -> anyhow::Result<LogSummary> {
    let stop = crate::signals::stop_flag()?;
    let cfg = o.config.map(|c| crate::daemon::config::DaemonConfig::load(c).map(|cfg| (c, cfg))).transpose()?;
    // The daemon this logger is for publishes where its config says: follow it unless told.
    let service = o
        .service
        .or_else(|| cfg.as_ref().and_then(|(_, c)| c.publish.as_deref()))
        .unwrap_or(crate::state::STATE_SERVICE)
        .to_string();
    let mut sub = StateSubscriber::new(&service, "rig-log")?;
    // Scripts start the daemon on this line: from here on no state is missed.
    eprintln!("rig log: subscribed to {service}, writing {}", o.out.display());
    let mut out = McapOut::create(o.out)?;
    let mut meta = BTreeMap::from([
        ("rig_version".to_string(), env!("CARGO_PKG_VERSION").to_string()),
        ("state_version".to_string(), crate::state::STATE_VERSION.to_string()),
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
    out.metadata("railrig.logger", meta)?;
    let offset = super::wall_offset_ns();
    let start = Instant::now();
    let mut written = 0u64;
    tracing::info!(out = %o.out.display(), service = o.service, "rig log started");
    let cap = o.max_states.unwrap_or(u64::MAX);
    while written < cap && !stop.load(Ordering::Relaxed) && o.duration.is_none_or(|d| start.elapsed() < d) {
        let got = take(&mut sub, &mut out, offset, &mut written, cap)?;
        out.flush_every(dbc::monotonic_ns(), 1_000_000_000)?;
        if got == 0 {
            std::thread::sleep(Duration::from_micros(500));
        }
    }
    // Told to stop: what is already queued was published before the stop and belongs in the
    // file (the daemon's last states, taken even after its process is gone). At most one
    // buffer's worth, so a daemon still publishing cannot keep the logger from finishing.
    let queued = written.saturating_add(crate::publish::SUBSCRIBER_BUFFER as u64);
    take(&mut sub, &mut out, offset, &mut written, cap.min(queued))?;
    let (received, missed, restarts) = sub.counts();
    out.metadata(
        "railrig.logger.counts",
        BTreeMap::from([
            ("received".to_string(), received.to_string()),
            ("written".to_string(), written.to_string()),
            ("missed".to_string(), missed.to_string()),
            ("daemon_restarts".to_string(), restarts.to_string()),
        ]),
    )?;
    out.finish()?;
    Ok(LogSummary { written, missed, restarts })
}

/// Writes queued states until the queue is empty or `written` reaches `cap`; returns how many.
fn take(
    sub: &mut StateSubscriber,
    out: &mut McapOut,
    offset: i128,
    written: &mut u64,
    cap: u64,
) -> anyhow::Result<u64> {
    let first = *written;
    while *written < cap
        && let Some(s) = sub.try_next()?
    {
        out.state(super::to_wall(s.t_sensor_ns, offset), &s)?;
        *written += 1;
    }
    Ok(*written - first)
}
