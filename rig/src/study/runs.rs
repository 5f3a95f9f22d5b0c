//! Running a study's runs: each one a closed loop in this process (as `rig sim` runs them), its
//! figures written as one small JSON file named by its run ID. A file that is there and belongs
//! to this study (same fingerprint, same run) is a run done: a restarted study skips it.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use plant_emulator::comfort;
use serde::{Deserialize, Serialize};

use super::spec::{RunKey, Shard, Study};
use crate::sim::{Perturbation, SimOptions, closed_loop, perturb, run_config};
use crate::state::fault;

/// Schema of a run's JSON file.
pub const RUN_SCHEMA: &str = "railrig.study.run/1";

/// One run's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSummary {
    /// [`RUN_SCHEMA`].
    pub schema: String,
    /// The study's fingerprint ([`Study::fingerprint`]).
    pub study: String,
    /// What the run is.
    pub key: RunKey,
    /// r.m.s. of the car-body lateral acceleration at the CG after the settle time, m/s².
    pub lateral_rms_mps2: f64,
    /// max |a| lateral, m/s².
    pub max_lateral_mps2: f64,
    /// Sperling index (lateral).
    pub sperling: f64,
    /// Entries into fail-safe before the shutdown cycle.
    pub failsafe_entries: u32,
    /// Fault bits seen (shutdown excluded).
    pub faults: u16,
    /// The vehicle hunted (running-stability verdict after the start-up).
    pub hunting: bool,
    /// The daemon config's gain fingerprints (vehicle parameters each gain file was designed for).
    pub gains: Vec<String>,
}

impl RunSummary {
    /// The loop did not survive: fail-safe, or the supervision saw it run away.
    pub fn broken(&self) -> bool {
        self.failsafe_entries > 0 || self.faults & (fault::DIVERGENCE | fault::ESTIMATOR | fault::GAIN) != 0
    }
}

/// The folder of the run files under a study's output folder.
pub fn runs_dir(out: &Path) -> PathBuf {
    out.join("runs")
}

/// What [`execute`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Executed {
    /// Runs in this shard.
    pub in_shard: usize,
    /// Of them, found done and skipped.
    pub skipped: usize,
    /// Run now.
    pub ran: usize,
}

/// The run file of `key`, if it is there and is this study's.
pub fn done(study: &Study, out: &Path, key: &RunKey) -> Option<RunSummary> {
    let text = std::fs::read_to_string(runs_dir(out).join(format!("{}.json", key.id()))).ok()?;
    let s: RunSummary = serde_json::from_str(&text).ok()?;
    (s.schema == RUN_SCHEMA && s.study == study.fingerprint && &s.key == key).then_some(s)
}

/// Runs the shard's runs not yet done, `jobs` at a time (0: one per core). `progress(done,
/// total)` after each run.
pub fn execute(
    study: &Study,
    out: &Path,
    shard: Shard,
    jobs: usize,
    progress: impl Fn(usize, usize) + Sync,
) -> anyhow::Result<Executed> {
    let dir = runs_dir(out);
    std::fs::create_dir_all(&dir).map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?;
    let mine: Vec<&RunKey> = study.runs.iter().filter(|r| shard.holds(r.index)).collect();
    let todo: Vec<&RunKey> = mine.iter().copied().filter(|r| done(study, out, r).is_none()).collect();
    let gain_dir = crate::sim::gain_dir_for(&study.config, study.actuator)?;
    let class = crate::sim::class_files(&gain_dir)?;
    let finished = AtomicUsize::new(0);
    let results = crate::sim::on_cores(&todo, jobs, |key| {
        let r = one(study, key, &gain_dir, &class).and_then(|s| write_atomic(&dir, key, &s));
        progress(finished.fetch_add(1, Ordering::Relaxed) + 1, todo.len());
        r
    });
    for r in results {
        r?;
    }
    Ok(Executed { in_shard: mine.len(), skipped: mine.len() - todo.len(), ran: todo.len() })
}

/// Written whole or not at all: a study killed mid-write leaves no half file to be taken as done.
fn write_atomic(dir: &Path, key: &RunKey, s: &RunSummary) -> anyhow::Result<()> {
    let path = dir.join(format!("{}.json", key.id()));
    fileio::write_atomic(&path, serde_json::to_string_pretty(s)? + "\n")
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

type Files = (gains::gainfile::LoadedGains, gains::gainfile::LoadedGains);

fn one(study: &Study, key: &RunKey, gain_dir: &Path, class: &Files) -> anyhow::Result<RunSummary> {
    let c = crate::sim::parse_controller(&key.controller).map_err(anyhow::Error::msg)?;
    let o = SimOptions {
        config: study.config.clone(),
        controllers: vec![c],
        vehicle: study.vehicle.clone(),
        speed_kmh: key.speed_kmh,
        track: key.track.clone(),
        duration_s: study.spec.duration_s,
        seed: key.seed,
        noise_seed: key.noise_seed,
        out: PathBuf::new(),
        perturbation: None,
        actuator: study.actuator,
        gains: Some(gain_dir.to_path_buf()),
        body: plant_emulator::BodyModel::Full,
        integrator: study.integrator,
        jobs: 1,
    };
    let cfg = run_config(&o.config, c, o.actuator, gain_dir)?;
    let mut plant = o.plant()?;
    let body = &mut plant.vehicle.car_body;
    body.mass_kg *= key.body_mass_scale;
    body.roll_inertia_kgm2 *= key.body_mass_scale;
    body.yaw_inertia_kgm2 *= key.body_mass_scale;
    let p = (key.draw > 0).then_some(Perturbation::Class(key.draw));
    let law = perturb(cfg.law.clone(), p, Some((&class.0, &class.1)));
    let mut sink = crate::fragility::Faults::default();
    let outcome = closed_loop(&cfg, law, plant, &mut sink)?;
    let skip = (crate::report::SETTLE_S * crate::report::FS) as usize;
    let lat: Vec<f64> = outcome.records.iter().skip(skip).map(|r| r.body.lateral_mps2).collect();
    let sperling = comfort::sperling(&lat, crate::report::FS, comfort::sperling_weight_lateral)
        .ok_or_else(|| anyhow::anyhow!("{}: run too short for a Sperling index", key.id()))?;
    let (rms, max) = (comfort::rms(&lat), comfort::max_abs(&lat));
    anyhow::ensure!(
        sperling.is_finite() && rms.is_finite() && max.is_finite(),
        "{}: the plant produced a non-finite acceleration",
        key.id()
    );
    Ok(RunSummary {
        schema: RUN_SCHEMA.into(),
        study: study.fingerprint.clone(),
        key: key.clone(),
        lateral_rms_mps2: rms,
        max_lateral_mps2: max,
        sperling,
        failsafe_entries: outcome.failsafe_entries.saturating_sub(1),
        faults: sink.bits,
        hunting: outcome.stability.unstable(),
        gains: cfg.gain_fingerprints.clone(),
    })
}
