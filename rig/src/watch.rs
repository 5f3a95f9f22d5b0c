//! `rig watch`: a live view of the RigState stream (and, with a delay, the slow subscriber of
//! the logger-independence tests).

use std::time::{Duration, Instant};

use crate::publish::StateSubscriber;
use crate::state::{RigState, fault};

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

/// Subscribes and prints until `duration_s` or SIGINT/SIGTERM. Ends with the counts.
pub fn run(service: &str, duration_s: Option<f64>, every: bool, slow_us: u64) -> anyhow::Result<()> {
    let stop = dbc::shutdown::stop_flag()?;
    let mut sub = StateSubscriber::new(service, "rig-watch")?;
    let start = Instant::now();
    let mut last_print = Instant::now();
    let mut last: Option<RigState> = None;
    let mut faults = String::new();
    while !stop.is_set() && duration_s.is_none_or(|d| start.elapsed().as_secs_f64() < d) {
        match sub.try_next()? {
            Some(s) => {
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
    println!("received {received}, missed {missed}, daemon restarts {restarts}");
    Ok(())
}
