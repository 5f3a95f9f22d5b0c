//! The bit-level codec that the generated message types call.
//!
//! Encoding follows cantools exactly, because cantools is what our users cross-check with:
//! `raw = round_half_even((physical - offset) / factor)`, and a physical value is accepted if it
//! lies within `[min, max]` widened by 1e-6 LSB. Decoding rejects raw values outside the DBC
//! range (the sensors' reserved SNA value among them) as [`DecodeError::OutOfRange`].

use crate::frame::{CanFrame, CanId};

/// Intel (little-endian) or Motorola (big-endian) signal layout, as in the DBC `@1` / `@0`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ByteOrder {
    /// `@1`: start bit is the LSB, bits counted upward through the bytes.
    LittleEndian,
    /// `@0`: start bit is the MSB in DBC sawtooth numbering.
    BigEndian,
}

/// One signal of a message, as the DBC defines it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignalSpec {
    /// Signal name (snake_case, with its SI unit as suffix for scaled signals).
    pub name: &'static str,
    /// DBC start bit.
    pub start_bit: u16,
    /// Width in bits.
    pub size: u8,
    /// Bit layout.
    pub byte_order: ByteOrder,
    /// Two's complement raw value.
    pub signed: bool,
    /// physical = raw * factor + offset.
    pub factor: f64,
    /// physical = raw * factor + offset.
    pub offset: f64,
    /// Smallest valid physical value.
    pub min: f64,
    /// Largest valid physical value.
    pub max: f64,
    /// Smallest valid raw value (from `min`).
    pub raw_min: i64,
    /// Largest valid raw value (from `max`).
    pub raw_max: i64,
    /// Unit string of the DBC.
    pub unit: &'static str,
    /// DBC comment.
    pub comment: &'static str,
    /// Value descriptions (`VAL_`), raw value to name.
    pub choices: &'static [(i64, &'static str)],
}

/// Where a message's E2E header lives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct E2eLayout {
    /// Per-message data ID mixed into the CRC (DBC attribute `E2EDataID`).
    pub data_id: u16,
    /// Index of `e2e_crc` in the signal table.
    pub crc_signal: usize,
    /// Index of `e2e_counter` in the signal table.
    pub counter_signal: usize,
}

/// One message of the DBC.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MessageSpec {
    /// Message name.
    pub name: &'static str,
    /// Identifier.
    pub id: CanId,
    /// Payload length in bytes.
    pub len: u8,
    /// Nominal period (`GenMsgCycleTime`).
    pub cycle_time_ms: u32,
    /// Sending node.
    pub sender: &'static str,
    /// DBC comment.
    pub comment: &'static str,
    /// E2E header, if the message is protected.
    pub e2e: Option<E2eLayout>,
    /// Signals in DBC order.
    pub signals: &'static [SignalSpec],
}

impl MessageSpec {
    /// A signal by name.
    pub fn signal(&self, name: &str) -> Option<&'static SignalSpec> {
        self.signals.iter().find(|s| s.name == name)
    }
}

/// Why a value could not be encoded.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum EncodeError {
    /// The message's length is above 8 bytes. The generator refuses such a DBC, so this is never
    /// returned for a generated message; it keeps the codec free of a panic path.
    #[error("message {message}: length {len} above 8 bytes")]
    FrameLength {
        /// Message name.
        message: &'static str,
        /// Its length.
        len: u8,
    },
    /// The physical value is outside the DBC's `[min, max]`, or not finite.
    #[error("signal {signal}: value {value} outside [{min}, {max}]")]
    OutOfRange {
        /// Signal name.
        signal: &'static str,
        /// Offending physical value.
        value: f64,
        /// DBC minimum.
        min: f64,
        /// DBC maximum.
        max: f64,
    },
    /// The raw value does not fit in the signal's bits.
    #[error("signal {signal}: raw value {raw} does not fit in {size} bits")]
    RawOverflow {
        /// Signal name.
        signal: &'static str,
        /// Offending raw value.
        raw: i64,
        /// Signal width.
        size: u8,
    },
}

/// Why a frame could not be decoded. Undecodable input is a value, never a panic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// No message of the DBC has this identifier.
    #[error("unknown CAN ID {0}")]
    UnknownId(CanId),
    /// The frame is not as long as the DBC says.
    #[error("{message}: length {got}, expected {expected}")]
    WrongLength {
        /// Message name.
        message: &'static str,
        /// Received length.
        got: usize,
        /// DBC length.
        expected: usize,
    },
    /// A raw value outside the DBC range (for sensors, the reserved SNA value means "faulty").
    #[error("{message}.{signal}: raw value {raw} out of range{}", meaning.map(|m| format!(" ({m})")).unwrap_or_default())]
    OutOfRange {
        /// Message name.
        message: &'static str,
        /// Signal name.
        signal: &'static str,
        /// Offending raw value.
        raw: i64,
        /// The DBC's name for the raw value, e.g. `SNA`, if it has one.
        meaning: Option<&'static str>,
    },
}

/// A message type generated from the DBC.
pub trait TypedMessage: Sized {
    /// Position in [`crate::MESSAGES`].
    const INDEX: usize;
    /// Identifier.
    const ID: CanId = crate::MESSAGES[Self::INDEX].id;
    /// Payload length.
    const LEN: usize = crate::MESSAGES[Self::INDEX].len as usize;
    /// E2E header layout. The generator refuses a DBC with an unprotected message, and were one
    /// ever generated, using this constant would fail to compile (the panic runs in constant
    /// evaluation), never at run time.
    #[allow(clippy::panic)]
    const E2E: E2eLayout = match crate::MESSAGES[Self::INDEX].e2e {
        Some(layout) => layout,
        None => panic!("message without an E2E header"),
    };

    /// The static description of this message.
    fn spec() -> &'static MessageSpec {
        &crate::MESSAGES[Self::INDEX]
    }

    /// Writes every non-E2E signal into a zeroed 8-byte buffer.
    fn encode_payload(&self, data: &mut [u8; 8]) -> Result<(), EncodeError>;

    /// Reads every non-E2E signal, range-checked.
    fn decode_payload(data: &[u8; 8]) -> Result<Self, DecodeError>;

    /// Encodes into a frame with a zero E2E header (see [`crate::e2e::E2eTx`] to protect it).
    fn encode(&self) -> Result<CanFrame, EncodeError> {
        let mut data = [0u8; 8];
        self.encode_payload(&mut data)?;
        // LEN <= 8 is enforced by the generator, so this does not fail.
        CanFrame::from_padded(Self::ID, Self::LEN as u8, data)
            .ok_or(EncodeError::FrameLength { message: Self::spec().name, len: Self::LEN as u8 })
    }

    /// Decodes a frame of this message: checks ID and length, then every signal's range.
    fn decode(frame: &CanFrame) -> Result<Self, DecodeError> {
        let spec = Self::spec();
        if frame.id() != Self::ID {
            return Err(DecodeError::UnknownId(frame.id()));
        }
        if frame.len() != Self::LEN {
            return Err(DecodeError::WrongLength { message: spec.name, got: frame.len(), expected: Self::LEN });
        }
        Self::decode_payload(frame.padded()).map_err(|e| match e {
            DecodeError::OutOfRange { signal, raw, meaning, .. } => {
                DecodeError::OutOfRange { message: spec.name, signal, raw, meaning }
            }
            other => other,
        })
    }
}

/// Encodes a message from physical values given in signal order (E2E fields included, as
/// plain integers): the run-time counterpart of the typed API, for tools and cross-checks.
pub fn encode_physical(spec: &MessageSpec, values: &[f64]) -> Result<CanFrame, EncodeError> {
    let mut data = [0u8; 8];
    for (sig, &v) in spec.signals.iter().zip(values) {
        set_physical(sig, &mut data, v)?;
    }
    CanFrame::from_padded(spec.id, spec.len, data).ok_or(EncodeError::FrameLength { message: spec.name, len: spec.len })
}

/// Decodes every signal of a frame into physical values (signal order), range-checked.
pub fn decode_physical(spec: &'static MessageSpec, frame: &CanFrame, out: &mut [f64]) -> Result<(), DecodeError> {
    if frame.id() != spec.id {
        return Err(DecodeError::UnknownId(frame.id()));
    }
    if frame.len() != usize::from(spec.len) {
        return Err(DecodeError::WrongLength { message: spec.name, got: frame.len(), expected: usize::from(spec.len) });
    }
    for (sig, slot) in spec.signals.iter().zip(out.iter_mut()) {
        *slot = get_physical(sig, frame.padded()).map_err(|e| match e {
            DecodeError::OutOfRange { signal, raw, meaning, .. } => {
                DecodeError::OutOfRange { message: spec.name, signal, raw, meaning }
            }
            other => other,
        })?;
    }
    Ok(())
}

/// The shift (from the LSB of the frame read as an integer) and that integer's byte order.
#[inline]
fn lsb_position(spec: &SignalSpec) -> u32 {
    match spec.byte_order {
        ByteOrder::LittleEndian => u32::from(spec.start_bit),
        ByteOrder::BigEndian => {
            // Position of the MSB counted from the MSB of the big-endian u64.
            let start = u32::from(spec.start_bit);
            let msb_from_top = 8 * (start / 8) + (7 - start % 8);
            64 - msb_from_top - u32::from(spec.size)
        }
    }
}

#[inline]
fn load(spec: &SignalSpec, data: &[u8; 8]) -> u64 {
    match spec.byte_order {
        ByteOrder::LittleEndian => u64::from_le_bytes(*data),
        ByteOrder::BigEndian => u64::from_be_bytes(*data),
    }
}

#[inline]
fn mask(size: u8) -> u64 {
    if size >= 64 { u64::MAX } else { (1u64 << size) - 1 }
}

/// The raw value of a signal (sign-extended for signed signals). No range check.
#[inline]
pub fn get_raw(spec: &SignalSpec, data: &[u8; 8]) -> i64 {
    let bits = (load(spec, data) >> lsb_position(spec)) & mask(spec.size);
    if spec.signed && spec.size < 64 && bits >> (spec.size - 1) & 1 == 1 {
        (bits | !mask(spec.size)) as i64
    } else {
        bits as i64
    }
}

/// The raw value, checked against the DBC range.
#[inline]
pub fn get_checked(spec: &'static SignalSpec, data: &[u8; 8]) -> Result<i64, DecodeError> {
    let raw = get_raw(spec, data);
    if raw < spec.raw_min || raw > spec.raw_max {
        let meaning = spec.choices.iter().find(|(v, _)| *v == raw).map(|(_, m)| *m);
        return Err(DecodeError::OutOfRange { message: "", signal: spec.name, raw, meaning });
    }
    Ok(raw)
}

/// The physical value, checked against the DBC range.
#[inline]
pub fn get_physical(spec: &'static SignalSpec, data: &[u8; 8]) -> Result<f64, DecodeError> {
    get_checked(spec, data).map(|raw| raw_to_physical(spec, raw))
}

/// physical = raw * factor + offset, as cantools computes it.
#[inline]
pub fn raw_to_physical(spec: &SignalSpec, raw: i64) -> f64 {
    raw as f64 * spec.factor + spec.offset
}

/// Writes a raw value; fails if it does not fit the signal's bits (no DBC range check, so that
/// fault injection and SNA values can be written deliberately).
#[inline]
pub fn set_raw(spec: &SignalSpec, data: &mut [u8; 8], raw: i64) -> Result<(), EncodeError> {
    let fits = if spec.size >= 64 {
        true
    } else if spec.signed {
        let half = 1i64 << (spec.size - 1);
        (-half..half).contains(&raw)
    } else {
        raw >= 0 && (raw as u64) <= mask(spec.size)
    };
    if !fits {
        return Err(EncodeError::RawOverflow { signal: spec.name, raw, size: spec.size });
    }
    let shift = lsb_position(spec);
    let m = mask(spec.size) << shift;
    let word = (load(spec, data) & !m) | (((raw as u64) << shift) & m);
    *data = match spec.byte_order {
        ByteOrder::LittleEndian => word.to_le_bytes(),
        ByteOrder::BigEndian => word.to_be_bytes(),
    };
    Ok(())
}

/// The raw value cantools would encode for a physical value, range-checked like cantools.
#[inline]
pub fn physical_to_raw(spec: &SignalSpec, value: f64) -> Result<i64, EncodeError> {
    let tol = spec.factor.abs() * 1e-6;
    if !value.is_finite() || value < spec.min - tol || value > spec.max + tol {
        return Err(EncodeError::OutOfRange { signal: spec.name, value, min: spec.min, max: spec.max });
    }
    let raw = ((value - spec.offset) / spec.factor).round_ties_even();
    Ok(raw as i64)
}

/// Encodes a physical value into the buffer.
#[inline]
pub fn set_physical(spec: &SignalSpec, data: &mut [u8; 8], value: f64) -> Result<(), EncodeError> {
    let raw = physical_to_raw(spec, value)?;
    set_raw(spec, data, raw)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sig(start_bit: u16, size: u8, byte_order: ByteOrder, signed: bool) -> SignalSpec {
        SignalSpec {
            name: "s",
            start_bit,
            size,
            byte_order,
            signed,
            factor: 1.0,
            offset: 0.0,
            min: -1e18,
            max: 1e18,
            raw_min: i64::MIN,
            raw_max: i64::MAX,
            unit: "",
            comment: "",
            choices: &[],
        }
    }

    #[test]
    fn little_endian_bits_cross_bytes() {
        let s = sig(12, 13, ByteOrder::LittleEndian, true);
        let mut d = [0u8; 8];
        set_raw(&s, &mut d, -1).unwrap();
        // 13 ones starting at bit 12: byte1 high nibble, byte2, byte3 bit 0.
        assert_eq!(d, [0x00, 0xF0, 0xFF, 0x01, 0, 0, 0, 0]);
        assert_eq!(get_raw(&s, &d), -1);
        set_raw(&s, &mut d, -4096).unwrap();
        assert_eq!(get_raw(&s, &d), -4096);
        assert!(set_raw(&s, &mut d, 4096).is_err());
    }

    /// Motorola vectors, worked by hand from the DBC sawtooth numbering (and as cantools packs them):
    /// a 12-bit signal with MSB at bit 7 fills byte 0 and the high nibble of byte 1.
    #[test]
    fn big_endian_matches_sawtooth_numbering() {
        let s = sig(7, 12, ByteOrder::BigEndian, false);
        let mut d = [0u8; 8];
        set_raw(&s, &mut d, 0xABC).unwrap();
        assert_eq!(d, [0xAB, 0xC0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(get_raw(&s, &d), 0xABC);
        // 16-bit signal, MSB at bit 23 (byte 2 bit 7): bytes 2 and 3.
        let s = sig(23, 16, ByteOrder::BigEndian, true);
        let mut d = [0u8; 8];
        set_raw(&s, &mut d, -2).unwrap();
        assert_eq!(d, [0, 0, 0xFF, 0xFE, 0, 0, 0, 0]);
        assert_eq!(get_raw(&s, &d), -2);
    }

    #[test]
    fn neighbours_are_untouched() {
        let a = sig(0, 4, ByteOrder::LittleEndian, false);
        let b = sig(4, 4, ByteOrder::LittleEndian, false);
        let mut d = [0u8; 8];
        set_raw(&a, &mut d, 0xF).unwrap();
        set_raw(&b, &mut d, 0x5).unwrap();
        set_raw(&a, &mut d, 0x3).unwrap();
        assert_eq!(d[0], 0x53);
    }

    #[test]
    fn sixty_four_bit_signal() {
        let s = sig(0, 64, ByteOrder::LittleEndian, false);
        let mut d = [0u8; 8];
        set_raw(&s, &mut d, -1).unwrap();
        assert_eq!(d, [0xFF; 8]);
    }

    #[test]
    fn rounding_is_half_to_even_like_python() {
        let mut s = sig(0, 16, ByteOrder::LittleEndian, true);
        s.factor = 0.5;
        s.min = -100.0;
        s.max = 100.0;
        // 0.25 / 0.5 = 0.5 -> 0 ; 0.75 / 0.5 = 1.5 -> 2 ; -0.25 -> -0
        assert_eq!(physical_to_raw(&s, 0.25).unwrap(), 0);
        assert_eq!(physical_to_raw(&s, 0.75).unwrap(), 2);
        assert_eq!(physical_to_raw(&s, -0.75).unwrap(), -2);
        assert!(physical_to_raw(&s, f64::NAN).is_err());
        assert!(physical_to_raw(&s, 100.5).is_err());
    }
}
