//! `rig monitor` on any traffic and any keys: the table takes every frame (known, unknown,
//! short, corrupted, out of order), and the screen draws at any terminal size without a panic.
#![no_main]
use dbc::{CanFrame, CanId, TimedFrame};
use libfuzzer_sys::fuzz_target;
use ratatui::Terminal;
use ratatui::backend::TestBackend;
use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
use rig::views::monitor::table::BusTable;
use rig::views::monitor::view::{self, Ui};

fuzz_target!(|data: &[u8]| {
    let Some((&[w, h, nkeys], rest)) = data.split_first_chunk::<3>() else { return };
    let (keys, frames) = rest.split_at(usize::from(nkeys).min(rest.len()));
    let mut table = BusTable::new();
    let mut t_ns = 0u64;
    // 2 bytes id selector, 1 byte length, 8 bytes payload, 2 bytes time step (may go back).
    for rec in frames.chunks_exact(13) {
        let sel = u16::from_le_bytes([rec[0], rec[1]]);
        let id = if sel & 0x8000 == 0 {
            dbc::MESSAGES[usize::from(sel) % dbc::MESSAGES.len()].id
        } else if sel & 0x4000 == 0 {
            CanId::standard(sel & 0x7FF).unwrap_or(CanId::standard_const(0))
        } else {
            CanId::extended(u32::from(sel) << 13).unwrap_or(CanId::standard_const(0))
        };
        let mut payload = [0u8; 8];
        payload.copy_from_slice(&rec[3..11]);
        let Some(frame) = CanFrame::from_padded(id, rec[2] % 9, payload) else { continue };
        let step = i64::from(i16::from_le_bytes([rec[11], rec[12]])) * 10_000;
        t_ns = t_ns.saturating_add_signed(step);
        table.record(&TimedFrame { t_ns, frame });
    }
    let mut ui = Ui::default();
    for &k in keys {
        let code = match k {
            0 => KeyCode::Enter,
            1 => KeyCode::Esc,
            2 => KeyCode::Backspace,
            3 => KeyCode::Up,
            4 => KeyCode::Down,
            5 => KeyCode::PageDown,
            6 => KeyCode::PageUp,
            c => KeyCode::Char(char::from(c)),
        };
        let _ = ui.key(KeyEvent::new(code, KeyModifiers::NONE));
    }
    let (w, h) = (u16::from(w).max(1), u16::from(h % 100).max(1));
    // The test backend cannot fail (its error type is uninhabited).
    let Ok(mut term) = Terminal::new(TestBackend::new(w, h));
    let now_ns = t_ns.saturating_add(u64::from(nkeys) * 100_000_000);
    term.draw(|f| view::draw(f, &table, &ui, "socketcan:fuzz0", now_ns)).expect("the screen draws");
});
