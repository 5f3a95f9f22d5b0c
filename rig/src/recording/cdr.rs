//! The two 1 kHz channels of a recording (`/rig/state`, `/plant/body`) as ROS 2 CDR: message
//! encoding `cdr`, schema encoding `ros2msg`, the schemas below. Foxglove decodes them natively,
//! and so does the official `mcap-ros2-support` decoder (the interop tests decode every message
//! with it and re-encode it byte for byte). JSON text was about a fifth of `rig sim`'s CPU time:
//! formatting the floats, and zstd on three times the bytes (docs/study.md).
//!
//! A message is the 4-byte encapsulation header (plain CDR, little-endian) and the struct's
//! fields in declaration order, each aligned to its own size from the end of the header, arrays
//! of fixed length without a count. `RigState` is `repr(C)` and padding-free, so its body is
//! its 264 bytes. Older files hold JSON on these channels (written before they became CDR); the
//! reader takes both.

use byteorder::{BigEndian, LittleEndian};
use serde::Serialize;
use serde::de::DeserializeOwned;

/// Encapsulation header of plain CDR, little-endian (RTPS `CDR_LE`): what we write.
const CDR_LE: [u8; 2] = [0x00, 0x01];
/// Big-endian plain CDR (`CDR_BE`): read, in case another tool wrote the file.
const CDR_BE: [u8; 2] = [0x00, 0x00];

/// Schema name of [`crate::daemon::state::RigState`] (ROS 2 `package/msg/Name`).
pub const STATE_SCHEMA_NAME: &str = "railrig/msg/RigState";
/// Schema name of [`super::mcapfile::PlantSample`].
pub const PLANT_SCHEMA_NAME: &str = "railrig/msg/PlantSample";

/// The ROS 2 message definition of [`crate::daemon::state::RigState`], fields in its order (a unit test
/// checks names, order and sizes against the struct; the interop tests decode with it).
pub const STATE_MSG: &str = "\
# One control cycle of the rig daemon, SI units (railrig rig/src/daemon/state.rs).
uint64 cycle
uint64 t_sensor_ns
uint64 t_command_ns
float64 body_accel_front_mps2
float64 body_accel_rear_mps2
float64 bogie_accel_front_mps2
float64 bogie_accel_rear_mps2
float64 lat_stroke_front_m
float64 lat_stroke_rear_m
float64 roll_stroke_front_m
float64 body_roll_rate_radps
float64[2] x_yaw
float64[4] x_lateral
float64[2] stroke_velocity_mps
float64[2] force_demand_n
float64[2] current_cmd_a
float64[2] force_cmd_n
uint64 latency_ns
uint64 compute_ns
uint64 overruns
uint64 skipped_cycles
uint64 e2e_errors
uint64 bus_lost_frames
uint32 failsafe_entries
uint8 mode
uint8 controller_kind
uint16 faults
uint32 version
uint32 reserved
";

/// The ROS 2 message definition of [`super::mcapfile::PlantSample`].
pub const PLANT_MSG: &str = "\
# The emulated car body's true motion in one tick (railrig rig sim), SI units.
float64 lateral_mps2
float64 front_mps2
float64 rear_mps2
float64 yaw_radps2
float64 roll_radps2
float64 current_front_a
float64 current_rear_a
bool failsafe
";

/// Appends one message (header, then `value`'s fields) to `buf`. Cannot fail for the
/// fixed-size structs written here; the error is cdr-encoding's, passed on.
pub fn encode(value: &impl Serialize, buf: &mut Vec<u8>) -> Result<(), cdr_encoding::Error> {
    buf.extend_from_slice(&[CDR_LE[0], CDR_LE[1], 0, 0]);
    cdr_encoding::to_writer::<_, LittleEndian, _>(&mut *buf, value)
}

/// One message back. Up to 3 bytes after the fields are allowed (ROS 2 writers pad a payload
/// to a multiple of 4 and say so in the header's options); more is an error, as is a header
/// that is not plain CDR.
pub fn decode<T: DeserializeOwned>(data: &[u8]) -> Result<T, String> {
    let (head, body) = data.split_at_checked(4).ok_or_else(|| format!("{} bytes: no CDR header", data.len()))?;
    let r = match [head[0], head[1]] {
        CDR_LE => cdr_encoding::from_bytes::<T, LittleEndian>(body),
        CDR_BE => cdr_encoding::from_bytes::<T, BigEndian>(body),
        other => return Err(format!("CDR header {other:02x?}: not plain CDR")),
    };
    let (value, used) = r.map_err(|e| format!("CDR: {e}"))?;
    let extra = body.len().saturating_sub(used);
    if extra > 3 {
        return Err(format!("CDR: {extra} bytes after the message's {used}"));
    }
    Ok(value)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::daemon::state::RigState;
    use crate::recording::mcapfile::PlantSample;

    /// (name, byte size of the field, alignment) of every field a definition lists, in order.
    fn fields(msg: &str) -> Vec<(String, usize, usize)> {
        msg.lines()
            .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
            .map(|l| {
                let (ty, name) = l.split_once(' ').unwrap_or_default();
                let (base, n) = match ty.split_once('[') {
                    Some((b, n)) => (b, n.trim_end_matches(']').parse::<usize>().unwrap_or(0)),
                    None => (ty, 1),
                };
                let size = match base {
                    "float64" | "uint64" | "int64" => 8,
                    "uint32" | "int32" | "float32" => 4,
                    "uint16" | "int16" => 2,
                    "uint8" | "int8" | "bool" | "byte" => 1,
                    other => panic!("type {other} not expected here"),
                };
                (name.to_string(), size * n, size)
            })
            .collect()
    }

    /// The field names in declaration order, as serde sees them (serde_json writes a struct's
    /// fields in order).
    fn serde_names(json: &str) -> Vec<String> {
        json.split('"').skip(1).step_by(2).map(str::to_string).collect()
    }

    /// Length of a body laid out as the definition says, every field aligned to its size.
    fn laid_out(f: &[(String, usize, usize)]) -> usize {
        f.iter().fold(0, |at, (_, size, align)| at.next_multiple_of(*align) + size)
    }

    #[test]
    fn definitions_match_the_structs() {
        let s = fields(STATE_MSG);
        let names: Vec<String> = s.iter().map(|f| f.0.clone()).collect();
        assert_eq!(names, serde_names(&serde_json::to_string(&RigState::default()).unwrap_or_default()));
        // The body is the repr(C) struct's bytes: same length, and no padding either side.
        assert_eq!(laid_out(&s), std::mem::size_of::<RigState>());
        assert_eq!(s.iter().map(|f| f.1).sum::<usize>(), 264);
        let mut buf = Vec::new();
        encode(&RigState::default(), &mut buf).unwrap_or_default();
        assert_eq!(buf.len(), 4 + 264);

        let p = fields(PLANT_MSG);
        let names: Vec<String> = p.iter().map(|f| f.0.clone()).collect();
        assert_eq!(names, serde_names(&serde_json::to_string(&PlantSample::default()).unwrap_or_default()));
        buf.clear();
        encode(&PlantSample::default(), &mut buf).unwrap_or_default();
        assert_eq!(buf.len(), 4 + laid_out(&p));
    }

    /// Every field set to a different value survives the trip, bit for bit; the bytes sit
    /// where the definition puts them.
    #[test]
    fn messages_round_trip_at_their_offsets() {
        let mut s = RigState { cycle: 0x0102_0304_0506_0708, t_sensor_ns: 2, t_command_ns: 3, ..Default::default() };
        s.body_accel_front_mps2 = -1.25e-3;
        s.body_roll_rate_radps = f64::MIN_POSITIVE;
        s.bogie_accel_rear_mps2 = f64::from_bits(0x7ff8_0000_dead_beef); // a NaN with a payload
        s.x_lateral = [1.0, -2.0, 3.5, 4.0e300];
        s.force_cmd_n = [-0.0, 7.0];
        s.bus_lost_frames = u64::MAX;
        s.failsafe_entries = 0xdead_beef;
        s.mode = 3;
        s.controller_kind = 4;
        s.faults = 0xa55a;
        s.version = 9;
        s.reserved = 0;
        let mut buf = Vec::new();
        encode(&s, &mut buf).unwrap_or_default();
        assert_eq!(&buf[..4], &[0, 1, 0, 0]);
        assert_eq!(&buf[4..12], &0x0102_0304_0506_0708u64.to_le_bytes());
        // x_lateral[3]: after 3 u64, 8 f64, x_yaw's 2 and x_lateral's first 3.
        let at = 4 + 8 * (3 + 8 + 2 + 3);
        assert_eq!(&buf[at..at + 8], &4.0e300f64.to_le_bytes());
        // faults: the u16 after failsafe_entries (u32), mode and controller_kind.
        let at = 4 + 8 * 31 + 4 + 2;
        assert_eq!(&buf[at..at + 2], &0xa55au16.to_le_bytes());
        let back: RigState = decode(&buf).unwrap_or_default();
        // NaN != NaN: compare that field's bits, then the rest with it set equal.
        assert_eq!(back.bogie_accel_rear_mps2.to_bits(), 0x7ff8_0000_dead_beef);
        assert_eq!(RigState { bogie_accel_rear_mps2: 0.0, ..back }, RigState { bogie_accel_rear_mps2: 0.0, ..s });
        assert!(back.force_cmd_n[0].is_sign_negative());

        let p = PlantSample {
            lateral_mps2: 0.3,
            roll_radps2: -4.0,
            current_rear_a: 1.5,
            failsafe: true,
            ..Default::default()
        };
        buf.clear();
        encode(&p, &mut buf).unwrap_or_default();
        assert_eq!(decode::<PlantSample>(&buf), Ok(p));
    }

    /// Bad messages are errors, not panics or garbage: short, a foreign header, too long, a
    /// bool byte that is neither 0 nor 1.
    #[test]
    fn bad_messages_are_refused() {
        let mut buf = Vec::new();
        encode(&PlantSample::default(), &mut buf).unwrap_or_default();
        assert!(decode::<PlantSample>(&buf[..3]).unwrap_err().contains("no CDR header"));
        assert!(decode::<PlantSample>(&buf[..20]).is_err());
        let mut pl = buf.clone();
        pl[1] = 0x03; // PL_CDR_LE: a parameter list, not plain CDR
        assert!(decode::<PlantSample>(&pl).unwrap_err().contains("not plain CDR"));
        let mut padded = buf.clone();
        padded.extend_from_slice(&[0, 0, 0]);
        assert!(decode::<PlantSample>(&padded).is_ok());
        padded.push(0);
        assert!(decode::<PlantSample>(&padded).unwrap_err().contains("bytes after"));
        assert!(decode::<RigState>(&buf).is_err(), "a PlantSample is too short for a RigState");
        let mut bad_bool = buf.clone();
        bad_bool[4 + 7 * 8] = 2;
        assert!(decode::<PlantSample>(&bad_bool).is_err());
    }
}
