//! Every file a `--help` names exists: a user copies the example lines as they are. Each
//! subcommand's long help (and `study merge`'s) is scanned for repository paths.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use std::path::Path;
use std::process::Command;

const TOP: [&str; 9] = ["rig/", "gains/", "deploy/", "docs/", "plant-emulator/", "dbc/", "tests/", "scripts/", "fuzz/"];

fn help(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_rig")).args(args).arg("--help").output().unwrap();
    assert!(out.status.success(), "rig {args:?} --help");
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn every_path_in_every_help_exists() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let top = help(&[]);
    let commands: Vec<String> = top
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .filter(|c| c != "help")
        .collect();
    assert!(commands.len() >= 10, "{commands:?}");
    let mut pages = vec![(String::from("rig"), top.clone())];
    for c in &commands {
        pages.push((format!("rig {c}"), help(&[c])));
    }
    pages.push(("rig study merge".into(), help(&["study", "merge"])));
    let mut checked = 0;
    for (page, text) in &pages {
        for word in text.split(|ch: char| ch.is_whitespace() || "()[],;\"'`=".contains(ch)) {
            let word = word.trim_end_matches(['.', ':']);
            if !TOP.iter().any(|t| word.starts_with(t)) || word.contains('*') {
                continue;
            }
            assert!(root.join(word).exists(), "`{page} --help` names {word}, which does not exist");
            checked += 1;
        }
    }
    assert!(checked >= 3, "only {checked} paths found: the scan is broken");
}
