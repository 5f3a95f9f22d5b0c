//! The replay's scheduler: any speed the replay accepts, any gap limit and policy, any run of
//! recorded timestamps (out of order, wrapping, equal). Offsets never go back, a capped gap is
//! never longer than the limit, and nothing overflows.
#![no_main]
use std::time::Duration;

use libfuzzer_sys::fuzz_target;
use rig::recording::replay::{LongGap, ReplayOptions, SPEED_RANGE, Schedule};

fuzz_target!(|data: &[u8]| {
    if data.len() < 26 {
        return;
    }
    let speed = f64::from_le_bytes(data[..8].try_into().unwrap());
    if !(speed.is_finite() && (SPEED_RANGE.0..=SPEED_RANGE.1).contains(&speed)) {
        return;
    }
    let max_gap = Duration::from_nanos(u64::from_le_bytes(data[8..16].try_into().unwrap()) >> 16);
    let long_gap = [LongGap::Cap, LongGap::Refuse, LongGap::Keep][usize::from(data[16] % 3)];
    let ignore_timestamps = data[17] & 1 == 1;
    let gap = Duration::from_nanos(u64::from_le_bytes(data[18..26].try_into().unwrap()) >> 24);
    let o = ReplayOptions {
        bus: None,
        map: Vec::new(),
        speed,
        loops: 1,
        filter: Vec::new(),
        ignore_timestamps,
        gap,
        max_gap,
        long_gap,
    };
    let stamps: Vec<u64> = data[26..].chunks_exact(8).map(|c| u64::from_le_bytes(c.try_into().unwrap())).collect();
    let Some(&t0) = stamps.first() else { return };
    let mut s = Schedule::new(&o, t0);
    let mut last = Duration::ZERO;
    for &t in &stamps {
        let at = s.next(t);
        assert!(at >= last, "offset went back: {last:?} -> {at:?}");
        if long_gap == LongGap::Cap && !ignore_timestamps && at != Duration::MAX && last != Duration::MAX {
            // The limit at the replay's speed, plus the rounding of the conversions (one recorded
            // ns at the speed, and f64's 2^-53 of the offset).
            let tol_ns = 2.0 + 1.0 / speed + at.as_nanos() as f64 * 1e-15;
            let step = (at - last).as_nanos() as f64;
            assert!(step <= max_gap.as_nanos() as f64 + tol_ns, "{step} ns > {max_gap:?}");
        }
        last = at;
    }
    assert!(s.capped <= stamps.len() as u64 && s.backwards < stamps.len() as u64);
});
