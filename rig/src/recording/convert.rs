//! `rig convert` (candump log ⇄ MCAP) and `rig decode` (signals of every frame, like
//! `cantools decode --single-line`).

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

use super::mcapfile::{McapOut, Recorded};
use super::{Format, read_frames};

/// Converts `input` to `output` (formats by extension). Returns (frames, warning of a cut input).
pub fn convert(input: &Path, output: &Path, decoded: bool) -> anyhow::Result<(usize, Option<String>)> {
    // By device and inode: `same.mcap` and `./same.mcap`, or a hard link, are one file.
    anyhow::ensure!(
        input != output && !fileio::same_file(input, output),
        "{} and {} are the same file: converting it onto itself would erase it",
        input.display(),
        output.display()
    );
    let (frames, warn) = read_frames(input)?;
    match Format::of(output) {
        Format::Mcap => {
            let mut m = McapOut::create_whole(output, super::mcapfile::FileUse::Recording)?;
            m.metadata(
                "railrig.convert",
                std::collections::BTreeMap::from([("source".to_string(), input.display().to_string())]),
            )?;
            for r in &frames {
                m.frame(r, decoded)?;
            }
            m.finish()?;
        }
        Format::Candump => {
            let named = |e: std::io::Error| anyhow::anyhow!("{}: {e}", output.display());
            let (f, pending) = fileio::Pending::create(output).map_err(named)?;
            let mut w = dbc::candump::CandumpWriter::new(std::io::BufWriter::new(f));
            for r in &frames {
                w.write(r.t_ns, &r.iface, &r.frame).map_err(named)?;
            }
            let f = w.into_inner().map_err(named)?.into_inner().map_err(|e| named(e.into_error()))?;
            pending.commit(Some(&f)).map_err(named)?;
        }
    }
    Ok((frames.len(), warn))
}

/// One frame as a line: the candump line, then ` :: Message(signal: value unit, ...)` for a DBC
/// message (values to the signal's resolution, value-table names for enumerations) and its E2E
/// status (`e2e ok`, `e2e lost 2`, `e2e CRC mismatch`, …, from `e2e`'s receiver per message),
/// or the line alone for an unknown ID (kept raw).
pub fn decode_line(out: &mut String, r: &Recorded, e2e: &mut E2eColumn) {
    out.clear();
    let _ = dbc::candump::format_line(out, r.t_ns, &r.iface, &r.frame);
    let Some(spec) = dbc::message_by_id(r.frame.id()) else { return };
    let mut values = [0.0f64; 16];
    let n = spec.signals.len().min(16);
    match dbc::codec::decode_physical(spec, &r.frame, &mut values[..n]) {
        Ok(()) => {
            let _ = write!(out, " :: {}(", spec.name);
            for (k, (s, v)) in spec.signals.iter().zip(&values[..n]).enumerate() {
                if k > 0 {
                    out.push_str(", ");
                }
                let _ = write!(out, "{}: ", s.name);
                super::decode::push_value(out, s, *v);
            }
            out.push(')');
        }
        Err(e) => {
            let _ = write!(out, " :: {} not decodable: {e}", spec.name);
        }
    }
    if let Some(status) = e2e.check(r) {
        let _ = write!(out, " | e2e {status}");
    }
}

/// The E2E column of `rig decode`: one receiver per protected message, in file order.
#[derive(Default)]
pub struct E2eColumn {
    streams: std::collections::BTreeMap<u32, dbc::e2e::E2eRx>,
}

impl E2eColumn {
    /// A silence this long restarts a stream's sequence (its frames are read in file order; a
    /// recording paused longer than this is not a fault of the sender).
    const TIMEOUT_NS: u64 = 1_000_000_000;

    /// The frame's status, `None` for a message without E2E protection.
    fn check(&mut self, r: &Recorded) -> Option<String> {
        let spec = dbc::message_by_id(r.frame.id())?;
        let rx = match self.streams.entry(r.frame.id().raw()) {
            std::collections::btree_map::Entry::Occupied(e) => e.into_mut(),
            std::collections::btree_map::Entry::Vacant(v) => v.insert(dbc::e2e::E2eRx::new(spec, Self::TIMEOUT_NS)?),
        };
        use dbc::e2e::E2eStatus as S;
        Some(match rx.check(&dbc::TimedFrame { t_ns: r.t_ns, frame: r.frame }) {
            S::Ok => "ok".into(),
            S::Lost { missing } => format!("counter jump ({missing} lost)"),
            S::Late { gap_ns } => format!("late ({:.3} s silent; sequence restarts)", gap_ns as f64 * 1e-9),
            S::Repeated => "repeated counter".into(),
            S::OutOfOrder => "counter out of order".into(),
            S::CrcMismatch => "CRC mismatch".into(),
            S::WrongLength { got } => format!("wrong length {got}"),
            S::UnexpectedId(id) => format!("unexpected id {id:?}"),
        })
    }
}

/// `rig decode FILE`: every frame of a recording, decoded. `-` reads candump lines from stdin.
pub fn decode(path: &Path) -> anyhow::Result<()> {
    let stdout = std::io::stdout();
    let mut o = std::io::BufWriter::new(stdout.lock());
    let mut line = String::new();
    let mut e2e = E2eColumn::default();
    if path == Path::new("-") {
        let stdin = std::io::stdin();
        let mut r = dbc::candump::CandumpReader::new(stdin.lock(), "stdin");
        while let Some(rec) = r.next() {
            let rec = rec?;
            decode_line(
                &mut line,
                &Recorded { t_ns: rec.t_ns, iface: rec.iface.to_string(), frame: rec.frame },
                &mut e2e,
            );
            writeln!(o, "{line}")?;
        }
        return Ok(());
    }
    let (frames, warn) = frames_or_why_none(path)?;
    for r in &frames {
        decode_line(&mut line, r, &mut e2e);
        writeln!(o, "{line}")?;
    }
    o.flush()?;
    if let Some(w) = warn {
        eprintln!("rig decode: warning: {w}");
    }
    Ok(())
}

/// A recording's frames; a railrig MCAP file without any (a `rig sim` run, a `rig log` of the
/// daemon's states) is bad input for `rig decode`, said with what the file holds instead.
fn frames_or_why_none(path: &Path) -> anyhow::Result<(Vec<Recorded>, Option<String>)> {
    if Format::of(path) != Format::Mcap {
        return read_frames(path);
    }
    let c = super::mcapfile::read(path)?;
    let warn = super::mcapfile::truncation_error(path, &c).map(|e| e.to_string());
    if c.frames.is_empty() && (!c.plant.is_empty() || !c.states.is_empty()) {
        let what = if c.metadata.iter().any(|(n, _)| n == "railrig.sim") {
            "a `rig sim` run: its loop ran over the in-process bus, and the file holds the plant's motion (/plant/body) and the daemon's states (/rig/state), not CAN frames; `rig report FILE` evaluates it"
        } else {
            "the daemon's states (/rig/state, `rig log`), not CAN frames; `rig record` writes bus traffic"
        };
        return Err(crate::cli::BadInput(format!("{}: no bus frames to decode: {what}", path.display())).into());
    }
    Ok((c.frames, warn))
}
