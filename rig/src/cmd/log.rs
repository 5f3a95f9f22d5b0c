//! `rig log`: the daemon's RigState stream to MCAP.

/// Log the daemon's RigState stream to MCAP (zstd chunks, channel /rig/state in ROS 2 CDR).
///
/// Starts before or after the daemon and follows it across restarts; lost samples are
/// counted and recorded; SIGINT/SIGTERM write what is still queued (even if the daemon has
/// exited), then finish a valid, indexed file.
///
/// Example: rig log --out run.mcap --config rig/config/default.toml
#[derive(Debug, clap::Args)]
pub struct LogArgs {
    /// Output file.
    #[arg(long)]
    pub out: std::path::PathBuf,
    /// iceoryx2 service [default: the config's publish.service, else railrig/state].
    #[arg(long)]
    pub service: Option<String>,
    /// The daemon's config, recorded as metadata with its gain files.
    #[arg(long)]
    pub config: Option<std::path::PathBuf>,
    /// The daemon's --set overrides, so that the config recorded is the one it ran.
    #[arg(long = "set", value_name = "KEY=VALUE", value_parser = crate::cli::parse_set, requires = "config")]
    pub set: Vec<(String, toml::Value)>,
    /// Stop after this many seconds.
    #[arg(long = "for")]
    pub duration_s: Option<f64>,
    /// Stop after this many states.
    #[arg(long)]
    pub count: Option<u64>,
    /// Start a new file every N MiB (NAME-0000.mcap, NAME-0001.mcap, ...; each complete and
    /// indexed; a restarted logger continues the numbering).
    #[arg(long)]
    pub rotate_mb: Option<u64>,
    /// Start a new file every N seconds.
    #[arg(long)]
    pub rotate_s: Option<f64>,
    /// Keep at most N files of the rotation, deleting the oldest (the disk budget is about
    /// N x --rotate-mb).
    #[arg(long)]
    pub keep: Option<usize>,
}

/// `rig log`.
pub fn log(a: LogArgs) -> anyhow::Result<()> {
    let LogArgs { out, service, config, set, duration_s, count, rotate_mb, rotate_s, keep } = a;
    anyhow::ensure!(rotate_mb != Some(0), "--rotate-mb must be at least 1");
    anyhow::ensure!(
        keep != Some(0) && (keep.is_none() || rotate_mb.is_some() || rotate_s.is_some()),
        "--keep needs --rotate-mb or --rotate-s, and at least 1 file"
    );
    let o = crate::recording::log::LogOptions {
        out: &out,
        service: service.as_deref(),
        config: config.as_deref(),
        set: &set,
        duration: duration_s.map(|d| crate::cli::secs_in("--for", d, 0.0)).transpose()?,
        max_states: count,
        rotate_bytes: rotate_mb.map(|m| m.saturating_mul(1024 * 1024)),
        rotate_every: rotate_s.map(|r| crate::cli::secs_in("--rotate-s", r, 1.0)).transpose()?,
        keep,
    };
    let s = crate::recording::log::run(&o)?;
    eprintln!(
        "rig log: {} states written to {} ({} file{}, {} old removed), {} missed, {} daemon restarts",
        s.written,
        out.display(),
        s.files,
        if s.files == 1 { "" } else { "s" },
        s.removed,
        s.missed,
        s.restarts
    );
    Ok(())
}
