//! The `gains` commands as library functions (the binary is wiring): each returns the text it
//! prints, and writes files only after everything succeeded.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use nalgebra::DMatrix;

use crate::analysis::{self, Fragility};
use crate::class::{ControllerKind, PerturbationClass};
use crate::gainfile::{GainFile, LoadedGains};
use crate::model::{DesignModel, Subsystem, Weights};
use crate::params::DesignParams;
use crate::synth::{SynthesisSettings, design};

/// How the nonfragile perturbation class is sized.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ClassSize {
    /// h in newtons.
    Newtons(f64),
    /// h = factor × the stability radius of the regular design with the same weights.
    RadiusFactor(f64),
}

/// Default class size of the checked-in nonfragile gains: 0.2 × the regular design's stability
/// radius: the regular design loses its γ in it, the nonfragile one keeps it (docs/gains.md).
pub const DEFAULT_RADIUS_FACTOR: f64 = 0.2;

/// Everything `gains design` needs.
#[derive(Debug, Clone)]
pub struct DesignRequest {
    /// Vehicle file.
    pub vehicle: PathBuf,
    /// Law.
    pub kind: ControllerKind,
    /// Subsystem.
    pub subsystem: Subsystem,
    /// Weights.
    pub weights: Weights,
    /// Settings.
    pub settings: SynthesisSettings,
    /// Class size (nonfragile).
    pub class: ClassSize,
}

fn fmt_row(m: &DMatrix<f64>) -> String {
    let v: Vec<String> = m.iter().map(|x| format!("{x:.6e}")).collect();
    format!("[{}]", v.join(", "))
}

fn fmt_c(z: &nalgebra::Complex<f64>) -> String {
    if z.im.abs() < 1e-9 { format!("{:.4}", z.re) } else { format!("{:.4}{:+.4}i", z.re, z.im) }
}

/// Designs and returns the gain file plus a summary.
pub fn run_design(req: &DesignRequest) -> anyhow::Result<(GainFile, String)> {
    let params = DesignParams::from_vehicle_file(&req.vehicle)?;
    let model = DesignModel::new(req.subsystem, &params, req.weights);
    let mut out = String::new();
    let class = match req.kind {
        ControllerKind::HInf => None,
        ControllerKind::NonfragileHInf => {
            let h = match req.class {
                ClassSize::Newtons(h) => h,
                ClassSize::RadiusFactor(f) => {
                    let reg = design(&model, ControllerKind::HInf, None, req.settings)?;
                    let r = analysis::stability_radius(&model, &reg.K, &PerturbationClass::weighting(&model))
                        .ok_or_else(|| anyhow::anyhow!("no stability radius for a multi-input model"))?;
                    writeln!(out, "regular design's stability radius: {:.1} N (class h = {f} x radius)", r.radius)?;
                    f * r.radius
                }
            };
            anyhow::ensure!(h.is_finite() && h > 0.0, "perturbation size h must be finite and > 0, got {h}");
            Some(PerturbationClass::scaled_ball(&model, h))
        }
    };
    let d = design(&model, req.kind, class.as_ref(), req.settings)?;
    let file = GainFile::from_design(&d, &params.fingerprint(), &req.vehicle.display().to_string());
    writeln!(
        out,
        "{} {}: gamma {:.6} (gamma_min {:.6}), K = {} N per state unit",
        d.kind.name(),
        req.subsystem.name(),
        d.gamma,
        d.gamma_min,
        fmt_row(&d.K)
    )?;
    writeln!(
        out,
        "certified: largest LMI eigenvalue {:.3e}, margin {:.0e}; verified H-inf norm {:.6} at {:.3} rad/s; stability radius {:.1} N",
        d.lmi_max_eig,
        d.settings.margin,
        file.verification.hinf_norm,
        file.verification.peak_radps,
        file.verification.stability_radius_n
    )?;
    if let (Some(e), Some(c)) = (d.epsilon, &d.class) {
        writeln!(
            out,
            "nonfragile against dK = H F E, |F| <= 1: H = {:.1} N, E = diag(1/x_typ), epsilon {e:.4}",
            c.H[(0, 0)]
        )?;
    }
    Ok((file, out))
}

/// `gains check`: re-verifies a file and prints its figures.
pub fn run_check(path: &Path, vehicle: Option<&Path>, samples: usize) -> anyhow::Result<String> {
    let fp = vehicle.map(|v| DesignParams::from_vehicle_file(v).map(|p| p.fingerprint())).transpose()?;
    let g = GainFile::load(path, fp.as_deref())?;
    let mut out = String::new();
    let m = &g.model;
    let (a, b, c, d) = m.closed_loop(&g.K);
    let norm = analysis::hinf_norm(&a, &b, &c, &d).ok_or_else(|| anyhow::anyhow!("closed loop unstable"))?;
    anyhow::ensure!(
        norm.value <= g.gamma * (1.0 + 1e-9),
        "verified norm {} exceeds the certified gamma {}",
        norm.value,
        g.gamma
    );
    writeln!(out, "{}: {} {} — valid", path.display(), g.file.kind, g.file.subsystem)?;
    writeln!(out, "  gamma (certified)     {:.6}", g.gamma)?;
    writeln!(out, "  H-inf norm (verified) {:.6} at {:.3} rad/s", norm.value, norm.peak_radps)?;
    let passive = analysis::hinf_norm(&m.A, &m.B1, &m.C, &m.D1).map_or(f64::NAN, |h| h.value);
    writeln!(out, "  passive H-inf norm    {passive:.6}")?;
    writeln!(out, "  K                     {} N per ({})", fmt_row(&g.K), g.file.states.join(", "))?;
    let poles: Vec<String> = analysis::eigenvalues(&a).iter().map(fmt_c).collect();
    writeln!(out, "  closed-loop poles     {}", poles.join(", "))?;
    if let Some(z) = analysis::siso_zeros(&a, &b, &c.rows(0, 1).into_owned(), d[(0, 0)]) {
        let z: Vec<String> = z.iter().map(fmt_c).collect();
        writeln!(out, "  zeros w -> accel      {}", z.join(", "))?;
    }
    let e = PerturbationClass::weighting(m);
    if let Some(r) = analysis::stability_radius(m, &g.K, &e) {
        writeln!(
            out,
            "  stability radius      {:.1} N (dK = {}, pole crosses at {:.3} rad/s)",
            r.radius,
            fmt_row(&r.delta_k),
            r.crossing_radps
        )?;
    }
    let (h, e) = class_of(&g);
    let f = analysis::fragility(m, &g.K, &h, &e, samples, 1);
    write!(out, "{}", fragility_lines(&f, h[(0, 0)]))?;
    Ok(out)
}

fn class_of(g: &LoadedGains) -> (DMatrix<f64>, DMatrix<f64>) {
    match (&g.H, &g.E) {
        (Some(h), Some(e)) => (h.clone(), e.clone()),
        _ => {
            let e = PerturbationClass::weighting(&g.model);
            let r = analysis::stability_radius(&g.model, &g.K, &e).map_or(1.0, |r| r.radius);
            (DMatrix::from_element(1, 1, DEFAULT_RADIUS_FACTOR * r), e)
        }
    }
}

fn fragility_lines(f: &Fragility, h: f64) -> String {
    format!(
        "  fragility, dK = H F E with H = {h:.1} N, {} samples + worst-case search: stable {:.1} %, worst pole real part {:+.4}, worst H-inf norm {:.4}\n",
        f.samples,
        100.0 * f.stable_fraction,
        f.worst_max_real,
        f.worst_norm
    )
}

/// `gains fragility`: sampled/worst-case class and gain-scaling sweep as a table.
pub fn run_fragility(path: &Path, samples: usize, seed: u64, h: Option<f64>) -> anyhow::Result<String> {
    let g = GainFile::load(path, None)?;
    let (mut hm, e) = class_of(&g);
    if let Some(h) = h {
        hm = DMatrix::from_element(1, 1, h);
    }
    let mut out = String::new();
    writeln!(out, "{}: {} {}", path.display(), g.file.kind, g.file.subsystem)?;
    let f = analysis::fragility(&g.model, &g.K, &hm, &e, samples, seed);
    write!(out, "{}", fragility_lines(&f, hm[(0, 0)]))?;
    writeln!(out, "  gain scaling K(1 + d):")?;
    writeln!(out, "  {:>7} {:>12} {:>12}", "d", "max Re(p)", "H-inf norm")?;
    let deltas = [-0.9, -0.75, -0.5, -0.25, -0.1, 0.0, 0.1, 0.25, 0.5, 1.0, 2.0, 5.0];
    for (d, fig) in analysis::gain_sweep(&g.model, &g.K, &deltas) {
        let n = fig.hinf.map_or("unstable".to_string(), |h| format!("{h:.4}"));
        writeln!(out, "  {d:>7.2} {:>12.4} {n:>12}", fig.max_real)?;
    }
    Ok(out)
}

/// The checked-in gain files: (file name, kind, subsystem).
pub const DEFAULT_SET: [(&str, ControllerKind, Subsystem); 4] = [
    ("hinf_yaw.toml", ControllerKind::HInf, Subsystem::Yaw),
    ("hinf_lateral.toml", ControllerKind::HInf, Subsystem::Lateral),
    ("nonfragile_yaw.toml", ControllerKind::NonfragileHInf, Subsystem::Yaw),
    ("nonfragile_lateral.toml", ControllerKind::NonfragileHInf, Subsystem::Lateral),
];

/// `gains regenerate`: designs the default set and writes it (all four, or none).
pub fn run_regenerate(vehicle: &Path, out_dir: &Path) -> anyhow::Result<String> {
    let mut out = String::new();
    let mut files = Vec::new();
    for (name, kind, subsystem) in DEFAULT_SET {
        let req = DesignRequest {
            vehicle: vehicle.to_path_buf(),
            kind,
            subsystem,
            weights: Weights::default(),
            settings: SynthesisSettings::default(),
            class: ClassSize::RadiusFactor(DEFAULT_RADIUS_FACTOR),
        };
        let (file, summary) = run_design(&req)?;
        writeln!(out, "{name}:\n{summary}")?;
        files.push((out_dir.join(name), file));
    }
    std::fs::create_dir_all(out_dir)?;
    for (path, file) in files {
        file.save(&path)?;
    }
    Ok(out)
}
