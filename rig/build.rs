//! Records the git commit the binary was built from (`RAILRIG_GIT_COMMIT`), for the provenance
//! `rig sim` writes into every report and MCAP file. A tree without git (a source tarball)
//! builds with "unknown". Only `.git`'s HEAD and the ref it names are watched, so a commit
//! rebuilds the crate and nothing else does.

use std::path::Path;
use std::process::Command;

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let git = root.join(".git");
    println!("cargo:rerun-if-changed={}", git.join("HEAD").display());
    if let Ok(head) = std::fs::read_to_string(git.join("HEAD"))
        && let Some(r) = head.trim().strip_prefix("ref: ")
    {
        println!("cargo:rerun-if-changed={}", git.join(r).display());
        println!("cargo:rerun-if-changed={}", git.join("packed-refs").display());
    }
    let commit = Command::new("git")
        .args(["rev-parse", "HEAD"])
        .current_dir(&root)
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown".into());
    println!("cargo:rustc-env=RAILRIG_GIT_COMMIT={commit}");
}
