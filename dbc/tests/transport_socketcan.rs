//! The SocketCAN backend. Where the kernel has CAN (inside the vcan suite's VM, or natively),
//! the `#[ignore]`d cases run the conformance module on a real vcan interface:
//! `RAILRIG_VCAN=vcan0 cargo test -p dbc --test transport_socketcan -- --ignored --test-threads=1`.
//! Without CAN support, the error that says so is tested (this runs everywhere).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and tool code: a panic is a failed check

mod common;

use common::conformance as c;
use dbc::BusError;
use dbc::transport::socketcan::probe_af_can;

fn vcan() -> String {
    let iface = std::env::var("RAILRIG_VCAN").unwrap_or_else(|_| "vcan0".into());
    format!("socketcan:{iface}")
}

#[test]
fn missing_kernel_support_or_interface_is_named() {
    match probe_af_can() {
        Err(e) => {
            // This kernel has no CAN: the error must say so, naming the interface, not
            // "no such device".
            assert_eq!(e.raw_os_error(), Some(libc::EAFNOSUPPORT));
            let err = dbc::open("socketcan:vcan0").unwrap_err();
            assert!(matches!(err, BusError::NoCanSupport { ref iface } if iface == "vcan0"), "{err:?}");
            let msg = err.to_string();
            assert!(msg.contains("vcan0") && msg.contains("no SocketCAN support"), "{msg}");
        }
        Ok(()) => {
            // A CAN-capable kernel: a missing interface is named as missing.
            let err = dbc::open("socketcan:rrmissing0").unwrap_err();
            assert!(matches!(err, BusError::NoSuchInterface { ref iface } if iface == "rrmissing0"), "{err:?}");
            assert!(err.to_string().contains("rrmissing0: no such device"));
        }
    }
}

#[tokio::test]
#[ignore = "needs a vcan interface (run by the vcan suite)"]
async fn vcan_broadcast_reaches_every_other_party() {
    c::broadcast_reaches_every_other_party(&vcan()).await;
}

#[tokio::test]
#[ignore = "needs a vcan interface (run by the vcan suite)"]
async fn vcan_ids_and_lengths_are_exact() {
    c::ids_and_lengths_are_exact(&vcan()).await;
}

#[tokio::test]
#[ignore = "needs a vcan interface (run by the vcan suite)"]
async fn vcan_timestamps_are_monotonic_and_current() {
    c::timestamps_are_monotonic_and_current(&vcan()).await;
}

#[tokio::test]
#[ignore = "needs a vcan interface (run by the vcan suite)"]
async fn vcan_try_recv_does_not_wait() {
    c::try_recv_does_not_wait(&vcan()).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "needs a vcan interface (run by the vcan suite)"]
async fn vcan_burst_loss_is_never_silent() {
    let (received, dropped) = c::burst_loss_is_never_silent(&vcan(), 20_000).await;
    println!("FIGURE unpaced burst of 20000 frames: {received} received, {dropped} reported lost");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "needs a vcan interface (run by the vcan suite)"]
async fn vcan_paced_stream_arrives_complete() {
    c::paced_stream_arrives_complete(&vcan(), 2000).await;
}

#[tokio::test]
#[ignore = "needs a vcan interface (run by the vcan suite)"]
async fn vcan_recv_is_cancel_safe() {
    c::recv_is_cancel_safe(&vcan()).await;
}

/// With a tiny kernel receive buffer and a receiver that starts late, the kernel drops frames;
/// every one of them is reported (SO_RXQ_OVFL), none is lost silently.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "needs a vcan interface (run by the vcan suite)"]
async fn vcan_kernel_overflow_is_reported_exactly() {
    use dbc::{AnyBus, Bus, SocketCanBus};
    let iface = vcan().trim_start_matches("socketcan:").to_string();
    let mut a = c::open(&vcan());
    let b = AnyBus::SocketCan(SocketCanBus::open_with_rcvbuf(&iface, 4096).unwrap());
    let n = 5000u32;
    for k in 0..n {
        a.send(&c::frame(0x101, &k.to_le_bytes())).await.unwrap();
    }
    // The receiver only starts now: the small queue overflowed long ago. The last frame sent
    // after the overflow carries the drop count.
    let receiver = tokio::spawn(c::receive_sequence(b, n + 1));
    tokio::time::sleep(std::time::Duration::from_millis(100)).await;
    a.send(&c::frame(0x101, &n.to_le_bytes())).await.unwrap();
    let (received, dropped) = receiver.await.unwrap();
    println!("FIGURE 4 KiB receive buffer, {n} frames unread: {received} received, {dropped} reported lost");
    assert!(dropped > 0, "the small buffer must have overflowed");
}
