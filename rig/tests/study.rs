//! `rig study` as a cluster would run it: shards as separate processes merge to the very
//! aggregate the unsharded study writes; a restarted study skips the runs it has; the figures do
//! not depend on `--jobs`. Runs the `rig` binary (#[ignore]: scripts/test.sh runs it).
#![cfg(feature = "study")]
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("railrig-study-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// 2 tracks x 2 seeds x (passive + nonfragile nominal + 1 draw) = 12 runs of 13 s.
fn spec(dir: &Path) -> PathBuf {
    spec_file(dir, "small.toml", "tracks = [\"low\", \"high\"]\nseeds = [1, 2]\ndraws = 1\n")
}

/// A spec of 13 s runs of passive and nonfragile H∞ on the default config, with `rest` after.
fn spec_file(dir: &Path, name: &str, rest: &str) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let p = dir.join(name);
    let config = root().join("rig/config/default.toml");
    std::fs::write(
        &p,
        format!("config = {config:?}\nduration_s = 13\ncontrollers = [\"passive\", \"nonfragile_hinf\"]\n{rest}"),
    )
    .unwrap();
    p
}

fn rig(args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_rig")).args(args).output().unwrap();
    assert!(out.status.success(), "rig {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    out
}

fn text(p: PathBuf) -> String {
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
#[ignore = "12 closed-loop runs, several times: scripts/test.sh runs it"]
fn shards_merge_to_the_unsharded_study_restarts_skip_and_jobs_change_nothing() {
    let base = tmp("all");
    let spec = spec(&base);
    let whole = base.join("whole");
    let out = rig(&["study", s(&spec), "--out", s(&whole), "--jobs", "2"]);
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(
        said.contains("12 runs in the study; 12 in this invocation: 0 done before (skipped), 12 run now"),
        "{said}"
    );
    let aggregate = text(whole.join("study.json"));
    let report = text(whole.join("study.md"));
    assert!(report.contains("| passive | 2 | 0 |") && report.contains("| nonfragile_hinf | 4 |"), "{report}");

    // Restarted: nothing to run, the same aggregate.
    let again = rig(&["study", s(&spec), "--out", s(&whole)]);
    let said = String::from_utf8_lossy(&again.stdout);
    assert!(said.contains("12 done before (skipped), 0 run now"), "{said}");
    assert_eq!(text(whole.join("study.json")), aggregate);

    // A run file lost (a node died before writing it): only that run is run again.
    let lost = std::fs::read_dir(whole.join("runs")).unwrap().next().unwrap().unwrap().path();
    std::fs::remove_file(&lost).unwrap();
    let said = String::from_utf8_lossy(&rig(&["study", s(&spec), "--out", s(&whole)]).stdout).into_owned();
    assert!(said.contains("11 done before (skipped), 1 run now"), "{said}");
    assert_eq!(text(whole.join("study.json")), aggregate);

    // Three shards, three processes at once, one job each, started by the cluster scripts as
    // the engines start them: two as Slurm array tasks, one as a Kubernetes Indexed Job's pod.
    let shard_dirs: Vec<PathBuf> = (0..3).map(|i| base.join(format!("shard-{i}"))).collect();
    let shard_sh = root().join("deploy/study/shard.sh");
    let engine: [&[(&str, &str)]; 3] = [
        &[("SLURM_ARRAY_TASK_ID", "0"), ("SLURM_ARRAY_TASK_COUNT", "3")],
        &[("SLURM_ARRAY_TASK_ID", "1"), ("SLURM_ARRAY_TASK_COUNT", "3")],
        &[("JOB_COMPLETION_INDEX", "2"), ("SHARDS", "3")],
    ];
    let children: Vec<_> = engine
        .iter()
        .map(|vars| {
            Command::new("bash")
                .arg(&shard_sh)
                .args([s(&spec), s(&base)])
                .env("RIG", env!("CARGO_BIN_EXE_rig"))
                .env("JOBS", "1")
                .envs(vars.iter().copied())
                .spawn()
                .unwrap()
        })
        .collect();
    for (i, c) in children.into_iter().enumerate() {
        let c = c.wait_with_output().unwrap();
        assert!(c.status.success(), "shard {i} failed");
        assert!(shard_dirs[i].join("runs").read_dir().unwrap().count() == 4, "shard {i}: 4 runs");
        assert!(!shard_dirs[i].join("study.json").exists(), "a shard alone is not the study");
    }
    let merge = Command::new("bash")
        .arg(root().join("deploy/study/merge.sh"))
        .arg(s(&base))
        .env("RIG", env!("CARGO_BIN_EXE_rig"))
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&merge.stdout);
    assert!(merge.status.success() && said.contains("merged 12 runs from 3 folders"), "{said}");
    let merged = base.join("merged");
    assert_eq!(text(merged.join("study.json")), aggregate, "merged shards = the unsharded study");
    assert_eq!(text(merged.join("study.md")), report);
    assert_eq!(text(merged.join("study_sperling.svg")), text(whole.join("study_sperling.svg")));
    // Run by run, too (jobs 1 in the shards, 2 in the whole study).
    for e in std::fs::read_dir(whole.join("runs")).unwrap() {
        let p = e.unwrap().path();
        assert_eq!(text(merged.join("runs").join(p.file_name().unwrap())), text(p.clone()), "{}", p.display());
    }

    // A missing shard is named, not merged over.
    let out = Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(["study", "merge", s(&shard_dirs[0]), s(&shard_dirs[1]), "--out", s(&base.join("partial"))])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("4 of 12 runs of this study are not in"), "{err}");
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn a_changed_spec_does_not_mix_with_the_runs_of_the_old_one() {
    let base = tmp("changed");
    let spec = spec(&base);
    let out = base.join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(
        out.join("study-spec.json"),
        r#"{"schema":"railrig.study.spec/1","name":"x","fingerprint":"fnv1a64:0000000000000000","spec":{"config":"/x","vehicle":null,"actuator":"semi-active","duration_s":13.0,"controllers":["passive"],"tracks":["low"],"seeds":[1],"speeds_kmh":[],"vehicles":[],"draws":0}}"#,
    )
    .unwrap();
    let r = Command::new(env!("CARGO_BIN_EXE_rig")).args(["study", s(&spec), "--out", s(&out)]).output().unwrap();
    assert_eq!(r.status.code(), Some(1));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("holds another study") && err.contains("use another --out"), "{err}");
    for bad in [("duration_s = 13", "duration_s = 1"), ("\"high\"", "\"gravel\"")] {
        std::fs::write(&spec, text(spec.clone()).replace(bad.0, bad.1)).unwrap();
        let r = Command::new(env!("CARGO_BIN_EXE_rig"))
            .args(["study", s(&spec), "--out", s(&base.join("bad"))])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success() && err.contains("small.toml") && err.lines().count() == 1, "{bad:?}: {err}");
        std::fs::write(&spec, text(spec.clone()).replace(bad.1, bad.0)).unwrap();
    }
    let _ = std::fs::remove_dir_all(&base);
}

/// `noise_seeds`: every track seed once per noise seed, under run IDs that name it. The passive
/// car (which reads no sensor) rides the same under any noise, the closed loop does not.
#[test]
#[ignore = "4 closed-loop runs: scripts/test.sh runs it"]
fn noise_seeds_multiply_the_runs_and_move_the_closed_loop_alone() {
    let base = tmp("noise");
    let p = spec_file(&base, "noise.toml", "tracks = [\"low\"]\nseeds = [1]\nnoise_seeds = [100, 102]\n");
    let out = base.join("out");
    let said = String::from_utf8_lossy(&rig(&["study", s(&p), "--out", s(&out), "--jobs", "2"]).stdout).into_owned();
    assert!(said.contains("4 runs in the study"), "{said}");
    let run = |id: &str| -> serde_json::Value {
        serde_json::from_str(&text(out.join("runs").join(format!("{id}.json")))).unwrap()
    };
    let (p100, p102) =
        (run("000000-passive-low-s1n100-vnom-nominal-d0"), run("000002-passive-low-s1n102-vnom-nominal-d0"));
    let (h100, h102) = (
        run("000001-nonfragile_hinf-low-s1n100-vnom-nominal-d0"),
        run("000003-nonfragile_hinf-low-s1n102-vnom-nominal-d0"),
    );
    assert_eq!(h100["key"]["noise_seed"], 100);
    assert_eq!(p100["lateral_rms_mps2"], p102["lateral_rms_mps2"]);
    assert_ne!(h100["lateral_rms_mps2"], h102["lateral_rms_mps2"]);
    let _ = std::fs::remove_dir_all(&base);
}
