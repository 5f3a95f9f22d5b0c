//! `rig record`, `rig replay`, `rig convert`, `rig decode`: bus traffic to and from files.

/// Record every frame of a bus to MCAP (.mcap) or a candump log (any other extension).
///
/// Example: rig record --bus socketcan:vcan0 --out drive.mcap --decoded --rotate-mb 512
#[derive(Debug, clap::Args)]
pub struct RecordArgs {
    /// Bus spec.
    #[arg(long)]
    pub bus: String,
    /// Output file.
    #[arg(long)]
    pub out: std::path::PathBuf,
    /// Also write physical values per DBC message (MCAP only).
    #[arg(long)]
    pub decoded: bool,
    /// ID filter: hex IDs, comma-separated, each optionally ID:MASK.
    #[arg(long)]
    pub filter: Option<String>,
    /// Start a new file every N MiB (files are NAME-0000.EXT, NAME-0001.EXT, ...; each
    /// complete and indexed; a candump log ends within one line past the size, an MCAP file
    /// within one compressed chunk).
    #[arg(long)]
    pub rotate_mb: Option<u64>,
    /// Start a new file every N seconds.
    #[arg(long)]
    pub rotate_s: Option<f64>,
    /// Stop after this many seconds.
    #[arg(long = "for")]
    pub duration_s: Option<f64>,
    /// Stop after this many frames.
    #[arg(long)]
    pub count: Option<u64>,
    /// Socket receive buffer in bytes (SocketCAN; default: the kernel's).
    #[arg(long, default_value_t = 0)]
    pub rcvbuf: i32,
    /// Also write the end-of-recording summary as JSON to this file (frames, filtered, lost,
    /// remote or error frames, held stamps, link down, files; for scripts).
    #[arg(long)]
    pub summary_json: Option<std::path::PathBuf>,
}

/// `rig record`.
pub fn record(a: RecordArgs) -> anyhow::Result<()> {
    let RecordArgs { bus, out, decoded, filter, rotate_mb, rotate_s, duration_s, count, rcvbuf, summary_json } = a;
    dbc::transport::parse_spec(&bus).map_err(|reason| dbc::BusError::InvalidSpec { spec: bus.clone(), reason })?;
    let o = crate::recording::record::RecordOptions {
        bus,
        out,
        decoded,
        filter: filter.as_deref().map(crate::recording::parse_filter).transpose()?.unwrap_or_default(),
        rotate_bytes: rotate_mb.map(|m| m * 1024 * 1024),
        rotate_every: rotate_s.map(|r| crate::cli::secs_in("--rotate-s", r, 1.0)).transpose()?,
        duration: duration_s.map(|d| crate::cli::secs_in("--for", d, 0.0)).transpose()?,
        max_frames: count,
        rcvbuf,
    };
    let s = super::block_on(crate::recording::record::run(&o))?;
    eprintln!(
        "rig record: {} frames, {} filtered out, {} lost in the receive path, {} remote or error frames not recorded, {} stamps held back to keep time increasing, files: {}",
        s.frames,
        s.filtered,
        s.lost,
        s.not_data,
        s.held_stamps,
        s.files.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(" ")
    );
    if s.frames == 0 {
        eprintln!(
            "rig record: warning: no frame recorded{}",
            if s.link_down { " (the interface was down)" } else { "" }
        );
    }
    if let Some(path) = summary_json {
        crate::cli::write_json(&path, &s)?;
    }
    Ok(())
}

/// Replay an MCAP or candump recording onto a bus with its original timing.
///
/// Example: rig replay drive.log --bus socketcan:vcan0 --speed 2 --loop 3
#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// Recording (.mcap or candump .log).
    pub file: std::path::PathBuf,
    /// Target bus for every interface (unless --map is given).
    #[arg(long)]
    pub bus: Option<String>,
    /// target=source: frames recorded on `source` go to `target` (interface or bus spec);
    /// repeatable; with maps, other interfaces are skipped (like canplayer).
    #[arg(long = "map", value_parser = crate::recording::replay::parse_map)]
    pub map: Vec<(String, String)>,
    /// Time scale (2 = twice as fast), from 0.001 to 1000.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Longest wait between two frames at the replay's speed, s (see --long-gap).
    #[arg(long, default_value_t = 10.0)]
    pub max_gap: f64,
    /// A gap longer than --max-gap: cap (cut to it, counted), refuse (before sending) or keep.
    #[arg(long, value_enum, default_value = "cap")]
    pub long_gap: crate::recording::replay::LongGap,
    /// Passes through the file; 0 = until SIGINT.
    #[arg(long = "loop", default_value_t = 1)]
    pub loops: u32,
    /// ID filter: hex IDs, comma-separated, each optionally ID:MASK.
    #[arg(long)]
    pub filter: Option<String>,
    /// Ignore the recorded timing; send with --gap-ms between frames.
    #[arg(long)]
    pub ignore_timestamps: bool,
    /// Gap between frames with --ignore-timestamps, ms.
    #[arg(long, default_value_t = 1.0)]
    pub gap_ms: f64,
}

/// `rig replay`.
pub fn replay(a: ReplayArgs) -> anyhow::Result<()> {
    let ReplayArgs { file, bus, map, speed, max_gap, long_gap, loops, filter, ignore_timestamps, gap_ms } = a;
    let (frames, warn) = crate::recording::read_frames(&file)?;
    if let Some(w) = &warn {
        eprintln!("rig replay: warning: {w}");
    }
    anyhow::ensure!(
        !frames.is_empty(),
        "{}: no frame to replay{}",
        file.display(),
        if warn.is_some() { " (none recovered before the damage above)" } else { "" }
    );
    let o = crate::recording::replay::ReplayOptions {
        bus,
        map,
        speed,
        loops,
        filter: filter.as_deref().map(crate::recording::parse_filter).transpose()?.unwrap_or_default(),
        ignore_timestamps,
        gap: crate::cli::secs_in("--gap-ms / 1000", gap_ms / 1000.0, 0.0)?,
        max_gap: crate::cli::secs_in("--max-gap", max_gap, 0.001)?,
        long_gap,
    };
    let s = crate::recording::replay::run(&frames, &o)?;
    eprintln!("rig replay: {s}");
    Ok(())
}

/// Convert between candump logs and MCAP (by extension).
///
/// Example: rig convert drive.log drive.mcap --decoded
#[derive(Debug, clap::Args)]
pub struct ConvertArgs {
    /// Input file.
    pub input: std::path::PathBuf,
    /// Output file.
    pub output: std::path::PathBuf,
    /// Add decoded channels (MCAP output).
    #[arg(long)]
    pub decoded: bool,
}

/// `rig convert`.
pub fn convert(a: ConvertArgs) -> anyhow::Result<()> {
    let ConvertArgs { input, output, decoded } = a;
    let (n, warn) = crate::recording::convert::convert(&input, &output, decoded)?;
    if let Some(w) = warn {
        eprintln!("rig convert: warning: {w}");
    }
    eprintln!("rig convert: {n} frames, {} -> {}", input.display(), output.display());
    Ok(())
}

/// Print every frame of a recording with its decoded signals (like cantools decode).
///
/// Example: candump -L vcan0 | rig decode -
#[derive(Debug, clap::Args)]
pub struct DecodeArgs {
    /// Recording (.mcap or candump .log), or - for candump lines on stdin.
    pub file: std::path::PathBuf,
}

/// `rig decode`.
pub fn decode(a: DecodeArgs) -> anyhow::Result<()> {
    let DecodeArgs { file } = a;
    crate::recording::convert::decode(&file)
}
