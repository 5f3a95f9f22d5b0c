//! The README's bus table is the DBC's: every message with its identifier, length, period and
//! sender, and no row the DBC does not have. A message added to the DBC without its row (or a
//! period changed on one side) fails here.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use std::collections::BTreeMap;

#[test]
fn the_readme_bus_table_lists_the_dbc() {
    let readme = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../README.md");
    let text = std::fs::read_to_string(&readme).unwrap();
    // | 0x100 | SensorFront | 8 | 1 ms | vehicle | content |
    let rows: BTreeMap<u32, Vec<String>> = text
        .lines()
        .filter(|l| l.starts_with("| 0x"))
        .map(|l| {
            let cells: Vec<String> = l.trim_matches('|').split('|').map(|c| c.trim().to_string()).collect();
            (u32::from_str_radix(cells[0].trim_start_matches("0x"), 16).unwrap(), cells)
        })
        .collect();
    for m in dbc::MESSAGES {
        let row =
            rows.get(&m.id.raw()).unwrap_or_else(|| panic!("README has no row for {} (0x{:X})", m.name, m.id.raw()));
        let from = match m.sender {
            "Emulator" => "vehicle",
            "Rig" => "rig",
            other => other,
        };
        let want = [m.name.to_string(), m.len.to_string(), format!("{} ms", m.cycle_time_ms), from.to_string()];
        assert_eq!(row[1..5], want, "README row of 0x{:X}", m.id.raw());
    }
    assert_eq!(rows.len(), dbc::MESSAGES.len(), "README rows {:?} beside the DBC's messages", rows.keys());
}
