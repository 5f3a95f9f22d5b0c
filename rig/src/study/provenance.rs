//! What a study's figures came from, recorded with them: the railrig build, the command line,
//! the config, vehicle and gain files with their fingerprints, the actuator, plant, integrator,
//! track and seeds. Each run's MCAP file holds its own ([`RunProvenance`], metadata
//! `railrig.sim` key `provenance`); the report gathers them ([`Provenance`]).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::daemon::config::SourceFile;

/// The railrig version this binary is.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
/// The git commit it was built from (`rig/build.rs`; "unknown" outside a git tree).
pub const GIT_COMMIT: &str = env!("RAILRIG_GIT_COMMIT");

/// The command line as typed (arguments with spaces or shell characters quoted).
pub fn command_line() -> String {
    std::env::args()
        .map(|a| {
            if !a.is_empty() && a.chars().all(|c| c.is_ascii_alphanumeric() || "-_./:=,+@%".contains(c)) {
                a
            } else {
                format!("'{}'", a.replace('\'', r"'\''"))
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// One run's provenance.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RunProvenance {
    /// railrig's version.
    pub railrig_version: String,
    /// The git commit of the build.
    pub git_commit: String,
    /// The command that made the run.
    pub command: String,
    /// The daemon config the run started from.
    pub config: PathBuf,
    /// The vehicle the plant played, with its fingerprint.
    pub vehicle: SourceFile,
    /// Where the vehicle came from: `config` (its `control.vehicle`) or `--vehicle`.
    pub vehicle_from: String,
    /// Where the law's gain files came from: `config` (the config's own law, its files as
    /// named), `gain folder DIR` (the files of the folder for the other laws) or `--gains DIR`;
    /// `none` for a law without gain files.
    pub gains_from: String,
    /// The actuator (`mr_damper`, `active`, `ideal`).
    pub actuator: String,
    /// The plant (`17-DOF`, `design models`, `fmu:PATH`).
    pub plant: String,
    /// The plant's integrator.
    pub integrator: String,
    /// The gain perturbation (`none`, `x1.3`, `class #17`).
    pub perturbation: String,
    /// Every file the run's daemon config loaded ([`crate::daemon::config::DaemonConfig::sources`]).
    pub sources: Vec<SourceFile>,
}

/// One law's files in a report.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct LawFiles {
    /// The run's label.
    pub run: String,
    /// [`RunProvenance::gains_from`].
    pub gains_from: String,
    /// Its gain files (`control.gains_*`), with their fingerprints.
    pub gain_files: Vec<SourceFile>,
}

/// A report's provenance: what its runs share, and each run's gain files.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Provenance {
    /// railrig's version.
    pub railrig_version: String,
    /// The git commit of the build.
    pub git_commit: String,
    /// The command.
    pub command: String,
    /// The daemon config.
    pub config: PathBuf,
    /// Its fingerprint.
    pub config_fingerprint: String,
    /// The vehicle, with its fingerprint.
    pub vehicle: SourceFile,
    /// `config` or `--vehicle`.
    pub vehicle_from: String,
    /// The damper table (the inverse model the daemon used).
    pub damper_table: Option<SourceFile>,
    /// Actuator, plant, integrator.
    pub actuator: String,
    /// The plant.
    pub plant: String,
    /// The integrator.
    pub integrator: String,
    /// Track, seeds, speed.
    pub track: String,
    /// Track seed.
    pub seed: String,
    /// Sensor-noise seed.
    pub noise_seed: String,
    /// Speed, km/h.
    pub speed_kmh: String,
    /// Each run's gain files.
    pub laws: Vec<LawFiles>,
}

impl Provenance {
    /// The provenance as a Markdown section.
    pub fn markdown(&self) -> String {
        use std::fmt::Write as _;
        let mut md = String::from("## Provenance\n\n");
        let _ = writeln!(md, "- railrig {} (commit {})", self.railrig_version, self.git_commit);
        let _ = writeln!(md, "- command: `{}`", self.command);
        let _ = writeln!(md, "- config: `{}` ({})", self.config.display(), self.config_fingerprint);
        let _ = writeln!(
            md,
            "- vehicle (from {}): `{}` ({}; {})",
            self.vehicle_from,
            self.vehicle.path.display(),
            self.vehicle.fingerprint,
            self.vehicle.detail
        );
        if let Some(t) = &self.damper_table {
            let _ = writeln!(md, "- damper table: `{}` ({})", t.path.display(), t.fingerprint);
        }
        let _ = writeln!(
            md,
            "- actuator {}, plant {}, integrator {}; track `{}`, seed {}, sensor-noise seed {}, {} km/h",
            self.actuator, self.plant, self.integrator, self.track, self.seed, self.noise_seed, self.speed_kmh
        );
        for l in &self.laws {
            if l.gain_files.is_empty() {
                continue;
            }
            let files: Vec<String> = l
                .gain_files
                .iter()
                .map(|f| format!("`{}` ({}; {})", f.path.display(), f.fingerprint, f.detail))
                .collect();
            let _ = writeln!(md, "- {} (gains from {}): {}", l.run, l.gains_from, files.join(", "));
        }
        md.push('\n');
        md
    }
}
