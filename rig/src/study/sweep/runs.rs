//! Running a study's runs: each one a closed loop in this process (as `rig sim` runs them), its
//! figures written as one small JSON file named by its run ID. A file that is there, belongs to
//! this study (same fingerprint, same run) and still matches its content hash is a run done: a
//! restarted study skips it. A file that fails the hash was edited or damaged after it was
//! written: it is reported and run again, never taken. A run that fails leaves `ID.failed`
//! (its error) beside the others, which go on.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use plant_emulator::comfort;
use serde::{Deserialize, Serialize};

use super::spec::{RunKey, Shard, Study};
use crate::daemon::state::fault;
use crate::study::sim::{Perturbation, SimOptions, closed_loop, perturb, run_config};

/// Schema of a run's JSON file.
pub const RUN_SCHEMA: &str = "railrig.study.run/2";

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
    /// Unstable running by EN 14363 (the verdict after the start-up; flange-contact warnings aside).
    pub hunting: bool,
    /// The daemon config's gain fingerprints (vehicle parameters each gain file was designed for).
    pub gains: Vec<String>,
    /// Cycles the daemon spent in fail-safe, its law off (the shutdown cycle excluded).
    pub daemon_failsafe_cycles: u64,
    /// Cycles a non-passive law was back in passive mode after a fault.
    pub daemon_degraded_cycles: u64,
    /// FNV-1a 64 of this file as written with this field empty ([`RunSummary::seal`]): an edit
    /// or a damaged copy shows. It detects, it does not sign: whoever edits a file on purpose
    /// can recompute it.
    pub content: String,
}

impl RunSummary {
    /// The loop did not survive: fail-safe, or the supervision saw it run away.
    pub fn broken(&self) -> bool {
        self.failsafe_entries > 0 || self.faults & (fault::DIVERGENCE | fault::ESTIMATOR | fault::GAIN) != 0
    }

    fn hash(&self) -> String {
        let mut bare = self.clone();
        bare.content = String::new();
        let text = serde_json::to_string_pretty(&bare).unwrap_or_default();
        super::spec::fnv1a64([text.as_bytes()])
    }

    /// Sets [`RunSummary::content`].
    pub fn seal(mut self) -> Self {
        self.content = self.hash();
        self
    }

    /// The file as written: pretty JSON, one newline.
    pub fn to_file_text(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default() + "\n"
    }
}

/// What a folder holds for one run.
#[derive(Debug, Clone, PartialEq)]
pub enum Found {
    /// No file: the run is to be done.
    Absent,
    /// The run, done, its content as written.
    Done(Box<RunSummary>),
    /// A file that is not this study's run as written: why (unreadable, another schema or
    /// study, edited since it was written).
    Unusable(String),
}

/// The file of `key`'s run in `out`.
pub fn run_file(out: &Path, key: &RunKey) -> PathBuf {
    runs_dir(out).join(format!("{}.json", key.id()))
}

/// The error of `key`'s run, left by a run that failed.
pub fn failed_file(out: &Path, key: &RunKey) -> PathBuf {
    runs_dir(out).join(format!("{}.failed", key.id()))
}

/// What `out` holds for `key`.
pub fn find(study: &Study, out: &Path, key: &RunKey) -> Found {
    match fileio::read_text(&run_file(out, key), fileio::TEXT_MAX_BYTES) {
        Ok(text) => judge(&text, study, key),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Found::Absent,
        Err(e) => Found::Unusable(e.to_string()),
    }
}

/// What the text of `key`'s run file is worth to `study`.
pub fn judge(text: &str, study: &Study, key: &RunKey) -> Found {
    let s: RunSummary = match serde_json::from_str(text) {
        Ok(s) => s,
        Err(e) => return Found::Unusable(format!("not a run file of schema {RUN_SCHEMA}: {e}")),
    };
    if s.schema != RUN_SCHEMA {
        Found::Unusable(format!("schema {:?}, expected {RUN_SCHEMA}", s.schema))
    } else if s.study != study.fingerprint {
        Found::Unusable(format!("a run of study {}, this one is {}", s.study, study.fingerprint))
    } else if &s.key != key {
        Found::Unusable("its key is not the run its name says".into())
    } else if s.hash() != s.content {
        Found::Unusable(format!("its content does not match its hash {} (edited or damaged)", s.content))
    } else {
        Found::Done(Box::new(s))
    }
}

/// The folder of the run files under a study's output folder.
pub fn runs_dir(out: &Path) -> PathBuf {
    out.join("runs")
}

/// What [`execute`] did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Executed {
    /// Runs in this shard.
    pub in_shard: usize,
    /// Of them, found done and skipped.
    pub skipped: usize,
    /// Run now (failed ones included).
    pub ran: usize,
    /// Files found but not taken, run again: `(file, why)`.
    pub rerun: Vec<(PathBuf, String)>,
    /// Runs that failed: `(run ID, error)`.
    pub failed: Vec<(String, String)>,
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
    let mut todo: Vec<&RunKey> = Vec::new();
    let mut rerun = Vec::new();
    for key in &mine {
        match find(study, out, key) {
            Found::Done(_) => {}
            Found::Absent => todo.push(key),
            Found::Unusable(why) => {
                rerun.push((run_file(out, key), why));
                todo.push(key);
            }
        }
    }
    let gain_dir = crate::study::sim::gain_dir_for(&study.config, study.actuator)?;
    let class = crate::study::sim::class_files(&gain_dir)?;
    let finished = AtomicUsize::new(0);
    // Each run's file is written as soon as the run ends, not after the shard: a task killed or
    // preempted mid-shard keeps every run it finished, and its restart skips them.
    let results = crate::study::jobs::on_cores(&todo, jobs, |key| {
        let r = record(out, key, one(study, key, &gain_dir, &class));
        progress(finished.fetch_add(1, Ordering::Relaxed) + 1, todo.len());
        r
    });
    let mut failed = Vec::new();
    for (key, r) in todo.iter().zip(results) {
        if let Some(why) = r? {
            failed.push((key.id(), why));
        }
    }
    Ok(Executed { in_shard: mine.len(), skipped: mine.len() - todo.len(), ran: todo.len(), rerun, failed })
}

/// Writes one run's outcome: its file (whole or not at all: a study killed mid-write leaves no
/// half file), or, for the run's own failure (its inputs, its plant), `ID.failed` with the reason,
/// returned so the others go on. Err only when the file cannot be written.
fn record(out: &Path, key: &RunKey, r: anyhow::Result<RunSummary>) -> anyhow::Result<Option<String>> {
    let failed_path = failed_file(out, key);
    match r {
        Ok(s) => {
            let path = run_file(out, key);
            fileio::write_atomic(&path, s.seal().to_file_text())
                .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
            let _ = std::fs::remove_file(&failed_path);
            Ok(None)
        }
        Err(e) => {
            let why = crate::cli::one_line(&e);
            fileio::write_atomic(&failed_path, format!("{why}\n"))
                .map_err(|e| anyhow::anyhow!("{}: {e}", failed_path.display()))?;
            Ok(Some(why))
        }
    }
}

type Files = (gains::gainfile::LoadedGains, gains::gainfile::LoadedGains);

fn one(study: &Study, key: &RunKey, gain_dir: &Path, class: &Files) -> anyhow::Result<RunSummary> {
    let c = crate::study::sim::parse_controller(&key.controller).map_err(anyhow::Error::msg)?;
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
        fmu: study.fmu.clone(),
    };
    let cfg = run_config(&o.config, c, o.actuator, gain_dir)?;
    let mut plant = o.plant()?;
    let body = &mut plant.vehicle.car_body;
    body.mass_kg *= key.body_mass_scale;
    body.roll_inertia_kgm2 *= key.body_mass_scale;
    body.yaw_inertia_kgm2 *= key.body_mass_scale;
    let p = (key.draw > 0).then_some(Perturbation::Class(key.draw));
    let law = perturb(cfg.law.clone(), p, Some((&class.0, &class.1)));
    let mut sink = crate::study::fragility::Faults::default();
    let outcome = match &study.fmu {
        Some(choice) => {
            let setup = choice.open(o.actuator.is_force_commanded(), &key.track)?;
            let outcome = crate::study::sim::closed_loop_fmu(&cfg, law, plant, &setup, &mut sink)?;
            if let Some(fault) = &outcome.plant_fault {
                anyhow::bail!("{}: {fault}", key.id());
            }
            outcome
        }
        None => closed_loop(&cfg, law, plant, &mut sink)?,
    };
    let skip = (crate::study::ride::SETTLE_S * crate::study::ride::FS) as usize;
    let lat: Vec<f64> = outcome.records.iter().skip(skip).map(|r| r.body.lateral_mps2).collect();
    let sperling = comfort::sperling(&lat, crate::study::ride::FS, comfort::sperling_weight_lateral)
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
        daemon_failsafe_cycles: sink.modes.failsafe_cycles,
        daemon_degraded_cycles: sink.modes.degraded_cycles,
        content: String::new(),
    })
}
