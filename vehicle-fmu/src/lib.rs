//! railrig's vehicle as an FMI 3.0 co-simulation FMU.
//!
//! The binary of the FMU `plant-emulator export-fmu` writes: every function of
//! `fmi3Functions.h` is exported (importers such as FMPy look them all up); co-simulation ones
//! run [`plant_emulator::boundary::NativePlant`], the rest return `fmi3Error`. The vehicle file
//! and the actuator kind come from the FMU's `resources/`; the variables from
//! [`plant_emulator::fmu_export`], the same table the model description is written from.
//!
//! One internal step is the vehicle's 1 ms tick: a communication step must be a whole number of
//! ticks. Within a step the inputs are held; the sensor model is sampled after every tick, as
//! the emulator samples it before each tick's frames, so the FMU's outputs at a communication
//! point are the values the emulator would put on the bus at that tick.

use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};

use plant_emulator::boundary::{NativePlant, PlantModel};
use plant_emulator::fmu_export as spec;
use plant_emulator::track::TrackKind;
use plant_emulator::vehicle::ActuatorKind;
use plant_emulator::{LateralDampers, PlantConfig, Vehicle};

/// Which value references below 60 are outputs (looked up per value read, every tick).
static IS_OUTPUT: std::sync::LazyLock<[bool; 60]> = std::sync::LazyLock::new(|| {
    let mut is = [false; 60];
    for v in spec::outputs() {
        is[v.vr as usize] = true;
    }
    is
});

type Status = c_int;
const OK: Status = 0;
const ERROR: Status = 3;
const FATAL: Status = 4;

type LogMessage = unsafe extern "C" fn(*mut c_void, Status, *const c_char, *const c_char);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Instantiated,
    Initialization,
    Step,
    Terminated,
}

struct Instance {
    env: *mut c_void,
    log: Option<LogMessage>,
    vehicle: Vehicle,
    actuator: ActuatorKind,
    speed_m_per_s: f64,
    track: CString,
    track_seed: u64,
    noise_seed: u64,
    duration_s: f64,
    inputs: [f64; 2],
    plant: Option<NativePlant>,
    /// Output values by value reference (20–59).
    outputs: [f64; 60],
    phase: Phase,
}

impl Instance {
    fn error(&self, msg: &str) -> Status {
        if let Some(log) = self.log {
            let cat = c"logStatusError";
            let text = CString::new(msg.replace('\0', " ")).unwrap_or_default();
            // SAFETY: the importer's callback, called with its environment and valid strings.
            unsafe { log(self.env, ERROR, cat.as_ptr(), text.as_ptr()) };
        }
        ERROR
    }

    fn start(&mut self) -> Result<(), String> {
        let track_text = self.track.to_str().map_err(|_| "track is not UTF-8".to_string())?;
        let track = TrackKind::parse(track_text)?;
        let v = self.speed_m_per_s;
        if !(v.is_finite() && (1.0 / 3.6..=1000.0 / 3.6).contains(&v)) {
            return Err(format!("speed_m_per_s = {v}: must be in [{:.4}, {:.2}]", 1.0 / 3.6, 1000.0 / 3.6));
        }
        if !(self.duration_s.is_finite() && self.duration_s > 0.0 && self.duration_s <= 86_400.0) {
            return Err(format!("duration_s = {}: must be in (0, 86400]", self.duration_s));
        }
        let mut vehicle = self.vehicle.clone();
        vehicle.operation.speed_m_per_s = v;
        vehicle.actuator.kind = self.actuator;
        let lateral = LateralDampers::of_vehicle(&vehicle);
        let mut cfg = PlantConfig::new(vehicle, track, self.track_seed, self.duration_s, lateral);
        cfg.sensor_seed = Some(self.noise_seed);
        let mut plant = NativePlant::new(cfg);
        self.sample(&mut plant);
        self.plant = Some(plant);
        Ok(())
    }

    /// The outputs of the plant's present state ([`spec::sample_outputs`]).
    fn sample(&mut self, plant: &mut NativePlant) {
        spec::sample_outputs(plant, &mut self.outputs);
    }

    fn do_step(&mut self, step_s: f64) -> Status {
        let Some(mut plant) = self.plant.take() else { return self.error("doStep before initialisation") };
        let ticks = (step_s * 1000.0).round();
        if !(ticks >= 1.0 && (ticks / 1000.0 - step_s).abs() <= 1e-9 * step_s.max(1e-3) && ticks <= 1e9) {
            self.plant = Some(plant);
            return self.error(&format!("communication step {step_s} s: must be a whole number of 1 ms ticks"));
        }
        for _ in 0..ticks as u64 {
            plant.apply_commands(self.inputs);
            let _ = plant.step();
            self.sample(&mut plant);
        }
        self.plant = Some(plant);
        OK
    }
}

fn read_resources(resource_path: *const c_char) -> Result<(Vehicle, ActuatorKind), String> {
    if resource_path.is_null() {
        return Err("no resource path".into());
    }
    // SAFETY: the importer passes a NUL-terminated path (FMI 3.0: with a trailing separator).
    let dir = unsafe { CStr::from_ptr(resource_path) }.to_string_lossy().into_owned();
    let dir = std::path::Path::new(&dir);
    let vehicle_path = dir.join("vehicle.toml");
    let text = std::fs::read_to_string(&vehicle_path).map_err(|e| format!("{}: {e}", vehicle_path.display()))?;
    let vehicle = Vehicle::from_toml_str(&text, &vehicle_path.display().to_string()).map_err(|e| e.to_string())?;
    let kind_path = dir.join("actuator.txt");
    let kind_text = std::fs::read_to_string(&kind_path).map_err(|e| format!("{}: {e}", kind_path.display()))?;
    let actuator =
        ActuatorKind::parse(kind_text.trim()).ok_or_else(|| format!("{}: unknown actuator", kind_path.display()))?;
    Ok((vehicle, actuator))
}

/// Runs `f` on the instance; a panic becomes `fmi3Fatal` instead of unwinding into C.
fn with(instance: *mut c_void, f: impl FnOnce(&mut Instance) -> Status) -> Status {
    if instance.is_null() {
        return ERROR;
    }
    // SAFETY: `instance` is what fmi3InstantiateCoSimulation returned (a boxed Instance), and the
    // importer does not call one instance concurrently (FMI 3.0, 2.1.3).
    let inst = unsafe { &mut *(instance as *mut Instance) };
    catch_unwind(AssertUnwindSafe(|| f(inst))).unwrap_or(FATAL)
}

/// # Safety
/// FMI 3.0: called by an importer with valid arguments.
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
    log: Option<LogMessage>,
    _intermediate: *const c_void,
) -> *mut c_void {
    let made = catch_unwind(|| {
        let report = |msg: &str| {
            if let Some(log) = log {
                let text = CString::new(msg.replace('\0', " ")).unwrap_or_default();
                // SAFETY: the importer's callback with its environment.
                unsafe { log(env, ERROR, c"logStatusError".as_ptr(), text.as_ptr()) };
            }
        };
        // SAFETY: a NUL-terminated string or null, from the importer.
        let token_ok =
            !token.is_null() && unsafe { CStr::from_ptr(token) }.to_bytes() == spec::INSTANTIATION_TOKEN.as_bytes();
        if !token_ok {
            report("instantiation token does not match this binary's");
            return std::ptr::null_mut();
        }
        let (vehicle, actuator) = match read_resources(resource_path) {
            Ok(x) => x,
            Err(e) => {
                report(&e);
                return std::ptr::null_mut();
            }
        };
        let inst = Box::new(Instance {
            env,
            log,
            speed_m_per_s: vehicle.operation.speed_m_per_s,
            vehicle,
            actuator,
            track: c"low".into(),
            track_seed: 1,
            noise_seed: 1,
            duration_s: 60.0,
            inputs: [0.0; 2],
            plant: None,
            outputs: [0.0; 60],
            phase: Phase::Instantiated,
        });
        Box::into_raw(inst).cast::<c_void>()
    });
    made.unwrap_or(std::ptr::null_mut())
}

/// # Safety
/// FMI 3.0: called by an importer with valid arguments.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3FreeInstance(instance: *mut c_void) {
    if !instance.is_null() {
        // SAFETY: the Box made by fmi3InstantiateCoSimulation; not used after this call.
        drop(unsafe { Box::from_raw(instance as *mut Instance) });
    }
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
) -> Status {
    with(instance, |i| {
        if start_time != 0.0 {
            return i.error("the vehicle starts at time 0");
        }
        i.phase = Phase::Initialization;
        OK
    })
}

/// # Safety
/// FMI 3.0: called by an importer with valid arguments.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3ExitInitializationMode(instance: *mut c_void) -> Status {
    with(instance, |i| match i.start() {
        Ok(()) => {
            i.phase = Phase::Step;
            OK
        }
        Err(e) => i.error(&e),
    })
}

/// # Safety
/// FMI 3.0: called by an importer with valid arguments.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3Terminate(instance: *mut c_void) -> Status {
    with(instance, |i| {
        i.phase = Phase::Terminated;
        OK
    })
}

/// # Safety
/// FMI 3.0: called by an importer with valid arguments.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3Reset(instance: *mut c_void) -> Status {
    with(instance, |i| {
        i.plant = None;
        i.inputs = [0.0; 2];
        i.phase = Phase::Instantiated;
        OK
    })
}

/// # Safety
/// FMI 3.0: called by an importer with valid arguments.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3DoStep(
    instance: *mut c_void,
    _current: f64,
    step: f64,
    _no_set_prior: bool,
    event_handling_needed: *mut bool,
    terminate_simulation: *mut bool,
    early_return: *mut bool,
    last_successful_time: *mut f64,
) -> Status {
    with(instance, |i| {
        for p in [event_handling_needed, terminate_simulation, early_return] {
            if !p.is_null() {
                // SAFETY: an out-pointer from the importer.
                unsafe { *p = false };
            }
        }
        if i.phase != Phase::Step {
            return i.error("doStep outside step mode");
        }
        let s = i.do_step(step);
        if !last_successful_time.is_null() {
            // SAFETY: an out-pointer from the importer.
            unsafe { *last_successful_time = _current + step };
        }
        s
    })
}

fn slices<'a, T>(vrs: *const u32, nvr: usize, values: *mut T, nvalues: usize) -> Option<(&'a [u32], &'a mut [T])> {
    if nvr != nvalues || (nvr > 0 && (vrs.is_null() || values.is_null())) {
        return None;
    }
    if nvr == 0 {
        return Some((&[], &mut []));
    }
    // SAFETY: the importer passes arrays of these lengths.
    Some(unsafe { (std::slice::from_raw_parts(vrs, nvr), std::slice::from_raw_parts_mut(values, nvalues)) })
}

/// # Safety
/// FMI 3.0: called by an importer with valid arguments.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetFloat64(
    instance: *mut c_void,
    vrs: *const u32,
    nvr: usize,
    values: *mut f64,
    nvalues: usize,
) -> Status {
    with(instance, |i| {
        let Some((vrs, values)) = slices(vrs, nvr, values, nvalues) else {
            return i.error("fmi3GetFloat64: bad arrays");
        };
        for (vr, out) in vrs.iter().zip(values.iter_mut()) {
            *out = match *vr {
                0 => i.plant.as_ref().map_or(0.0, |p| p.tick() as f64 / 1000.0),
                1 => i.speed_m_per_s,
                5 => i.duration_s,
                10 | 11 => i.inputs[(*vr - 10) as usize],
                vr @ 20..=59 if IS_OUTPUT[vr as usize] => i.outputs[vr as usize],
                other => return i.error(&format!("fmi3GetFloat64: no Float64 variable {other}")),
            };
        }
        OK
    })
}

/// # Safety
/// FMI 3.0: called by an importer with valid arguments.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetFloat64(
    instance: *mut c_void,
    vrs: *const u32,
    nvr: usize,
    values: *const f64,
    nvalues: usize,
) -> Status {
    with(instance, |i| {
        let Some((vrs, values)) = slices(vrs, nvr, values.cast_mut(), nvalues) else {
            return i.error("fmi3SetFloat64: bad arrays");
        };
        let before_start = matches!(i.phase, Phase::Instantiated | Phase::Initialization);
        for (vr, &x) in vrs.iter().zip(values.iter()) {
            match *vr {
                1 if before_start => i.speed_m_per_s = x,
                5 if before_start => i.duration_s = x,
                10 | 11 if x.is_finite() => i.inputs[(*vr - 10) as usize] = x,
                10 | 11 => return i.error(&format!("fmi3SetFloat64: input {vr} = {x} is not finite")),
                other => return i.error(&format!("fmi3SetFloat64: variable {other} cannot be set now")),
            }
        }
        OK
    })
}

/// # Safety
/// FMI 3.0: called by an importer with valid arguments.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetUInt64(
    instance: *mut c_void,
    vrs: *const u32,
    nvr: usize,
    values: *mut u64,
    nvalues: usize,
) -> Status {
    with(instance, |i| {
        let Some((vrs, values)) = slices(vrs, nvr, values, nvalues) else {
            return i.error("fmi3GetUInt64: bad arrays");
        };
        for (vr, out) in vrs.iter().zip(values.iter_mut()) {
            *out = match *vr {
                3 => i.track_seed,
                4 => i.noise_seed,
                other => return i.error(&format!("fmi3GetUInt64: no UInt64 variable {other}")),
            };
        }
        OK
    })
}

/// # Safety
/// FMI 3.0: called by an importer with valid arguments.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetUInt64(
    instance: *mut c_void,
    vrs: *const u32,
    nvr: usize,
    values: *const u64,
    nvalues: usize,
) -> Status {
    with(instance, |i| {
        let Some((vrs, values)) = slices(vrs, nvr, values.cast_mut(), nvalues) else {
            return i.error("fmi3SetUInt64: bad arrays");
        };
        if !matches!(i.phase, Phase::Instantiated | Phase::Initialization) {
            return i.error("fmi3SetUInt64: the seeds are fixed parameters");
        }
        for (vr, &x) in vrs.iter().zip(values.iter()) {
            match *vr {
                3 => i.track_seed = x,
                4 => i.noise_seed = x,
                other => return i.error(&format!("fmi3SetUInt64: no UInt64 variable {other}")),
            }
        }
        OK
    })
}

/// # Safety
/// FMI 3.0: called by an importer with valid arguments.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetString(
    instance: *mut c_void,
    vrs: *const u32,
    nvr: usize,
    values: *mut *const c_char,
    nvalues: usize,
) -> Status {
    with(instance, |i| {
        let Some((vrs, values)) = slices(vrs, nvr, values, nvalues) else {
            return i.error("fmi3GetString: bad arrays");
        };
        for (vr, out) in vrs.iter().zip(values.iter_mut()) {
            match *vr {
                2 => *out = i.track.as_ptr(),
                other => return i.error(&format!("fmi3GetString: no String variable {other}")),
            }
        }
        OK
    })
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
) -> Status {
    with(instance, |i| {
        let Some((vrs, values)) = slices(vrs, nvr, values.cast_mut(), nvalues) else {
            return i.error("fmi3SetString: bad arrays");
        };
        if !matches!(i.phase, Phase::Instantiated | Phase::Initialization) {
            return i.error("fmi3SetString: the track is a fixed parameter");
        }
        for (vr, &p) in vrs.iter().zip(values.iter()) {
            match *vr {
                2 if !p.is_null() => {
                    // SAFETY: a NUL-terminated string from the importer, copied here.
                    i.track = unsafe { CStr::from_ptr(p) }.to_owned();
                }
                other => return i.error(&format!("fmi3SetString: no String variable {other}")),
            }
        }
        OK
    })
}

/// # Safety
/// FMI 3.0: called by an importer with valid arguments.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetDebugLogging(
    instance: *mut c_void,
    _on: bool,
    _n: usize,
    _categories: *const *const c_char,
) -> Status {
    with(instance, |_| OK)
}

/// The functions of `fmi3Functions.h` this FMU does not offer (model exchange, scheduled
/// execution, other types, states, derivatives, clocks): present, as importers look up every
/// symbol, and failing with `fmi3Error`. On x86_64 System V a function that reads none of its
/// arguments can be called with any.
macro_rules! unsupported {
    ($($name:ident),* $(,)?) => {$(
        /// Not offered by this FMU: returns `fmi3Error`.
        ///
        /// # Safety
        /// None needed: the arguments are not read.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name() -> Status {
            ERROR
        }
    )*};
}

unsupported!(
    fmi3EnterEventMode,
    fmi3GetFloat32,
    fmi3GetInt8,
    fmi3GetUInt8,
    fmi3GetInt16,
    fmi3GetUInt16,
    fmi3GetInt32,
    fmi3GetUInt32,
    fmi3GetInt64,
    fmi3GetBoolean,
    fmi3GetBinary,
    fmi3GetClock,
    fmi3SetFloat32,
    fmi3SetInt8,
    fmi3SetUInt8,
    fmi3SetInt16,
    fmi3SetUInt16,
    fmi3SetInt32,
    fmi3SetUInt32,
    fmi3SetInt64,
    fmi3SetBoolean,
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

/// Model exchange and scheduled execution are not offered: no instance.
///
/// # Safety
/// None needed: the arguments are not read.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3InstantiateModelExchange() -> *mut c_void {
    std::ptr::null_mut()
}

/// See [`fmi3InstantiateModelExchange`].
///
/// # Safety
/// None needed: the arguments are not read.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3InstantiateScheduledExecution() -> *mut c_void {
    std::ptr::null_mut()
}
