//! `rig tour` and `rig inject`: bench tools, not for a vehicle's bus.

/// Walk through the bus contract: bus load, one encoded and decoded cycle of every message
/// over the in-process bus, and the E2E check against every EN 50159 threat.
///
/// Example: rig tour --bus socketcan:vcan0   (while `candump -L vcan0` watches)
#[derive(Debug, clap::Args)]
pub struct TourArgs {
    /// Bus for the two parties: `mem:NAME` (default: a private in-process bus) or
    /// `socketcan:IFACE`.
    #[arg(long)]
    pub bus: Option<String>,
}

/// `rig tour`.
pub fn tour(a: TourArgs) -> anyhow::Result<()> {
    let TourArgs { bus } = a;
    let out = super::block_on(async {
        match bus {
            None => crate::tools::tour::run().await,
            Some(spec) => crate::tools::tour::run_on(dbc::open(&spec)?, dbc::open(&spec)?).await,
        }
    })?;
    print!("{out}");
    Ok(())
}

/// Fault-injection gateway: forwards frames between two buses both ways and applies EN 50159
/// threats (repetition, deletion, insertion, resequencing, corruption, delay, masquerade) to
/// one protected message at planned positions. Prints one line per threat applied.
///
/// Example: rig inject --from socketcan:vcan1 --to socketcan:vcan0 --plan repetition@1500,corruption*5@4000
#[derive(Debug, clap::Args)]
pub struct InjectArgs {
    /// Bus of the stream's sender (e.g. the plant emulator's).
    #[arg(long)]
    pub from: String,
    /// Bus of the receiver (e.g. the daemon's); its frames go back to `--from` unchanged.
    #[arg(long)]
    pub to: String,
    /// DBC message to attack.
    #[arg(long, default_value = "SensorFront")]
    pub message: String,
    /// THREAT[*COUNT]@FRAME, comma-separated; FRAME counts the message's frames from 0.
    #[arg(long)]
    pub plan: String,
    /// How long the delay threat holds frames back, ms.
    #[arg(long, default_value_t = 400)]
    pub delay_ms: u64,
    /// Each threat waits, past its planned frame, until the receiver's last N RigStatus frames
    /// (10 Hz) said Active: the plan meets the state it tests on a busy machine too. 0: no wait.
    #[arg(long, default_value_t = 0)]
    pub wait_active: u32,
    /// Stop after this many seconds (default: at SIGINT/SIGTERM).
    #[arg(long = "for")]
    pub duration_s: Option<f64>,
}

/// `rig inject`.
pub fn inject(a: InjectArgs) -> anyhow::Result<()> {
    let InjectArgs { from, to, message, plan, delay_ms, wait_active, duration_s } = a;
    let target =
        dbc::message_by_name(&message).ok_or_else(|| anyhow::anyhow!("--message {message}: not in the DBC"))?;
    let steps = crate::tools::inject::parse_plan(&plan).map_err(|e| anyhow::anyhow!("--plan: {e}"))?;
    let mut inj = crate::tools::inject::Injector::new(target, steps, std::time::Duration::from_millis(delay_ms))?
        .waiting_for_active(wait_active);
    let limit = duration_s.map(|d| crate::cli::secs_in("--for", d, 0.0)).transpose()?;
    let s = super::block_on(async {
        let stopped = dbc::shutdown::signal()?;
        let (mut up, mut down) = (dbc::open(&from)?, dbc::open(&to)?);
        eprintln!("rig inject: {from} -> {to}, attacking {} ({plan})", target.name);
        let stop = async {
            tokio::select! {
                _ = stopped => {}
                () = async { match limit { Some(d) => tokio::time::sleep(d).await, None => std::future::pending().await } } => {}
            }
        };
        let s = crate::tools::inject::run(&mut inj, &mut up, &mut down, stop, |i, t_ns| {
            println!(
                "inject {} {} frame {} t_ns {t_ns} original {} (receiver should see {})",
                i.threat,
                target.name,
                i.frame,
                i.original,
                i.threat.expected()
            );
        })
        .await;
        anyhow::Ok(s)
    })?;
    eprintln!("rig inject: {s}");
    if let Some(why) = &s.gave_up {
        anyhow::bail!("the plan was abandoned: {why}");
    }
    anyhow::ensure!(inj.done(), "the plan was not finished: fewer {} frames than planned", target.name);
    Ok(())
}
