//! The `gains` commands as library functions (the binary is wiring): each returns the text it
//! prints, and writes files only after everything succeeded.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use nalgebra::DMatrix;

use crate::analysis::{self, Fragility};
use crate::class::{ControllerKind, PerturbationClass};
use crate::gainfile::{GainFile, LoadedGains};
use crate::model::{DesignModel, Subsystem, Weights};
use crate::params::{DesignParams, Setting};
use crate::synth::{SynthesisSettings, design};

/// How the nonfragile perturbation class is sized.
#[derive(Debug, Clone, PartialEq)]
pub enum ClassSize {
    /// H = h (one column), in newtons.
    Newtons(f64),
    /// H = factor × the stability radius (in E's norm) of the reference regular design: same
    /// model, ρ and x_typ, the default back-off ([`SynthesisSettings::default`]), whatever the
    /// nonfragile design's own back-off.
    RadiusFactor(f64),
    /// Relative gain errors: each entry of the reference regular design's gain off by up to
    /// `fraction` of itself (jointly, in the ellipsoid ‖F‖ ≤ 1): E = diag(|K_ref|)/1 kN and
    /// H = fraction × 1 kN, so dK_j = fraction·F_j·|K_ref,j|. The reference is the regular
    /// design of the same model and ρ at `reference_backoff` with the request's second stage
    /// (for the checked-in set: the checked-in regular file's gain). An implementation error is
    /// relative to the coefficient it corrupts, which the typical-amplitude class is not: its
    /// comfort-filter entries reach 1.7 times the gains themselves (docs/gains.md).
    Relative {
        /// The largest relative error, > 0.
        fraction: f64,
        /// Back-off of the reference regular design.
        reference_backoff: f64,
    },
    /// H and E as the user states them (a class file); E here overrides [`ClassWeighting`].
    Matrices {
        /// m × k, N.
        h: DMatrix<f64>,
        /// k' × n, per state unit (`None`: from the weighting).
        e: Option<DMatrix<f64>>,
    },
}

/// The class's E when the user does not give a matrix.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ClassWeighting {
    /// E = diag(1/x_typ): unit-consistent, gain errors of about h newtons at ride amplitudes.
    #[default]
    Typical,
    /// E = I: h newtons per SI state unit (mixes units, as the paper states its class).
    Identity,
}

/// The force unit of a relative class (1 kN): E = diag(|K_ref|)/unit, H = fraction × unit.
pub const RELATIVE_CLASS_UNIT_N: f64 = 1e3;

/// The relative class of a reference gain (one row): E = diag(|K_ref|)/1 kN, H = fraction × 1 kN.
/// Refused if an entry of K_ref is zero or not finite (E would be singular in that direction,
/// and the class would hold no error of it).
pub fn relative_class(k_ref: &DMatrix<f64>, fraction: f64) -> anyhow::Result<(DMatrix<f64>, DMatrix<f64>)> {
    anyhow::ensure!(
        k_ref.nrows() == 1,
        "a relative class is for one input; the reference gain has {} rows",
        k_ref.nrows()
    );
    if let Some((j, k)) = k_ref.iter().enumerate().find(|(_, k)| !(k.is_finite() && **k != 0.0)) {
        anyhow::bail!("the reference gain's entry {j} is {k}: a relative class needs every entry finite and non-zero");
    }
    let e = DMatrix::from_diagonal(&k_ref.row(0).transpose().map(|k| k.abs() / RELATIVE_CLASS_UNIT_N));
    Ok((e, DMatrix::from_element(1, 1, fraction * RELATIVE_CLASS_UNIT_N)))
}

/// Reads a class file: TOML with `H = [[...]]` (N, one row per input) and optionally
/// `E = [[...]]` (per state unit, one column per state).
pub fn read_class_file(path: &Path) -> anyhow::Result<(DMatrix<f64>, Option<DMatrix<f64>>)> {
    #[derive(serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(non_snake_case)]
    struct ClassFile {
        H: Vec<Vec<f64>>,
        E: Option<Vec<Vec<f64>>>,
    }
    let text =
        fileio::read_text(path, fileio::TEXT_MAX_BYTES).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let f: ClassFile = fileio::parse_toml(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let to_m = |name: &str, rows: &[Vec<f64>]| -> anyhow::Result<DMatrix<f64>> {
        let c = rows.first().map_or(0, Vec::len);
        anyhow::ensure!(
            !rows.is_empty() && c > 0 && rows.iter().all(|r| r.len() == c),
            "{}: {name} must be a non-empty rectangular matrix",
            path.display()
        );
        anyhow::ensure!(
            rows.iter().flatten().all(|x| x.is_finite()),
            "{}: {name} has non-finite entries",
            path.display()
        );
        Ok(DMatrix::from_fn(rows.len(), c, |i, j| rows[i][j]))
    };
    Ok((to_m("H", &f.H)?, f.E.as_deref().map(|e| to_m("E", e)).transpose()?))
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
    /// The class's E unless a class file gives one.
    pub weighting: ClassWeighting,
    /// Typical state amplitudes (None: the vehicle file's `[design]` section, else the built-in).
    pub x_typ: Option<Vec<f64>>,
    /// The actuator setting (which passive damping the model keeps).
    pub setting: Setting,
    /// Frequency shaping (a comfort-weighted design), or the paper's unweighted models.
    pub shaping: Option<crate::model::Shaping>,
}

/// The weighting matrix E of a model for a choice.
pub fn weighting_matrix(model: &DesignModel, w: ClassWeighting) -> DMatrix<f64> {
    match w {
        ClassWeighting::Typical => PerturbationClass::weighting(model),
        ClassWeighting::Identity => DMatrix::identity(model.n(), model.n()),
    }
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
    let params = DesignParams::from_vehicle_file_for(&req.vehicle, req.setting)?;
    let mut model = DesignModel::new(req.subsystem, &params, req.weights);
    let x_typ = match &req.x_typ {
        Some(x) => Some(x.clone()),
        None => crate::params::typical_state_from_vehicle_file(&req.vehicle, req.subsystem)?,
    };
    if let Some(x) = x_typ {
        model = model.with_typical_state(&x)?;
    }
    if let Some(s) = req.shaping {
        model = model.shaped(s)?;
    }
    let mut out = String::new();
    let class = class_for(req, &model, &mut out)?;
    let d = match design(&model, req.kind, class.as_ref(), req.settings) {
        Ok(d) => d,
        // Only a verified infeasibility of stage one says the class is too large; numerical
        // trouble says so itself (`DesignError::Numerical`), with every scaling tried.
        Err(e) if e.is_infeasible() && class.is_some() => {
            let size = class.as_ref().map_or(0.0, PerturbationClass::size_n);
            anyhow::bail!(
                "infeasible: no gain is certified for a class of size |H| = {size:.1} N with this model and rho (the solver's infeasibility certificate checked); try a smaller --h-radius or --h, or a larger --rho; solver: {e}"
            )
        }
        Err(e) if e.is_infeasible() => {
            anyhow::bail!(
                "infeasible: no gain reaches any gamma for this model (the solver's infeasibility certificate checked): {e}"
            )
        }
        Err(e) => return Err(e.into()),
    };
    let file = GainFile::from_design(&d, &params.fingerprint(), &req.vehicle.display().to_string(), req.setting);
    write_design_report(req, &d, &file, &mut out)?;
    Ok((file, out))
}

/// The nonfragile class a request sizes (`None` for a regular design), with what sized it
/// written to `out` (the reference design and its stability radius).
fn class_for(req: &DesignRequest, model: &DesignModel, out: &mut String) -> anyhow::Result<Option<PerturbationClass>> {
    Ok(match req.kind {
        ControllerKind::HInf => None,
        ControllerKind::NonfragileHInf => {
            let (h, e) = match &req.class {
                ClassSize::Newtons(h) => {
                    anyhow::ensure!(h.is_finite() && *h > 0.0, "--h must be finite and > 0 N, got {h}");
                    (DMatrix::from_element(1, 1, *h), weighting_matrix(model, req.weighting))
                }
                ClassSize::RadiusFactor(f) => {
                    anyhow::ensure!(f.is_finite() && *f > 0.0, "--h-radius must be finite and > 0, got {f}");
                    let e = weighting_matrix(model, req.weighting);
                    let reference = SynthesisSettings {
                        max_typical_force_n: req.settings.max_typical_force_n,
                        ..Default::default()
                    };
                    let reg = design(model, ControllerKind::HInf, None, reference)?;
                    let r = analysis::stability_radius(model, &reg.K, &e)
                        .ok_or_else(|| anyhow::anyhow!("no stability radius for a multi-input model"))?;
                    writeln!(
                        out,
                        "reference regular design (rho {}, back-off {}, same E): stability radius {:.1} N; class h = {f} x radius",
                        req.weights.rho, reference.backoff, r.radius
                    )?;
                    // The open loop's own radius in the same norm: a class beyond it holds errors
                    // that destabilise even K = 0, and only a stiffening gain can be nonfragile.
                    if let Some(p) = analysis::stability_radius(model, &DMatrix::zeros(1, model.n()), &e) {
                        writeln!(
                            out,
                            "the model without control (K = 0): stability radius {:.1} N in the same norm",
                            p.radius
                        )?;
                    }
                    (DMatrix::from_element(1, 1, f * r.radius), e)
                }
                ClassSize::Relative { fraction, reference_backoff } => {
                    anyhow::ensure!(
                        fraction.is_finite() && *fraction > 0.0,
                        "--h-relative must be finite and > 0, got {fraction}"
                    );
                    let reference = SynthesisSettings {
                        backoff: *reference_backoff,
                        h2_descent: crate::synth::H2Descent::Off,
                        body_velocity_scale: 1.0,
                        ..req.settings
                    };
                    let reg = design(model, ControllerKind::HInf, None, reference)?;
                    let (e, h) = relative_class(&reg.K, *fraction)?;
                    let r = analysis::stability_radius(model, &reg.K, &e)
                        .ok_or_else(|| anyhow::anyhow!("no stability radius for a multi-input model"))?;
                    writeln!(
                        out,
                        "reference regular design (rho {}, back-off {reference_backoff}, {} stage): K_ref = {} N per state unit; class: each entry off by up to {fraction} of |K_ref| (H = {:.1} N, E = diag(|K_ref|)/1 kN); the reference's own stability radius in that norm {:.1} N ({:.3} of K_ref)",
                        req.weights.rho,
                        req.settings.objective.name(),
                        fmt_row(&reg.K),
                        h[(0, 0)],
                        r.radius,
                        r.radius / RELATIVE_CLASS_UNIT_N
                    )?;
                    (h, e)
                }
                ClassSize::Matrices { h, e } => {
                    (h.clone(), e.clone().unwrap_or_else(|| weighting_matrix(model, req.weighting)))
                }
            };
            let c = PerturbationClass { H: h, E: e };
            c.check(model)?;
            Some(c)
        }
    })
}

/// A design's figures as `gains design` prints them: γ and K, the certificate, the verified
/// norm, and what the LPV, mixed H2, descent, derating and nonfragile stages gave.
fn write_design_report(
    req: &DesignRequest,
    d: &crate::synth::Design,
    file: &GainFile,
    out: &mut String,
) -> anyhow::Result<()> {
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
        "certified: largest LMI eigenvalue {:.3e}, smallest of X {:.3e}: holds with margin {:.1e} (constraint margin {:.0e}); gain makes {:.0} N at x_typ",
        d.lmi_max_eig, d.x_min_eig, d.certified_margin, d.settings.margin, d.typical_force_n
    )?;
    if d.output_scale != 1.0 {
        writeln!(
            out,
            "solved with the outputs in units of {:e} (z / {:e}, gamma / {:e}): unscaled, the solver stopped without a certified solution",
            d.output_scale, d.output_scale, d.output_scale
        )?;
    }
    writeln!(
        out,
        "verified H-inf norm {:.6} at {:.3} rad/s (Hamiltonian; dense sweep {:.6}); stability radius {:.1} N in E's norm",
        file.verification.hinf_norm,
        file.verification.peak_radps,
        {
            let (a, b, c, dd) = d.model.closed_loop(&d.K);
            analysis::sweep_norm(&a, &b, &c, &dd, 200).value
        },
        file.verification.stability_radius_n
    )?;
    if let (Some(k2), Some(hi)) = (&d.K_high, d.settings.lpv_rho_high) {
        let norms: Vec<String> = d.lpv_norms.iter().map(|x| format!("{x:.4}")).collect();
        writeln!(
            out,
            "LPV: K_high (rho {hi}, gamma_high {:.6}) = {} N per state unit; frozen norms at theta 0, 0.25, 0.5, 0.75, 1: [{}] <= gamma(theta) (all three LMIs certified)",
            d.gamma_high.unwrap_or(f64::NAN),
            fmt_row(k2),
            norms.join(", ")
        )?;
    }
    if let (Some(bound), Some(norm)) = (d.h2_bound, d.h2_norm) {
        // The H2 optimum on the same model (LQ, by the Riccati equation): how much of it the H∞
        // certificate at this γ leaves.
        let lq = crate::h2::lq_gain(&d.model).and_then(|k| {
            let (a, b, c, _) = d.model.closed_loop(&k);
            crate::h2::h2_norm(&a, &b, &c)
        });
        writeln!(
            out,
            "mixed H2/H-inf: H2 norm {norm:.6} (Gramian) <= certified bound {bound:.6}; the LQ optimum of this model {} (no H-inf bound)",
            lq.map_or("does not exist".into(), |x| format!("{x:.6}"))
        )?;
    }
    if let Some(s) = &d.descent {
        writeln!(
            out,
            "H2 descent: H2 norm {:.6} -> {:.6} (segment to the LQ gain certified up to t = {:.4}, then {} gradient steps; {} gain-fixed LMI solves, each certified at gamma {:.6})",
            s.h2_start, s.h2_end, s.segment_t, s.steps, s.solves, d.gamma
        )?;
    }
    if let Some(r) = &d.derate {
        writeln!(
            out,
            "body-velocity derating: gain {:.1} -> {:.1} N/(m/s) (scale {:.4} of the requested {:.4} certified), H2 norm {:.6} -> {:.6}; {} gain-fixed LMI solves, each certified at gamma {:.6}",
            r.gain_before, r.gain_after, r.reached, r.requested, r.h2_before, r.h2_after, r.solves, d.gamma
        )?;
    }
    if let (Some(e), Some(c)) = (d.epsilon, &d.class) {
        writeln!(
            out,
            "nonfragile against dK = H F E, |F| <= 1: |H| = {:.1} N ({:.2} x this design's own radius {:.1} N in E's norm), epsilon {e:.4}",
            c.size_n(),
            c.size_n() / file.verification.stability_radius_n,
            file.verification.stability_radius_n
        )?;
    }
    Ok(())
}

/// A scheduled file: every frozen loop K(θ) on a grid of 21 θ, by the Hamiltonian norm,
/// against γ(θ) — the LMI's claim, checked without the LMI. The line `gains check` prints, or
/// `None` for a file without a schedule.
fn verify_lpv(g: &crate::gainfile::LoadedGains) -> anyhow::Result<Option<String>> {
    let m = &g.model;
    if let (Some((k2, rho_high)), Some(l)) = (&g.K_high, &g.file.lpv) {
        let mut worst: f64 = 0.0;
        for i in 0..=20 {
            let th = i as f64 / 20.0;
            let mut mt = m.clone();
            mt.D[(1, 0)] = th * m.D[(1, 0)] + (1.0 - th) * rho_high;
            let (a, b, c, d) = mt.closed_loop(&(&g.K * th + k2 * (1.0 - th)));
            let bound = th * g.gamma + (1.0 - th) * l.gamma_high;
            let n = analysis::hinf_norm(&a, &b, &c, &d)
                .ok_or_else(|| anyhow::anyhow!("LPV: the frozen loop at theta {th} is unstable"))?;
            anyhow::ensure!(
                n.value <= bound * (1.0 + 1e-9),
                "LPV: the frozen loop at theta {th} has verified norm {:.6} above gamma(theta) {bound:.6}",
                n.value
            );
            worst = worst.max(n.value / bound);
        }
        return Ok(Some(format!(
            "  LPV                   gamma(theta) from {:.6} (theta 1) to {:.6} (theta 0, rho {rho_high}); 21 frozen loops verified, worst norm / gamma(theta) {worst:.4}",
            g.gamma, l.gamma_high
        )));
    }
    Ok(None)
}

/// The class `gains check` samples: the file's own (`H`, `E`), another nonfragile file's
/// (`--class-of`), with `--h` in place of `H` if given.
fn check_class(
    g: &crate::gainfile::LoadedGains,
    class_of: Option<&Path>,
    fp: Option<&str>,
    h: Option<f64>,
) -> anyhow::Result<(DMatrix<f64>, DMatrix<f64>)> {
    let (mut hm, e) = match class_of {
        None => file_class(g),
        // Another file's class (a regular file in its nonfragile sibling's class): the same
        // model's states, so its E applies.
        Some(other) => {
            let o = GainFile::load(other, fp)?;
            let (Some(oh), Some(oe)) = (&o.H, &o.E) else {
                anyhow::bail!("{}: --class-of needs a nonfragile file (one with H and E)", other.display())
            };
            anyhow::ensure!(
                o.file.states == g.file.states,
                "{}: --class-of file's states {:?} are not this file's {:?}",
                other.display(),
                o.file.states,
                g.file.states
            );
            (oh.clone(), oe.clone())
        }
    };
    if let Some(h) = h {
        anyhow::ensure!(h.is_finite() && h > 0.0 && h <= 1e12, "--h must be in (0, 1e12] N, got {h}");
        hm = DMatrix::from_element(1, 1, h);
    }
    Ok((hm, e))
}

/// The vehicle file a gain file records (`vehicle.source`, a path relative to the folder it
/// was designed in): looked up from the working directory, then from each folder above the
/// gain file, so that a checked-in file finds its vehicle from anywhere in the repository.
fn recorded_vehicle(gain_file: &Path, source: &str) -> Option<std::path::PathBuf> {
    let source = Path::new(source);
    if source.as_os_str().is_empty() {
        return None;
    }
    if source.is_absolute() {
        return source.is_file().then(|| source.to_path_buf());
    }
    let here = std::env::current_dir().ok();
    let above = gain_file.canonicalize().ok();
    here.iter()
        .map(|d| d.join(source))
        .chain(above.iter().flat_map(|p| p.ancestors().skip(1).map(|d| d.join(source))))
        .find(|p| p.is_file())
}

/// The file loaded against its vehicle (`--vehicle`, or the one it records, see
/// [`recorded_vehicle`]) in the setting it was designed for: the fingerprint and the stored
/// model checked. With the vehicle's fingerprint, and the line `gains check` prints about it.
fn load_against_vehicle(path: &Path, vehicle: Option<&Path>) -> anyhow::Result<(LoadedGains, Option<String>, String)> {
    let g = GainFile::load(path, None)?;
    let setting = Setting::parse(&g.file.vehicle.setting).ok_or_else(|| {
        anyhow::anyhow!("{}: vehicle.setting {:?} is not semi-active or active", path.display(), g.file.vehicle.setting)
    })?;
    let vehicle = vehicle.map(Path::to_path_buf).or_else(|| recorded_vehicle(path, &g.file.vehicle.source));
    let Some(v) = vehicle else {
        let line = format!(
            "  design model          not compared with a vehicle ({:?} not found): pass --vehicle FILE",
            g.file.vehicle.source
        );
        return Ok((g, None, line));
    };
    let params = DesignParams::from_vehicle_file_for(&v, setting)?;
    g.check_vehicle(&path.display().to_string(), &params)?;
    let line = format!("  design model          rebuilt from {} and equal to the stored one", v.display());
    Ok((g, Some(params.fingerprint()), line))
}

/// What designed the file, as `gains check` prints it.
fn recipe_line(g: &LoadedGains) -> String {
    match &g.file.recipe {
        Some(r) => format!("  designed by           {} (railrig {})", r.command, r.version),
        None => "  designed by           (not recorded: the file predates [recipe])".into(),
    }
}

/// `gains check`: re-verifies a file and prints its figures.
pub fn run_check(
    path: &Path,
    vehicle: Option<&Path>,
    samples: usize,
    seed: u64,
    h: Option<f64>,
    class_of: Option<&Path>,
) -> anyhow::Result<String> {
    anyhow::ensure!((1..=1_000_000).contains(&samples), "--samples must be in 1..=1000000, got {samples}");
    let (g, fp, model_line) = load_against_vehicle(path, vehicle)?;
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
    // The Hamiltonian answer against a method that shares nothing with it but σ_max(G(jω)).
    let sweep = analysis::sweep_norm(&a, &b, &c, &d, 200);
    anyhow::ensure!(
        sweep.value <= norm.value * (1.0 + 1e-6),
        "a frequency sweep finds {:.6} at {:.3} rad/s, above the Hamiltonian norm {:.6}: the norm is not verified",
        sweep.value,
        sweep.peak_radps,
        norm.value
    );
    let lpv_line = verify_lpv(&g)?;
    // The loader's own re-verification too: for a mixed H2/H∞ file it adds the H2 norm by the
    // Gramian against the certified bound, and by integration over frequency.
    let reverified = g.reverify(&path.display().to_string())?;
    writeln!(out, "{}: {} {} — valid", path.display(), g.file.kind, g.file.subsystem)?;
    writeln!(out, "{model_line}\n{}", recipe_line(&g))?;
    writeln!(
        out,
        "  typical force         {:.1} N (bound {:.1} N); pole condition {:.3e} (limit {:.0e})",
        analysis::norm2(&(&g.K * DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&g.model.x_typ)))),
        g.file.synthesis.max_typical_force_n,
        g.loop_condition(),
        crate::gainfile::MAX_POLE_CONDITION
    )?;
    // A design reproduces on its own BLAS kernel set only; the certificate does not depend on it.
    let here = crate::lmi::blas_config();
    match &g.file.solver.blas {
        Some(b) if *b != here => writeln!(
            out,
            "  designed under {b}; this process runs {here}: `gains regenerate` may move the gain (the certificate below does not depend on it)"
        )?,
        Some(b) => writeln!(out, "  designed under {b}, as this process runs")?,
        None => {}
    }
    if let Some(l) = lpv_line {
        writeln!(out, "{l}")?;
    }
    writeln!(out, "  gamma (certified)     {:.6}", g.gamma)?;
    writeln!(
        out,
        "  H-inf norm (verified) {:.6} at {:.3} rad/s (dense sweep {:.6})",
        norm.value, norm.peak_radps, sweep.value
    )?;
    if let (Some(bound), Some((gramian, by_frequency))) = (g.file.h2_bound, reverified.h2) {
        let how = if g.file.synthesis.body_velocity_scale.is_some() {
            "mixed H2/H-inf design, body-velocity gain derated; bound of the gain-fixed LMI, nominal loop"
        } else if g.file.synthesis.h2_descent.is_some() {
            "mixed H2/H-inf design moved on by the H2 descent; bound of the gain-fixed LMI, nominal loop"
        } else {
            "mixed H2/H-inf design, nominal loop"
        };
        writeln!(out, "  H2 bound (certified)  {bound:.6} ({how})")?;
        writeln!(out, "  H2 norm (verified)    {gramian:.6} (Gramian; by frequency {by_frequency:.6})")?;
    }
    let passive = analysis::hinf_norm(&m.A, &m.B1, &m.C, &m.D1).map_or(f64::NAN, |h| h.value);
    writeln!(out, "  passive H-inf norm    {passive:.6}")?;
    writeln!(out, "  K                     {} N per ({})", fmt_row(&g.K), g.file.states.join(", "))?;
    let poles: Vec<String> = analysis::eigenvalues(&a).iter().map(fmt_c).collect();
    writeln!(out, "  closed-loop poles     {}", poles.join(", "))?;
    if let Some(z) = analysis::siso_zeros(&a, &b, &c.rows(0, 1).into_owned(), d[(0, 0)]) {
        let z: Vec<String> = z.iter().map(fmt_c).collect();
        writeln!(out, "  zeros w -> accel      {}", z.join(", "))?;
    }
    let e = g.E.clone().unwrap_or_else(|| PerturbationClass::weighting(m));
    if let Some(r) = analysis::stability_radius(m, &g.K, &e) {
        writeln!(
            out,
            "  stability radius      {:.1} N in E's norm (dK = {}, pole crosses at {:.3} rad/s)",
            r.radius,
            fmt_row(&r.delta_k),
            r.crossing_radps
        )?;
    }
    let (hm, e) = check_class(&g, class_of, fp.as_deref(), h)?;
    let f = analysis::fragility(m, &g.K, &hm, &e, samples, seed);
    let own_class = class_of.is_none() && h.is_none() && g.H.is_some();
    write!(out, "{}", fragility_lines(&f, analysis::norm2(&hm), own_class.then_some(g.gamma)))?;
    Ok(out)
}

fn file_class(g: &LoadedGains) -> (DMatrix<f64>, DMatrix<f64>) {
    match (&g.H, &g.E) {
        (Some(h), Some(e)) => (h.clone(), e.clone()),
        _ => {
            let e = PerturbationClass::weighting(&g.model);
            let r = analysis::stability_radius(&g.model, &g.K, &e).map_or(1.0, |r| r.radius);
            (DMatrix::from_element(1, 1, DEFAULT_RADIUS_FACTOR * r), e)
        }
    }
}

/// The fragility figures, and the class's worst-case norm as a bracket: the certified upper
/// bound where there is one (the LMI's γ, for a nonfragile file in its own class) and the
/// largest norm the samples and searches found, a lower bound, with the gap between them.
fn fragility_lines(f: &Fragility, h: f64, certified: Option<f64>) -> String {
    let mut s = format!(
        "  fragility, dK = H F E with |H| = {h:.1} N, {} samples + worst-case search: stable {:.1} %, unstable {:.1} % of samples, worst pole real part {:+.4}, worst H-inf norm {:.4} (over the stable samples)\n",
        f.samples,
        100.0 * f.stable_fraction,
        100.0 * (1.0 - f.stable_fraction),
        f.worst_max_real,
        f.worst_norm
    );
    let found = f.worst_norm;
    match certified {
        Some(gamma) => s.push_str(&format!(
            "  class worst case      <= {gamma:.4} (upper bound: the LMI's gamma, certified over the class) / >= {found:.4} (lower bound: found by the samples and the norm search); gap {:.1} %\n",
            100.0 * (gamma / found - 1.0)
        )),
        None => s.push_str(&format!(
            "  class worst case      >= {found:.4} (lower bound: found by the samples and the norm search); no certified upper bound for this class (only a nonfragile file's own class has one)\n"
        )),
    }
    s
}

/// `gains fragility`: sampled/worst-case class and gain-scaling sweep as a table.
pub fn run_fragility(path: &Path, samples: usize, seed: u64, h: Option<f64>) -> anyhow::Result<String> {
    anyhow::ensure!((1..=1_000_000).contains(&samples), "--samples must be in 1..=1000000, got {samples}");
    let g = GainFile::load(path, None)?;
    let (mut hm, e) = file_class(&g);
    if let Some(h) = h {
        anyhow::ensure!(h.is_finite() && h > 0.0 && h <= 1e12, "--h must be in (0, 1e12] N, got {h}");
        hm = DMatrix::from_element(1, 1, h);
    }
    let mut out = String::new();
    writeln!(out, "{}: {} {}", path.display(), g.file.kind, g.file.subsystem)?;
    let f = analysis::fragility(&g.model, &g.K, &hm, &e, samples, seed);
    let own_class = h.is_none() && g.H.is_some();
    write!(out, "{}", fragility_lines(&f, analysis::norm2(&hm), own_class.then_some(g.gamma)))?;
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

/// How a setting's checked-in set is designed; each figure's reason is at its constant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Recipe {
    /// ρ of the comfort-weighted (Sperling, track-shaped) yaw models, (m/s²)/N.
    pub rho_yaw: f64,
    /// ρ of the lateral models, (m/s²)/N.
    pub rho_lateral: f64,
    /// Weight of the unweighted acceleration as a third output (0: none).
    pub raw_accel_weight: f64,
    /// The nonfragile class of the yaw design.
    pub class_yaw: RecipeClass,
    /// The nonfragile class of the lateral design.
    pub class_lateral: RecipeClass,
    /// What stage two minimises at the fixed γ.
    pub objective: crate::synth::SecondStage,
    /// γ back-off of the regular designs.
    pub backoff_regular: f64,
    /// γ back-off of the nonfragile designs.
    pub backoff_nonfragile: f64,
    /// The certified H2 descent after the H2 stage, for the nonfragile designs.
    pub h2_descent_nonfragile: crate::synth::H2Descent,
}

/// How a recipe sizes its nonfragile class.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RecipeClass {
    /// Multiples of the reference regular design's stability radius (E = diag(1/x_typ)).
    RadiusFactor(f64),
    /// Relative errors of the recipe's own regular design's gain ([`ClassSize::Relative`]).
    Relative(f64),
}

/// The semi-active set (gains/default): mixed H2/H∞ designs on the mixed criterion
/// (docs/gains.md, "Mixed H2/H∞ designs"). What rides is the r.m.s. response, so stage two
/// minimises the H2 norm; the H∞ certificate is kept at γ = 2·γ_min (back-off 1) for the regular
/// kind and at γ = 5·γ_min (back-off 4) over the class for the nonfragile kind: at 2·γ_min the
/// class leaves its H2 stage so little room that it rode 0.9–3.0 % r.m.s. worse in 16 of the 18 sweep
/// cases (docs/study.md). Yaw ρ = 3e-5 with the unweighted acceleration at weight 1 rides best of
/// the measured settings (ρ 1e-4 and 3e-4 for both ride behind continuous skyhook); the lateral
/// design at ρ = 1e-5 (a cheaper force, so the law can act on the body modes where skyhook does
/// not reach) moved the set from 14 to 17 of the 18 sweep cases ahead of skyhook (lateral ρ 1e-4:
/// 8, 3e-5: 14, 3e-6: 16; docs/gains.md, "The lateral force weight"). The classes, each one in
/// which its regular design loses stability: yaw, each gain of the regular yaw design off by up
/// to 60 % of itself (docs/gains.md, "A relative class": the typical-amplitude class priced the
/// yaw body-velocity gain at 91 kN·s/m, which the damper turns into transmission above 4 Hz);
/// lateral, 1.5 × the regular design's radius in typical amplitudes (the relative class holds no
/// destabilising error of the regular lateral design, whose radius is 0.69 of its gains).
pub const SEMI_ACTIVE: Recipe = Recipe {
    rho_yaw: 3e-5,
    rho_lateral: 1e-5,
    raw_accel_weight: 1.0,
    class_yaw: RecipeClass::Relative(0.6),
    class_lateral: RecipeClass::RadiusFactor(1.5),
    objective: crate::synth::SecondStage::H2,
    backoff_regular: 1.0,
    backoff_nonfragile: 4.0,
    h2_descent_nonfragile: crate::synth::H2Descent::Segment,
};

/// The active set (gains/active): Sperling-weighted gain-bound designs. ρ = 1e-4: a force
/// actuator beside the passive damper can afford a cheaper force. The class is 2 × the radius:
/// large enough that gain errors drawn from it destabilise the regular design in the 17-DOF
/// closed loop, not only on its model (1.2 did on the model only; docs/study.md, "Fragility in
/// the closed loop"). The nonfragile back-off is 0.3: at 1 % the gain-bound stage still sits at
/// γ_min, where the nonfragile gain is not unique and runs to 1e7 N per state unit (demands above
/// any actuator's range); 30 % of γ buys gains the actuator can follow (docs/gains.md).
pub const ACTIVE: Recipe = Recipe {
    rho_yaw: 1e-4,
    rho_lateral: 1e-4,
    raw_accel_weight: 0.0,
    class_yaw: RecipeClass::RadiusFactor(2.0),
    class_lateral: RecipeClass::RadiusFactor(2.0),
    objective: crate::synth::SecondStage::GainBound,
    backoff_regular: 0.01,
    backoff_nonfragile: 0.3,
    h2_descent_nonfragile: crate::synth::H2Descent::Off,
};

impl Recipe {
    /// ρ of a subsystem's designs.
    pub fn rho_of(&self, subsystem: Subsystem) -> f64 {
        match subsystem {
            Subsystem::Yaw => self.rho_yaw,
            Subsystem::Lateral => self.rho_lateral,
        }
    }

    /// The nonfragile class of a subsystem's design.
    pub fn class_of(&self, subsystem: Subsystem) -> RecipeClass {
        match subsystem {
            Subsystem::Yaw => self.class_yaw,
            Subsystem::Lateral => self.class_lateral,
        }
    }

    /// The recipe of a setting.
    pub fn of(setting: Setting) -> Self {
        match setting {
            Setting::SemiActive => SEMI_ACTIVE,
            Setting::Active => ACTIVE,
        }
    }
}

/// The run speed of a vehicle file (`operation.speed_m_per_s`), m/s.
pub fn vehicle_speed_mps(vehicle: &Path) -> anyhow::Result<f64> {
    let text = fileio::read_text(vehicle, fileio::TEXT_MAX_BYTES)
        .map_err(|e| anyhow::anyhow!("{}: {e}", vehicle.display()))?;
    let v: toml::Value = fileio::parse_toml(&text).map_err(|e| anyhow::anyhow!("{}: {e}", vehicle.display()))?;
    let speed = v.get("operation").and_then(|o| o.get("speed_m_per_s")).and_then(toml::Value::as_float);
    match speed {
        Some(s) if s.is_finite() && s > 0.0 => Ok(s),
        other => anyhow::bail!("{}: operation.speed_m_per_s = {other:?}: must be finite and > 0", vehicle.display()),
    }
}

/// The design request of one file of a setting's checked-in set, as `gains regenerate` makes it
/// (and `gains design --recipe`): the recipe's ρ, class, back-off, second stage and descent, and
/// the comfort shaping at the vehicle's run speed.
pub fn recipe_request(
    vehicle: &Path,
    kind: ControllerKind,
    subsystem: Subsystem,
    setting: Setting,
) -> anyhow::Result<DesignRequest> {
    let recipe = Recipe::of(setting);
    let shaping = Some(crate::model::Shaping {
        raw_accel_weight: recipe.raw_accel_weight,
        ..crate::model::Shaping::new(
            crate::weighting::ComfortWeighting::Sperling,
            crate::weighting::TrackShaping::at_speed(vehicle_speed_mps(vehicle)?),
        )
    });
    let backoff = match kind {
        ControllerKind::HInf => recipe.backoff_regular,
        ControllerKind::NonfragileHInf => recipe.backoff_nonfragile,
    };
    Ok(DesignRequest {
        vehicle: vehicle.to_path_buf(),
        kind,
        subsystem,
        weights: Weights { rho: recipe.rho_of(subsystem) },
        settings: SynthesisSettings {
            backoff,
            objective: recipe.objective,
            h2_descent: match kind {
                ControllerKind::NonfragileHInf => recipe.h2_descent_nonfragile,
                ControllerKind::HInf => crate::synth::H2Descent::Off,
            },
            ..SynthesisSettings::default()
        },
        class: match recipe.class_of(subsystem) {
            RecipeClass::RadiusFactor(f) => ClassSize::RadiusFactor(f),
            RecipeClass::Relative(fraction) => {
                ClassSize::Relative { fraction, reference_backoff: recipe.backoff_regular }
            }
        },
        weighting: ClassWeighting::Typical,
        x_typ: None,
        setting,
        shaping,
    })
}

/// `gains regenerate`: designs the checked-in set of a setting and writes it (all four, or none).
/// Both settings: comfort-weighted (Sperling) designs with the track shaping at the vehicle's run
/// speed (the paper's unweighted active models are `gains design --setting active` without
/// `--comfort`; docs/gains.md has why they are not the checked-in set).
pub fn run_regenerate(vehicle: &Path, out_dir: &Path, setting: Setting) -> anyhow::Result<String> {
    let mut out = String::new();
    let mut files = Vec::new();
    for (name, kind, subsystem) in DEFAULT_SET {
        let req = recipe_request(vehicle, kind, subsystem, setting)?;
        let (mut file, summary) = run_design(&req)?;
        // The checked-in sets say how to make them again; the folder is the caller's.
        file.recipe = Some(crate::gainfile::RecipeSection::of_command(
            ["gains", "regenerate", "--vehicle", &vehicle.display().to_string(), "--setting", setting.name()]
                .map(String::from),
        ));
        writeln!(out, "{name}:\n{summary}")?;
        files.push((out_dir.join(name), file));
    }
    std::fs::create_dir_all(out_dir)?;
    for (path, file) in files {
        file.save(&path)?;
    }
    Ok(out)
}
