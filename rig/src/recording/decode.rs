//! Human-readable decoding of frames through the DBC, in the style of `cantools decode`.

use std::fmt::Write as _;

use dbc::codec::{self, SignalSpec};
use dbc::{CanFrame, DecodeError};

/// One line per signal: `name: value unit` (value-table names for enumerated signals).
pub fn describe(frame: &CanFrame) -> Result<String, DecodeError> {
    let spec = dbc::message_by_id(frame.id()).ok_or(DecodeError::UnknownId(frame.id()))?;
    let mut values = [0.0f64; 64];
    codec::decode_physical(spec, frame, &mut values[..spec.signals.len()])?;
    let mut out = format!("{}(", spec.name);
    for (i, (s, v)) in spec.signals.iter().zip(values).enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        out.push_str(s.name);
        out.push_str(": ");
        push_value(&mut out, s, v);
    }
    out.push(')');
    Ok(out)
}

/// A signal's physical value as `cantools` prints it: its value-table name for enumerated
/// signals, otherwise the number to the signal's resolution and its DBC unit.
pub fn push_value(out: &mut String, s: &SignalSpec, v: f64) {
    match s.choices.iter().find(|(raw, _)| s.factor == 1.0 && *raw as f64 == v) {
        Some((_, name)) if s.raw_max > 1 || s.choices.len() > 1 => out.push_str(name),
        _ => {
            // Print to the signal's resolution: 0.00422 m, not 0.004220000000000001 m.
            let decimals = if s.factor.fract() == 0.0 { 0 } else { (-s.factor.abs().log10()).ceil().max(0.0) as usize };
            let _ = write!(out, "{v:.decimals$}");
            if !s.unit.is_empty() {
                let _ = write!(out, " {}", s.unit);
            }
        }
    }
}
