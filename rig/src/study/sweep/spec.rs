//! A study's specification (`rig study SPEC.toml`) and the runs it stands for: the product of
//! controllers × tracks × seeds × speeds × vehicle variants × gain-perturbation draws, in one
//! canonical order, so that a run's index names it on every machine and in every shard.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::daemon::config::ControllerChoice;
use crate::study::sim::{MAX_DURATION_S, MIN_DURATION_S, controller_name, is_hinf, parse_controller};

/// Most runs one study may stand for: far beyond what a cluster runs in a day at 30 s each, far
/// below what would make the run list itself a problem.
pub const MAX_RUNS: usize = 1_000_000;

/// Largest spec file: a study of [`MAX_RUNS`] is written as a product of short lists (the
/// example's 1400 runs take 1 KiB), so a larger file is not a spec. The parser of a 3 MiB TOML
/// spec of four 65 536-entry lists needed 150 MB before a single check could run.
pub const SPEC_MAX_BYTES: u64 = 1 << 20;

/// One vehicle variant: the default vehicle (or the spec's file) with its car body's mass and
/// moments of inertia scaled together, as a uniform payload would.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleVariant {
    /// Name in run IDs and tables (letters, digits, `-`, `_`).
    pub name: String,
    /// Car-body mass and inertia factor (1 = as designed).
    #[serde(default = "one")]
    pub body_mass_scale: f64,
}

fn one() -> f64 {
    1.0
}

/// The spec file as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudySpec {
    /// Daemon config the runs start from, relative to the spec file.
    #[serde(default = "default_config")]
    pub config: PathBuf,
    /// Vehicle file, relative to the spec file (default: the built-in vehicle).
    #[serde(default)]
    pub vehicle: Option<PathBuf>,
    /// `semi-active`, `active` or `ideal`.
    #[serde(default = "default_actuator")]
    pub actuator: String,
    /// Simulated seconds per run.
    pub duration_s: f64,
    /// Controller names (as `rig sim --controllers`).
    pub controllers: Vec<String>,
    /// Track kinds (as `rig sim --track`).
    pub tracks: Vec<String>,
    /// Track seeds.
    pub seeds: Vec<u64>,
    /// Sensor-noise seeds (`rig sim --noise-seed`), each run on every track seed (empty: the
    /// track seed's own noise, one run). Left out of the fingerprint when empty, so a spec
    /// without them is the same study as before they existed.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub noise_seeds: Vec<u64>,
    /// Speeds, km/h (empty: the vehicle file's).
    #[serde(default)]
    pub speeds_kmh: Vec<f64>,
    /// Vehicle variants (empty: the vehicle as designed, named `nominal`).
    #[serde(default)]
    pub vehicles: Vec<VehicleVariant>,
    /// Gain-perturbation draws per H∞ law from the nonfragile files' class (seeds 1..=N), beside
    /// the nominal gains (draw 0). Laws without gains run once.
    #[serde(default)]
    pub draws: u64,
    /// The plant's integrator (as `rig sim --integrator`; empty: the default, ETDRK4). Left
    /// out of the fingerprint when empty, so a spec without it is the same study as before.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub integrator: Option<String>,
    /// An FMI 2.0/3.0 co-simulation FMU that plays the vehicle, as `rig sim --plant fmu:`
    /// (relative to the spec file; with `fmu_map`). Each run's FMU is in a child process of its
    /// own, so an FMU that crashes or hangs fails that run only. Left out of the fingerprint's
    /// spec text when absent (the FMU's and the map's bytes are in it when present).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fmu: Option<PathBuf>,
    /// The map that ties `fmu` to the bus (docs/fmi.md), relative to the spec file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fmu_map: Option<PathBuf>,
}

fn default_config() -> PathBuf {
    PathBuf::from("rig/config/default.toml")
}

fn default_actuator() -> String {
    "semi-active".into()
}

/// One run of a study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunKey {
    /// Position in the canonical order.
    pub index: usize,
    /// Controller name.
    pub controller: String,
    /// Track kind.
    pub track: String,
    /// Track seed.
    pub seed: u64,
    /// Sensor-noise seed (None: the track seed's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_seed: Option<u64>,
    /// Speed, km/h (None: the vehicle file's).
    pub speed_kmh: Option<f64>,
    /// Vehicle variant name.
    pub vehicle: String,
    /// Car-body mass and inertia factor of the variant.
    pub body_mass_scale: f64,
    /// Gain-perturbation draw (0: nominal gains).
    pub draw: u64,
}

impl RunKey {
    /// A file-name-safe ID that says what the run is.
    pub fn id(&self) -> String {
        let speed = self.speed_kmh.map_or("vnom".to_string(), |v| format!("v{v}"));
        let track: String =
            self.track.chars().map(|c| if c.is_ascii_alphanumeric() || c == '.' { c } else { '_' }).collect();
        let noise = self.noise_seed.map_or(String::new(), |n| format!("n{n}"));
        format!(
            "{:06}-{}-{track}-s{}{noise}-{speed}-{}-d{}",
            self.index, self.controller, self.seed, self.vehicle, self.draw
        )
    }
}

/// A checked spec with its paths resolved and its runs listed.
#[derive(Debug, Clone)]
pub struct Study {
    /// The spec as read.
    pub spec: StudySpec,
    /// The config, resolved against the spec's folder.
    pub config: PathBuf,
    /// The vehicle file, resolved.
    pub vehicle: Option<PathBuf>,
    /// The actuator.
    pub actuator: plant_emulator::vehicle::ActuatorKind,
    /// Controllers, parsed.
    pub controllers: Vec<ControllerChoice>,
    /// Every run, in order.
    pub runs: Vec<RunKey>,
    /// FNV-1a 64 of the spec and of the bytes of the files it names (config, vehicle, the gain
    /// files the config points to): runs of another spec or other inputs are never mixed in.
    pub fingerprint: String,
    /// The plant's integrator (`None`: the default).
    pub integrator: Option<plant_emulator::Integrator>,
    /// The FMU that plays the vehicle and its map, resolved (`None`: the native model).
    pub fmu: Option<crate::study::sim::FmuChoice>,
}

/// Wall time a study's FMU may take for one step before its run fails as a hang.
pub const FMU_STEP_LIMIT: std::time::Duration = std::time::Duration::from_secs(10);

/// The largest FMU a study reads whole for its fingerprint.
const FMU_MAX_BYTES: u64 = 2 << 30;

/// `I/N`: the I-th (0-based) of N disjoint slices of the runs (run k is in slice k mod N).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This slice, 0 ≤ index < count.
    pub index: usize,
    /// Number of slices.
    pub count: usize,
}

impl Shard {
    /// Every run.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// True if run `k` is in this slice.
    pub fn holds(self, k: usize) -> bool {
        k % self.count == self.index
    }
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("--shard {s:?}: expected I/N with 0 <= I < N (e.g. 0/4)");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) =
            (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
        if count == 0 || index >= count || count > MAX_RUNS {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

/// FNV-1a 64 over byte strings, each length-prefixed so that boundaries count.
pub fn fnv1a64<'a>(parts: impl IntoIterator<Item = &'a [u8]>) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in parts {
        for b in (p.len() as u64).to_le_bytes().iter().chain(p) {
            h ^= u64::from(*b);
            h = h.wrapping_mul(0x0000_0100_0000_01B3);
        }
    }
    format!("fnv1a64:{h:016x}")
}

fn name_ok(s: &str) -> bool {
    !s.is_empty() && s.len() <= 40 && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
}

impl Study {
    /// Reads and checks a spec file; every error names the file and the field.
    pub fn load(path: &Path) -> anyhow::Result<Self> {
        let bad = |e: String| anyhow::Error::new(crate::cli::BadInput(format!("{}: {e}", path.display())));
        let text = fileio::read_text(path, SPEC_MAX_BYTES).map_err(|e| bad(e.to_string()))?;
        let spec: StudySpec = fileio::parse_toml(&text).map_err(bad)?;
        Self::new(spec, path.parent().unwrap_or(Path::new("."))).map_err(|e| bad(crate::cli::one_line(&e)))
    }

    /// Checks a spec; relative paths resolve against `dir`.
    pub fn new(spec: StudySpec, dir: &Path) -> anyhow::Result<Self> {
        Self::build(spec, dir, None)
    }

    /// A study saved by a run ([`Study::saved`]), with the fingerprint it had there: a merge
    /// step need not see the inputs the runs read.
    pub fn from_saved(spec: StudySpec, fingerprint: String) -> anyhow::Result<Self> {
        Self::build(spec, Path::new("/"), Some(fingerprint)).map_err(|e| crate::cli::BadInput::from_error(&e))
    }

    /// The spec with its paths made absolute, to be saved beside the runs.
    pub fn saved(&self) -> anyhow::Result<StudySpec> {
        let mut s = self.spec.clone();
        s.config = std::path::absolute(&self.config)?;
        s.vehicle = self.vehicle.as_ref().map(std::path::absolute).transpose()?;
        if let Some(f) = &self.fmu {
            s.fmu = Some(std::path::absolute(&f.fmu)?);
            s.fmu_map = Some(std::path::absolute(&f.map)?);
        }
        Ok(s)
    }

    fn build(spec: StudySpec, dir: &Path, fingerprint_given: Option<String>) -> anyhow::Result<Self> {
        let s = &spec;
        // First, before any list is parsed, sorted or multiplied: a hostile spec's size is
        // refused by its lengths alone.
        anyhow::ensure!(
            [
                s.controllers.len(),
                s.tracks.len(),
                s.seeds.len(),
                s.noise_seeds.len(),
                s.speeds_kmh.len(),
                s.vehicles.len()
            ]
            .iter()
            .all(|&n| n <= MAX_RUNS),
            "the spec stands for more than {MAX_RUNS} runs"
        );
        anyhow::ensure!(
            s.duration_s.is_finite() && (MIN_DURATION_S..=MAX_DURATION_S).contains(&s.duration_s),
            "duration_s must be in [{MIN_DURATION_S}, {MAX_DURATION_S}] s, got {}",
            s.duration_s
        );
        let actuator = plant_emulator::vehicle::ActuatorKind::parse(&s.actuator)
            .ok_or_else(|| anyhow::anyhow!("actuator {:?}: semi-active, active or ideal", s.actuator))?;
        anyhow::ensure!(!s.controllers.is_empty(), "controllers: name at least one");
        let controllers: Vec<ControllerChoice> =
            s.controllers.iter().map(|c| parse_controller(c)).collect::<Result<_, _>>().map_err(anyhow::Error::msg)?;
        anyhow::ensure!(!s.tracks.is_empty(), "tracks: name at least one");
        for t in &s.tracks {
            plant_emulator::track::TrackKind::parse(t).map_err(|e| anyhow::anyhow!("tracks: {e}"))?;
        }
        anyhow::ensure!(!s.seeds.is_empty(), "seeds: give at least one");
        // A list entry twice would run one case twice and count it as two samples of the
        // spread (or, for a law, leave an empty row behind): refused, never collapsed.
        let dup = |field: &str, d: Option<String>| match d {
            Some(d) => Err(anyhow::anyhow!("{field}: {d} is listed twice; each entry at most once")),
            None => Ok(()),
        };
        dup("controllers", first_duplicate(&s.controllers, String::clone))?;
        dup("tracks", first_duplicate(&s.tracks, String::clone))?;
        dup("seeds", first_duplicate(&s.seeds, |x| *x))?;
        dup("speeds_kmh", first_duplicate(&s.speeds_kmh, |x| x.to_bits()))?;
        let mut noises = s.noise_seeds.clone();
        noises.sort_unstable();
        anyhow::ensure!(noises.windows(2).all(|w| w[0] != w[1]), "noise_seeds: each at most once");
        for v in &s.speeds_kmh {
            crate::study::sim::check_speed_kmh(*v).map_err(|e| anyhow::anyhow!("speeds_kmh: {e}"))?;
        }
        for v in &s.vehicles {
            anyhow::ensure!(name_ok(&v.name), "vehicles: name {:?} must be 1-40 letters, digits, - or _", v.name);
            anyhow::ensure!(
                v.body_mass_scale.is_finite() && (0.5..=2.0).contains(&v.body_mass_scale),
                "vehicles.{}: body_mass_scale must be in [0.5, 2], got {}",
                v.name,
                v.body_mass_scale
            );
        }
        let mut names: Vec<&str> = s.vehicles.iter().map(|v| v.name.as_str()).collect();
        names.sort_unstable();
        anyhow::ensure!(names.windows(2).all(|w| w[0] != w[1]), "vehicles: names must differ");
        anyhow::ensure!(
            s.draws <= crate::study::sim::MAX_CLASS_DRAWS,
            "draws must be at most {}",
            crate::study::sim::MAX_CLASS_DRAWS
        );

        let integrator = s
            .integrator
            .as_deref()
            .map(plant_emulator::Integrator::parse)
            .transpose()
            .map_err(|e| anyhow::anyhow!("integrator: {e}"))?;
        let config = dir.join(&s.config);
        let vehicle = s.vehicle.as_ref().map(|v| dir.join(v));
        let fmu = match (&s.fmu, &s.fmu_map) {
            (None, None) => None,
            (Some(f), Some(m)) => {
                anyhow::ensure!(
                    s.vehicles.is_empty(),
                    "vehicles: the variants scale the native car body; an FMU plant has its own (list none with fmu)"
                );
                anyhow::ensure!(integrator.is_none(), "integrator: the native model's; an FMU plant integrates itself");
                Some(crate::study::sim::FmuChoice { fmu: dir.join(f), map: dir.join(m), isolate: Some(FMU_STEP_LIMIT) })
            }
            _ => anyhow::bail!("fmu and fmu_map: give both (the FMU and the map that ties it to the bus) or neither"),
        };
        let runs = list_runs(s, &controllers)?;
        let fingerprint = match fingerprint_given {
            Some(f) => f,
            None => {
                // Checked once here, before any run: a map that does not fit the FMU is the
                // spec's error (exit 2), not every run's failure.
                if let Some(f) = &fmu {
                    f.open(actuator.is_force_commanded(), &s.tracks[0])?;
                }
                fingerprint(s, &config, vehicle.as_deref(), actuator, fmu.as_ref())?
            }
        };
        Ok(Self { spec, config, vehicle, actuator, controllers, runs, fingerprint, integrator, fmu })
    }
}

/// The number of runs: the sum of the laws' runs times each list's length, `None` where it
/// does not fit a `usize`. The lists come from a file, so their product is never trusted: four
/// lists of 65 536 entries multiply to 2^64, which wraps to 0.
fn run_count(per_law: impl IntoIterator<Item = Option<usize>>, lists: [usize; 5]) -> Option<usize> {
    let laws = per_law.into_iter().try_fold(0usize, |sum, n| sum.checked_add(n?))?;
    lists.into_iter().try_fold(laws, usize::checked_mul)
}

/// The first entry of `list` that is there twice, shown (by `key`, in O(n log n): the lists
/// come from a file and may be long).
fn first_duplicate<T: std::fmt::Debug, K: Ord>(list: &[T], key: impl Fn(&T) -> K) -> Option<String> {
    let mut seen = std::collections::BTreeSet::new();
    list.iter().find(|x| !seen.insert(key(x))).map(|x| format!("{x:?}"))
}

fn list_runs(s: &StudySpec, controllers: &[ControllerChoice]) -> anyhow::Result<Vec<RunKey>> {
    let speeds: Vec<Option<f64>> =
        if s.speeds_kmh.is_empty() { vec![None] } else { s.speeds_kmh.iter().map(|v| Some(*v)).collect() };
    let vehicles = if s.vehicles.is_empty() {
        vec![VehicleVariant { name: "nominal".into(), body_mass_scale: 1.0 }]
    } else {
        s.vehicles.clone()
    };
    let draws = usize::try_from(s.draws).ok().and_then(|d| d.checked_add(1));
    let per_law = |c: ControllerChoice| if is_hinf(c) { draws } else { Some(1) };
    let noises: Vec<Option<u64>> =
        if s.noise_seeds.is_empty() { vec![None] } else { s.noise_seeds.iter().map(|n| Some(*n)).collect() };
    let total = run_count(
        controllers.iter().map(|c| per_law(*c)),
        [s.tracks.len(), s.seeds.len(), noises.len(), speeds.len(), vehicles.len()],
    )
    .filter(|&n| n <= MAX_RUNS)
    .ok_or_else(|| anyhow::anyhow!("the spec stands for more than {MAX_RUNS} runs"))?;
    let mut runs = Vec::with_capacity(total);
    for track in &s.tracks {
        for &speed_kmh in &speeds {
            for v in &vehicles {
                for &seed in &s.seeds {
                    for &noise_seed in &noises {
                        for &c in controllers {
                            for draw in 0..per_law(c).unwrap_or(1) as u64 {
                                runs.push(RunKey {
                                    index: runs.len(),
                                    controller: controller_name(c).into(),
                                    track: track.clone(),
                                    seed,
                                    noise_seed,
                                    speed_kmh,
                                    vehicle: v.name.clone(),
                                    body_mass_scale: v.body_mass_scale,
                                    draw,
                                });
                            }
                        }
                    }
                }
            }
        }
    }
    Ok(runs)
}

fn fingerprint(
    s: &StudySpec,
    config: &Path,
    vehicle: Option<&Path>,
    actuator: plant_emulator::vehicle::ActuatorKind,
    fmu: Option<&crate::study::sim::FmuChoice>,
) -> anyhow::Result<String> {
    let read =
        |p: &Path| fileio::read_bytes(p, fileio::TEXT_MAX_BYTES).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()));
    // The spec without its paths (the same study from another folder is the same study).
    let mut canonical = s.clone();
    canonical.config = PathBuf::new();
    canonical.vehicle = None;
    if canonical.fmu.is_some() {
        canonical.fmu = Some(PathBuf::new());
        canonical.fmu_map = Some(PathBuf::new());
    }
    let spec = serde_json::to_vec(&canonical)?;
    let mut parts: Vec<Vec<u8>> = vec![spec, read(config)?];
    if let Some(v) = vehicle {
        parts.push(read(v)?);
    }
    if let Some(f) = fmu {
        parts.push(fileio::read_bytes(&f.fmu, FMU_MAX_BYTES).map_err(|e| anyhow::anyhow!("{}: {e}", f.fmu.display()))?);
        parts.push(read(&f.map)?);
    }
    let gain_dir = crate::study::sim::gain_dir_for(config, actuator)?;
    let mut gain_files: Vec<PathBuf> = std::fs::read_dir(&gain_dir)
        .map_err(|e| anyhow::anyhow!("{}: {e}", gain_dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    gain_files.sort();
    for g in &gain_files {
        parts.push(read(g)?);
    }
    Ok(fnv1a64(parts.iter().map(Vec::as_slice)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> StudySpec {
        toml::from_str(
            r#"
            duration_s = 13
            controllers = ["passive", "hinf"]
            tracks = ["low", "high"]
            seeds = [1, 2]
            speeds_kmh = [250, 300]
            draws = 2
            [[vehicles]]
            name = "tare"
            [[vehicles]]
            name = "laden"
            body_mass_scale = 1.2
            "#,
        )
        .unwrap()
    }

    fn root() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
    }

    #[test]
    fn the_runs_are_the_product_in_one_order_with_draws_for_laws_with_gains() {
        let st = Study::new(spec(), &root()).unwrap();
        // (passive 1 + hinf 3) × 2 tracks × 2 seeds × 2 speeds × 2 vehicles.
        assert_eq!(st.runs.len(), 4 * 2 * 2 * 2 * 2);
        assert!(st.runs.iter().enumerate().all(|(k, r)| r.index == k));
        assert_eq!(st.runs[0].id(), "000000-passive-low-s1-v250-tare-d0");
        assert_eq!(st.runs[3].id(), "000003-hinf-low-s1-v250-tare-d2");
        assert_eq!(st.runs[4].id(), "000004-passive-low-s2-v250-tare-d0");
        let laden = st.runs.iter().find(|r| r.vehicle == "laden").unwrap();
        assert_eq!(laden.body_mass_scale, 1.2);
        let mut ids: Vec<String> = st.runs.iter().map(RunKey::id).collect();
        ids.sort();
        ids.dedup();
        assert_eq!(ids.len(), st.runs.len(), "IDs are unique");
    }

    #[test]
    fn a_run_count_that_would_wrap_is_none_not_zero() {
        // Four lists of 2^16 entries: 2^64 runs, which a usize product wraps to 0.
        assert_eq!(run_count([Some(1)], [65_536, 65_536, 65_536, 65_536, 1]), None);
        assert_eq!(run_count([Some(1), None], [1; 5]), None, "a law whose draws overflow");
        assert_eq!(run_count([Some(usize::MAX), Some(1)], [1; 5]), None);
        assert_eq!(run_count([Some(1), Some(3)], [2, 2, 1, 2, 2]), Some(64));
    }

    #[test]
    fn a_list_entry_twice_is_refused() {
        type Edit = fn(&mut StudySpec);
        let cases: [(&str, Edit); 4] = [
            ("seeds: 1 is listed twice", |s| s.seeds = vec![1, 1, 1]),
            ("controllers: \"passive\" is listed twice", |s| s.controllers.push("passive".into())),
            ("tracks: \"low\" is listed twice", |s| s.tracks.push("low".into())),
            ("speeds_kmh: 300.0 is listed twice", |s| s.speeds_kmh = vec![300.0, 250.0, 300.0]),
        ];
        for (what, edit) in cases {
            let mut s = spec();
            edit(&mut s);
            let e = Study::new(s, &root()).map(|_| ()).unwrap_err().to_string();
            assert!(e.contains(what), "{what}: {e}");
        }
    }

    #[test]
    fn speeds_below_walking_pace_are_refused() {
        for v in [1e-300, 0.5, 1000.5, f64::INFINITY] {
            let mut s = spec();
            s.speeds_kmh = vec![v];
            let e = Study::new(s, &root()).map(|_| ()).unwrap_err().to_string();
            assert!(e.contains("speeds_kmh") && e.contains("[1, 1000] km/h"), "{v}: {e}");
        }
    }

    #[test]
    fn shards_are_disjoint_and_cover_every_run() {
        let st = Study::new(spec(), &root()).unwrap();
        let n = 3;
        let mut seen = vec![0; st.runs.len()];
        for i in 0..n {
            let shard: Shard = format!("{i}/{n}").parse().unwrap();
            for r in st.runs.iter().filter(|r| shard.holds(r.index)) {
                seen[r.index] += 1;
            }
        }
        assert!(seen.iter().all(|&c| c == 1));
        for bad in ["3/3", "1/0", "x/2", "1", "-1/2"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }

    #[test]
    fn bad_specs_are_refused_with_the_field_named() {
        type Edit = fn(&mut StudySpec);
        let cases: [(&str, Edit); 8] = [
            ("duration_s", |s| s.duration_s = 5.0),
            ("integrator", |s| s.integrator = Some("euler".into())),
            ("controllers", |s| s.controllers = vec!["bogus".into()]),
            ("tracks", |s| s.tracks = vec!["gravel".into()]),
            ("speeds_kmh", |s| s.speeds_kmh = vec![f64::NAN]),
            ("body_mass_scale", |s| s.vehicles[0].body_mass_scale = 3.0),
            ("names must differ", |s| s.vehicles[1].name = "tare".into()),
            ("noise_seeds", |s| s.noise_seeds = vec![100, 102, 100]),
        ];
        for (what, edit) in cases {
            let mut s = spec();
            edit(&mut s);
            let e = Study::new(s, &root()).map(|_| ()).unwrap_err().to_string();
            assert!(e.contains(what) || e.contains("unknown controller") || e.contains("track"), "{what}: {e}");
        }
        let e = toml::from_str::<StudySpec>("duration_s = 20\ncontrollers=[]\ntracks=[]\nseeds=[]\nspeed = 3")
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown field `speed`"), "{e}");
    }

    #[test]
    fn the_fingerprint_follows_the_spec_and_its_inputs() {
        let a = Study::new(spec(), &root()).unwrap().fingerprint;
        assert_eq!(a, Study::new(spec(), &root()).unwrap().fingerprint);
        let mut s = spec();
        s.seeds.push(3);
        assert_ne!(a, Study::new(s, &root()).unwrap().fingerprint);
        // An empty noise_seeds is the study as written before the key existed; a set one is not.
        let mut s = spec();
        s.noise_seeds = vec![];
        assert_eq!(a, Study::new(s.clone(), &root()).unwrap().fingerprint);
        s.noise_seeds = vec![100];
        assert_ne!(a, Study::new(s, &root()).unwrap().fingerprint);
        // Likewise the integrator: absent is the default study, set is another one.
        let mut s = spec();
        s.integrator = Some("etd2".into());
        let st = Study::new(s, &root()).unwrap();
        assert_eq!(st.integrator, Some(plant_emulator::Integrator::Etd2 { substeps: 1 }));
        assert_ne!(a, st.fingerprint);
        assert_eq!(Study::new(spec(), &root()).unwrap().integrator, None);
    }

    #[test]
    fn noise_seeds_run_every_track_seed_once_each_under_its_name() {
        let mut s = spec();
        s.noise_seeds = vec![100, 102, 104];
        let st = Study::new(s, &root()).unwrap();
        assert_eq!(st.runs.len(), 3 * 4 * 2 * 2 * 2 * 2);
        assert_eq!(st.runs[0].id(), "000000-passive-low-s1n100-v250-tare-d0");
        assert_eq!(st.runs[4].id(), "000004-passive-low-s1n102-v250-tare-d0");
        assert_eq!(st.runs[12].id(), "000012-passive-low-s2n100-v250-tare-d0");
        assert!(st.runs.iter().all(|r| r.noise_seed.is_some()));
        // The key of a study without noise seeds reads back from a run file written before them.
        let plain = Study::new(spec(), &root()).unwrap();
        let old = serde_json::to_string(&plain.runs[5]).unwrap();
        assert!(!old.contains("noise_seed"), "{old}");
        assert_eq!(serde_json::from_str::<RunKey>(&old).unwrap(), plain.runs[5]);
    }
}
