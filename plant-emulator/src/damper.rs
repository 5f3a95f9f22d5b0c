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
    /// The yield value of z, (A/(γ+β))^(1/n), m.
    z_yield: f64,
    /// The weight of y's error against z's in the error control: its force k0/α, α at the
    /// lowest current (where y weighs most).
    y_weight: f64,
    /// Tolerance of the ROS2 steps' error control, relative to z's yield value.
    tol: f64,
}

/// Tolerance of the ROS2 steps' error control, relative to z's yield value: the local error
/// of z (and of y, weighed by its force k0/α against z's) per step. 1e-3 makes the damper alone
/// five times closer to fine-step RK4 than the fixed step bound it replaced, in fewer steps;
/// 3e-3 and 1e-2 were measured too (docs/plant.md).
pub const ROS2_TOL: f64 = 1e-3;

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
        let z_yield = (p.a_coeff / (p.gamma_per_m2 + p.beta_per_m2)).powf(1.0 / p.n_exp);
        let alpha_min = p.alpha_a_n_per_m + p.alpha_b_n_per_m_a * p.min_current_a.max(0.0);
        let y_weight = p.k0_n_per_m / alpha_min.max(f64::MIN_POSITIVE);
        Self { p: p.clone(), z_yield, y_weight, tol: ROS2_TOL }
    }

    /// The same damper with another tolerance for the ROS2 error control (a positive number;
    /// for convergence studies).
    pub fn with_ros2_tolerance(mut self, tol: f64) -> Self {
        if tol.is_finite() && tol > 0.0 {
            self.tol = tol;
        }
        self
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
        match p.model {
            DamperModelKind::BoucWen => {
                let bw = self.bouc_wen(s.y, s.z, u, x, v);
                DamperRates { d: DamperState { y: bw.ydot, z: bw.zdot, i_eff: di }, force_n: bw.force_n }
            }
            DamperModelKind::Bingham => {
                let fc = p.bingham_fc_a_n + p.bingham_fc_b_n_per_a * u;
                // A smooth sign (tanh over 1 mm/s) keeps the integrator well-behaved at v = 0.
                let force = p.bingham_c0_ns_per_m * v + fc * (v / 1e-3).tanh();
                DamperRates { d: DamperState { y: 0.0, z: 0.0, i_eff: di }, force_n: force }
            }
        }
    }

    /// Spencer's equations at internal state (y, z), current u ≥ 0, stroke x, velocity v: the
    /// rates, the force, and the Jacobian of (ẏ, ż) in (y, z) (for the implicit update).
    /// Inlined, so a caller that drops the Jacobian (the second ROS2 stage) never computes it.
    #[inline(always)]
    fn bouc_wen(&self, y: f64, z: f64, u: f64, x: f64, v: f64) -> BoucWen {
        let p = &self.p;
        let sc = p.force_scale;
        let alpha = sc * (p.alpha_a_n_per_m + p.alpha_b_n_per_m_a * u);
        let c0 = sc * (p.c0a_ns_per_m + p.c0b_ns_per_m_a * u);
        let c1 = sc * (p.c1a_ns_per_m + p.c1b_ns_per_m_a * u);
        let (k0, k1) = (sc * p.k0_n_per_m, sc * p.k1_n_per_m);
        let d = c0 + c1;
        let ydot = (alpha * z + c0 * v + k0 * (x - y)) / d;
        let rel = v - ydot;
        // |z|^n and |z|^(n-1); n = 2 (the default vehicle's) without `pow`, which was a tenth of
        // the whole plant's instructions (callgrind).
        let az = z.abs();
        let (zn, zn1) = if p.n_exp == 2.0 { (az * az, az) } else { (az.powf(p.n_exp), az.powf(p.n_exp - 1.0)) };
        let (g, b, a) = (p.gamma_per_m2, p.beta_per_m2, p.a_coeff);
        let zdot = -g * rel.abs() * z * zn1 - b * rel * zn + a * rel;
        // ż = φ(rel, z) with rel = v − ẏ(y, z).
        let dphi_drel = -g * rel.signum() * z * zn1 - b * zn + a;
        let dphi_dz = -p.n_exp * zn1 * (g * rel.abs() + b * rel * z.signum());
        let jac = [[-k0 / d, alpha / d], [dphi_drel * k0 / d, dphi_dz - dphi_drel * alpha / d]];
        BoucWen { ydot, zdot, force_n: c1 * ydot + k1 * (x - p.x0_m), jac }
    }

    /// The effective coil current `t` after `i0`, the command held: the coil lag solved exactly.
    /// At t = 0 without its `exp`: e⁰ = 1, the same bits.
    fn coil_current(&self, i0: f64, i_cmd: f64, t: f64) -> f64 {
        let i = self.clamp_current(i_cmd);
        if t == 0.0 { i + (i0 - i) } else { i + (i0 - i) * (-self.p.coil_rate_per_s * t).exp() }
    }

    /// Advances a damper's state over `h` with the command held and the stroke and stroke
    /// velocity along `path`: the coil lag exactly, the Bouc–Wen (y, z) by ROS2 steps (Verwer
    /// et al., SIAM J. Sci. Comput. 20, 1999; second order, L-stable, a W-method so the
    /// Jacobian's lag within a step costs no order) with their step size controlled by the
    /// embedded first-order solution. ż's own rate reaches 1e4 1/s at ride stroke velocities,
    /// where an explicit step needs 0.1 ms; ROS2 is stable at any step, and the error control
    /// takes short steps only where z moves (from rest, through a reversal) and long ones on
    /// its yield plateau. `tau0` is the first step to try (the last call's suggestion).
    /// Returns the state, the number of ROS2 steps taken (accepted and rejected) and the step
    /// to try next.
    pub fn advance(
        &self,
        s: &DamperState,
        path: &StrokePath,
        i_cmd: f64,
        h: f64,
        tau0: f64,
    ) -> (DamperState, usize, f64) {
        let i_eff = self.coil_current(s.i_eff, i_cmd, h);
        if self.p.model != DamperModelKind::BoucWen {
            return (DamperState { y: s.y, z: s.z, i_eff }, 0, h);
        }
        const GAMMA: f64 = 1.0 + std::f64::consts::FRAC_1_SQRT_2;
        // The coil current at a step's end, from the exact coil lag; at h it is `i_eff`, already
        // taken (the same bits, one `exp` fewer a call).
        let current = |t: f64| if t == h { i_eff } else { self.coil_current(s.i_eff, i_cmd, t) }.max(0.0);
        let (mut y, mut z) = (s.y, s.z);
        let mut t = 0.0;
        let mut tau = if tau0.is_finite() && tau0 > 0.0 { tau0.min(h) } else { h };
        let tau_min = h / 256.0;
        let mut start = path.at(0.0);
        let mut ua = current(0.0);
        let mut steps = 0usize;
        while t < h {
            // The last step ends on h exactly (and a remainder below a millionth of the
            // shortest step is not a step of its own).
            let last = t + tau >= h - 1e-6 * tau_min;
            let tau_k = if last { h - t } else { tau };
            let t1 = if last { h } else { t + tau_k };
            let (xa, va) = start;
            let end = path.at(t1 / h);
            let ub = current(t1);
            let f1 = self.bouc_wen(y, z, ua, xa, va);
            let j = f1.jac;
            // W = I − γτJ and its inverse (2×2).
            let (w11, w12, w21, w22) = (
                1.0 - GAMMA * tau_k * j[0][0],
                -GAMMA * tau_k * j[0][1],
                -GAMMA * tau_k * j[1][0],
                1.0 - GAMMA * tau_k * j[1][1],
            );
            let det = w11 * w22 - w12 * w21;
            let solve = |r0: f64, r1: f64| ((w22 * r0 - w12 * r1) / det, (w11 * r1 - w21 * r0) / det);
            let k1 = solve(tau_k * f1.ydot, tau_k * f1.zdot);
            let f2 = self.bouc_wen(y + k1.0, z + k1.1, ub, end.0, end.1);
            let k2 = solve(tau_k * f2.ydot - 2.0 * k1.0, tau_k * f2.zdot - 2.0 * k1.1);
            steps += 1;
            // The embedded first-order solution is y + k1: the error estimate (k1 + k2)/2.
            let (ey, ez) = (0.5 * (k1.0 + k2.0), 0.5 * (k1.1 + k2.1));
            // Weighed as force: z at its yield value is the scale, y by its force's weight.
            let err = (ez.abs().max(self.y_weight * ey.abs())) / (self.tol * self.z_yield);
            // The shortest step is always taken, and after 512 trials every step is: the call
            // ends after at most 512 + 256 of them whatever the state (NaN included).
            let accept = err <= 1.0 || tau_k <= tau_min || steps >= 512;
            // Next step: the second-order rule's error grows as τ², within ×0.2 … ×4.
            let fac = if err > 0.0 { (0.9 / err.sqrt()).clamp(0.2, 4.0) } else { 4.0 };
            let fac = if fac.is_finite() { fac } else { 0.2 };
            if accept {
                y += 1.5 * k1.0 + 0.5 * k2.0;
                z += 1.5 * k1.1 + 0.5 * k2.1;
                t = t1;
                start = end;
                ua = ub;
                if !last || fac < 1.0 {
                    tau = tau_k * fac;
                }
            } else {
                tau = tau_k * fac;
            }
            tau = tau.clamp(tau_min, h);
        }
        (DamperState { y, z, i_eff }, steps, tau)
    }
}

/// A damper's stroke and stroke velocity over a step: the quadratic through their values at the
/// step's start, middle and end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StrokePath {
    /// Stroke at the start, middle and end, m.
    pub x: [f64; 3],
    /// Stroke velocity at the start, middle and end, m/s.
    pub v: [f64; 3],
}

impl StrokePath {
    /// The straight line from (x.0, v.0) to (x.1, v.1).
    pub fn linear(x: (f64, f64), v: (f64, f64)) -> Self {
        Self { x: [x.0, 0.5 * (x.0 + x.1), x.1], v: [v.0, 0.5 * (v.0 + v.1), v.1] }
    }

    /// Stroke and velocity at the fraction `r` ∈ [0, 1] of the step (Lagrange, nodes 0, ½, 1).
    pub fn at(&self, r: f64) -> (f64, f64) {
        let l = [2.0 * (r - 0.5) * (r - 1.0), -4.0 * r * (r - 1.0), 2.0 * r * (r - 0.5)];
        let x = l[0] * self.x[0] + l[1] * self.x[1] + l[2] * self.x[2];
        let v = l[0] * self.v[0] + l[1] * self.v[1] + l[2] * self.v[2];
        (x, v)
    }
}

/// Spencer's model at one point ([`Damper::bouc_wen`]).
struct BoucWen {
    ydot: f64,
    zdot: f64,
    force_n: f64,
    /// ∂(ẏ, ż)/∂(y, z), rows ẏ, ż.
    jac: [[f64; 2]; 2],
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::Vehicle;

    /// The error control ends every call, whatever the path: a NaN stroke, an absurd stroke
    /// velocity, a zero or a tiny step. It takes at most 512 + 256 steps and never hangs.
    #[test]
    fn advance_ends_on_any_input() {
        let d = Damper::new(&Vehicle::default_vehicle().mr_damper);
        let s = DamperState { y: 0.0, z: 0.0, i_eff: 1.0 };
        let cases = [
            (StrokePath::linear((0.0, f64::NAN), (0.0, f64::NAN)), 1e-3),
            (StrokePath::linear((0.0, 1e3), (1e6, -1e6)), 1e-3),
            (StrokePath::linear((0.0, 1e-3), (0.1, 0.1)), 0.0),
            (StrokePath::linear((0.0, 1e-3), (0.1, 0.1)), 1e-12),
            (StrokePath::linear((0.0, 1e-3), (f64::INFINITY, 0.1)), 1e-3),
        ];
        for (path, h) in cases {
            for tau0 in [f64::NAN, 0.0, -1.0, 1e-9, h, 1.0] {
                let (_, steps, tau) = d.advance(&s, &path, 2.0, h, tau0);
                assert!(steps <= 768, "{steps} steps for {path:?} over {h}");
                assert!(tau <= h, "next step {tau} over a period {h}");
            }
        }
        // At a constant 0.1 m/s, once z sits on its yield plateau, a period takes one or two
        // long steps; a reversal (to −0.1 m/s within the period) takes more.
        let mut st = DamperState { y: 0.0, z: 0.0, i_eff: 1.0 };
        let (mut x, mut tau) = (0.0, 1e-3);
        for _ in 0..50 {
            let (next, _, t) = d.advance(&st, &StrokePath::linear((x, x + 1e-4), (0.1, 0.1)), 1.0, 1e-3, tau);
            (st, tau, x) = (next, t, x + 1e-4);
        }
        let (_, on_plateau, _) = d.advance(&st, &StrokePath::linear((x, x + 1e-4), (0.1, 0.1)), 1.0, 1e-3, tau);
        let reversal = StrokePath { x: [x, x + 3.75e-5, x], v: [0.1, 0.0, -0.1] };
        let (_, at_reversal, _) = d.advance(&st, &reversal, 1.0, 1e-3, tau);
        println!("{on_plateau} steps on the plateau, {at_reversal} at a reversal");
        assert!(on_plateau <= 2, "{on_plateau} steps on the plateau");
        assert!(at_reversal > on_plateau, "{at_reversal} steps at a reversal, {on_plateau} on the plateau");
    }
}
