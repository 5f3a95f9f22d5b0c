//! The paper's design models (its equations (9)–(10) and (19)–(20), restored in
//! `docs/gains.md`): yaw (2 states) and lateral/roll (4 states), with a weight on the force.

use nalgebra::DMatrix;

use crate::params::DesignParams;
use crate::weighting::{ComfortWeighting, TrackShaping};

pub use crate::subsystem::Subsystem;

/// Output weights of the evaluated output z = [acceleration, ρ·u].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weights {
    /// ρ: weight on the control force, (m/s²) per N. The paper's literal 1 makes the design
    /// inert (docs/gains.md); 5e-4 is the best semi-active point of the sweep there.
    pub rho: f64,
}

impl Default for Weights {
    fn default() -> Self {
        Self { rho: 5e-4 }
    }
}

/// ẋ = A x + B u + B1 w, z = C x + D u + D1 w; u in N, SI states.
#[derive(Debug, Clone, PartialEq)]
#[allow(non_snake_case)]
pub struct DesignModel {
    /// Which motion.
    pub subsystem: Subsystem,
    /// State matrix.
    pub A: DMatrix<f64>,
    /// Control input (per N).
    pub B: DMatrix<f64>,
    /// Disturbance input (track-side velocity).
    pub B1: DMatrix<f64>,
    /// Evaluated output from the state.
    pub C: DMatrix<f64>,
    /// Evaluated output from the control.
    pub D: DMatrix<f64>,
    /// Evaluated output from the disturbance.
    pub D1: DMatrix<f64>,
    /// Typical state amplitudes in ride (SI, model order): the solver's state units and the
    /// weighting E = diag(1/x_typ) of the default perturbation class. Default
    /// [`Subsystem::typical_state`]; a vehicle file's `[design]` section or `--x-typ` overrides it.
    pub x_typ: Vec<f64>,
    /// The frequency shaping this model is augmented with (comfort-weighted designs), if any.
    pub shaping: Option<Shaping>,
}

/// The frequency shaping of a comfort-weighted design (`docs/gains.md`, "Comfort-weighted
/// designs"): the track-side velocity w is the output of [`TrackShaping`] driven by a unit
/// white disturbance n, and the acceleration output is weighted by a [`ComfortWeighting`]. The
/// augmented state is [x, w, x_c]: w is estimable (body velocity minus stroke velocity) and x_c is
/// the comfort filter run on the measured acceleration, so u = K x_aug is implementable.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shaping {
    /// The comfort weighting on the acceleration.
    pub weighting: ComfortWeighting,
    /// The track-velocity shaping.
    pub track: TrackShaping,
    /// Weight α of a third output, the unweighted acceleration (0: none). The comfort weighting
    /// alone leaves the broadband r.m.s. to the controller's discretion; z = [W a, ρu, α a]
    /// trades Sperling against r.m.s. (`docs/gains.md`, "Mixed criterion").
    pub raw_accel_weight: f64,
}

impl Shaping {
    /// The comfort weighting and track shaping alone (no unweighted-acceleration output).
    pub fn new(weighting: ComfortWeighting, track: TrackShaping) -> Self {
        Self { weighting, track, raw_accel_weight: 0.0 }
    }

    /// Whether `w` is an admissible unweighted-acceleration weight: finite, in [0, 100] (the CLI,
    /// the model and the gain-file loader all ask here).
    pub fn raw_accel_weight_ok(w: f64) -> bool {
        w.is_finite() && (0.0..=100.0).contains(&w)
    }

    /// Rows of the performance output z: 2, or 3 with the unweighted acceleration.
    pub fn z_rows(&self) -> usize {
        if self.raw_accel_weight > 0.0 { 3 } else { 2 }
    }

    /// Number of states the shaping adds.
    pub fn extra_states(&self) -> usize {
        1 + self.weighting.filter().n()
    }
}

impl DesignModel {
    /// The model of one subsystem.
    #[allow(non_snake_case)]
    pub fn new(subsystem: Subsystem, p: &DesignParams, w: Weights) -> Self {
        let rho = w.rho;
        match subsystem {
            Subsystem::Yaw => {
                let g = p.l * p.l / p.jcz;
                let A = DMatrix::from_row_slice(2, 2, &[-2.0 * p.c2y * g, -2.0 * p.k2y * g, 1.0, 0.0]);
                let B = DMatrix::from_row_slice(2, 1, &[2.0 * g, 0.0]);
                let B1 = DMatrix::from_row_slice(2, 1, &[2.0 * p.c2y * g, -1.0]);
                let C = DMatrix::from_row_slice(2, 2, &[A[(0, 0)], A[(0, 1)], 0.0, 0.0]);
                let D = DMatrix::from_row_slice(2, 1, &[2.0 * g, rho]);
                let D1 = DMatrix::from_row_slice(2, 1, &[2.0 * p.c2y * g, 0.0]);
                Self { subsystem, A, B, B1, C, D, D1, x_typ: subsystem.typical_state().to_vec(), shaping: None }
            }
            Subsystem::Lateral => {
                let (m, j) = (p.mc, p.jcx);
                #[rustfmt::skip]
                let A = DMatrix::from_row_slice(4, 4, &[
                    -2.0 * p.c2y / m, -2.0 * p.k2y / m, 2.0 * p.c2y * p.h2 / m, 2.0 * p.k2y * p.h1 / m,
                    1.0, 0.0, 0.0, 0.0,
                    2.0 * p.c2y * p.h2 / j, 2.0 * p.k2y * p.h1 / j,
                    -2.0 * (p.c2y * p.h2 * p.h2 + p.c2z * p.b3 * p.b3) / j,
                    -2.0 * (p.k2y * p.h1 * p.h1 + p.k2z * p.b2 * p.b2) / j,
                    0.0, 0.0, 1.0, 0.0,
                ]);
                let B = DMatrix::from_row_slice(4, 1, &[2.0 / m, 0.0, -2.0 * p.h2 / j, 0.0]);
                let B1 = DMatrix::from_row_slice(4, 1, &[2.0 * p.c2y / m, -1.0, -2.0 * p.c2y * p.h2 / j, 0.0]);
                let mut C = DMatrix::zeros(2, 4);
                C.row_mut(0).copy_from(&A.row(0));
                let D = DMatrix::from_row_slice(2, 1, &[2.0 / m, rho]);
                let D1 = DMatrix::from_row_slice(2, 1, &[2.0 * p.c2y / m, 0.0]);
                Self { subsystem, A, B, B1, C, D, D1, x_typ: subsystem.typical_state().to_vec(), shaping: None }
            }
        }
    }

    /// The same model with other typical state amplitudes (each finite and > 0, one per state).
    pub fn with_typical_state(mut self, x_typ: &[f64]) -> Result<Self, crate::DesignError> {
        if x_typ.len() != self.n() || x_typ.iter().any(|x| !(x.is_finite() && *x > 0.0)) {
            return Err(crate::DesignError::BadSettings(format!(
                "typical state amplitudes {x_typ:?}: need {} values, each finite and > 0 ({})",
                self.n(),
                self.subsystem.states().join(", ")
            )));
        }
        self.x_typ = x_typ.to_vec();
        Ok(self)
    }

    /// This (unshaped) model augmented with a shaping: states [x, w, x_c], disturbance n (unit
    /// white, through the track filter), output z = [W(s)·acceleration, ρ·u].
    ///
    /// With the base model ẋ = A x + B u + B1 w, a = C₁x + D₁u + D1₁w (first output row) and the
    /// filters ẇ = A_v w + B_v n, ẋ_c = A_c x_c + B_c a, z₁ = C_c x_c + D_c a:
    ///
    /// ```text
    /// A' = [[A, B1, 0], [0, A_v, 0], [B_c C₁, B_c D1₁, A_c]]   B' = [B; 0; B_c D₁]   B1' = [0; B_v; 0]
    /// C' = [[D_c C₁, D_c D1₁, C_c], [0, 0, 0]]                 D' = [D_c D₁; ρ]       D1' = 0
    /// ```
    #[allow(non_snake_case)]
    pub fn shaped(&self, shaping: Shaping) -> Result<Self, crate::DesignError> {
        if self.shaping.is_some() {
            return Err(crate::DesignError::BadSettings("the model is already shaped".into()));
        }
        if !Shaping::raw_accel_weight_ok(shaping.raw_accel_weight) {
            return Err(crate::DesignError::BadSettings(format!(
                "unweighted-acceleration weight {}: must be in [0, 100]",
                shaping.raw_accel_weight
            )));
        }
        if !(shaping.track.corner_radps.is_finite() && shaping.track.corner_radps > 0.0) {
            return Err(crate::DesignError::BadSettings(format!(
                "track shaping corner {} rad/s: must be finite and > 0",
                shaping.track.corner_radps
            )));
        }
        let (v, c) = (shaping.track.filter(), shaping.weighting.filter());
        let (n0, nv, nc) = (self.n(), v.n(), c.n());
        let n = n0 + nv + nc;
        let c1 = self.C.rows(0, 1).into_owned();
        let (d_1, d1_1) = (self.D[(0, 0)], self.D1[(0, 0)]);
        let mut A = DMatrix::zeros(n, n);
        A.view_mut((0, 0), (n0, n0)).copy_from(&self.A);
        A.view_mut((0, n0), (n0, nv)).copy_from(&(&self.B1 * &v.C));
        A.view_mut((n0, n0), (nv, nv)).copy_from(&v.A);
        A.view_mut((n0 + nv, 0), (nc, n0)).copy_from(&(&c.B * &c1));
        A.view_mut((n0 + nv, n0), (nc, nv)).copy_from(&(&c.B * d1_1 * &v.C));
        A.view_mut((n0 + nv, n0 + nv), (nc, nc)).copy_from(&c.A);
        let mut B = DMatrix::zeros(n, 1);
        B.view_mut((0, 0), (n0, 1)).copy_from(&self.B);
        B.view_mut((n0 + nv, 0), (nc, 1)).copy_from(&(&c.B * d_1));
        let mut B1 = DMatrix::zeros(n, 1);
        B1.view_mut((n0, 0), (nv, 1)).copy_from(&v.B);
        let nz = shaping.z_rows();
        let mut C = DMatrix::zeros(nz, n);
        C.view_mut((0, 0), (1, n0)).copy_from(&(&c1 * c.D));
        C.view_mut((0, n0), (1, nv)).copy_from(&(&v.C * (c.D * d1_1)));
        C.view_mut((0, n0 + nv), (1, nc)).copy_from(&c.C);
        let mut D = DMatrix::zeros(nz, 1);
        D[(0, 0)] = c.D * d_1;
        D[(1, 0)] = self.D[(1, 0)];
        if nz == 3 {
            // The acceleration itself: the base states, and the track velocity through B1.
            let a = shaping.raw_accel_weight;
            C.view_mut((2, 0), (1, n0)).copy_from(&(&c1 * a));
            C.view_mut((2, n0), (1, nv)).copy_from(&(&v.C * (a * d1_1)));
            D[(2, 0)] = a * d_1;
        }
        let D1 = DMatrix::zeros(nz, 1);
        // Typical amplitudes: the track-side velocity like the body's; the comfort states as
        // driven by 0.1 m/s² at 1 Hz (the ride band's middle).
        let mut x_typ = self.x_typ.clone();
        x_typ.push(self.x_typ[0]);
        x_typ.extend(c.state_amplitudes(1.0, 0.1));
        Ok(Self { subsystem: self.subsystem, A, B, B1, C, D, D1, x_typ, shaping: Some(shaping) })
    }

    /// The unshaped model's state dimension.
    pub fn base_n(&self) -> usize {
        self.subsystem.states().len()
    }

    /// State names with units, in model order (the shaped states after the paper's).
    pub fn state_names(&self) -> Vec<String> {
        let mut v: Vec<String> = self.subsystem.states().iter().map(|s| s.to_string()).collect();
        if let Some(s) = &self.shaping {
            v.push("w_track_mps".into());
            v.extend((1..=s.weighting.filter().n()).map(|i| format!("comfort_{}_{i}", s.weighting.name())));
        }
        v
    }

    /// State dimension.
    pub fn n(&self) -> usize {
        self.A.nrows()
    }

    /// Control dimension.
    pub fn m(&self) -> usize {
        self.B.ncols()
    }

    /// Closed loop with u = K x: (A + B K, B1, C + D K, D1).
    #[allow(non_snake_case)]
    pub fn closed_loop(&self, K: &DMatrix<f64>) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        (&self.A + &self.B * K, self.B1.clone(), &self.C + &self.D * K, self.D1.clone())
    }
}
