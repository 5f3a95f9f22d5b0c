//! What `rig monitor` knows about the bus, per DBC message: the last decoded values, the rate,
//! the E2E verdicts and counter gaps, the last error. Frames and a clock in, figures out: no
//! terminal, so it is tested on its own.

use dbc::codec::{self, MessageSpec};
use dbc::e2e::{E2eCounters, E2eRx, E2eStatus};
use dbc::{CanFrame, CanId, DecodeError, TimedFrame};

/// Rates are frames counted over windows of (at least) this length.
pub const RATE_WINDOW_NS: u64 = 1_000_000_000;

/// Identifiers not in the DBC that get a row of their own; more are counted together, so a
/// flood of random identifiers cannot grow the table without bound.
pub const MAX_UNKNOWN_IDS: usize = 32;

/// A silence of this many nominal periods (at least 50 ms) makes the next frame `Late`, as the
/// daemon's own E2E receivers judge it.
const E2E_TIMEOUT_PERIODS: u64 = 10;

/// The last thing that went wrong on a row, and when.
#[derive(Debug, Clone, PartialEq)]
pub struct RowError {
    /// Receive time of the frame, ns (the bus's clock).
    pub at_ns: u64,
    /// One line: the decode error, or the E2E verdict.
    pub text: String,
}

/// Frames per second over the last complete window.
#[derive(Debug, Clone, Default)]
struct RateMeter {
    window_start_ns: Option<u64>,
    window_frames: u64,
    rate_hz: Option<f64>,
}

impl RateMeter {
    fn record(&mut self, t_ns: u64) {
        let Some(start) = self.window_start_ns else {
            self.window_start_ns = Some(t_ns);
            return;
        };
        self.window_frames += 1;
        let elapsed = t_ns.saturating_sub(start);
        if elapsed >= RATE_WINDOW_NS {
            self.rate_hz = Some(self.window_frames as f64 * 1e9 / elapsed as f64);
            self.window_start_ns = Some(t_ns);
            self.window_frames = 0;
        }
    }
}

/// One DBC message on the bus.
#[derive(Debug, Clone)]
pub struct MessageRow {
    spec: &'static MessageSpec,
    frames: u64,
    /// Physical values in DBC signal order, of the last frame that decoded.
    values: Vec<f64>,
    decoded: bool,
    last_rx_ns: Option<u64>,
    rate: RateMeter,
    e2e: Option<E2eRx>,
    last_e2e: Option<E2eStatus>,
    last_error: Option<RowError>,
    errors: u64,
}

impl MessageRow {
    fn new(spec: &'static MessageSpec) -> Self {
        let timeout_ns = (u64::from(spec.cycle_time_ms) * E2E_TIMEOUT_PERIODS).max(50) * 1_000_000;
        Self {
            spec,
            frames: 0,
            values: vec![0.0; spec.signals.len()],
            decoded: false,
            last_rx_ns: None,
            rate: RateMeter::default(),
            e2e: E2eRx::new(spec, timeout_ns),
            last_e2e: None,
            last_error: None,
            errors: 0,
        }
    }

    fn record(&mut self, tf: &TimedFrame) {
        self.frames += 1;
        self.last_rx_ns = Some(tf.t_ns);
        self.rate.record(tf.t_ns);
        if let Some(rx) = &mut self.e2e {
            let status = rx.check(tf);
            self.last_e2e = Some(status);
            if !matches!(status, E2eStatus::Ok) {
                self.error(tf.t_ns, e2e_text(status));
            }
        }
        // Decoded into a scratch copy: a frame that fails leaves the last good values shown.
        let mut scratch = [0.0f64; 64];
        let n = self.spec.signals.len().min(scratch.len());
        match codec::decode_physical(self.spec, &tf.frame, &mut scratch[..n]) {
            Ok(()) => {
                self.values[..n].copy_from_slice(&scratch[..n]);
                self.decoded = true;
            }
            Err(e) => self.error(tf.t_ns, decode_text(&e)),
        }
    }

    fn error(&mut self, at_ns: u64, text: String) {
        self.errors += 1;
        self.last_error = Some(RowError { at_ns, text });
    }

    /// The message's DBC entry.
    pub fn spec(&self) -> &'static MessageSpec {
        self.spec
    }

    /// Frames received.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// The last decoded physical values, in DBC signal order; `None` before the first good frame.
    pub fn values(&self) -> Option<&[f64]> {
        self.decoded.then_some(&self.values[..])
    }

    /// Frames per second over the last complete window; 0 once the message has been silent for
    /// two windows or three periods (whichever is longer) at `now_ns`; `None` until one window
    /// has passed.
    pub fn rate_hz(&self, now_ns: u64) -> Option<f64> {
        let last = self.last_rx_ns?;
        let silent_ns = (2 * RATE_WINDOW_NS).max(3 * u64::from(self.spec.cycle_time_ms) * 1_000_000);
        if now_ns.saturating_sub(last) > silent_ns {
            return Some(0.0);
        }
        self.rate.rate_hz
    }

    /// The DBC's nominal rate (`GenMsgCycleTime`), Hz.
    pub fn nominal_hz(&self) -> Option<f64> {
        (self.spec.cycle_time_ms > 0).then(|| 1000.0 / f64::from(self.spec.cycle_time_ms))
    }

    /// The E2E receiver's counts; `None` for an unprotected message.
    pub fn e2e_counters(&self) -> Option<&E2eCounters> {
        self.e2e.as_ref().map(E2eRx::counters)
    }

    /// The verdict on the last frame; `None` if unprotected or nothing received.
    pub fn last_e2e(&self) -> Option<E2eStatus> {
        self.last_e2e
    }

    /// The last error (decode or E2E), if any.
    pub fn last_error(&self) -> Option<&RowError> {
        self.last_error.as_ref()
    }

    /// Frames that had an error (decode or E2E).
    pub fn errors(&self) -> u64 {
        self.errors
    }
}

/// A frame whose identifier the DBC does not have.
#[derive(Debug, Clone, PartialEq)]
pub struct UnknownRow {
    /// Its identifier.
    pub id: CanId,
    /// Frames seen.
    pub frames: u64,
    /// The last one.
    pub last: CanFrame,
    /// When, ns.
    pub last_rx_ns: u64,
}

/// Everything the monitor shows.
#[derive(Debug, Clone)]
pub struct BusTable {
    rows: Vec<MessageRow>,
    unknown: Vec<UnknownRow>,
    unknown_overflow: u64,
    frames: u64,
    first_rx_ns: Option<u64>,
    rx_dropped: u64,
    bus_errors: u64,
    last_bus_error: Option<String>,
}

impl Default for BusTable {
    fn default() -> Self {
        Self::new()
    }
}

impl BusTable {
    /// One row per message of the DBC, in identifier order.
    pub fn new() -> Self {
        let mut rows: Vec<MessageRow> = dbc::MESSAGES.iter().map(MessageRow::new).collect();
        rows.sort_by_key(|r| r.spec.id.raw());
        Self {
            rows,
            unknown: Vec::new(),
            unknown_overflow: 0,
            frames: 0,
            first_rx_ns: None,
            rx_dropped: 0,
            bus_errors: 0,
            last_bus_error: None,
        }
    }

    /// Takes one received frame.
    pub fn record(&mut self, tf: &TimedFrame) {
        self.frames += 1;
        self.first_rx_ns.get_or_insert(tf.t_ns);
        let id = tf.frame.id();
        if let Some(row) = self.rows.iter_mut().find(|r| r.spec.id == id) {
            row.record(tf);
        } else if let Some(u) = self.unknown.iter_mut().find(|u| u.id == id) {
            u.frames += 1;
            u.last = tf.frame;
            u.last_rx_ns = tf.t_ns;
        } else if self.unknown.len() < MAX_UNKNOWN_IDS {
            self.unknown.push(UnknownRow { id, frames: 1, last: tf.frame, last_rx_ns: tf.t_ns });
            self.unknown.sort_by_key(|u| u.id.raw());
        } else {
            self.unknown_overflow += 1;
        }
    }

    /// Takes a receive error of the bus (`dropped` frames lost to a full queue, if known).
    pub fn bus_error(&mut self, text: String, dropped: u64) {
        self.bus_errors += 1;
        self.rx_dropped += dropped;
        self.last_bus_error = Some(text);
    }

    /// The DBC messages' rows, in identifier order.
    pub fn rows(&self) -> &[MessageRow] {
        &self.rows
    }

    /// A message's row by name.
    pub fn row(&self, name: &str) -> Option<&MessageRow> {
        self.rows.iter().find(|r| r.spec.name == name)
    }

    /// Identifiers not in the DBC, in order (at most [`MAX_UNKNOWN_IDS`]).
    pub fn unknown(&self) -> &[UnknownRow] {
        &self.unknown
    }

    /// Frames of further unknown identifiers, beyond [`MAX_UNKNOWN_IDS`].
    pub fn unknown_overflow(&self) -> u64 {
        self.unknown_overflow
    }

    /// Frames received in all.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Receive time of the first frame, ns.
    pub fn first_rx_ns(&self) -> Option<u64> {
        self.first_rx_ns
    }

    /// Receive errors of the bus, frames they lost, and the last one's text.
    pub fn bus_errors(&self) -> (u64, u64, Option<&str>) {
        (self.bus_errors, self.rx_dropped, self.last_bus_error.as_deref())
    }
}

/// An E2E verdict in a few words.
pub fn e2e_text(s: E2eStatus) -> String {
    match s {
        E2eStatus::Ok => "ok".into(),
        E2eStatus::Lost { missing } => format!("lost {missing}"),
        E2eStatus::Late { gap_ns } => format!("late {} ms", gap_ns / 1_000_000),
        E2eStatus::Repeated => "repeated".into(),
        E2eStatus::OutOfOrder => "out of order".into(),
        E2eStatus::CrcMismatch => "CRC mismatch".into(),
        E2eStatus::WrongLength { got } => format!("length {got}"),
        E2eStatus::UnexpectedId(id) => format!("ID {id}"),
    }
}

fn decode_text(e: &DecodeError) -> String {
    match e {
        // The message is the row: its name need not be repeated.
        DecodeError::WrongLength { got, expected, .. } => format!("length {got}, DBC {expected}"),
        DecodeError::OutOfRange { signal, raw, meaning, .. } => match meaning {
            Some(m) => format!("{signal} = {raw} ({m})"),
            None => format!("{signal} = {raw} out of range"),
        },
        other => other.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dbc::e2e::E2eTx;

    fn spec(name: &str) -> &'static MessageSpec {
        dbc::message_by_name(name).unwrap()
    }

    /// A protected frame of `name` with its signals at mid-range, counter `counter`.
    fn frame(name: &str, counter: u8) -> CanFrame {
        let s = spec(name);
        let values: Vec<f64> = s.signals.iter().map(|g| (g.min + g.max) / 2.0).collect();
        let mut f = codec::encode_physical(s, &values).unwrap();
        if let Some(layout) = s.e2e {
            dbc::e2e::protect(s, layout, &mut f, counter);
        }
        f
    }

    #[test]
    fn a_periodic_message_has_its_rate_and_no_error() {
        let mut t = BusTable::new();
        let mut tx = E2eTx::new(spec("SensorFront")).unwrap();
        for k in 0..2001u64 {
            let mut f = frame("SensorFront", 0);
            tx.protect(&mut f);
            t.record(&TimedFrame { t_ns: k * 1_000_000, frame: f });
        }
        let row = t.row("SensorFront").unwrap();
        assert_eq!(row.frames(), 2001);
        let rate = row.rate_hz(2_000_000_000).unwrap_or(f64::NAN);
        assert!((rate - 1000.0).abs() < 1e-9, "{rate}");
        assert_eq!(row.nominal_hz(), Some(1000.0));
        assert_eq!(row.last_e2e(), Some(E2eStatus::Ok));
        assert_eq!(row.e2e_counters().map(|c| (c.ok, c.lost)), Some((2001, 0)));
        assert!(row.last_error().is_none());
        // Silent for 2 windows: the rate says so.
        assert_eq!(row.rate_hz(2_000_000_000 + 2 * RATE_WINDOW_NS + 1), Some(0.0));
    }

    #[test]
    fn counter_gaps_crc_errors_and_bad_lengths_are_counted_and_named() {
        let mut t = BusTable::new();
        t.record(&TimedFrame { t_ns: 0, frame: frame("SensorRear", 0) });
        // Counters 1 and 2 never arrive.
        t.record(&TimedFrame { t_ns: 3_000_000, frame: frame("SensorRear", 3) });
        let mut bad = frame("SensorRear", 4);
        bad.data_mut()[5] ^= 0x10;
        t.record(&TimedFrame { t_ns: 4_000_000, frame: bad });
        let row = t.row("SensorRear").unwrap();
        let c = row.e2e_counters().copied().unwrap_or_default();
        assert_eq!((c.frames, c.lost, c.crc_mismatch), (3, 2, 1));
        assert_eq!(row.errors(), 2);
        assert_eq!(row.last_error().map(|e| (e.at_ns, e.text.as_str())), Some((4_000_000, "CRC mismatch")));

        let s = spec("RigStatus");
        let short = CanFrame::new(s.id, &[0u8; 3]).unwrap();
        t.record(&TimedFrame { t_ns: 5_000_000, frame: short });
        let row = t.row("RigStatus").unwrap();
        assert_eq!(row.last_e2e(), Some(E2eStatus::WrongLength { got: 3 }));
        // The decoder's verdict comes last: it is the one shown.
        assert_eq!(row.last_error().map(|e| e.text.as_str()), Some("length 3, DBC 8"));
        assert!(row.values().is_none(), "nothing decoded yet");
    }

    #[test]
    fn the_last_good_values_stay_after_a_bad_frame() {
        let mut t = BusTable::new();
        let good = frame("DamperCommand", 0);
        t.record(&TimedFrame { t_ns: 0, frame: good });
        let before = t.row("DamperCommand").and_then(|r| r.values()).map(<[f64]>::to_vec);
        let mut bad = good;
        bad.data_mut()[2] = 0xff;
        bad.data_mut()[3] = 0xff;
        t.record(&TimedFrame { t_ns: 1_000_000, frame: bad });
        let row = t.row("DamperCommand").unwrap();
        assert_eq!(row.values().map(<[f64]>::to_vec), before);
        assert!(row.last_error().is_some_and(|e| e.text.contains("out of range")), "{:?}", row.last_error());
    }

    #[test]
    fn unknown_identifiers_are_bounded() {
        let mut t = BusTable::new();
        for id in 0..(MAX_UNKNOWN_IDS as u16 + 10) {
            let cid = CanId::standard(0x700 + id).unwrap();
            let f = CanFrame::new(cid, &[1, 2]).unwrap();
            t.record(&TimedFrame { t_ns: 0, frame: f });
            t.record(&TimedFrame { t_ns: 1, frame: f });
        }
        assert_eq!(t.unknown().len(), MAX_UNKNOWN_IDS);
        assert_eq!(t.unknown()[0].frames, 2);
        assert_eq!(t.unknown_overflow(), 20);
        assert_eq!(t.frames(), 2 * (MAX_UNKNOWN_IDS as u64 + 10));
    }
}
