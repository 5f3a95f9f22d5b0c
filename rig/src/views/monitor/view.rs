//! The monitor's screen (ratatui) and its keys: a title line, one table row per message with its
//! signals wrapped to the width, a help line. Drawn from a [`BusTable`]; no I/O here, so a test
//! draws it on ratatui's `TestBackend` and reads the text back.

use ratatui::Frame;
use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyEventKind, KeyModifiers};
use ratatui::layout::{Constraint, Layout};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span, Text};
use ratatui::widgets::{Cell, Paragraph, Row, Table};

use super::table::{BusTable, MessageRow, e2e_text};
use dbc::CanId;
use dbc::e2e::E2eStatus;

/// What the user asked for with the last key.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// Nothing beyond a redraw.
    None,
    /// Leave the monitor.
    Quit,
    /// The screen was frozen (`true`) or let go (`false`); frames are still counted meanwhile.
    Pause(bool),
}

/// The view's state: pause, the filter and its editing line, the scroll offset.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Ui {
    paused: bool,
    filter: String,
    editing: Option<String>,
    scroll: usize,
}

impl Ui {
    /// True while the screen is frozen.
    pub fn paused(&self) -> bool {
        self.paused
    }

    /// The applied filter (empty: every message).
    pub fn filter(&self) -> &str {
        &self.filter
    }

    /// One key: `q`/Ctrl-C quit, `p`/space pause, `/` edit the filter (Enter applies, Esc
    /// cancels), Esc clears it, arrows and PgUp/PgDn scroll.
    pub fn key(&mut self, k: KeyEvent) -> Action {
        if k.kind == KeyEventKind::Release {
            return Action::None;
        }
        if k.modifiers.contains(KeyModifiers::CONTROL) && k.code == KeyCode::Char('c') {
            return Action::Quit;
        }
        if let Some(line) = &mut self.editing {
            match k.code {
                KeyCode::Enter => {
                    self.filter = line.trim().to_string();
                    self.editing = None;
                    self.scroll = 0;
                }
                KeyCode::Esc => self.editing = None,
                KeyCode::Backspace => {
                    line.pop();
                }
                KeyCode::Char(c) if line.len() < 64 => line.push(c),
                _ => {}
            }
            return Action::None;
        }
        match k.code {
            KeyCode::Char('q') => Action::Quit,
            KeyCode::Char('p') | KeyCode::Char(' ') => {
                self.paused = !self.paused;
                Action::Pause(self.paused)
            }
            KeyCode::Char('/') | KeyCode::Char('f') => {
                self.editing = Some(self.filter.clone());
                Action::None
            }
            KeyCode::Esc => {
                self.filter.clear();
                self.scroll = 0;
                Action::None
            }
            KeyCode::Down => self.scrolled(1),
            KeyCode::Up => self.scrolled(-1),
            KeyCode::PageDown => self.scrolled(10),
            KeyCode::PageUp => self.scrolled(-10),
            _ => Action::None,
        }
    }

    fn scrolled(&mut self, by: isize) -> Action {
        self.scroll = self.scroll.saturating_add_signed(by);
        Action::None
    }
}

/// True if a message passes the filter: any of its comma- or space-separated terms is the
/// identifier in hex (`100`, `0x100`) or a part of the name (any case).
pub fn passes(filter: &str, id: CanId, name: &str) -> bool {
    let mut terms = filter.split([',', ' ']).filter(|t| !t.is_empty()).peekable();
    if terms.peek().is_none() {
        return true;
    }
    let name = name.to_ascii_lowercase();
    terms.any(|t| {
        let hex = t.strip_prefix("0x").or_else(|| t.strip_prefix("0X")).unwrap_or(t);
        u32::from_str_radix(hex, 16).is_ok_and(|v| v == id.raw()) || name.contains(&t.to_ascii_lowercase())
    })
}

const HEADER: [&str; 8] = ["ID", "Message", "Hz / DBC", "Frames", "E2E", "Gaps", "Errors", "Signals"];
const FIXED_WIDTHS: [u16; 7] = [3, 16, 13, 9, 12, 5, 6];
const SPACING: u16 = 1;

/// Draws the whole screen. `now_ns` on the bus's clock (the rates' silence test).
pub fn draw(f: &mut Frame, table: &BusTable, ui: &Ui, bus: &str, now_ns: u64) {
    let [title, body, help] =
        Layout::vertical([Constraint::Length(1), Constraint::Min(3), Constraint::Length(1)]).areas(f.area());
    f.render_widget(Paragraph::new(title_line(table, ui, bus, now_ns)), title);

    let fixed: u16 = FIXED_WIDTHS.iter().sum::<u16>() + SPACING * FIXED_WIDTHS.len() as u16;
    let signals_width = usize::from(body.width.saturating_sub(fixed).max(12));
    let mut rows: Vec<Row> = table
        .rows()
        .iter()
        .filter(|r| passes(&ui.filter, r.spec().id, r.spec().name))
        .map(|r| message_row(r, signals_width, now_ns))
        .collect();
    rows.extend(table.unknown().iter().filter(|u| passes(&ui.filter, u.id, "")).map(|u| {
        let data: Vec<String> = u.last.data().iter().map(|b| format!("{b:02X}")).collect();
        Row::new(vec![
            Cell::from(u.id.to_string()),
            Cell::from("(not in DBC)").style(Style::new().fg(Color::Yellow)),
            Cell::from("—"),
            Cell::from(u.frames.to_string()),
            Cell::from(""),
            Cell::from(""),
            Cell::from(""),
            Cell::from(format!("data {}", data.join(" "))),
        ])
    }));
    let skip = ui.scroll.min(rows.len().saturating_sub(1));
    let widths = FIXED_WIDTHS.iter().map(|w| Constraint::Length(*w)).chain([Constraint::Fill(1)]);
    let header = Row::new(HEADER).style(Style::new().add_modifier(Modifier::BOLD | Modifier::UNDERLINED));
    f.render_widget(Table::new(rows.into_iter().skip(skip), widths).header(header).column_spacing(SPACING), body);
    f.render_widget(Paragraph::new(help_line(ui)).style(Style::new().add_modifier(Modifier::REVERSED)), help);
}

fn title_line(table: &BusTable, ui: &Ui, bus: &str, now_ns: u64) -> Line<'static> {
    let elapsed_s = table.first_rx_ns().map_or(0.0, |t0| now_ns.saturating_sub(t0) as f64 / 1e9);
    let (errors, dropped, last) = table.bus_errors();
    let unknown = table.unknown().len() as u64 + u64::from(table.unknown_overflow() > 0);
    let mut spans = vec![
        Span::styled(" rig monitor ", Style::new().add_modifier(Modifier::BOLD)),
        Span::raw(format!(" {bus}  frames {}  {elapsed_s:.1} s  unknown IDs {unknown}  ", table.frames())),
        Span::styled(
            format!("bus errors {errors} ({dropped} lost)"),
            if errors > 0 { Style::new().fg(Color::Red) } else { Style::new() },
        ),
    ];
    if let Some(last) = last {
        spans.push(Span::styled(format!(" last: {last}"), Style::new().fg(Color::Red)));
    }
    if ui.paused {
        spans.push(Span::styled("  PAUSED ", Style::new().fg(Color::Black).bg(Color::Yellow)));
    }
    if !ui.filter.is_empty() {
        spans.push(Span::raw(format!("  filter: {}", ui.filter)));
    }
    Line::from(spans)
}

fn help_line(ui: &Ui) -> Line<'static> {
    match &ui.editing {
        Some(line) => {
            Line::from(format!(" filter (hex IDs or names, comma-separated): {line}_   Enter apply  Esc cancel"))
        }
        None => Line::from(" q quit  p pause  / filter  Esc clear filter  ↑↓ scroll"),
    }
}

fn message_row(r: &MessageRow, signals_width: usize, now_ns: u64) -> Row<'static> {
    let spec = r.spec();
    let nominal = r.nominal_hz();
    let rate = r.rate_hz(now_ns);
    let rate_text = format!(
        "{}/{}",
        rate.map_or("—".to_string(), |v| format!("{v:.1}")),
        nominal.map_or("—".to_string(), |v| format!("{v:.0}"))
    );
    let rate_style = match (rate, nominal) {
        (Some(0.0), _) => Style::new().fg(Color::Red),
        (Some(v), Some(n)) if (v / n - 1.0).abs() <= 0.1 => Style::new().fg(Color::Green),
        (Some(_), Some(_)) => Style::new().fg(Color::Yellow),
        _ => Style::new(),
    };
    let (e2e_cell, gaps) = match (r.e2e_counters(), r.last_e2e()) {
        (None, _) => (Cell::from("none"), String::new()),
        (Some(c), None) => (Cell::from("—"), c.lost.to_string()),
        (Some(c), Some(s)) => {
            let style =
                if matches!(s, E2eStatus::Ok) { Style::new().fg(Color::Green) } else { Style::new().fg(Color::Red) };
            (Cell::from(e2e_text(s)).style(style), c.lost.to_string())
        }
    };
    let mut lines = signal_lines(r, signals_width);
    if let Some(e) = r.last_error() {
        let ago_s = now_ns.saturating_sub(e.at_ns) as f64 / 1e9;
        lines.push(Line::styled(format!("last error {ago_s:.1} s ago: {}", e.text), Style::new().fg(Color::Red)));
    }
    let height = lines.len().max(1) as u16;
    let errors = r.errors();
    Row::new(vec![
        Cell::from(spec.id.to_string()),
        Cell::from(spec.name),
        Cell::from(rate_text).style(rate_style),
        Cell::from(r.frames().to_string()),
        e2e_cell,
        Cell::from(gaps),
        Cell::from(errors.to_string()).style(if errors > 0 { Style::new().fg(Color::Red) } else { Style::new() }),
        Cell::from(Text::from(lines)),
    ])
    .height(height)
}

/// `name value unit` per signal (the E2E header is the E2E column), packed into lines of
/// `width` characters.
fn signal_lines(r: &MessageRow, width: usize) -> Vec<Line<'static>> {
    let Some(values) = r.values() else {
        return vec![Line::styled("no frame decoded yet", Style::new().fg(Color::DarkGray))];
    };
    let spec = r.spec();
    let header = spec.e2e.map(|l| [l.crc_signal, l.counter_signal]);
    let mut lines = Vec::new();
    let mut line = String::new();
    for (i, (s, v)) in spec.signals.iter().zip(values).enumerate() {
        if header.is_some_and(|h| h.contains(&i)) {
            continue;
        }
        let mut entry = format!("{} ", s.name);
        crate::recording::decode::push_value(&mut entry, s, *v);
        if !line.is_empty() && line.chars().count() + 2 + entry.chars().count() > width {
            lines.push(Line::from(std::mem::take(&mut line)));
        }
        if !line.is_empty() {
            line.push_str("  ");
        }
        line.push_str(&entry);
    }
    if !line.is_empty() {
        lines.push(Line::from(line));
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;
    use ratatui::crossterm::event::KeyEvent;

    fn press(ui: &mut Ui, code: KeyCode) -> Action {
        ui.key(KeyEvent::new(code, KeyModifiers::NONE))
    }

    #[test]
    fn keys_pause_filter_and_quit() {
        let mut ui = Ui::default();
        assert_eq!(press(&mut ui, KeyCode::Char('p')), Action::Pause(true));
        assert_eq!(press(&mut ui, KeyCode::Char(' ')), Action::Pause(false));
        press(&mut ui, KeyCode::Char('/'));
        // While editing, q is a letter of the filter, not quit.
        for c in "0x1q".chars() {
            assert_eq!(press(&mut ui, KeyCode::Char(c)), Action::None);
        }
        press(&mut ui, KeyCode::Backspace);
        press(&mut ui, KeyCode::Char('0'));
        press(&mut ui, KeyCode::Char('0'));
        press(&mut ui, KeyCode::Enter);
        assert_eq!(ui.filter(), "0x100");
        press(&mut ui, KeyCode::Char('/'));
        press(&mut ui, KeyCode::Char('x'));
        press(&mut ui, KeyCode::Esc);
        assert_eq!(ui.filter(), "0x100", "Esc while editing cancels the edit only");
        press(&mut ui, KeyCode::Esc);
        assert_eq!(ui.filter(), "");
        assert_eq!(ui.key(KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL)), Action::Quit);
        assert_eq!(press(&mut ui, KeyCode::Char('q')), Action::Quit);
    }

    #[test]
    fn the_filter_takes_hex_ids_and_names() {
        let id = CanId::standard_const(0x100);
        assert!(passes("", id, "SensorFront"));
        assert!(passes("100", id, "SensorFront"));
        assert!(passes("0x100", id, "SensorFront"));
        assert!(passes("0x200, sensorf", id, "SensorFront"));
        assert!(!passes("0x101", id, "SensorFront"));
        assert!(!passes("rig", id, "SensorFront"));
    }
}
