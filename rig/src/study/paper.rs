//! The paper's Table 1 beside ours (`rig sim --paper-conditions`): passive against the paper's
//! controller (conventional H∞ yaw, nonfragile H∞ lateral/roll) and against nonfragile H∞ in
//! both subsystems, in four settings, from the
//! paper's own (an ideal force beside the passive damper, acting on its design models) to the
//! rig's (an MR damper on the 17-DOF vehicle). Same track, seed and speed in every run.

use plant_emulator::comfort;
use plant_emulator::vehicle::ActuatorKind;
use plant_emulator::{BodyModel, emulator::TickRecord};
use serde::Serialize;

use crate::daemon::config::ControllerChoice;
use crate::daemon::publish::NoSink;
use crate::study::sim::{SimOptions, closed_loop, controller_name, gain_dir_for, run_config};

/// The four figures of Table 1: max lateral (m/s²), Sperling, max yaw (rad/s²), max roll (rad/s²).
pub const FIGURES: [&str; 4] = ["max lateral m/s²", "Sperling", "max yaw rad/s²", "max roll rad/s²"];

/// The paper's Table 1 (NOTES.md §8): passive, then NF-H∞ (300 km/h, German low interference).
pub const PAPER_PASSIVE: [f64; 4] = [0.2954, 1.7697, 0.0677, 0.2855];
/// The paper's controlled values.
pub const PAPER_CONTROLLED: [f64; 4] = [0.1441, 1.3896, 0.0438, 0.0780];

/// The laws set against passive: the paper's pairing, then nonfragile in both subsystems.
pub const LAWS: [ControllerChoice; 2] = [ControllerChoice::PaperPairing, ControllerChoice::NonfragileHinf];

/// One setting's row for one law.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Row {
    /// Actuator and plant, as named in the table.
    pub setting: String,
    /// The controller against passive ([`LAWS`]).
    pub law: String,
    /// Passive figures ([`FIGURES`] order).
    pub passive: [f64; 4],
    /// The law's figures.
    pub controlled: [f64; 4],
    /// Change, % (negative = better).
    pub change_pct: [f64; 4],
    /// Fail-safe entries of the controlled run (before the shutdown cycle).
    pub failsafe_entries: u32,
}

/// The table.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct PaperTable {
    /// Track, speed, seed and duration of every run.
    pub conditions: String,
    /// The paper's changes, %.
    pub paper_change_pct: [f64; 4],
    /// Ours, per setting.
    pub rows: Vec<Row>,
}

/// Runs of the table: a passive run and one per law in each setting.
pub const RUNS: usize = SETTINGS.len() * (1 + LAWS.len());

/// The settings, from the paper's own to the rig's.
pub const SETTINGS: [(ActuatorKind, BodyModel, &str); 4] = [
    (ActuatorKind::Ideal, BodyModel::DesignModels, "ideal force, design models (the paper's)"),
    (ActuatorKind::Ideal, BodyModel::Full, "ideal force, 17-DOF"),
    (ActuatorKind::Active, BodyModel::Full, "active actuator (lag, limits), 17-DOF"),
    (ActuatorKind::MrDamper, BodyModel::Full, "semi-active MR damper, 17-DOF"),
];

fn figures(records: &[TickRecord]) -> anyhow::Result<[f64; 4]> {
    let skip = (crate::study::ride::SETTLE_S * crate::study::ride::FS) as usize;
    let r = &records[skip.min(records.len())..];
    let lat: Vec<f64> = r.iter().map(|t| t.body.lateral_mps2).collect();
    let yaw: Vec<f64> = r.iter().map(|t| t.body.yaw_radps2).collect();
    let roll: Vec<f64> = r.iter().map(|t| t.body.roll_radps2).collect();
    let w = comfort::sperling(&lat, crate::study::ride::FS, comfort::sperling_weight_lateral)
        .ok_or_else(|| anyhow::anyhow!("run too short for a Sperling index"))?;
    let f = [comfort::max_abs(&lat), w, comfort::max_abs(&yaw), comfort::max_abs(&roll)];
    anyhow::ensure!(f.iter().all(|x| x.is_finite()), "a non-finite figure: {f:?}");
    Ok(f)
}

fn one(
    o: &SimOptions,
    actuator: ActuatorKind,
    body: BodyModel,
    c: ControllerChoice,
) -> anyhow::Result<([f64; 4], u32)> {
    let o = SimOptions { actuator, body, gains: None, ..o.clone() };
    let cfg = run_config(&o.config, c, actuator, &gain_dir_for(&o.config, actuator)?)?;
    let out = closed_loop(&cfg, cfg.law.clone(), o.plant()?, &mut NoSink)?;
    Ok((figures(&out.records)?, out.failsafe_entries.saturating_sub(1)))
}

/// Runs passive and every law of [`LAWS`] in every setting (two runs at a time).
pub fn run(o: &SimOptions) -> anyhow::Result<PaperTable> {
    let jobs: Vec<(usize, ControllerChoice)> = (0..SETTINGS.len())
        .flat_map(|k| std::iter::once((k, ControllerChoice::Passive)).chain(LAWS.iter().map(move |&c| (k, c))))
        .collect();
    let results = crate::study::jobs::on_cores(&jobs, o.jobs, |&(k, c)| {
        let (a, b, _) = SETTINGS[k];
        one(o, a, b, c)
    });
    let mut it = results.into_iter();
    let mut rows = Vec::with_capacity(SETTINGS.len() * LAWS.len());
    for (_, _, name) in SETTINGS {
        let (passive, _) = it.next().ok_or_else(|| anyhow::anyhow!("missing run"))??;
        for law in LAWS {
            let (controlled, failsafe_entries) = it.next().ok_or_else(|| anyhow::anyhow!("missing run"))??;
            let change_pct = [0, 1, 2, 3].map(|i| crate::study::ride::metrics::change(passive[i], controlled[i]));
            rows.push(Row {
                setting: name.into(),
                law: controller_name(law).into(),
                passive,
                controlled,
                change_pct,
                failsafe_entries,
            });
        }
    }
    Ok(PaperTable {
        conditions: format!(
            "track {}, seed {}, {} km/h, {} s per run ({} s settle dropped)",
            o.track,
            o.seed,
            o.speed_kmh.map_or("300 (vehicle file)".to_string(), |v| v.to_string()),
            o.duration_s,
            crate::study::ride::SETTLE_S
        ),
        paper_change_pct: [0, 1, 2, 3]
            .map(|i| crate::study::ride::metrics::change(PAPER_PASSIVE[i], PAPER_CONTROLLED[i])),
        rows,
    })
}

/// The table in Markdown: per figure the paper's passive → controlled and change beside ours.
pub fn table(t: &PaperTable) -> String {
    let mut s = format!(
        "Passive against the paper's controller (paper_pairing: conventional H∞ yaw, nonfragile H∞ lateral/roll) and nonfragile H∞ in both (nonfragile_hinf); {}.\n\n",
        t.conditions
    );
    s.push_str("| setting | law |");
    for f in FIGURES {
        s.push_str(&format!(" {f}: passive → controlled (change) |"));
    }
    s.push_str(" fail-safe entries |\n|---|---|---|---|---|---|---|\n| **paper, Table 1** | NF-H∞ |");
    for i in 0..4 {
        s.push_str(&format!(
            " {:.4} → {:.4} ({:+.2} %) |",
            PAPER_PASSIVE[i], PAPER_CONTROLLED[i], t.paper_change_pct[i]
        ));
    }
    s.push_str(" — |\n");
    for r in &t.rows {
        s.push_str(&format!("| {} | {} |", r.setting, r.law));
        for i in 0..4 {
            s.push_str(&format!(" {:.4} → {:.4} ({:+.2} %) |", r.passive[i], r.controlled[i], r.change_pct[i]));
        }
        s.push_str(&format!(" {} |\n", r.failsafe_entries));
    }
    s
}
