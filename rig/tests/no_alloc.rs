//! The control loop allocates nothing once it runs: emulator (plant, sensor frames, codec, E2E),
//! in-process bus and daemon (receive, estimator, law, realisation, commands, supervision),
//! in lockstep on one thread, counted by a global allocator over 4 s of cycles after a 2 s
//! start, for every law and both actuators — and over the daemon's iceoryx2 publisher, exactly
//! the one allocation per cycle that iceoryx2 0.10 makes inside its loan (below). The
//! developers' guide asks this of the real-time path ("no allocation"), and a heap call per
//! cycle is also what would keep the loop from its speed target (docs/study.md).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use plant_emulator::vehicle::ActuatorKind;
use rig::daemon::config::ControllerChoice;
use rig::daemon::publish::{PublishCounts, StatePublisher, StateSink, StateSubscriber};
use rig::daemon::state::RigState;
use rig::study::sim::SimOptions;

/// Counts every allocation and reallocation while `COUNTING` is set.
struct Counting;

static COUNTING: AtomicBool = AtomicBool::new(false);
static CALLS: AtomicU64 = AtomicU64::new(0);

// SAFETY: every call is forwarded to the system allocator unchanged; the counter is an atomic.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            CALLS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: the caller's contract is the system allocator's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            CALLS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Starts counting at cycle `from`, stops at `to`; stores nothing (a sink that allocated would be
/// counted — `allocate` makes it do so, the test's control).
struct Window {
    from: u64,
    to: u64,
    seen: u64,
    allocate: bool,
    /// The daemon's own iceoryx2 publisher, fed every state inside the window too.
    inner: Option<StatePublisher>,
}

impl StateSink for Window {
    fn publish(&mut self, s: &RigState) {
        self.seen += 1;
        if self.allocate {
            std::hint::black_box(Box::new(s.cycle));
        }
        if s.cycle == self.from {
            CALLS.store(0, Ordering::Relaxed);
            COUNTING.store(true, Ordering::Relaxed);
        } else if s.cycle == self.to {
            COUNTING.store(false, Ordering::Relaxed);
        }
        if let Some(p) = &mut self.inner {
            p.publish(s);
        }
    }
    fn counts(&self) -> PublishCounts {
        PublishCounts { published: self.seen, ..Default::default() }
    }
}

/// Heap calls of the loop between cycles 2000 and 6000 of one lockstep run.
fn heap_calls(
    controller: ControllerChoice,
    actuator: ActuatorKind,
    integrator: Option<plant_emulator::Integrator>,
    allocate: bool,
    inner: Option<StatePublisher>,
) -> (u64, u64) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let config = root.join("rig/config/default.toml");
    let o = SimOptions {
        config: config.clone(),
        controllers: vec![controller],
        vehicle: None,
        speed_kmh: None,
        track: "low".into(),
        duration_s: 7.0,
        seed: 1,
        noise_seed: None,
        out: std::env::temp_dir(),
        perturbation: None,
        actuator,
        gains: None,
        body: plant_emulator::BodyModel::Full,
        integrator,
        jobs: 1,
        fmu: None,
    };
    let gain_dir = rig::study::sim::gain_dir_for(&config, actuator).unwrap();
    let cfg = rig::study::sim::run_config(&config, controller, actuator, &gain_dir).unwrap();
    let mut sink = Window { from: 2000, to: 6000, seen: 0, allocate, inner };
    let out = rig::study::sim::closed_loop_with(&cfg, cfg.law.clone(), o.plant().unwrap(), &mut sink, false).unwrap();
    assert!(!COUNTING.load(Ordering::Relaxed), "the run ended inside the window");
    assert!(sink.seen > 6000, "{} cycles published", sink.seen);
    if let Some(p) = &sink.inner {
        assert!(p.counts().published >= 7000, "{:?}", p.counts());
    }
    (CALLS.load(Ordering::Relaxed), out.counters.cycles)
}

#[test]
fn the_loop_allocates_nothing_per_cycle() {
    use ControllerChoice as C;
    let cases = [
        (C::Passive, ActuatorKind::MrDamper),
        (C::SkyhookOnOff, ActuatorKind::MrDamper),
        (C::SkyhookContinuous, ActuatorKind::MrDamper),
        (C::HybridSkyhookGroundhook, ActuatorKind::MrDamper),
        (C::Hinf, ActuatorKind::MrDamper),
        (C::NonfragileHinf, ActuatorKind::MrDamper),
        (C::Lq, ActuatorKind::MrDamper),
        (C::NonfragileHinf, ActuatorKind::Active),
        (C::SkyhookContinuous, ActuatorKind::Active),
    ];
    // The control: a sink that allocates once per cycle is seen doing so, once per cycle.
    let (calls, _) = heap_calls(C::Passive, ActuatorKind::MrDamper, None, true, None);
    println!("control (a sink that boxes each cycle): {calls} heap calls in cycles 2000..6000");
    assert_eq!(calls, 4000, "the counter sees one allocation per cycle of the control");
    let mut bad = Vec::new();
    // Every case on the default integrator; two on ETD2RK (`--integrator etd2`) too.
    let etd2 = Some(plant_emulator::Integrator::Etd2 { substeps: 1 });
    let runs = cases
        .iter()
        .map(|&(c, a)| (c, a, None))
        .chain([(C::NonfragileHinf, ActuatorKind::MrDamper, etd2), (C::NonfragileHinf, ActuatorKind::Active, etd2)]);
    for (c, a, i) in runs {
        let (calls, cycles) = heap_calls(c, a, i, false, None);
        let integrator = i.map_or("default".to_string(), |i| i.to_string());
        println!(
            "{:<26} {:<11} {integrator:<8} {calls} heap calls in cycles 2000..6000 (of {cycles})",
            rig::study::sim::controller_name(c),
            a.name()
        );
        if calls != 0 {
            bad.push(format!("{} ({}, {integrator}): {calls}", rig::study::sim::controller_name(c), a.name()));
        }
    }
    // The daemon's real sink: the iceoryx2 publisher, with a subscriber attached. iceoryx2 0.10
    // makes one heap allocation per loan (the `Rc` of the sample's shared state,
    // `SampleMutUninit::new` → `ChunkMutSharedState::new`; upstream eclipse-iceoryx/iceoryx2#101,
    // "with the Rc approach … we introduced heap usage", open): one malloc/free pair of one size
    // per cycle, inside the crate. Held to exactly that, so that any other allocation shows.
    let service = format!("railrig/test/no-alloc/{}", std::process::id());
    let publisher = StatePublisher::new(&service).unwrap();
    let _subscriber = StateSubscriber::new(&service, "no-alloc-test").unwrap();
    let (calls, _) = heap_calls(C::NonfragileHinf, ActuatorKind::MrDamper, None, false, Some(publisher));
    println!(
        "nonfragile_hinf over the iceoryx2 publisher, a subscriber attached: {calls} heap calls (iceoryx2's loan: 1 per cycle)"
    );
    if calls != 4000 {
        bad.push(format!("nonfragile_hinf (iceoryx2 publisher): {calls}, iceoryx2's own are 4000"));
    }
    assert!(bad.is_empty(), "heap calls in the running loop: {bad:?}");
}
