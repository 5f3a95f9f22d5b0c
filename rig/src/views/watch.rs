//! `rig watch`: a live view of the RigState stream (and, with a delay, the slow subscriber of
//! the logger-independence tests); with `--foxglove`, the stream served to Foxglove as well
//! ([`crate::views::live`]).

use std::time::{Duration, Instant};

use crate::daemon::publish::StateSubscriber;
use crate::daemon::state::{RigState, fault};

fn mode_name(m: u8) -> &'static str {
    dbc::RigMode::from_raw(i64::from(m)).map_or("?", |m| m.name())
}

fn line(s: &RigState, faults: &mut String) -> String {
    fault::describe(s.faults, faults);
    format!(
        "cycle {:>8}  {:<8}  faults {:<14}  current {:.3} {:.3} A  actuator {:>6.0} {:>6.0} N  demand {:>8.0} {:>8.0} N  latency {:>7.1} us",
        s.cycle,
        mode_name(s.mode),
        faults,
        s.current_cmd_a[0],
        s.current_cmd_a[1],
        s.force_cmd_n[0],
        s.force_cmd_n[1],
        s.force_demand_n[0],
        s.force_demand_n[1],
        s.latency_ns as f64 / 1000.0
    )
}

/// The Foxglove server's limits, as given on the command line.
#[derive(Debug, Clone, Copy)]
pub struct LiveLimits {
    /// Clients at once.
    pub max_clients: usize,
    /// States queued per client.
    pub queue_states: usize,
    /// Bind beyond loopback.
    pub allow_remote: bool,
}

/// Where the states go besides the terminal.
struct Outputs {
    #[cfg(feature = "live")]
    live: Option<crate::views::live::Live>,
    #[cfg(feature = "live")]
    offset: i128,
}

impl Outputs {
    fn open(foxglove: Option<(&str, LiveLimits)>) -> anyhow::Result<Self> {
        #[cfg(feature = "live")]
        let live = match foxglove {
            Some((addr, limits)) => {
                let opts = crate::views::live::LiveOptions {
                    max_clients: limits.max_clients,
                    queue_states: limits.queue_states,
                    allow_remote: limits.allow_remote,
                };
                let l = crate::views::live::Live::start(addr, opts).map_err(|e| crate::cli::BadInput(e.to_string()))?;
                let host = addr.rsplit_once(':').map_or(addr, |(h, _)| h);
                if l.remote {
                    eprintln!(
                        "rig watch: warning: serving {addr} beyond this machine; the Foxglove protocol has no authentication: anyone who reaches the port sees the rig (an SSH tunnel to 127.0.0.1 is the safe way)"
                    );
                }
                // Scripts and clients connect on this line.
                eprintln!("rig watch: Foxglove WebSocket server on ws://{host}:{}", l.port());
                Some(l)
            }
            None => None,
        };
        #[cfg(not(feature = "live"))]
        if foxglove.is_some() {
            anyhow::bail!("--foxglove: this rig was built without the `live` feature");
        }
        Ok(Self {
            #[cfg(feature = "live")]
            live,
            #[cfg(feature = "live")]
            offset: crate::recording::wall_offset_ns(),
        })
    }

    fn state(&mut self, _s: &RigState) {
        #[cfg(feature = "live")]
        if let Some(l) = &mut self.live {
            l.state(_s, crate::recording::to_wall(_s.t_sensor_ns, self.offset));
        }
    }

    fn finish(self) -> Option<String> {
        #[cfg(feature = "live")]
        if let Some(l) = self.live {
            let c = l.stop();
            return Some(format!(
                "sent to Foxglove {} (dropped for slow clients {}, server behind {}, connections refused {})",
                c.sent, c.dropped, c.behind, c.refused
            ));
        }
        None
    }
}

/// Subscribes and prints until `duration_s` or SIGINT/SIGTERM (serving the states to Foxglove
/// clients on `foxglove`, HOST:PORT, if given). Ends with the counts.
///
/// This thread only receives: with Foxglove clients attached, each state is handed to the
/// server's own thread without waiting, so no client can make it miss a state.
pub fn run(
    service: &str,
    duration_s: Option<f64>,
    every: bool,
    slow_us: u64,
    foxglove: Option<(&str, LiveLimits)>,
) -> anyhow::Result<()> {
    let stop = dbc::shutdown::stop_flag()?;
    let mut sub = StateSubscriber::new(service, "rig-watch")?;
    let mut out = Outputs::open(foxglove)?;
    // Scripts start the publisher on this line: from here on no state is missed.
    eprintln!("rig watch: subscribed to {service}");
    let start = Instant::now();
    let mut last_print = Instant::now();
    let mut last: Option<RigState> = None;
    let mut faults = String::new();
    while !stop.is_set() && duration_s.is_none_or(|d| start.elapsed().as_secs_f64() < d) {
        match sub.try_next()? {
            Some(s) => {
                out.state(&s);
                if every {
                    println!("{}", line(&s, &mut faults));
                }
                last = Some(s);
                if slow_us > 0 {
                    std::thread::sleep(Duration::from_micros(slow_us));
                }
            }
            None => std::thread::sleep(Duration::from_micros(500)),
        }
        if !every && last_print.elapsed() >= Duration::from_millis(500) {
            if let Some(s) = &last {
                println!("{}", line(s, &mut faults));
            }
            last_print = Instant::now();
        }
    }
    let (received, missed, restarts) = sub.counts();
    match out.finish() {
        Some(live) => println!("received {received}, missed {missed}, daemon restarts {restarts}; {live}"),
        None => println!("received {received}, missed {missed}, daemon restarts {restarts}"),
    }
    Ok(())
}
