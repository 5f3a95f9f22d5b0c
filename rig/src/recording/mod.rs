//! Recordings: `rig log` (RigState → MCAP), `rig record` (bus → MCAP or candump), `rig replay`
//! (file → bus, original timing), `rig convert` and `rig decode`.

mod cdr;
pub mod convert;
pub mod decode;
pub mod log;
pub mod mcapfile;
pub mod record;
pub mod replay;
pub mod rotation;

use std::path::Path;

use mcapfile::Recorded;

/// Offset that moves CLOCK_MONOTONIC ns to wall-clock ns, taken once.
pub fn wall_offset_ns() -> i128 {
    i128::from(dbc::realtime_ns()) - i128::from(dbc::monotonic_ns())
}

/// Monotonic to wall clock with an offset from [`wall_offset_ns`].
pub fn to_wall(t_mono_ns: u64, offset: i128) -> u64 {
    u64::try_from((i128::from(t_mono_ns) + offset).max(0)).unwrap_or(u64::MAX)
}

/// The file kinds a recording can be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// `.mcap`.
    Mcap,
    /// can-utils `candump -l` log (`.log`, or anything else).
    Candump,
}

impl Format {
    /// By extension: `.mcap` is MCAP, anything else a candump log.
    pub fn of(path: &Path) -> Self {
        if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("mcap")) { Format::Mcap } else { Format::Candump }
    }
}

/// Reads every frame of a recording (MCAP `/can/raw` or candump log). A cut MCAP file gives
/// its complete messages and a warning; a bad candump line is an error with its line number.
pub fn read_frames(path: &Path) -> anyhow::Result<(Vec<Recorded>, Option<String>)> {
    match Format::of(path) {
        Format::Mcap => {
            let c = mcapfile::read(path)?;
            let warn = mcapfile::truncation_error(path, &c).map(|e| e.to_string());
            Ok((c.frames, warn))
        }
        Format::Candump => {
            let f = fileio::open_regular(path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
            let mut r = dbc::candump::CandumpReader::new(std::io::BufReader::new(f), path.display().to_string());
            let mut out = Vec::new();
            while let Some(rec) = r.next() {
                let rec = rec?;
                out.push(Recorded { t_ns: rec.t_ns, iface: rec.iface.to_string(), frame: rec.frame });
            }
            Ok((out, None))
        }
    }
}

/// Parses an ID filter: comma-separated hex IDs (`100,101`), each optionally `ID:MASK`
/// (candump style: a frame passes when `frame_id & mask == id & mask`).
pub fn parse_filter(s: &str) -> anyhow::Result<Vec<(u32, u32)>> {
    let mut out = Vec::new();
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let (id, mask) = part.split_once(':').unwrap_or((part, "1FFFFFFF"));
        let id = u32::from_str_radix(id.trim_start_matches("0x"), 16)
            .map_err(|_| anyhow::anyhow!("filter {part}: not a hex ID"))?;
        let mask = u32::from_str_radix(mask.trim_start_matches("0x"), 16)
            .map_err(|_| anyhow::anyhow!("filter {part}: not a hex mask"))?;
        out.push((id, mask));
    }
    anyhow::ensure!(!out.is_empty(), "empty ID filter");
    Ok(out)
}

/// True if the filter is empty or one entry matches.
pub fn passes(filter: &[(u32, u32)], id: dbc::CanId) -> bool {
    filter.is_empty() || filter.iter().any(|(f, m)| id.raw() & m == f & m)
}
