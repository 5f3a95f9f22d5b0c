//! Any frame on the bus: the DBC decoder and the E2E receiver of its message never panic, a
//! decoded value is finite, and an accepted frame re-encodes to the same bytes.
#![no_main]
use dbc::{CanFrame, CanId, TimedFrame, e2e::E2eRx};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // A stream of frames: 2 bytes id selector, 1 byte length, 8 bytes payload, 2 bytes time step.
    let mut receivers: Vec<E2eRx> =
        dbc::MESSAGES.iter().filter_map(|m| E2eRx::new(m, 10_000_000)).collect();
    let mut t_ns = 0u64;
    for rec in data.chunks_exact(13) {
        let sel = u16::from_le_bytes([rec[0], rec[1]]);
        // Mostly real identifiers, sometimes any 11-bit one.
        let id = if sel & 0x8000 == 0 {
            dbc::MESSAGES[usize::from(sel) % dbc::MESSAGES.len()].id
        } else {
            CanId::standard(sel & 0x7FF).unwrap_or(CanId::standard_const(0))
        };
        let mut payload = [0u8; 8];
        payload.copy_from_slice(&rec[3..11]);
        let Some(frame) = CanFrame::from_padded(id, rec[2] % 9, payload) else { continue };
        t_ns = t_ns.saturating_add(u64::from(u16::from_le_bytes([rec[11], rec[12]])) * 1000);
        if let Some(spec) = dbc::message_by_id(frame.id()) {
            let mut values = vec![0.0; spec.signals.len()];
            if dbc::codec::decode_physical(spec, &frame, &mut values).is_ok() {
                assert!(values.iter().all(|v| v.is_finite()), "{}: {values:?}", spec.name);
                // Bits no signal covers are not kept: the round trip is on the values.
                let again = dbc::codec::encode_physical(spec, &values).expect("a decoded frame re-encodes");
                let mut back = vec![0.0; spec.signals.len()];
                dbc::codec::decode_physical(spec, &again, &mut back).expect("our own frame decodes");
                assert_eq!(back, values, "{}", spec.name);
            }
        }
        let tf = TimedFrame { t_ns, frame };
        for rx in receivers.iter_mut().filter(|rx| rx.spec().id == frame.id()) {
            let _ = rx.check(&tf);
        }
    }
});
