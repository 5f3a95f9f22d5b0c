//! Generates the typed message API from `railrig.dbc`.
//!
//! The DBC is the single source of truth: this script parses it with `can-dbc`, validates what a
//! runtime codec relies on (signals inside the frame, no overlaps, E2E header layout, cycle times,
//! unique data IDs) and writes `$OUT_DIR/messages.rs`: a static table of message and signal specs
//! plus one struct per message whose fields are the physical values in SI units. A malformed DBC
//! fails the build with the file and line it was found on.
// A build script reports a failure by panicking: cargo prints the message and stops the build.
#![allow(clippy::panic, clippy::expect_used)]

use std::path::PathBuf;

#[path = "codegen.rs"]
mod codegen;

const DBC_FILE: &str = "railrig.dbc";

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    let path = manifest.join(DBC_FILE);
    println!("cargo:rerun-if-changed={DBC_FILE}");
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=codegen.rs");
    let text =
        std::fs::read_to_string(&path).unwrap_or_else(|e| fail(&format!("{}: cannot read: {e}", path.display())));
    match codegen::generate(&text) {
        Ok(code) => {
            let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets it"));
            std::fs::write(out.join("messages.rs"), code)
                .unwrap_or_else(|e| fail(&format!("cannot write messages.rs: {e}")));
        }
        Err(msg) => fail(&format!("dbc/{DBC_FILE}:{msg}")),
    }
}

fn fail(msg: &str) -> ! {
    // A panic in a build script prints the message and stops the build: what we want for a bad DBC.
    eprintln!("error: {msg}");
    panic!("{msg}");
}
