//! The transport conformance module on the in-process backend, plus what only it does
//! (bounded queues with counted overflow, the manual lockstep clock).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and tool code: a panic is a failed check

mod common;

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use common::conformance as c;
use dbc::{Bus, BusError, CanFrame, CanId, MemBus, MemClock};

#[tokio::test]
async fn broadcast_reaches_every_other_party() {
    c::broadcast_reaches_every_other_party("mem:conf-broadcast").await;
}

#[tokio::test]
async fn ids_and_lengths_are_exact() {
    c::ids_and_lengths_are_exact("mem:conf-ids").await;
}

#[tokio::test]
async fn timestamps_are_monotonic_and_current() {
    c::timestamps_are_monotonic_and_current("mem:conf-time").await;
}

#[tokio::test]
async fn try_recv_does_not_wait() {
    c::try_recv_does_not_wait("mem:conf-try").await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn burst_loss_is_never_silent() {
    let (received, dropped) = c::burst_loss_is_never_silent("mem:conf-burst", 20_000).await;
    println!("FIGURE unpaced burst of 20000 frames: {received} received, {dropped} reported lost");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn paced_stream_arrives_complete() {
    c::paced_stream_arrives_complete("mem:conf-paced", 2000).await;
}

#[tokio::test]
async fn recv_is_cancel_safe() {
    c::recv_is_cancel_safe("mem:conf-cancel").await;
}

#[tokio::test]
async fn overflow_is_counted_and_reported() {
    let mut a = MemBus::new(8, MemClock::Monotonic);
    let mut b = a.join();
    let f = CanFrame::new(CanId::standard_const(0x10), &[1]).unwrap();
    for _ in 0..20 {
        a.send(&f).await.unwrap();
    }
    // 20 sent into a queue of 8: the 12 oldest are lost, reported once, then reading goes on.
    match b.recv().await {
        Err(BusError::RxOverflow { dropped, .. }) => assert_eq!(dropped, 12),
        other => panic!("expected overflow, got {other:?}"),
    }
    let mut got = 0;
    while b.try_recv().unwrap().is_some() {
        got += 1;
    }
    assert_eq!(got, 8);
    assert_eq!(b.stats().rx_dropped, 12);
}

#[tokio::test]
async fn manual_clock_stamps_simulated_time() {
    let t = Arc::new(AtomicU64::new(0));
    let mut a = MemBus::new(16, MemClock::Manual(t.clone()));
    let mut b = a.join();
    let f = CanFrame::new(CanId::standard_const(0x10), &[]).unwrap();
    for k in 1..=3u64 {
        t.store(k * 1_000_000, Ordering::Release);
        a.send(&f).await.unwrap();
    }
    let stamps: Vec<u64> = (0..3).map(|_| b.try_recv().unwrap().unwrap().t_ns).collect();
    assert_eq!(stamps, [1_000_000, 2_000_000, 3_000_000]);
}

#[tokio::test]
async fn named_buses_are_separate() {
    let mut a = dbc::open("mem:iso-a").unwrap();
    let mut b = dbc::open("mem:iso-b").unwrap();
    a.send(&CanFrame::new(CanId::standard_const(1), &[]).unwrap()).await.unwrap();
    assert_eq!(b.try_recv().unwrap(), None);
}
