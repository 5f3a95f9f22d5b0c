//! Any gain-file text: the loader (the daemon's, with its re-verification of the certificate)
//! returns a gain set or an error — no panic, no hang in an eigenvalue or norm computation on
//! inf/NaN/huge entries (files with `B = 1e308`, `K = -1e308` or `H = [[]]` once got through).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data)
        && let Ok(g) = gains::GainFile::parse(text, "fuzz.toml", None)
    {
        let _ = g.reverify("fuzz.toml");
    }
});
