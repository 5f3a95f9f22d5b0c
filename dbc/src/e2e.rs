//! End-to-end protection of every frame, AUTOSAR E2E profile 1 style.
//!
//! Each protected message carries, in byte 0, a CRC-8 (SAE J1850: polynomial 0x1D, initial value
//! 0xFF, final XOR 0xFF) over its 16-bit data ID (low byte first) followed by payload bytes
//! 1..len, and in bits 8..11 a rolling 4-bit counter. The data ID is never sent: a frame built
//! for another message (or by another sender) fails the CRC even when its bytes look plausible.
//!
//! The receiver ([`E2eRx`]) classifies each frame against the threats of EN 50159:
//!
//! | EN 50159 threat | detected as |
//! |---|---|
//! | repetition | [`E2eStatus::Repeated`] (same counter again) |
//! | deletion | [`E2eStatus::Lost`] (counter jumped forward, with how many are missing) |
//! | insertion | [`E2eStatus::Repeated`] / [`E2eStatus::OutOfOrder`] (counter does not fit), or [`E2eStatus::CrcMismatch`] if not built with the data ID |
//! | resequencing | [`E2eStatus::OutOfOrder`] (counter behind the last accepted one) |
//! | corruption | [`E2eStatus::CrcMismatch`] |
//! | delay | [`E2eStatus::Late`] (first frame after a silence longer than the timeout) and [`E2eRx::timed_out`] while silent; a held-back frame arrives [`E2eStatus::OutOfOrder`] |
//! | masquerade | [`E2eStatus::UnexpectedId`], [`E2eStatus::WrongLength`], or [`E2eStatus::CrcMismatch`] (wrong data ID) |

use crate::codec::{self, E2eLayout, EncodeError, MessageSpec, TypedMessage};
use crate::frame::{CanFrame, CanId, TimedFrame};

const CRC8_J1850_TABLE: [u8; 256] = {
    let mut table = [0u8; 256];
    let mut i = 0;
    while i < 256 {
        let mut crc = i as u8;
        let mut bit = 0;
        while bit < 8 {
            crc = if crc & 0x80 != 0 { (crc << 1) ^ 0x1D } else { crc << 1 };
            bit += 1;
        }
        table[i] = crc;
        i += 1;
    }
    table
};

/// CRC-8/SAE-J1850 (poly 0x1D, init 0xFF, xorout 0xFF, no reflection). Check value for
/// `b"123456789"` is 0x4B.
pub fn crc8_j1850(bytes: &[u8]) -> u8 {
    crc8_j1850_update(0xFF, bytes) ^ 0xFF
}

fn crc8_j1850_update(mut crc: u8, bytes: &[u8]) -> u8 {
    for &b in bytes {
        crc = CRC8_J1850_TABLE[usize::from(crc ^ b)];
    }
    crc
}

/// The E2E CRC of a frame: over the data ID (low byte, high byte) and payload bytes 1..len.
pub fn frame_crc(data_id: u16, frame: &CanFrame) -> u8 {
    let [lo, hi] = data_id.to_le_bytes();
    let crc = crc8_j1850_update(0xFF, &[lo, hi]);
    let payload = frame.data();
    let rest = if payload.is_empty() { payload } else { &payload[1..] };
    crc8_j1850_update(crc, rest) ^ 0xFF
}

/// Writes `counter` and the matching CRC into a frame of a protected message.
pub fn protect(spec: &'static MessageSpec, layout: E2eLayout, frame: &mut CanFrame, counter: u8) {
    let mut data = *frame.padded();
    // Both signals are validated by the generator (0|8 and 8|4, unsigned), so writes cannot fail.
    let _ = codec::set_raw(&spec.signals[layout.counter_signal], &mut data, i64::from(counter & 0xF));
    let mut with_counter = CanFrame::from_padded(frame.id(), frame.len() as u8, data).unwrap_or(*frame);
    let crc = frame_crc(layout.data_id, &with_counter);
    with_counter.data_mut()[0] = crc;
    *frame = with_counter;
}

/// Sender side of one protected stream: fills counter and CRC, advances the counter.
#[derive(Debug, Clone)]
pub struct E2eTx {
    spec: &'static MessageSpec,
    layout: E2eLayout,
    counter: u8,
}

impl E2eTx {
    /// A sender for a message of the DBC, or `None` if the message has no E2E header.
    pub fn new(spec: &'static MessageSpec) -> Option<Self> {
        Some(Self { spec, layout: spec.e2e?, counter: 0 })
    }

    /// A sender for a generated message type. Every message of `railrig.dbc` is protected (the
    /// generator enforces it; [`TypedMessage::E2E`] is checked at compile time).
    pub fn for_message<M: TypedMessage>() -> Self {
        Self { spec: M::spec(), layout: M::E2E, counter: 0 }
    }

    /// The counter the next frame will carry.
    pub fn next_counter(&self) -> u8 {
        self.counter
    }

    /// Protects a frame in place and advances the counter.
    pub fn protect(&mut self, frame: &mut CanFrame) {
        protect(self.spec, self.layout, frame, self.counter);
        self.counter = (self.counter + 1) & 0xF;
    }

    /// Encodes a message and protects it.
    pub fn encode<M: TypedMessage>(&mut self, msg: &M) -> Result<CanFrame, EncodeError> {
        let mut frame = msg.encode()?;
        self.protect(&mut frame);
        Ok(frame)
    }
}

/// What the receiver concluded about one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum E2eStatus {
    /// In sequence and intact (also the first frame of a stream).
    Ok,
    /// Intact, but `missing` frames before it never arrived (deletion).
    Lost {
        /// How many counter values were skipped.
        missing: u8,
    },
    /// Intact, the first after a silence longer than the timeout (delay); the sequence restarts.
    Late {
        /// Time since the previous accepted frame.
        gap_ns: u64,
    },
    /// Same counter as the last accepted frame (repetition, or insertion of a copy).
    Repeated,
    /// Counter behind the last accepted one (resequencing, or insertion of an old frame).
    OutOfOrder,
    /// CRC does not match: corrupted, or built with another data ID (masquerade).
    CrcMismatch,
    /// Length differs from the DBC (masquerade or a broken sender).
    WrongLength {
        /// Received length.
        got: u8,
    },
    /// Not this stream's identifier.
    UnexpectedId(CanId),
}

impl E2eStatus {
    /// True if the frame's data may be used (it is intact and newer than anything accepted).
    pub fn is_usable(self) -> bool {
        matches!(self, Self::Ok | Self::Lost { .. } | Self::Late { .. })
    }
}

/// Running counts per status, for supervision and reports.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct E2eCounters {
    /// Frames checked.
    pub frames: u64,
    /// Accepted in sequence.
    pub ok: u64,
    /// Frames known missing (sum of `Lost::missing`).
    pub lost: u64,
    /// Accepted after a timeout.
    pub late: u64,
    /// Repetitions.
    pub repeated: u64,
    /// Out-of-order frames.
    pub out_of_order: u64,
    /// CRC mismatches.
    pub crc_mismatch: u64,
    /// Wrong lengths.
    pub wrong_length: u64,
    /// Wrong identifiers.
    pub unexpected_id: u64,
}

/// Receiver side of one protected stream.
#[derive(Debug, Clone)]
pub struct E2eRx {
    spec: &'static MessageSpec,
    layout: E2eLayout,
    timeout_ns: u64,
    max_lost: u8,
    last_counter: Option<u8>,
    last_ok_ns: Option<u64>,
    /// Counter of the last out-of-order frame: two in sequence resynchronise to a new sender.
    resync_candidate: Option<u8>,
    counters: E2eCounters,
}

impl E2eRx {
    /// A receiver for a protected message; `None` if the message has no E2E header.
    ///
    /// `timeout_ns`: silence after which the next frame counts as [`E2eStatus::Late`]. A counter
    /// jump of up to 7 is read as lost frames; larger jumps (8..15, i.e. backwards) as out of order.
    pub fn new(spec: &'static MessageSpec, timeout_ns: u64) -> Option<Self> {
        Some(Self::with_layout(spec, spec.e2e?, timeout_ns))
    }

    /// A receiver for a generated message type (protected by construction, as
    /// [`E2eTx::for_message`]).
    pub fn for_message<M: TypedMessage>(timeout_ns: u64) -> Self {
        Self::with_layout(M::spec(), M::E2E, timeout_ns)
    }

    fn with_layout(spec: &'static MessageSpec, layout: E2eLayout, timeout_ns: u64) -> Self {
        Self {
            spec,
            layout,
            timeout_ns,
            max_lost: 7,
            last_counter: None,
            last_ok_ns: None,
            resync_candidate: None,
            counters: E2eCounters::default(),
        }
    }

    /// The message this receiver checks.
    pub fn spec(&self) -> &'static MessageSpec {
        self.spec
    }

    /// Counts so far.
    pub fn counters(&self) -> &E2eCounters {
        &self.counters
    }

    /// Time of the last accepted frame.
    pub fn last_ok_ns(&self) -> Option<u64> {
        self.last_ok_ns
    }

    /// True if no frame was accepted for longer than the timeout (or ever, once `now_ns` is past
    /// `since_ns + timeout`).
    pub fn timed_out(&self, now_ns: u64, since_ns: u64) -> bool {
        let last = self.last_ok_ns.unwrap_or(since_ns);
        now_ns.saturating_sub(last) > self.timeout_ns
    }

    /// Forgets the sequence (after the stream was deliberately restarted).
    pub fn reset(&mut self) {
        self.last_counter = None;
        self.last_ok_ns = None;
        self.resync_candidate = None;
    }

    /// Classifies a received frame and updates the stream state.
    pub fn check(&mut self, tf: &TimedFrame) -> E2eStatus {
        let status = self.classify(tf);
        let c = &mut self.counters;
        c.frames += 1;
        match status {
            E2eStatus::Ok => c.ok += 1,
            E2eStatus::Lost { missing } => c.lost += u64::from(missing),
            E2eStatus::Late { .. } => c.late += 1,
            E2eStatus::Repeated => c.repeated += 1,
            E2eStatus::OutOfOrder => c.out_of_order += 1,
            E2eStatus::CrcMismatch => c.crc_mismatch += 1,
            E2eStatus::WrongLength { .. } => c.wrong_length += 1,
            E2eStatus::UnexpectedId(_) => c.unexpected_id += 1,
        }
        status
    }

    fn classify(&mut self, tf: &TimedFrame) -> E2eStatus {
        let frame = &tf.frame;
        if frame.id() != self.spec.id {
            return E2eStatus::UnexpectedId(frame.id());
        }
        if frame.len() != usize::from(self.spec.len) {
            return E2eStatus::WrongLength { got: frame.len() as u8 };
        }
        let data = frame.padded();
        if data[0] != frame_crc(self.layout.data_id, frame) {
            return E2eStatus::CrcMismatch;
        }
        let counter = (codec::get_raw(&self.spec.signals[self.layout.counter_signal], data) & 0xF) as u8;

        let accept = |rx: &mut Self, status: E2eStatus| {
            rx.last_counter = Some(counter);
            rx.last_ok_ns = Some(tf.t_ns);
            rx.resync_candidate = None;
            status
        };
        let (Some(last), Some(last_ns)) = (self.last_counter, self.last_ok_ns) else {
            return accept(self, E2eStatus::Ok);
        };
        let gap_ns = tf.t_ns.saturating_sub(last_ns);
        if gap_ns > self.timeout_ns {
            // After a silence the counter may have wrapped any number of times: restart.
            return accept(self, E2eStatus::Late { gap_ns });
        }
        match counter.wrapping_sub(last) & 0xF {
            0 => E2eStatus::Repeated,
            1 => accept(self, E2eStatus::Ok),
            d if d - 1 <= self.max_lost => accept(self, E2eStatus::Lost { missing: d - 1 }),
            _ => {
                if self.resync_candidate.map(|c| (c + 1) & 0xF) == Some(counter) {
                    // A second frame in sequence with the first out-of-order one: a new sender.
                    accept(self, E2eStatus::OutOfOrder)
                } else {
                    self.resync_candidate = Some(counter);
                    E2eStatus::OutOfOrder
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc8_j1850_check_value() {
        assert_eq!(crc8_j1850(b"123456789"), 0x4B);
        assert_eq!(crc8_j1850(&[]), 0x00);
    }

    #[test]
    fn frame_crc_covers_data_id_and_payload() {
        let id = CanId::standard_const(0x100);
        let f = CanFrame::new(id, &[0, 1, 2, 3]).unwrap();
        // Same as the plain CRC over [id_lo, id_hi, payload[1..]].
        assert_eq!(frame_crc(0x1101, &f), crc8_j1850(&[0x01, 0x11, 1, 2, 3]));
        assert_ne!(frame_crc(0x1101, &f), frame_crc(0x1102, &f));
    }
}
