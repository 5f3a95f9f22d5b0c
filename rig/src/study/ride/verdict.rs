//! A run's running-stability verdict as the report records it: EN 14363's two criteria, each
//! with its figure and limit, and railrig's flange-contact indicator as a warning
//! (`plant_emulator::hunting`).

use serde::{Deserialize, Serialize};

use plant_emulator::hunting::{Assessment, SUSTAINED_FLANGE_CONTACT, StabilityReport};

/// One criterion's figure against its limit.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Criterion {
    /// `track_shift_force` (EN 14363 normal method), `bogie_frame_acceleration` (simplified
    /// method) or `sustained_flange_contact` (railrig's indicator).
    pub name: String,
    /// Where the worst figure was: `wheelset 4`, `bogie 2`, `any wheelset`.
    pub at: String,
    /// The worst figure of the run (largest 100 m sliding r.m.s.; for the flange, the largest
    /// share of a 100 m window on the flange).
    pub figure: f64,
    /// Its limit.
    pub limit: f64,
    /// Unit of both (`kN`, `m/s^2`, `share`).
    pub unit: String,
    /// Centre of the band-pass, Hz (the standard's criteria).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub f0_hz: Option<f64>,
    /// The figure is over its limit.
    pub exceeded: bool,
    /// A failure (the standard's criteria) or a warning (railrig's own).
    pub severity: String,
}

/// The verdict of one run.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Verdict {
    /// `stable`, `unstable` (an EN 14363 criterion exceeded) or `non-finite`; `no verdict` for a
    /// run shorter than the criteria's 100 m window.
    pub running_stability: String,
    /// What the verdict applies.
    pub standard: String,
    /// Every criterion, the standard's first.
    pub criteria: Vec<Criterion>,
    /// Warnings (railrig's indicator reached), one line each.
    pub warnings: Vec<String>,
}

fn standard(name: &str, at: String, a: Assessment, scale: f64, unit: &str) -> Criterion {
    Criterion {
        name: name.into(),
        at,
        figure: a.max_rms / scale,
        limit: a.limit / scale,
        unit: unit.into(),
        f0_hz: Some(a.f0_hz),
        exceeded: a.unstable(),
        severity: "failure".into(),
    }
}

impl Verdict {
    /// The verdict of a run's stability report.
    pub fn of(s: &StabilityReport) -> Self {
        let mut criteria = Vec::new();
        if let Some((j, y)) = s.worst_track_shift() {
            criteria.push(standard("track_shift_force", format!("wheelset {}", j + 1), y, 1e3, "kN"));
        }
        if let Some((i, b)) = s.worst_bogie() {
            criteria.push(standard("bogie_frame_acceleration", format!("bogie {}", i + 1), b, 1.0, "m/s^2"));
        }
        criteria.push(Criterion {
            name: "sustained_flange_contact".into(),
            at: "any wheelset".into(),
            figure: s.flange_window_fraction,
            limit: SUSTAINED_FLANGE_CONTACT,
            unit: "share of a 100 m window".into(),
            f0_hz: None,
            exceeded: s.flange_warning(),
            severity: "warning (railrig's indicator, not a standard's criterion)".into(),
        });
        let warnings = if s.flange_warning() {
            vec![format!(
                "sustained flange contact: a wheelset on the flange {:.1} % of a 100 m window (warning at {:.0} %)",
                100.0 * s.flange_window_fraction,
                100.0 * SUSTAINED_FLANGE_CONTACT
            )]
        } else {
            vec![]
        };
        let running_stability = if s.finite && s.worst_track_shift().is_none() {
            "no verdict".to_string()
        } else {
            s.verdict().to_string()
        };
        Verdict {
            running_stability,
            standard: "EN 14363 (2005) 5.5: 100 m sliding r.m.s. at f0 +- 2 Hz".into(),
            criteria,
            warnings,
        }
    }
}
