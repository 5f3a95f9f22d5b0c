//! `rig replay`: a recording back onto a bus with its original timing, scheduled against
//! absolute deadlines (start + (t_i − t_0)/speed, so errors never accumulate), with speed
//! factor, loops, ID filter, canplayer-style interface mapping, `--ignore-timestamps` with a
//! fixed gap, and timing-error statistics at the end.
//!
//! Every wait wakes for SIGINT and SIGTERM within [`WAKE_SLICE`]: a replay stopped by
//! `systemctl stop` ends, whatever the speed or the gaps in the file. A gap in a recording
//! longer than [`ReplayOptions::max_gap`] (a logger paused for an hour) is cut to that length
//! and counted, or refused before the first frame ([`LongGap`]).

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
    /// Longest wait between two frames at the replay's speed.
    pub max_gap: Duration,
    /// What a longer gap gets.
    pub long_gap: LongGap,
}

/// Slowest and fastest replay speed: a thousandth plays a 1 ms frame period as 1 s; a
/// thousand times plays a minute of traffic in 60 ms. Outside it a replay is not a replay
/// (at 1e-300 one frame's wait would outlast the universe).
pub const SPEED_RANGE: (f64, f64) = (1e-3, 1e3);

/// The longest a wait sleeps before it looks at the stop flag again.
pub const WAKE_SLICE: Duration = Duration::from_millis(50);

/// What a replay does with a gap longer than its `max_gap`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LongGap {
    /// Cut it to `max_gap` (the frames after it move earlier by the difference); counted in
    /// the summary.
    Cap,
    /// Refuse the recording before sending anything.
    Refuse,
    /// Wait it out (still woken by SIGINT and SIGTERM).
    Keep,
}

/// When each frame of a pass is due, as an offset from the pass's start: the recorded stamps
/// (their running maximum, so a frame stamped earlier than one before it goes right after it)
/// scaled by the speed, with gaps longer than `max_gap` cut; or a fixed gap per frame.
#[derive(Debug, Clone)]
pub struct Schedule {
    speed: f64,
    /// Longest gap, recorded ns (`max_gap` × speed); `None`: every gap kept.
    max_gap_rec_ns: Option<u64>,
    fixed_gap: Option<Duration>,
    t0: u64,
    t_mono: u64,
    /// Recorded ns cut out of long gaps so far.
    cut_ns: u64,
    /// Frames scheduled.
    k: u64,
    /// Gaps cut.
    pub capped: u64,
    /// Frames stamped before a frame ahead of them.
    pub backwards: u64,
}

impl Schedule {
    /// The schedule of a pass whose first frame is stamped `t0`.
    pub fn new(o: &ReplayOptions, t0: u64) -> Self {
        let max_gap_rec_ns = match o.long_gap {
            LongGap::Keep => None,
            LongGap::Cap | LongGap::Refuse => Some((o.max_gap.as_nanos() as f64 * o.speed).min(u64::MAX as f64) as u64),
        };
        Self {
            speed: o.speed,
            max_gap_rec_ns,
            fixed_gap: o.ignore_timestamps.then_some(o.gap),
            t0,
            t_mono: t0,
            cut_ns: 0,
            k: 0,
            capped: 0,
            backwards: 0,
        }
    }

    /// The offset of the next frame, stamped `t_ns`. Saturates at `Duration::MAX` rather than
    /// overflow (an offset that large is never waited for: the wait wakes for the stop flag).
    pub fn next(&mut self, t_ns: u64) -> Duration {
        let k = self.k;
        self.k += 1;
        if t_ns < self.t_mono {
            self.backwards += 1;
        }
        let prev = self.t_mono;
        self.t_mono = self.t_mono.max(t_ns);
        if let Some(gap) = self.fixed_gap {
            return u32::try_from(k).ok().and_then(|k| gap.checked_mul(k)).unwrap_or(Duration::MAX);
        }
        let step = self.t_mono - prev;
        if let Some(max) = self.max_gap_rec_ns
            && step > max
        {
            self.cut_ns += step - max;
            self.capped += 1;
        }
        let rec = self.t_mono - self.t0 - self.cut_ns;
        let ns = rec as f64 / self.speed;
        if ns >= u64::MAX as f64 { Duration::MAX } else { Duration::from_nanos(ns as u64) }
    }
}

/// The longest gap between consecutive frames (by their running maximum), recorded ns.
pub fn longest_gap_ns(frames: &[Recorded]) -> u64 {
    let mut t = frames.first().map_or(0, |f| f.t_ns);
    let mut longest = 0;
    for f in frames {
        if f.t_ns > t {
            longest = longest.max(f.t_ns - t);
            t = f.t_ns;
        }
    }
    longest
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
            max_gap: Duration::from_secs(10),
            long_gap: LongGap::Cap,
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
    /// Gaps longer than `max_gap` cut to it (every pass).
    pub gaps_capped: u64,
    /// Ended early by SIGINT or SIGTERM.
    pub stopped: bool,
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
        if self.gaps_capped > 0 {
            write!(f, "; {} gaps longer than --max-gap cut to it", self.gaps_capped)?;
        }
        if self.stopped {
            write!(f, "; stopped by a signal")?;
        }
        Ok(())
    }
}

fn target_spec(t: &str) -> String {
    if t.contains(':') { t.to_string() } else { format!("socketcan:{t}") }
}

/// Waits until `deadline` (`None`: beyond what an `Instant` holds) or until `stop` is set,
/// whichever is first; true if the deadline came. Sleeps in slices of at most [`WAKE_SLICE`]
/// to 200 µs before the deadline, then spins (the kernel's timer slack would otherwise add
/// ~50–100 µs to every frame).
fn wait_until(deadline: Option<Instant>, stop: &dbc::shutdown::StopFlag) -> bool {
    loop {
        if stop.is_set() {
            return false;
        }
        let now = Instant::now();
        let left = match deadline {
            Some(d) if now >= d => return true,
            Some(d) => d - now,
            None => Duration::MAX,
        };
        if left > Duration::from_micros(200) {
            std::thread::sleep((left - Duration::from_micros(200)).min(WAKE_SLICE));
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
    let (lo, hi) = SPEED_RANGE;
    if !(o.speed.is_finite() && (lo..=hi).contains(&o.speed)) {
        return Err(crate::cli::BadInput(format!("--speed {}: must be in [{lo}, {hi}]", o.speed)).into());
    }
    let refusing = o.long_gap == LongGap::Refuse && !o.ignore_timestamps;
    let longest = if refusing { longest_gap_ns(frames) } else { 0 };
    if refusing && longest as f64 / o.speed > o.max_gap.as_nanos() as f64 {
        return Err(crate::cli::BadInput(format!(
            "the recording has a gap of {:.3} s between two frames, {:.3} s at --speed {}: longer than --max-gap {:.3} s (--long-gap cap cuts it)",
            longest as f64 / 1e9,
            longest as f64 / 1e9 / o.speed,
            o.speed,
            o.max_gap.as_secs_f64()
        ))
        .into());
    }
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
    let t_end = frames.iter().fold(t0, |m, f| m.max(f.t_ns));
    'outer: while o.loops == 0 || pass < o.loops {
        let mut last_deadline = base;
        let mut schedule = Schedule::new(o, t0);
        for r in frames {
            let due = base.checked_add(schedule.next(r.t_ns));
            let Some(Some(target)) = route.get(&r.iface) else {
                s.skipped += 1;
                continue;
            };
            if !passes(&o.filter, r.frame.id()) {
                s.skipped += 1;
                continue;
            }
            if !wait_until(due, &stop) {
                s.stopped = true;
                break 'outer;
            }
            // `wait_until` came back true: the deadline exists and has passed.
            let deadline = due.unwrap_or_else(Instant::now);
            let sent_at = Instant::now();
            let Some(bus) = buses.get_mut(target) else { continue };
            rt.block_on(bus.send(&r.frame)).map_err(|e| anyhow::anyhow!("{target}: {e}"))?;
            errors.push(sent_at.saturating_duration_since(deadline).as_nanos() as u64);
            s.sent += 1;
            last_deadline = deadline;
        }
        if pass == 0 {
            s.backwards = schedule.backwards;
        }
        s.gaps_capped += schedule.capped;
        pass += 1;
        // The next pass starts one median frame gap after this one's last frame.
        let gap = if frames.len() > 1 {
            Duration::from_nanos(((t_end - t0) / (frames.len() as u64 - 1)).max(1))
        } else {
            o.gap
        };
        let gap = if o.ignore_timestamps { o.gap } else { gap.min(o.max_gap) };
        base = last_deadline.checked_add(gap).unwrap_or(last_deadline);
    }
    errors.sort_unstable();
    let q = |p: f64| errors.get(((errors.len().max(1) - 1) as f64 * p).round() as usize).copied().unwrap_or(0);
    s.error_p50_ns = q(0.5);
    s.error_p99_ns = q(0.99);
    s.error_max_ns = errors.last().copied().unwrap_or(0);
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opts(speed: f64, max_gap_s: u64, long_gap: LongGap) -> ReplayOptions {
        ReplayOptions { speed, max_gap: Duration::from_secs(max_gap_s), long_gap, ..ReplayOptions::onto("mem:x") }
    }

    #[test]
    fn a_long_gap_is_cut_to_max_gap_and_counted() {
        let mut s = Schedule::new(&opts(1.0, 10, LongGap::Cap), 0);
        let hour = 3_600_000_000_000;
        assert_eq!(s.next(0), Duration::ZERO);
        assert_eq!(s.next(1_000_000), Duration::from_millis(1));
        // An hour of silence plays as the 10 s cap; what follows keeps its spacing.
        assert_eq!(s.next(hour), Duration::from_millis(1) + Duration::from_secs(10));
        assert_eq!(s.next(hour + 1_000_000), Duration::from_millis(2) + Duration::from_secs(10));
        assert_eq!(s.capped, 1);
        // Kept, it is waited out.
        let mut k = Schedule::new(&opts(1.0, 10, LongGap::Keep), 0);
        k.next(0);
        assert_eq!(k.next(hour), Duration::from_secs(3600));
        assert_eq!(k.capped, 0);
    }

    #[test]
    fn the_cap_is_in_wall_time_at_the_replay_speed() {
        // At half speed a 6 s recorded gap is a 12 s wait: over a 10 s cap.
        let mut s = Schedule::new(&opts(0.5, 10, LongGap::Cap), 0);
        s.next(0);
        assert_eq!(s.next(6_000_000_000), Duration::from_secs(10));
        assert_eq!(s.capped, 1);
    }

    #[test]
    fn offsets_saturate_instead_of_overflowing() {
        let o = ReplayOptions {
            ignore_timestamps: true,
            gap: Duration::from_secs(u64::MAX / 2),
            ..opts(1.0, 10, LongGap::Keep)
        };
        let mut s = Schedule::new(&o, 0);
        assert_eq!(s.next(0), Duration::ZERO);
        assert_eq!(s.next(0), Duration::from_secs(u64::MAX / 2));
        s.next(0);
        assert_eq!(s.next(0), Duration::MAX);
        let mut t = Schedule::new(&opts(SPEED_RANGE.0, 10, LongGap::Keep), 0);
        t.next(0);
        assert_eq!(t.next(u64::MAX), Duration::MAX);
    }

    #[test]
    fn frames_stamped_backwards_go_right_after_the_one_before() {
        let mut s = Schedule::new(&opts(1.0, 10, LongGap::Cap), 1_000);
        assert_eq!(s.next(1_000), Duration::ZERO);
        assert_eq!(s.next(5_000), Duration::from_nanos(4_000));
        assert_eq!(s.next(2_000), Duration::from_nanos(4_000));
        assert_eq!(s.backwards, 1);
    }

    #[test]
    fn a_wait_wakes_for_the_stop_flag() {
        let stop = dbc::shutdown::StopFlag::default();
        let setter = stop.clone();
        let t0 = Instant::now();
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(100));
            setter.set();
        });
        assert!(!wait_until(None, &stop));
        // Woken within a slice of the flag (and far before the never-coming deadline).
        assert!(t0.elapsed() < Duration::from_secs(5), "{:?}", t0.elapsed());
    }
}
