//! Worst-case bus load of the DBC's schedule.
//!
//! A classic CAN data frame has `34 + 8n` bits exposed to bit stuffing with an 11-bit ID
//! (`54 + 8n` with a 29-bit ID), worst case one stuff bit per four after the first, plus 13 fixed
//! bits (CRC delimiter, ACK, EOF, interframe space). For 11-bit IDs that is `55 + 10n` bits, the
//! model of can-utils' `canbusload`: an 8-byte frame takes 135 bits, 135 µs at 1 Mbit/s.

use std::fmt;

use crate::codec::MessageSpec;
use crate::frame::CanId;

/// Worst-case length of a classic CAN data frame on the wire, in bits, interframe space included.
pub fn frame_bits_worst_case(id: CanId, len: usize) -> u32 {
    let n = len.min(8) as u32;
    let stuffable = if id.is_extended() { 54 + 8 * n } else { 34 + 8 * n };
    stuffable + (stuffable - 1) / 4 + 13
}

/// One message's share of the bus.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadRow {
    /// Message name.
    pub name: &'static str,
    /// Identifier.
    pub id: CanId,
    /// Payload length.
    pub len: u8,
    /// Frames per second.
    pub rate_hz: f64,
    /// Worst-case bits per frame.
    pub bits: u32,
    /// Worst-case bits per second.
    pub bits_per_s: f64,
}

/// Load of a whole schedule at one bitrate.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadReport {
    /// Bitrate in bit/s.
    pub bitrate: u32,
    /// Per-message rows, in DBC order.
    pub rows: Vec<LoadRow>,
}

impl LoadReport {
    /// Total worst-case bits per second.
    pub fn total_bits_per_s(&self) -> f64 {
        self.rows.iter().map(|r| r.bits_per_s).sum()
    }

    /// Total load as a fraction of the bitrate (1.0 = saturated).
    pub fn load(&self) -> f64 {
        self.total_bits_per_s() / f64::from(self.bitrate)
    }
}

/// Which actuator the vehicle has: a bus carries the command and feedback frames of one kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Schedule {
    /// MR dampers: `DamperCommand` and `DamperFeedback`.
    SemiActive,
    /// Active actuators: `ActuatorCommand` and `ActuatorFeedback`.
    Active,
}

impl Schedule {
    /// Whether a message of the DBC is on the bus in this schedule.
    pub fn carries(self, m: &MessageSpec) -> bool {
        let active_only = ["ActuatorCommand", "ActuatorFeedback"].contains(&m.name);
        let semi_active_only = ["DamperCommand", "DamperFeedback"].contains(&m.name);
        match self {
            Schedule::SemiActive => !active_only,
            Schedule::Active => !semi_active_only,
        }
    }
}

/// The worst-case load of one schedule's periodic messages at their DBC cycle times.
pub fn schedule_load(messages: &[MessageSpec], schedule: Schedule, bitrate: u32) -> LoadReport {
    load_of(messages.iter().filter(|m| schedule.carries(m)), bitrate)
}

/// The worst-case load of periodic messages at their DBC cycle times (every message given).
pub fn bus_load(messages: &[MessageSpec], bitrate: u32) -> LoadReport {
    load_of(messages.iter(), bitrate)
}

fn load_of<'a>(messages: impl Iterator<Item = &'a MessageSpec>, bitrate: u32) -> LoadReport {
    let rows = messages
        .filter(|m| m.cycle_time_ms > 0)
        .map(|m| {
            let rate_hz = 1000.0 / f64::from(m.cycle_time_ms);
            let bits = frame_bits_worst_case(m.id, usize::from(m.len));
            LoadRow { name: m.name, id: m.id, len: m.len, rate_hz, bits, bits_per_s: rate_hz * f64::from(bits) }
        })
        .collect();
    LoadReport { bitrate, rows }
}

impl fmt::Display for LoadReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "worst-case bus load at {} kbit/s (stuffed-bit model, 55 + 10n bits per 11-bit frame)",
            self.bitrate / 1000
        )?;
        writeln!(
            f,
            "{:<16} {:>5} {:>4} {:>8} {:>5} {:>10} {:>7}",
            "message", "id", "dlc", "rate Hz", "bits", "bit/s", "load"
        )?;
        for r in &self.rows {
            writeln!(
                f,
                "{:<16} {:>5} {:>4} {:>8.1} {:>5} {:>10.0} {:>6.2}%",
                r.name,
                format!("0x{}", r.id),
                r.len,
                r.rate_hz,
                r.bits,
                r.bits_per_s,
                100.0 * r.bits_per_s / f64::from(self.bitrate)
            )?;
        }
        write!(
            f,
            "{:<16} {:>5} {:>4} {:>8} {:>5} {:>10.0} {:>6.2}%",
            "total",
            "",
            "",
            "",
            "",
            self.total_bits_per_s(),
            100.0 * self.load()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standard_frames_follow_55_plus_10n() {
        let id = CanId::standard_const(0x100);
        for n in 0..=8 {
            assert_eq!(frame_bits_worst_case(id, n), 55 + 10 * n as u32, "n = {n}");
        }
    }

    #[test]
    fn extended_frames_are_longer() {
        let id = CanId::extended_const(0x100);
        // 54 + 64 = 118 stuffable bits, 29 stuff bits, 13 fixed.
        assert_eq!(frame_bits_worst_case(id, 8), 160);
    }

    #[test]
    fn both_schedules_fit_half_the_bus_at_1_mbit() {
        let r = schedule_load(crate::MESSAGES, Schedule::SemiActive, 1_000_000);
        assert!(r.load() <= 0.5, "load {:.1} %", 100.0 * r.load());
        // Two 8-byte sensor frames and a 5-byte command at 1 kHz dominate: 2*135 + 105 bits/ms,
        // plus feedback (105 bits / 10 ms) and three 8-byte frames at 10 Hz.
        assert!((r.total_bits_per_s() - (375e3 + 10.5e3 + 3.0 * 1350.0)).abs() < 1e-6, "{r}");
        assert!(r.rows.iter().all(|m| !m.name.starts_with("Actuator")));
        // The active schedule: a 6-byte command (115 bits) and 7-byte feedback (125 bits / 10 ms).
        let a = schedule_load(crate::MESSAGES, Schedule::Active, 1_000_000);
        assert!((a.total_bits_per_s() - (385e3 + 12.5e3 + 3.0 * 1350.0)).abs() < 1e-6, "{a}");
        assert!(a.load() <= 0.5 && a.rows.iter().all(|m| !m.name.starts_with("Damper")));
    }
}
