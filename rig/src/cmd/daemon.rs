//! `rig run` (the controller daemon, or its config check) and `rig watch`.

/// Run the controller daemon: sensor frames in, damper commands out, RigState published.
///
/// The config is validated with every file it names before the bus is opened; on SIGINT or
/// SIGTERM the daemon commands fail-safe and exits. Logs go to stderr (RUST_LOG filters).
///
/// Example: rig run --config rig/config/default.toml
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Config file (TOML; rig/config/default.toml is the reference, docs/daemon.md explains it).
    #[arg(long)]
    pub config: std::path::PathBuf,
    /// Override the config's bus spec.
    #[arg(long)]
    pub bus: Option<String>,
    /// Override a config field, validated like the file: section.field=VALUE (a TOML value;
    /// a bare word is a string), e.g. --set actuator.kind=active. Repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE", value_parser = crate::cli::parse_set)]
    pub set: Vec<(String, toml::Value)>,
    /// Validate the config and exit.
    #[arg(long)]
    pub check: bool,
    /// Also write the end-of-run summary as JSON to this file (counts, E2E verdicts by
    /// kind, latency and compute quantiles in µs; for scripts).
    #[arg(long, value_name = "FILE")]
    pub summary_json: Option<std::path::PathBuf>,
}

/// `rig run`.
pub fn run(a: RunArgs) -> anyhow::Result<()> {
    let RunArgs { config, bus, set, check, summary_json } = a;
    let mut cfg = crate::daemon::config::DaemonConfig::load_with(&config, &set)?;
    if let Some(b) = bus {
        dbc::transport::parse_spec(&b).map_err(|reason| dbc::BusError::InvalidSpec { spec: b.clone(), reason })?;
        cfg.bus = b;
    }
    if check {
        println!(
            "{}: valid ({} on {}, {} Hz, {} actuator, {} clock)",
            config.display(),
            cfg.law.bus_kind().name(),
            cfg.bus,
            cfg.rate_hz,
            cfg.actuator.setting().name(),
            cfg.clock.name()
        );
        for source in &cfg.sources {
            println!("  {source}");
        }
        return Ok(());
    }
    let summary = super::block_on(crate::daemon::serve(&cfg))?;
    eprint!("{summary}");
    if let Some(path) = summary_json {
        crate::cli::write_json(&path, &summary)?;
    }
    Ok(())
}

/// Watch the daemon's RigState stream: mode, faults, currents and latency, twice a second.
///
/// Example: rig watch --for 10
#[derive(Debug, clap::Args)]
pub struct WatchArgs {
    /// iceoryx2 service.
    #[arg(long, default_value = crate::daemon::state::STATE_SERVICE)]
    pub service: String,
    /// Stop after this many seconds (default: until SIGINT).
    #[arg(long = "for")]
    pub duration_s: Option<f64>,
    /// Print every sample as one line instead of a summary twice a second.
    #[arg(long)]
    pub every: bool,
    /// Testing: sleep this long per sample received (a slow subscriber).
    #[arg(long, hide = true, default_value_t = 0)]
    pub slow_us: u64,
    /// Also serve the states live to Foxglove over its WebSocket protocol on HOST:PORT (port 0:
    /// a free one, printed): topic /rig/state as JSON, the fields of `rig log`'s MCAP channel.
    /// Loopback only unless --allow-remote (the protocol has no authentication).
    #[arg(long, value_name = "HOST:PORT")]
    pub foxglove: Option<String>,
    /// Foxglove clients connected at once; one more is refused (HTTP 503).
    #[arg(long, default_value_t = 4, value_name = "N")]
    pub foxglove_max_clients: usize,
    /// States queued per Foxglove client; a slower client loses the oldest, counted and told.
    #[arg(long, default_value_t = 1000, value_name = "STATES")]
    pub foxglove_queue: usize,
    /// Serve --foxglove on an address other than loopback (anyone who reaches it sees the rig;
    /// an SSH tunnel to 127.0.0.1 is the safe way: ssh -L 8765:127.0.0.1:8765 HOST).
    #[arg(long)]
    pub allow_remote: bool,
}

/// `rig watch`.
pub fn watch(a: WatchArgs) -> anyhow::Result<()> {
    let WatchArgs { service, duration_s, every, slow_us, foxglove, foxglove_max_clients, foxglove_queue, allow_remote } =
        a;
    let d = duration_s.map(|d| crate::cli::secs_in("--for", d, 0.0)).transpose()?;
    let limits = crate::views::watch::LiveLimits {
        max_clients: foxglove_max_clients,
        queue_states: foxglove_queue,
        allow_remote,
    };
    crate::views::watch::run(
        &service,
        d.map(|d| d.as_secs_f64()),
        every,
        slow_us,
        foxglove.as_deref().map(|a| (a, limits)),
    )
}
