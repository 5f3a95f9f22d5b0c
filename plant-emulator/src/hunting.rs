//! Running stability: the instability criterion of the acceptance standards on a run, and the
//! nonlinear critical speed by the run-down method.
//!
//! - **Criteria** (EN 14363:2005 §5.5, from UIC 518): a signal band-pass filtered around the
//!   instability frequency f0 (f0 ± 2 Hz), its r.m.s. over a sliding 100 m of track, against a
//!   limit. The normal method uses the track-shift force ΣY of each wheelset, limit
//!   (10 + P0/3)/2 kN with P0 the static axle load in kN (half Prud'homme's limit); the
//!   simplified method the bogie-frame lateral acceleration, limit (12 − m_b/5)/2 m/s² with m_b
//!   the bogie mass in t (frame and wheelsets). Our f0 is the dominant frequency of the signal
//!   between 1 and 15 Hz. The limits are as the standard's literature quotes them; the
//!   standard's own text was not at hand to check.
//! - **Nonlinear critical speed** (run-down): start above it on perfect track with the wheelsets
//!   displaced near the flange, let the motion settle, and lower the speed in steps, each step
//!   starting from the state the last one ended in; the speed at which the limit cycle dies is
//!   the nonlinear critical speed (refined by bisection between the last hunting and the first
//!   decaying step). Below the linear critical speed and above the nonlinear one the vehicle is
//!   bistable: stable to small disturbances, hunting after a large one.

use rustfft::num_complex::Complex;

use crate::biquad::Biquad;
use crate::model::{N_DOF, dof};
use crate::plant::{LateralDampers, Plant, PlantConfig};
use crate::track::TrackKind;
use crate::vehicle::Vehicle;

/// One of the standard's instability criteria.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InstabilityCriterion {
    /// Instability frequency the band-pass is centred on, Hz.
    pub f0_hz: f64,
    /// Half width of the band, Hz (the standard's ±2 Hz).
    pub half_band_hz: f64,
    /// Sliding window, m of track (the standard's 100 m).
    pub window_m: f64,
    /// Limit of the sliding r.m.s., in the signal's unit.
    pub limit: f64,
}

/// What the criterion found on a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Assessment {
    /// Largest sliding r.m.s. of the filtered signal, in its unit.
    pub max_rms: f64,
    /// Where the largest one ends, s from the start of the signal.
    pub at_s: f64,
    /// The limit it is compared with.
    pub limit: f64,
    /// The band-pass centre, Hz.
    pub f0_hz: f64,
}

impl Assessment {
    /// Whether running is unstable by the criterion.
    pub fn unstable(&self) -> bool {
        self.max_rms > self.limit
    }
}

impl InstabilityCriterion {
    /// The simplified method on a bogie frame's lateral acceleration (m/s²), for a vehicle's
    /// bogie (frame plus its two wheelsets), centred on `f0_hz`.
    pub fn bogie_frame(v: &Vehicle, f0_hz: f64) -> Self {
        let bogie_t = (v.bogie.mass_kg + 2.0 * v.wheelset.mass_kg) / 1000.0;
        Self { f0_hz, half_band_hz: 2.0, window_m: 100.0, limit: (12.0 - bogie_t / 5.0) / 2.0 }
    }

    /// The normal method on a wheelset's track-shift force ΣY (N), centred on `f0_hz`.
    pub fn track_shift_force(v: &Vehicle, f0_hz: f64) -> Self {
        let p0_kn = v.wheel_rail.axle_load_n / 1000.0;
        Self { f0_hz, half_band_hz: 2.0, window_m: 100.0, limit: 1000.0 * (10.0 + p0_kn / 3.0) / 2.0 }
    }

    /// Applies the criterion to a signal sampled at `fs_hz` while running at `speed_m_per_s`. An empty or non-finite signal, or a window longer than the
    /// signal, gives `None`.
    pub fn assess(&self, signal: &[f64], fs_hz: f64, speed_m_per_s: f64) -> Option<Assessment> {
        if fs_hz.is_nan()
            || fs_hz <= 0.0
            || speed_m_per_s.is_nan()
            || speed_m_per_s <= 0.0
            || signal.iter().any(|a| !a.is_finite())
        {
            return None;
        }
        let window = ((self.window_m / speed_m_per_s) * fs_hz).round() as usize;
        if window == 0 || window > signal.len() {
            return None;
        }
        let lo = (self.f0_hz - self.half_band_hz).max(0.1);
        let hi = (self.f0_hz + self.half_band_hz).min(0.45 * fs_hz);
        // Two equal band-pass sections at the geometric centre: unity there, −3 dB at lo and hi
        // (each section's Q·x = √(√2 − 1) at the edges, x = f/fc − fc/f = (hi − lo)/fc).
        let fc = (lo * hi).sqrt();
        let q = (2f64.sqrt() - 1.0).sqrt() * fc / (hi - lo);
        let mut hp = Biquad::band_pass(fc, q, fs_hz);
        let mut lp = Biquad::band_pass(fc, q, fs_hz);
        let mut sum = 0.0;
        let mut sq = Vec::with_capacity(signal.len());
        let (mut best, mut at) = (0.0_f64, 0usize);
        for (k, &a) in signal.iter().enumerate() {
            let y = lp.run(hp.run(a));
            sq.push(y * y);
            sum += y * y;
            if k >= window {
                sum -= sq[k - window];
            }
            if k + 1 >= window {
                let r = (sum.max(0.0) / window as f64).sqrt();
                if r > best {
                    best = r;
                    at = k;
                }
            }
        }
        Some(Assessment { max_rms: best, at_s: (at + 1) as f64 / fs_hz, limit: self.limit, f0_hz: self.f0_hz })
    }
}

/// Collects, tick by tick, what the running-stability verdict needs from a plant.
#[derive(Debug, Clone, Default)]
pub struct StabilityRecorder {
    bogie_accel_mps2: [Vec<f64>; 2],
    track_shift_n: [Vec<f64>; 4],
    max_offset_m: f64,
    flange_ticks: usize,
    ticks: usize,
    /// Per tick: whether any wheelset was in flange contact.
    flange: Vec<bool>,
}

impl StabilityRecorder {
    /// Room for `ticks` samples.
    pub fn with_capacity(ticks: usize) -> Self {
        Self {
            bogie_accel_mps2: std::array::from_fn(|_| Vec::with_capacity(ticks)),
            track_shift_n: std::array::from_fn(|_| Vec::with_capacity(ticks)),
            flange: Vec::with_capacity(ticks),
            ..Self::default()
        }
    }

    /// Records the plant's present state (call after each step).
    pub fn record(&mut self, plant: &Plant) {
        let qdd = plant.qdd();
        let sample = crate::boundary::StabilitySample {
            bogie_accel_mps2: [qdd[dof::y_t(0)], qdd[dof::y_t(1)]],
            wheelsets: plant.wheelset_contact(),
        };
        self.record_sample(&sample, plant.config().vehicle.wheel_rail.flange_clearance_m);
    }

    /// Records one tick's bogie and wheelset motion; `flange_clearance_m` is the vehicle's.
    pub fn record_sample(&mut self, sample: &crate::boundary::StabilitySample, flange_clearance_m: f64) {
        for (b, &a) in self.bogie_accel_mps2.iter_mut().zip(&sample.bogie_accel_mps2) {
            b.push(a);
        }
        let wheelsets = &sample.wheelsets;
        for (j, w) in wheelsets.iter().enumerate() {
            self.track_shift_n[j].push(w.track_shift_n);
        }
        let off = wheelsets.iter().fold(0.0_f64, |m, w| m.max(w.offset_m.abs()));
        self.max_offset_m = if off.is_finite() { self.max_offset_m.max(off) } else { f64::INFINITY };
        let contact = off > flange_clearance_m;
        self.flange_ticks += usize::from(contact);
        self.flange.push(contact);
        self.ticks += 1;
    }

    /// The verdict over the samples after the first `skip` (start-up), at `fs_hz`.
    pub fn report(&self, v: &Vehicle, fs_hz: f64, skip: usize) -> StabilityReport {
        let speed = v.operation.speed_m_per_s;
        let assess = |x: &[f64], make: fn(&Vehicle, f64) -> InstabilityCriterion| {
            let x = &x[skip.min(x.len())..];
            let f0 = dominant_frequency_hz(x, fs_hz, 1.0, 15.0).unwrap_or(6.0);
            make(v, f0).assess(x, fs_hz, speed)
        };
        let bogie = std::array::from_fn(|i| assess(&self.bogie_accel_mps2[i], InstabilityCriterion::bogie_frame));
        let track_shift =
            std::array::from_fn(|j| assess(&self.track_shift_n[j], InstabilityCriterion::track_shift_force));
        let finite = self.max_offset_m.is_finite()
            && self.bogie_accel_mps2.iter().chain(&self.track_shift_n).all(|x| x.iter().all(|a| a.is_finite()));
        // Sustained flange contact: the largest share of any 100 m window in contact.
        let window = ((100.0 / speed) * fs_hz).round().max(1.0) as usize;
        let flange = &self.flange[skip.min(self.flange.len())..];
        let mut in_window = 0usize;
        let mut worst_window = 0usize;
        for k in 0..flange.len() {
            in_window += usize::from(flange[k]);
            if k >= window {
                in_window -= usize::from(flange[k - window]);
            }
            worst_window = worst_window.max(in_window);
        }
        StabilityReport {
            speed_m_per_s: speed,
            flange_window_fraction: if flange.len() >= window { worst_window as f64 / window as f64 } else { 0.0 },
            bogie,
            track_shift,
            max_offset_m: self.max_offset_m,
            clearance_m: v.wheel_rail.flange_clearance_m,
            flange_fraction: self.flange_ticks as f64 / self.ticks.max(1) as f64,
            finite,
        }
    }
}

/// Exit code of `plant-emulator passive-report` and `rig sim` when a run ended in unstable
/// running (the report is still written).
pub const EXIT_UNSTABLE: u8 = 3;

/// railrig's own hunting indicator beside the standard's criteria: a wheelset in flange contact
/// for at least half of a 100 m window — on the flange more than off it, a flange-to-flange limit
/// cycle rather than a transient (a single irregularity touches the rail for milliseconds). It
/// is a warning, not part of the verdict: a vehicle of low conicity hunts at 2–3 Hz, where even a
/// flange-to-flange motion stays below the standard's acceleration and force limits (set for
/// hunting at higher frequencies), so the indicator says what the standard does not; but on
/// rough track it also counts contact the track forces, which no standard calls instability
/// (docs/stability.md).
pub const SUSTAINED_FLANGE_CONTACT: f64 = 0.5;

/// The running-stability verdict of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct StabilityReport {
    /// Speed, m/s.
    pub speed_m_per_s: f64,
    /// Simplified method, per bogie (`None` where the run is shorter than the window).
    pub bogie: [Option<Assessment>; 2],
    /// Normal method, per wheelset.
    pub track_shift: [Option<Assessment>; 4],
    /// Largest wheelset displacement relative to the track, m (the limit cycle's amplitude when
    /// hunting).
    pub max_offset_m: f64,
    /// The flange clearance, m.
    pub clearance_m: f64,
    /// Share of the ticks with a wheelset in flange contact.
    pub flange_fraction: f64,
    /// The largest share of any 100 m window with a wheelset in flange contact.
    pub flange_window_fraction: f64,
    /// Whether every recorded value was finite.
    pub finite: bool,
}

/// The worst of a set of assessments (largest ratio to its limit) and its index.
fn worst(xs: &[Option<Assessment>]) -> Option<(usize, Assessment)> {
    xs.iter()
        .enumerate()
        .filter_map(|(i, a)| a.map(|a| (i, a)))
        .max_by(|x, y| (x.1.max_rms / x.1.limit).total_cmp(&(y.1.max_rms / y.1.limit)))
}

impl StabilityReport {
    /// Unstable running as EN 14363 defines it: either of its criteria exceeded anywhere, or a
    /// motion that became non-finite. Sustained flange contact is a warning
    /// ([`Self::flange_warning`]), not instability.
    pub fn unstable(&self) -> bool {
        !self.finite || self.en14363_exceeded()
    }

    /// Whether either of the standard's criteria is exceeded anywhere.
    pub fn en14363_exceeded(&self) -> bool {
        self.bogie.iter().chain(&self.track_shift).flatten().any(Assessment::unstable)
    }

    /// railrig's sustained-flange-contact indicator ([`SUSTAINED_FLANGE_CONTACT`]) reached.
    pub fn flange_warning(&self) -> bool {
        self.flange_window_fraction >= SUSTAINED_FLANGE_CONTACT
    }

    /// The worst ratio of sliding r.m.s. to limit over all criteria.
    pub fn worst_ratio(&self) -> f64 {
        self.bogie.iter().chain(&self.track_shift).flatten().map(|a| a.max_rms / a.limit).fold(0.0, f64::max)
    }

    /// The worst wheelset's track-shift force assessment (normal method) and its wheelset (0-based).
    pub fn worst_track_shift(&self) -> Option<(usize, Assessment)> {
        worst(&self.track_shift)
    }

    /// The worst bogie's frame-acceleration assessment (simplified method) and its bogie (0-based).
    pub fn worst_bogie(&self) -> Option<(usize, Assessment)> {
        worst(&self.bogie)
    }

    /// The one-word verdict: `stable`, `unstable` (EN 14363 exceeded) or `non-finite`.
    pub fn verdict(&self) -> &'static str {
        if !self.finite {
            "non-finite"
        } else if self.en14363_exceeded() {
            "unstable"
        } else {
            "stable"
        }
    }
}

impl std::fmt::Display for StabilityReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let kmh = self.speed_m_per_s * 3.6;
        if !self.finite {
            return write!(f, "running stability: the motion became non-finite at {kmh:.0} km/h: UNSTABLE");
        }
        let mark = |a: &Assessment| if a.unstable() { "EXCEEDED" } else { "within" };
        match (self.worst_track_shift(), self.worst_bogie()) {
            (Some((j, y)), Some((i, b))) => {
                writeln!(f, "running stability, EN 14363 (100 m sliding r.m.s. at f0 +- 2 Hz):")?;
                writeln!(
                    f,
                    "  track-shift force, wheelset {}: {:.1} kN at {:.2} Hz, limit {:.1} kN: {}",
                    j + 1,
                    y.max_rms / 1e3,
                    y.f0_hz,
                    y.limit / 1e3,
                    mark(&y)
                )?;
                writeln!(
                    f,
                    "  bogie {} frame lateral accel.: {:.2} m/s^2 at {:.2} Hz, limit {:.2} m/s^2: {}",
                    i + 1,
                    b.max_rms,
                    b.f0_hz,
                    b.limit,
                    mark(&b)
                )?;
                writeln!(
                    f,
                    "  verdict: {}",
                    if self.unstable() { format!("UNSTABLE RUNNING at {kmh:.0} km/h") } else { "stable".to_string() }
                )?;
            }
            _ => writeln!(f, "running stability: run shorter than the criteria's 100 m window (no verdict)")?,
        }
        write!(
            f,
            "flange contact (railrig's indicator, a warning): wheelsets max {:.2} mm from the track centre (clearance {:.1} mm), on the flange {:.1} % of the time, at most {:.1} % of a 100 m window (warning at {:.0} %): {}",
            self.max_offset_m * 1e3,
            self.clearance_m * 1e3,
            100.0 * self.flange_fraction,
            100.0 * self.flange_window_fraction,
            100.0 * SUSTAINED_FLANGE_CONTACT,
            if self.flange_warning() { "WARNING, sustained flange contact" } else { "ok" }
        )
    }
}

/// The frequency of the largest spectral line of `x` between `lo_hz` and `hi_hz` (mean removed,
/// Hann window); `None` for a signal too short or without energy in the band.
pub fn dominant_frequency_hz(x: &[f64], fs_hz: f64, lo_hz: f64, hi_hz: f64) -> Option<f64> {
    let n = x.len();
    if n < 16 || fs_hz.is_nan() || fs_hz <= 0.0 {
        return None;
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let mut buf: Vec<Complex<f64>> = x
        .iter()
        .enumerate()
        .map(|(k, &v)| {
            let w = 0.5 - 0.5 * (std::f64::consts::TAU * k as f64 / n as f64).cos();
            Complex::new((v - mean) * w, 0.0)
        })
        .collect();
    crate::fft::forward(n).process(&mut buf);
    let df = fs_hz / n as f64;
    let (mut best, mut f) = (0.0, None);
    for (k, c) in buf.iter().enumerate().take(n / 2) {
        let fk = k as f64 * df;
        if fk >= lo_hz && fk <= hi_hz && c.norm_sqr() > best {
            best = c.norm_sqr();
            f = Some(fk);
        }
    }
    f.filter(|_| best > 0.0 && best.is_finite())
}

/// One step of a run-down: the motion the vehicle settled on at one speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CyclePoint {
    /// Speed, m/s.
    pub speed_m_per_s: f64,
    /// Largest wheelset lateral displacement over the last second, m.
    pub amplitude_m: f64,
    /// The same over the second before, m (a decaying motion is smaller now).
    pub amplitude_before_m: f64,
    /// Frequency of the motion (leading wheelset, last 4 s), Hz; `None` when it decayed.
    pub frequency_hz: Option<f64>,
    /// Largest bogie-frame lateral acceleration over the last second, m/s².
    pub bogie_accel_mps2: f64,
}

impl CyclePoint {
    /// Whether the vehicle is still hunting: the wheelsets move by more than 0.1 mm, and not
    /// less than 90 % of what they moved the second before (a slowly decaying motion near the
    /// critical speed is not a limit cycle).
    pub fn hunting(&self) -> bool {
        self.amplitude_m > 1e-4 && self.amplitude_m >= 0.9 * self.amplitude_before_m
    }
}

/// A run-down: the points from the highest speed down, and the nonlinear critical speed.
#[derive(Debug, Clone, PartialEq)]
pub struct RunDown {
    /// Each step, highest speed first (bisection steps included, in the order run).
    pub points: Vec<CyclePoint>,
    /// The speed below which the limit cycle dies, m/s; `None` if it never formed at the top
    /// speed (the vehicle is stable there even after the large disturbance) or never died.
    pub critical_speed_m_per_s: Option<f64>,
    /// Whether the vehicle still hunted at the lowest speed tried.
    pub hunting_at_bottom: bool,
}

/// Settles the passive vehicle at `speed` on perfect track from `(q, qd)` for `seconds`.
fn settle(v: &Vehicle, speed: f64, q: &[f64], qd: &[f64], seconds: f64) -> (CyclePoint, Vec<f64>, Vec<f64>) {
    let mut veh = v.clone();
    veh.operation.speed_m_per_s = speed;
    let mut plant = Plant::new(PlantConfig::new(veh, TrackKind::Straight, 0, seconds, LateralDampers::Passive));
    plant.set_state(q, qd);
    let fs = plant.config().rate_hz;
    let n = (seconds * fs).round() as usize;
    // The last second for the amplitude, the last four for the frequency (0.25 Hz lines).
    let tail = (fs as usize).min(n);
    let ftail = (4 * fs as usize).min(n);
    let mut amp: f64 = 0.0;
    let mut before: f64 = 0.0;
    let mut acc: f64 = 0.0;
    let mut lead = Vec::with_capacity(ftail);
    for k in 0..n {
        plant.step();
        if k + ftail >= n {
            lead.push(plant.q()[dof::y_w(0)]);
        }
        if k + 2 * tail >= n && k + tail < n {
            let q = plant.q();
            for j in 0..4 {
                before = before.max(q[dof::y_w(j)].abs());
            }
        }
        if k + tail >= n {
            let q = plant.q();
            for j in 0..4 {
                amp = amp.max(q[dof::y_w(j)].abs());
            }
            for i in 0..2 {
                acc = acc.max(plant.qdd()[dof::y_t(i)].abs());
            }
        }
    }
    let finite = amp.is_finite();
    let amplitude_m = if finite { amp } else { f64::INFINITY };
    let point = CyclePoint {
        speed_m_per_s: speed,
        amplitude_m,
        amplitude_before_m: before,
        frequency_hz: if amplitude_m > 1e-4 && finite { dominant_frequency_hz(&lead, fs, 0.2, 30.0) } else { None },
        bogie_accel_mps2: acc,
    };
    (point, plant.q().to_vec(), plant.qd().to_vec())
}

/// The run-down from `hi` to `lo` (m/s) in steps of `step`, `settle_s` seconds per step, then
/// `bisections` halvings of the last interval. The start is every wheelset displaced by
/// `start_m` (e.g. near the flange clearance).
pub fn run_down(v: &Vehicle, hi: f64, lo: f64, step: f64, settle_s: f64, start_m: f64, bisections: u32) -> RunDown {
    let mut q = vec![0.0; N_DOF];
    let qd = vec![0.0; N_DOF];
    for j in 0..4 {
        q[dof::y_w(j)] = start_m;
    }
    let mut points = Vec::new();
    let (first, mut q, mut qd) = settle(v, hi, &q, &qd, settle_s);
    points.push(first);
    if !first.hunting() || !first.amplitude_m.is_finite() {
        return RunDown { points, critical_speed_m_per_s: None, hunting_at_bottom: first.hunting() };
    }
    let mut last_hunting = hi;
    let mut speed = hi - step;
    while speed >= lo - 1e-9 {
        let (p, q2, qd2) = settle(v, speed, &q, &qd, settle_s);
        points.push(p);
        if !p.hunting() {
            // Bisect between the last hunting speed (its end state) and this one.
            let (mut a, mut b) = (speed, last_hunting);
            for _ in 0..bisections {
                let m = 0.5 * (a + b);
                let (pm, qm, qdm) = settle(v, m, &q, &qd, settle_s);
                points.push(pm);
                if pm.hunting() {
                    b = m;
                    q = qm;
                    qd = qdm;
                } else {
                    a = m;
                }
            }
            return RunDown { points, critical_speed_m_per_s: Some(0.5 * (a + b)), hunting_at_bottom: false };
        }
        last_hunting = speed;
        q = q2;
        qd = qd2;
        speed -= step;
    }
    RunDown { points, critical_speed_m_per_s: None, hunting_at_bottom: true }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sine(f: f64, amp: f64, fs: f64, secs: f64) -> Vec<f64> {
        (0..(fs * secs) as usize).map(|k| amp * (std::f64::consts::TAU * f * k as f64 / fs).sin()).collect()
    }

    #[test]
    fn criterion_passes_a_sine_at_f0_and_rejects_one_far_outside_the_band() {
        let c = InstabilityCriterion { f0_hz: 6.0, half_band_hz: 2.0, window_m: 100.0, limit: 1.0 };
        // 100 m at 100 m/s = 1 s window; a 6 Hz sine of amplitude 2 has r.m.s. √2.
        let a = c.assess(&sine(6.0, 2.0, 1000.0, 5.0), 1000.0, 100.0).unwrap();
        assert!((a.max_rms - 2f64.sqrt()).abs() < 0.03, "{a:?}");
        assert!(a.unstable());
        // At the band edge f0 + 2 Hz: −3 dB.
        let e = c.assess(&sine(8.0, 2.0, 1000.0, 5.0), 1000.0, 100.0).unwrap();
        assert!((e.max_rms - 1.0).abs() < 0.03, "{e:?}");
        // 0.5 Hz car-body motion of the same size is not hunting: below 1 % through the band.
        let b = c.assess(&sine(0.5, 2.0, 1000.0, 20.0), 1000.0, 100.0).unwrap();
        assert!(b.max_rms < 0.03, "{b:?}");
        assert!(!b.unstable());
        // A burst of 2 s inside 10 s is found where it is.
        let mut x = vec![0.0; 10_000];
        x[4000..6000].copy_from_slice(&sine(6.0, 2.0, 1000.0, 2.0));
        let c = c.assess(&x, 1000.0, 100.0).unwrap();
        assert!(c.at_s > 4.9 && c.at_s < 6.1 && c.unstable(), "{c:?}");
        // Non-finite input, or a window longer than the signal: no verdict.
        assert!(InstabilityCriterion { window_m: 1e6, ..c_default() }.assess(&x, 1000.0, 100.0).is_none());
        x[5] = f64::NAN;
        assert!(c_default().assess(&x, 1000.0, 100.0).is_none());
    }

    fn c_default() -> InstabilityCriterion {
        InstabilityCriterion { f0_hz: 6.0, half_band_hz: 2.0, window_m: 100.0, limit: 1.0 }
    }

    #[test]
    fn dominant_frequency_finds_the_line() {
        let mut x = sine(5.5, 1.0, 1000.0, 4.0);
        for (k, v) in sine(1.0, 3.0, 1000.0, 4.0).iter().enumerate() {
            x[k] += v;
        }
        let f = dominant_frequency_hz(&x, 1000.0, 2.0, 15.0).unwrap();
        assert!((f - 5.5).abs() <= 0.25, "{f}");
    }
}
