//! Shard folders of a study filled with synthetic run files, valid as `rig study merge` reads
//! them (the study's fingerprint, each run's key, sealed), without running a loop: what the
//! merge's time and memory are measured on at 10⁴ and 10⁵ runs (`scripts/merge-scale.sh`).
//!
//! Usage: cargo run --release -p rig --example synthetic_shards -- SPEC.toml SHARDS OUT

use std::path::PathBuf;

use rig::study::sweep::runs::{RUN_SCHEMA, RunSummary, run_file};
use rig::study::sweep::spec::{Shard, Study};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [spec, shards, out] = args.as_slice() else {
        anyhow::bail!("usage: synthetic_shards SPEC.toml SHARDS OUT");
    };
    let study = Study::load(spec.as_ref())?;
    let count: usize = shards.parse()?;
    anyhow::ensure!(count >= 1, "SHARDS must be at least 1");
    let name = PathBuf::from(spec).file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    for index in 0..count {
        let dir = PathBuf::from(out).join(format!("shard-{index}"));
        rig::study::sweep::save(&study, &name, &dir)?;
        std::fs::create_dir_all(dir.join("runs"))?;
        for key in study.runs.iter().filter(|k| Shard { index, count }.holds(k.index)) {
            // Figures that vary with the run, in the range real runs have.
            let x = (key.index as f64 * 0.618_033_988_75).fract();
            let s = RunSummary {
                schema: RUN_SCHEMA.into(),
                study: study.fingerprint.clone(),
                key: key.clone(),
                lateral_rms_mps2: 0.10 + 0.06 * x,
                max_lateral_mps2: 0.35 + 0.2 * x,
                sperling: 1.9 + 0.3 * x,
                failsafe_entries: 0,
                faults: 0,
                hunting: false,
                gains: Vec::new(),
                daemon_failsafe_cycles: 0,
                daemon_degraded_cycles: 0,
                content: String::new(),
            }
            .seal();
            std::fs::write(run_file(&dir, key), s.to_file_text())?;
        }
    }
    println!("{} runs in {count} shards under {out}", study.runs.len());
    Ok(())
}
