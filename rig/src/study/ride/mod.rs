//! The ride figures of one run: per motion (lateral at the CG, yaw, roll) maximum, r.m.s.,
//! Sperling and EN 12299 (lateral), FFT and PSD maxima, octave bands, wavelet packet energies,
//! the amplitude distribution ([`metrics`]), and the plots of them ([`svg`]). `rig sim`
//! evaluates its runs here as it makes them, `rig report` its files, `rig study` its sweeps.

pub mod metrics;
pub mod svg;
pub mod verdict;

use std::path::Path;

use serde::Serialize;

use crate::recording::mcapfile::PlantSample;
use metrics::Distribution;

/// Seconds dropped at the start of every run (start-up transient and estimator warm-up).
pub const SETTLE_S: f64 = 3.0;
/// Sample rate of the plant records, Hz.
pub const FS: f64 = 1000.0;

/// Figures of one motion of one run.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Motion {
    /// `lateral` (m/s² at the CG), `yaw` or `roll` (rad/s²).
    pub motion: String,
    /// Unit of the accelerations.
    pub unit: String,
    /// max |a|.
    pub max_abs: f64,
    /// r.m.s.
    pub rms: f64,
    /// Sperling index (lateral only; 5 s rectangular windows, 0.5–40 Hz, NOTES §5).
    pub sperling: Option<f64>,
    /// Sperling's verbal class.
    pub sperling_class: Option<String>,
    /// EN 12299 lateral comfort N_y = 6·a_y,P95(W_d) (lateral only).
    pub en12299: Option<f64>,
    /// EN 12299 class of N_y.
    pub en12299_class: Option<String>,
    /// Largest FFT amplitude and its frequency (Hz).
    pub fft_max: [f64; 2],
    /// PSD maximum (units²/Hz) and its frequency (Hz), Welch.
    pub psd_max: [f64; 2],
    /// R.m.s. in the octave bands of [`metrics::OCTAVE_EDGES_HZ`] (0.25–0.5 … 16–32 Hz).
    pub octave_rms: Vec<f64>,
    /// Relative energy of the 8 wavelet packet bands (db4, 3 levels; band k spans k·62.5 Hz to (k+1)·62.5 Hz).
    pub wavelet_energy: Vec<f64>,
    /// max |x − x̂| / max |x| of the packet reconstruction.
    pub wavelet_reconstruction_error: f64,
    /// Amplitude distribution.
    pub distribution: Distribution,
}

/// One run.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Run {
    /// Controller (from the file's metadata, else the file stem).
    pub controller: String,
    /// The run's name in tables and plots: the controller and, for a perturbed gain, its
    /// perturbation (`hinf x1.3`, `nonfragile_hinf class #17`).
    pub label: String,
    /// The MCAP file.
    pub file: String,
    /// Track, seed, speed and duration from the metadata (empty if absent).
    pub track: String,
    /// Track seed.
    pub seed: String,
    /// Sensor-noise seed (`rig sim --noise-seed`; the track seed by default; empty in files
    /// written before schema 2).
    pub noise_seed: String,
    /// Speed, km/h.
    pub speed_kmh: String,
    /// Samples evaluated (after the settle time).
    pub samples: usize,
    /// Ticks the damper drivers spent in fail-safe (the plant's own flag: a driver that saw no
    /// valid command for its timeout).
    pub failsafe_ticks: usize,
    /// Cycles the daemon spent in fail-safe, its law off (`rig sim`'s metadata; 0 in files
    /// without it).
    pub daemon_failsafe_cycles: u64,
    /// Cycles a non-passive law was back in passive mode after a fault.
    pub daemon_degraded_cycles: u64,
    /// The faults behind those cycles, by name (`none`).
    pub daemon_causes: String,
    /// What the run came from (`rig sim`'s metadata; absent in files without it).
    #[serde(skip)]
    pub provenance: Option<crate::study::provenance::RunProvenance>,
    /// The running-stability verdict (`rig sim`'s metadata; absent in files without it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub verdict: Option<verdict::Verdict>,
    /// Motions.
    pub motions: Vec<Motion>,
}

fn motion(name: &str, unit: &str, x: &[f64]) -> Motion {
    let lateral = name == "lateral";
    let sperling = if lateral {
        plant_emulator::comfort::sperling(x, FS, plant_emulator::comfort::sperling_weight_lateral)
    } else {
        None
    };
    let en = if lateral { metrics::en12299_lateral(x, FS) } else { None };
    let fft = metrics::fft_max(x, FS);
    let spectrum = metrics::psd_hz(x, FS);
    let psd = metrics::psd_max(&spectrum);
    let (energy, err) = metrics::wavelet_packets(x, 3);
    Motion {
        motion: name.into(),
        unit: unit.into(),
        max_abs: plant_emulator::comfort::max_abs(x),
        rms: plant_emulator::comfort::rms(x),
        sperling,
        sperling_class: sperling.map(|w| plant_emulator::comfort::sperling_class(w).to_string()),
        en12299: en.map(|e| e.0),
        en12299_class: en.map(|e| e.1.to_string()),
        fft_max: [fft.0, fft.1],
        psd_max: [psd.0, psd.1],
        octave_rms: metrics::octave_rms(&spectrum),
        wavelet_energy: energy,
        wavelet_reconstruction_error: err,
        distribution: metrics::distribution(x),
    }
}

/// The three motions of a plant record (after the settle time).
pub fn motions(p: &[PlantSample]) -> Vec<Motion> {
    let lat: Vec<f64> = p.iter().map(|s| s.lateral_mps2).collect();
    let yaw: Vec<f64> = p.iter().map(|s| s.yaw_radps2).collect();
    let roll: Vec<f64> = p.iter().map(|s| s.roll_radps2).collect();
    vec![motion("lateral", "m/s^2", &lat), motion("yaw", "rad/s^2", &yaw), motion("roll", "rad/s^2", &roll)]
}

/// A run too short to evaluate: the settling time and ten seconds of ride are needed.
#[derive(Debug, thiserror::Error)]
#[error("{file}: shorter than 13 s ({samples} samples)")]
pub struct TooShort {
    /// The run's file.
    pub file: String,
    /// Its samples.
    pub samples: usize,
}

/// One run's figures and its samples after the settling time, from the run's `railrig.sim`
/// metadata and every tick's sample (what its MCAP file holds): `rig sim` evaluates its runs
/// from memory with it, without writing and reading back 60 000 samples a minute of run.
pub fn run_of(
    f: &Path,
    meta: &std::collections::BTreeMap<String, String>,
    mut samples: Vec<PlantSample>,
) -> Result<(Run, Vec<PlantSample>), TooShort> {
    let get = |k: &str| meta.get(k).cloned().unwrap_or_default();
    let skip = (SETTLE_S * FS) as usize;
    if samples.len() < skip + (10.0 * FS) as usize {
        return Err(TooShort { file: f.display().to_string(), samples: samples.len() });
    }
    // The run's own samples, the settle time dropped in place (no second copy of the run).
    samples.drain(..skip);
    let name = meta
        .get("controller")
        .cloned()
        .unwrap_or_else(|| f.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default());
    let label = meta.get("label").cloned().unwrap_or_else(|| name.clone());
    let run = Run {
        controller: name,
        label,
        file: f.display().to_string(),
        track: get("track"),
        seed: get("seed"),
        noise_seed: get("noise_seed"),
        speed_kmh: get("speed_kmh"),
        samples: samples.len(),
        failsafe_ticks: samples.iter().filter(|s| s.failsafe).count(),
        daemon_failsafe_cycles: get("daemon_failsafe_cycles").parse().unwrap_or(0),
        daemon_degraded_cycles: get("daemon_degraded_cycles").parse().unwrap_or(0),
        daemon_causes: meta.get("daemon_causes").cloned().unwrap_or_else(|| "none".into()),
        provenance: meta.get("provenance").and_then(|v| serde_json::from_str(v).ok()),
        verdict: meta.get("verdict").and_then(|v| serde_json::from_str(v).ok()),
        motions: motions(&samples),
    };
    Ok((run, samples))
}
