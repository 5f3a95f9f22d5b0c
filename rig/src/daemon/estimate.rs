//! State estimation: the design models' states from the DBC's sensor set.
//!
//! The estimator is a set of complementary filters, one per state, each combining a sensor that
//! is right at low frequency with one that is right at high frequency (or a drift-removing
//! integrator where no absolute measurement exists). All filters are first order, discretised
//! exactly at the sample period, and allocation-free:
//!
//! | state | from |
//! |---|---|
//! | θ̇c | roll-rate gyro, bias removed by a slow high-pass (τ_b) |
//! | θc | low frequency: roll stroke / (2·b2) (relative to the front bogie, whose roll is small); high frequency: the integrated gyro; crossover τ_θ |
//! | ẏc | half-sum of the body accelerometers minus g·θc (they measure in the tilted body frame), integrated with drift removal (leaky integrator, τ_v) |
//! | ẏ_Yc | half-difference of the body accelerometers, integrated likewise |
//! | Δy_L | half-sum of the lateral strokes plus h2·θc (the strokes are measured at the damper, h2 below the CG) |
//! | Δy_Y | half-difference of the lateral strokes |
//! | stroke velocities | low frequency: differences of the strokes; high frequency: integrated body-minus-bogie acceleration; crossover τ_s |
//!
//! The accelerometer biases are removed by subtracting their slow running mean (τ_b) before
//! integrating. Tested against the plant emulator's true states (`tests/estimate.rs`).
//!
//! For a comfort-weighted law ([`EstimatorSettings::comfort`]) the estimator also runs the
//! design's comfort filter (`gains::weighting`, exact zero-order-hold discretisation at dt) on the
//! half-sum (lateral) and half-difference (yaw) accelerations it integrates: its states are part
//! of the law's augmented state.

/// Gravity, m/s².
pub const G_MPS2: f64 = 9.80665;

/// One sample of the sensors, SI, as decoded from SensorFront and SensorRear.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SensorSample {
    /// Body lateral acceleration above the front bogie, m/s².
    pub body_accel_front_mps2: f64,
    /// Body lateral acceleration above the rear bogie, m/s².
    pub body_accel_rear_mps2: f64,
    /// Lateral stroke at the front damper, m.
    pub lat_stroke_front_m: f64,
    /// Lateral stroke at the rear damper, m.
    pub lat_stroke_rear_m: f64,
    /// Roll stroke at the front bogie, m.
    pub roll_stroke_front_m: f64,
    /// Body roll rate, rad/s.
    pub body_roll_rate_radps: f64,
    /// Bogie frame lateral acceleration, front, m/s².
    pub bogie_accel_front_mps2: f64,
    /// Bogie frame lateral acceleration, rear, m/s².
    pub bogie_accel_rear_mps2: f64,
}

impl SensorSample {
    /// From the two decoded sensor frames.
    pub fn from_frames(f: &dbc::SensorFront, r: &dbc::SensorRear) -> Self {
        Self {
            body_accel_front_mps2: f.body_accel_front_mps2,
            body_accel_rear_mps2: r.body_accel_rear_mps2,
            lat_stroke_front_m: f.lat_stroke_front_m,
            lat_stroke_rear_m: r.lat_stroke_rear_m,
            roll_stroke_front_m: f.roll_stroke_front_m,
            body_roll_rate_radps: r.body_roll_rate_radps,
            bogie_accel_front_mps2: f.bogie_accel_front_mps2,
            bogie_accel_rear_mps2: r.bogie_accel_rear_mps2,
        }
    }
}

/// Estimator settings; defaults documented per field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorSettings {
    /// Sample period, s (1 ms).
    pub dt_s: f64,
    /// Drift time constant of the velocity integrators, s (3 s: a high-pass at 0.05 Hz, below
    /// the 0.5 Hz ride band).
    pub tau_velocity_s: f64,
    /// Crossover of the roll-angle complementary filter, s (1 s).
    pub tau_roll_s: f64,
    /// Time constant of the bias (running-mean) estimates, s (20 s).
    pub tau_bias_s: f64,
    /// Crossover of the stroke-velocity complementary filters, s (20 ms: below 8 Hz the
    /// differentiated stroke, above it the integrated body-minus-bogie acceleration).
    pub tau_stroke_s: f64,
    /// Half span of the air springs b2, m (for the roll stroke).
    pub b2_m: f64,
    /// Depth of the lateral damper below the car-body CG h2, m.
    pub h2_m: f64,
    /// Half the bogie centre distance l, m.
    pub l_m: f64,
    /// The comfort filter of a comfort-weighted law, if any.
    pub comfort: Option<gains::weighting::ComfortWeighting>,
}

impl EstimatorSettings {
    /// Defaults for a vehicle's geometry.
    pub fn new(b2_m: f64, h2_m: f64, l_m: f64) -> Self {
        Self {
            dt_s: 1e-3,
            tau_velocity_s: 3.0,
            tau_roll_s: 1.0,
            tau_bias_s: 20.0,
            tau_stroke_s: 0.02,
            b2_m,
            h2_m,
            l_m,
            comfort: None,
        }
    }
}

/// The estimates: x_Y = [ẏ_Yc, Δy_Y], x_L = [ẏc, Δy_L, θ̇c, θc], and the damper stroke
/// velocities the semi-active realisation needs.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Estimate {
    /// Yaw-model state.
    pub x_y: [f64; 2],
    /// Lateral/roll-model state.
    pub x_l: [f64; 4],
    /// Lateral damper stroke velocities (body minus bogie), front and rear, m/s.
    pub stroke_velocity_mps: [f64; 2],
    /// Comfort-filter states driven by the yaw (half-difference) acceleration (zero without a
    /// comfort filter; the first `n` of `MAX_COMFORT_STATES` are used).
    pub comfort_y: [f64; MAX_COMFORT_STATES],
    /// Comfort-filter states driven by the lateral (half-sum) acceleration.
    pub comfort_l: [f64; MAX_COMFORT_STATES],
}

/// The most states a comfort filter may have.
pub const MAX_COMFORT_STATES: usize = 4;

/// A comfort filter discretised at the sample period: x⁺ = Ad x + Bd a. Fixed size, `Copy`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscreteFilter {
    n: usize,
    ad: [[f64; MAX_COMFORT_STATES]; MAX_COMFORT_STATES],
    bd: [f64; MAX_COMFORT_STATES],
}

impl DiscreteFilter {
    /// The filter of a weighting at step `dt_s`; `None` if it has more than
    /// [`MAX_COMFORT_STATES`] states or the discretisation is not finite.
    pub fn new(w: gains::weighting::ComfortWeighting, dt_s: f64) -> Option<Self> {
        let f = w.filter();
        let n = f.n();
        if n > MAX_COMFORT_STATES || !(dt_s.is_finite() && dt_s > 0.0) {
            return None;
        }
        let (ad, bd) = f.discretise(dt_s);
        if ad.iter().chain(bd.iter()).any(|x| !x.is_finite()) {
            return None;
        }
        let mut out = Self { n, ad: [[0.0; MAX_COMFORT_STATES]; MAX_COMFORT_STATES], bd: [0.0; MAX_COMFORT_STATES] };
        for i in 0..n {
            out.bd[i] = bd[(i, 0)];
            for j in 0..n {
                out.ad[i][j] = ad[(i, j)];
            }
        }
        Some(out)
    }

    /// One step.
    fn step(&self, x: &mut [f64; MAX_COMFORT_STATES], input: f64) {
        let mut next = [0.0; MAX_COMFORT_STATES];
        for (i, v) in next.iter_mut().enumerate().take(self.n) {
            *v = self.ad[i].iter().zip(x.iter()).take(self.n).map(|(a, x)| a * x).sum::<f64>() + self.bd[i] * input;
        }
        *x = next;
    }
}

/// The estimator's memory. `Copy`, fixed size: safe for the control loop.
#[derive(Debug, Clone, Copy)]
pub struct Estimator {
    s: EstimatorSettings,
    /// Discrete pole of each filter: e^{−dt/τ}.
    k_v: f64,
    k_th: f64,
    k_b: f64,
    k_s: f64,
    last_stroke: [f64; 2],
    stroke_velocity: [f64; 2],
    bias_sum: f64,
    bias_diff: f64,
    bias_gyro: f64,
    v_sum: f64,
    v_diff: f64,
    theta: f64,
    samples: u64,
    comfort: Option<DiscreteFilter>,
    comfort_y: [f64; MAX_COMFORT_STATES],
    comfort_l: [f64; MAX_COMFORT_STATES],
}

impl Estimator {
    /// A fresh estimator.
    pub fn new(s: EstimatorSettings) -> Self {
        Self::fresh(s, s.comfort.and_then(|w| DiscreteFilter::new(w, s.dt_s)))
    }

    /// A fresh estimator with an already discretised comfort filter (no allocation: `reset`
    /// runs in the control loop).
    fn fresh(s: EstimatorSettings, comfort: Option<DiscreteFilter>) -> Self {
        let k = |tau: f64| (-s.dt_s / tau).exp();
        Self {
            k_v: k(s.tau_velocity_s),
            k_th: k(s.tau_roll_s),
            k_b: k(s.tau_bias_s),
            k_s: k(s.tau_stroke_s),
            last_stroke: [0.0; 2],
            stroke_velocity: [0.0; 2],
            s,
            bias_sum: 0.0,
            bias_diff: 0.0,
            bias_gyro: 0.0,
            v_sum: 0.0,
            v_diff: 0.0,
            theta: 0.0,
            samples: 0,
            comfort,
            comfort_y: [0.0; MAX_COMFORT_STATES],
            comfort_l: [0.0; MAX_COMFORT_STATES],
        }
    }

    /// Forgets everything (after a sensor outage).
    pub fn reset(&mut self) {
        *self = Self::fresh(self.s, self.comfort);
    }

    /// Whether the comfort filter the settings ask for runs.
    pub fn has_comfort_filter(&self) -> bool {
        self.comfort.is_some()
    }

    /// Samples processed since the last reset.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Processes one sample and returns the estimate.
    pub fn update(&mut self, m: &SensorSample) -> Estimate {
        let s = &self.s;
        let dt = s.dt_s;
        // Running means converge from the first sample instead of from zero.
        let kb = if self.samples == 0 { 0.0 } else { self.k_b };
        let kb_fast = kb.min(1.0 - 1.0 / (self.samples as f64 + 1.0));
        let gyro = m.body_roll_rate_radps;
        self.bias_gyro = kb_fast * self.bias_gyro + (1.0 - kb_fast) * gyro;
        let theta_dot = gyro - self.bias_gyro;
        // Roll angle: complementary filter, gyro above 1/τ, roll stroke below.
        let theta_lf = m.roll_stroke_front_m / (2.0 * s.b2_m);
        self.theta = if self.samples == 0 {
            theta_lf
        } else {
            self.k_th * (self.theta + theta_dot * dt) + (1.0 - self.k_th) * theta_lf
        };
        // Accelerations in the inertial frame: remove the gravity component of the tilted body.
        let a_sum = 0.5 * (m.body_accel_front_mps2 + m.body_accel_rear_mps2) - G_MPS2 * self.theta;
        let a_diff = 0.5 * (m.body_accel_front_mps2 - m.body_accel_rear_mps2);
        self.bias_sum = kb_fast * self.bias_sum + (1.0 - kb_fast) * a_sum;
        self.bias_diff = kb_fast * self.bias_diff + (1.0 - kb_fast) * a_diff;
        // Leaky integrators: v' = a − v/τ.
        self.v_sum = self.k_v * self.v_sum + (a_sum - self.bias_sum) * dt;
        self.v_diff = self.k_v * self.v_diff + (a_diff - self.bias_diff) * dt;
        if let Some(f) = &self.comfort {
            f.step(&mut self.comfort_l, a_sum - self.bias_sum);
            f.step(&mut self.comfort_y, a_diff - self.bias_diff);
        }
        // Stroke velocities: the differentiated stroke (right on average, noisy: 20 µm steps at
        // 1 kHz) below the crossover, the integrated body-minus-bogie acceleration above it.
        let strokes = [m.lat_stroke_front_m, m.lat_stroke_rear_m];
        let rel_accel = [
            m.body_accel_front_mps2 - m.bogie_accel_front_mps2 - G_MPS2 * self.theta,
            m.body_accel_rear_mps2 - m.bogie_accel_rear_mps2 - G_MPS2 * self.theta,
        ];
        for i in 0..2 {
            let raw = if self.samples == 0 { 0.0 } else { (strokes[i] - self.last_stroke[i]) / dt };
            self.stroke_velocity[i] = self.k_s * (self.stroke_velocity[i] + rel_accel[i] * dt) + (1.0 - self.k_s) * raw;
        }
        self.last_stroke = strokes;
        self.samples += 1;
        let dy_l = 0.5 * (m.lat_stroke_front_m + m.lat_stroke_rear_m) + s.h2_m * self.theta;
        let dy_y = 0.5 * (m.lat_stroke_front_m - m.lat_stroke_rear_m);
        Estimate {
            x_y: [self.v_diff, dy_y],
            x_l: [self.v_sum, dy_l, theta_dot, self.theta],
            stroke_velocity_mps: self.stroke_velocity,
            comfort_y: self.comfort_y,
            comfort_l: self.comfort_l,
        }
    }
}
