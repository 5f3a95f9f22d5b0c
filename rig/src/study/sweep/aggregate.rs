//! A study's aggregate: per case (track × speed × vehicle) and controller, the distribution of
//! lateral r.m.s. and Sperling over seeds and draws, broken and hunting runs, and the change of
//! the medians against passive. Computed from the run files alone, in run order, so shards
//! merged give the very bytes an unsharded study gives.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;

use super::runs::{Found, RunSummary, failed_file, find, run_file};
use super::spec::Study;
use crate::study::ride::svg;

/// Schema of `study.json`.
pub const SCHEMA: &str = "railrig.study/1";

/// Median, smallest and largest of a figure.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spread {
    /// Median.
    pub median: f64,
    /// Smallest.
    pub min: f64,
    /// Largest.
    pub max: f64,
}

fn spread(v: Vec<f64>) -> Spread {
    let min = v.iter().copied().reduce(f64::min).unwrap_or(f64::NAN);
    let max = v.iter().copied().reduce(f64::max).unwrap_or(f64::NAN);
    Spread { median: crate::study::ride::metrics::median(v), min, max }
}

/// One controller in one case.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Cell {
    /// Controller.
    pub controller: String,
    /// Runs (seeds × noise seeds × draws).
    pub runs: usize,
    /// Runs the loop did not survive.
    pub broken: usize,
    /// Runs unstable by EN 14363.
    pub hunting: usize,
    /// Lateral r.m.s., m/s².
    pub lateral_rms_mps2: Spread,
    /// Sperling index.
    pub sperling: Spread,
    /// Median r.m.s. against passive's median, % (None without passive in the study).
    pub rms_change_pct: Option<f64>,
    /// Median Sperling against passive's, %.
    pub sperling_change_pct: Option<f64>,
}

/// One case: track, speed, vehicle.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Case {
    /// Track kind.
    pub track: String,
    /// Speed, km/h (None: the vehicle file's).
    pub speed_kmh: Option<f64>,
    /// Vehicle variant.
    pub vehicle: String,
    /// Per controller, in the spec's order.
    pub controllers: Vec<Cell>,
}

/// `study.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Aggregate {
    /// [`SCHEMA`].
    pub schema: String,
    /// The study's fingerprint.
    pub study: String,
    /// Runs.
    pub runs: usize,
    /// Simulated seconds per run.
    pub duration_s: f64,
    /// Actuator.
    pub actuator: String,
    /// Per case.
    pub cases: Vec<Case>,
}

/// Every run's summary from `dirs` (a study's output folders: one, or one per shard), in run
/// order. A run file that is not this study's as written (edited, damaged, of another schema)
/// and two copies of one run that differ are refused with their files named: a merge takes
/// nothing it cannot vouch for. An error names the runs missing, and those that failed.
pub fn collect(study: &Study, dirs: &[&Path]) -> anyhow::Result<Vec<RunSummary>> {
    let mut out = Vec::with_capacity(study.runs.len());
    let (mut missing, mut failed, mut refused) = (Vec::new(), 0usize, Vec::new());
    for key in &study.runs {
        let mut chosen: Option<(RunSummary, &Path)> = None;
        for &d in dirs {
            match find(study, d, key) {
                Found::Absent => {}
                Found::Unusable(why) => refused.push(format!("{}: {why}", run_file(d, key).display())),
                Found::Done(s) => match &chosen {
                    None => chosen = Some((*s, d)),
                    Some((c, cd)) if c.content != s.content => refused.push(format!(
                        "{} and {} are two different results of one run",
                        run_file(cd, key).display(),
                        run_file(d, key).display()
                    )),
                    Some(_) => {}
                },
            }
        }
        match chosen {
            Some((s, _)) => out.push(s),
            None => {
                failed += usize::from(dirs.iter().any(|d| failed_file(d, key).exists()));
                missing.push(key.id());
            }
        }
    }
    if !refused.is_empty() {
        let first: Vec<&str> = refused.iter().take(5).map(String::as_str).collect();
        return Err(crate::cli::BadInput(format!(
            "{} run file(s) not taken: {}{}",
            refused.len(),
            first.join("; "),
            if refused.len() > 5 { "; …" } else { "" }
        ))
        .into());
    }
    if !missing.is_empty() {
        let first: Vec<&str> = missing.iter().take(5).map(String::as_str).collect();
        anyhow::bail!(
            "{} of {} runs of this study are not in {} (first: {}{}); run the missing shards, or `rig study` again to finish them",
            missing.len(),
            study.runs.len(),
            dirs.iter().map(|d| d.display().to_string()).collect::<Vec<_>>().join(", "),
            first.join(", "),
            if failed > 0 { format!("; {failed} failed, their errors in runs/ID.failed") } else { String::new() }
        );
    }
    Ok(out)
}

/// The aggregate of a complete set of runs.
pub fn aggregate(study: &Study, runs: &[RunSummary]) -> Aggregate {
    // (track, speed, vehicle) positions in the spec -> the case's names and its runs per controller.
    type CaseKey = (usize, usize, usize);
    type CaseRuns<'a> = (String, Option<f64>, String, Vec<Vec<&'a RunSummary>>);
    let tracks = &study.spec.tracks;
    let speed_pos = |v: Option<f64>| study.spec.speeds_kmh.iter().position(|s| Some(*s) == v).unwrap_or(0);
    let vehicle_pos = |n: &str| study.spec.vehicles.iter().position(|v| v.name == n).unwrap_or(0);
    let mut cases: BTreeMap<CaseKey, CaseRuns<'_>> = BTreeMap::new();
    for r in runs {
        let k = &r.key;
        let ck =
            (tracks.iter().position(|t| *t == k.track).unwrap_or(0), speed_pos(k.speed_kmh), vehicle_pos(&k.vehicle));
        let entry = cases.entry(ck).or_insert_with(|| {
            (k.track.clone(), k.speed_kmh, k.vehicle.clone(), vec![Vec::new(); study.controllers.len()])
        });
        let ci = study.spec.controllers.iter().position(|c| {
            crate::study::sim::parse_controller(c).is_ok_and(|c| crate::study::sim::controller_name(c) == k.controller)
        });
        if let Some(ci) = ci {
            entry.3[ci].push(r);
        }
    }
    let cases = cases
        .into_values()
        .map(|(track, speed_kmh, vehicle, per)| {
            let cells: Vec<Cell> = per
                .iter()
                .zip(&study.controllers)
                .map(|(rs, c)| Cell {
                    controller: crate::study::sim::controller_name(*c).into(),
                    runs: rs.len(),
                    broken: rs.iter().filter(|r| r.broken()).count(),
                    hunting: rs.iter().filter(|r| r.hunting).count(),
                    lateral_rms_mps2: spread(rs.iter().map(|r| r.lateral_rms_mps2).collect()),
                    sperling: spread(rs.iter().map(|r| r.sperling).collect()),
                    rms_change_pct: None,
                    sperling_change_pct: None,
                })
                .collect();
            let passive = cells.iter().find(|c| c.controller == "passive").cloned();
            let cells = cells
                .into_iter()
                .map(|mut c| {
                    if let Some(p) = &passive {
                        c.rms_change_pct = Some(crate::study::ride::metrics::change(
                            p.lateral_rms_mps2.median,
                            c.lateral_rms_mps2.median,
                        ));
                        c.sperling_change_pct =
                            Some(crate::study::ride::metrics::change(p.sperling.median, c.sperling.median));
                    }
                    c
                })
                .collect();
            Case { track, speed_kmh, vehicle, controllers: cells }
        })
        .collect();
    Aggregate {
        schema: SCHEMA.into(),
        study: study.fingerprint.clone(),
        runs: runs.len(),
        duration_s: study.spec.duration_s,
        actuator: study.actuator.name().into(),
        cases,
    }
}

fn speed_text(v: Option<f64>) -> String {
    v.map_or("vehicle's speed".into(), |v| format!("{v} km/h"))
}

/// `study.md` (tables), `study_sperling.svg` (strip plot) and `study.json` in `dir`; returns the
/// Markdown.
pub fn write(a: &Aggregate, runs: &[RunSummary], dir: &Path, spec_name: &str) -> anyhow::Result<String> {
    std::fs::create_dir_all(dir).map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?;
    let mut md = format!(
        "# Study `{spec_name}`\n\n{} runs of {} s, {} actuator, study {}\n\n\
         Medians over track seeds, noise seeds and gain draws, [min – max]; change against passive's median.\n\n",
        a.runs, a.duration_s, a.actuator, a.study
    );
    for case in &a.cases {
        md.push_str(&format!("## {} track, {}, vehicle {}\n\n", case.track, speed_text(case.speed_kmh), case.vehicle));
        md.push_str("| controller | runs | broken | hunting | lateral r.m.s. m/s² | change | Sperling | change |\n|---|---|---|---|---|---|---|---|\n");
        for c in &case.controllers {
            let pct = |v: Option<f64>| v.map_or("—".into(), |v| format!("{v:+.2} %"));
            md.push_str(&format!(
                "| {} | {} | {} | {} | {:.4} [{:.4} – {:.4}] | {} | {:.3} [{:.3} – {:.3}] | {} |\n",
                c.controller,
                c.runs,
                c.broken,
                c.hunting,
                c.lateral_rms_mps2.median,
                c.lateral_rms_mps2.min,
                c.lateral_rms_mps2.max,
                pct(c.rms_change_pct),
                c.sperling.median,
                c.sperling.min,
                c.sperling.max,
                pct(c.sperling_change_pct)
            ));
        }
        md.push('\n');
    }
    md.push_str("![Sperling index of every run, per case and controller](study_sperling.svg)\n");
    // Strip plot: x is the case number, offset per controller; one point per run.
    let n = a.cases.first().map_or(1, |c| c.controllers.len().max(1)) as f64;
    let mut series: Vec<(String, Vec<(f64, f64)>)> = a
        .cases
        .first()
        .map_or_else(Vec::new, |c| c.controllers.iter().map(|c| (c.controller.clone(), Vec::new())).collect());
    for r in runs {
        let case = a
            .cases
            .iter()
            .position(|c| c.track == r.key.track && c.speed_kmh == r.key.speed_kmh && c.vehicle == r.key.vehicle);
        let ctl = series.iter().position(|(name, _)| *name == r.key.controller);
        if let (Some(case), Some(ctl)) = (case, ctl) {
            series[ctl].1.push((1.0 + case as f64 + 0.6 * (ctl as f64 / n - 0.5), r.sperling));
        }
    }
    let svg_series: Vec<svg::Series<'_>> =
        series.iter().map(|(n, p)| svg::Series { name: n, points: p.clone() }).collect();
    let plot = svg::plot("Sperling index per run", "case (table order)", "Sperling W_z", &svg_series, false, true);
    let w = |name: &str, text: &str| -> anyhow::Result<()> {
        let p = dir.join(name);
        fileio::write_atomic(&p, text).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))
    };
    w("study_sperling.svg", &plot)?;
    w("study.md", &md)?;
    w("study.json", &(serde_json::to_string_pretty(a)? + "\n"))?;
    Ok(md)
}
