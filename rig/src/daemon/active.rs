//! Active realisation: a desired force on the car body becomes an actuator force command, and
//! the supervision rule that stops a loop running away.
//!
//! The actuator acts in parallel with the passive lateral damper, which stays in the car: the
//! actuator's share of a desired force f is f − (−C2y·v) = f + C2y·v (v the stroke velocity).
//! For the H∞ laws, whose desired force is −C2y·v + u with the same C2y, that is exactly u: the
//! paper's control force. No dissipative clipping: an actuator may inject energy, which is why
//! an unstable gain can run away here (and never with an MR damper) and why [`Divergence`]
//! watches for it.

/// Limits of the force command, from the config (within the DBC's `ActuatorCommand` range).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceLimits {
    /// Largest |force| commanded, N.
    pub max_n: f64,
    /// Largest change of the command per cycle, N.
    pub max_step_n: f64,
}

/// One actuator's command path: range, rate, and whether the last command was limited.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceRealiser {
    limits: ForceLimits,
    /// C2y of the passive damper beside the actuator, N·s/m.
    passive_damping_ns_per_m: f64,
    last_n: f64,
    saturated: bool,
}

impl ForceRealiser {
    /// Starts at zero force.
    pub fn new(limits: ForceLimits, passive_damping_ns_per_m: f64) -> Self {
        Self { limits, passive_damping_ns_per_m, last_n: 0.0, saturated: false }
    }

    /// The last command, N.
    pub fn last_n(&self) -> f64 {
        self.last_n
    }

    /// Whether the range limit held the last command back (the law asked for more).
    pub fn saturated(&self) -> bool {
        self.saturated
    }

    /// Holds a fixed command (zero force in passive, start-up and fail-safe), rate limit bypassed.
    pub fn hold(&mut self, force_n: f64) {
        self.last_n = force_n;
        self.saturated = false;
    }

    /// The command realising a desired force on the car body, given the stroke velocity.
    pub fn realise(&mut self, force_on_body_n: f64, stroke_velocity_mps: f64) -> f64 {
        self.command(force_on_body_n + self.passive_damping_ns_per_m * stroke_velocity_mps)
    }

    /// The actuator's own force, through the range and rate limits. A non-finite target is
    /// refused upstream (a gain fault); here it holds the last command.
    pub fn command(&mut self, target_n: f64) -> f64 {
        if !target_n.is_finite() {
            return self.last_n;
        }
        let l = self.limits;
        let ranged = target_n.clamp(-l.max_n, l.max_n);
        self.saturated = ranged != target_n;
        self.last_n = ranged.clamp(self.last_n - l.max_step_n, self.last_n + l.max_step_n);
        self.last_n
    }
}

/// The divergence rule's settings (config `[actuator]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DivergenceSettings {
    /// Cycles per window.
    pub window_cycles: u32,
    /// Consecutive suspicious windows that make a divergence.
    pub windows: u32,
}

/// A loop running away: the command at its limit in at least a quarter of a window's cycles
/// while the estimated state did not come back (its largest normalised value in the window at
/// least [`Divergence::NOT_DECAYING`] of the previous window's), `windows` windows in a row.
/// A window should span half a period of the slowest car-body mode (~1 Hz: 500 cycles at
/// 1 kHz), so that an oscillation growing at the limit saturates in every window. Caught within
/// `(windows + 1) × window_cycles` cycles of the first window with that much saturation.
/// Allocation-free.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Divergence {
    s: DivergenceSettings,
    in_window: u32,
    saturated: u32,
    peak: f64,
    previous_peak: f64,
    strikes: u32,
}

impl Divergence {
    /// A window's peak state at least this fraction of the previous one's counts as not decaying.
    pub const NOT_DECAYING: f64 = 0.9;
    /// Saturated in at least this fraction of a window's cycles counts as held at the limit.
    pub const SATURATED_FRACTION: f64 = 0.25;

    /// A monitor with nothing seen.
    pub fn new(s: DivergenceSettings) -> Self {
        Self { s, in_window: 0, saturated: 0, peak: 0.0, previous_peak: f64::INFINITY, strikes: 0 }
    }

    /// Starts afresh (after fail-safe, when the law is not acting).
    pub fn reset(&mut self) {
        *self = Self::new(self.s);
    }

    /// Feeds one active cycle: whether a command was saturated, and the state's size normalised
    /// by the supervision bounds (1 = at a bound). Returns true when the loop diverges.
    pub fn update(&mut self, saturated: bool, state_size: f64) -> bool {
        self.in_window += 1;
        self.saturated += u32::from(saturated);
        self.peak = self.peak.max(state_size);
        if self.in_window < self.s.window_cycles {
            return false;
        }
        // The first window has no predecessor (previous_peak infinite): it is not judged.
        let held = f64::from(self.saturated) >= Self::SATURATED_FRACTION * f64::from(self.s.window_cycles);
        let suspicious = held && self.peak >= Self::NOT_DECAYING * self.previous_peak;
        self.strikes = if suspicious { self.strikes + 1 } else { 0 };
        self.previous_peak = self.peak;
        self.in_window = 0;
        self.saturated = 0;
        self.peak = 0.0;
        self.strikes >= self.s.windows
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIMITS: ForceLimits = ForceLimits { max_n: 10_000.0, max_step_n: 200.0 };

    #[test]
    fn the_actuator_supplies_what_the_passive_damper_does_not() {
        let mut r = ForceRealiser::new(LIMITS, 26_000.0);
        // Desired −C2y·v + u with v = 0.01 m/s and u = 150 N: the actuator makes u.
        assert_eq!(r.realise(-260.0 + 150.0, 0.01), 150.0);
        assert!(!r.saturated());
        // Rate: at most 200 N per cycle; range: ±10 kN, saturation reported.
        assert_eq!(r.command(5000.0), 350.0);
        r.hold(9900.0);
        assert_eq!(r.command(20_000.0), 10_000.0);
        assert!(r.saturated());
        assert_eq!(r.command(f64::NAN), 10_000.0);
        r.hold(0.0);
        assert_eq!((r.last_n(), r.saturated()), (0.0, false));
    }

    #[test]
    fn divergence_needs_saturation_and_a_state_that_does_not_come_back() {
        let s = DivergenceSettings { window_cycles: 10, windows: 2 };
        // Saturated all the time, state growing: caught at the end of the third window (the
        // first is not judged).
        let mut d = Divergence::new(s);
        let caught = (0..100).position(|k| d.update(true, 0.01 * f64::from(k))).unwrap();
        assert_eq!(caught, 29);
        // Saturated but the state decays (a large bump being brought back): never.
        let mut d = Divergence::new(s);
        assert!((0..1000).all(|k| !d.update(true, 0.5 * 0.97f64.powi(k))));
        // Growing but never saturated (the limit is not reached): never.
        let mut d = Divergence::new(s);
        assert!((0..1000).all(|k| !d.update(false, 0.001 * f64::from(k))));
        // Saturated in fewer than a quarter of the cycles: never; in a third: caught.
        let mut d = Divergence::new(s);
        assert!((0..1000).all(|k| !d.update(k % 5 == 0, 0.001 * f64::from(k))));
        let mut d = Divergence::new(s);
        assert!((0..1000).any(|k| d.update(k % 3 == 0, 0.001 * f64::from(k))));
        // A steady limit cycle at the limit (not decaying): caught.
        let mut d = Divergence::new(s);
        assert!((0..100).any(|k| d.update(true, 0.3 + 0.01 * f64::from(k % 7))));
    }
}
