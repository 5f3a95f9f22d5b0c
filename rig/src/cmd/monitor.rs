//! `rig monitor`: the live decoded view of a bus.

/// Show every DBC message on a bus live, decoded (like cantools monitor): rate, E2E, gaps, errors.
///
/// Keys: q quit, p pause, / filter by ID or name, Esc clear the filter, arrows scroll.
///
/// Example: rig monitor --bus socketcan:vcan0
#[derive(Debug, clap::Args)]
pub struct MonitorArgs {
    /// The bus: socketcan:IFACE (or mem:NAME inside a process).
    #[arg(long, default_value = "socketcan:can0")]
    pub bus: String,
}

/// `rig monitor`.
pub fn monitor(a: MonitorArgs) -> anyhow::Result<()> {
    use std::io::IsTerminal as _;
    let MonitorArgs { bus } = a;
    anyhow::ensure!(
        std::io::stdout().is_terminal(),
        "rig monitor draws a live view and needs a terminal; for a pipe or a file use `candump -L IFACE | rig decode -`"
    );
    super::block_on(async {
        // Inside the runtime: a SocketCAN bus registers with its reactor.
        let bus = dbc::transport::open(&bus)?;
        // Restores the terminal on every way out: return, error, and (ratatui's hook) a panic.
        let mut terminal = ratatui::try_init()?;
        let result = crate::views::monitor::run(bus, &mut terminal).await;
        ratatui::try_restore()?;
        anyhow::Ok(result?)
    })
}
