//! The report's figures against hand computations and known properties, and the JSON layout
//! pinned by a golden file (`UPDATE_GOLDEN=1` rewrites it after a deliberate change).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use std::f64::consts::PI;

use rig::recording::mcapfile::PlantSample;
use rig::study::ride::metrics;

fn sine(a: f64, f: f64, n: usize) -> Vec<f64> {
    (0..n).map(|k| a * (2.0 * PI * f * k as f64 / 1000.0).sin()).collect()
}

#[test]
fn sperling_of_a_pure_sinusoid_matches_the_hand_computation() {
    // 0.3 m/s² at 2 Hz (on a spectral line of the 5 s window): one line, W = 3.57 (A³/f F(f))^0.1
    // with the lateral F(f) = 0.8 f² below 5.4 Hz.
    for (a, f) in [(0.3, 2.0), (0.1, 8.0), (0.05, 30.0)] {
        let w = plant_emulator::comfort::sperling(
            &sine(a, f, 20_000),
            1000.0,
            plant_emulator::comfort::sperling_weight_lateral,
        )
        .unwrap();
        let big_f = if f < 5.4 {
            0.8 * f * f
        } else if f < 26.0 {
            650.0 / (f * f)
        } else {
            1.0
        };
        let hand = 3.57 * (a * a * a / f * big_f).powf(0.1);
        println!("Sperling of {a} m/s^2 at {f} Hz: {w:.6} (hand {hand:.6})");
        assert!((w - hand).abs() < 1e-6 * hand, "{w} vs {hand}");
    }
}

#[test]
fn psd_of_white_noise_is_flat_at_two_sigma_squared_over_fs() {
    let mut s = 0x1234_5678_9abc_def1u64;
    let mut uniform = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        ((s >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    let sigma = 0.5;
    let x: Vec<f64> =
        (0..600_000).map(|_| sigma * (-2.0 * uniform().ln()).sqrt() * (2.0 * PI * uniform()).cos()).collect();
    let psd = metrics::psd_hz(&x, 1000.0);
    let band: Vec<f64> = psd.iter().filter(|(f, _)| (1.0..400.0).contains(f)).map(|(_, v)| *v).collect();
    let mean = band.iter().sum::<f64>() / band.len() as f64;
    let want = 2.0 * sigma * sigma / 1000.0;
    println!("white noise PSD: mean {mean:.4e} (m/s^2)^2/Hz over 1-400 Hz, expected {want:.4e}");
    assert!((mean / want - 1.0).abs() < 0.02);
    // And the PSD of a sine peaks at its frequency.
    let (_, f) = metrics::psd_max(&metrics::psd_hz(&sine(0.2, 1.5, 60_000), 1000.0));
    assert!((f - 1.5).abs() < 0.13, "{f}");
}

#[test]
fn wavelet_packets_reconstruct_to_machine_precision_and_sort_by_frequency() {
    let mut x = sine(0.3, 30.0, 8192);
    for (k, v) in sine(0.2, 200.0, 8192).iter().enumerate() {
        x[k] += v + 1e-3 * ((k * 7919) % 113) as f64;
    }
    let (e, err) = metrics::wavelet_packets(&x, 3);
    println!("wavelet packets: energies {e:.4?}, reconstruction error {err:.2e}");
    assert!(err < 1e-12, "{err}");
    assert!((e.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    // 30 Hz in band 0 (0–62.5 Hz), 200 Hz in band 3 (187.5–250 Hz).
    let order: Vec<usize> = {
        let mut i: Vec<usize> = (0..8).collect();
        i.sort_by(|a, b| e[*b].total_cmp(&e[*a]));
        i
    };
    assert_eq!(&order[..2], &[0, 3]);
}

#[test]
fn en12299_weighting_and_index() {
    // ISO 2631-1 / EN 12299 Wd: 1.011 at 1 Hz, 0.890 at 2 Hz, 0.512 at 4 Hz, 0.258 at 8 Hz.
    for (f, w) in [(1.0, 1.011), (2.0, 0.890), (4.0, 0.512), (8.0, 0.258), (16.0, 0.125)] {
        let g = metrics::wd_gain(f);
        assert!((g / w - 1.0).abs() < 0.03, "Wd({f}) = {g}, table {w}");
    }
    // A 1 Hz sine of 0.1 m/s² amplitude: a_P95 = 0.1/√2 · |Wd(1)|, N_y = 6 a_P95.
    let (n, class) = metrics::en12299_lateral(&sine(0.1, 1.0, 60_000), 1000.0).unwrap();
    let hand = 6.0 * 0.1 / 2f64.sqrt() * metrics::wd_gain(1.0);
    assert!((n / hand - 1.0).abs() < 1e-3, "{n} vs {hand}");
    assert_eq!(class, "very comfortable");
}

#[test]
fn distribution_and_changes_on_synthetic_data() {
    let x = sine(1.0, 1.0, 100_000);
    let d = metrics::distribution(&x);
    // A sine: mean 0, std 1/√2, skewness 0, kurtosis 1.5.
    assert!(d.mean.abs() < 1e-9 && (d.std - 0.5f64.sqrt()).abs() < 1e-6);
    assert!(d.skewness.abs() < 1e-6 && (d.kurtosis - 1.5).abs() < 1e-4);
    assert!(d.jarque_bera > 1000.0, "far from normal");
    assert_eq!(d.counts.iter().sum::<u64>(), 100_000);

    let run = |name: &str, scale: f64| rig::study::ride::Run {
        controller: name.into(),
        label: name.into(),
        file: String::new(),
        track: String::new(),
        seed: String::new(),
        noise_seed: String::new(),
        speed_kmh: String::new(),
        samples: 20_000,
        failsafe_ticks: 0,
        daemon_failsafe_cycles: 0,
        daemon_degraded_cycles: 0,
        daemon_causes: "none".into(),
        provenance: None,
        verdict: None,
        motions: rig::study::ride::motions(
            &(0..20_000)
                .map(|k| {
                    let t = k as f64 / 1000.0;
                    PlantSample {
                        lateral_mps2: scale * (2.0 * PI * t).sin(),
                        yaw_radps2: 0.1 * (2.0 * PI * 3.0 * t).sin(),
                        roll_radps2: scale * scale * 0.2 * (2.0 * PI * 2.0 * t).sin(),
                        ..Default::default()
                    }
                })
                .collect::<Vec<_>>(),
        ),
    };
    let runs = vec![run("passive", 1.0), run("hinf", 0.5)];
    let c = rig::study::report::changes(&runs);
    assert_eq!(c.len(), 3);
    assert!((c[0].max_pct + 50.0).abs() < 1e-6 && (c[0].rms_pct + 50.0).abs() < 1e-6, "{:?}", c[0]);
    assert!(c[1].rms_pct.abs() < 1e-9, "yaw unchanged");
    assert!((c[2].rms_pct + 75.0).abs() < 1e-6, "roll scaled by 0.25");
    // Sperling scales as A^0.3: 0.5^0.3 − 1.
    assert!((c[0].sperling_pct.unwrap() - (0.5f64.powf(0.3) - 1.0) * 100.0).abs() < 1e-6);
}

/// The JSON layout: every key with its type, arrays by their first element.
fn shape(v: &serde_json::Value) -> serde_json::Value {
    use serde_json::Value as V;
    match v {
        V::Null => V::String("null".into()),
        V::Bool(_) => V::String("bool".into()),
        V::Number(_) => V::String("number".into()),
        V::String(_) => V::String("string".into()),
        V::Array(a) => V::Array(a.first().map(shape).into_iter().collect()),
        V::Object(o) => V::Object(o.iter().map(|(k, v)| (k.clone(), shape(v))).collect()),
    }
}

/// `rig sim`'s options for a test study of the default config and gains on the MR dampers.
fn sim_options(
    controllers: Vec<rig::daemon::config::ControllerChoice>,
    track: &str,
    duration_s: f64,
    seed: u64,
    out: std::path::PathBuf,
) -> rig::study::sim::SimOptions {
    rig::study::sim::SimOptions {
        config: std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/default.toml"),
        controllers,
        vehicle: None,
        speed_kmh: None,
        track: track.into(),
        duration_s,
        seed,
        noise_seed: None,
        out,
        perturbation: None,
        actuator: plant_emulator::vehicle::ActuatorKind::MrDamper,
        gains: None,
        body: plant_emulator::BodyModel::Full,
        integrator: None,
        jobs: 0,
        fmu: None,
    }
}

#[test]
fn report_json_layout_is_pinned() {
    let dir = std::env::temp_dir().join(format!("railrig-report-{}", std::process::id()));
    let o = sim_options(
        vec![rig::daemon::config::ControllerChoice::Passive, rig::daemon::config::ControllerChoice::NonfragileHinf],
        "low",
        15.0,
        4,
        dir.clone(),
    );
    let runs = rig::study::sim::run(&o, |_, _| {}).unwrap();
    let files: Vec<_> = runs.iter().map(|r| r.mcap.clone()).collect();
    let gain_dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../gains/default");
    let loaded = rig::study::report::build(&files, &gain_dir, 0.2).unwrap();
    // `rig sim` evaluates its runs from memory: the same report, bit for bit, as from the files.
    let from_memory =
        rig::study::report::build_from(runs.iter().map(|r| r.evaluated.clone()).collect(), &gain_dir, 0.2);
    let from_memory = from_memory.unwrap();
    assert!(from_memory.report == loaded.report, "the report from memory differs from the files'");
    assert!(from_memory.series == loaded.series);
    assert_eq!(loaded.report.runs.len(), 2);
    assert!(loaded.report.runs.iter().all(|r| r.samples == 12_000), "15 s less the 3 s settle");
    rig::study::report::write(&loaded, &dir, "test").unwrap();
    // report.html: every figure of report.md inlined, no external asset, no script.
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    let images = md.matches("![").count();
    let figures = html.matches("<figure data-figure=").count();
    assert!(images >= 7 && figures == images, "{figures} figures inlined for {images} images");
    assert_eq!(html.matches("<svg").count(), figures);
    for external in ["<img", "<script", "<link", "src=\"", "href=\"http"] {
        assert!(!html.contains(external), "report.html holds {external}");
    }
    assert!(html.contains("<table>") && html.contains("<td>nonfragile_hinf</td>"));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(json["schema"], rig::study::report::SCHEMA);
    let got = serde_json::to_string_pretty(&shape(&json)).unwrap() + "\n";
    let golden = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/report_schema.json");
    if std::env::var_os("UPDATE_GOLDEN").is_some() {
        std::fs::write(&golden, &got).unwrap();
    }
    let want = std::fs::read_to_string(&golden).expect("golden file; run with UPDATE_GOLDEN=1 once");
    assert_eq!(got, want, "report.json layout changed: bump SCHEMA and regenerate the golden file");
    for f in
        ["report.md", "lateral_time.svg", "lateral_psd.svg", "lateral_hist.svg", "poles_yaw.svg", "poles_lateral.svg"]
    {
        assert!(dir.join(f).exists(), "{f}");
    }
    assert_eq!(loaded.report.poles_zeros.len(), 8);
    // Every file's loop is stable at its own K; the nonfragile ones also at K(1.2). The regular
    // lateral design at ρ = 1e-5 is not (largest Re +0.093 at K(1.2), docs/gains.md): the
    // report's table has to say so, and says every other row's largest real part.
    let stable = |p: &rig::study::report::PoleZero| p.poles.iter().all(|z| z[0] < 0.0);
    for p in &loaded.report.poles_zeros {
        assert!(p.delta != 0.0 || stable(p), "{} unstable at its own K", p.gain_file);
        assert!(!p.gain_file.starts_with("nonfragile") || stable(p), "{} unstable at δ {}", p.gain_file, p.delta);
        let row = md
            .lines()
            .find(|l| l.starts_with(&format!("| {} | {} |", p.gain_file, p.delta)))
            .unwrap_or_else(|| panic!("no pole row for {} δ {}", p.gain_file, p.delta));
        assert_eq!(row.contains("(unstable)"), !stable(p), "{row}");
    }
    assert!(md.contains("| hinf_lateral.toml | 0.2 | **+"), "the fragile regular lateral design at K(1.2)");
}

/// `rig sim --jobs`: the runs on one thread and on one thread each write the same MCAP content
/// (every plant sample and every state bit for bit, but for the wall-clock fields: latency,
/// compute time and the monotonic stamps), in the controllers' order.
#[test]
fn sim_runs_are_the_same_whatever_the_jobs() {
    let base = std::env::temp_dir().join(format!("railrig-jobs-{}", std::process::id()));
    let controllers = vec![
        rig::daemon::config::ControllerChoice::Passive,
        rig::daemon::config::ControllerChoice::SkyhookContinuous,
        rig::daemon::config::ControllerChoice::NonfragileHinf,
    ];
    let run = |jobs: usize| {
        let o = rig::study::sim::SimOptions {
            jobs,
            ..sim_options(
                controllers.clone(),
                "high",
                rig::study::sim::MIN_DURATION_S,
                7,
                base.join(format!("jobs-{jobs}")),
            )
        };
        let calls = std::sync::atomic::AtomicU64::new(0);
        let runs = rig::study::sim::run(&o, |_, _| {
            calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        })
        .unwrap();
        // Progress every 1000 cycles of every run (13 s: cycles 1000 … 13000).
        assert!(calls.into_inner() >= 3 * 12, "progress not reported from every run");
        runs.iter()
            .map(|r| {
                let c = rig::recording::mcapfile::read(&r.mcap).unwrap();
                assert!(c.truncated.is_none());
                let plant: Vec<String> = c.plant.iter().map(|p| format!("{p:?}")).collect();
                let states: Vec<String> = c
                    .states
                    .iter()
                    .map(|(t, s)| {
                        let s = rig::daemon::state::RigState {
                            latency_ns: 0,
                            compute_ns: 0,
                            t_sensor_ns: 0,
                            t_command_ns: 0,
                            ..*s
                        };
                        format!("{t} {s:?}")
                    })
                    .collect();
                (r.controller, plant, states, c.metadata)
            })
            .collect::<Vec<_>>()
    };
    let (one, three) = (run(1), run(3));
    assert_eq!(one.iter().map(|r| r.0).collect::<Vec<_>>(), controllers);
    for (a, b) in one.iter().zip(&three) {
        assert!(a.1.len() >= 13_000 && a.2.len() >= 12_000, "{:?}: {} samples, {} states", a.0, a.1.len(), a.2.len());
        assert!(a.1 == b.1, "{:?}: the plant samples differ between --jobs 1 and --jobs 3", a.0);
        if let Some((x, y)) = a.2.iter().zip(&b.2).find(|(x, y)| x != y) {
            panic!("{:?}: the states differ between --jobs 1 and --jobs 3:\n{x}\n{y}", a.0);
        }
        assert_eq!(a.2.len(), b.2.len());
        assert_eq!(a.3, b.3, "{:?}: metadata", a.0);
    }
    // And the runs differ from each other (the comparison above is not of empty loops).
    assert!(one[0].1 != one[2].1);
    let _ = std::fs::remove_dir_all(&base);
}

/// `rig sim --noise-seed`: the same track under other sensor noise. The passive run (which
/// reads no sensor) is unchanged to the bit, the closed loop is not, and the report names the
/// noise seed.
#[test]
fn noise_seed_moves_the_closed_loop_alone() {
    let base = std::env::temp_dir().join(format!("railrig-noise-{}", std::process::id()));
    let run = |noise_seed: Option<u64>| {
        let o = rig::study::sim::SimOptions {
            noise_seed,
            ..sim_options(
                vec![
                    rig::daemon::config::ControllerChoice::Passive,
                    rig::daemon::config::ControllerChoice::NonfragileHinf,
                ],
                "low",
                rig::study::sim::MIN_DURATION_S,
                3,
                base.join(format!("{noise_seed:?}")),
            )
        };
        assert_eq!(o.plant().unwrap().sensor_seed, noise_seed);
        let runs = rig::study::sim::run(&o, |_, _| {}).unwrap();
        let files: Vec<_> = runs.iter().map(|r| r.mcap.clone()).collect();
        let gain_dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../gains/default");
        let loaded = rig::study::report::build(&files, &gain_dir, 0.2).unwrap();
        rig::study::report::write(&loaded, &o.out, "test").unwrap();
        let md = std::fs::read_to_string(o.out.join("report.md")).unwrap();
        let plant: Vec<Vec<_>> = files
            .iter()
            .map(|f| rig::recording::mcapfile::read(f).unwrap().plant.into_iter().map(|(_, p)| p).collect())
            .collect();
        (plant, loaded.report.runs, md)
    };
    let (plant_a, runs_a, md_a) = run(None);
    let (plant_b, runs_b, md_b) = run(Some(100));
    assert_eq!(runs_a[0].noise_seed, "3");
    assert_eq!(runs_b[1].noise_seed, "100");
    assert!(!md_a.contains("sensor noise seed") && md_b.contains("seed 3 (sensor noise seed 100)"));
    assert!(plant_a[0] == plant_b[0], "the passive run reads no sensor, yet it changed");
    let moved = plant_a[1].iter().zip(&plant_b[1]).filter(|(a, b)| a != b).count();
    assert!(moved > plant_a[1].len() / 2, "the closed loop moved in only {moved} samples");
    let _ = std::fs::remove_dir_all(&base);
}

/// The octave-band r.m.s. of two sines: each in its band at A/√2, next to nothing elsewhere, and
/// the bands' squares adding up to the variance (Parseval).
#[test]
fn octave_bands_hold_each_sine_in_its_band() {
    let x: Vec<f64> = (0..60_000)
        .map(|k| {
            let t = k as f64 / 1000.0;
            0.3 * (2.0 * PI * 3.0 * t).sin() + 0.1 * (2.0 * PI * 0.7 * t).sin()
        })
        .collect();
    let bands = metrics::octave_rms(&metrics::psd_hz(&x, 1000.0));
    assert_eq!(bands.len(), metrics::OCTAVE_EDGES_HZ.len() - 1);
    let (b07, b3) = (bands[1], bands[3]); // 0.5–1 Hz and 2–4 Hz
    assert!((b3 / (0.3 / 2f64.sqrt()) - 1.0).abs() < 0.02, "2–4 Hz band {b3}");
    assert!((b07 / (0.1 / 2f64.sqrt()) - 1.0).abs() < 0.03, "0.5–1 Hz band {b07}");
    let var = x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64;
    // Elsewhere only the Welch window's leakage (its main lobe is ±0.24 Hz wide at 8192 points):
    // under 0.1 % of the power in any other band.
    for (k, b) in bands.iter().enumerate().filter(|(k, _)| *k != 1 && *k != 3) {
        assert!(b * b < 1e-3 * var, "band {k} holds {b}");
    }
    let sum: f64 = bands.iter().map(|b| b * b).sum();
    assert!((sum / var - 1.0).abs() < 0.02, "bands {sum} against the variance {var}");
}

/// `--integrator etd2` with Bingham MR dampers is refused before a run starts, with the reason
/// and what to use; with the default (Bouc–Wen) vehicle it is taken.
#[test]
fn etd2_with_bingham_dampers_is_refused_in_one_line() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let text = std::fs::read_to_string(root.join("plant-emulator/vehicles/default.toml")).unwrap();
    let text = text.replace("model = \"bouc_wen\"", "model = \"bingham\"");
    let path = std::env::temp_dir().join(format!("railrig-bingham-{}.toml", std::process::id()));
    std::fs::write(&path, text).unwrap();
    let mut o = sim_options(vec![rig::daemon::config::ControllerChoice::Passive], "low", 15.0, 1, std::env::temp_dir());
    o.integrator = Some(plant_emulator::Integrator::Etd2 { substeps: 1 });
    assert!(o.plant().is_ok(), "etd2 with the default vehicle");
    o.vehicle = Some(path.clone());
    let e = o.plant().unwrap_err().to_string();
    o.integrator = Some(plant_emulator::Integrator::Exponential { substeps: 2 });
    let bingham_default = o.plant();
    std::fs::remove_file(&path).unwrap();
    assert!(e.contains("etd2:1") && e.contains("Bingham") && e.contains("exponential:2"), "{e}");
    assert!(!e.contains('\n'), "one line: {e}");
    assert!(bingham_default.is_ok(), "exponential:2 with Bingham dampers");
}
