//! What `rig study merge` reads from a shard folder on a shared volume: the saved spec
//! (study-spec.json) and a run file, split at the first NUL byte. The saved spec is a study or
//! an error (no file is read); a run file is taken only if it is that study's first run as
//! written, and a run taken aggregates without a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;
use rig::study::sweep::runs::{Found, judge};

fuzz_target!(|data: &[u8]| {
    let (saved, run) = match data.iter().position(|&b| b == 0) {
        Some(i) => (&data[..i], &data[i + 1..]),
        None => (data, &[][..]),
    };
    let (Ok(saved), Ok(run)) = (std::str::from_utf8(saved), std::str::from_utf8(run)) else { return };
    let Ok(study) = rig::study::sweep::study_of_saved(saved) else { return };
    assert!(!study.runs.is_empty() && study.runs.len() <= rig::study::sweep::spec::MAX_RUNS);
    let key = &study.runs[0];
    match judge(run, &study, key) {
        Found::Done(s) => {
            assert_eq!(&s.key, key);
            assert_eq!(s.clone().seal().content, s.content, "a run taken matches its hash");
            if study.runs.len() == 1 {
                let _ = rig::study::sweep::aggregate::aggregate(&study, &[*s]);
            }
        }
        Found::Unusable(why) => assert!(!why.is_empty()),
        Found::Absent => unreachable!("text was given"),
    }
});
