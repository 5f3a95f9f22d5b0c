//! Controller synthesis: regular and robust nonfragile H∞ state feedback, certified.
//!
//! Each design solves two SDPs with Clarabel: (1) minimise γ; (2) with γ backed off by a small
//! fraction, minimise the gain bound κ ≥ K X Kᵀ (the peak control force per unit disturbance
//! energy is at most √(γκ)) — or, for a mixed H2/H∞ design ([`SecondStage::H2`]), the nominal
//! loop's H2 bound on the same Lyapunov matrix. At γ_min the gain is not unique and can grow
//! without bound; the back-off buys a well-conditioned gain (or room for the H2 criterion) for a
//! stated loss of γ. After each solve the LMI is
//! rebuilt from the solution and its largest eigenvalue must be negative: an uncertified,
//! infeasible or failed solve is an error, never a gain.

use clarabel::solver::SolverStatus;
use nalgebra::DMatrix;

use crate::DesignError;
use crate::class::{ControllerKind, PerturbationClass};
use crate::lmi::{self, Layout, Objective, ScaledProblem};
use crate::model::DesignModel;

/// Synthesis settings; defaults documented per field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SynthesisSettings {
    /// Newtons per solver force unit (1000: the solver works in kN, which conditions it).
    pub u_scale: f64,
    /// Initial strictness margin δ of the constraints LMI ≤ −δI and X ≥ δI (1e-7). A stage
    /// whose solution is not certified is re-solved with δ widened tenfold, up to four times;
    /// stage one's γ is never given up for it (see [`design`]).
    pub margin: f64,
    /// Fraction by which γ is backed off before the gain is minimised (0.01); 0 disables.
    pub backoff: f64,
    /// The largest force the gain may produce at the typical state amplitudes,
    /// ‖K·diag(x_typ)‖₂, N (1 MN: fifty times any railway secondary actuator). At γ_min the
    /// gain is not unique and can grow without bound (`--backoff 0` returns 1e15 N/m); such a
    /// design is refused with this bound named, never written.
    pub max_typical_force_n: f64,
    /// The nonfragile LMI: corrected (default) or as printed in the paper (demonstration only).
    pub form: lmi::LmiForm,
    /// A scheduled (LPV) design: the force weight of the second vertex, (m/s²)/N, above the
    /// model's ρ. The law uses K(θ) = θK + (1 − θ)K_high with θ chosen per cycle so that the
    /// demand stays dissipative (`docs/gains.md`). `None`: one gain.
    pub lpv_rho_high: Option<f64>,
    /// What stage two minimises once γ is fixed at (1 + back-off)·γ_min.
    pub objective: SecondStage,
    /// After an H2 stage: move the gain on from the mixed design's towards lower nominal H2 norm,
    /// each step certified at the same γ (over the class, if nonfragile) by the LMI with the gain
    /// fixed ([`descend`]). The mixed stage shares one Lyapunov matrix between the H2 bound and
    /// the H∞ certificate, which prices its gain far above what the certificate needs.
    pub h2_descent: H2Descent,
    /// Semi-active derating (1: none): after the H2 stage (and descent), move the gain towards
    /// the same gain with its body-velocity column (state 0, the car body's velocity in both
    /// subsystems) scaled by this factor, to the last point certified at the same γ by the LMI
    /// with the gain fixed ([`derate`]). An MR damper realises its force as c(I)·v_rel, so a
    /// body-velocity gain that drives its current high transmits the bogie's motion above 4 Hz,
    /// which the force-actuator design model does not see (docs/study.md).
    pub body_velocity_scale: f64,
}

/// How far the H2 descent goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum H2Descent {
    /// None: the mixed stage's gain.
    #[default]
    Off,
    /// Along the segment towards the LQ gain, to the last certified point.
    Segment,
    /// The segment, then gradient steps on the H2 norm.
    Gradient,
}

impl H2Descent {
    /// Name in gain files (`[synthesis] h2_descent`, absent for `Off`) and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Off => "off",
            Self::Segment => "segment",
            Self::Gradient => "gradient",
        }
    }
    /// From [`Self::name`].
    pub fn parse(s: &str) -> Option<Self> {
        [Self::Off, Self::Segment, Self::Gradient].into_iter().find(|o| o.name() == s)
    }
}

/// What a design minimises once γ is fixed (stage two).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SecondStage {
    /// The gain bound κ ≥ K X Kᵀ: the smallest gain that keeps γ (the paper's setting).
    #[default]
    GainBound,
    /// The nominal loop's H2 norm (the r.m.s. response to white track input) with the same
    /// Lyapunov matrix as the H∞ certificate: a mixed H2/H∞ design, which for a nonfragile kind
    /// is the H2-best gain among those certified nonfragile at γ ([`lmi::h2_matrices`]).
    H2,
}

impl SecondStage {
    /// Name in gain files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::GainBound => "gain_bound",
            Self::H2 => "h2",
        }
    }
    /// From [`Self::name`].
    pub fn parse(s: &str) -> Option<Self> {
        [Self::GainBound, Self::H2].into_iter().find(|o| o.name() == s)
    }
}

impl Default for SynthesisSettings {
    fn default() -> Self {
        Self {
            u_scale: 1e3,
            margin: 1e-7,
            backoff: 0.01,
            max_typical_force_n: crate::DEFAULT_MAX_TYPICAL_FORCE_N,
            form: lmi::LmiForm::Corrected,
            lpv_rho_high: None,
            objective: SecondStage::GainBound,
            h2_descent: H2Descent::Off,
            body_velocity_scale: 1.0,
        }
    }
}

pub use crate::{GAMMA_LOSS_TOL, MAX_BACKOFF};

impl SynthesisSettings {
    /// Rejects settings that cannot work, naming the field and its range.
    pub fn validate(&self) -> Result<(), DesignError> {
        let bad =
            |what: &str, v: f64, range: &str| Err(DesignError::BadSettings(format!("{what} = {v}: must be {range}")));
        if !(self.u_scale.is_finite() && self.u_scale > 0.0) {
            return bad("u_scale", self.u_scale, "finite and > 0");
        }
        if !(self.margin.is_finite() && (0.0..=1e-3).contains(&self.margin)) {
            return bad("margin", self.margin, "in [0, 1e-3]");
        }
        if !(self.backoff.is_finite() && (0.0..=MAX_BACKOFF).contains(&self.backoff)) {
            return bad(
                "back-off",
                self.backoff,
                "in [0, 100] (a fraction of gamma_min: gamma = (1 + back-off) gamma_min; 0.01 is the default)",
            );
        }
        if self.objective == SecondStage::H2 {
            if self.backoff == 0.0 {
                return bad(
                    "back-off",
                    self.backoff,
                    "> 0 for an H2 second stage (at gamma_min no gain is left to choose)",
                );
            }
            if self.lpv_rho_high.is_some() {
                return Err(DesignError::BadSettings(
                    "an H2 second stage is for one gain; a scheduled (LPV) design minimises its gain bound".into(),
                ));
            }
        } else if self.h2_descent != H2Descent::Off {
            return Err(DesignError::BadSettings(
                "the H2 descent starts from an H2 second stage (--objective h2)".into(),
            ));
        }
        if !(self.body_velocity_scale.is_finite() && self.body_velocity_scale > 0.0 && self.body_velocity_scale <= 1.0)
        {
            return bad("body-velocity scale", self.body_velocity_scale, "in (0, 1] (1: no derating)");
        }
        if self.body_velocity_scale != 1.0 && self.objective != SecondStage::H2 {
            return Err(DesignError::BadSettings(
                "the body-velocity derating moves an H2 stage's gain (--objective h2)".into(),
            ));
        }
        if !(self.max_typical_force_n.is_finite() && self.max_typical_force_n > 0.0) {
            return bad("max typical force", self.max_typical_force_n, "finite and > 0 N");
        }
        if let Some(r) = self.lpv_rho_high
            && !(r.is_finite() && r > 0.0 && r <= 1.0)
        {
            return bad("LPV rho_high", r, "finite, > 0 and <= 1 (m/s^2)/N, above the model's rho");
        }
        Ok(())
    }
}

/// A certified design.
#[allow(non_snake_case)]
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    /// Law.
    pub kind: ControllerKind,
    /// The design model it was made for.
    pub model: DesignModel,
    /// u = K x, N per state unit (for an LPV design: the vertex θ = 1, the model's ρ).
    pub K: DMatrix<f64>,
    /// LPV: the gain of the vertex θ = 0 (ρ = `settings.lpv_rho_high`).
    pub K_high: Option<DMatrix<f64>>,
    /// LPV: the verified H∞ norm of the frozen loop at θ = 0, 0.25, 0.5, 0.75, 1 (each ≤ γ(θ)).
    pub lpv_norms: Vec<f64>,
    /// LPV: γ₂, the certified bound at θ = 0 (γ(θ) = θγ + (1 − θ)γ₂; for θ varying in time the
    /// bound is max(γ, γ₂)).
    pub gamma_high: Option<f64>,
    /// Certified bound: ‖T_wz‖∞ < γ (for every F in the class, if nonfragile).
    pub gamma: f64,
    /// H2 second stage: the certified bound √tr Z ≥ ‖T_wz‖₂ of the nominal loop.
    pub h2_bound: Option<f64>,
    /// H2 second stage: the nominal loop's H2 norm by its Gramian (no LMI), ≤ `h2_bound`.
    pub h2_norm: Option<f64>,
    /// The minimal γ of stage one.
    pub gamma_min: f64,
    /// The constraint margin stage one's γ_min was solved at (the final stage's is in
    /// `settings.margin`; a cross-check of γ_min must use this one).
    pub gamma_min_margin: f64,
    /// Petersen multiplier (nonfragile only).
    pub epsilon: Option<f64>,
    /// The class certified against (nonfragile only).
    pub class: Option<PerturbationClass>,
    /// Largest eigenvalue of the rebuilt LMI at the solution (negative: certified).
    pub lmi_max_eig: f64,
    /// Smallest eigenvalue of X (positive: certified).
    pub x_min_eig: f64,
    /// The margin the certificate holds with: min(−λmax(LMI), λmin(X)) in solver units. Can be
    /// below the constraint margin (the solver meets its constraints only to its tolerance);
    /// it is always above the rounding floor of the eigenvalue computation.
    pub certified_margin: f64,
    /// ‖K·diag(x_typ)‖₂, N.
    pub typical_force_n: f64,
    /// Settings used (`margin`: the constraint margin of the final stage).
    pub settings: SynthesisSettings,
    /// Clarabel's status of the final stage.
    pub status: String,
    /// Total Clarabel solve time, s.
    pub solve_time_s: f64,
    /// Total interior-point iterations.
    pub iterations: u32,
    /// What the H2 descent did (`settings.h2_descent`).
    pub descent: Option<Descent>,
    /// What the body-velocity derating did (`settings.body_velocity_scale` below 1).
    pub derate: Option<Derate>,
    /// The outputs were solved in units of this (1: unscaled); ε and the LMI eigenvalues are
    /// in those units, every γ and norm here in the model's own.
    pub output_scale: f64,
}

/// What the body-velocity derating did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Derate {
    /// The requested scale of the body-velocity gain.
    pub requested: f64,
    /// The scale reached with the certificate held (1 − t(1 − requested), t the last certified
    /// point of the segment).
    pub reached: f64,
    /// The body-velocity gain before and after, N per m/s.
    pub gain_before: f64,
    /// After.
    pub gain_after: f64,
    /// The nominal H2 norm before and after (the derating trades it for the damper's
    /// high-frequency transmission, which the model does not hold).
    pub h2_before: f64,
    /// After.
    pub h2_after: f64,
    /// Gain-fixed LMI solves spent.
    pub solves: u32,
}

/// What the H2 descent did: the nominal H2 norm before and after, and how it got there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Descent {
    /// The mixed stage's gain's H2 norm.
    pub h2_start: f64,
    /// The certified gain's H2 norm.
    pub h2_end: f64,
    /// How far along the segment from the mixed gain to the LQ gain the certificate held (0: not
    /// at all, 1: the LQ gain itself).
    pub segment_t: f64,
    /// Gradient steps taken after the segment.
    pub steps: u32,
    /// Gain-fixed LMI solves spent.
    pub solves: u32,
}

/// The state scaling x = T x_s: T = diag(typical amplitudes), so that scaled states are O(1).
fn state_scaling(model: &DesignModel) -> (DMatrix<f64>, DMatrix<f64>) {
    let x = &model.x_typ;
    let t = DMatrix::from_fn(x.len(), x.len(), |i, j| if i == j { x[i] } else { 0.0 });
    let ti = DMatrix::from_fn(x.len(), x.len(), |i, j| if i == j { 1.0 / x[i] } else { 0.0 });
    (t, ti)
}

/// The problem in solver units: forces in units of `u_scale` newtons, states in units of their
/// typical amplitudes. Same γ, same LMIs, better conditioning. (Public for the design benchmark,
/// which times one solve of it beside CVXPY's.)
pub fn scaled(model: &DesignModel, class: Option<&PerturbationClass>, s: &SynthesisSettings) -> ScaledProblem {
    let (t, ti) = state_scaling(model);
    ScaledProblem {
        A: &ti * &model.A * &t,
        B: &ti * &model.B * s.u_scale,
        B1: &ti * &model.B1,
        C: &model.C * &t,
        D: &model.D * s.u_scale,
        D1: model.D1.clone(),
        class: class.map(|c| (&c.H / s.u_scale, &c.E * &t)),
        form: s.form,
        lpv: s.lpv_rho_high.map(|hi| [model.D[(1, 0)] * s.u_scale, hi * s.u_scale]),
    }
}

/// A solve's outcome as the design reads it. Infeasibility is believed only with its
/// certificate checked ([`lmi::check_infeasibility`]); a claim whose certificate does not hold
/// is numerical trouble, like any other stop without a solution.
fn accept(s: &lmi::SolveOutcome, stage: &'static str) -> Result<(), DesignError> {
    match (s.status, &s.infeasibility) {
        (SolverStatus::Solved | SolverStatus::AlmostSolved, _) => Ok(()),
        (SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible, Some(Ok(residual))) => {
            Err(DesignError::Infeasible {
                stage,
                status: format!("{:?}, certificate verified (|A'y| {residual:.1e})", s.status),
            })
        }
        (SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible, Some(Err(why))) => {
            Err(DesignError::SolverFailed {
                stage,
                status: format!("{:?} claimed, certificate refused: {why}", s.status),
            })
        }
        (other, _) => Err(DesignError::SolverFailed { stage, status: format!("{other:?}") }),
    }
}

/// The design's inputs checked before any solve: settings, a finite model, typical state
/// amplitudes, the class a nonfragile design needs (returned), an LPV range above the model's ρ.
fn checked_inputs<'a>(
    model: &DesignModel,
    kind: ControllerKind,
    class: Option<&'a PerturbationClass>,
    settings: &SynthesisSettings,
) -> Result<Option<&'a PerturbationClass>, DesignError> {
    settings.validate()?;
    for (name, m) in
        [("A", &model.A), ("B", &model.B), ("B1", &model.B1), ("C", &model.C), ("D", &model.D), ("D1", &model.D1)]
    {
        if m.iter().any(|x| !x.is_finite()) {
            return Err(DesignError::NonFinite(name));
        }
    }
    if model.x_typ.len() != model.n() || model.x_typ.iter().any(|x| !(x.is_finite() && *x > 0.0)) {
        return Err(DesignError::BadSettings(format!("typical state amplitudes {:?}", model.x_typ)));
    }
    let class = match kind {
        ControllerKind::HInf => None,
        ControllerKind::NonfragileHInf => {
            let c = class.ok_or(DesignError::MissingClass)?;
            c.check(model)?;
            Some(c)
        }
    };
    if let Some(hi) = settings.lpv_rho_high
        && hi <= model.D[(1, 0)]
    {
        return Err(DesignError::BadSettings(format!(
            "LPV rho_high = {hi}: must be above the model's rho {}",
            model.D[(1, 0)]
        )));
    }
    Ok(class)
}

/// Designs a controller. `class` is required for [`ControllerKind::NonfragileHInf`] and ignored
/// otherwise.
#[allow(non_snake_case)]
pub fn design(
    model: &DesignModel,
    kind: ControllerKind,
    class: Option<&PerturbationClass>,
    settings: SynthesisSettings,
) -> Result<Design, DesignError> {
    let class = checked_inputs(model, kind, class, &settings)?;
    if settings.lpv_rho_high.is_some() {
        return design_lpv(model, kind, class, settings);
    }
    if settings.objective == SecondStage::H2 && model.D1.iter().any(|x| *x != 0.0) {
        return Err(DesignError::BadSettings(
            "an H2 second stage needs D1 = 0 (no direct path from the track input to z: a comfort-weighted, track-shaped model)".into(),
        ));
    }
    // The outputs in units of s: ‖T_zw / s‖∞ = γ / s, the same gain. Where the solver stops
    // without a solution at s = 1 (γ of 1e5 and more, ρ = 1 with a class of 10 kN), γ/s = O(1)
    // to O(1e3) keeps every block of the LMI within a few decades of the others.
    let mut tried = Vec::new();
    for s in OUTPUT_SCALES {
        match design_at_output_scale(model, kind, class, settings, s) {
            Ok(d) => return Ok(d),
            Err(e) if e.is_numerical() => tried.push(format!("outputs / {s:e}: {}", brief(&e))),
            Err(e) => return Err(e),
        }
    }
    Err(DesignError::Numerical { attempts: tried.join("; ") })
}

/// One scaling's failure in a few words: stage two's attempts at every margin reduced to the
/// first, beside the γ_min they started from (which moving from scaling to scaling shows the
/// solve is not accurate).
fn brief(e: &DesignError) -> String {
    match e {
        DesignError::NotCertified { gamma_min, attempts } => {
            let first = attempts.split("; ").next().unwrap_or_default();
            format!("gamma_min {gamma_min:.6e}, stage two certified at no margin (first: {first})")
        }
        other => other.to_string(),
    }
}

/// The output scalings a design tries, in order: the first that gives a certified design is
/// taken, so a design that solves unscaled is the one it always was.
const OUTPUT_SCALES: [f64; 7] = [1.0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6];

/// [`design_fixed`] on the model with C, D, D1 divided by `s`, and the result in the model's
/// own units: every γ, norm and H2 bound times `s`, the gain unchanged.
fn design_at_output_scale(
    model: &DesignModel,
    kind: ControllerKind,
    class: Option<&PerturbationClass>,
    settings: SynthesisSettings,
    s: f64,
) -> Result<Design, DesignError> {
    if s == 1.0 {
        return design_fixed(model, kind, class, settings);
    }
    let mut m = model.clone();
    m.C /= s;
    m.D /= s;
    m.D1 /= s;
    let d = design_fixed(&m, kind, class, settings)?;
    Ok(Design {
        model: model.clone(),
        gamma: d.gamma * s,
        gamma_min: d.gamma_min * s,
        gamma_high: d.gamma_high.map(|g| g * s),
        lpv_norms: d.lpv_norms.iter().map(|g| g * s).collect(),
        h2_bound: d.h2_bound.map(|g| g * s),
        h2_norm: d.h2_norm.map(|g| g * s),
        output_scale: s,
        ..d
    })
}

/// One design at the model's own output units: stage one, stage two, certificate.
#[allow(non_snake_case)]
fn design_fixed(
    model: &DesignModel,
    kind: ControllerKind,
    class: Option<&PerturbationClass>,
    settings: SynthesisSettings,
) -> Result<Design, DesignError> {
    let p = scaled(model, class, &settings);
    let layout = Layout { n: model.n(), m: model.m(), with_eps: class.is_some(), with_kappa: false, lpv: false, h2: 0 };
    let mut time = 0.0;
    let mut iters = 0;
    // Stage one, minimise γ. Its optimum is γ_min: taken at the tightest margin where the solver
    // solves, certified or not (an interior-point solution meets LMI ≤ −δI only to ~1e-9).
    let (v1, status1, margin1) =
        solve_widening(&p, layout, Objective::MinGamma, settings.margin, "minimise gamma", &mut time, &mut iters)?;
    let gamma_min = v1.gamma;
    let mut failures = Vec::new();
    if settings.backoff == 0.0 {
        // No back-off: stage one's solution is the design. Widening its margin raises γ; more
        // than GAMMA_LOSS_TOL of it is an error, not a silent loss.
        let mut candidate = Some((v1, status1, margin1));
        let mut margin = margin1;
        for attempt in 0..5 {
            if let Some((v, status, m)) = candidate.take() {
                match certify(&p, &v) {
                    Ok(cert) => {
                        if v.gamma > gamma_min * (1.0 + GAMMA_LOSS_TOL) {
                            return Err(DesignError::GammaInflated { gamma_min, gamma: v.gamma, margin: m });
                        }
                        let settings = SynthesisSettings { margin: m, ..settings };
                        return finish(model, kind, class, settings, v, gamma_min, status, time, iters, cert)
                            .map(|d| Design { gamma_min_margin: margin1, ..d });
                    }
                    Err(e) => failures.push((m, e)),
                }
            }
            if attempt == 4 {
                break;
            }
            margin *= 10.0;
            let s = lmi::solve(&p, Objective::MinGamma, margin);
            time += s.solve_time_s;
            iters += s.iterations;
            if accept(&s, "minimise gamma").is_ok() {
                candidate = Some((layout.unpack(&s.x), s.status, margin));
            }
        }
    } else {
        // Back-off: γ is fixed at (1 + back-off)·γ_min and only this stage's margin is widened.
        let target = gamma_min * (1.0 + settings.backoff);
        let (layout2, stage, what) = match settings.objective {
            SecondStage::GainBound => {
                (Layout { with_kappa: true, ..layout }, Objective::MinGainBound(target), "minimise gain bound")
            }
            SecondStage::H2 => {
                (Layout { h2: model.C.nrows(), ..layout }, Objective::MinH2(target), "minimise H2 bound")
            }
        };
        if let Some((v, status, margin, cert)) =
            certified_stage(&p, layout2, stage, settings.margin, what, &mut time, &mut iters, &mut failures)
        {
            let settings = SynthesisSettings { margin, ..settings };
            let stage = GainFixed { model, p: &p, layout: layout2, gamma: target, margin, settings: &settings };
            let (v, status, cert, descent) = if settings.h2_descent != H2Descent::Off {
                let d = descend(&stage, (v, status, cert), &mut time, &mut iters);
                (d.0, d.1, d.2, Some(d.3))
            } else {
                (v, status, cert, None)
            };
            let (v, status, cert, derate) = if settings.body_velocity_scale != 1.0 {
                let d = derate(&stage, (v, status, cert), &mut time, &mut iters);
                (d.0, d.1, d.2, Some(d.3))
            } else {
                (v, status, cert, None)
            };
            return finish(model, kind, class, settings, v, gamma_min, status, time, iters, cert).map(|d| Design {
                gamma_min_margin: margin1,
                descent,
                derate,
                ..d
            });
        }
    }
    Err(DesignError::NotCertified {
        gamma_min,
        attempts: failures.iter().map(|(m, e)| format!("margin {m:.0e}: {e}")).collect::<Vec<_>>().join("; "),
    })
}

/// Solves a stage whose γ is fixed (the gain-bound stage) at margins widened tenfold, at most
/// five tries, until its solution is certified: the solution, status, margin and certificate.
/// Every failed attempt is recorded in `failures`.
#[allow(clippy::too_many_arguments)]
fn certified_stage(
    p: &ScaledProblem,
    layout: Layout,
    objective: Objective,
    margin0: f64,
    stage: &'static str,
    time: &mut f64,
    iters: &mut u32,
    failures: &mut Vec<(f64, DesignError)>,
) -> Option<(lmi::Vars, SolverStatus, f64, Certificate)> {
    let mut margin = margin0;
    for _ in 0..5 {
        let s = lmi::solve(p, objective, margin);
        *time += s.solve_time_s;
        *iters += s.iterations;
        match accept(&s, stage) {
            Ok(()) => {
                let v = layout.unpack(&s.x);
                match certify(p, &v) {
                    Ok(cert) => return Some((v, s.status, margin, cert)),
                    Err(e) => failures.push((margin, e)),
                }
            }
            Err(e) => failures.push((margin, e)),
        }
        margin *= 10.0;
    }
    None
}

/// Solves a γ-minimising stage at the tightest margin where the solver solves (widened tenfold,
/// at most five tries): its solution, status and margin. Infeasibility is final.
fn solve_widening(
    p: &ScaledProblem,
    layout: Layout,
    objective: Objective,
    margin0: f64,
    stage: &'static str,
    time: &mut f64,
    iters: &mut u32,
) -> Result<(lmi::Vars, SolverStatus, f64), DesignError> {
    let mut margin = margin0;
    let mut last = None;
    for _ in 0..5 {
        let s = lmi::solve(p, objective, margin);
        *time += s.solve_time_s;
        *iters += s.iterations;
        match accept(&s, stage) {
            Ok(()) => return Ok((layout.unpack(&s.x), s.status, margin)),
            Err(e @ DesignError::Infeasible { .. }) => return Err(e),
            Err(e) => last = Some(e),
        }
        margin *= 10.0;
    }
    Err(last.unwrap_or(DesignError::SingularX))
}

/// A scheduled design (`settings.lpv_rho_high`): the vertex θ = 1 keeps the fixed design's γ at
/// the model's ρ (stage one is that design, back-off included); stage two minimises the second
/// vertex's γ₂ with one Lyapunov matrix for both and the cross term; stage three fixes γ₂ backed
/// off and minimises the gain bound of both vertices. Certified like a fixed design: every LMI
/// rebuilt, and the frozen loops across θ verified by the Hamiltonian norm against γ(θ).
fn design_lpv(
    model: &DesignModel,
    kind: ControllerKind,
    class: Option<&PerturbationClass>,
    settings: SynthesisSettings,
) -> Result<Design, DesignError> {
    let base = design(model, kind, class, SynthesisSettings { lpv_rho_high: None, ..settings })?;
    let g1 = base.gamma;
    let p = scaled(model, class, &settings);
    let layout = Layout { n: model.n(), m: model.m(), with_eps: class.is_some(), with_kappa: false, lpv: true, h2: 0 };
    let (mut time, mut iters) = (base.solve_time_s, base.iterations);
    let (v2, status2, margin2) = solve_widening(
        &p,
        layout,
        Objective::MinGammaHigh(g1),
        settings.margin,
        "LPV: minimise gamma of the second vertex",
        &mut time,
        &mut iters,
    )?;
    let mut failures = Vec::new();
    if settings.backoff == 0.0 {
        return match certify(&p, &v2) {
            Ok(cert) => {
                let settings = SynthesisSettings { margin: margin2, ..settings };
                finish(model, kind, class, settings, v2, base.gamma_min, status2, time, iters, cert)
                    .map(|d| Design { gamma_min_margin: base.gamma_min_margin, ..d })
            }
            Err(e) => Err(DesignError::NotCertified { gamma_min: base.gamma_min, attempts: e.to_string() }),
        };
    }
    let g2 = v2.gamma2 * (1.0 + settings.backoff);
    let layout3 = Layout { with_kappa: true, ..layout };
    let stage = Objective::MinGainBoundLpv(g1, g2);
    let what = "LPV: minimise gain bound";
    if let Some((v, status, margin, cert)) =
        certified_stage(&p, layout3, stage, settings.margin, what, &mut time, &mut iters, &mut failures)
    {
        let settings = SynthesisSettings { margin, ..settings };
        return finish(model, kind, class, settings, v, base.gamma_min, status, time, iters, cert)
            .map(|d| Design { gamma_min_margin: base.gamma_min_margin, ..d });
    }
    Err(DesignError::NotCertified {
        gamma_min: base.gamma_min,
        attempts: failures.iter().map(|(m, e)| format!("margin {m:.0e}: {e}")).collect::<Vec<_>>().join("; "),
    })
}

/// What the rebuilt LMI says about a solution.
#[derive(Debug, Clone, Copy)]
struct Certificate {
    lmi_max_eig: f64,
    x_min_eig: f64,
    margin: f64,
}

/// The certificate: the very LMI, rebuilt from the solution, must be negative definite and X
/// positive definite, each by more than the rounding floor of a symmetric eigenvalue computation
/// (100·size·ε·‖M‖), so that the sign is a fact and not noise.
fn certify(p: &ScaledProblem, v: &lmi::Vars) -> Result<Certificate, DesignError> {
    let floor = |a: &DMatrix<f64>| 100.0 * a.nrows() as f64 * f64::EPSILON * crate::analysis::norm2(a);
    let x_min_eig = lmi::min_eig(&v.X);
    // Every LMI (one, or an LPV design's two vertices and cross term) must hold; the worst one
    // is reported.
    let mut lmi_max_eig = f64::NEG_INFINITY;
    let mut certified = x_min_eig > floor(&v.X);
    for m in lmi::lmi_matrices(p, v) {
        let e = lmi::max_eig(&m);
        certified &= e < -floor(&m);
        lmi_max_eig = lmi_max_eig.max(e);
    }
    // An H2 stage: its Lyapunov inequality strict, its bound block positive semidefinite (the
    // bound itself is checked against the Gramian's norm in `finish`, independently of this).
    if v.Z.nrows() > 0 {
        let [l, g] = lmi::h2_matrices(p, v, v.gamma);
        let e = lmi::max_eig(&l);
        certified &= e < -floor(&l) && lmi::min_eig(&g) > -floor(&g);
        lmi_max_eig = lmi_max_eig.max(e);
    }
    if !certified {
        return Err(DesignError::Uncertified { lmi_max_eig, x_min_eig });
    }
    Ok(Certificate { lmi_max_eig, x_min_eig, margin: (-lmi_max_eig).min(x_min_eig) })
}

/// K = Y X⁻¹ is computed in floating point: with X ill-conditioned (gains of 1e15) the computed
/// gain is not the one the LMI certified. The Hamiltonian norm of the closed loop with the gain
/// as written must be below γ too; returns that norm.
#[allow(non_snake_case)]
fn verified_norm(model: &DesignModel, K: &DMatrix<f64>, gamma: f64) -> Result<f64, DesignError> {
    let (a, b, c, d) = model.closed_loop(K);
    match crate::analysis::hinf_norm(&a, &b, &c, &d) {
        Some(h) if h.value <= gamma * (1.0 + 1e-9) => Ok(h.value),
        other => Err(DesignError::NormAboveGamma { norm: other.map_or(f64::INFINITY, |h| h.value), gamma }),
    }
}

/// H2: the bound √tr Z the LMIs certify, against the norm of the loop with the gain as written,
/// by its controllability Gramian (a Lyapunov equation, no LMI, no solver); (None, None) for a
/// design without an H2 stage (Z empty).
#[allow(non_snake_case)]
fn verified_h2(
    model: &DesignModel,
    K: &DMatrix<f64>,
    Z: &DMatrix<f64>,
) -> Result<(Option<f64>, Option<f64>), DesignError> {
    if Z.nrows() == 0 {
        return Ok((None, None));
    }
    let bound = Z.trace().max(0.0).sqrt();
    let (a, b, c, _) = model.closed_loop(K);
    match crate::h2::h2_norm(&a, &b, &c) {
        Some(n) if n <= bound * (1.0 + 1e-9) => Ok((Some(bound), Some(n))),
        other => Err(DesignError::H2AboveBound { norm: other.unwrap_or(f64::INFINITY), bound }),
    }
}

#[allow(non_snake_case, clippy::too_many_arguments)]
fn finish(
    model: &DesignModel,
    kind: ControllerKind,
    class: Option<&PerturbationClass>,
    settings: SynthesisSettings,
    v: lmi::Vars,
    gamma_min: f64,
    status: SolverStatus,
    time: f64,
    iters: u32,
    cert: Certificate,
) -> Result<Design, DesignError> {
    let chol = v.X.clone().cholesky().ok_or(DesignError::SingularX)?;
    // K_s = Y X⁻¹  ⇔  K_sᵀ = X⁻¹ Yᵀ.
    let (t, ti) = state_scaling(model);
    // u = u_scale·K_s·x_s = u_scale·K_s·T⁻¹·x.
    let K = chol.solve(&v.Y.transpose()).transpose() * &ti * settings.u_scale;
    if K.iter().any(|x| !x.is_finite()) {
        return Err(DesignError::SingularX);
    }
    let typical_force_n = crate::analysis::norm2(&(&K * &t));
    if typical_force_n > settings.max_typical_force_n {
        return Err(DesignError::GainTooLarge {
            force_n: typical_force_n,
            limit_n: settings.max_typical_force_n,
            backoff: settings.backoff,
        });
    }
    verified_norm(model, &K, v.gamma)?;
    let (h2_bound, h2_norm) = verified_h2(model, &K, &v.Z)?;
    // LPV: the second vertex's gain, and the frozen loops across θ, each verified by the
    // Hamiltonian norm (independent of the LMIs) against the one γ.
    let (K_high, lpv_norms) = match settings.lpv_rho_high {
        None => (None, Vec::new()),
        Some(hi) => {
            let K2 = chol.solve(&v.Y2.transpose()).transpose() * &ti * settings.u_scale;
            if K2.iter().any(|x| !x.is_finite()) {
                return Err(DesignError::SingularX);
            }
            let force_n = crate::analysis::norm2(&(&K2 * &t));
            if force_n > settings.max_typical_force_n {
                return Err(DesignError::GainTooLarge {
                    force_n,
                    limit_n: settings.max_typical_force_n,
                    backoff: settings.backoff,
                });
            }
            let mut norms = Vec::new();
            for theta in [0.0, 0.25, 0.5, 0.75, 1.0] {
                let mut m = model.clone();
                m.D[(1, 0)] = theta * model.D[(1, 0)] + (1.0 - theta) * hi;
                let gamma = theta * v.gamma + (1.0 - theta) * v.gamma2;
                norms.push(verified_norm(&m, &(&K * theta + &K2 * (1.0 - theta)), gamma)?);
            }
            (Some(K2), norms)
        }
    };
    Ok(Design {
        kind,
        model: model.clone(),
        K,
        K_high,
        lpv_norms,
        gamma_high: settings.lpv_rho_high.map(|_| v.gamma2),
        gamma: v.gamma,
        h2_bound,
        h2_norm,
        gamma_min,
        gamma_min_margin: settings.margin,
        epsilon: class.map(|_| v.eps),
        class: class.cloned(),
        lmi_max_eig: cert.lmi_max_eig,
        x_min_eig: cert.x_min_eig,
        certified_margin: cert.margin,
        typical_force_n,
        settings,
        status: format!("{status:?}"),
        solve_time_s: time,
        iterations: iters,
        descent: None,
        derate: None,
        output_scale: 1.0,
    })
}

/// The gain in solver units from a solution: K_s = Y X⁻¹.
fn gain_of(v: &lmi::Vars) -> Option<DMatrix<f64>> {
    let k = v.X.clone().cholesky()?.solve(&v.Y.transpose()).transpose();
    k.iter().all(|x| x.is_finite()).then_some(k)
}

/// The nominal loop's H2 norm with gain `k` (solver units; the norm is the same in SI).
fn h2_of(p: &ScaledProblem, k: &DMatrix<f64>) -> Option<f64> {
    crate::h2::h2_norm(&(&p.A + &p.B * k), &p.B1, &(&p.C + &p.D * k))
}

/// ∂‖T‖₂²/∂K = 2(DᵀC_K + BᵀL)W, with A_K W + W A_Kᵀ + B1B1ᵀ = 0 and A_Kᵀ L + L A_K + C_KᵀC_K = 0.
fn h2_gradient(p: &ScaledProblem, k: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let (a, c) = (&p.A + &p.B * k, &p.C + &p.D * k);
    let w = crate::riccati::lyapunov(&a.transpose(), &(-(&p.B1 * p.B1.transpose())))?;
    let l = crate::riccati::lyapunov(&a, &(-(c.transpose() * &c)))?;
    let g = (p.D.transpose() * &c + p.B.transpose() * l) * w * 2.0;
    g.iter().all(|x| x.is_finite()).then_some(g)
}

/// A certified point of a stage: the solver's variables, its status and the certificate.
type Certified = (lmi::Vars, SolverStatus, Certificate);

/// The gain-fixed LMI that the H2 descent and the body-velocity derating both walk along: the
/// stage's bounded-real or nonfragile LMI at its γ and margin with its H2 blocks and the gain
/// fixed ([`lmi::solve_at_gain`]), so every point they keep is certified as the stage is.
#[derive(Clone, Copy)]
struct GainFixed<'a> {
    model: &'a DesignModel,
    p: &'a ScaledProblem,
    layout: Layout,
    gamma: f64,
    margin: f64,
    settings: &'a SynthesisSettings,
}

impl GainFixed<'_> {
    /// The LMI with the gain fixed at `k` (solver units), if solved and certified; its solve
    /// time and iterations are added to the design's.
    fn certified_at(&self, k: &DMatrix<f64>, what: &'static str, time: &mut f64, iters: &mut u32) -> Option<Certified> {
        let s = lmi::solve_at_gain(self.p, Objective::MinH2(self.gamma), self.margin, k);
        *time += s.solve_time_s;
        *iters += s.iterations;
        accept(&s, what).ok()?;
        let v = self.layout.unpack(&s.x);
        certify(self.p, &v).ok().map(|c| (v, s.status, c))
    }
}

/// Gain-fixed solves the descent may spend at most (each about 0.05 s on these models; the
/// checked-in designs stop earlier, when the step has shrunk below 1e-3 of the gain).
const DESCENT_SOLVES: u32 = 40;

/// The H2 descent: from the mixed stage's certified gain K₀, the largest t of K₀ + t(K_LQ − K₀)
/// (bisection) and then gradient steps on ‖T‖₂ with a backtracking step, each candidate gain
/// kept only if its H2 norm is lower *and* the LMI with the gain fixed (the same bounded-real or
/// nonfragile LMI at the same γ and margin, with its H2 blocks: [`lmi::solve_at_gain`]) is
/// solved and certified. So the design ends at a gain whose every claim is certified as the
/// mixed design's is, with a lower H2 norm — the H2 bound is then that solve's √tr Z for this
/// gain. Deterministic: a fixed budget of solves, no randomness.
fn descend(
    stage: &GainFixed,
    (v0, status0, cert0): Certified,
    time: &mut f64,
    iters: &mut u32,
) -> (lmi::Vars, SolverStatus, Certificate, Descent) {
    let GainFixed { model, p, settings, .. } = *stage;
    let start = gain_of(&v0).and_then(|k| h2_of(p, &k).map(|h| (k, h)));
    let Some((k0, h0)) = start else {
        return (
            v0,
            status0,
            cert0,
            Descent { h2_start: f64::NAN, h2_end: f64::NAN, segment_t: 0.0, steps: 0, solves: 0 },
        );
    };
    let solves = std::cell::Cell::new(0u32);
    let mut certified_at = |k: &DMatrix<f64>| {
        solves.set(solves.get() + 1);
        stage.certified_at(k, "H2 descent", time, iters)
    };
    let mut best = (k0.clone(), h0, v0, status0, cert0);
    // A candidate is kept if its H2 norm is lower and its certificate holds.
    let mut try_gain = |k: DMatrix<f64>, best: &mut (DMatrix<f64>, f64, lmi::Vars, SolverStatus, Certificate)| {
        let h = h2_of(p, &k).filter(|h| *h < best.1)?;
        let (v, st, c) = certified_at(&k)?;
        *best = (k, h, v, st, c);
        Some(())
    };
    // The segment towards the LQ gain (in solver units: K_s = K T / u_scale): its end first, then
    // bisection for the last t where the certificate holds.
    let mut segment_t = 0.0;
    let (t_scale, _) = state_scaling(model);
    if let Some(lq) = crate::h2::lq_gain(model).map(|k| k * &t_scale / settings.u_scale) {
        let along = |t: f64| &k0 + (&lq - &k0) * t;
        if try_gain(along(1.0), &mut best).is_some() {
            segment_t = 1.0;
        } else {
            let (mut lo, mut hi) = (0.0, 1.0);
            for _ in 0..9 {
                let t = 0.5 * (lo + hi);
                if try_gain(along(t), &mut best).is_some() {
                    segment_t = t;
                    lo = t;
                } else {
                    hi = t;
                }
            }
        }
    }
    // Gradient steps with a backtracking step (relative to the gain's size).
    let mut steps = 0;
    let mut alpha = 0.05;
    while settings.h2_descent == H2Descent::Gradient && solves.get() < DESCENT_SOLVES && alpha > 1e-3 {
        let Some(g) = h2_gradient(p, &best.0) else { break };
        let gn = g.norm();
        if gn.is_nan() || gn <= 0.0 {
            break;
        }
        let k = &best.0 - &g * (alpha * best.0.norm() / gn);
        if try_gain(k, &mut best).is_some() {
            steps += 1;
            alpha = (alpha * 2.0).min(0.4);
        } else {
            alpha *= 0.5;
        }
    }
    let solves = solves.get();
    let (_, h_end, v, st, c) = best;
    (v, st, c, Descent { h2_start: h0, h2_end: h_end, segment_t, steps, solves })
}

/// The body-velocity derating: from the certified gain K₀ (after the H2 stage and descent), the
/// segment towards K₀ with its body-velocity column scaled by `settings.body_velocity_scale`; its
/// end first, then bisection for the last point where the LMI with the gain fixed (the same
/// bounded-real or nonfragile LMI at the same γ and margin, with its H2 blocks) is solved and
/// certified. Unlike the descent, a candidate is not required to lower the H2 norm: the
/// derating trades nominal H2 for what the model does not hold (the damper's transmission of
/// the bogie's motion when its current is high). Deterministic: at most ten solves.
fn derate(
    stage: &GainFixed,
    (v0, status0, cert0): Certified,
    time: &mut f64,
    iters: &mut u32,
) -> (lmi::Vars, SolverStatus, Certificate, Derate) {
    let GainFixed { model, p, settings, .. } = *stage;
    let scale = settings.body_velocity_scale;
    let Some(k0) = gain_of(&v0) else {
        let d = Derate {
            requested: scale,
            reached: 1.0,
            gain_before: f64::NAN,
            gain_after: f64::NAN,
            h2_before: f64::NAN,
            h2_after: f64::NAN,
            solves: 0,
        };
        return (v0, status0, cert0, d);
    };
    let h0 = h2_of(p, &k0).unwrap_or(f64::NAN);
    // The column of state 0 in solver units: K_s = K T / u_scale with T diagonal, so scaling it
    // scales the SI gain's column by the same factor.
    let mut target = k0.clone();
    target.column_mut(0).scale_mut(scale);
    let mut solves = 0u32;
    let mut certified_at = |k: &DMatrix<f64>| {
        solves += 1;
        // A gain whose nominal loop is unstable has no H2 norm and no certificate: not solved.
        h2_of(p, k)?;
        stage.certified_at(k, "body-velocity derating", time, iters)
    };
    let along = |t: f64| &k0 + (&target - &k0) * t;
    let mut best = (0.0, v0, status0, cert0);
    if let Some((v, st, c)) = certified_at(&along(1.0)) {
        best = (1.0, v, st, c);
    } else {
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..9 {
            let t = 0.5 * (lo + hi);
            if let Some((v, st, c)) = certified_at(&along(t)) {
                best = (t, v, st, c);
                lo = t;
            } else {
                hi = t;
            }
        }
    }
    let (t, v, st, c) = best;
    let k_end = gain_of(&v).unwrap_or_else(|| along(t));
    let d = Derate {
        requested: scale,
        reached: 1.0 - t * (1.0 - scale),
        gain_before: k0[(0, 0)] * settings.u_scale / model.x_typ[0],
        gain_after: k_end[(0, 0)] * settings.u_scale / model.x_typ[0],
        h2_before: h0,
        h2_after: h2_of(p, &k_end).unwrap_or(f64::NAN),
        solves,
    };
    (v, st, c, d)
}
