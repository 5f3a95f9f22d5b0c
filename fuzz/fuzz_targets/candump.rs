//! Any candump text: the line parser and the reader (strict and skipping) never panic, and a
//! parsed line formats back to a line that parses to the same record (to the microsecond).
#![no_main]
use dbc::candump::{CandumpReader, format_line, parse_line};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        for line in text.lines() {
            if let Ok(r) = parse_line(line) {
                let mut out = String::new();
                format_line(&mut out, r.t_ns, r.iface, &r.frame).expect("formats");
                let back = parse_line(out.trim_end()).expect("our own line parses");
                // candump keeps microseconds: a finer stamp comes back truncated to them.
                let t_us = r.t_ns - r.t_ns % 1000;
                assert_eq!((back.t_ns, back.iface, back.frame), (t_us, r.iface, r.frame), "{out}");
            }
        }
    }
    for skip in [false, true] {
        let mut reader = CandumpReader::new(data, "fuzz").skip_bad_lines(skip);
        let mut n = 0u64;
        while let Some(r) = reader.next() {
            if r.is_err() {
                assert!(!skip || n == u64::MAX, "skipping reader returned an error");
                break;
            }
            n += 1;
        }
    }
});
