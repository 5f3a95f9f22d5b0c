//! The C functions of the FMI 2.0 and 3.0 co-simulation interfaces this importer calls, as in
//! the standard's headers (`fmi2Functions.h`, `fmi3Functions.h`).
//!
//! Declared here rather than generated with bindgen (the `fmi-sys` crate): the subset is small
//! and fixed by the standard, and generating it needs libclang on every machine that builds.

use std::ffi::{c_char, c_int, c_void};

/// `fmi2Status` / `fmi3Status` (FMI 3.0 has no `Pending`).
pub type Status = c_int;
pub const OK: Status = 0;
pub const WARNING: Status = 1;
pub const DISCARD: Status = 2;
pub const ERROR: Status = 3;
pub const FATAL: Status = 4;
pub const PENDING: Status = 5;

pub mod v2 {
    use super::*;

    pub type Component = *mut c_void;
    pub type ValueReference = u32;
    pub type Boolean = c_int;
    pub const CO_SIMULATION: c_int = 1;

    /// `fmi2CallbackLogger` is variadic (a printf format and its arguments). It is declared
    /// without the variadic part: on x86_64 System V a callee that ignores trailing arguments
    /// is called correctly, and the format is kept as written (FMPy does the same).
    pub type Logger = unsafe extern "C" fn(
        env: *mut c_void,
        instance_name: *const c_char,
        status: Status,
        category: *const c_char,
        message: *const c_char,
    );

    #[repr(C)]
    pub struct CallbackFunctions {
        pub logger: Logger,
        pub allocate_memory: unsafe extern "C" fn(usize, usize) -> *mut c_void,
        pub free_memory: unsafe extern "C" fn(*mut c_void),
        pub step_finished: Option<unsafe extern "C" fn(*mut c_void, Status)>,
        pub component_environment: *mut c_void,
    }

    pub type Instantiate = unsafe extern "C" fn(
        instance_name: *const c_char,
        fmu_type: c_int,
        guid: *const c_char,
        resource_location: *const c_char,
        functions: *const CallbackFunctions,
        visible: Boolean,
        logging_on: Boolean,
    ) -> Component;
    pub type SetupExperiment = unsafe extern "C" fn(Component, Boolean, f64, f64, Boolean, f64) -> Status;
    pub type ComponentFn = unsafe extern "C" fn(Component) -> Status;
    pub type FreeInstance = unsafe extern "C" fn(Component);
    pub type GetReal = unsafe extern "C" fn(Component, *const ValueReference, usize, *mut f64) -> Status;
    pub type SetReal = unsafe extern "C" fn(Component, *const ValueReference, usize, *const f64) -> Status;
    pub type GetInteger = unsafe extern "C" fn(Component, *const ValueReference, usize, *mut c_int) -> Status;
    pub type SetInteger = unsafe extern "C" fn(Component, *const ValueReference, usize, *const c_int) -> Status;
    pub type SetString = unsafe extern "C" fn(Component, *const ValueReference, usize, *const *const c_char) -> Status;
    pub type DoStep = unsafe extern "C" fn(Component, f64, f64, Boolean) -> Status;
    /// `fmi2StatusKind` values.
    pub const LAST_SUCCESSFUL_TIME: c_int = 2;
    pub const TERMINATED: c_int = 3;
    pub type GetBooleanStatus = unsafe extern "C" fn(Component, c_int, *mut Boolean) -> Status;
    pub type GetRealStatus = unsafe extern "C" fn(Component, c_int, *mut f64) -> Status;
}

pub mod v3 {
    use super::*;

    pub type Instance = *mut c_void;
    pub type ValueReference = u32;

    pub type LogMessage =
        unsafe extern "C" fn(env: *mut c_void, status: Status, category: *const c_char, message: *const c_char);

    pub type InstantiateCoSimulation = unsafe extern "C" fn(
        instance_name: *const c_char,
        instantiation_token: *const c_char,
        resource_path: *const c_char,
        visible: bool,
        logging_on: bool,
        event_mode_used: bool,
        early_return_allowed: bool,
        required_intermediate_variables: *const ValueReference,
        n_required_intermediate_variables: usize,
        instance_environment: *mut c_void,
        log_message: Option<LogMessage>,
        intermediate_update: *const c_void,
    ) -> Instance;
    pub type EnterInitializationMode = unsafe extern "C" fn(Instance, bool, f64, f64, bool, f64) -> Status;
    pub type InstanceFn = unsafe extern "C" fn(Instance) -> Status;
    pub type FreeInstance = unsafe extern "C" fn(Instance);
    /// `fmi3GetFloat64` and its siblings: (instance, vrs, nvr, values, nValues).
    pub type Get<T> = unsafe extern "C" fn(Instance, *const ValueReference, usize, *mut T, usize) -> Status;
    pub type Set<T> = unsafe extern "C" fn(Instance, *const ValueReference, usize, *const T, usize) -> Status;
    pub type DoStep = unsafe extern "C" fn(
        Instance,
        current_communication_point: f64,
        communication_step_size: f64,
        no_set_fmu_state_prior: bool,
        event_handling_needed: *mut bool,
        terminate_simulation: *mut bool,
        early_return: *mut bool,
        last_successful_time: *mut f64,
    ) -> Status;
}
