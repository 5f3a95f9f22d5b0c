//! `rig sim` and `rig report`: the ride-comfort study.

/// The ride-comfort study in one command: emulator and controller in one process over the
/// in-process bus (the same encoded frames as on vcan), lockstep, one run per controller on
/// the same track seed; an MCAP per run, a report (Markdown, SVG, JSON), and the table.
///
/// Example: rig sim --duration 120 --track high --controllers passive,nonfragile_hinf
#[derive(Debug, clap::Args)]
pub struct SimArgs {
    /// Controllers, comma-separated.
    #[arg(long, default_value = "passive,skyhook_on_off,skyhook_continuous,hinf,nonfragile_hinf", value_delimiter = ',', value_parser = crate::study::sim::parse_controller)]
    pub controllers: Vec<crate::daemon::config::ControllerChoice>,
    /// Speed, km/h (default: the vehicle file's, 300).
    #[arg(long)]
    pub speed: Option<f64>,
    /// Track: low, high (German low/high interference), straight, step:AMP_M@AT_M,
    /// bump:AMP_M,LEN_M@AT_M, sine:AMP_M,WAVELENGTH_M.
    #[arg(long, default_value = "low")]
    pub track: String,
    /// Simulated seconds per run.
    #[arg(long, default_value_t = 60.0)]
    pub duration: f64,
    /// Track seed (the same for every run).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Sensor-noise seed (default: the track seed): the same track and laws under another
    /// noise realisation, to see how much of a difference between laws is the noise's.
    #[arg(long)]
    pub noise_seed: Option<u64>,
    /// Gain perturbation of the H-inf laws: a number d for K(1 + d), or class:N for N runs per
    /// law with dK = H F E, F drawn in the unit ball (seeds 1..N; the nonfragile files'
    /// class), reported as fractions broken and improvement kept (fragility.md, report.json).
    #[arg(long)]
    pub perturb: Option<String>,
    /// Daemon config the runs start from (relative to the working directory): the config's own
    /// law runs with its gain files and every run with its vehicle, as `rig run --config` would;
    /// the other H-inf laws take their files from the folder of its control.gains_yaw.
    #[arg(long, default_value = "rig/config/default.toml")]
    pub config: std::path::PathBuf,
    /// Vehicle file (default: the config's control.vehicle).
    #[arg(long)]
    pub vehicle: Option<std::path::PathBuf>,
    /// Output folder: one MCAP per run, report.md, report.json, SVGs.
    #[arg(long, default_value = "sim-out")]
    pub out: std::path::PathBuf,
    /// Lateral actuator: semi-active (MR dampers), active (force actuators beside the passive
    /// dampers, with the vehicle file's lag and limits) or ideal (force as commanded).
    #[arg(long, default_value = "semi-active", value_parser = parse_actuator)]
    pub actuator: plant_emulator::vehicle::ActuatorKind,
    /// Gain-file folder (default: the config's for semi-active, its sibling `active` for
    /// force actuators).
    #[arg(long)]
    pub gains: Option<std::path::PathBuf>,
    /// Plant: full (the 17-DOF vehicle), design-models (the paper's yaw and lateral/roll
    /// models driven by the bogie motion of the 17-DOF vehicle on the same track; needs a force
    /// actuator), or fmu:PATH (an FMI 2.0/3.0 co-simulation FMU, with --fmu-map; docs/fmi.md).
    #[arg(long, default_value = "full", value_parser = parse_plant_arg)]
    pub plant: PlantArg,
    /// With --plant fmu:PATH: the map that ties the FMU to the bus.
    #[arg(long, value_name = "MAP.toml")]
    pub fmu_map: Option<std::path::PathBuf>,
    /// With --plant fmu:PATH: run the FMU in this process instead of one child process per
    /// run (faster; but a crash or a hang in the FMU's code then ends the whole command).
    #[arg(long)]
    pub fmu_in_process: bool,
    /// With --plant fmu:PATH in child processes: a tick whose FMU step takes longer than this
    /// (wall time, s) is a hang; that run ends there, the others go on.
    #[arg(long, default_value_t = 10.0)]
    pub fmu_step_limit_s: f64,
    /// Also run the paper's Table 1 conditions: passive against conventional H-inf yaw +
    /// nonfragile lateral in four settings (ideal force on the design models, ideal and
    /// active on the 17-DOF vehicle, MR damper), the paper's values beside ours.
    #[arg(long)]
    pub paper_conditions: bool,
    /// Runs at a time (default: one per core). The figures are the same for any value.
    #[arg(long, default_value_t = 0, hide_default_value = true)]
    pub jobs: usize,
    /// The plant's integrator: exponential[:N] (the default, ETDRK4, N steps per millisecond; 2
    /// with Bingham dampers), etd2[:N] (second order, about twice as fast, 0.7 % off where
    /// exponential is 0.05 %: docs/plant.md) or rk4[:N] (the reference, rk4:32).
    #[arg(long, value_parser = parse_integrator)]
    pub integrator: Option<plant_emulator::Integrator>,
}

fn parse_integrator(s: &str) -> Result<plant_emulator::Integrator, String> {
    plant_emulator::Integrator::parse(s)
}

/// `rig sim`.
pub fn sim(a: SimArgs) -> anyhow::Result<()> {
    let SimArgs {
        controllers,
        speed,
        track,
        duration,
        seed,
        noise_seed,
        perturb,
        config,
        vehicle,
        out,
        actuator,
        gains,
        plant,
        fmu_map,
        fmu_in_process,
        fmu_step_limit_s,
        paper_conditions,
        jobs,
        integrator,
    } = a;
    let (body, fmu) = plant_choice(plant, fmu_map, fmu_in_process, fmu_step_limit_s)?;
    let perturbation = perturb.as_deref().map(crate::study::sim::parse_perturbation).transpose()?;
    let o = crate::study::sim::SimOptions {
        config: config.clone(),
        controllers,
        vehicle,
        speed_kmh: speed,
        track,
        duration_s: duration,
        seed,
        noise_seed,
        out: out.clone(),
        perturbation,
        actuator,
        gains: gains.clone(),
        body,
        jobs,
        integrator,
        fmu,
    };
    o.validate().map_err(|e| crate::cli::BadInput::from_error(&e))?;
    let t_all = std::time::Instant::now();
    let (mut runs, sim_s) = simulate_with_progress(&o)?;
    // What the wall time went on: the main runs, then each experiment's own runs.
    let mut spent = vec![format!("{} runs of {} s simulated in {sim_s:.2} s wall", runs.len(), o.duration_s)];
    for r in &runs {
        anyhow::ensure!(
            r.emulator.commands_rejected == 0,
            "{}: {}",
            crate::study::sim::controller_name(r.controller),
            r.emulator
        );
    }
    let gain_dir = match gains {
        Some(g) => g,
        None => crate::study::sim::gain_dir_for(&config, actuator)?,
    };
    let delta = match perturbation {
        Some(crate::study::sim::Perturbation::Scale(d)) => d,
        _ => 0.2,
    };
    // The runs' figures were computed from memory on their threads: the same as `rig report`
    // gives from the MCAP files (test `report_json_layout_is_pinned`).
    // The samples are handed over, not copied: `runs` keeps only what is printed below.
    let evaluated = runs.iter_mut().map(|r| (r.evaluated.0.clone(), std::mem::take(&mut r.evaluated.1))).collect();
    let mut loaded = crate::study::report::build_from(evaluated, &gain_dir, delta)?;
    experiments(&o, perturbation, paper_conditions, &mut loaded, &mut spent)?;
    crate::study::report::write(&loaded, &out, &rerun_command())?;
    println!("{}", crate::study::report::table(&loaded.report));
    if let Some(t) = &loaded.report.paper_conditions {
        println!("\nPaper conditions (Table 1):\n\n{}", crate::study::paper::table(t));
    }
    if let Some(f) = &loaded.report.fragility {
        println!("\nFragility in the closed loop:\n\n{}", crate::study::fragility::table(f));
    }
    if spent.len() > 1 {
        spent.push(format!("{:.2} s wall in all", t_all.elapsed().as_secs_f64()));
    }
    println!(
        "{}; report: {}, figures: {}",
        spent.join("; "),
        out.join("report.md").display(),
        out.join("report.json").display()
    );
    verdicts(&runs)
}

/// The experiments beside the runs (`--perturb class:N`, `--paper-conditions`), into the report,
/// each one's runs and wall time added to `spent`.
fn experiments(
    o: &crate::study::sim::SimOptions,
    perturbation: Option<crate::study::sim::Perturbation>,
    paper_conditions: bool,
    loaded: &mut crate::study::report::Loaded,
    spent: &mut Vec<String>,
) -> anyhow::Result<()> {
    if let Some(crate::study::sim::Perturbation::ClassDraws(n)) = perturbation {
        let bar = indicatif::ProgressBar::new(0);
        bar.set_style(
            indicatif::ProgressStyle::with_template("fragility, {pos}/{len} runs [{bar:40}] eta {eta}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        let t = std::time::Instant::now();
        let study = crate::study::fragility::run(o, n, |done, total| {
            bar.set_length(total);
            bar.set_position(done);
        })?;
        bar.finish_and_clear();
        spent.push(format!("fragility {} runs in {:.2} s", bar.length().unwrap_or(0), t.elapsed().as_secs_f64()));
        loaded.report.fragility = Some(study);
    }
    if paper_conditions {
        let t = std::time::Instant::now();
        let table = crate::study::paper::run(o)?;
        spent.push(format!(
            "paper conditions {} runs in {:.2} s",
            crate::study::paper::RUNS,
            t.elapsed().as_secs_f64()
        ));
        loaded.report.paper_conditions = Some(table);
    }
    Ok(())
}

/// `--plant` and `--fmu-map` together: the native model's body, or the FMU and its map (in a
/// child process with the step limit, unless in process).
fn plant_choice(
    plant: PlantArg,
    fmu_map: Option<std::path::PathBuf>,
    fmu_in_process: bool,
    fmu_step_limit_s: f64,
) -> anyhow::Result<(plant_emulator::BodyModel, Option<crate::study::sim::FmuChoice>)> {
    match (plant, fmu_map) {
        (PlantArg::Native(b), None) => Ok((b, None)),
        (PlantArg::Fmu(fmu), Some(map)) => {
            if !(fmu_step_limit_s.is_finite() && (1e-3..=3600.0).contains(&fmu_step_limit_s)) {
                return Err(crate::cli::BadInput(format!(
                    "--fmu-step-limit-s {fmu_step_limit_s}: must be in [0.001, 3600] s"
                ))
                .into());
            }
            let isolate = (!fmu_in_process).then(|| std::time::Duration::from_secs_f64(fmu_step_limit_s));
            Ok((plant_emulator::BodyModel::Full, Some(crate::study::sim::FmuChoice { fmu, map, isolate })))
        }
        (PlantArg::Fmu(_), None) => {
            Err(crate::cli::BadInput("--plant fmu:PATH needs --fmu-map MAP.toml (docs/fmi.md)".into()).into())
        }
        (PlantArg::Native(_), Some(_)) => Err(crate::cli::BadInput("--fmu-map is for --plant fmu:PATH".into()).into()),
    }
}

/// Every run of `o` with a progress bar on standard error; the runs and their wall time, s.
fn simulate_with_progress(o: &crate::study::sim::SimOptions) -> anyhow::Result<(Vec<crate::study::sim::SimRun>, f64)> {
    let ticks = (o.duration_s * 1000.0) as u64;
    let bar = indicatif::ProgressBar::new(ticks * o.controllers.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{msg:<20} [{bar:40}] {percent:>3}% {elapsed_precise} eta {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    // Each run reports its own cycle from its thread; the bar shows their sum.
    let done: Vec<std::sync::atomic::AtomicU64> = o.controllers.iter().map(|_| Default::default()).collect();
    bar.set_message(format!("{} runs", o.controllers.len()));
    let t0 = std::time::Instant::now();
    let runs = crate::study::sim::run(o, |run, cycle| {
        done[run].store(cycle.min(ticks), std::sync::atomic::Ordering::Relaxed);
        bar.set_position(done.iter().map(|d| d.load(std::sync::atomic::Ordering::Relaxed)).sum());
    })?;
    bar.finish_and_clear();
    let sim_s = t0.elapsed().as_secs_f64();
    Ok((runs, sim_s))
}

/// The runs' verdicts after the table: unstable running by EN 14363 (exit 3), railrig's
/// flange-contact warning (printed, exit unchanged), then a controller that went fail-safe (its
/// rows are not the law's figures).
fn verdicts(runs: &[crate::study::sim::SimRun]) -> anyhow::Result<()> {
    let mut unstable = Vec::new();
    for r in runs {
        let name = &r.evaluated.0.controller;
        if r.stability.unstable() || r.stability.flange_warning() {
            println!("{name}:");
            for line in r.stability.to_string().lines() {
                println!("  {line}");
            }
        }
        if r.stability.unstable() {
            unstable.push(name.as_str());
        }
    }
    if !unstable.is_empty() {
        return Err(UnstableRunning(unstable.join(", ")).into());
    }
    let failsafe: Vec<String> = runs
        .iter()
        .filter(|r| r.evaluated.0.daemon_failsafe_cycles > 0)
        .map(|r| {
            format!(
                "{}{}",
                crate::study::sim::controller_name(r.controller),
                crate::study::report::failsafe_mark(&r.evaluated.0)
            )
        })
        .collect();
    if !failsafe.is_empty() {
        return Err(ControllerFailSafe(failsafe.join(", ")).into());
    }
    Ok(())
}

/// `rig sim`: runs in which the daemon went fail-safe, so that their figures are the passive
/// car's and not their law's (a gain file that trips the force guard, a fault).
#[derive(Debug, thiserror::Error)]
#[error("the controller went fail-safe in {0}: those rows are not the law's figures (report written)")]
pub struct ControllerFailSafe(pub String);

/// Ride-comfort report of `rig sim` runs: per run and motion maxima, r.m.s., Sperling,
/// EN 12299, spectra, wavelet packets, distribution; changes against passive; poles and
/// zeros with and without gain perturbation.
///
/// Example: rig report sim-out/*.mcap --out sim-out
#[derive(Debug, clap::Args)]
pub struct ReportArgs {
    /// Runs (MCAP files written by rig sim).
    #[arg(required = true)]
    pub files: Vec<std::path::PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "report")]
    pub out: std::path::PathBuf,
    /// Gain scale of the perturbed pole/zero tables: K(1 + delta).
    #[arg(long, default_value_t = 0.2)]
    pub delta: f64,
    /// Folder of the gain files the runs used (relative to the working directory).
    #[arg(long, default_value = "gains/default")]
    pub gains: std::path::PathBuf,
}

/// `rig report`.
pub fn report(a: ReportArgs) -> anyhow::Result<()> {
    let ReportArgs { files, out, delta, gains } = a;
    let loaded = crate::study::report::build(&files, &gains, delta)?;
    crate::study::report::write(&loaded, &out, &rerun_command())?;
    println!("{}", crate::study::report::table(&loaded.report));
    println!("report: {}", out.join("report.md").display());
    Ok(())
}

/// `rig sim`: runs whose vehicle ran unstably by EN 14363 (or whose motion became non-finite).
#[derive(Debug, thiserror::Error)]
#[error("unstable running in the runs of {0} (report written; see the running-stability lines above)")]
pub struct UnstableRunning(pub String);

/// `rig sim --plant`: the native model's body, or an FMU.
#[derive(Debug, Clone, PartialEq)]
pub enum PlantArg {
    /// The native vehicle model.
    Native(plant_emulator::BodyModel),
    /// An FMU file.
    Fmu(std::path::PathBuf),
}

fn parse_plant_arg(s: &str) -> Result<PlantArg, String> {
    match s.strip_prefix("fmu:") {
        Some("") => Err("fmu:PATH needs the FMU's path".into()),
        Some(path) => Ok(PlantArg::Fmu(path.into())),
        None => parse_plant(s).map(PlantArg::Native).map_err(|e| format!("{e}, or fmu:PATH")),
    }
}

fn parse_plant(s: &str) -> Result<plant_emulator::BodyModel, String> {
    match s {
        "full" | "17-dof" => Ok(plant_emulator::BodyModel::Full),
        "design-models" | "design_models" => Ok(plant_emulator::BodyModel::DesignModels),
        _ => Err(format!("unknown plant {s:?} (full or design-models)")),
    }
}

fn parse_actuator(s: &str) -> Result<plant_emulator::vehicle::ActuatorKind, String> {
    plant_emulator::vehicle::ActuatorKind::parse(s)
        .ok_or_else(|| format!("unknown actuator {s:?} (semi-active, active or ideal)"))
}

/// The command that reproduces this report, for its header.
fn rerun_command() -> String {
    format!("cargo run --release -p rig -- {}", std::env::args().skip(1).collect::<Vec<_>>().join(" "))
}

/// Run a sweep: controllers × tracks × seeds × speeds × vehicle variants × gain draws.
///
/// One JSON file per run in OUT/runs (runs already there are skipped: a stopped study goes on
/// where it stopped), then OUT/study.md, study.json and study_sperling.svg. `--shard I/N` runs
/// the I-th of N disjoint slices (for a cluster's array job); `rig study merge DIR...` combines
/// the slices into the aggregate an unsharded study writes.
///
/// Example: rig study deploy/study/example.toml --out study-out --jobs 2
#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct StudyArgs {
    /// `merge`, or none: run the spec.
    #[command(subcommand)]
    pub command: Option<StudyCommand>,
    /// The study's spec (TOML; see docs/study.md).
    #[arg(required = true)]
    pub spec: Option<std::path::PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "study-out")]
    pub out: std::path::PathBuf,
    /// Runs at a time (default: one per core). The figures do not depend on it.
    #[arg(long, default_value_t = 0, hide_default_value = true)]
    pub jobs: usize,
    /// Only the I-th (0-based) of N disjoint slices of the runs, e.g. 0/4.
    #[arg(long)]
    pub shard: Option<crate::study::sweep::spec::Shard>,
}

/// `rig study merge`.
#[derive(Debug, clap::Subcommand)]
pub enum StudyCommand {
    /// Combine the output folders of a study's shards into one aggregate.
    ///
    /// Example: rig study merge shard-0 shard-1 shard-2 --out study-out
    Merge {
        /// The shards' output folders.
        #[arg(required = true)]
        dirs: Vec<std::path::PathBuf>,
        /// Where the merged study goes.
        #[arg(long, default_value = "study-out")]
        out: std::path::PathBuf,
    },
}

/// `rig study`.
pub fn study(a: StudyArgs) -> anyhow::Result<()> {
    let StudyArgs { command, spec, out, jobs, shard } = a;
    if let Some(StudyCommand::Merge { dirs, out }) = command {
        let (agg, md) = crate::study::sweep::merge(&dirs, &out)?;
        print!("{md}");
        println!("merged {} runs from {} folders into {}", agg.runs, dirs.len(), out.display());
        return Ok(());
    }
    let spec = spec.ok_or_else(|| anyhow::anyhow!("rig study: name the spec file"))?;
    let shard = shard.unwrap_or(crate::study::sweep::spec::Shard::ALL);
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template("runs [{bar:40}] {pos}/{len} {elapsed_precise} eta {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let t0 = std::time::Instant::now();
    let o = crate::study::sweep::run(&spec, &out, shard, jobs, |done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })?;
    bar.finish_and_clear();
    let wall_s = t0.elapsed().as_secs_f64();
    if let Some((_, md)) = &o.aggregate {
        print!("{md}");
    }
    let e = o.executed;
    for (file, why) in &e.rerun {
        eprintln!("rig: warning: {}: {why}; not taken, run again", file.display());
    }
    println!(
        "{} runs in the study; {} in this {}: {} done before (skipped), {} run now in {wall_s:.1} s wall{}",
        o.total,
        e.in_shard,
        if shard == crate::study::sweep::spec::Shard::ALL {
            "invocation".to_string()
        } else {
            format!("shard {}/{}", shard.index, shard.count)
        },
        e.skipped,
        e.ran,
        match &o.aggregate {
            Some(_) => format!("; report in {}", out.join("study.md").display()),
            None if !e.failed.is_empty() => format!("; {} failed, no report", e.failed.len()),
            None => "; merge the shards with `rig study merge`".into(),
        }
    );
    if !e.failed.is_empty() {
        let first: Vec<String> = e.failed.iter().take(5).map(|(id, why)| format!("{id} ({why})")).collect();
        return Err(RunsFailed(format!(
            "{} of {} runs failed: {}{}",
            e.failed.len(),
            e.ran,
            first.join(", "),
            if e.failed.len() > 5 { ", …" } else { "" }
        ))
        .into());
    }
    Ok(())
}

/// `rig study`: runs that failed (their errors in OUT/runs/ID.failed); the others are done, and
/// a `rig study` again runs only the failed ones.
#[derive(Debug, thiserror::Error)]
#[error("{0}; every error is in runs/ID.failed, and `rig study` again runs only those")]
pub struct RunsFailed(pub String);
