//! A study spec's text through the expander: parsed, checked and multiplied out into its runs
//! (with the repository's config, so that only the spec varies). Each is a study or an error;
//! none panics, wraps its run count or lists more runs than the limit, and every run's index
//! is its place and its ID is its own.
#![no_main]
use std::path::Path;

use libfuzzer_sys::fuzz_target;
use rig::study::sweep::spec::{MAX_RUNS, Study, StudySpec};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(mut spec) = fileio::parse_toml::<StudySpec>(text) else { return };
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    spec.config = "rig/config/default.toml".into();
    spec.vehicle = None;
    let Ok(study) = Study::new(spec, &root) else { return };
    assert!(!study.runs.is_empty() && study.runs.len() <= MAX_RUNS, "{} runs", study.runs.len());
    assert!(study.runs.iter().enumerate().all(|(i, r)| r.index == i));
    if study.runs.len() <= 10_000 {
        let ids: std::collections::BTreeSet<String> = study.runs.iter().map(|r| r.id()).collect();
        assert_eq!(ids.len(), study.runs.len(), "two runs share an ID");
    }
});
