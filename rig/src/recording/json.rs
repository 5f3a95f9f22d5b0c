//! The JSON of the two per-tick channels (`/rig/state`, `/plant/body`), written field by field
//! into a reused buffer with serde_json's own number formatters: byte for byte what
//! `serde_json::to_writer` writes (unit test below), without serde's per-key string escaping,
//! which with the float formatting was a tenth of a `rig sim` run's instructions (callgrind).

use serde_json::ser::{CompactFormatter, Formatter};

use super::mcapfile::PlantSample;
use crate::state::RigState;

/// One JSON object being written into a buffer.
struct Object<'a> {
    buf: &'a mut Vec<u8>,
    first: bool,
}

// Writing into a `Vec<u8>` cannot fail (it aborts on out-of-memory), so the formatters'
// `io::Result`s are dropped.
impl<'a> Object<'a> {
    fn begin(buf: &'a mut Vec<u8>) -> Self {
        buf.push(b'{');
        Self { buf, first: true }
    }

    /// `"key":`; keys are plain identifiers (nothing to escape).
    fn key(&mut self, key: &str) {
        debug_assert!(key.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_'));
        if !self.first {
            self.buf.push(b',');
        }
        self.first = false;
        self.buf.push(b'"');
        self.buf.extend_from_slice(key.as_bytes());
        self.buf.extend_from_slice(b"\":");
    }

    /// serde_json writes a non-finite number as `null`.
    fn number(buf: &mut Vec<u8>, v: f64) {
        if v.is_finite() {
            let _ = CompactFormatter.write_f64(buf, v);
        } else {
            buf.extend_from_slice(b"null");
        }
    }

    fn f64(&mut self, key: &str, v: f64) {
        self.key(key);
        Self::number(self.buf, v);
    }

    fn f64s(&mut self, key: &str, v: &[f64]) {
        self.key(key);
        self.buf.push(b'[');
        for (k, x) in v.iter().enumerate() {
            if k > 0 {
                self.buf.push(b',');
            }
            Self::number(self.buf, *x);
        }
        self.buf.push(b']');
    }

    fn u64(&mut self, key: &str, v: u64) {
        self.key(key);
        let _ = CompactFormatter.write_u64(self.buf, v);
    }

    fn bool(&mut self, key: &str, v: bool) {
        self.key(key);
        self.buf.extend_from_slice(if v { b"true" } else { b"false" });
    }

    fn end(self) {
        self.buf.push(b'}');
    }
}

/// Appends `s` as JSON, fields in the struct's order (as serde derives them).
pub fn state(s: &RigState, buf: &mut Vec<u8>) {
    let mut o = Object::begin(buf);
    o.u64("cycle", s.cycle);
    o.u64("t_sensor_ns", s.t_sensor_ns);
    o.u64("t_command_ns", s.t_command_ns);
    o.f64("body_accel_front_mps2", s.body_accel_front_mps2);
    o.f64("body_accel_rear_mps2", s.body_accel_rear_mps2);
    o.f64("bogie_accel_front_mps2", s.bogie_accel_front_mps2);
    o.f64("bogie_accel_rear_mps2", s.bogie_accel_rear_mps2);
    o.f64("lat_stroke_front_m", s.lat_stroke_front_m);
    o.f64("lat_stroke_rear_m", s.lat_stroke_rear_m);
    o.f64("roll_stroke_front_m", s.roll_stroke_front_m);
    o.f64("body_roll_rate_radps", s.body_roll_rate_radps);
    o.f64s("x_yaw", &s.x_yaw);
    o.f64s("x_lateral", &s.x_lateral);
    o.f64s("stroke_velocity_mps", &s.stroke_velocity_mps);
    o.f64s("force_demand_n", &s.force_demand_n);
    o.f64s("current_cmd_a", &s.current_cmd_a);
    o.f64s("force_cmd_n", &s.force_cmd_n);
    o.u64("latency_ns", s.latency_ns);
    o.u64("compute_ns", s.compute_ns);
    o.u64("overruns", s.overruns);
    o.u64("skipped_cycles", s.skipped_cycles);
    o.u64("e2e_errors", s.e2e_errors);
    o.u64("bus_lost_frames", s.bus_lost_frames);
    o.u64("failsafe_entries", s.failsafe_entries.into());
    o.u64("mode", s.mode.into());
    o.u64("controller_kind", s.controller_kind.into());
    o.u64("faults", s.faults.into());
    o.u64("version", s.version.into());
    o.u64("reserved", s.reserved.into());
    o.end();
}

/// Appends `p` as JSON.
pub fn plant(p: &PlantSample, buf: &mut Vec<u8>) {
    let mut o = Object::begin(buf);
    o.f64("lateral_mps2", p.lateral_mps2);
    o.f64("front_mps2", p.front_mps2);
    o.f64("rear_mps2", p.rear_mps2);
    o.f64("yaw_radps2", p.yaw_radps2);
    o.f64("roll_radps2", p.roll_radps2);
    o.f64("current_front_a", p.current_front_a);
    o.f64("current_rear_a", p.current_rear_a);
    o.bool("failsafe", p.failsafe);
    o.end();
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Values over many magnitudes and signs, with the special ones serde_json writes as null.
    fn values() -> impl FnMut() -> f64 {
        let mut seed = 0x2545_f491_4f6c_dd1d_u64;
        let mut k = 0u32;
        move || {
            k += 1;
            match k % 17 {
                3 => f64::NAN,
                5 => f64::INFINITY,
                7 => f64::NEG_INFINITY,
                11 => -0.0,
                13 => 0.0,
                _ => {
                    seed ^= seed << 13;
                    seed ^= seed >> 7;
                    seed ^= seed << 17;
                    let mantissa = (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                    mantissa * 10f64.powi((seed % 61) as i32 - 30)
                }
            }
        }
    }

    /// Every field, so a field added to the structs but not here fails the comparison.
    #[test]
    fn byte_identical_to_serde_json() {
        let mut v = values();
        let mut buf = Vec::new();
        for round in 0..500u64 {
            let s = RigState {
                cycle: round * 7919,
                t_sensor_ns: u64::MAX - round,
                t_command_ns: round << 40,
                body_accel_front_mps2: v(),
                body_accel_rear_mps2: v(),
                bogie_accel_front_mps2: v(),
                bogie_accel_rear_mps2: v(),
                lat_stroke_front_m: v(),
                lat_stroke_rear_m: v(),
                roll_stroke_front_m: v(),
                body_roll_rate_radps: v(),
                x_yaw: [v(), v()],
                x_lateral: [v(), v(), v(), v()],
                stroke_velocity_mps: [v(), v()],
                force_demand_n: [v(), v()],
                current_cmd_a: [v(), v()],
                force_cmd_n: [v(), v()],
                latency_ns: round * 3,
                compute_ns: round * 5,
                overruns: round,
                skipped_cycles: round / 3,
                e2e_errors: round / 5,
                bus_lost_frames: round / 7,
                failsafe_entries: u32::MAX - round as u32,
                mode: (round % 4) as u8,
                controller_kind: 255 - (round % 9) as u8,
                faults: u16::MAX - round as u16,
                version: crate::state::STATE_VERSION,
                reserved: round as u32,
            };
            buf.clear();
            state(&s, &mut buf);
            assert_eq!(String::from_utf8_lossy(&buf), serde_json::to_string(&s).unwrap());
            let p = PlantSample {
                lateral_mps2: v(),
                front_mps2: v(),
                rear_mps2: v(),
                yaw_radps2: v(),
                roll_radps2: v(),
                current_front_a: v(),
                current_rear_a: v(),
                failsafe: round % 2 == 0,
            };
            buf.clear();
            plant(&p, &mut buf);
            assert_eq!(String::from_utf8_lossy(&buf), serde_json::to_string(&p).unwrap());
        }
    }
}
