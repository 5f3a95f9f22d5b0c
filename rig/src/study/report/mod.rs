//! `rig report RUN.mcap…`: the paper's ride-comfort evaluation for our runs — per run and
//! motion (lateral, yaw, roll) maximum, r.m.s., Sperling (lateral), EN 12299 lateral comfort,
//! FFT and PSD maxima, wavelet packet energies, the amplitude distribution; changes against
//! the passive run as in the paper's Tables 1–3; closed-loop poles and zeros of the design
//! models with and without gain perturbation (Tables 4–6). Writes `report.json` (every figure),
//! `report.md` and SVG plots.

pub mod html;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::recording::mcapfile::{self, PlantSample};
use crate::study::ride::{FS, Run, SETTLE_S, metrics, run_of, svg};

/// Version of the JSON layout (pinned by a golden test).
pub const SCHEMA: &str = "railrig.report/4";

/// A row of the comparison against passive.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Change {
    /// Controller.
    pub controller: String,
    /// Motion.
    pub motion: String,
    /// Change of the maximum, % (negative is better).
    pub max_pct: f64,
    /// Change of the r.m.s., %.
    pub rms_pct: f64,
    /// Change of the Sperling index, % (lateral).
    pub sperling_pct: Option<f64>,
}

/// Poles and zeros of one design-model loop.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct PoleZero {
    /// Gain file.
    pub gain_file: String,
    /// Gain scale: K(1 + δ).
    pub delta: f64,
    /// Closed-loop poles [re, im].
    pub poles: Vec<[f64; 2]>,
    /// Zeros of w → car-body acceleration [re, im].
    pub zeros: Vec<[f64; 2]>,
}

/// The whole report.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Report {
    /// [`SCHEMA`].
    pub schema: String,
    /// What the runs came from (absent for files written without it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub provenance: Option<crate::study::provenance::Provenance>,
    /// Seconds dropped at the start.
    pub settle_s: f64,
    /// Runs.
    pub runs: Vec<Run>,
    /// Changes against the passive run (empty without one).
    pub changes: Vec<Change>,
    /// Tables 4–6.
    pub poles_zeros: Vec<PoleZero>,
    /// Fragility in the closed loop (`rig sim --perturb class:N`), if it was run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fragility: Option<crate::study::fragility::Study>,
    /// The paper's Table 1 beside ours in four settings (`rig sim --paper-conditions`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub paper_conditions: Option<crate::study::paper::PaperTable>,
}

/// The loaded runs, kept for the plots.
pub struct Loaded {
    /// The report.
    pub report: Report,
    /// Plant samples per run (after settle).
    pub series: Vec<Vec<PlantSample>>,
}

/// Changes of every run against the one named `passive`.
pub fn changes(runs: &[Run]) -> Vec<Change> {
    let Some(base) = runs.iter().find(|r| r.controller == "passive") else { return vec![] };
    let mut out = Vec::new();
    for r in runs.iter().filter(|r| r.controller != "passive") {
        for (m, b) in r.motions.iter().zip(&base.motions) {
            out.push(Change {
                controller: r.label.clone(),
                motion: m.motion.clone(),
                max_pct: metrics::change(b.max_abs, m.max_abs),
                rms_pct: metrics::change(b.rms, m.rms),
                sperling_pct: m.sperling.zip(b.sperling).map(|(v, bv)| metrics::change(bv, v)),
            });
        }
    }
    out
}

/// The report's provenance from its runs' (`None` if no run has any: files written before
/// provenance was recorded).
pub fn provenance_of(runs: &[Run]) -> Option<crate::study::provenance::Provenance> {
    let first = runs.iter().find_map(|r| r.provenance.as_ref().map(|p| (r, p)))?;
    let (run, p) = first;
    let config_source = p.sources.iter().find(|s| s.role == "config");
    let laws = runs
        .iter()
        .filter_map(|r| {
            r.provenance.as_ref().map(|q| crate::study::provenance::LawFiles {
                run: r.label.clone(),
                gains_from: q.gains_from.clone(),
                gain_files: q.sources.iter().filter(|s| s.role.starts_with("control.gains_")).cloned().collect(),
            })
        })
        .collect();
    Some(crate::study::provenance::Provenance {
        railrig_version: p.railrig_version.clone(),
        git_commit: p.git_commit.clone(),
        command: p.command.clone(),
        config: p.config.clone(),
        config_fingerprint: config_source.map(|s| s.fingerprint.clone()).unwrap_or_default(),
        vehicle: p.vehicle.clone(),
        vehicle_from: p.vehicle_from.clone(),
        damper_table: p.sources.iter().find(|s| s.role == "control.damper_table").cloned(),
        actuator: p.actuator.clone(),
        plant: p.plant.clone(),
        integrator: p.integrator.clone(),
        track: run.track.clone(),
        seed: run.seed.clone(),
        noise_seed: run.noise_seed.clone(),
        speed_kmh: run.speed_kmh.clone(),
        laws,
    })
}

/// Tables 4–6: poles and w→acceleration zeros of the design-model loops of the checked-in gain
/// files, at K and at K(1 + δ).
pub fn poles_zeros(gain_dir: &Path, delta: f64) -> anyhow::Result<Vec<PoleZero>> {
    let mut out = Vec::new();
    for name in ["hinf_yaw.toml", "hinf_lateral.toml", "nonfragile_yaw.toml", "nonfragile_lateral.toml"] {
        let g = gains::GainFile::load(&gain_dir.join(name), None)?;
        for d in [0.0, delta] {
            let k = &g.K * (1.0 + d);
            let (a, b, c, dd) = g.model.closed_loop(&k);
            let c0 = c.rows(0, 1).into_owned();
            let poles = gains::analysis::eigenvalues(&a).iter().map(|p| [p.re, p.im]).collect();
            let zeros = gains::analysis::siso_zeros(&a, &b, &c0, dd[(0, 0)])
                .unwrap_or_default()
                .iter()
                .map(|z| [z.re, z.im])
                .collect();
            out.push(PoleZero { gain_file: name.into(), delta: d, poles, zeros });
        }
    }
    Ok(out)
}

/// One run's figures and its samples after the settling time, from its MCAP file.
fn read_run(f: &Path) -> anyhow::Result<(Run, Vec<PlantSample>)> {
    let c = mcapfile::read_topics(f, mcapfile::Topics::PLANT)?;
    if let Some(e) = mcapfile::truncation_error(f, &c) {
        eprintln!("rig report: warning: {e}");
    }
    anyhow::ensure!(!c.plant.is_empty(), "{}: no /plant/body channel (a `rig sim` run is needed)", f.display());
    let meta = c.metadata.iter().find(|(n, _)| n == "railrig.sim").map(|(_, m)| m.clone()).unwrap_or_default();
    let samples: Vec<PlantSample> = c.plant.iter().map(|(_, s)| *s).collect();
    Ok(run_of(f, &meta, samples)?)
}

/// Reads the runs and computes every figure.
pub fn build(files: &[PathBuf], gain_dir: &Path, delta: f64) -> anyhow::Result<Loaded> {
    check_delta(delta)?;
    // The files are read on all cores (decompressing and parsing 60 000 samples a minute of run
    // was a fifth of a default `rig sim`, one file after another); the runs keep their order.
    let read = crate::study::jobs::on_all_cores(files, |f| read_run(f));
    build_from(read.into_iter().collect::<anyhow::Result<Vec<_>>>()?, gain_dir, delta)
}

/// The pole tables of K(1 + δ) need a finite δ in [-1, 10] (an eigenvalue search on inf or NaN
/// gains never ends).
fn check_delta(delta: f64) -> anyhow::Result<()> {
    anyhow::ensure!(delta.is_finite() && (-1.0..=10.0).contains(&delta), "--delta {delta}: must be in [-1, 10]");
    Ok(())
}

/// Every figure from runs already evaluated ([`run_of`]), in their order.
pub fn build_from(read: Vec<(Run, Vec<PlantSample>)>, gain_dir: &Path, delta: f64) -> anyhow::Result<Loaded> {
    check_delta(delta)?;
    let (runs, series): (Vec<Run>, Vec<Vec<PlantSample>>) = read.into_iter().unzip();
    let changes = changes(&runs);
    let report = Report {
        schema: SCHEMA.into(),
        provenance: provenance_of(&runs),
        settle_s: SETTLE_S,
        runs,
        changes,
        poles_zeros: poles_zeros(gain_dir, delta)?,
        fragility: None,
        paper_conditions: None,
    };
    Ok(Loaded { report, series })
}

/// ` (FAIL-SAFE N cycles: causes)` after the name of a run whose controller went fail-safe:
/// its figures are the passive car's, not its law's.
pub fn failsafe_mark(run: &Run) -> String {
    if run.daemon_failsafe_cycles > 0 {
        format!(" (FAIL-SAFE {} cycles: {})", run.daemon_failsafe_cycles, run.daemon_causes)
    } else {
        String::new()
    }
}

/// The comparison table for the terminal and the Markdown report.
pub fn table(r: &Report) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| controller | lat. max m/s² | lat. r.m.s. m/s² | Sperling | EN 12299 N_y | yaw max rad/s² | yaw r.m.s. rad/s² | roll max rad/s² | roll r.m.s. rad/s² |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    for run in &r.runs {
        let [l, y, ro] = [&run.motions[0], &run.motions[1], &run.motions[2]];
        let _ = writeln!(
            s,
            "| {}{} | {:.4} | {:.4} | {:.3} | {:.3} ({}) | {:.4} | {:.4} | {:.4} | {:.4} |",
            run.label,
            failsafe_mark(run),
            l.max_abs,
            l.rms,
            l.sperling.unwrap_or(f64::NAN),
            l.en12299.unwrap_or(f64::NAN),
            l.en12299_class.as_deref().unwrap_or("-"),
            y.max_abs,
            y.rms,
            ro.max_abs,
            ro.rms
        );
    }
    if !r.changes.is_empty() {
        let _ = writeln!(s, "\nChange against passive (negative = better), as in the paper's Tables 1–3:\n");
        let _ = writeln!(
            s,
            "| controller | lat. max | lat. r.m.s. | Sperling | yaw max | yaw r.m.s. | roll max | roll r.m.s. |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
        for c in r.changes.chunks(3) {
            let mark = r.runs.iter().find(|run| run.label == c[0].controller).map(failsafe_mark).unwrap_or_default();
            let _ = writeln!(
                s,
                "| {}{mark} | {:+.2} % | {:+.2} % | {:+.2} % | {:+.2} % | {:+.2} % | {:+.2} % | {:+.2} % |",
                c[0].controller,
                c[0].max_pct,
                c[0].rms_pct,
                c[0].sperling_pct.unwrap_or(f64::NAN),
                c[1].max_pct,
                c[1].rms_pct,
                c[2].max_pct,
                c[2].rms_pct
            );
        }
    }
    s
}

/// The lateral r.m.s. per octave band of every run, and each band's change against passive:
/// where in frequency a law gains or loses.
pub fn octave_table(r: &Report) -> String {
    let mut s = String::new();
    let edges = metrics::OCTAVE_EDGES_HZ;
    let head: Vec<String> = edges.windows(2).map(|b| format!("{}–{} Hz", b[0], b[1])).collect();
    let _ = writeln!(s, "## Lateral acceleration by octave band (r.m.s., m/s²; change against passive)\n");
    let _ = writeln!(s, "| controller | {} |", head.join(" | "));
    let _ = writeln!(s, "|---|{}", "---|".repeat(head.len()));
    let base = r.runs.iter().find(|run| run.controller == "passive").map(|run| &run.motions[0].octave_rms);
    for run in &r.runs {
        let bands = &run.motions[0].octave_rms;
        let cells: Vec<String> = bands
            .iter()
            .enumerate()
            .map(|(k, v)| match base.and_then(|b| b.get(k)) {
                Some(&b) if run.controller != "passive" && b > 0.0 => {
                    format!("{v:.4} ({:+.1} %)", metrics::change(b, *v))
                }
                _ => format!("{v:.4}"),
            })
            .collect();
        let _ = writeln!(s, "| {} | {} |", run.label, cells.join(" | "));
    }
    s.push('\n');
    s
}

fn cfmt(v: &[f64; 2]) -> String {
    if v[1].abs() < 1e-9 { format!("{:.4}", v[0]) } else { format!("{:.4}{:+.4}i", v[0], v[1]) }
}

/// Writes a report file whole or not at all ([`fileio::write_atomic`]), the path in the error.
fn put(path: std::path::PathBuf, contents: impl AsRef<[u8]>) -> anyhow::Result<()> {
    fileio::write_atomic(&path, contents).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

/// Writes report.json, report.md and the SVGs into `dir`; returns the Markdown.
pub fn write(l: &Loaded, dir: &Path, command: &str) -> anyhow::Result<String> {
    std::fs::create_dir_all(dir).map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?;
    let r = &l.report;
    put(dir.join("report.json"), serde_json::to_string_pretty(r)? + "\n")?;
    write_plots(l, dir)?;
    let md = markdown(r, command);
    if let Some(f) = &r.fragility {
        crate::study::fragility::write(f, dir, command)?;
    }
    put(dir.join("report.md"), &md)?;
    put(dir.join("report.html"), html::render(&md, dir, "railrig ride-comfort report")?)?;
    Ok(md)
}

/// The time series (a 10 s zoom, named as one) and the lateral PSD (log frequency, the comfort
/// band shaded).
fn time_and_psd_plots(l: &Loaded, dir: &Path, names: &[&str]) -> anyhow::Result<()> {
    // Time series: 10 s after the settle time, every 5th sample.
    let ts = |f: fn(&PlantSample) -> f64| -> Vec<svg::Series<'_>> {
        l.series
            .iter()
            .zip(names)
            .map(|(p, n)| svg::Series {
                name: n,
                points: p
                    .iter()
                    .take(10_000)
                    .enumerate()
                    .step_by(5)
                    .map(|(k, s)| (SETTLE_S + k as f64 / FS, f(s)))
                    .collect(),
            })
            .collect()
    };
    // The window is a zoom, and says so: 10 s from the end of the settle time, of the whole run.
    let run_s = SETTLE_S + l.series.iter().map(Vec::len).max().unwrap_or(0) as f64 / FS;
    let zoom = |what: &str| {
        format!("Car-body {what} acceleration, zoom: {SETTLE_S}–{} s of the {run_s:.0} s run", SETTLE_S + 10.0)
    };
    put(
        dir.join("lateral_time.svg"),
        svg::plot(&zoom("lateral"), "t (s)", "lateral acceleration (m/s²)", &ts(|s| s.lateral_mps2), false, false),
    )?;
    put(
        dir.join("yaw_time.svg"),
        svg::plot(&zoom("yaw"), "t (s)", "yaw acceleration (rad/s²)", &ts(|s| s.yaw_radps2), false, false),
    )?;
    put(
        dir.join("roll_time.svg"),
        svg::plot(&zoom("roll"), "t (s)", "roll acceleration (rad/s²)", &ts(|s| s.roll_radps2), false, false),
    )?;
    let psd: Vec<svg::Series<'_>> = l
        .series
        .iter()
        .zip(names)
        .map(|(p, n)| {
            let x: Vec<f64> = p.iter().map(|s| s.lateral_mps2).collect();
            svg::Series {
                name: n,
                points: metrics::psd_hz(&x, FS).into_iter().filter(|(f, _)| (0.1..=50.0).contains(f)).collect(),
            }
        })
        .collect();
    let psd_axes = svg::Axes {
        log_x: true,
        log_y: true,
        shade: Some((0.5, 10.0, "0.5–10 Hz: Sperling / EN 12299 comfort band")),
        ..Default::default()
    };
    put(
        dir.join("lateral_psd.svg"),
        svg::plot_with(
            "PSD of the car-body lateral acceleration (Welch)",
            "f (Hz, log)",
            "PSD ((m/s²)²/Hz)",
            &psd,
            &psd_axes,
        ),
    )?;
    Ok(())
}

/// The report's SVG plots: time series, PSD, distribution, the nonfragile loops' poles.
fn write_plots(l: &Loaded, dir: &Path) -> anyhow::Result<()> {
    let r = &l.report;
    let names: Vec<&str> = r.runs.iter().map(|x| x.label.as_str()).collect();
    time_and_psd_plots(l, dir, &names)?;
    let hist: Vec<svg::Series<'_>> = r
        .runs
        .iter()
        .map(|run| {
            let d = &run.motions[0].distribution;
            let total = d.counts.iter().sum::<u64>().max(1) as f64;
            let w = d.edges.get(1).zip(d.edges.first()).map_or(1.0, |(a, b)| a - b);
            svg::Series {
                name: &run.label,
                points: d
                    .counts
                    .iter()
                    .enumerate()
                    .map(|(k, c)| (0.5 * (d.edges[k] + d.edges[k + 1]), *c as f64 / total / w))
                    .collect(),
            }
        })
        .collect();
    put(
        dir.join("lateral_hist.svg"),
        svg::plot(
            "Distribution of the lateral acceleration",
            "lateral acceleration (m/s²)",
            "density (1/(m/s²))",
            &hist,
            false,
            false,
        ),
    )?;
    for sub in ["yaw", "lateral"] {
        let mut series = Vec::new();
        let labels: Vec<String> = r
            .poles_zeros
            .iter()
            .filter(|p| p.gain_file.contains(sub) && p.gain_file.starts_with("nonfragile"))
            .map(|p| format!("poles δ={}", p.delta))
            .collect();
        for (k, p) in r
            .poles_zeros
            .iter()
            .filter(|p| p.gain_file.contains(sub) && p.gain_file.starts_with("nonfragile"))
            .enumerate()
        {
            series.push(svg::Series { name: &labels[k], points: p.poles.iter().map(|z| (z[0], z[1])).collect() });
        }
        put(
            dir.join(format!("poles_{sub}.svg")),
            svg::plot_with(
                &format!("Nonfragile H∞ {sub} loop poles (×), K and K(1+δ)"),
                "Re s (1/s)",
                "Im s (rad/s)",
                &series,
                &svg::Axes { scatter: true, crosses: true, origin: true, ..Default::default() },
            ),
        )?;
    }
    Ok(())
}

/// `report.md`: the tables of every figure, the plots by name, the optional sections.
fn markdown(r: &Report, command: &str) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# railrig ride-comfort report\n");
    let _ = writeln!(md, "Regenerate: `{command}`\n");
    if let Some(run) = r.runs.first() {
        let noise = if run.noise_seed.is_empty() || run.noise_seed == run.seed {
            String::new()
        } else {
            format!(" (sensor noise seed {})", run.noise_seed)
        };
        let _ = writeln!(
            md,
            "Track `{}`, seed {}{noise}, {} km/h; {} samples per run after dropping the first {} s. Accelerations are the emulated car body's true motion at the CG (`/plant/body`).\n",
            run.track, run.seed, run.speed_kmh, run.samples, r.settle_s
        );
    }
    md.push_str(&table(r));
    md.push_str(&verdict_table(r));
    let _ = writeln!(
        md,
        "\n![lateral](lateral_time.svg)\n\n![yaw](yaw_time.svg)\n\n![roll](roll_time.svg)\n\n![psd](lateral_psd.svg)\n\n![hist](lateral_hist.svg)\n"
    );
    md.push_str(&octave_table(r));
    md.push_str(&spectra_table(r));
    md.push_str(&poles_table(r));
    if let Some(p) = &r.provenance {
        md.push('\n');
        md.push_str(&p.markdown());
    }
    if let Some(t) = &r.paper_conditions {
        let _ = writeln!(md, "\n## Paper conditions (Table 1)\n");
        md.push_str(&crate::study::paper::table(t));
    }
    if let Some(f) = &r.fragility {
        let _ = writeln!(md, "\n## Fragility in the closed loop\n");
        md.push_str(&crate::study::fragility::table(f));
        let _ = writeln!(md, "\n![Sperling index per class draw](fragility_sperling.svg)");
    }
    md
}

/// Each run's running-stability verdict, criterion by criterion (figure against limit).
fn verdict_table(r: &Report) -> String {
    let mut md = String::new();
    if r.runs.iter().all(|run| run.verdict.is_none()) {
        return md;
    }
    let _ = writeln!(
        md,
        "\nRunning stability, EN 14363 (100 m sliding r.m.s. at f0 ± 2 Hz, worst wheelset and bogie) and railrig's flange-contact indicator (a warning):\n"
    );
    let _ = writeln!(
        md,
        "| controller | verdict | track-shift force kN (limit) | bogie-frame accel. m/s² (limit) | flange contact, share of 100 m (warning at) |\n|---|---|---|---|---|"
    );
    for run in &r.runs {
        let Some(v) = &run.verdict else { continue };
        let cell = |name: &str, digits: usize| {
            v.criteria.iter().find(|c| c.name == name).map_or("-".to_string(), |c| {
                let f0 = c.f0_hz.map(|f| format!(" at {f:.2} Hz")).unwrap_or_default();
                let mark = if c.exceeded { " **over**" } else { "" };
                format!("{:.digits$} ({:.digits$}){f0}, {}{mark}", c.figure, c.limit, c.at)
            })
        };
        let warn = if v.warnings.is_empty() { "" } else { " (warning)" };
        let _ = writeln!(
            md,
            "| {} | {}{warn} | {} | {} | {} |",
            run.label,
            v.running_stability,
            cell("track_shift_force", 1),
            cell("bogie_frame_acceleration", 2),
            cell("sustained_flange_contact", 3)
        );
    }
    md
}

/// The lateral motion's spectra, wavelet packets and distribution, one row per run.
fn spectra_table(r: &Report) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "## Spectra, wavelet packets, distribution (lateral)\n");
    let _ = writeln!(
        md,
        "| controller | FFT max m/s² @ Hz | PSD max (m/s²)²/Hz @ Hz | packet energy 0–62.5 Hz | reconstruction error | mean | std | skewness | kurtosis | Jarque–Bera |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|");
    for run in &r.runs {
        let m = &run.motions[0];
        let d = &m.distribution;
        let _ = writeln!(
            md,
            "| {} | {:.4} @ {:.2} | {:.3e} @ {:.2} | {:.4} | {:.1e} | {:.2e} | {:.4} | {:.3} | {:.3} | {:.1} |",
            run.label,
            m.fft_max[0],
            m.fft_max[1],
            m.psd_max[0],
            m.psd_max[1],
            m.wavelet_energy.first().copied().unwrap_or(0.0),
            m.wavelet_reconstruction_error,
            d.mean,
            d.std,
            d.skewness,
            d.kurtosis,
            d.jarque_bera
        );
    }
    md
}

/// Tables 4–6: the design-model loops' poles and zeros, with and without the gain scaled.
fn poles_table(r: &Report) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "\n## Closed-loop poles and zeros of the design models (Tables 4–6)\n");
    let _ = writeln!(md, "![poles yaw](poles_yaw.svg)\n\n![poles lateral](poles_lateral.svg)\n");
    let _ = writeln!(md, "| gain file | δ | largest Re(p) | poles | zeros w → acceleration |");
    let _ = writeln!(md, "|---|---|---|---|---|");
    for p in &r.poles_zeros {
        let poles: Vec<String> = p.poles.iter().map(cfmt).collect();
        let zeros: Vec<String> = p.zeros.iter().map(cfmt).collect();
        // A gain scaled by 1 + δ may leave the design model unstable (a fragile design): said
        // here, not left to the reader of the pole list.
        let re = p.poles.iter().map(|z| z[0]).fold(f64::NEG_INFINITY, f64::max);
        let verdict = if re < 0.0 { format!("{re:.4}") } else { format!("**{re:+.4} (unstable)**") };
        let _ =
            writeln!(md, "| {} | {} | {verdict} | {} | {} |", p.gain_file, p.delta, poles.join(", "), zeros.join(", "));
    }
    md
}
