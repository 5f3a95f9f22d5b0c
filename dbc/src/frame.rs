//! Wire types: checked CAN identifiers and classic CAN data frames.
//!
//! Frames are small `Copy` values (no heap), so the control loop can move them around freely.

use std::fmt;

/// A CAN identifier, checked on construction: 11-bit standard or 29-bit extended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct CanId {
    raw: u32,
    extended: bool,
}

impl CanId {
    /// A standard (11-bit) identifier, or `None` above 0x7FF.
    pub const fn standard(id: u16) -> Option<Self> {
        if id <= 0x7FF { Some(Self { raw: id as u32, extended: false }) } else { None }
    }

    /// An extended (29-bit) identifier, or `None` above 0x1FFF_FFFF.
    pub const fn extended(id: u32) -> Option<Self> {
        if id <= 0x1FFF_FFFF { Some(Self { raw: id, extended: true }) } else { None }
    }

    /// For generated constants: a standard identifier, checked at compile time. The panic is a
    /// compile error in a `const` item (where the generated code uses it), never a run-time path
    /// for input: run-time identifiers go through [`CanId::standard`].
    #[allow(clippy::panic)]
    pub const fn standard_const(id: u16) -> Self {
        match Self::standard(id) {
            Some(id) => id,
            None => panic!("standard CAN ID above 0x7FF"),
        }
    }

    /// For generated constants: an extended identifier, checked at compile time (as
    /// [`CanId::standard_const`]).
    #[allow(clippy::panic)]
    pub const fn extended_const(id: u32) -> Self {
        match Self::extended(id) {
            Some(id) => id,
            None => panic!("extended CAN ID above 0x1FFFFFFF"),
        }
    }

    /// The identifier's numeric value (without any flag bits).
    pub const fn raw(self) -> u32 {
        self.raw
    }

    /// True for a 29-bit identifier.
    pub const fn is_extended(self) -> bool {
        self.extended
    }
}

impl fmt::Display for CanId {
    /// can-utils notation: three hex digits for standard IDs, eight for extended ones.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.extended { write!(f, "{:08X}", self.raw) } else { write!(f, "{:03X}", self.raw) }
    }
}

/// A classic CAN data frame (0 to 8 bytes). Remote, error and CAN FD frames are not modelled:
/// transports count them and pass them by.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct CanFrame {
    id: CanId,
    len: u8,
    /// Bytes past `len` are always zero, so `==` and hashing see only the payload.
    data: [u8; 8],
}

impl CanFrame {
    /// A frame with the given payload, or `None` if it is longer than 8 bytes.
    pub fn new(id: CanId, payload: &[u8]) -> Option<Self> {
        if payload.len() > 8 {
            return None;
        }
        let mut data = [0u8; 8];
        data[..payload.len()].copy_from_slice(payload);
        Some(Self { id, len: payload.len() as u8, data })
    }

    /// A frame from a zero-padded 8-byte buffer, of which the first `len` bytes are the payload.
    /// Returns `None` if `len > 8`.
    pub fn from_padded(id: CanId, len: u8, mut data: [u8; 8]) -> Option<Self> {
        if len > 8 {
            return None;
        }
        data[usize::from(len)..].fill(0);
        Some(Self { id, len, data })
    }

    /// The identifier.
    pub const fn id(&self) -> CanId {
        self.id
    }

    /// The payload length in bytes (0..=8).
    pub const fn len(&self) -> usize {
        self.len as usize
    }

    /// True for a frame without payload.
    pub const fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The payload.
    pub fn data(&self) -> &[u8] {
        &self.data[..self.len()]
    }

    /// The payload zero-padded to 8 bytes: what the bit-level codec works on.
    pub const fn padded(&self) -> &[u8; 8] {
        &self.data
    }

    /// Mutable payload bytes (for fault injection and E2E protection).
    pub fn data_mut(&mut self) -> &mut [u8] {
        let len = self.len();
        &mut self.data[..len]
    }
}

impl fmt::Display for CanFrame {
    /// can-utils' compact frame syntax, `ID#DATA` (as `cansend` takes and `candump -l` writes).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}#", self.id)?;
        for b in self.data() {
            write!(f, "{b:02X}")?;
        }
        Ok(())
    }
}

/// A frame and the time it was received (or sent), in nanoseconds of the transport's clock.
///
/// Every transport here uses `CLOCK_MONOTONIC` (or, for the in-process bus in lockstep, a
/// simulated clock), so timestamps never jump; log files convert to wall-clock time at the edge.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct TimedFrame {
    /// Receive time in ns.
    pub t_ns: u64,
    /// The frame.
    pub frame: CanFrame,
}

/// Nanoseconds of `CLOCK_MONOTONIC`, the time base of every frame timestamp.
pub fn monotonic_ns() -> u64 {
    clock_ns(libc::CLOCK_MONOTONIC)
}

/// Nanoseconds since the UNIX epoch (`CLOCK_REALTIME`), for log files.
pub fn realtime_ns() -> u64 {
    clock_ns(libc::CLOCK_REALTIME)
}

fn clock_ns(clock: libc::clockid_t) -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes one timespec into the pointer we pass and nothing else.
    if unsafe { libc::clock_gettime(clock, &mut ts) } != 0 {
        return 0;
    }
    (ts.tv_sec as u64).saturating_mul(1_000_000_000).saturating_add(ts.tv_nsec as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_checked() {
        assert!(CanId::standard(0x7FF).is_some());
        assert!(CanId::standard(0x800).is_none());
        assert!(CanId::extended(0x1FFF_FFFF).is_some());
        assert!(CanId::extended(0x2000_0000).is_none());
    }

    #[test]
    fn frames_display_like_can_utils() {
        let f = CanFrame::new(CanId::standard_const(0x343), &[0xB2, 0x04, 0xB9, 0x04]).unwrap();
        assert_eq!(f.to_string(), "343#B204B904");
        let e = CanFrame::new(CanId::extended_const(0x1ABC), &[]).unwrap();
        assert_eq!(e.to_string(), "00001ABC#");
        assert!(CanFrame::new(CanId::standard_const(1), &[0; 9]).is_none());
    }

    #[test]
    fn padding_is_not_payload() {
        let a = CanFrame::from_padded(CanId::standard_const(1), 2, [1, 2, 3, 4, 0, 0, 0, 0]).unwrap();
        let b = CanFrame::new(CanId::standard_const(1), &[1, 2]).unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn clocks_advance() {
        let a = monotonic_ns();
        let b = monotonic_ns();
        assert!(a > 0 && b >= a);
        assert!(realtime_ns() > 1_600_000_000_000_000_000);
    }
}
