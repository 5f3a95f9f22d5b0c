//! Links the BLAS/LAPACK that clarabel's SDP cones call (feature `synthesis` only): Debian's
//! OpenBLAS, which carries LAPACK too, found by pkg-config (libopenblas-dev).

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    if std::env::var_os("CARGO_FEATURE_SYNTHESIS").is_none() {
        return;
    }
    if let Err(e) = pkg_config::Config::new().probe("openblas") {
        // pkg-config missing or no openblas.pc: try the linker's default path, and say why.
        println!("cargo:warning=pkg-config found no openblas ({e}); linking -lopenblas from the default path");
        println!("cargo:rustc-link-lib=dylib=openblas");
    }
}
