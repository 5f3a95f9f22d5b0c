//! Sensors as the DBC carries them: accelerometers (car body over each bogie, bogie frames),
//! the car-body roll-rate gyro, lateral and roll stroke transducers. Each has seeded white noise,
//! a bias, a second-order Butterworth anti-alias filter and saturation at the DBC range;
//! quantisation happens in the DBC codec when the frame is encoded.
//!
//! What each measures (the DBC comments say the same): body accelerometers the lateral
//! acceleration above the bogie centres in the car-body frame, so including g·θc; bogie
//! accelerometers likewise with the bogie roll; strokes the lateral damper stroke (body minus
//! bogie); roll stroke 2·b2·(θc − θt) at the front bogie.

/// The channels in SI and their frames: shared with the controller FMU, which puts its
/// inputs on the bus as this emulator puts its sensors.
pub use dbc::sensors::{CHANNELS, dbc_ranges, frames_of};
use dbc::{SensorFront, SensorRear};

use crate::biquad::Biquad;
use crate::model::dof;
use crate::plant::Plant;
use crate::vehicle::Sensors as SensorParams;

/// Gravity, m/s².
pub const G_MPS2: f64 = 9.80665;

/// Seeded Gaussian noise (xorshift + Box–Muller).
#[derive(Debug, Clone)]
struct Noise(u64);
impl Noise {
    fn gauss(&mut self) -> f64 {
        let mut u = || {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let (u1, u2) = (u(), u());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// The sensor set of one car.
#[derive(Debug, Clone)]
pub struct SensorModel {
    p: SensorParams,
    filters: [Biquad; 8],
    noise: Noise,
    b2: f64,
    /// Set a channel to "faulty": it then sends the DBC's SNA value (fault injection).
    pub faulty: [bool; 8],
    /// DBC range of each channel, looked up once (saturation limits of the sensors).
    range: [(f64, f64); 8],
}

impl SensorModel {
    /// Sensors for a plant sampled at `rate_hz`, seeded.
    pub fn new(p: &SensorParams, b2: f64, rate_hz: f64, seed: u64) -> Self {
        let fc = p.anti_alias_hz.min(0.45 * rate_hz);
        Self {
            range: dbc_ranges(),
            p: p.clone(),
            filters: [Biquad::low_pass(fc, rate_hz); 8],
            noise: Noise(seed.wrapping_add(p.seed_offset) | 1),
            b2,
            faulty: [false; 8],
        }
    }

    /// The true signals at the plant's current state, in channel order, before imperfections.
    pub fn truth(&self, plant: &Plant) -> [f64; 8] {
        use dof::*;
        let (q, qd, a) = (plant.q(), plant.qd(), plant.body_accelerations());
        let qdd = plant.qdd();
        let strokes = plant.damper_strokes();
        [
            a.front_mps2 + G_MPS2 * q[THETA_C],
            qdd[y_t(0)] + G_MPS2 * q[theta_t(0)],
            strokes[0].0,
            2.0 * self.b2 * (q[THETA_C] - q[theta_t(0)]),
            a.rear_mps2 + G_MPS2 * q[THETA_C],
            qdd[y_t(1)] + G_MPS2 * q[theta_t(1)],
            strokes[1].0,
            qd[THETA_C],
        ]
    }

    /// Measured values (filtered, biased, noisy), SI, in channel order.
    pub fn sample_si(&mut self, plant: &Plant) -> [f64; 8] {
        let t = self.truth(plant);
        let p = &self.p;
        let noise = [
            p.body_accel_noise_mps2,
            p.bogie_accel_noise_mps2,
            p.stroke_noise_m,
            p.stroke_noise_m,
            p.body_accel_noise_mps2,
            p.bogie_accel_noise_mps2,
            p.stroke_noise_m,
            p.roll_rate_noise_radps,
        ];
        let bias = [
            p.body_accel_bias_mps2,
            p.bogie_accel_bias_mps2,
            0.0,
            0.0,
            -p.body_accel_bias_mps2,
            -p.bogie_accel_bias_mps2,
            0.0,
            p.roll_rate_bias_radps,
        ];
        let mut out = [0.0; 8];
        for k in 0..8 {
            out[k] = self.filters[k].run(t[k]) + bias[k] + noise[k] * self.noise.gauss();
        }
        out
    }

    /// The two sensor frames' payloads (saturated at the DBC range; faulty channels SNA).
    pub fn frames(&mut self, plant: &Plant) -> (SensorFront, SensorRear, [bool; 8]) {
        let v = self.sample_si(plant);
        let (f, r) = frames_of(&v, &self.range);
        (f, r, self.faulty)
    }
}
