//! `rig replay`: a recording back onto a bus with its original timing, scheduled against
//! absolute deadlines (start + (t_i − t_0)/speed, so errors never accumulate), with speed
//! factor, loops, ID filter, canplayer-style interface mapping, `--ignore-timestamps` with a
//! fixed gap, and timing-error statistics at the end.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use dbc::Bus;

use super::mcapfile::Recorded;
use super::passes;

/// Options of `rig replay`.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// Default target bus for unmapped interfaces (required unless every source is mapped).
    pub bus: Option<String>,
    /// `target=source` maps: frames recorded on `source` go to bus `target` (an interface
    /// name, meaning `socketcan:NAME`, or a full spec). With maps, unmapped sources are skipped.
    pub map: Vec<(String, String)>,
    /// Time scale: 2.0 plays twice as fast.
    pub speed: f64,
    /// Times through the file (0: until SIGINT).
    pub loops: u32,
    /// ID filter.
    pub filter: Vec<(u32, u32)>,
    /// Send back to back with `gap` instead of the recorded timing.
    pub ignore_timestamps: bool,
    /// Gap between frames with `ignore_timestamps`.
    pub gap: Duration,
}

impl ReplayOptions {
    /// Everything onto one bus, once, at the recorded timing.
    pub fn onto(bus: impl Into<String>) -> Self {
        Self {
            bus: Some(bus.into()),
            map: vec![],
            speed: 1.0,
            loops: 1,
            filter: vec![],
            ignore_timestamps: false,
            gap: Duration::from_millis(1),
        }
    }
}

/// Timing and counts of a replay.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReplaySummary {
    /// Frames sent.
    pub sent: u64,
    /// Frames skipped (filter or unmapped interface).
    pub skipped: u64,
    /// Send time minus deadline: median, p99, max, ns (negative never: we wait).
    pub error_p50_ns: u64,
    /// p99.
    pub error_p99_ns: u64,
    /// Maximum.
    pub error_max_ns: u64,
    /// Frames stamped earlier than a frame before them (sent right after it: the schedule
    /// never goes back in time), per pass.
    pub backwards: u64,
}

impl std::fmt::Display for ReplaySummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "replayed {} frames ({} skipped); timing error vs schedule: median {:.1} us, p99 {:.1} us, max {:.1} us",
            self.sent,
            self.skipped,
            self.error_p50_ns as f64 / 1e3,
            self.error_p99_ns as f64 / 1e3,
            self.error_max_ns as f64 / 1e3
        )?;
        if self.backwards > 0 {
            write!(f, "; {} frames stamped earlier than one before them, sent in file order", self.backwards)?;
        }
        Ok(())
    }
}

fn target_spec(t: &str) -> String {
    if t.contains(':') { t.to_string() } else { format!("socketcan:{t}") }
}

/// Waits until `deadline`: sleeps to 200 µs before it, then spins (the kernel's timer slack
/// would otherwise add ~50–100 µs to every frame).
fn wait_until(deadline: Instant) {
    loop {
        let now = Instant::now();
        if now >= deadline {
            return;
        }
        let left = deadline - now;
        if left > Duration::from_micros(200) {
            std::thread::sleep(left - Duration::from_micros(200));
        } else {
            std::hint::spin_loop();
        }
    }
}

/// Parses `target=source`.
pub fn parse_map(s: &str) -> anyhow::Result<(String, String)> {
    let (t, src) = s.split_once('=').ok_or_else(|| anyhow::anyhow!("--map {s}: expected target=source"))?;
    anyhow::ensure!(!t.is_empty() && !src.is_empty(), "--map {s}: empty name");
    Ok((t.to_string(), src.to_string()))
}

/// Replays `frames` (sorted by time as recorded).
pub fn run(frames: &[Recorded], o: &ReplayOptions) -> anyhow::Result<ReplaySummary> {
    anyhow::ensure!(o.speed.is_finite() && o.speed > 0.0, "--speed must be > 0");
    let stop = dbc::shutdown::stop_flag()?;
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    // SocketCAN buses register with the runtime's reactor when opened.
    let _inside = rt.enter();
    // One bus per distinct target.
    let mut buses: BTreeMap<String, dbc::AnyBus> = BTreeMap::new();
    let mut route: BTreeMap<String, Option<String>> = BTreeMap::new();
    for r in frames {
        if route.contains_key(&r.iface) {
            continue;
        }
        let target = if o.map.is_empty() {
            o.bus.clone()
        } else {
            o.map.iter().find(|(_, s)| *s == r.iface).map(|(t, _)| target_spec(t))
        };
        if let Some(t) = &target
            && !buses.contains_key(t)
        {
            buses.insert(t.clone(), dbc::open(t).map_err(|e| anyhow::anyhow!("target bus {t}: {e}"))?);
        }
        route.insert(r.iface.clone(), target);
    }
    anyhow::ensure!(o.bus.is_some() || !o.map.is_empty(), "give --bus or at least one --map target=source");
    let mut errors: Vec<u64> = Vec::with_capacity(frames.len().min(10_000_000));
    let mut s = ReplaySummary::default();
    let t0 = frames.first().map_or(0, |f| f.t_ns);
    let mut pass = 0u32;
    let mut base = Instant::now() + Duration::from_millis(1);
    // The schedule follows the running maximum of the stamps: a frame stamped before one ahead
    // of it in the file goes right after that one (no wait into the past, no wrap-around).
    let t_end = frames.iter().fold(t0, |m, f| m.max(f.t_ns));
    'outer: while o.loops == 0 || pass < o.loops {
        let mut last_deadline = base;
        let mut t_mono = t0;
        for (k, r) in frames.iter().enumerate() {
            if r.t_ns < t_mono && pass == 0 {
                s.backwards += 1;
            }
            t_mono = t_mono.max(r.t_ns);
            if stop.is_set() {
                break 'outer;
            }
            let Some(Some(target)) = route.get(&r.iface) else {
                s.skipped += 1;
                continue;
            };
            if !passes(&o.filter, r.frame.id()) {
                s.skipped += 1;
                continue;
            }
            let deadline = if o.ignore_timestamps {
                base + o.gap * (k as u32)
            } else {
                base + Duration::from_nanos(((t_mono - t0) as f64 / o.speed) as u64)
            };
            wait_until(deadline);
            let sent_at = Instant::now();
            let Some(bus) = buses.get_mut(target) else { continue };
            rt.block_on(bus.send(&r.frame)).map_err(|e| anyhow::anyhow!("{target}: {e}"))?;
            errors.push(sent_at.saturating_duration_since(deadline).as_nanos() as u64);
            s.sent += 1;
            last_deadline = deadline;
        }
        pass += 1;
        // The next pass starts one median frame gap after this one's last frame.
        let gap = if frames.len() > 1 {
            Duration::from_nanos(((t_end - t0) / (frames.len() as u64 - 1)).max(1))
        } else {
            o.gap
        };
        base = last_deadline + if o.ignore_timestamps { o.gap } else { gap };
    }
    errors.sort_unstable();
    let q = |p: f64| errors.get(((errors.len().max(1) - 1) as f64 * p).round() as usize).copied().unwrap_or(0);
    s.error_p50_ns = q(0.5);
    s.error_p99_ns = q(0.99);
    s.error_max_ns = errors.last().copied().unwrap_or(0);
    Ok(s)
}
