//! `rig study SPEC.toml`: sweeps at scale — controllers × tracks × seeds × speeds × vehicle
//! variants × gain-perturbation draws, one small JSON file per run, restartable (runs done are
//! skipped), sliceable for a cluster (`--shard I/N`, merged by `rig study merge`), and an
//! aggregate report (tables, a strip plot) in the style of `rig report`.
//!
//! [`spec`] lists the runs, [`runs`] runs them, [`aggregate`] sums them up. The aggregate is a
//! function of the run files alone, so any split into shards merges to the same bytes.

pub mod aggregate;
pub mod runs;
pub mod spec;

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use spec::{Shard, Study, StudySpec};

/// The study's spec as its runs saw it, in each output folder: what `merge` works from.
pub const SPEC_FILE: &str = "study-spec.json";
const SAVED_SCHEMA: &str = "railrig.study.spec/1";

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Saved {
    schema: String,
    /// The spec file's name, for the report's title.
    name: String,
    fingerprint: String,
    spec: StudySpec,
}

/// What one `rig study` invocation did.
#[derive(Debug)]
pub struct Outcome {
    /// Runs of the whole study.
    pub total: usize,
    /// This shard's runs: skipped (done before), run now, failed.
    pub executed: runs::Executed,
    /// The aggregate, when this invocation had every run (no shard, or the last one finished)
    /// and none failed.
    pub aggregate: Option<(aggregate::Aggregate, String)>,
}

/// Holds `out` (created if need be) for this process: a second `rig study` or merge on the
/// same folder is refused with the holder's PID instead of running every run a second time.
fn lock(out: &Path) -> anyhow::Result<fileio::FolderLock> {
    std::fs::create_dir_all(out).map_err(|e| anyhow::anyhow!("{}: {e}", out.display()))?;
    fileio::FolderLock::take(out)
        .map_err(|e| anyhow::anyhow!("{}: {e}; wait for it, or use another --out", out.display()))
}

/// Writes the study's spec beside its runs (`study-spec.json`, paths absolute, with the
/// fingerprint), or checks that the one there is this study's: a folder holds one study.
pub fn save(study: &Study, name: &str, out: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).map_err(|e| anyhow::anyhow!("{}: {e}", out.display()))?;
    let path = out.join(SPEC_FILE);
    if let Ok(text) = std::fs::read_to_string(&path) {
        let old: Saved = serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        anyhow::ensure!(
            old.fingerprint == study.fingerprint,
            "{} holds another study ({}, this one is {}): its spec or inputs changed; use another --out",
            out.display(),
            old.fingerprint,
            study.fingerprint
        );
        return Ok(());
    }
    let saved = Saved {
        schema: SAVED_SCHEMA.into(),
        name: name.into(),
        fingerprint: study.fingerprint.clone(),
        spec: study.saved()?,
    };
    fileio::write_atomic(&path, serde_json::to_string_pretty(&saved)? + "\n")
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

fn load_saved(dir: &Path) -> anyhow::Result<Saved> {
    let path = dir.join(SPEC_FILE);
    // A shard folder sits on a shared volume: what it holds is input like any other.
    let bad = |m: String| anyhow::Error::new(crate::cli::BadInput(format!("{}: {m}", path.display())));
    let text = fileio::read_text(&path, fileio::TEXT_MAX_BYTES)
        .map_err(|e| bad(format!("{e} (not the output folder of a `rig study`?)")))?;
    parse_saved(&text).map_err(bad)
}

fn parse_saved(text: &str) -> Result<Saved, String> {
    let s: Saved = serde_json::from_str(text).map_err(|e| e.to_string())?;
    if s.schema != SAVED_SCHEMA {
        return Err(format!("schema {:?}, expected {SAVED_SCHEMA}", s.schema));
    }
    Ok(s)
}

/// The study a saved spec's text stands for, as `merge` reads it from a shard folder (no file
/// is read: the fingerprint is the one saved).
pub fn study_of_saved(text: &str) -> anyhow::Result<Study> {
    let s = parse_saved(text).map_err(|e| crate::cli::BadInput(e.to_string()))?;
    Study::from_saved(s.spec, s.fingerprint)
}

fn spec_name(path: &Path) -> String {
    path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned())
}

/// Runs the spec's runs of `shard` not yet in `out`; writes the aggregate when the study is
/// complete in `out`.
pub fn run(
    spec_path: &Path,
    out: &Path,
    shard: Shard,
    jobs: usize,
    progress: impl Fn(usize, usize) + Sync,
) -> anyhow::Result<Outcome> {
    let study = Study::load(spec_path)?;
    let name = spec_name(spec_path);
    let _lock = lock(out)?;
    save(&study, &name, out)?;
    let executed = runs::execute(&study, out, shard, jobs, progress)?;
    if !executed.failed.is_empty() {
        return Ok(Outcome { total: study.runs.len(), executed, aggregate: None });
    }
    let aggregate = match aggregate::collect(&study, &[out]) {
        Ok(all) => {
            let a = aggregate::aggregate(&study, &all);
            let md = aggregate::write(&a, &all, out, &name)?;
            Some((a, md))
        }
        // A shard: the others are elsewhere; `merge` brings them together.
        Err(_) if shard != Shard::ALL => None,
        Err(e) => return Err(e),
    };
    Ok(Outcome { total: study.runs.len(), executed, aggregate })
}

/// Combines the output folders of a study's shards into `out`: the aggregate an unsharded run
/// writes, byte for byte, and every run file.
pub fn merge(dirs: &[PathBuf], out: &Path) -> anyhow::Result<(aggregate::Aggregate, String)> {
    let first = dirs.first().ok_or_else(|| anyhow::anyhow!("rig study merge: name the shards' output folders"))?;
    let saved = load_saved(first)?;
    for d in &dirs[1..] {
        let other = load_saved(d)?;
        anyhow::ensure!(
            other.fingerprint == saved.fingerprint,
            "{} is study {}, {} is study {}: only shards of one study merge",
            first.display(),
            saved.fingerprint,
            d.display(),
            other.fingerprint
        );
    }
    let study = Study::from_saved(saved.spec, saved.fingerprint)
        .map_err(|e| anyhow::Error::new(crate::cli::BadInput(format!("{}: {}", first.join(SPEC_FILE).display(), e))))?;
    let refs: Vec<&Path> = dirs.iter().map(PathBuf::as_path).collect();
    let all = aggregate::collect(&study, &refs)?;
    let _lock = lock(out)?;
    save(&study, &saved.name, out)?;
    let runs_out = runs::runs_dir(out);
    std::fs::create_dir_all(&runs_out).map_err(|e| anyhow::anyhow!("{}: {e}", runs_out.display()))?;
    for r in &all {
        let to = runs::run_file(out, &r.key);
        if runs::find(&study, out, &r.key) != runs::Found::Done(Box::new(r.clone())) {
            fileio::write_atomic(&to, r.to_file_text()).map_err(|e| anyhow::anyhow!("{}: {e}", to.display()))?;
        }
    }
    let a = aggregate::aggregate(&study, &all);
    let md = aggregate::write(&a, &all, out, &saved.name)?;
    Ok((a, md))
}
