//! Fragility in the closed loop: `rig sim --perturb class:N` runs each H∞ law N times with its
//! gains perturbed by seeded draws ΔK = H F E, ‖F‖ ≤ 1, from the nonfragile files' class (the
//! same draws for both laws), on the same track as the nominal run, and reports per law how
//! many draws the loop did not survive (fail-safe, or a divergence the supervision saw) and how
//! much of the nominal improvement over passive the others kept.
//!
//! Draws run on every core, or `--jobs` at a time ([`crate::study::jobs::on_cores`]): each run is deterministic, so the
//! result does not depend on the machine.

use std::path::{Path, PathBuf};

use plant_emulator::comfort;
use serde::Serialize;

use crate::daemon::config::ControllerChoice;
use crate::daemon::publish::StateSink;
use crate::daemon::state::{RigState, fault};
use crate::study::ride::metrics::median;
use crate::study::ride::svg;
use crate::study::sim::{Perturbation, SimOptions, closed_loop, controller_name, perturb, run_config};

/// Schema of `fragility.json`.
pub const SCHEMA: &str = "railrig.fragility/1";

/// One closed-loop run's figures.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct RunFigures {
    /// Draw seed (0 for the nominal gains).
    pub seed: u64,
    /// Sperling index of the car-body lateral acceleration after the settle time.
    pub sperling: f64,
    /// max |a| lateral at the CG, m/s².
    pub max_lateral_mps2: f64,
    /// Entries into fail-safe before the shutdown cycle.
    pub failsafe_entries: u32,
    /// Fault bits seen during the run ([`fault`]).
    pub faults: u16,
    /// The perturbed gains destabilise the design models (yaw or lateral closed loop).
    pub design_model_unstable: bool,
}

impl RunFigures {
    /// The loop did not survive the draw: it went to fail-safe, or the supervision saw it run
    /// away (divergence, estimator or gain fault).
    pub fn broken(&self) -> bool {
        self.failsafe_entries > 0 || self.faults & (fault::DIVERGENCE | fault::ESTIMATOR | fault::GAIN) != 0
    }
}

/// Quantiles of a kept-improvement ratio over the surviving draws.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Kept {
    /// Median of improvement(draw) / improvement(nominal).
    pub median: f64,
    /// Smallest.
    pub worst: f64,
}

/// One law over all draws.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct LawFragility {
    /// Controller.
    pub controller: String,
    /// The nominal run.
    pub nominal: RunFigures,
    /// The perturbed runs.
    pub draws: Vec<RunFigures>,
    /// Fraction of draws broken ([`RunFigures::broken`]).
    pub broken_fraction: f64,
    /// Fraction of draws whose gains destabilise the design models.
    pub design_model_unstable_fraction: f64,
    /// Sperling improvement kept (None when the nominal law does not improve on passive).
    pub kept_sperling: Option<Kept>,
    /// Max-lateral improvement kept (None when the nominal law does not improve on passive).
    pub kept_max_lateral: Option<Kept>,
}

/// The whole study.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Study {
    /// [`SCHEMA`].
    pub schema: String,
    /// Actuator.
    pub actuator: String,
    /// Track, seed, speed, duration.
    pub track: String,
    /// Track seed.
    pub seed: u64,
    /// Simulated seconds per run.
    pub duration_s: f64,
    /// The class's size |H| of the yaw and the lateral file, N.
    pub class_h_n: [f64; 2],
    /// The passive run.
    pub passive: RunFigures,
    /// Per H∞ law.
    pub laws: Vec<LawFragility>,
}

/// A sink that keeps only the fault bits a run saw (shutdown excluded) and its cycles out of
/// the law: what the fragility study and `rig study` judge a run by.
#[derive(Default)]
pub(crate) struct Faults {
    pub(crate) bits: u16,
    /// The cycles the law was off, for the run's record.
    pub(crate) modes: crate::study::sim::DaemonModes,
}
impl StateSink for Faults {
    fn publish(&mut self, s: &RigState) {
        // The shutdown cycle is the loop ending, not the law.
        self.bits |= s.faults & !fault::SHUTDOWN;
        self.modes.add(s);
    }
    fn counts(&self) -> crate::daemon::publish::PublishCounts {
        crate::daemon::publish::PublishCounts::default()
    }
}

type Files = (gains::gainfile::LoadedGains, gains::gainfile::LoadedGains);

/// One run; `class` the nonfragile files the draws come from, `law_files` the law's own (both
/// read once per study, not per run).
fn figures(
    o: &SimOptions,
    c: ControllerChoice,
    gain_dir: &Path,
    p: Option<Perturbation>,
    class: &Files,
    law_files: Option<&Files>,
) -> anyhow::Result<RunFigures> {
    let cfg = run_config(&o.config, c, o.actuator, gain_dir)?;
    let files = class;
    let plant = o.plant()?;
    let law = perturb(cfg.law.clone(), p, Some((&files.0, &files.1)));
    let design_model_unstable = match law.gain_rows() {
        Some((k_yaw, ny, k_lateral, nl)) => {
            let unstable = |g: &gains::gainfile::LoadedGains, k: &[f64]| {
                let k = nalgebra::DMatrix::from_row_slice(1, k.len(), k);
                let (a, ..) = g.model.closed_loop(&k);
                gains::analysis::spectral_abscissa(&a) >= 0.0
            };
            let (yaw, lat) = law_files.ok_or_else(|| anyhow::anyhow!("no gain files for {}", controller_name(c)))?;
            unstable(yaw, &k_yaw[..ny]) || unstable(lat, &k_lateral[..nl])
        }
        None => false,
    };
    let mut sink = Faults::default();
    let out = closed_loop(&cfg, law, plant, &mut sink)?;
    let skip = (crate::study::ride::SETTLE_S * crate::study::ride::FS) as usize;
    let lat: Vec<f64> = out.records.iter().skip(skip).map(|r| r.body.lateral_mps2).collect();
    let sperling = comfort::sperling(&lat, crate::study::ride::FS, comfort::sperling_weight_lateral)
        .ok_or_else(|| anyhow::anyhow!("{}: run too short for a Sperling index", controller_name(c)))?;
    let max_lateral_mps2 = comfort::max_abs(&lat);
    anyhow::ensure!(
        sperling.is_finite() && max_lateral_mps2.is_finite(),
        "{}: the plant produced a non-finite acceleration (draw {p:?})",
        controller_name(c)
    );
    Ok(RunFigures {
        seed: match p {
            Some(Perturbation::Class(s)) => s,
            _ => 0,
        },
        sperling,
        max_lateral_mps2,
        failsafe_entries: out.failsafe_entries.saturating_sub(1),
        faults: sink.bits,
        design_model_unstable,
    })
}

fn kept(passive: f64, nominal: f64, draws: impl Iterator<Item = f64>) -> Option<Kept> {
    let base = passive - nominal;
    if base <= 0.0 {
        return None;
    }
    let r: Vec<f64> = draws.map(|d| (passive - d) / base).collect();
    if r.is_empty() {
        return None;
    }
    let worst = r.iter().copied().fold(f64::INFINITY, f64::min);
    Some(Kept { median: median(r), worst })
}

/// Runs passive, each H∞ law of `o.controllers` nominal, and `draws` class draws (seeds 1..=N).
pub fn run(o: &SimOptions, draws: u64, progress: impl Fn(u64, u64) + Sync) -> anyhow::Result<Study> {
    anyhow::ensure!((1..=100_000).contains(&draws), "--perturb class:N: N must be 1 … 100000, got {draws}");
    let gain_dir = match &o.gains {
        Some(d) => d.clone(),
        None => crate::study::sim::gain_dir_for(&o.config, o.actuator)?,
    };
    let laws: Vec<ControllerChoice> =
        o.controllers.iter().copied().filter(|c| crate::study::sim::is_hinf(*c)).collect();
    anyhow::ensure!(
        !laws.is_empty(),
        "--perturb class:N needs hinf, nonfragile_hinf or paper_pairing among --controllers"
    );
    // Every job: (law index or passive, draw seed or nominal).
    let mut jobs: Vec<(Option<usize>, Option<u64>)> = vec![(None, None)];
    for k in 0..laws.len() {
        jobs.push((Some(k), None));
        jobs.extend((1..=draws).map(|s| (Some(k), Some(s))));
    }
    let total = jobs.len() as u64;
    let done = std::sync::atomic::AtomicU64::new(0);
    let class = crate::study::sim::class_files(&gain_dir)?;
    let files: Vec<Files> =
        laws.iter().map(|&c| crate::study::sim::law_files(&gain_dir, c)).collect::<anyhow::Result<_>>()?;
    let results = crate::study::jobs::on_cores(&jobs, o.jobs, |&(law, seed)| {
        let c = law.map_or(ControllerChoice::Passive, |k| laws[k]);
        let r = figures(o, c, &gain_dir, seed.map(Perturbation::Class), &class, law.map(|k| &files[k]));
        progress(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1, total);
        r
    });
    let mut results = results.into_iter();
    let passive = results.next().ok_or_else(|| anyhow::anyhow!("no passive run"))??;
    let mut out = Vec::new();
    for &c in &laws {
        let nominal = results.next().ok_or_else(|| anyhow::anyhow!("missing run"))??;
        let runs: Vec<RunFigures> = (0..draws)
            .map(|_| results.next().unwrap_or_else(|| Err(anyhow::anyhow!("missing run"))))
            .collect::<anyhow::Result<_>>()?;
        let n = runs.len() as f64;
        let survived = || runs.iter().filter(|r| !r.broken());
        out.push(LawFragility {
            controller: controller_name(c).into(),
            broken_fraction: runs.iter().filter(|r| r.broken()).count() as f64 / n,
            design_model_unstable_fraction: runs.iter().filter(|r| r.design_model_unstable).count() as f64 / n,
            kept_sperling: kept(passive.sperling, nominal.sperling, survived().map(|r| r.sperling)),
            kept_max_lateral: kept(
                passive.max_lateral_mps2,
                nominal.max_lateral_mps2,
                survived().map(|r| r.max_lateral_mps2),
            ),
            nominal,
            draws: runs,
        });
    }
    let files = &class;
    let h = |g: &gains::gainfile::LoadedGains| g.H.as_ref().map_or(0.0, gains::analysis::norm2);
    Ok(Study {
        schema: SCHEMA.into(),
        actuator: o.actuator.name().into(),
        track: o.track.clone(),
        seed: o.seed,
        duration_s: o.duration_s,
        class_h_n: [h(&files.0), h(&files.1)],
        passive,
        laws: out,
    })
}

fn pct(k: Option<Kept>) -> String {
    k.map_or("— (nominal not better than passive)".into(), |k| {
        format!("{:.0} % / {:.0} %", 100.0 * k.median, 100.0 * k.worst)
    })
}

/// The study as Markdown (with the strip plot next to it) and `fragility.json`.
pub fn write(s: &Study, dir: &Path, command: &str) -> anyhow::Result<String> {
    std::fs::create_dir_all(dir)?;
    let mut md = String::new();
    md.push_str(&table(s));
    md.push_str("\n![Sperling index per draw](fragility_sperling.svg)\n");
    md = format!("# Fragility in the closed loop\n\n`{command}`\n\n{md}");
    let series: Vec<(String, Vec<(f64, f64)>)> = s
        .laws
        .iter()
        .map(|l| (l.controller.clone(), l.draws.iter().map(|r| (r.seed as f64, r.sperling)).collect()))
        .chain(std::iter::once((
            "passive".to_string(),
            s.laws
                .first()
                .map_or_else(Vec::new, |l| l.draws.iter().map(|r| (r.seed as f64, s.passive.sperling)).collect()),
        )))
        .collect();
    let svg_series: Vec<svg::Series<'_>> =
        series.iter().map(|(n, p)| svg::Series { name: n, points: p.clone() }).collect();
    let plot = svg::plot("Sperling index per class draw", "draw (seed)", "Sperling W_z", &svg_series, false, true);
    let w = |name: &str, text: &str| -> anyhow::Result<PathBuf> {
        let p = dir.join(name);
        fileio::write_atomic(&p, text).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?;
        Ok(p)
    };
    w("fragility_sperling.svg", &plot)?;
    w("fragility.md", &md)?;
    w("fragility.json", &serde_json::to_string_pretty(s)?)?;
    Ok(md)
}

/// The summary table.
pub fn table(s: &Study) -> String {
    let mut t = format!(
        "{} actuator, track {} seed {}, {} s per run, class |H| = {:.1} N (yaw), {:.1} N (lateral), {} draws per law; passive Sperling {:.3}, max lateral {:.4} m/s²\n\n",
        s.actuator,
        s.track,
        s.seed,
        s.duration_s,
        s.class_h_n[0],
        s.class_h_n[1],
        s.laws.first().map_or(0, |l| l.draws.len()),
        s.passive.sperling,
        s.passive.max_lateral_mps2
    );
    t.push_str("| law | nominal Sperling | nominal max lat. m/s² | draws broken (fail-safe or divergence) | design model unstable | Sperling improvement kept, median / worst | max-lateral improvement kept, median / worst | Sperling over draws, median / worst |\n|---|---|---|---|---|---|---|---|\n");
    for l in &s.laws {
        let sp: Vec<f64> = l.draws.iter().map(|r| r.sperling).collect();
        let worst = sp.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        t.push_str(&format!(
            "| {} | {:.3} | {:.4} | {:.1} % | {:.1} % | {} | {} | {:.3} / {:.3} |\n",
            l.controller,
            l.nominal.sperling,
            l.nominal.max_lateral_mps2,
            100.0 * l.broken_fraction,
            100.0 * l.design_model_unstable_fraction,
            pct(l.kept_sperling),
            pct(l.kept_max_lateral),
            median(sp),
            worst
        ));
    }
    t
}
