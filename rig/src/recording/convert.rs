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
/// message, or the line alone for an unknown ID (kept raw).
pub fn decode_line(out: &mut String, r: &Recorded) {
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
                let raw = dbc::codec::get_raw(s, r.frame.padded());
                match s.choices.iter().find(|(c, _)| *c == raw) {
                    Some((_, name)) => {
                        let _ = write!(out, "{}: {name}", s.name);
                    }
                    None if s.unit.is_empty() => {
                        let _ = write!(out, "{}: {v}", s.name);
                    }
                    None => {
                        let _ = write!(out, "{}: {v} {}", s.name, s.unit);
                    }
                }
            }
            out.push(')');
        }
        Err(e) => {
            let _ = write!(out, " :: {} not decodable: {e}", spec.name);
        }
    }
}

/// `rig decode FILE`: every frame of a recording, decoded. `-` reads candump lines from stdin.
pub fn decode(path: &Path) -> anyhow::Result<()> {
    let stdout = std::io::stdout();
    let mut o = std::io::BufWriter::new(stdout.lock());
    let mut line = String::new();
    if path == Path::new("-") {
        let stdin = std::io::stdin();
        let mut r = dbc::candump::CandumpReader::new(stdin.lock(), "stdin");
        while let Some(rec) = r.next() {
            let rec = rec?;
            decode_line(&mut line, &Recorded { t_ns: rec.t_ns, iface: rec.iface.to_string(), frame: rec.frame });
            writeln!(o, "{line}")?;
        }
        return Ok(());
    }
    let (frames, warn) = read_frames(path)?;
    for r in &frames {
        decode_line(&mut line, r);
        writeln!(o, "{line}")?;
    }
    o.flush()?;
    if let Some(w) = warn {
        eprintln!("rig decode: warning: {w}");
    }
    Ok(())
}
