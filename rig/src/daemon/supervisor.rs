//! Supervision: the mode machine of the daemon, in the spirit of ros2_control's lifecycle.
//!
//! ```text
//!  Startup ──first clean cycle──▶ Passive ──warmup_cycles clean──▶ Active
//!     │                              │                               │
//!     └──────────── any trigger ─────┴──────────────┬────────────────┘
//!                                                   ▼
//!                      FailSafe ──recovery_cycles clean in a row──▶ Active (Passive for the passive law)
//! ```
//!
//! Triggers, and how many cycles each takes to reach fail-safe:
//! - immediate (the cycle they are seen): sensor timeout (a stream silent for
//!   `sensor_timeout_cycles` periods), estimator divergence, a non-finite or implausible demand
//!   (gain problem), a running-away active loop ([`crate::daemon::active::Divergence`]), shutdown;
//! - debounced: `invalid_cycles_to_failsafe` invalid cycles in a row (a frame failing E2E, an
//!   implausible value, a missing frame, frames lost or refused by the bus; the last valid
//!   value is held meanwhile), or
//!   `invalid_per_100_to_failsafe` of the last 100 cycles invalid (intermittent faults);
//! - `overruns_per_100_to_failsafe` overruns within the last 100 cycles.
//!
//! A clean cycle has valid sensors and no fault (overruns count only against their budget).
//! Shutdown latches fail-safe.

use dbc::RigMode;

use super::config::Supervision;
use crate::daemon::state::fault;

/// What the cycle looked like to the supervisor.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CycleHealth {
    /// Both sensor frames arrived, passed E2E and were plausible.
    pub sensors_valid: bool,
    /// Fault bits seen this cycle ([`fault`]).
    pub faults: u16,
    /// The cycle missed its deadline.
    pub overrun: bool,
}

/// A mode change, for logs and counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Transition {
    /// Mode before.
    pub from: RigMode,
    /// Mode after.
    pub to: RigMode,
    /// Fault bits that caused it (0 for a recovery or start-up step).
    pub cause: u16,
}

const IMMEDIATE: u16 =
    fault::SENSOR_TIMEOUT | fault::ESTIMATOR | fault::GAIN | fault::SHUTDOWN | fault::DIVERGENCE | fault::COMMAND;

/// A 100-cycle window of flags in one u128 (allocation-free).
#[derive(Debug, Clone, Copy, Default)]
struct Window(u128);

impl Window {
    const MASK: u128 = (1u128 << 100) - 1;
    fn push(&mut self, bit: bool) {
        self.0 = ((self.0 << 1) | u128::from(bit)) & Self::MASK;
    }
    fn count(self) -> u32 {
        self.0.count_ones()
    }
}

/// The mode machine.
#[derive(Debug, Clone)]
pub struct Supervisor {
    s: Supervision,
    law_is_passive: bool,
    mode: RigMode,
    clean_run: u32,
    invalid_run: u32,
    invalid: Window,
    overruns: Window,
    failsafe_entries: u32,
    transitions: u64,
    latched: bool,
}

impl Supervisor {
    /// Starts in `Startup`.
    pub fn new(s: Supervision, law_is_passive: bool) -> Self {
        Self {
            s,
            law_is_passive,
            mode: RigMode::Startup,
            clean_run: 0,
            invalid_run: 0,
            invalid: Window::default(),
            overruns: Window::default(),
            failsafe_entries: 0,
            transitions: 0,
            latched: false,
        }
    }

    /// The current mode.
    pub fn mode(&self) -> RigMode {
        self.mode
    }

    /// Entries into fail-safe so far.
    pub fn failsafe_entries(&self) -> u32 {
        self.failsafe_entries
    }

    /// Mode changes so far.
    pub fn transitions(&self) -> u64 {
        self.transitions
    }

    /// True when the law may act this cycle.
    pub fn is_active(&self) -> bool {
        self.mode == RigMode::Active
    }

    /// Feeds one cycle; returns the fault bits that are part of the decision (the cycle's own
    /// plus any the windows raised) and the transition, if the mode changed.
    pub fn step(&mut self, h: CycleHealth) -> (u16, Option<Transition>) {
        let s = &self.s;
        let invalid = !h.sensors_valid;
        self.invalid.push(invalid);
        self.overruns.push(h.overrun);
        self.invalid_run = if invalid { self.invalid_run.saturating_add(1) } else { 0 };
        let mut trigger = h.faults & IMMEDIATE;
        if self.invalid_run >= s.invalid_cycles_to_failsafe || self.invalid.count() >= s.invalid_per_100_to_failsafe {
            trigger |= h.faults & (fault::E2E | fault::IMPLAUSIBLE | fault::BUS);
            if trigger == 0 {
                // Frames missing without an E2E or range fault (a stream skipped a cycle).
                trigger |= fault::SENSOR_TIMEOUT;
            }
        }
        if self.overruns.count() >= s.overruns_per_100_to_failsafe {
            trigger |= fault::OVERRUN;
        }
        let faults = h.faults | trigger;
        // Overruns have their own budget (the window above); a late cycle is still clean, or a
        // slow machine could never leave start-up.
        let clean = h.sensors_valid && h.faults == 0;
        self.clean_run = if clean { self.clean_run.saturating_add(1) } else { 0 };
        if h.faults & fault::SHUTDOWN != 0 {
            self.latched = true;
        }

        let from = self.mode;
        let to = if trigger != 0 || self.latched {
            RigMode::FailSafe
        } else {
            let settled = if self.law_is_passive { RigMode::Passive } else { RigMode::Active };
            match from {
                RigMode::Startup if clean => RigMode::Passive,
                RigMode::Passive if !self.law_is_passive && self.clean_run >= s.warmup_cycles.max(1) => RigMode::Active,
                RigMode::FailSafe if self.clean_run >= s.recovery_cycles => settled,
                m => m,
            }
        };
        if to == from {
            return (faults, None);
        }
        if to == RigMode::FailSafe {
            self.failsafe_entries = self.failsafe_entries.saturating_add(1);
        }
        if from == RigMode::FailSafe {
            // Recovered: the windows start afresh.
            self.invalid = Window::default();
            self.overruns = Window::default();
        }
        self.mode = to;
        self.transitions += 1;
        (faults, Some(Transition { from, to, cause: trigger }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn clean() -> CycleHealth {
        CycleHealth { sensors_valid: true, faults: 0, overrun: false }
    }

    #[test]
    fn start_warmup_active_failsafe_recovery() {
        let s = Supervision { warmup_cycles: 5, recovery_cycles: 4, ..Supervision::default() };
        let mut sup = Supervisor::new(s, false);
        assert_eq!(sup.step(clean()).1.map(|t| t.to), Some(RigMode::Passive));
        for _ in 0..3 {
            assert_eq!(sup.step(clean()).1, None);
        }
        assert_eq!(sup.step(clean()).1.map(|t| t.to), Some(RigMode::Active));
        // Two bad frames are held over; the third in a row trips fail-safe.
        let bad = CycleHealth { sensors_valid: false, faults: fault::E2E, overrun: false };
        assert_eq!(sup.step(bad).1, None);
        assert_eq!(sup.step(bad).1, None);
        let (f, t) = sup.step(bad);
        assert_eq!(t, Some(Transition { from: RigMode::Active, to: RigMode::FailSafe, cause: fault::E2E }));
        assert_eq!(f & fault::E2E, fault::E2E);
        for _ in 0..3 {
            assert_eq!(sup.step(clean()).1, None);
        }
        assert_eq!(sup.step(clean()).1.map(|t| t.to), Some(RigMode::Active));
        assert_eq!(sup.failsafe_entries(), 1);
    }

    #[test]
    fn immediate_triggers_and_windows() {
        let mut sup = Supervisor::new(Supervision { warmup_cycles: 1, ..Supervision::default() }, false);
        sup.step(clean());
        sup.step(clean());
        assert!(sup.is_active());
        let t = sup.step(CycleHealth { faults: fault::ESTIMATOR, ..clean() }).1.unwrap();
        assert_eq!((t.to, t.cause), (RigMode::FailSafe, fault::ESTIMATOR));

        // Intermittent: every 5th cycle bad never makes 3 in a row, but 10 in 100 trips it.
        let mut sup = Supervisor::new(Supervision { warmup_cycles: 1, ..Supervision::default() }, false);
        let bad = CycleHealth { sensors_valid: false, faults: fault::IMPLAUSIBLE, overrun: false };
        let mut tripped_at = None;
        for k in 0..100 {
            let h = if k % 5 == 4 { bad } else { clean() };
            if let (_, Some(t)) = sup.step(h)
                && t.to == RigMode::FailSafe
            {
                tripped_at = Some(k);
                break;
            }
        }
        assert_eq!(tripped_at, Some(49), "the 10th bad cycle");

        // Overruns: 10 in 100.
        let mut sup = Supervisor::new(Supervision::default(), true);
        let mut n = 0;
        while sup.mode() != RigMode::FailSafe {
            sup.step(CycleHealth { overrun: n % 2 == 0, ..clean() });
            n += 1;
        }
        assert_eq!(n, 19);
        // Passive law: recovery lands in Passive; shutdown latches.
        for _ in 0..200 {
            sup.step(clean());
        }
        assert_eq!(sup.mode(), RigMode::Passive);
        sup.step(CycleHealth { faults: fault::SHUTDOWN, ..clean() });
        for _ in 0..300 {
            sup.step(clean());
        }
        assert_eq!(sup.mode(), RigMode::FailSafe);
    }
}
