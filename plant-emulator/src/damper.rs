//! Magnetorheological dampers: Spencer's modified Bouc–Wen model and the Bingham model, with
//! current dependence, a first-order coil lag and current saturation; and the damper test bench
//! that characterises an emulated damper the way a test engineer would, so that the controller
//! calibrates its inverse model from measurements, never from the "true" plant.

use crate::vehicle::{DamperModelKind, MrDamper};

/// State of one damper: internal displacement y, evolutionary variable z, effective current.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DamperState {
    /// Bouc–Wen internal displacement, m.
    pub y: f64,
    /// Bouc–Wen evolutionary variable, m.
    pub z: f64,
    /// Effective coil current after the coil lag, A.
    pub i_eff: f64,
}

/// The damper model with its parameters in SI, forces scaled.
#[derive(Debug, Clone, PartialEq)]
pub struct Damper {
    p: MrDamper,
}

/// Derivatives of a damper's state, and its force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DamperRates {
    /// d/dt of the state.
    pub d: DamperState,
    /// Force resisting extension, N (positive when the stroke increases).
    pub force_n: f64,
}

impl Damper {
    /// A damper with the vehicle file's parameters.
    pub fn new(p: &MrDamper) -> Self {
        Self { p: p.clone() }
    }

    /// Parameters.
    pub fn params(&self) -> &MrDamper {
        &self.p
    }

    /// Saturates a commanded current to the driver's range.
    pub fn clamp_current(&self, i: f64) -> f64 {
        if i.is_nan() { self.p.failsafe_current_a } else { i.clamp(self.p.min_current_a, self.p.max_current_a) }
    }

    /// State derivative and force at stroke x, stroke velocity v, commanded current `i_cmd`.
    pub fn rates(&self, s: &DamperState, x: f64, v: f64, i_cmd: f64) -> DamperRates {
        let p = &self.p;
        let i = self.clamp_current(i_cmd);
        let di = -p.coil_rate_per_s * (s.i_eff - i);
        let u = s.i_eff.max(0.0);
        let sc = p.force_scale;
        match p.model {
            DamperModelKind::BoucWen => {
                let alpha = sc * (p.alpha_a_n_per_m + p.alpha_b_n_per_m_a * u);
                let c0 = sc * (p.c0a_ns_per_m + p.c0b_ns_per_m_a * u);
                let c1 = sc * (p.c1a_ns_per_m + p.c1b_ns_per_m_a * u);
                let (k0, k1) = (sc * p.k0_n_per_m, sc * p.k1_n_per_m);
                let ydot = (alpha * s.z + c0 * v + k0 * (x - s.y)) / (c0 + c1);
                let rel = v - ydot;
                // |z|^n and |z|^(n-1); n = 2 (the default vehicle's) without `pow`, which was a
                // tenth of the whole plant's instructions (callgrind).
                let az = s.z.abs();
                let (zn, zn1) = if p.n_exp == 2.0 { (az * az, az) } else { (az.powf(p.n_exp), az.powf(p.n_exp - 1.0)) };
                let zdot = -p.gamma_per_m2 * rel.abs() * s.z * zn1 - p.beta_per_m2 * rel * zn + p.a_coeff * rel;
                let force = c1 * ydot + k1 * (x - p.x0_m);
                DamperRates { d: DamperState { y: ydot, z: zdot, i_eff: di }, force_n: force }
            }
            DamperModelKind::Bingham => {
                let fc = p.bingham_fc_a_n + p.bingham_fc_b_n_per_a * u;
                // A smooth sign (tanh over 1 mm/s) keeps the integrator well-behaved at v = 0.
                let force = p.bingham_c0_ns_per_m * v + fc * (v / 1e-3).tanh();
                DamperRates { d: DamperState { y: 0.0, z: 0.0, i_eff: di }, force_n: force }
            }
        }
    }
}

/// One measured point of the damper test bench.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BenchPoint {
    /// Coil current, A.
    pub current_a: f64,
    /// Stroke velocity, m/s.
    pub velocity_mps: f64,
    /// Force, N (mean of the extension and compression branches at this velocity).
    pub force_n: f64,
}

/// Drives a damper with a sinusoidal stroke at constant current, as on a test bench, and records
/// the steady-state force over velocity; returns the loop as (velocity, force) samples of the
/// last period.
pub fn sine_loop(damper: &Damper, current_a: f64, amplitude_m: f64, freq_hz: f64, dt: f64) -> Vec<(f64, f64, f64)> {
    let w = std::f64::consts::TAU * freq_hz;
    let mut s = DamperState { i_eff: damper.clamp_current(current_a), ..Default::default() };
    let periods = 4;
    let steps = (periods as f64 / freq_hz / dt).round() as usize;
    let per = (1.0 / freq_hz / dt).round() as usize;
    let mut out = Vec::with_capacity(per);
    for k in 0..steps {
        let t = k as f64 * dt;
        // RK4 on the damper state with the stroke prescribed.
        let f = |st: &DamperState, tt: f64| {
            let (x, v) = (amplitude_m * (w * tt).sin(), amplitude_m * w * (w * tt).cos());
            damper.rates(st, x, v, current_a)
        };
        let k1 = f(&s, t);
        let s2 = add(&s, &k1.d, dt / 2.0);
        let k2 = f(&s2, t + dt / 2.0);
        let s3 = add(&s, &k2.d, dt / 2.0);
        let k3 = f(&s3, t + dt / 2.0);
        let s4 = add(&s, &k3.d, dt);
        let k4 = f(&s4, t + dt);
        s = DamperState {
            y: s.y + dt / 6.0 * (k1.d.y + 2.0 * k2.d.y + 2.0 * k3.d.y + k4.d.y),
            z: s.z + dt / 6.0 * (k1.d.z + 2.0 * k2.d.z + 2.0 * k3.d.z + k4.d.z),
            i_eff: s.i_eff + dt / 6.0 * (k1.d.i_eff + 2.0 * k2.d.i_eff + 2.0 * k3.d.i_eff + k4.d.i_eff),
        };
        if k >= steps - per {
            let tt = t + dt;
            let (x, v) = (amplitude_m * (w * tt).sin(), amplitude_m * w * (w * tt).cos());
            out.push((x, v, damper.rates(&s, x, v, current_a).force_n));
        }
    }
    out
}

fn add(s: &DamperState, d: &DamperState, h: f64) -> DamperState {
    DamperState { y: s.y + h * d.y, z: s.z + h * d.z, i_eff: s.i_eff + h * d.i_eff }
}

/// Energy dissipated over one loop, J (positive for a dissipative damper): ∮ F dx.
pub fn loop_energy(samples: &[(f64, f64, f64)]) -> f64 {
    let mut e = 0.0;
    for w in samples.windows(2) {
        let (x0, _, f0) = w[0];
        let (x1, _, f1) = w[1];
        e += 0.5 * (f0 + f1) * (x1 - x0);
    }
    e
}

/// The characterisation a test engineer makes: for each current, sinusoidal strokes at several
/// velocity amplitudes; at each peak-velocity level the force is averaged over the extension and
/// compression branches (odd-symmetric table). Velocities are positive; the table is odd in v.
pub fn characterise(damper: &Damper, currents: &[f64], velocities: &[f64]) -> Vec<BenchPoint> {
    let freq = 1.5;
    let mut out = Vec::new();
    for &i in currents {
        for &vmax in velocities {
            let amp = vmax / (std::f64::consts::TAU * freq);
            let lp = sine_loop(damper, i, amp, freq, 1e-4);
            // Force at the velocity peaks (x = 0 crossings): mean of +vmax and −vmax branches.
            let (mut fp, mut fm) = (f64::NAN, f64::NAN);
            let (mut bp, mut bm) = (0.0f64, 0.0f64);
            for &(_, v, f) in &lp {
                if v > bp {
                    bp = v;
                    fp = f;
                }
                if v < bm {
                    bm = v;
                    fm = f;
                }
            }
            out.push(BenchPoint { current_a: i, velocity_mps: vmax, force_n: 0.5 * (fp - fm) });
        }
    }
    out
}

/// The bench table as CSV (`current_a,velocity_mps,force_n`), the format `rig` calibrates from.
pub fn table_csv(points: &[BenchPoint]) -> String {
    let mut s = String::from(
        "# railrig MR damper characterisation: force at peak stroke velocity, mean of both branches\ncurrent_a,velocity_mps,force_n\n",
    );
    for p in points {
        s.push_str(&format!("{:.4},{:.5},{:.3}\n", p.current_a, p.velocity_mps, p.force_n));
    }
    s
}
