//! FMI 2.0 and 3.0 co-simulation FMUs, imported: the plant a user brings from SIMPACK,
//! Simulink, Dymola or OpenModelica.
//!
//! [`Fmu::open`] treats the archive as untrusted input ([`archive`]), reads what it needs of
//! `modelDescription.xml` ([`description`]), checks that the FMU has co-simulation and an
//! x86_64 Linux binary, and loads it; [`Fmu::instantiate`] gives an [`Instance`] to step.
//!
//! Why not the `fmi` crate (0.8): its model-description parser refuses attributes it does not
//! know, so the `unit`, `nominal`, `displayUnit` and vendor annotations that real exporters
//! write fail the load; its FMI 3.0 resource path lacks the trailing `/` the standard requires;
//! its bindings are generated at build time (libclang on every machine). The C interface used
//! here is a dozen functions of the standard's headers ([`ffi`]).

pub mod archive;
pub mod description;
pub mod export;
mod ffi;
mod instance;
pub mod trace;

use std::path::{Path, PathBuf};
use std::sync::Arc;

pub use archive::Limits;
pub use description::{Causality, DescriptionError, FmiVersion, ModelDescription, VarType, Variability, Variable};
pub use instance::{Instance, Stepped, Value};

/// Why an FMU cannot be opened, instantiated or stepped.
#[derive(Debug, thiserror::Error)]
pub enum FmuError {
    #[error(transparent)]
    Archive(#[from] archive::ArchiveError),
    #[error("{}: {source}", path.display())]
    Description { path: PathBuf, source: DescriptionError },
    #[error("{} cannot be a co-simulation plant: {why}", path.display())]
    NotCoSimulation { path: PathBuf, why: String },
    #[error("{}: {what}", path.display())]
    Platform { path: PathBuf, what: String },
    #[error("{}: cannot load its binary: {reason}", path.display())]
    Load { path: PathBuf, reason: String },
    #[error("{}: its binary has no function {name} (required by FMI {version})", path.display())]
    Symbol { path: PathBuf, name: &'static str, version: FmiVersion },
    #[error("{}: instantiation failed ({log})", path.display())]
    Instantiate { path: PathBuf, log: String },
    #[error("{}: {function} returned {status} at t = {time_s} s ({log})", path.display())]
    Call { path: PathBuf, function: &'static str, status: &'static str, time_s: f64, log: String },
    #[error("{}: {what}", path.display())]
    Unsupported { path: PathBuf, what: String },
    #[error("{0}")]
    Usage(String),
}

/// At most `max` characters of text from an FMU (a name, an attribute), control characters
/// shown as `?`, for one-line messages.
pub(crate) fn clip(s: &str, max: usize) -> String {
    let mut out: String = s.chars().take(max).map(|c| if c.is_control() { '?' } else { c }).collect();
    if s.chars().count() > max {
        out.push('…');
    }
    out
}

/// The platform folder under `binaries/` and the library suffix this importer loads.
fn platform_folder(v: FmiVersion) -> &'static str {
    match v {
        FmiVersion::V2 => "linux64",
        FmiVersion::V3 => "x86_64-linux",
    }
}

/// An extracted, checked, loaded FMU; shared by its instances.
pub(crate) struct Loaded {
    // Field order is drop order: the library is unloaded before its directory is removed.
    library: libloading::Library,
    pub(crate) description: ModelDescription,
    pub(crate) path: PathBuf,
    extracted: archive::Extracted,
}

impl Loaded {
    pub(crate) fn dir(&self) -> &Path {
        self.extracted.dir()
    }

    pub(crate) fn symbol<T: Copy>(&self, name: &'static str) -> Result<T, FmuError> {
        let mut cname = Vec::with_capacity(name.len() + 1);
        cname.extend_from_slice(name.as_bytes());
        cname.push(0);
        // SAFETY: T is the function-pointer type the FMI header gives this symbol.
        unsafe { self.library.get::<T>(&cname) }.map(|s| *s).map_err(|_| FmuError::Symbol {
            path: self.path.clone(),
            name,
            version: self.description.version,
        })
    }
}

/// An FMU opened for co-simulation.
#[derive(Clone)]
pub struct Fmu {
    loaded: Arc<Loaded>,
}

impl std::fmt::Debug for Fmu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fmu")
            .field("path", &self.loaded.path)
            .field("model", &self.loaded.description.model_name)
            .finish()
    }
}

impl Fmu {
    /// Opens the FMU at `path` with the default [`Limits`].
    pub fn open(path: &Path) -> Result<Self, FmuError> {
        Self::open_with(path, Limits::default())
    }

    /// Opens the FMU at `path`: extracts it within `limits`, reads its model description,
    /// requires co-simulation and an x86_64 Linux binary, and loads the binary.
    pub fn open_with(path: &Path, limits: Limits) -> Result<Self, FmuError> {
        let extracted = archive::extract(path, limits, &std::env::temp_dir())?;
        let description = read_description(path, extracted.dir())?;
        let cs = match &description.co_simulation {
            Some(cs) => cs,
            None => {
                let has = match (description.model_exchange, description.scheduled_execution) {
                    (true, true) => "model exchange and scheduled execution only",
                    (true, false) => "model exchange only (not supported yet: a co-simulation export is)",
                    (false, true) => "scheduled execution only (clocked partitions are not a plant)",
                    (false, false) => "no interface at all",
                };
                return Err(FmuError::NotCoSimulation { path: path.into(), why: format!("it has {has}") });
            }
        };
        let folder = platform_folder(description.version);
        let binaries = extracted.dir().join("binaries");
        let lib_path = binaries.join(folder).join(format!("{}.so", cs.model_identifier));
        if !lib_path.is_file() {
            let mut found: Vec<String> = std::fs::read_dir(&binaries)
                .map(|d| d.filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned())).collect())
                .unwrap_or_default();
            found.sort();
            return Err(FmuError::Platform {
                path: path.into(),
                what: format!(
                    "no binaries/{folder}/{}.so (this machine runs x86_64 Linux); its binaries: {}",
                    cs.model_identifier,
                    if found.is_empty() { "none (a source-only FMU)".into() } else { found.join(", ") }
                ),
            });
        }
        check_elf(path, &lib_path)?;
        // SAFETY: loading runs the library's initialisers: the FMU's code is trusted from here
        // on, as in every FMI importer (run it in a child process to contain a crash).
        let library = unsafe { libloading::Library::new(&lib_path) }
            .map_err(|e| FmuError::Load { path: path.into(), reason: e.to_string() })?;
        Ok(Self { loaded: Arc::new(Loaded { library, description, path: path.into(), extracted }) })
    }

    /// The model description.
    pub fn description(&self) -> &ModelDescription {
        &self.loaded.description
    }

    /// The archive's path.
    pub fn path(&self) -> &Path {
        &self.loaded.path
    }

    /// The directory the archive was extracted into (removed when the last handle and instance
    /// are dropped).
    pub fn extracted_dir(&self) -> &Path {
        self.loaded.dir()
    }

    /// A new co-simulation instance.
    pub fn instantiate(&self, name: &str) -> Result<Instance, FmuError> {
        Instance::new(Arc::clone(&self.loaded), name)
    }
}

fn read_description(path: &Path, dir: &Path) -> Result<ModelDescription, FmuError> {
    let md_path = dir.join("modelDescription.xml");
    let len = std::fs::metadata(&md_path)
        .map_err(|_| FmuError::Description {
            path: path.into(),
            source: DescriptionError::Invalid("the archive has no modelDescription.xml".into()),
        })?
        .len();
    if len > description::MAX_DESCRIPTION_BYTES {
        return Err(FmuError::Description { path: path.into(), source: DescriptionError::TooLarge(len) });
    }
    let text = std::fs::read_to_string(&md_path).map_err(|e| FmuError::Description {
        path: path.into(),
        source: DescriptionError::Invalid(format!("modelDescription.xml: {e}")),
    })?;
    ModelDescription::parse(&text).map_err(|source| FmuError::Description { path: path.into(), source })
}

/// Refuses a library that is not a 64-bit little-endian x86_64 ELF before `dlopen` sees it.
fn check_elf(path: &Path, lib: &Path) -> Result<(), FmuError> {
    use std::io::Read;
    let mut head = [0u8; 20];
    let read = std::fs::File::open(lib).and_then(|mut f| f.read_exact(&mut head));
    let platform = |what: String| FmuError::Platform { path: path.into(), what };
    if read.is_err() || head[..4] != *b"\x7fELF" {
        return Err(platform(format!("{} is not an ELF shared library", rel(lib))));
    }
    let machine = u16::from_le_bytes([head[18], head[19]]);
    if head[4] != 2 || head[5] != 1 || machine != 62 {
        let name = match machine {
            3 => "i386",
            40 => "ARM",
            183 => "AArch64",
            243 => "RISC-V",
            62 => "x86_64 (but not 64-bit little-endian)",
            _ => "another machine",
        };
        return Err(platform(format!("{} is built for {name} (ELF machine {machine}), not x86_64", rel(lib))));
    }
    Ok(())
}

/// A library path relative to the extraction directory, for messages.
fn rel(lib: &Path) -> String {
    let parts: Vec<_> = lib.components().rev().take(3).collect();
    parts.iter().rev().map(|c| c.as_os_str().to_string_lossy()).collect::<Vec<_>>().join("/")
}
