//! Stepping an FMU alone, its outputs recorded at every communication point: to inspect an FMU
//! and to cross-check this importer against another one (FMPy) on the same FMU.

use crate::{Causality, Fmu, FmuError, VarType};

/// Every numeric output at every communication point.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    /// Column names: `name` for a scalar, `name[i]` for the i-th value of an array.
    pub columns: Vec<String>,
    /// Outputs that are not numbers (String, Binary, Clock), not recorded.
    pub skipped: Vec<String>,
    /// `(time, values)` per communication point, the initial one first.
    pub rows: Vec<(f64, Vec<f64>)>,
    /// The FMU ended the simulation at this time (the last row), before the stop time.
    pub terminated_at_s: Option<f64>,
}

impl Trace {
    /// The trace as CSV: a `time` column, then [`Self::columns`]; numbers in Rust's shortest
    /// round-trip form.
    pub fn to_csv(&self) -> String {
        let mut out = String::from("time");
        for c in &self.columns {
            out.push(',');
            out.push_str(c);
        }
        out.push('\n');
        for (t, values) in &self.rows {
            out.push_str(&format!("{t:?}"));
            for v in values {
                out.push_str(&format!(",{v:?}"));
            }
            out.push('\n');
        }
        out
    }
}

/// Steps a new instance of `fmu` from `start_s` to `stop_s` by `step_s` with no inputs set.
///
/// Communication points are `start + k·step` (not accumulated sums), and the run stops at the
/// first point at or after `stop_s` within 1e-9 relative — FMPy's fixed-step master does the same,
/// so the two importers see the same step sizes.
pub fn trace(fmu: &Fmu, start_s: f64, stop_s: f64, step_s: f64) -> Result<Trace, FmuError> {
    if !(step_s.is_finite() && step_s > 0.0 && stop_s.is_finite() && start_s.is_finite() && stop_s >= start_s) {
        return Err(FmuError::Usage(format!("step {step_s} s from {start_s} s to {stop_s} s is not a run")));
    }
    let steps = ((stop_s - start_s) / step_s).ceil();
    if steps > 1e8 {
        return Err(FmuError::Usage(format!("{steps} steps: more than the 1e8 a trace records")));
    }
    let md = fmu.description();
    let outputs: Vec<_> = md.variables.iter().filter(|v| v.causality == Causality::Output).collect();
    let (numeric, other): (Vec<_>, Vec<_>) = outputs.into_iter().partition(|v| v.var_type.is_numeric());
    let mut columns = Vec::new();
    for v in &numeric {
        let n = md.value_count(v).map_err(|source| FmuError::Description { path: fmu.path().into(), source })?;
        if v.dimensions.is_empty() {
            columns.push(v.name.clone());
        } else {
            columns.extend((0..n).map(|i| format!("{}[{i}]", v.name)));
        }
    }
    let mut inst = fmu.instantiate("trace")?;
    inst.initialize(start_s, Some(stop_s))?;
    let mut rows = Vec::with_capacity(steps as usize + 1);
    // Scalar Float64 outputs are read in one call; the others one by one.
    let batch: Vec<u32> = numeric
        .iter()
        .filter(|v| v.var_type == VarType::Float64 && v.dimensions.is_empty())
        .map(|v| v.value_reference)
        .collect();
    let mut batch_values = vec![0.0; batch.len()];
    let mut sample = |inst: &mut crate::Instance, t: f64| -> Result<(), FmuError> {
        inst.get_f64(&batch, &mut batch_values)?;
        let mut next = batch_values.iter();
        let mut values = Vec::with_capacity(columns.len());
        for v in &numeric {
            if v.var_type == VarType::Float64 && v.dimensions.is_empty() {
                values.extend(next.next().copied());
            } else {
                values.extend(inst.read_numeric(v)?);
            }
        }
        rows.push((t, values));
        Ok(())
    };
    let mut t = start_s;
    sample(&mut inst, t)?;
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs());
    let mut k: u64 = 0;
    let mut terminated_at_s = None;
    while !(t > stop_s || close(t, stop_s)) {
        let next = start_s + (k + 1) as f64 * step_s;
        let stepped = inst.do_step(t, next - t)?;
        t = stepped.terminated_at_s.unwrap_or(next);
        k += 1;
        sample(&mut inst, t)?;
        if stepped.terminated_at_s.is_some() {
            terminated_at_s = Some(t);
            break;
        }
    }
    Ok(Trace { columns, skipped: other.iter().map(|v| v.name.clone()).collect(), rows, terminated_at_s })
}
