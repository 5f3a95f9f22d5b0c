//! `cargo bench -p plant-emulator --bench fmi`: what importing an FMU costs, side by side in one
//! run, medians of seven repetitions.
//!
//! 1. The importer's overhead per step: the Reference `StateSpace` FMU's `fmi3DoStep` called
//!    through [`fmu::Instance::do_step`] against the same function called directly through its
//!    symbol, on a second instance of the same library (the difference is the importer's).
//! 2. The vehicle, one tick: the native plant (step and sensor sample) against railrig's own
//!    vehicle FMU driven by [`FmuPlant`] in this process (inputs set, `doStep`, 29 outputs read,
//!    mapped) — the same model inside, so the difference is the FMI layer's.
//! 3. FMPy driving each FMU at the same 1 ms step for 10 s, every output recorded (timed in its
//!    own process, `.venv-test`, around `simulate_fmu`), beside this importer doing the same
//!    ([`fmu::trace::trace`]).
//!
//! Needs the Reference FMUs (`RAILRIG_FMU_REFERENCE`, else `../shared/fmu/reference`) and the
//! vehicle FMU's binary (`cargo build --release -p vehicle-fmu`); a part whose input is missing
//! says so and is skipped.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // benchmark code

use std::path::{Path, PathBuf};
use std::time::Instant;

use plant_emulator::boundary::{NativePlant, PlantModel};
use plant_emulator::fmu_export::{self as fx, ExportSpec};
use plant_emulator::fmu_map::{FmuMap, RunValues};
use plant_emulator::fmu_plant::FmuPlant;
use plant_emulator::track::TrackKind;
use plant_emulator::vehicle::ActuatorKind;
use plant_emulator::{LateralDampers, PlantConfig, Vehicle};

const REPEATS: usize = 7;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

fn reference() -> Option<PathBuf> {
    let p =
        std::env::var_os("RAILRIG_FMU_REFERENCE").map_or_else(|| root().join("../shared/fmu/reference"), PathBuf::from);
    p.join("fmi3/StateSpace.fmu").is_file().then_some(p)
}

type DoStep =
    unsafe extern "C" fn(*mut std::ffi::c_void, f64, f64, bool, *mut bool, *mut bool, *mut bool, *mut f64) -> i32;
type Instantiate = unsafe extern "C" fn(
    *const std::ffi::c_char,
    *const std::ffi::c_char,
    *const std::ffi::c_char,
    bool,
    bool,
    bool,
    bool,
    *const u32,
    usize,
    *mut std::ffi::c_void,
    *const std::ffi::c_void,
    *const std::ffi::c_void,
) -> *mut std::ffi::c_void;
type Enter = unsafe extern "C" fn(*mut std::ffi::c_void, bool, f64, f64, bool, f64) -> i32;
type Exit = unsafe extern "C" fn(*mut std::ffi::c_void) -> i32;

fn importer_overhead(reference: &Path) {
    const STEPS: u64 = 200_000;
    let fmu = fmu::Fmu::open(&reference.join("fmi3/StateSpace.fmu")).unwrap();
    let h = 1e-3;
    // Through the importer.
    let wrapped = median(
        (0..REPEATS)
            .map(|_| {
                let mut i = fmu.instantiate("bench").unwrap();
                i.initialize(0.0, None).unwrap();
                let t0 = Instant::now();
                for k in 0..STEPS {
                    i.do_step(k as f64 * h, h).unwrap();
                }
                t0.elapsed().as_secs_f64() / STEPS as f64
            })
            .collect(),
    );
    // Directly, on the same extracted library.
    let so = fmu.extracted_dir().join("binaries/x86_64-linux/StateSpace.so");
    // SAFETY: the Reference FMU's binary, already loaded once by the importer.
    let lib = unsafe { libloading::Library::new(&so) }.unwrap();
    // SAFETY: the FMI 3.0 signatures of these symbols.
    let (inst, enter, exit, step): (Instantiate, Enter, Exit, DoStep) = unsafe {
        (
            *lib.get(b"fmi3InstantiateCoSimulation\0").unwrap(),
            *lib.get(b"fmi3EnterInitializationMode\0").unwrap(),
            *lib.get(b"fmi3ExitInitializationMode\0").unwrap(),
            *lib.get(b"fmi3DoStep\0").unwrap(),
        )
    };
    let token = std::ffi::CString::new(fmu.description().token.clone()).unwrap();
    let res = std::ffi::CString::new(format!("{}/resources/", fmu.extracted_dir().display())).unwrap();
    let raw = median(
        (0..REPEATS)
            .map(|_| {
                // SAFETY: arguments per fmi3InstantiateCoSimulation; no callbacks.
                let c = unsafe {
                    inst(
                        c"raw".as_ptr(),
                        token.as_ptr(),
                        res.as_ptr(),
                        false,
                        false,
                        false,
                        false,
                        std::ptr::null(),
                        0,
                        std::ptr::null_mut(),
                        std::ptr::null(),
                        std::ptr::null(),
                    )
                };
                assert!(!c.is_null());
                // SAFETY: a live instance.
                unsafe {
                    assert_eq!(enter(c, false, 0.0, 0.0, false, 0.0), 0);
                    assert_eq!(exit(c), 0);
                }
                let (mut a, mut b, mut e, mut l) = (false, false, false, 0.0);
                let t0 = Instant::now();
                for k in 0..STEPS {
                    // SAFETY: as above.
                    let s = unsafe { step(c, k as f64 * h, h, true, &mut a, &mut b, &mut e, &mut l) };
                    assert_eq!(s, 0);
                }
                t0.elapsed().as_secs_f64() / STEPS as f64
                // (the instance is leaked: a benchmark process)
            })
            .collect(),
    );
    println!(
        "StateSpace doStep: through the importer {:.1} ns, direct {:.1} ns per step: importer overhead {:.1} ns (median of {REPEATS} x {STEPS} steps)",
        wrapped * 1e9,
        raw * 1e9,
        (wrapped - raw) * 1e9
    );
}

fn vehicle(library: &Path) -> Option<(PathBuf, PathBuf)> {
    let dir = std::env::temp_dir().join(format!("railrig-fmi-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let fmu = dir.join("v.fmu");
    let text = std::fs::read_to_string(root().join("plant-emulator/vehicles/default.toml")).unwrap();
    let v = Vehicle::from_toml_str(&text, "default.toml").unwrap();
    let spec = ExportSpec {
        actuator: ActuatorKind::MrDamper,
        speed_m_per_s: v.operation.speed_m_per_s,
        duration_s: 60.0,
        vehicle_toml: text,
    };
    fx::write_fmu(&spec, library, &fmu).ok()?;
    let map = dir.join("v.map.toml");
    std::fs::write(&map, fx::map_file(&spec, "v.fmu")).unwrap();
    Some((fmu, map))
}

fn vehicle_tick(fmu_path: &Path, map_path: &Path) {
    const TICKS: u64 = 10_000;
    let v = Vehicle::default_vehicle();
    let lateral = LateralDampers::of_vehicle(&v);
    let cfg = PlantConfig::new(v.clone(), TrackKind::parse("low").unwrap(), 1, 12.0, lateral);
    // Seconds per tick of a plant's sample, commands and step, median over fresh plants.
    let per_tick = |make: &dyn Fn() -> Box<dyn PlantModel>| {
        median(
            (0..REPEATS)
                .map(|_| {
                    let mut p = make();
                    let t0 = Instant::now();
                    for _ in 0..TICKS {
                        let _ = p.sample_sensors();
                        p.apply_commands([0.8, 0.8]);
                        p.step().unwrap();
                    }
                    t0.elapsed().as_secs_f64() / TICKS as f64
                })
                .collect(),
        )
    };
    let native = per_tick(&|| Box::new(NativePlant::new(cfg.clone())));
    let fmu = fmu::Fmu::open(fmu_path).unwrap();
    let map = FmuMap::load(map_path, fmu.description(), false, 1e-3).unwrap();
    let run = RunValues {
        speed_m_per_s: v.operation.speed_m_per_s,
        track: "low".into(),
        seed: 1,
        noise_seed: 1,
        duration_s: 12.0,
    };
    let imported = per_tick(&|| Box::new(FmuPlant::new(&fmu, map.clone(), &run, false).unwrap()));
    println!(
        "vehicle tick: native {:.2} us, FMU in process {:.2} us: FMI layer {:.2} us per tick, ratio {:.3} (median of {REPEATS} x {TICKS} ticks)",
        native * 1e6,
        imported * 1e6,
        (imported - native) * 1e6,
        imported / native
    );
}

fn fmpy_beside(name: &str, fmu_path: &Path) {
    let python = root().join(".venv-test/bin/python");
    if !python.is_file() {
        println!("FMPy: skipped (no .venv-test; scripts/test.sh makes it)");
        return;
    }
    let stop = 10.0;
    let script = format!(
        "import time, fmpy\nt=time.perf_counter()\nfmpy.simulate_fmu(r'{}', stop_time={stop}, output_interval=1e-3, fmi_type='CoSimulation')\nprint(time.perf_counter()-t)",
        fmu_path.display()
    );
    let fmpy = median(
        (0..3)
            .map(|_| {
                let out = std::process::Command::new(&python).args(["-c", &script]).output().unwrap();
                assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
                String::from_utf8_lossy(&out.stdout).trim().parse::<f64>().unwrap()
            })
            .collect(),
    );
    let fmu = fmu::Fmu::open(fmu_path).unwrap();
    let ours = median(
        (0..3)
            .map(|_| {
                let t0 = Instant::now();
                let t = fmu::trace::trace(&fmu, 0.0, stop, 1e-3).unwrap();
                assert_eq!(t.rows.len(), 10_001);
                t0.elapsed().as_secs_f64()
            })
            .collect(),
    );
    println!(
        "{name}, {stop} s at 1 ms, every output recorded at every step: FMPy {fmpy:.3} s, this importer {ours:.3} s: {:.1}x faster (each timed around its own simulation loop, median of 3)",
        fmpy / ours
    );
}

fn main() {
    match reference() {
        Some(r) => {
            importer_overhead(&r);
            fmpy_beside("StateSpace", &r.join("fmi3/StateSpace.fmu"));
        }
        None => println!("StateSpace: skipped (no Reference FMUs: set RAILRIG_FMU_REFERENCE)"),
    }
    let library = Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/release").join(fx::LIBRARY_FILE);
    match library.is_file().then(|| vehicle(&library)).flatten() {
        Some((fmu, map)) => {
            vehicle_tick(&fmu, &map);
            fmpy_beside("railrig vehicle", &fmu);
        }
        None => println!("vehicle FMU: skipped (cargo build --release -p vehicle-fmu)"),
    }
}
