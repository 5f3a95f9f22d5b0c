//! `rig monitor --bus URI`: every DBC message live in the terminal, decoded in SI units, with its
//! rate against the DBC's, E2E verdicts, counter gaps and last error (like `cantools monitor`,
//! with the rig's E2E checks). Read-only on the bus: it never sends.
//!
//! [`table`] holds what is known (frames in, figures out), [`view`] draws it and reads keys,
//! [`run`] ties them to a bus and a terminal.

pub mod table;
pub mod view;

use std::time::Duration;

use dbc::Bus as _;
use dbc::transport::{AnyBus, BusError};
use ratatui::crossterm::event::{self, Event};

use table::BusTable;
use view::{Action, Ui};

/// Screen refreshes per second; frames are taken as they come in between.
const REDRAW_PERIOD: Duration = Duration::from_millis(100);

/// How long a bus that failed (interface down, say) is left alone before the next receive.
const BUS_RETRY: Duration = Duration::from_millis(500);

/// Runs the monitor on `bus` in `terminal` until `q`, Ctrl-C, SIGINT or SIGTERM.
pub async fn run(mut bus: AnyBus, terminal: &mut ratatui::DefaultTerminal) -> std::io::Result<()> {
    let spec = bus.spec().to_string();
    let mut live = BusTable::new();
    let mut ui = Ui::default();
    // What a paused screen shows: the table and the clock as they were when it was paused.
    let mut frozen: Option<(BusTable, u64)> = None;
    let mut redraw = tokio::time::interval(REDRAW_PERIOD);
    redraw.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let stop = dbc::shutdown::signal()?;
    tokio::pin!(stop);
    let mut bus_retry_at: Option<tokio::time::Instant> = None;
    loop {
        tokio::select! {
            biased;
            _ = &mut stop => return Ok(()),
            _ = redraw.tick() => {
                // Every key queued since the last redraw; `poll` with no timeout never waits.
                while event::poll(Duration::ZERO)? {
                    let Event::Key(k) = event::read()? else { continue };
                    match ui.key(k) {
                        Action::Quit => return Ok(()),
                        Action::Pause(true) => frozen = Some((live.clone(), dbc::monotonic_ns())),
                        Action::Pause(false) => frozen = None,
                        Action::None => {}
                    }
                }
                let (table, now_ns) = match &frozen {
                    Some((t, at)) => (t, *at),
                    None => (&live, dbc::monotonic_ns()),
                };
                terminal.draw(|f| view::draw(f, table, &ui, &spec, now_ns))?;
                if bus_retry_at.is_some_and(|t| t <= tokio::time::Instant::now()) {
                    bus_retry_at = None;
                }
            }
            r = bus.recv(), if bus_retry_at.is_none() => match r {
                Ok(tf) => live.record(&tf),
                Err(BusError::RxOverflow { dropped, .. }) => {
                    live.bus_error(format!("receive queue overflowed, {dropped} frames lost"), dropped)
                }
                Err(e) => {
                    live.bus_error(e.to_string(), 0);
                    bus_retry_at = Some(tokio::time::Instant::now() + BUS_RETRY);
                }
            },
        }
    }
}
