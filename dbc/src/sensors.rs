//! The eight sensor channels in SI, in the order the emulator samples them and the FMUs name
//! them, and the two sensor frames that carry them, saturated at the DBC range as a sensor
//! saturates at its full scale (what the bus cannot carry is not sent).

use crate::{SensorFront, SensorRear, TypedMessage};

/// Channel order: the DBC signal names of `SensorFront`, then `SensorRear`.
pub const CHANNELS: [&str; 8] = [
    "body_accel_front_mps2",
    "bogie_accel_front_mps2",
    "lat_stroke_front_m",
    "roll_stroke_front_m",
    "body_accel_rear_mps2",
    "bogie_accel_rear_mps2",
    "lat_stroke_rear_m",
    "body_roll_rate_radps",
];

/// The DBC range of each sensor channel, in channel order.
pub fn dbc_ranges() -> [(f64, f64); 8] {
    let mut range = [(f64::NEG_INFINITY, f64::INFINITY); 8];
    for (k, name) in CHANNELS.iter().enumerate() {
        let spec = if k < 4 { SensorFront::spec() } else { SensorRear::spec() };
        if let Some(sig) = spec.signal(name) {
            range[k] = (sig.min, sig.max);
        }
    }
    range
}

/// The sensor frames of channel values in SI (channel order), saturated at `range`.
pub fn frames_of(v: &[f64; 8], range: &[(f64, f64); 8]) -> (SensorFront, SensorRear) {
    let sat = |k: usize| v[k].clamp(range[k].0, range[k].1);
    (
        SensorFront {
            body_accel_front_mps2: sat(0),
            bogie_accel_front_mps2: sat(1),
            lat_stroke_front_m: sat(2),
            roll_stroke_front_m: sat(3),
        },
        SensorRear {
            body_accel_rear_mps2: sat(4),
            bogie_accel_rear_mps2: sat(5),
            lat_stroke_rear_m: sat(6),
            body_roll_rate_radps: sat(7),
        },
    )
}
