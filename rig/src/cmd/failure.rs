//! How a subcommand's error leaves the process: one line on stderr and an exit code by what
//! failed (the typed errors of the library, found anywhere in the error's chain of causes).

/// What a failed subcommand amounts to, for its exit code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Failure {
    /// The reader of our output went away (`rig decode f | head`): not a failure, as for cat and
    /// grep. Exit 0, nothing printed.
    BrokenPipe,
    /// Bad input refused before anything started: a config, or a file it names (gain file,
    /// damper table, vehicle), a gain file refused by its loader, a study spec, a command-line
    /// value out of its range. Exit 2.
    BadInput,
    /// `rig sim`: a run was unstable by EN 14363; its figures and report are written. Exit 3.
    UnstableRunning,
    /// `rig sim`: the daemon went fail-safe in a run, so that its row is not its law's
    /// figures; the report is written and marks the row. Exit 4.
    ControllerFailSafe,
    /// Anything else. Exit 1.
    Other,
}

impl Failure {
    /// The failure an error stands for: the first typed cause that decides it.
    pub fn of(e: &anyhow::Error) -> Self {
        for cause in e.chain() {
            if cause.downcast_ref::<std::io::Error>().is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe) {
                return Failure::BrokenPipe;
            }
            if cause.is::<crate::daemon::config::ConfigError>()
                || cause.is::<crate::cli::BadInput>()
                || cause.is::<gains::GainFileError>()
            {
                return Failure::BadInput;
            }
            #[cfg(feature = "study")]
            if cause.is::<super::study::UnstableRunning>() {
                return Failure::UnstableRunning;
            }
            #[cfg(feature = "study")]
            if cause.is::<super::study::ControllerFailSafe>() {
                return Failure::ControllerFailSafe;
            }
        }
        Failure::Other
    }

    /// The process exit code.
    pub fn exit_code(self) -> u8 {
        match self {
            Failure::BrokenPipe => 0,
            Failure::Other => 1,
            Failure::BadInput => 2,
            Failure::UnstableRunning => 3,
            Failure::ControllerFailSafe => 4,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cli::one_line;

    /// The README's exit-code table is the one a user reads: it lists exactly the codes a
    /// failure can end with, and each once (the tests that provoke each code run `rig` itself:
    /// 0 to 3 in `tests/exit_codes.rs`, 4 in `tests/hostile.rs`).
    #[test]
    fn the_readme_exit_table_lists_every_exit_code() {
        let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../README.md")).unwrap();
        let table = readme.split("## Exit codes").nth(1).unwrap_or_default();
        let mut documented: Vec<u8> = table
            .lines()
            .skip_while(|l| !l.starts_with("| exit"))
            .skip(2)
            .take_while(|l| l.starts_with('|'))
            .filter_map(|l| l.trim_start_matches('|').split('|').next()?.trim().parse().ok())
            .collect();
        documented.sort_unstable();
        let all = [
            Failure::BrokenPipe,
            Failure::Other,
            Failure::BadInput,
            Failure::UnstableRunning,
            Failure::ControllerFailSafe,
        ];
        // Exhaustive: a new variant fails to compile here until it is listed.
        for f in all {
            match f {
                Failure::BrokenPipe
                | Failure::Other
                | Failure::BadInput
                | Failure::UnstableRunning
                | Failure::ControllerFailSafe => {}
            }
        }
        let mut codes: Vec<u8> = all.iter().map(|f| f.exit_code()).collect();
        codes.sort_unstable();
        codes.dedup();
        assert_eq!(documented, codes, "README's exit table against Failure::exit_code");
    }
    use crate::daemon::config::{ConfigError, FileFault, FileProblem};

    fn missing_table() -> ConfigError {
        ConfigError::File(Box::new(FileFault {
            path: "rig.toml".into(),
            field: "control.damper_table",
            file: "damper.csv".into(),
            problem: FileProblem::Read(std::io::Error::from(std::io::ErrorKind::NotFound)),
        }))
    }

    #[test]
    fn a_config_error_under_context_is_bad_input_said_once() {
        let e = anyhow::Error::from(missing_table()).context("rig run");
        assert_eq!(Failure::of(&e), Failure::BadInput);
        assert_eq!(Failure::of(&e).exit_code(), 2);
        // The config error names its cause; the io::Error below it is not said twice.
        assert_eq!(one_line(&e), "rig run: config rig.toml: control.damper_table = damper.csv: entity not found");
        let mut chain = e.chain();
        chain.next();
        chain.next();
        let problem = chain.next().map(|c| c.is::<FileProblem>());
        assert_eq!(problem, Some(true), "the file's problem is a typed source");
    }

    #[test]
    fn a_bus_spec_error_keeps_its_reason_as_a_source() {
        let reason = dbc::transport::parse_spec("can0").unwrap_err();
        assert_eq!(reason, dbc::transport::SpecError::MissingColon);
        let e = anyhow::Error::from(dbc::BusError::InvalidSpec { spec: "can0".into(), reason });
        assert_eq!(Failure::of(&e), Failure::Other);
        assert_eq!(one_line(&e), "bad bus spec \"can0\": missing ':' (expected socketcan:IFACE or mem:NAME)");
        assert!(e.chain().nth(1).is_some_and(|c| c.is::<dbc::transport::SpecError>()));
    }

    #[test]
    fn a_closed_pipe_anywhere_in_the_chain_is_a_quiet_stop() {
        let e = anyhow::Error::from(std::io::Error::from(std::io::ErrorKind::BrokenPipe)).context("writing frames");
        assert_eq!(Failure::of(&e), Failure::BrokenPipe);
        assert_eq!(Failure::of(&anyhow::anyhow!("no")), Failure::Other);
    }
}
