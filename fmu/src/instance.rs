//! One co-simulation instance of a loaded FMU: instantiate, set parameters, initialise, step,
//! read and write values. FMI 2.0 and 3.0 behind one type.

use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::sync::{Arc, Mutex};

use crate::description::{FmiVersion, VarType, Variable};
use crate::ffi::{self, v2, v3};
use crate::{FmuError, Loaded};

/// Messages an FMU logged, kept for error messages.
#[derive(Debug, Default)]
struct LogSink {
    /// The last messages (at most [`LOG_KEEP`]), as "category: message".
    last: Vec<String>,
    /// Messages logged with status Error or Fatal.
    errors: u64,
    total: u64,
}

const LOG_KEEP: usize = 8;

impl LogSink {
    fn push(&mut self, status: ffi::Status, category: *const c_char, message: *const c_char) {
        self.total += 1;
        if status >= ffi::ERROR {
            self.errors += 1;
        }
        if self.last.len() == LOG_KEEP {
            self.last.remove(0);
        }
        // SAFETY: the FMU passes NUL-terminated strings (or null) valid for the call.
        let text = |p: *const c_char| {
            if p.is_null() { String::new() } else { unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned() }
        };
        let mut line = format!("{} [{}]: {}", status_name(status), text(category), text(message));
        line.truncate(400);
        self.last.push(line);
    }
}

fn with_sink(env: *mut c_void, f: impl FnOnce(&mut LogSink)) {
    if env.is_null() {
        return;
    }
    // SAFETY: env is the `Mutex<LogSink>` this instance registered; it outlives the instance.
    let sink = unsafe { &*(env as *const Mutex<LogSink>) };
    if let Ok(mut s) = sink.lock() {
        f(&mut s);
    }
}

unsafe extern "C" fn log_v2(
    env: *mut c_void,
    _instance: *const c_char,
    status: ffi::Status,
    category: *const c_char,
    message: *const c_char,
) {
    with_sink(env, |s| s.push(status, category, message));
}

unsafe extern "C" fn log_v3(env: *mut c_void, status: ffi::Status, category: *const c_char, message: *const c_char) {
    with_sink(env, |s| s.push(status, category, message));
}

unsafe extern "C" fn calloc(n: usize, size: usize) -> *mut c_void {
    // SAFETY: plain libc calloc, what the FMI 2.0 memory callbacks are meant to be.
    unsafe { libc::calloc(n, size) }
}

unsafe extern "C" fn free(p: *mut c_void) {
    // SAFETY: p came from `calloc` above (or is null).
    unsafe { libc::free(p) }
}

/// The name of an FMI status.
pub fn status_name(s: ffi::Status) -> &'static str {
    match s {
        ffi::OK => "OK",
        ffi::WARNING => "Warning",
        ffi::DISCARD => "Discard",
        ffi::ERROR => "Error",
        ffi::FATAL => "Fatal",
        ffi::PENDING => "Pending",
        _ => "unknown status",
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Instantiated,
    Initialized,
    /// The FMU asked to terminate: values may be read, no step made.
    Ended,
    /// A call returned Error: only freeing is allowed.
    Failed,
    /// A call returned Fatal: nothing may be called any more.
    Fatal,
}

enum Api {
    V2 {
        component: v2::Component,
        get_real: v2::GetReal,
        set_real: v2::SetReal,
        do_step: v2::DoStep,
        _callbacks: Box<v2::CallbackFunctions>,
    },
    V3 {
        instance: v3::Instance,
        get_f64: v3::Get<f64>,
        set_f64: v3::Set<f64>,
        do_step: v3::DoStep,
    },
}

/// A co-simulation instance.
pub struct Instance {
    loaded: Arc<Loaded>,
    api: Api,
    phase: Phase,
    log: Box<Mutex<LogSink>>,
}

// SAFETY: FMI allows an instance to be called from any thread as long as calls are not
// concurrent; `&mut self` on every call guarantees that.
unsafe impl Send for Instance {}

/// A value to set, converted to the variable's type by [`Instance::set_value`].
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// A number.
    Float(f64),
    /// An integer (wide enough for every FMI integer type).
    Int(i128),
    /// A boolean.
    Bool(bool),
    /// A string.
    Str(String),
}

/// The outcome of one `doStep` that did not fail.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stepped {
    /// The FMU returned Warning (its message is in [`Instance::messages`]).
    pub warning: bool,
    /// The FMU asked to end the simulation; the time it reached, s. FMI 3.0 says so with
    /// `terminateSimulation`, FMI 2.0 with Discard and the `fmi2Terminated` status. No further
    /// step may be made.
    pub terminated_at_s: Option<f64>,
}

impl Instance {
    pub(crate) fn new(loaded: Arc<Loaded>, name: &str) -> Result<Self, FmuError> {
        let md = &loaded.description;
        let cs = md.co_simulation.as_ref().ok_or_else(|| FmuError::NotCoSimulation {
            path: loaded.path.clone(),
            why: "it has no <CoSimulation> element".into(),
        })?;
        let _ = cs;
        let log: Box<Mutex<LogSink>> = Box::default();
        let env = (&*log as *const Mutex<LogSink>).cast_mut().cast::<c_void>();
        let cname = cstring(name)?;
        let token = cstring(&md.token)?;
        let api = match md.version {
            FmiVersion::V2 => {
                let instantiate: v2::Instantiate = loaded.symbol("fmi2Instantiate")?;
                let resources = cstring(&file_uri(&loaded.dir().join("resources")))?;
                let callbacks = Box::new(v2::CallbackFunctions {
                    logger: log_v2,
                    allocate_memory: calloc,
                    free_memory: free,
                    step_finished: None,
                    component_environment: env,
                });
                // SAFETY: the arguments follow fmi2Instantiate's contract; the strings and the
                // callback struct outlive the call (the struct lives as long as the instance).
                let component = unsafe {
                    instantiate(
                        cname.as_ptr(),
                        v2::CO_SIMULATION,
                        token.as_ptr(),
                        resources.as_ptr(),
                        &*callbacks,
                        0,
                        1,
                    )
                };
                if component.is_null() {
                    return Err(FmuError::Instantiate { path: loaded.path.clone(), log: last_messages(&log) });
                }
                Api::V2 {
                    component,
                    get_real: loaded.symbol("fmi2GetReal")?,
                    set_real: loaded.symbol("fmi2SetReal")?,
                    do_step: loaded.symbol("fmi2DoStep")?,
                    _callbacks: callbacks,
                }
            }
            FmiVersion::V3 => {
                let instantiate: v3::InstantiateCoSimulation = loaded.symbol("fmi3InstantiateCoSimulation")?;
                // FMI 3.0: an absolute path with a trailing separator.
                let mut res = loaded.dir().join("resources").into_os_string().into_string().map_err(|_| {
                    FmuError::Load { path: loaded.path.clone(), reason: "the temporary directory is not UTF-8".into() }
                })?;
                res.push('/');
                let resources = cstring(&res)?;
                // SAFETY: as for FMI 2.0; no intermediate update callback, no event mode.
                let instance = unsafe {
                    instantiate(
                        cname.as_ptr(),
                        token.as_ptr(),
                        resources.as_ptr(),
                        false,
                        true,
                        false,
                        false,
                        std::ptr::null(),
                        0,
                        env,
                        Some(log_v3),
                        std::ptr::null(),
                    )
                };
                if instance.is_null() {
                    return Err(FmuError::Instantiate { path: loaded.path.clone(), log: last_messages(&log) });
                }
                Api::V3 {
                    instance,
                    get_f64: loaded.symbol("fmi3GetFloat64")?,
                    set_f64: loaded.symbol("fmi3SetFloat64")?,
                    do_step: loaded.symbol("fmi3DoStep")?,
                }
            }
        };
        Ok(Self { loaded, api, phase: Phase::Instantiated, log })
    }

    /// The FMU's model description.
    pub fn description(&self) -> &crate::ModelDescription {
        &self.loaded.description
    }

    /// Enters and leaves initialisation mode (FMI 2.0: after `fmi2SetupExperiment`); set
    /// parameters before.
    pub fn initialize(&mut self, start_s: f64, stop_s: Option<f64>) -> Result<(), FmuError> {
        let (stop_defined, stop) = (stop_s.is_some(), stop_s.unwrap_or(0.0));
        match self.api {
            Api::V2 { component, .. } => {
                let setup: v2::SetupExperiment = self.loaded.symbol("fmi2SetupExperiment")?;
                let enter: v2::ComponentFn = self.loaded.symbol("fmi2EnterInitializationMode")?;
                let exit: v2::ComponentFn = self.loaded.symbol("fmi2ExitInitializationMode")?;
                // SAFETY: component is live; the calls follow the FMI 2.0 state machine.
                self.check("fmi2SetupExperiment", start_s, unsafe {
                    setup(component, 0, 0.0, start_s, c_int::from(stop_defined), stop)
                })?;
                // SAFETY: as above.
                self.check("fmi2EnterInitializationMode", start_s, unsafe { enter(component) })?;
                // SAFETY: as above.
                self.check("fmi2ExitInitializationMode", start_s, unsafe { exit(component) })?;
            }
            Api::V3 { instance, .. } => {
                let enter: v3::EnterInitializationMode = self.loaded.symbol("fmi3EnterInitializationMode")?;
                let exit: v3::InstanceFn = self.loaded.symbol("fmi3ExitInitializationMode")?;
                // SAFETY: instance is live; the calls follow the FMI 3.0 state machine.
                self.check("fmi3EnterInitializationMode", start_s, unsafe {
                    enter(instance, false, 0.0, start_s, stop_defined, stop)
                })?;
                // SAFETY: as above.
                self.check("fmi3ExitInitializationMode", start_s, unsafe { exit(instance) })?;
            }
        }
        self.phase = Phase::Initialized;
        Ok(())
    }

    /// One communication step from `time_s` by `step_s`.
    pub fn do_step(&mut self, time_s: f64, step_s: f64) -> Result<Stepped, FmuError> {
        self.usable("doStep")?;
        if self.phase != Phase::Initialized {
            return Err(FmuError::Usage("doStep before initialisation or after the FMU ended the simulation".into()));
        }
        match self.api {
            Api::V2 { component, do_step, .. } => {
                // SAFETY: component is live and initialised.
                let status = unsafe { do_step(component, time_s, step_s, 1) };
                if status == ffi::DISCARD {
                    let terminated: v2::GetBooleanStatus = self.loaded.symbol("fmi2GetBooleanStatus")?;
                    let mut flag: v2::Boolean = 0;
                    // SAFETY: the out-pointer is valid; the component is live.
                    if unsafe { terminated(component, v2::TERMINATED, &mut flag) } == ffi::OK && flag != 0 {
                        let last: v2::GetRealStatus = self.loaded.symbol("fmi2GetRealStatus")?;
                        let mut t = time_s;
                        // SAFETY: as above.
                        if unsafe { last(component, v2::LAST_SUCCESSFUL_TIME, &mut t) } != ffi::OK {
                            t = time_s;
                        }
                        self.phase = Phase::Ended;
                        return Ok(Stepped { warning: false, terminated_at_s: Some(t) });
                    }
                }
                self.check("fmi2DoStep", time_s, status)?;
                Ok(Stepped { warning: status == ffi::WARNING, terminated_at_s: None })
            }
            Api::V3 { instance, do_step, .. } => {
                let (mut event, mut terminate, mut early, mut last) = (false, false, false, 0.0);
                // SAFETY: instance is live and initialised; the out-pointers are valid.
                let status = unsafe {
                    do_step(instance, time_s, step_s, true, &mut event, &mut terminate, &mut early, &mut last)
                };
                self.check("fmi3DoStep", time_s, status)?;
                if terminate {
                    self.phase = Phase::Ended;
                }
                Ok(Stepped { warning: status == ffi::WARNING, terminated_at_s: terminate.then_some(time_s + step_s) })
            }
        }
    }

    /// Reads scalar Float64 (Real) values.
    pub fn get_f64(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<(), FmuError> {
        assert_same_len(vrs.len(), out.len())?;
        self.usable("get")?;
        let status = match self.api {
            // SAFETY: buffers are of equal, checked length; the instance is live.
            Api::V2 { component, get_real, .. } => unsafe {
                get_real(component, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
            },
            // SAFETY: as above (scalars: nValues = nvr).
            Api::V3 { instance, get_f64, .. } => unsafe {
                get_f64(instance, vrs.as_ptr(), vrs.len(), out.as_mut_ptr(), out.len())
            },
        };
        self.check("getFloat64", f64::NAN, status)
    }

    /// Writes scalar Float64 (Real) values: inputs, or parameters before [`Self::initialize`].
    pub fn set_f64(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), FmuError> {
        assert_same_len(vrs.len(), values.len())?;
        self.usable("set")?;
        let status = match self.api {
            // SAFETY: buffers are of equal, checked length; the instance is live.
            Api::V2 { component, set_real, .. } => unsafe {
                set_real(component, vrs.as_ptr(), vrs.len(), values.as_ptr())
            },
            // SAFETY: as above.
            Api::V3 { instance, set_f64, .. } => unsafe {
                set_f64(instance, vrs.as_ptr(), vrs.len(), values.as_ptr(), values.len())
            },
        };
        self.check("setFloat64", f64::NAN, status)
    }

    /// Sets a scalar parameter (or input) of any type from a [`Value`], converted to the
    /// variable's type; a value that does not fit the type is refused.
    pub fn set_value(&mut self, var: &Variable, value: &Value) -> Result<(), FmuError> {
        self.usable("set")?;
        if !var.dimensions.is_empty() {
            return Err(FmuError::Usage(format!("{} is an array: only scalars are set", var.name)));
        }
        let vr = [var.value_reference];
        let version = self.loaded.description.version;
        let mismatch = |what: &str| FmuError::Usage(format!("{} is {}: {what}", var.name, var.var_type.name(version)));
        macro_rules! v3set {
            ($t:ty, $sym:literal, $x:expr) => {{
                let f: v3::Set<$t> = self.loaded.symbol($sym)?;
                let x: $t = $x;
                let inst = match self.api {
                    Api::V3 { instance, .. } => instance,
                    Api::V2 { .. } => return Err(FmuError::Usage("FMI 3.0 setter on an FMI 2.0 FMU".into())),
                };
                // SAFETY: one scalar value; the instance is live.
                let s = unsafe { f(inst, vr.as_ptr(), 1, &x, 1) };
                self.check($sym, f64::NAN, s)
            }};
        }
        let int = |lo: i128, hi: i128| -> Result<i128, FmuError> {
            match value {
                Value::Int(i) if (lo..=hi).contains(i) => Ok(*i),
                Value::Int(i) => Err(mismatch(&format!("{i} is out of its range [{lo}, {hi}]"))),
                Value::Float(_) | Value::Bool(_) | Value::Str(_) => Err(mismatch("an integer is needed")),
            }
        };
        match (version, var.var_type) {
            (_, VarType::Float64) => {
                let x = match value {
                    Value::Float(x) => *x,
                    Value::Int(i) => *i as f64,
                    Value::Bool(_) | Value::Str(_) => return Err(mismatch("a number is needed")),
                };
                self.set_f64(&vr, &[x])
            }
            (FmiVersion::V2, VarType::Int32 | VarType::Enumeration) => {
                let x = int(i128::from(i32::MIN), i128::from(i32::MAX))? as c_int;
                self.set_v2_int(var.value_reference, "fmi2SetInteger", x)
            }
            (FmiVersion::V2, VarType::Boolean) => match value {
                Value::Bool(b) => self.set_v2_int(var.value_reference, "fmi2SetBoolean", c_int::from(*b)),
                _ => Err(mismatch("true or false is needed")),
            },
            (FmiVersion::V2, VarType::String) | (FmiVersion::V3, VarType::String) => match value {
                Value::Str(text) => self.set_string(var.value_reference, text),
                _ => Err(mismatch("a string is needed")),
            },
            (FmiVersion::V3, VarType::Float32) => match value {
                Value::Float(x) => v3set!(f32, "fmi3SetFloat32", *x as f32),
                Value::Int(i) => v3set!(f32, "fmi3SetFloat32", *i as f32),
                _ => Err(mismatch("a number is needed")),
            },
            (FmiVersion::V3, VarType::Int8) => v3set!(i8, "fmi3SetInt8", int(-128, 127)? as i8),
            (FmiVersion::V3, VarType::UInt8) => v3set!(u8, "fmi3SetUInt8", int(0, 255)? as u8),
            (FmiVersion::V3, VarType::Int16) => {
                v3set!(i16, "fmi3SetInt16", int(i16::MIN.into(), i16::MAX.into())? as i16)
            }
            (FmiVersion::V3, VarType::UInt16) => v3set!(u16, "fmi3SetUInt16", int(0, u16::MAX.into())? as u16),
            (FmiVersion::V3, VarType::Int32) => {
                v3set!(i32, "fmi3SetInt32", int(i32::MIN.into(), i32::MAX.into())? as i32)
            }
            (FmiVersion::V3, VarType::UInt32) => v3set!(u32, "fmi3SetUInt32", int(0, u32::MAX.into())? as u32),
            (FmiVersion::V3, VarType::Int64 | VarType::Enumeration) => {
                v3set!(i64, "fmi3SetInt64", int(i64::MIN.into(), i64::MAX.into())? as i64)
            }
            (FmiVersion::V3, VarType::UInt64) => v3set!(u64, "fmi3SetUInt64", int(0, u64::MAX.into())? as u64),
            (FmiVersion::V3, VarType::Boolean) => match value {
                Value::Bool(b) => v3set!(bool, "fmi3SetBoolean", *b),
                _ => Err(mismatch("true or false is needed")),
            },
            (_, t) => Err(self.unsupported(var, t)),
        }
    }

    fn set_v2_int(&mut self, vr: u32, sym: &'static str, x: c_int) -> Result<(), FmuError> {
        let Api::V2 { component, .. } = self.api else {
            return Err(FmuError::Usage(format!("{sym} on an FMI 3.0 FMU")));
        };
        let f: v2::SetInteger = self.loaded.symbol(sym)?;
        let vrs = [vr];
        // SAFETY: one scalar value; the component is live.
        let s = unsafe { f(component, vrs.as_ptr(), 1, &x) };
        self.check(sym, f64::NAN, s)
    }

    fn set_string(&mut self, vr: u32, text: &str) -> Result<(), FmuError> {
        let c = cstring(text)?;
        let p = c.as_ptr();
        let vrs = [vr];
        let (sym, s) = match self.api {
            Api::V2 { component, .. } => {
                let f: v2::SetString = self.loaded.symbol("fmi2SetString")?;
                // SAFETY: one string, alive for the call (the FMU copies it); the component is live.
                ("fmi2SetString", unsafe { f(component, vrs.as_ptr(), 1, &p) })
            }
            Api::V3 { instance, .. } => {
                let f: v3::Set<*const c_char> = self.loaded.symbol("fmi3SetString")?;
                // SAFETY: as above.
                ("fmi3SetString", unsafe { f(instance, vrs.as_ptr(), 1, &p, 1) })
            }
        };
        self.check(sym, f64::NAN, s)
    }

    /// Reads any numeric variable (arrays included) as `f64`s, whatever its type; booleans as
    /// 0 or 1. For inspection and cross-checks, not the stepping loop.
    pub fn read_numeric(&mut self, var: &Variable) -> Result<Vec<f64>, FmuError> {
        self.usable("get")?;
        let n = self
            .loaded
            .description
            .value_count(var)
            .map_err(|e| FmuError::Description { path: self.loaded.path.clone(), source: e })?;
        let vr = [var.value_reference];
        macro_rules! v3get {
            ($t:ty, $sym:literal, $inst:expr) => {{
                let f: v3::Get<$t> = self.loaded.symbol($sym)?;
                let mut buf: Vec<$t> = vec![Default::default(); n];
                // SAFETY: buf holds the variable's n values; the instance is live.
                let s = unsafe { f($inst, vr.as_ptr(), 1, buf.as_mut_ptr(), n) };
                self.check($sym, f64::NAN, s)?;
                buf.into_iter().map(|x| x as f64).collect()
            }};
        }
        let values: Vec<f64> = match (&self.api, var.var_type) {
            (Api::V2 { component, .. }, t) => {
                let c = *component;
                match t {
                    VarType::Float64 => {
                        let mut x = [0.0];
                        self.get_f64(&vr, &mut x)?;
                        x.to_vec()
                    }
                    VarType::Int32 | VarType::Enumeration | VarType::Boolean => {
                        let sym = if t == VarType::Boolean { "fmi2GetBoolean" } else { "fmi2GetInteger" };
                        let f: v2::GetInteger = self.loaded.symbol(sym)?;
                        let mut x: c_int = 0;
                        // SAFETY: one scalar value; the component is live.
                        let s = unsafe { f(c, vr.as_ptr(), 1, &mut x) };
                        self.check(sym, f64::NAN, s)?;
                        vec![f64::from(x)]
                    }
                    other => return Err(self.unsupported(var, other)),
                }
            }
            (Api::V3 { instance, .. }, t) => {
                let i = *instance;
                match t {
                    VarType::Float64 => v3get!(f64, "fmi3GetFloat64", i),
                    VarType::Float32 => v3get!(f32, "fmi3GetFloat32", i),
                    VarType::Int8 => v3get!(i8, "fmi3GetInt8", i),
                    VarType::UInt8 => v3get!(u8, "fmi3GetUInt8", i),
                    VarType::Int16 => v3get!(i16, "fmi3GetInt16", i),
                    VarType::UInt16 => v3get!(u16, "fmi3GetUInt16", i),
                    VarType::Int32 => v3get!(i32, "fmi3GetInt32", i),
                    VarType::UInt32 => v3get!(u32, "fmi3GetUInt32", i),
                    VarType::Int64 | VarType::Enumeration => v3get!(i64, "fmi3GetInt64", i),
                    VarType::UInt64 => v3get!(u64, "fmi3GetUInt64", i),
                    VarType::Boolean => {
                        let f: v3::Get<bool> = self.loaded.symbol("fmi3GetBoolean")?;
                        let mut buf = vec![false; n];
                        // SAFETY: buf holds the variable's n values; the instance is live.
                        let s = unsafe { f(i, vr.as_ptr(), 1, buf.as_mut_ptr(), n) };
                        self.check("fmi3GetBoolean", f64::NAN, s)?;
                        buf.into_iter().map(|b| f64::from(u8::from(b))).collect()
                    }
                    other => return Err(self.unsupported(var, other)),
                }
            }
        };
        Ok(values)
    }

    /// The last messages the FMU logged, oldest first.
    pub fn messages(&self) -> Vec<String> {
        self.log.lock().map(|s| s.last.clone()).unwrap_or_default()
    }

    fn unsupported(&self, var: &Variable, t: VarType) -> FmuError {
        FmuError::Unsupported {
            path: self.loaded.path.clone(),
            what: format!(
                "variable {} is of type {}, which is not a number",
                var.name,
                t.name(self.loaded.description.version)
            ),
        }
    }

    fn usable(&self, function: &'static str) -> Result<(), FmuError> {
        match self.phase {
            Phase::Failed | Phase::Fatal => Err(FmuError::Call {
                path: self.loaded.path.clone(),
                function,
                status: "not called",
                time_s: f64::NAN,
                log: "an earlier call failed".into(),
            }),
            _ => Ok(()),
        }
    }

    fn check(&mut self, function: &'static str, time_s: f64, status: ffi::Status) -> Result<(), FmuError> {
        if status == ffi::OK || status == ffi::WARNING {
            return Ok(());
        }
        if status == ffi::FATAL {
            self.phase = Phase::Fatal;
        } else if status != ffi::DISCARD {
            self.phase = Phase::Failed;
        }
        Err(FmuError::Call {
            path: self.loaded.path.clone(),
            function,
            status: status_name(status),
            time_s,
            log: last_messages(&self.log),
        })
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        // FMI: after Fatal nothing may be called; after Error only freeing.
        if self.phase == Phase::Fatal {
            return;
        }
        let initialized = matches!(self.phase, Phase::Initialized | Phase::Ended);
        match self.api {
            Api::V2 { component, .. } => {
                if initialized && let Ok(t) = self.loaded.symbol::<v2::ComponentFn>("fmi2Terminate") {
                    // SAFETY: component is live and initialised.
                    unsafe { t(component) };
                }
                if let Ok(f) = self.loaded.symbol::<v2::FreeInstance>("fmi2FreeInstance") {
                    // SAFETY: component is live; it is not used after this.
                    unsafe { f(component) };
                }
            }
            Api::V3 { instance, .. } => {
                if initialized && let Ok(t) = self.loaded.symbol::<v3::InstanceFn>("fmi3Terminate") {
                    // SAFETY: instance is live and initialised.
                    unsafe { t(instance) };
                }
                if let Ok(f) = self.loaded.symbol::<v3::FreeInstance>("fmi3FreeInstance") {
                    // SAFETY: instance is live; it is not used after this.
                    unsafe { f(instance) };
                }
            }
        }
    }
}

fn last_messages(log: &Mutex<LogSink>) -> String {
    match log.lock() {
        Ok(s) if s.last.is_empty() => "the FMU logged nothing".into(),
        Ok(s) => format!("last logged: {}", s.last.last().map_or("", String::as_str)),
        Err(_) => String::new(),
    }
}

fn assert_same_len(a: usize, b: usize) -> Result<(), FmuError> {
    if a == b { Ok(()) } else { Err(FmuError::Usage(format!("{a} value references for {b} values"))) }
}

fn cstring(s: &str) -> Result<CString, FmuError> {
    CString::new(s).map_err(|_| FmuError::Usage(format!("\"{s}\" contains a NUL byte")))
}

/// A `file://` URI of an absolute path, bytes outside RFC 3986's unreserved set and `/`
/// percent-encoded (FMI 2.0's resource location).
fn file_uri(path: &std::path::Path) -> String {
    let mut out = String::from("file://");
    for &b in path.as_os_str().as_encoded_bytes() {
        if b.is_ascii_alphanumeric() || b"-._~/".contains(&b) {
            out.push(b as char);
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    #[test]
    fn file_uris_percent_encode_what_is_not_unreserved() {
        assert_eq!(super::file_uri(std::path::Path::new("/tmp/a b/ü")), "file:///tmp/a%20b/%C3%BC");
    }
}
