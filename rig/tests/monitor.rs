//! `rig monitor`'s table and screen on real emulator traffic: every message the plant emulator
//! sends is on the screen with its DBC rate, clean E2E and values in its DBC range; a corrupted
//! and a lost frame show up where a commissioning engineer looks for them.
#![cfg(all(feature = "monitor", feature = "study"))]
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use dbc::TimedFrame;
use plant_emulator::emulator::{Clock, Emulator, EmulatorConfig};
use plant_emulator::track::TrackKind;
use plant_emulator::{LateralDampers, PlantConfig, Vehicle};
use ratatui::Terminal;
use ratatui::backend::TestBackend;
use rig::views::monitor::table::BusTable;
use rig::views::monitor::view::{self, Ui};

/// `seconds` of the emulator's frames, stamped as they would leave at 1 kHz.
fn emulator_traffic(seconds: f64) -> Vec<TimedFrame> {
    let plant = PlantConfig::new(
        Vehicle::default_vehicle(),
        TrackKind::parse("low").unwrap(),
        3,
        seconds + 1.0,
        LateralDampers::SemiActive,
    );
    let mut emu = Emulator::new(EmulatorConfig::new(plant, Clock::Lockstep));
    let (mut out, mut frames) = (Vec::new(), Vec::new());
    for tick in 0..(seconds * 1000.0) as u64 {
        emu.tick_frames(&mut frames).unwrap();
        for (k, f) in frames.iter().enumerate() {
            out.push(TimedFrame { t_ns: 1_000_000_000 + tick * 1_000_000 + k as u64 * 130_000, frame: *f });
        }
        emu.advance().unwrap();
    }
    out
}

fn screen(table: &BusTable, ui: &Ui, now_ns: u64) -> Vec<String> {
    let mut term = Terminal::new(TestBackend::new(180, 40)).unwrap();
    term.draw(|f| view::draw(f, table, ui, "mem:emulator", now_ns)).unwrap();
    let buf = term.backend().buffer();
    (0..buf.area.height)
        .map(|y| (0..buf.area.width).map(|x| buf[(x, y)].symbol().to_string()).collect::<String>())
        .collect()
}

fn line_of<'a>(screen: &'a [String], name: &str) -> &'a str {
    screen
        .iter()
        .find(|l| l.contains(&format!(" {name} ")))
        .map(String::as_str)
        .unwrap_or_else(|| panic!("{name} not on the screen:\n{}", screen.join("\n")))
}

#[test]
fn every_emulator_message_is_shown_with_its_rate_clean_e2e_and_values_in_range() {
    let traffic = emulator_traffic(3.0);
    let mut table = BusTable::new();
    for tf in &traffic {
        table.record(tf);
    }
    let now_ns = traffic.last().unwrap().t_ns;
    for (name, hz) in
        [("SensorFront", 1000.0), ("SensorRear", 1000.0), ("DamperFeedback", 100.0), ("EmulatorStatus", 10.0)]
    {
        let row = table.row(name).unwrap();
        let rate = row.rate_hz(now_ns).unwrap();
        assert!((rate / hz - 1.0).abs() < 0.02, "{name}: {rate} Hz, DBC {hz} Hz");
        let c = row.e2e_counters().unwrap();
        assert_eq!((c.frames, c.ok), (row.frames(), row.frames()), "{name}: {c:?}");
        assert_eq!(row.errors(), 0, "{name}: {:?}", row.last_error());
        for (s, v) in row.spec().signals.iter().zip(row.values().unwrap()) {
            assert!(v.is_finite() && *v >= s.min && *v <= s.max, "{name}.{}: {v}", s.name);
        }
    }
    // The plant moves: the body accelerometers are not stuck at zero.
    let front = table.row("SensorFront").unwrap();
    let accel =
        front.values().unwrap()[front.spec().signals.iter().position(|s| s.name == "body_accel_front_mps2").unwrap()];
    assert!(accel != 0.0 && accel.abs() < 2.0, "body accel {accel} m/s^2");
    // The controller's messages were never sent: shown, and said to be silent.
    assert_eq!(table.row("DamperCommand").unwrap().frames(), 0);

    let s = screen(&table, &Ui::default(), now_ns);
    println!("{}", s.join("\n"));
    assert!(s[0].contains("frames") && s[0].contains(&traffic.len().to_string()), "{}", s[0]);
    let sf = line_of(&s, "SensorFront");
    assert!(sf.starts_with("100 "), "{sf}");
    assert!(sf.contains("1000.0/1000") && sf.contains(" ok ") && sf.contains("body_accel_front_mps2 "), "{sf}");
    assert!(sf.contains(" m/s^2"), "SI units from the DBC: {sf}");
    assert!(line_of(&s, "DamperFeedback").contains("100.0/100"));
    assert!(line_of(&s, "EmulatorStatus").contains("10.0/10"));
    let cmd = line_of(&s, "DamperCommand");
    assert!(cmd.contains("—/1000") && cmd.contains("no frame decoded yet"), "{cmd}");
    // The E2E header is the E2E column's, not a signal.
    assert!(!s.iter().any(|l| l.contains("e2e_crc")));
}

#[test]
fn a_lost_and_a_corrupted_frame_are_on_the_screen_and_the_filter_keeps_what_it_names() {
    let traffic = emulator_traffic(1.5);
    let mut table = BusTable::new();
    let rear = dbc::message_by_name("SensorRear").unwrap().id;
    let mut rear_seen = 0;
    for tf in &traffic {
        let mut tf = *tf;
        if tf.frame.id() == rear {
            rear_seen += 1;
            match rear_seen {
                // Two frames deleted: one counter gap of 2.
                500 | 501 => continue,
                // One frame corrupted on the wire.
                900 => tf.frame.data_mut()[4] ^= 0x01,
                _ => {}
            }
        }
        table.record(&tf);
    }
    let row = table.row("SensorRear").unwrap();
    let c = row.e2e_counters().unwrap();
    // The corrupted frame is rejected, so its counter value is missing too when the next
    // arrives: gaps 2 + 1, errors 3 (the gap of 2, the CRC, the gap of 1).
    assert_eq!((c.lost, c.crc_mismatch), (3, 1), "{c:?}");
    assert_eq!(row.errors(), 3);
    let now_ns = traffic.last().unwrap().t_ns;
    let s = screen(&table, &Ui::default(), now_ns);
    let line = line_of(&s, "SensorRear");
    // E2E back to ok on the frames after; gaps 3, errors 3.
    assert!(line.contains(" ok ") && line.contains(" 3     3 "), "{line}");
    // The last error is the gap the corrupted frame left.
    assert!(s.iter().any(|l| l.contains("last error") && l.contains("lost 1")), "{}", s.join("\n"));

    // Filter "0x101,status": SensorRear and EmulatorStatus only.
    let mut ui = Ui::default();
    use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
    for k in
        std::iter::once(KeyCode::Char('/')).chain("0x101,status".chars().map(KeyCode::Char)).chain([KeyCode::Enter])
    {
        ui.key(KeyEvent::new(k, KeyModifiers::NONE));
    }
    let s = screen(&table, &ui, now_ns);
    let shown: Vec<&str> = ["SensorFront", "SensorRear", "DamperCommand", "RigStatus", "EmulatorStatus"]
        .into_iter()
        .filter(|n| s.iter().any(|l| l.contains(&format!(" {n} "))))
        .collect();
    assert_eq!(shown, ["SensorRear", "RigStatus", "EmulatorStatus"], "{}", s.join("\n"));
    assert!(s[0].contains("filter: 0x101,status"));
}
