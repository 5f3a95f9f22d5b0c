//! FMI 3.0 co-simulation FMUs written in Rust: the C interface of `fmi3Functions.h` around a
//! model that implements [`CoSimulation`].
//!
//! [`fmi3_cosimulation!`](crate::fmi3_cosimulation) expands, in the FMU's own `cdylib` crate,
//! to every function the header declares — importers such as FMPy look them all up. The ones a
//! co-simulation model has (instantiate, initialise, step, get and set Float64, Int32, UInt64,
//! Boolean and String) call the trait; the rest (model exchange, scheduled execution, clocks,
//! states, derivatives, other types) return `fmi3Error`. A panic in the model becomes
//! `fmi3Fatal` instead of unwinding into C, and every error is told to the importer's logger.
//!
//! The model's state machine is the FMU's own: the trait's methods are called in whatever order
//! the importer calls the C functions, and say `Err` where that order is wrong.

use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::io::Write as _;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

/// `fmi3Status`.
pub type Status = c_int;
/// `fmi3OK`.
pub const OK: Status = 0;
/// `fmi3Warning`.
pub const WARNING: Status = 1;
/// `fmi3Error`.
pub const ERROR: Status = 3;
/// `fmi3Fatal`.
pub const FATAL: Status = 4;

/// `fmi3LogMessageCallback`.
pub type LogMessage = unsafe extern "C" fn(*mut c_void, Status, *const c_char, *const c_char);

/// Where an instance is in the co-simulation state machine (FMI 3.0, 4.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// After `fmi3InstantiateCoSimulation` (and `fmi3Reset`): parameters may be set.
    Instantiated,
    /// Between `fmi3EnterInitializationMode` and `fmi3ExitInitializationMode`.
    Initialization,
    /// Stepping.
    Step,
    /// After `fmi3Terminate`.
    Terminated,
}

/// Why an FMU archive could not be written.
#[derive(Debug, thiserror::Error)]
pub enum PackError {
    /// The FMU's binary was not found.
    #[error(
        "the FMU's binary {file} is not beside {exe} nor named by {env}: build it with `cargo build --release -p {package}`"
    )]
    NoLibrary {
        /// The library's file name.
        file: &'static str,
        /// The variable that names it.
        env: &'static str,
        /// The crate that builds it.
        package: &'static str,
        /// The running executable.
        exe: String,
    },
    /// Reading the binary or writing the FMU failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The archive could not be written.
    #[error("{}: {source}", path.display())]
    Zip {
        /// The FMU.
        path: PathBuf,
        /// Why.
        source: zip::result::ZipError,
    },
}

/// An FMU's binary: the file `env` names, else `file` beside the running executable (cargo
/// builds the workspace's libraries and binaries into one folder); `package` builds it.
pub fn find_library(file: &'static str, env: &'static str, package: &'static str) -> Result<PathBuf, PackError> {
    if let Some(p) = std::env::var_os(env) {
        return Ok(PathBuf::from(p));
    }
    let exe = std::env::current_exe().map_err(|source| PackError::Io { path: "current executable".into(), source })?;
    match exe.parent().map(|d| d.join(file)) {
        Some(p) if p.is_file() => Ok(p),
        _ => Err(PackError::NoLibrary { file, env, package, exe: exe.display().to_string() }),
    }
}

/// Writes an FMU archive to `out`, atomically: `modelDescription.xml`, the binary `library` as
/// `binaries/x86_64-linux/MODEL_IDENTIFIER.so`, and each `resources/` entry (name, content).
/// Entries are deflated with a fixed time stamp, so the same inputs give the same bytes.
pub fn write_archive(
    out: &Path,
    model_description: &str,
    model_identifier: &str,
    library: &Path,
    resources: &[(&str, &[u8])],
) -> Result<(), PackError> {
    let so = std::fs::read(library).map_err(|source| PackError::Io { path: library.into(), source })?;
    let mut buf = std::io::Cursor::new(Vec::new());
    {
        let zerr = |source| PackError::Zip { path: out.into(), source };
        let ioerr = |source| PackError::Io { path: out.into(), source };
        let mut z = zip::ZipWriter::new(&mut buf);
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .last_modified_time(zip::DateTime::default());
        let binary = format!("binaries/x86_64-linux/{model_identifier}.so");
        let mut entries: Vec<(String, &[u8])> =
            vec![("modelDescription.xml".into(), model_description.as_bytes()), (binary, &so)];
        entries.extend(resources.iter().map(|(n, d)| (format!("resources/{n}"), *d)));
        for (name, data) in entries {
            z.start_file(name, opts).map_err(zerr)?;
            z.write_all(data).map_err(ioerr)?;
        }
        z.finish().map_err(zerr)?;
    }
    fileio::write_atomic(out, buf.into_inner()).map_err(|source| PackError::Io { path: out.into(), source })
}

/// The importer's logger, as given to `fmi3InstantiateCoSimulation`.
#[derive(Debug, Clone, Copy)]
pub struct Logger {
    env: *mut c_void,
    log: Option<LogMessage>,
}

impl Logger {
    /// The logger of an importer's environment.
    pub fn new(env: *mut c_void, log: Option<LogMessage>) -> Self {
        Self { env, log }
    }

    /// Tells the importer `msg` in category `logStatusError` and returns `fmi3Error`.
    pub fn error(&self, msg: &str) -> Status {
        self.message(ERROR, c"logStatusError", msg);
        ERROR
    }

    /// Tells the importer `msg` in category `logStatusWarning` and returns `fmi3Warning`.
    pub fn warning(&self, msg: &str) -> Status {
        self.message(WARNING, c"logStatusWarning", msg);
        WARNING
    }

    fn message(&self, status: Status, category: &CStr, msg: &str) {
        if let Some(log) = self.log {
            let text = CString::new(msg.replace('\0', " ")).unwrap_or_default();
            // SAFETY: the importer's callback, called with its environment and valid strings.
            unsafe { log(self.env, status, category.as_ptr(), text.as_ptr()) };
        }
    }
}

/// A co-simulation model behind the C interface. Every method returns `Err(message)` when the
/// call is wrong now (the message goes to the importer's logger, the call returns `fmi3Error`).
/// Value getters and setters are called once per value reference; the default ones say the
/// model has no variable of that type.
pub trait CoSimulation: Sized {
    /// The `instantiationToken` of the model description: an importer that passes another is
    /// refused (a binary from a different FMU).
    const INSTANTIATION_TOKEN: &'static str;

    /// A new instance, its files read from the FMU's `resources/` folder.
    fn instantiate(resources: PathBuf, logger: Logger) -> Result<Self, String>;
    /// The importer's logger given at instantiation.
    fn logger(&self) -> &Logger;
    /// `fmi3EnterInitializationMode`.
    fn enter_initialization(&mut self, start_time_s: f64) -> Result<(), String>;
    /// `fmi3ExitInitializationMode`: parameters are fixed from here.
    fn exit_initialization(&mut self) -> Result<(), String>;
    /// `fmi3DoStep` from `current_s` by `step_s`. `Ok(true)` asks the importer to end the
    /// simulation (`terminateSimulation`).
    fn do_step(&mut self, current_s: f64, step_s: f64) -> Result<bool, String>;
    /// `fmi3Terminate`.
    fn terminate(&mut self) -> Result<(), String>;
    /// `fmi3Reset`: back to the state after instantiation.
    fn reset(&mut self) -> Result<(), String>;

    /// The Float64 variable `vr`.
    fn get_f64(&mut self, vr: u32) -> Result<f64, String> {
        Err(format!("no Float64 variable {vr}"))
    }
    /// Sets the Float64 variable `vr`.
    fn set_f64(&mut self, vr: u32, _value: f64) -> Result<(), String> {
        Err(format!("no Float64 variable {vr} that can be set"))
    }
    /// The Int32 variable `vr`.
    fn get_i32(&mut self, vr: u32) -> Result<i32, String> {
        Err(format!("no Int32 variable {vr}"))
    }
    /// Sets the Int32 variable `vr`.
    fn set_i32(&mut self, vr: u32, _value: i32) -> Result<(), String> {
        Err(format!("no Int32 variable {vr} that can be set"))
    }
    /// The UInt64 variable `vr`.
    fn get_u64(&mut self, vr: u32) -> Result<u64, String> {
        Err(format!("no UInt64 variable {vr}"))
    }
    /// Sets the UInt64 variable `vr`.
    fn set_u64(&mut self, vr: u32, _value: u64) -> Result<(), String> {
        Err(format!("no UInt64 variable {vr} that can be set"))
    }
    /// The Boolean variable `vr`.
    fn get_bool(&mut self, vr: u32) -> Result<bool, String> {
        Err(format!("no Boolean variable {vr}"))
    }
    /// Sets the Boolean variable `vr`.
    fn set_bool(&mut self, vr: u32, _value: bool) -> Result<(), String> {
        Err(format!("no Boolean variable {vr} that can be set"))
    }
    /// The String variable `vr`: a pointer valid until the next call into the instance.
    fn get_string(&mut self, vr: u32) -> Result<*const c_char, String> {
        Err(format!("no String variable {vr}"))
    }
    /// Sets the String variable `vr` (copied).
    fn set_string(&mut self, vr: u32, _value: &CStr) -> Result<(), String> {
        Err(format!("no String variable {vr} that can be set"))
    }
}

/// Runs `f` on the instance behind `instance`; `Err` is logged as `fmi3Error`, a panic is
/// `fmi3Fatal`.
///
/// # Safety
/// `instance` is null or what [`instantiate`] returned for this `M`, not yet freed, and not
/// used concurrently (FMI 3.0 forbids concurrent calls on one instance).
pub unsafe fn with<M: CoSimulation>(instance: *mut c_void, f: impl FnOnce(&mut M) -> Result<Status, String>) -> Status {
    if instance.is_null() {
        return ERROR;
    }
    // SAFETY: the caller's contract.
    let m = unsafe { &mut *(instance as *mut M) };
    catch_unwind(AssertUnwindSafe(|| match f(m) {
        Ok(s) => s,
        Err(e) => m.logger().error(&e),
    }))
    .unwrap_or(FATAL)
}

/// `fmi3InstantiateCoSimulation`: the token checked, the resource folder passed to the model.
///
/// # Safety
/// `token` and `resource_path` are null or NUL-terminated strings; `log` is the importer's.
pub unsafe fn instantiate<M: CoSimulation>(
    token: *const c_char,
    resource_path: *const c_char,
    env: *mut c_void,
    log: Option<LogMessage>,
) -> *mut c_void {
    let logger = Logger::new(env, log);
    let made = catch_unwind(|| {
        // SAFETY: a NUL-terminated string or null, from the importer.
        let token_ok =
            !token.is_null() && unsafe { CStr::from_ptr(token) }.to_bytes() == M::INSTANTIATION_TOKEN.as_bytes();
        if !token_ok {
            logger.error("instantiation token does not match this binary's");
            return std::ptr::null_mut();
        }
        if resource_path.is_null() {
            logger.error("no resource path: this FMU reads its configuration from resources/");
            return std::ptr::null_mut();
        }
        // SAFETY: a NUL-terminated path (FMI 3.0: with a trailing separator).
        let dir = PathBuf::from(unsafe { CStr::from_ptr(resource_path) }.to_string_lossy().into_owned());
        match M::instantiate(dir, logger) {
            Ok(m) => Box::into_raw(Box::new(m)).cast::<c_void>(),
            Err(e) => {
                logger.error(&e);
                std::ptr::null_mut()
            }
        }
    });
    made.unwrap_or(std::ptr::null_mut())
}

/// `fmi3FreeInstance`.
///
/// # Safety
/// `instance` is null or what [`instantiate`] returned for this `M`; not used afterwards.
pub unsafe fn free<M: CoSimulation>(instance: *mut c_void) {
    if !instance.is_null() {
        // SAFETY: the Box made by `instantiate`.
        drop(unsafe { Box::from_raw(instance as *mut M) });
    }
}

/// The importer's value-reference and value arrays as slices; `None` if their lengths differ
/// or a non-empty one is null.
///
/// # Safety
/// Non-null pointers point to arrays of the given lengths.
pub unsafe fn slices<'a, T>(
    vrs: *const u32,
    nvr: usize,
    values: *mut T,
    nvalues: usize,
) -> Option<(&'a [u32], &'a mut [T])> {
    if nvr != nvalues || (nvr > 0 && (vrs.is_null() || values.is_null())) {
        return None;
    }
    if nvr == 0 {
        return Some((&[], &mut []));
    }
    // SAFETY: the caller's contract.
    Some(unsafe { (std::slice::from_raw_parts(vrs, nvr), std::slice::from_raw_parts_mut(values, nvalues)) })
}

/// One `fmi3GetX`: every value reference through `get`.
///
/// # Safety
/// As [`with`] and [`slices`].
pub unsafe fn get_values<M: CoSimulation, T>(
    instance: *mut c_void,
    what: &str,
    vrs: *const u32,
    nvr: usize,
    values: *mut T,
    nvalues: usize,
    get: impl Fn(&mut M, u32) -> Result<T, String>,
) -> Status {
    // SAFETY: the caller's contract.
    unsafe {
        with::<M>(instance, |m| {
            let (vrs, values) = slices(vrs, nvr, values, nvalues).ok_or_else(|| format!("{what}: bad arrays"))?;
            for (vr, out) in vrs.iter().zip(values.iter_mut()) {
                *out = get(m, *vr).map_err(|e| format!("{what}: {e}"))?;
            }
            Ok(OK)
        })
    }
}

/// One `fmi3SetX`: every value through `set`.
///
/// # Safety
/// As [`with`] and [`slices`].
pub unsafe fn set_values<M: CoSimulation, T: Copy>(
    instance: *mut c_void,
    what: &str,
    vrs: *const u32,
    nvr: usize,
    values: *const T,
    nvalues: usize,
    set: impl Fn(&mut M, u32, T) -> Result<(), String>,
) -> Status {
    // SAFETY: the caller's contract.
    unsafe {
        with::<M>(instance, |m| {
            let (vrs, values) =
                slices(vrs, nvr, values.cast_mut(), nvalues).ok_or_else(|| format!("{what}: bad arrays"))?;
            for (vr, x) in vrs.iter().zip(values.iter()) {
                set(m, *vr, *x).map_err(|e| format!("{what}: {e}"))?;
            }
            Ok(OK)
        })
    }
}

/// Every function of `fmi3Functions.h`, exported from the crate it expands in, for the model
/// type `$m` ([`CoSimulation`]).
#[macro_export]
macro_rules! fmi3_cosimulation {
    ($m:ty) => {
        mod fmi3_exports {
            #[allow(unused_imports)]
            use super::*;
            use std::ffi::{c_char, c_void};
            use $crate::export as x;
            use $crate::export::CoSimulation as _;

            type M = $m;

            /// # Safety
            /// FMI 3.0: none needed.
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetVersion() -> *const c_char {
                c"3.0".as_ptr()
            }

            /// # Safety
            /// FMI 3.0: called by an importer with valid arguments.
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
                _instance_name: *const c_char,
                token: *const c_char,
                resource_path: *const c_char,
                _visible: bool,
                _logging_on: bool,
                _event_mode_used: bool,
                _early_return_allowed: bool,
                _required: *const u32,
                _n_required: usize,
                env: *mut c_void,
                log: Option<x::LogMessage>,
                _intermediate: *const c_void,
            ) -> *mut c_void {
                // SAFETY: the importer's arguments.
                unsafe { x::instantiate::<M>(token, resource_path, env, log) }
            }

            /// # Safety
            /// FMI 3.0: called by an importer with valid arguments.
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3FreeInstance(instance: *mut c_void) {
                // SAFETY: the importer's instance.
                unsafe { x::free::<M>(instance) }
            }

            /// # Safety
            /// FMI 3.0: called by an importer with valid arguments.
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3EnterInitializationMode(
                instance: *mut c_void,
                _tolerance_defined: bool,
                _tolerance: f64,
                start_time: f64,
                _stop_time_defined: bool,
                _stop_time: f64,
            ) -> x::Status {
                // SAFETY: the importer's instance.
                unsafe { x::with::<M>(instance, |m| m.enter_initialization(start_time).map(|()| x::OK)) }
            }

            /// # Safety
            /// FMI 3.0: called by an importer with valid arguments.
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3ExitInitializationMode(instance: *mut c_void) -> x::Status {
                // SAFETY: the importer's instance.
                unsafe { x::with::<M>(instance, |m| m.exit_initialization().map(|()| x::OK)) }
            }

            /// # Safety
            /// FMI 3.0: called by an importer with valid arguments.
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3Terminate(instance: *mut c_void) -> x::Status {
                // SAFETY: the importer's instance.
                unsafe { x::with::<M>(instance, |m| m.terminate().map(|()| x::OK)) }
            }

            /// # Safety
            /// FMI 3.0: called by an importer with valid arguments.
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3Reset(instance: *mut c_void) -> x::Status {
                // SAFETY: the importer's instance.
                unsafe { x::with::<M>(instance, |m| m.reset().map(|()| x::OK)) }
            }

            /// # Safety
            /// FMI 3.0: called by an importer with valid arguments.
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3DoStep(
                instance: *mut c_void,
                current: f64,
                step: f64,
                _no_set_prior: bool,
                event_handling_needed: *mut bool,
                terminate_simulation: *mut bool,
                early_return: *mut bool,
                last_successful_time: *mut f64,
            ) -> x::Status {
                for p in [event_handling_needed, terminate_simulation, early_return] {
                    if !p.is_null() {
                        // SAFETY: an out-pointer from the importer.
                        unsafe { *p = false };
                    }
                }
                // SAFETY: the importer's instance and out-pointers.
                unsafe {
                    x::with::<M>(instance, |m| {
                        let end = m.do_step(current, step)?;
                        if !last_successful_time.is_null() {
                            *last_successful_time = current + step;
                        }
                        if end && !terminate_simulation.is_null() {
                            *terminate_simulation = true;
                        }
                        Ok(x::OK)
                    })
                }
            }

            /// # Safety
            /// FMI 3.0: called by an importer with valid arguments.
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetDebugLogging(
                instance: *mut c_void,
                _on: bool,
                _n: usize,
                _categories: *const *const c_char,
            ) -> x::Status {
                // SAFETY: the importer's instance.
                unsafe { x::with::<M>(instance, |_| Ok(x::OK)) }
            }

            $crate::fmi3_cosimulation!(@typed M;
                fmi3GetFloat64, fmi3SetFloat64, f64, get_f64, set_f64;
                fmi3GetInt32, fmi3SetInt32, i32, get_i32, set_i32;
                fmi3GetUInt64, fmi3SetUInt64, u64, get_u64, set_u64;
                fmi3GetBoolean, fmi3SetBoolean, bool, get_bool, set_bool;
            );

            /// # Safety
            /// FMI 3.0: called by an importer with valid arguments.
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetString(
                instance: *mut c_void,
                vrs: *const u32,
                nvr: usize,
                values: *mut *const c_char,
                nvalues: usize,
            ) -> x::Status {
                // SAFETY: the importer's instance and arrays.
                unsafe { x::get_values::<M, _>(instance, "fmi3GetString", vrs, nvr, values, nvalues, M::get_string) }
            }

            /// # Safety
            /// FMI 3.0: called by an importer with valid arguments.
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetString(
                instance: *mut c_void,
                vrs: *const u32,
                nvr: usize,
                values: *const *const c_char,
                nvalues: usize,
            ) -> x::Status {
                // SAFETY: the importer's instance and arrays of NUL-terminated strings.
                unsafe {
                    x::set_values::<M, _>(instance, "fmi3SetString", vrs, nvr, values, nvalues, |m, vr, p| {
                        if p.is_null() {
                            return Err(format!("String variable {vr}: null"));
                        }
                        m.set_string(vr, std::ffi::CStr::from_ptr(p))
                    })
                }
            }

            $crate::fmi3_cosimulation!(@unsupported
                fmi3EnterEventMode,
                fmi3GetFloat32,
                fmi3GetInt8,
                fmi3GetUInt8,
                fmi3GetInt16,
                fmi3GetUInt16,
                fmi3GetUInt32,
                fmi3GetInt64,
                fmi3GetBinary,
                fmi3GetClock,
                fmi3SetFloat32,
                fmi3SetInt8,
                fmi3SetUInt8,
                fmi3SetInt16,
                fmi3SetUInt16,
                fmi3SetUInt32,
                fmi3SetInt64,
                fmi3SetBinary,
                fmi3SetClock,
                fmi3GetNumberOfVariableDependencies,
                fmi3GetVariableDependencies,
                fmi3GetFMUState,
                fmi3SetFMUState,
                fmi3FreeFMUState,
                fmi3SerializedFMUStateSize,
                fmi3SerializeFMUState,
                fmi3DeserializeFMUState,
                fmi3GetDirectionalDerivative,
                fmi3GetAdjointDerivative,
                fmi3EnterConfigurationMode,
                fmi3ExitConfigurationMode,
                fmi3GetIntervalDecimal,
                fmi3GetIntervalFraction,
                fmi3GetShiftDecimal,
                fmi3GetShiftFraction,
                fmi3SetIntervalDecimal,
                fmi3SetIntervalFraction,
                fmi3SetShiftDecimal,
                fmi3SetShiftFraction,
                fmi3EvaluateDiscreteStates,
                fmi3UpdateDiscreteStates,
                fmi3EnterContinuousTimeMode,
                fmi3CompletedIntegratorStep,
                fmi3SetTime,
                fmi3SetContinuousStates,
                fmi3GetContinuousStateDerivatives,
                fmi3GetEventIndicators,
                fmi3GetContinuousStates,
                fmi3GetNominalsOfContinuousStates,
                fmi3GetNumberOfEventIndicators,
                fmi3GetNumberOfContinuousStates,
                fmi3EnterStepMode,
                fmi3GetOutputDerivatives,
                fmi3ActivateModelPartition,
            );

            /// Model exchange is not offered: no instance.
            ///
            /// # Safety
            /// None needed: the arguments are not read.
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3InstantiateModelExchange() -> *mut c_void {
                std::ptr::null_mut()
            }

            /// Scheduled execution is not offered: no instance.
            ///
            /// # Safety
            /// None needed: the arguments are not read.
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3InstantiateScheduledExecution() -> *mut c_void {
                std::ptr::null_mut()
            }
        }
    };
    (@typed $m:ty; $($get:ident, $set:ident, $t:ty, $getter:ident, $setter:ident;)*) => {$(
        /// # Safety
        /// FMI 3.0: called by an importer with valid arguments.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $get(
            instance: *mut c_void,
            vrs: *const u32,
            nvr: usize,
            values: *mut $t,
            nvalues: usize,
        ) -> x::Status {
            // SAFETY: the importer's instance and arrays.
            unsafe { x::get_values::<$m, _>(instance, stringify!($get), vrs, nvr, values, nvalues, <$m>::$getter) }
        }

        /// # Safety
        /// FMI 3.0: called by an importer with valid arguments.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $set(
            instance: *mut c_void,
            vrs: *const u32,
            nvr: usize,
            values: *const $t,
            nvalues: usize,
        ) -> x::Status {
            // SAFETY: the importer's instance and arrays.
            unsafe { x::set_values::<$m, _>(instance, stringify!($set), vrs, nvr, values, nvalues, <$m>::$setter) }
        }
    )*};
    // On x86_64 System V a function that reads none of its arguments can be called with any.
    (@unsupported $($name:ident),* $(,)?) => {$(
        /// Not offered by this FMU: returns `fmi3Error`.
        ///
        /// # Safety
        /// None needed: the arguments are not read.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name() -> x::Status {
            x::ERROR
        }
    )*};
}
