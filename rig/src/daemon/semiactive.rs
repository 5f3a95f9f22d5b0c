//! Semi-active realisation: a desired damper force becomes a coil current.
//!
//! A damper can only dissipate: the force it puts on the car body opposes the body-minus-bogie
//! stroke velocity. A desired force that does that is realised by the current that produces it
//! (inverse of the measured damper table); one that does not gets the minimum current
//! (clipped-optimal control, Dyke et al. 1996). Currents are then limited in range and rate.
//!
//! The inverse model comes from the damper test bench table (`plant-emulator characterise`):
//! force at peak stroke velocity for a grid of currents and velocities, as a test engineer
//! measures it — never from the emulator's internal model.

/// Why a damper table was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TableError {
    /// Line `line` is not `current_a,velocity_mps,force_n`.
    #[error("damper table line {line}: {message}")]
    Line {
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// Not a full grid, too small, or not monotone.
    #[error("damper table: {0}")]
    Shape(String),
}

/// The measured damper: force(|v|, i) on a grid, monotone in both.
#[derive(Debug, Clone, PartialEq)]
pub struct DamperTable {
    currents: Vec<f64>,
    velocities: Vec<f64>,
    /// forces[ci][vi], N, positive.
    forces: Vec<Vec<f64>>,
}

fn interp(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    // Below the first point: linear from the origin (a damper has no force at rest).
    if x <= xs[0] {
        return ys[0] * (x / xs[0]).max(0.0);
    }
    for k in 1..xs.len() {
        if x <= xs[k] {
            let t = (x - xs[k - 1]) / (xs[k] - xs[k - 1]);
            return ys[k - 1] + t * (ys[k] - ys[k - 1]);
        }
    }
    // Above the last point: extend the last segment.
    let n = xs.len() - 1;
    ys[n] + (x - xs[n]) * (ys[n] - ys[n - 1]) / (xs[n] - xs[n - 1])
}

impl DamperTable {
    /// Parses the CSV of the damper bench (`#` comments, a header, then rows).
    pub fn from_csv(text: &str) -> Result<Self, TableError> {
        let mut rows = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let t = line.trim();
            if t.is_empty() || t.starts_with('#') || t.starts_with("current_a") {
                continue;
            }
            let f: Vec<&str> = t.split(',').collect();
            let bad = |m: &str| TableError::Line { line: i + 1, message: m.to_string() };
            if f.len() != 3 {
                return Err(bad("expected 3 fields: current_a,velocity_mps,force_n"));
            }
            let mut v = [0.0; 3];
            for (slot, s) in v.iter_mut().zip(&f) {
                *slot = s.trim().parse::<f64>().map_err(|_| bad(&format!("not a number: {s:?}")))?;
                if !slot.is_finite() {
                    return Err(bad("non-finite value"));
                }
            }
            rows.push(v);
        }
        let mut currents: Vec<f64> = rows.iter().map(|r| r[0]).collect();
        currents.sort_by(f64::total_cmp);
        currents.dedup();
        let mut velocities: Vec<f64> = rows.iter().map(|r| r[1]).collect();
        velocities.sort_by(f64::total_cmp);
        velocities.dedup();
        if currents.len() < 2 || velocities.len() < 2 || rows.len() != currents.len() * velocities.len() {
            return Err(TableError::Shape(format!(
                "need a full grid of at least 2 currents x 2 velocities, got {} rows for {} x {}",
                rows.len(),
                currents.len(),
                velocities.len()
            )));
        }
        if velocities[0] <= 0.0 || currents[0] < 0.0 {
            return Err(TableError::Shape("velocities must be > 0 and currents >= 0".into()));
        }
        let mut forces = vec![vec![f64::NAN; velocities.len()]; currents.len()];
        for r in &rows {
            let ci = currents.iter().position(|&c| c == r[0]).unwrap_or(0);
            let vi = velocities.iter().position(|&v| v == r[1]).unwrap_or(0);
            forces[ci][vi] = r[2];
        }
        for (ci, row) in forces.iter().enumerate() {
            if row.iter().any(|f| f.is_nan()) {
                return Err(TableError::Shape("missing grid points".into()));
            }
            if row.windows(2).any(|w| w[1] <= w[0]) || row[0] <= 0.0 {
                return Err(TableError::Shape(format!("force not increasing with velocity at {} A", currents[ci])));
            }
        }
        for vi in 0..velocities.len() {
            if forces.windows(2).any(|w| w[1][vi] <= w[0][vi]) {
                return Err(TableError::Shape(format!("force not increasing with current at {} m/s", velocities[vi])));
            }
        }
        Ok(Self { currents, velocities, forces })
    }

    /// Force magnitude at stroke speed |v| and current i (bilinear; clamped in current).
    pub fn force(&self, speed_mps: f64, current_a: f64) -> f64 {
        let per_current: Vec<f64> =
            self.forces.iter().map(|row| interp(&self.velocities, row, speed_mps.abs())).collect();
        let i = current_a.clamp(self.currents[0], self.currents[self.currents.len() - 1]);
        interp(&self.currents, &per_current, i)
    }

    /// The current that makes force magnitude `force_n` at stroke speed |v|, clamped to the table's
    /// current range.
    pub fn current_for(&self, speed_mps: f64, force_n: f64) -> f64 {
        let v = speed_mps.abs();
        let (lo, hi) = (self.currents[0], self.currents[self.currents.len() - 1]);
        let f_at = |k: usize| interp(&self.velocities, &self.forces[k], v);
        if force_n <= f_at(0) {
            return lo;
        }
        for k in 1..self.currents.len() {
            let (f0, f1) = (f_at(k - 1), f_at(k));
            if force_n <= f1 {
                let t = if f1 > f0 { (force_n - f0) / (f1 - f0) } else { 0.0 };
                return self.currents[k - 1] + t * (self.currents[k] - self.currents[k - 1]);
            }
        }
        hi
    }

    /// Current limits of the table.
    pub fn current_range(&self) -> (f64, f64) {
        (self.currents[0], self.currents[self.currents.len() - 1])
    }
}

/// Limits applied to every command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurrentLimits {
    /// Minimum current, A.
    pub min_a: f64,
    /// Maximum current, A.
    pub max_a: f64,
    /// Largest change per cycle, A.
    pub max_step_a: f64,
}

/// Turns desired forces into currents, one damper.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Realiser {
    limits: CurrentLimits,
    last_a: f64,
}

/// The outcome for one damper and cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Realised {
    /// Current commanded, A.
    pub current_a: f64,
    /// The desired force could be produced (it opposed the stroke velocity).
    pub dissipative: bool,
}

impl Realiser {
    /// Starts at `initial_a`.
    pub fn new(limits: CurrentLimits, initial_a: f64) -> Self {
        Self { limits, last_a: initial_a.clamp(limits.min_a, limits.max_a) }
    }

    /// The current last commanded, A.
    pub fn last_a(&self) -> f64 {
        self.last_a
    }

    /// Records a current commanded outside the realiser (passive or fail-safe), so the rate
    /// limit starts from what the damper really has.
    pub fn hold(&mut self, current_a: f64) {
        self.last_a = current_a.clamp(self.limits.min_a, self.limits.max_a);
    }

    /// `force_on_body_n`: desired lateral force of the damper on the car body (+y);
    /// `stroke_velocity_mps`: body minus bogie at the damper.
    pub fn realise(&mut self, table: &DamperTable, force_on_body_n: f64, stroke_velocity_mps: f64) -> Realised {
        let l = self.limits;
        // A damper's force on the body is −F(v)·sign(v): it must oppose the stroke velocity.
        let dissipative = force_on_body_n * stroke_velocity_mps < 0.0;
        let target = if dissipative && force_on_body_n.is_finite() {
            table.current_for(stroke_velocity_mps, force_on_body_n.abs())
        } else {
            l.min_a
        };
        Realised { current_a: self.command(target), dissipative }
    }

    /// Commands a current through the limits, whatever law asked for it: clamped to
    /// [min_a, max_a] and moved at most `max_step_a` from the last command. A non-finite request
    /// holds the last current.
    pub fn command(&mut self, target_a: f64) -> f64 {
        let l = self.limits;
        let target = if target_a.is_finite() { target_a } else { self.last_a };
        let step = (target - self.last_a).clamp(-l.max_step_a, l.max_step_a);
        self.last_a = (self.last_a + step).clamp(l.min_a, l.max_a);
        self.last_a
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table() -> DamperTable {
        // F = (1000 + 5000 i) · v / 0.1 shaped: linear in v and i.
        let mut s = String::from("current_a,velocity_mps,force_n\n");
        for i in [0.0, 1.0, 2.0] {
            for v in [0.05, 0.1, 0.2] {
                s.push_str(&format!("{i},{v},{}\n", (1000.0 + 5000.0 * i) * v / 0.1 + 100.0 * i));
            }
        }
        DamperTable::from_csv(&s).unwrap()
    }

    #[test]
    fn inverse_of_a_known_table() {
        let t = table();
        for &(v, i) in &[(0.07, 0.3), (0.15, 1.7), (0.02, 1.0)] {
            let f = t.force(v, i);
            assert!((t.current_for(v, f) - i).abs() < 1e-9, "v {v} i {i}");
        }
        assert_eq!(t.current_for(0.1, 1e9), 2.0);
        assert_eq!(t.current_for(0.1, 0.0), 0.0);
    }

    #[test]
    fn clipped_optimal_and_limits() {
        let t = table();
        let lim = CurrentLimits { min_a: 0.0, max_a: 2.0, max_step_a: 0.5 };
        let mut r = Realiser::new(lim, 0.0);
        // Stroke extending (v > 0): a dissipative force on the body is negative.
        let out = r.realise(&t, -t.force(0.1, 1.2), 0.1);
        assert!(out.dissipative);
        assert!((out.current_a - 0.5).abs() < 1e-12, "rate-limited to 0.5 A per cycle");
        let out = r.realise(&t, -t.force(0.1, 1.2), 0.1);
        assert!((out.current_a - 1.0).abs() < 1e-12);
        let out = r.realise(&t, -t.force(0.1, 1.2), 0.1);
        assert!((out.current_a - 1.2).abs() < 1e-9);
        // A force along the stroke velocity cannot be made: minimum current.
        let out = r.realise(&t, 500.0, 0.1);
        assert!(!out.dissipative);
        assert!((out.current_a - 0.7).abs() < 1e-9, "moving toward 0 A at the rate limit");
        assert!(!r.realise(&t, f64::NAN, 0.1).dissipative);
    }

    #[test]
    fn bad_tables_are_refused_with_the_line() {
        assert!(matches!(
            DamperTable::from_csv("current_a,velocity_mps,force_n\n0,0.1\n"),
            Err(TableError::Line { line: 2, .. })
        ));
        assert!(matches!(DamperTable::from_csv("0,0.1,x\n"), Err(TableError::Line { line: 1, .. })));
        assert!(matches!(DamperTable::from_csv("0,0.1,10\n1,0.1,20\n"), Err(TableError::Shape(_))));
        let nonmono = "0,0.1,10\n0,0.2,5\n1,0.1,20\n1,0.2,30\n";
        assert!(matches!(DamperTable::from_csv(nonmono), Err(TableError::Shape(_))));
    }
}
