//! Values the command line takes that are more than a clap type: parsed and bounded here, in the
//! library, so the binary stays thin and the fuzz target `cli_values` reaches them.

use std::time::Duration;

/// An input refused before any work was done: a command-line value, a study spec, a file a
/// command reads. The process exits 2 with its one line ([`one_line`], `cmd::failure`), as for a bad config.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);

impl BadInput {
    /// The error `e` (any error, with its causes on one line) as bad input.
    pub fn from_error(e: &anyhow::Error) -> anyhow::Error {
        anyhow::Error::new(BadInput(one_line(e)))
    }
}

/// The error and its causes on one line, each said once: a cause whose text its parent already
/// shows (an error that names its source in its own message, as most of ours do so that `{e}`
/// alone is complete) is not repeated. The line every command prints for an error.
pub fn one_line(e: &anyhow::Error) -> String {
    fileio::one_line(e.as_ref())
}

/// The longest duration any option takes: a year, far beyond any run, far below what
/// `Duration` and `Instant` arithmetic overflow at (~5.8e11 years).
pub const MAX_DURATION_S: f64 = 365.0 * 24.0 * 3600.0;

/// A duration option's value: finite, at least `min_s`, at most [`MAX_DURATION_S`].
pub fn secs_in(what: &str, s: f64, min_s: f64) -> anyhow::Result<Duration> {
    anyhow::ensure!(
        s.is_finite() && s >= min_s && s <= MAX_DURATION_S,
        "{what} must be in [{min_s}, {MAX_DURATION_S}] s, got {}",
        crate::daemon::config::short(s)
    );
    Ok(Duration::from_secs_f64(s))
}

/// `section.field=VALUE`: VALUE as TOML (number, bool, string, array), a bare word as a string.
pub fn parse_set(s: &str) -> Result<(String, toml::Value), String> {
    let (key, value) = s.split_once('=').ok_or_else(|| format!("{s:?}: expected section.field=VALUE"))?;
    let key = key.trim();
    if key.split('.').count() != 2 || key.split('.').any(str::is_empty) {
        return Err(format!("{key:?}: expected section.field"));
    }
    let value = value.trim();
    let parsed = toml::from_str::<toml::Table>(&format!("v = {value}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(value.to_string()));
    Ok((key.to_string(), parsed))
}

/// `--summary-json FILE`: the summary as pretty JSON, the file named in any error.
pub fn write_json(path: &std::path::Path, value: &impl serde::Serialize) -> anyhow::Result<()> {
    use anyhow::Context as _;
    let text = serde_json::to_string_pretty(value).context("summary as JSON")?;
    fileio::write_atomic(path, text + "\n").with_context(|| format!("--summary-json {}", path.display()))
}
