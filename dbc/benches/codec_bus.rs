//! `cargo bench -p dbc`: median and p99 of the per-frame costs the control loop pays, measured
//! side by side in one run (timings on shared machines are only comparable within a run).
//!
//! - encode + decode of a SensorFront frame (typed API, range checks included);
//! - E2E protect + check;
//! - in-process bus round trip, same thread (lockstep style, `try_recv`) and across two tokio
//!   tasks on two worker threads (ping-pong);
//! - candump log write and parse throughput.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is a failed check

use std::hint::black_box;
use std::time::Instant;

use dbc::candump::{CandumpReader, CandumpWriter};
use dbc::{Bus, E2eRx, E2eTx, MemBus, MemClock, SensorFront, TimedFrame, TypedMessage};

/// Runs `f` in `batches` batches of `per_batch` calls; returns per-call ns of every batch, sorted.
fn sample(batches: usize, per_batch: usize, mut f: impl FnMut(usize)) -> Vec<f64> {
    let mut out: Vec<f64> = (0..batches)
        .map(|b| {
            let t0 = Instant::now();
            for i in 0..per_batch {
                f(b * per_batch + i);
            }
            t0.elapsed().as_nanos() as f64 / per_batch as f64
        })
        .collect();
    out.sort_by(f64::total_cmp);
    out
}

fn pct(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn report(name: &str, sorted: &[f64]) {
    println!("{name:<44} median {:>9.1} ns   p99 {:>9.1} ns", pct(sorted, 0.5), pct(sorted, 0.99));
}

fn main() {
    // Cargo passes --bench; nothing to parse.
    let msg = SensorFront {
        body_accel_front_mps2: 0.123,
        bogie_accel_front_mps2: -1.5,
        lat_stroke_front_m: 0.0042,
        roll_stroke_front_m: -0.001,
    };
    let codec = sample(2000, 1000, |i| {
        let mut m = msg;
        m.body_accel_front_mps2 = (i % 1000) as f64 * 0.001;
        let f = black_box(m).encode().unwrap();
        black_box(SensorFront::decode(black_box(&f)).unwrap());
    });
    report("SensorFront encode + decode", &codec);

    let mut tx = E2eTx::for_message::<SensorFront>();
    let mut rx = E2eRx::new(SensorFront::spec(), u64::MAX).unwrap();
    let base = msg.encode().unwrap();
    let e2e = sample(2000, 1000, |i| {
        let mut f = base;
        tx.protect(&mut f);
        black_box(rx.check(&TimedFrame { t_ns: i as u64, frame: f }));
    });
    report("E2E protect + check", &e2e);

    let mut a = MemBus::new(1024, MemClock::Monotonic);
    let mut b = a.join();
    let frame = tx.encode(&msg).unwrap();
    let same_thread = sample(2000, 200, |_| {
        a.send_now(&frame);
        let got = b.try_recv().unwrap().unwrap();
        b.send_now(&got.frame);
        black_box(a.try_recv().unwrap().unwrap());
    });
    report("mem bus round trip, same thread", &same_thread);

    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
    let cross = rt.block_on(async move {
        let mut a = MemBus::new(1024, MemClock::Monotonic);
        let mut b = a.join();
        let echo = tokio::spawn(async move {
            while let Ok(f) = b.recv().await {
                if f.frame.is_empty() {
                    break;
                }
                b.send(&f.frame).await.unwrap();
            }
        });
        let mut rtts = Vec::with_capacity(20_000);
        for _ in 0..20_000 {
            let t0 = Instant::now();
            a.send(&frame).await.unwrap();
            a.recv().await.unwrap();
            rtts.push(t0.elapsed().as_nanos() as f64);
        }
        a.send(&dbc::CanFrame::new(frame.id(), &[]).unwrap()).await.unwrap();
        echo.await.unwrap();
        rtts.sort_by(f64::total_cmp);
        rtts
    });
    report("mem bus round trip, two tokio tasks", &cross);

    let n = 1_000_000;
    let t0 = Instant::now();
    let mut w = CandumpWriter::new(Vec::with_capacity(50 * n));
    for k in 0..n as u64 {
        w.write(1_700_000_000_000_000_000 + k * 1_000_000, "vcan0", &frame).unwrap();
    }
    let text = w.into_inner().unwrap();
    let write_s = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let mut r = CandumpReader::new(&text[..], "bench");
    let mut count = 0u64;
    while let Some(rec) = r.next() {
        black_box(rec.unwrap());
        count += 1;
    }
    let read_s = t0.elapsed().as_secs_f64();
    assert_eq!(count, n as u64);
    println!(
        "candump write {:>6.2} M lines/s, parse {:>6.2} M lines/s ({n} lines)",
        n as f64 / write_s / 1e6,
        n as f64 / read_s / 1e6
    );
}
