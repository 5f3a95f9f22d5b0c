//! Every EN 50159 threat, built as faulty frames, is detected and classified.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and tool code: a panic is a failed check

use dbc::e2e::{self, E2eStatus};
use dbc::{CanFrame, CanId, E2eRx, E2eTx, SensorFront, TimedFrame, TypedMessage};

const PERIOD_NS: u64 = 1_000_000;
const TIMEOUT_NS: u64 = 3 * PERIOD_NS;

/// A stream of `n` protected SensorFront frames at 1 kHz with distinct payloads.
fn stream(n: usize) -> Vec<TimedFrame> {
    let mut tx = E2eTx::for_message::<SensorFront>();
    (0..n)
        .map(|k| {
            let msg = SensorFront { body_accel_front_mps2: 0.001 * k as f64, ..Default::default() };
            TimedFrame { t_ns: (k as u64 + 1) * PERIOD_NS, frame: tx.encode(&msg).unwrap() }
        })
        .collect()
}

fn rx() -> E2eRx {
    E2eRx::new(SensorFront::spec(), TIMEOUT_NS).unwrap()
}

fn classify(frames: &[TimedFrame]) -> (Vec<E2eStatus>, E2eRx) {
    let mut r = rx();
    let s = frames.iter().map(|f| r.check(f)).collect();
    (s, r)
}

#[test]
fn clean_stream_is_ok_across_counter_wrap() {
    let (s, r) = classify(&stream(40));
    assert!(s.iter().all(|s| *s == E2eStatus::Ok), "{s:?}");
    assert_eq!(r.counters().ok, 40);
}

#[test]
fn repetition() {
    let f = stream(4);
    let (s, r) = classify(&[f[0], f[1], f[1], f[2]]);
    assert_eq!(s, [E2eStatus::Ok, E2eStatus::Ok, E2eStatus::Repeated, E2eStatus::Ok]);
    assert_eq!(r.counters().repeated, 1);
}

#[test]
fn deletion() {
    let f = stream(8);
    let (s, r) = classify(&[f[0], f[1], f[4], f[5]]);
    assert_eq!(s, [E2eStatus::Ok, E2eStatus::Ok, E2eStatus::Lost { missing: 2 }, E2eStatus::Ok]);
    assert_eq!(r.counters().lost, 2);
    assert!(s[2].is_usable());
}

#[test]
fn insertion() {
    let f = stream(4);
    // A forged frame with a plausible counter but built without our data ID.
    let mut forged = f[2];
    let mut bytes = *forged.frame.padded();
    bytes[0] = e2e::crc8_j1850(&bytes[1..8]);
    forged.frame = CanFrame::from_padded(forged.frame.id(), 8, bytes).unwrap();
    // And an old genuine frame inserted again later.
    let (s, _) = classify(&[f[0], f[1], forged, f[0], f[2], f[3]]);
    assert_eq!(
        s,
        [E2eStatus::Ok, E2eStatus::Ok, E2eStatus::CrcMismatch, E2eStatus::OutOfOrder, E2eStatus::Ok, E2eStatus::Ok]
    );
}

#[test]
fn resequencing() {
    let f = stream(6);
    let (s, r) = classify(&[f[0], f[1], f[3], f[2], f[4], f[5]]);
    assert_eq!(
        s,
        [
            E2eStatus::Ok,
            E2eStatus::Ok,
            E2eStatus::Lost { missing: 1 },
            E2eStatus::OutOfOrder,
            E2eStatus::Ok,
            E2eStatus::Ok
        ]
    );
    assert!(!s[3].is_usable());
    assert_eq!(r.counters().out_of_order, 1);
}

#[test]
fn corruption_of_every_single_bit_is_detected() {
    let f = stream(2);
    for bit in 0..64 {
        let mut bad = f[1];
        let mut bytes = *bad.frame.padded();
        bytes[bit / 8] ^= 1 << (bit % 8);
        bad.frame = CanFrame::from_padded(bad.frame.id(), 8, bytes).unwrap();
        let mut r = rx();
        r.check(&f[0]);
        assert_eq!(r.check(&bad), E2eStatus::CrcMismatch, "bit {bit}");
        assert_eq!(r.check(&f[1]), E2eStatus::Ok, "stream continues after bit {bit}");
    }
}

#[test]
fn delay() {
    let f = stream(6);
    let mut late = f[2];
    late.t_ns = f[1].t_ns + TIMEOUT_NS + 1;
    let mut r = rx();
    assert_eq!(r.check(&f[0]), E2eStatus::Ok);
    assert_eq!(r.check(&f[1]), E2eStatus::Ok);
    // While nothing arrives, the stream is timed out once the timeout has passed.
    assert!(!r.timed_out(f[1].t_ns + TIMEOUT_NS, 0));
    assert!(r.timed_out(f[1].t_ns + TIMEOUT_NS + 1, 0));
    assert_eq!(r.check(&late), E2eStatus::Late { gap_ns: TIMEOUT_NS + 1 });
    assert_eq!(r.counters().late, 1);
    // A receiver that never saw a frame times out relative to its start.
    assert!(rx().timed_out(10 * PERIOD_NS, 0));
}

#[test]
fn masquerade() {
    let f = stream(3);
    let mut r = rx();
    r.check(&f[0]);
    // Another message's identifier.
    let mut other = f[1];
    other.frame = CanFrame::new(CanId::standard_const(0x101), other.frame.data()).unwrap();
    assert_eq!(r.check(&other), E2eStatus::UnexpectedId(CanId::standard_const(0x101)));
    // The right ID but a wrong length.
    let mut short = f[1];
    short.frame = CanFrame::new(short.frame.id(), &short.frame.data()[..5]).unwrap();
    assert_eq!(r.check(&short), E2eStatus::WrongLength { got: 5 });
    // The right ID and length, protected with the data ID of SensorRear: a valid frame of the
    // wrong stream.
    let mut foreign = f[1].frame;
    let rear = dbc::SensorRear::spec();
    e2e::protect(rear, rear.e2e.unwrap(), &mut foreign, 1);
    assert_eq!(r.check(&TimedFrame { t_ns: f[1].t_ns, frame: foreign }), E2eStatus::CrcMismatch);
    // The genuine frame is still accepted.
    assert_eq!(r.check(&f[1]), E2eStatus::Ok);
    let c = r.counters();
    assert_eq!((c.unexpected_id, c.wrong_length, c.crc_mismatch, c.ok), (1, 1, 1, 2));
}

#[test]
fn restarted_sender_is_resynchronised() {
    let f = stream(4);
    let mut fresh = E2eTx::for_message::<SensorFront>();
    // The sender restarts (counter back to 0) after counter 3, without a silence.
    let restarted: Vec<TimedFrame> = (0..3)
        .map(|k| TimedFrame {
            t_ns: f[3].t_ns + (k + 1) * PERIOD_NS,
            frame: fresh.encode(&SensorFront::default()).unwrap(),
        })
        .collect();
    let mut r = rx();
    for x in &f {
        r.check(x);
    }
    let s: Vec<_> = restarted.iter().map(|x| r.check(x)).collect();
    // 0 after 3 is a backwards jump; 1 after 0 confirms the new sequence; 2 is in sequence.
    assert_eq!(s, [E2eStatus::OutOfOrder, E2eStatus::OutOfOrder, E2eStatus::Ok]);
}
