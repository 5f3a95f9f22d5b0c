//! `gains`: design and check the railrig controllers' gain files. Thin wiring over the library.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use gains::commands::{self, ClassSize, ClassWeighting, DesignRequest};
use gains::params::Setting;
use gains::{ControllerKind, Subsystem, SynthesisSettings, Weights};

/// Design robust (nonfragile) H-infinity gains from the paper's LMIs, certified and verified.
#[derive(Parser)]
#[command(
    version,
    about,
    after_help = "Examples:
  gains design --vehicle plant-emulator/vehicles/default.toml --kind nonfragile --subsystem yaw --out yaw.toml
  gains check gains/default/nonfragile_yaw.toml --vehicle plant-emulator/vehicles/default.toml
  gains fragility gains/default/hinf_lateral.toml --samples 2000
  gains regenerate"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Which options apply to which design; any other combination is refused with exit 2
/// (`gains/tests/options.rs` walks every option with every kind).
const DESIGN_OPTIONS_BY_KIND: &str = "Options by kind:
  both kinds:        --rho --backoff --max-typical-force --x-typ --setting --comfort --lpv-rho-high
  --kind nonfragile: --h | --h-radius | --h-relative [--reference-backoff] | --class-file, and --e
  with --comfort:    --objective h2, --design-speed-kmh, --raw-accel-weight
  with --objective h2: --h2-descent, --body-velocity-scale
  --recipe:          the checked-in set's design of --kind, --subsystem and --setting (`gains
                     regenerate`'s recipe); refuses every design option above. The defaults
                     without it are the paper's unweighted design, not the checked-in set's.";

#[derive(Subcommand)]
enum Command {
    /// Design one controller and write its gain file.
    #[command(allow_negative_numbers = true, after_help = DESIGN_OPTIONS_BY_KIND)]
    Design {
        /// Vehicle file.
        #[arg(long)]
        vehicle: PathBuf,
        /// Law: hinf or nonfragile.
        #[arg(long, value_parser = parse_kind)]
        kind: ControllerKind,
        /// Subsystem: yaw or lateral.
        #[arg(long, value_parser = parse_subsystem)]
        subsystem: Subsystem,
        /// Weight on the control force in z, (m/s^2) per N.
        #[arg(long, default_value_t = Weights::default().rho)]
        rho: f64,
        /// Fraction by which gamma is backed off before stage two, in [0, 100]: gamma = (1 + back-off) gamma_min.
        #[arg(long, default_value_t = SynthesisSettings::default().backoff)]
        backoff: f64,
        /// What stage two minimises at that gamma: gain_bound (the smallest gain) or h2 (the
        /// nominal loop's H2 norm, one Lyapunov matrix with the H-inf certificate: a mixed
        /// H2/H-inf design; needs --comfort).
        #[arg(long, default_value = "gain_bound", value_parser = parse_objective)]
        objective: gains::SecondStage,
        /// After the h2 stage, move the gain on towards lower H2 norm, every step certified at
        /// the same gamma (over the class) by the LMI with the gain fixed: segment (towards the
        /// LQ gain, to the last certified point) or gradient (the segment, then gradient steps).
        /// docs/gains.md, "The H2 descent".
        #[arg(long, value_parser = parse_descent)]
        h2_descent: Option<gains::H2Descent>,
        /// After the h2 stage (and descent), scale the body-velocity gain by this factor in
        /// (0, 1], moving along the segment to the last point certified at the same gamma (over
        /// the class) by the LMI with the gain fixed: an MR damper driven hard transmits the
        /// bogie's motion above 4 Hz, which the design model does not hold. docs/gains.md,
        /// "The body-velocity derating".
        #[arg(long, default_value_t = 1.0)]
        body_velocity_scale: f64,
        /// Refuse a gain whose force at the typical state amplitudes, |K diag(x_typ)|, exceeds this (N).
        #[arg(long, default_value_t = SynthesisSettings::default().max_typical_force_n)]
        max_typical_force: f64,
        /// Nonfragile class: H = h newtons (default: 0.2 x the reference regular design's stability radius).
        #[arg(long, conflicts_with_all = ["h_radius", "class_file", "h_relative"])]
        h: Option<f64>,
        /// Nonfragile class: H = this multiple (> 0) of the stability radius, in E's norm, of the
        /// reference regular design (same rho and x_typ, default back-off 0.01).
        #[arg(long, conflicts_with_all = ["class_file", "h_relative"])]
        h_radius: Option<f64>,
        /// Nonfragile class of relative gain errors: each entry of the reference regular design's
        /// gain (same model, rho and second stage, back-off --reference-backoff) off by up to
        /// this fraction of itself, jointly in the ellipsoid |F| <= 1 (docs/gains.md, "A relative class").
        #[arg(long, conflicts_with = "class_file")]
        h_relative: Option<f64>,
        /// Back-off of the reference regular design of --h-relative (default: --backoff).
        #[arg(long, requires = "h_relative")]
        reference_backoff: Option<f64>,
        /// Nonfragile class from a TOML file: H = [[...]] (N) and optionally E = [[...]].
        #[arg(long)]
        class_file: Option<PathBuf>,
        /// Nonfragile class: its E unless the class file gives one: typical (diag(1/x_typ), the
        /// default) or identity.
        #[arg(long, value_parser = parse_weighting)]
        e: Option<ClassWeighting>,
        /// Typical state amplitudes, comma-separated in model order (default: the vehicle file's
        /// [design] section, else built in).
        #[arg(long, value_delimiter = ',')]
        x_typ: Option<Vec<f64>>,
        /// Actuator setting: semi-active (the model keeps the MR damper's minimum-current damping)
        /// or active (the model keeps the passive damper, u is a force in addition: the paper's).
        #[arg(long, default_value = "semi-active", value_parser = parse_setting)]
        setting: Setting,
        /// Comfort-weighted design: weight the acceleration by wd (EN 12299 W_d) or sperling
        /// (Sperling's B(f)) and shape the track-side velocity for --design-speed-kmh
        /// (docs/gains.md). Default: none (the paper's unweighted models).
        #[arg(long, value_parser = parse_comfort)]
        comfort: Option<gains::weighting::ComfortWeighting>,
        /// Scheduled (LPV) dissipativity-aware design: the force weight of the second vertex,
        /// above --rho; the law moves between the two gains so that its demand stays
        /// dissipative (docs/gains.md).
        #[arg(long)]
        lpv_rho_high: Option<f64>,
        /// Run speed the track shaping of a comfort-weighted design is fitted at, km/h.
        /// Default: the vehicle file's operation.speed_m_per_s, as `gains regenerate` uses.
        #[arg(long, requires = "comfort")]
        design_speed_kmh: Option<f64>,
        /// Mixed criterion: add the unweighted acceleration, times this weight, as a third
        /// performance output beside the comfort-weighted one (0: none; docs/gains.md).
        #[arg(long, default_value_t = 0.0, requires = "comfort")]
        raw_accel_weight: f64,
        /// Design exactly as the checked-in set of --setting is designed (`gains regenerate`'s
        /// recipe for this kind and subsystem: its rho, class, back-off, second stage, descent and
        /// comfort shaping at the vehicle's run speed); the design options above are refused with it.
        #[arg(long, conflicts_with_all = ["rho", "backoff", "objective", "h2_descent", "body_velocity_scale",
            "h", "h_radius", "h_relative", "reference_backoff", "class_file", "e", "x_typ", "comfort",
            "lpv_rho_high", "design_speed_kmh", "raw_accel_weight", "max_typical_force"])]
        recipe: bool,
        /// Output gain file.
        #[arg(long)]
        out: PathBuf,
    },
    /// Re-verify a gain file and print gamma, verified norm, poles, zeros, stability radius, fragility.
    Check {
        /// Gain file.
        file: PathBuf,
        /// Vehicle file whose fingerprint the gain file must carry.
        #[arg(long)]
        vehicle: Option<PathBuf>,
        /// Fragility samples.
        #[arg(long, default_value_t = 500)]
        samples: usize,
        /// Random seed of the fragility samples.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Fragility class size h in newtons (default: the file's class, or 0.2 x its stability radius).
        #[arg(long)]
        h: Option<f64>,
        /// Draw the fragility class (H and E) of another gain file of the same model: a regular
        /// file in its nonfragile sibling's class shows what the certificate buys.
        #[arg(long)]
        class_of: Option<PathBuf>,
    },
    /// Fragility tables: sampled and worst-case gain perturbation, gain-scaling sweep.
    Fragility {
        /// Gain file.
        file: PathBuf,
        /// Samples of F.
        #[arg(long, default_value_t = 2000)]
        samples: usize,
        /// Random seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Class size h in newtons (default: the file's class, or 0.2 x its stability radius).
        #[arg(long)]
        h: Option<f64>,
    },
    /// Regenerate the checked-in gain files for the default vehicle.
    Regenerate {
        /// Vehicle file.
        #[arg(long, default_value = "plant-emulator/vehicles/default.toml")]
        vehicle: PathBuf,
        /// Actuator setting: semi-active (gains/default) or active (gains/active).
        #[arg(long, default_value = "semi-active", value_parser = parse_setting)]
        setting: Setting,
        /// Output folder (default: gains/default for semi-active, gains/active for active).
        #[arg(long)]
        out_dir: Option<PathBuf>,
    },
}

fn parse_kind(s: &str) -> Result<ControllerKind, String> {
    ControllerKind::parse(s).ok_or_else(|| format!("unknown kind {s:?} (hinf or nonfragile)"))
}

fn parse_descent(s: &str) -> Result<gains::H2Descent, String> {
    gains::H2Descent::parse(s).ok_or_else(|| format!("unknown H2 descent {s:?} (off, segment or gradient)"))
}

fn parse_objective(s: &str) -> Result<gains::SecondStage, String> {
    gains::SecondStage::parse(s).ok_or_else(|| format!("unknown objective {s:?} (gain_bound or h2)"))
}

fn parse_weighting(s: &str) -> Result<ClassWeighting, String> {
    match s {
        "typical" => Ok(ClassWeighting::Typical),
        "identity" => Ok(ClassWeighting::Identity),
        _ => Err(format!("unknown weighting {s:?} (typical or identity)")),
    }
}

fn parse_comfort(s: &str) -> Result<gains::weighting::ComfortWeighting, String> {
    gains::weighting::ComfortWeighting::parse(s)
        .ok_or_else(|| format!("unknown comfort weighting {s:?} (wd or sperling)"))
}

fn parse_setting(s: &str) -> Result<Setting, String> {
    Setting::parse(s).ok_or_else(|| format!("unknown setting {s:?} (semi-active or active)"))
}

fn parse_subsystem(s: &str) -> Result<Subsystem, String> {
    Subsystem::parse(s).ok_or_else(|| format!("unknown subsystem {s:?} (yaw or lateral)"))
}

/// An option or a combination of options refused before any work: exit 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
struct Usage(String);

fn main() -> ExitCode {
    pin_blas_core();
    match run(Cli::parse()) {
        Ok(text) => {
            print!("{text}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("gains: error: {}", fileio::one_line(e.as_ref()));
            // Options refused before any design ran (a combination the design cannot take
            // included), and gain files refused: 2, as clap's own refusals and as `rig run
            // --check` refusing the same file.
            let bad_settings =
                matches!(e.downcast_ref::<gains::DesignError>(), Some(gains::DesignError::BadSettings(_)));
            if e.is::<Usage>() || e.is::<gains::GainFileError>() || bad_settings {
                ExitCode::from(2)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

/// Designs are reproducible only on one OpenBLAS kernel set (`gains::lmi::blas_core`), and
/// OpenBLAS chooses it from `OPENBLAS_CORETYPE` when it loads, before `main`: without the
/// variable the binary runs itself again with it set, where the CPU runs that kernel set
/// (AVX2 and FMA). A value the user set is kept.
fn pin_blas_core() {
    #[cfg(target_arch = "x86_64")]
    if std::env::var_os("OPENBLAS_CORETYPE").is_none()
        && std::arch::is_x86_feature_detected!("avx2")
        && std::arch::is_x86_feature_detected!("fma")
    {
        use std::os::unix::process::CommandExt;
        let mut args = std::env::args_os();
        let arg0 = args.next();
        if let Ok(exe) = std::env::current_exe() {
            let mut cmd = std::process::Command::new(exe);
            if let Some(a) = arg0 {
                cmd.arg0(a);
            }
            let err = cmd.args(args).env("OPENBLAS_CORETYPE", gains::lmi::PINNED_BLAS_CORE).exec();
            eprintln!(
                "gains: warning: could not run again with OPENBLAS_CORETYPE={} ({err}); designs may not reproduce the checked-in files",
                gains::lmi::PINNED_BLAS_CORE
            );
        }
    }
}

/// `--comfort` with the speed its track shaping is made at (`--design-speed-kmh`, else the
/// vehicle file's) and `--raw-accel-weight`; `None` without `--comfort`.
fn shaping_of(
    comfort: Option<gains::weighting::ComfortWeighting>,
    design_speed_kmh: Option<f64>,
    raw_accel_weight: f64,
    vehicle: &std::path::Path,
) -> anyhow::Result<Option<gains::model::Shaping>> {
    if let Some(kmh) = design_speed_kmh {
        anyhow::ensure!(
            kmh.is_finite() && (10.0..=600.0).contains(&kmh),
            "--design-speed-kmh must be in [10, 600], got {kmh}"
        );
    }
    anyhow::ensure!(
        gains::model::Shaping::raw_accel_weight_ok(raw_accel_weight),
        "--raw-accel-weight must be in [0, 100], got {raw_accel_weight}"
    );
    match comfort {
        Some(weighting) => {
            // The vehicle file's speed itself, not its km/h rounded: the solves are
            // ill-conditioned enough that 4e-9 in the model moves gamma by 3 %.
            let speed_mps = match design_speed_kmh {
                Some(kmh) => kmh / 3.6,
                None => commands::vehicle_speed_mps(vehicle)?,
            };
            Ok(Some(gains::model::Shaping {
                weighting,
                track: gains::weighting::TrackShaping::at_speed(speed_mps),
                raw_accel_weight,
            }))
        }
        None => Ok(None),
    }
}

/// The nonfragile class's size from `--h-relative`, `--h`, `--h-radius` or `--class-file` (the
/// first given, in that order; the default radius factor without any); a regular design takes
/// none of them.
fn class_size(
    kind: ControllerKind,
    h: Option<f64>,
    h_radius: Option<f64>,
    h_relative: Option<f64>,
    reference_backoff: Option<f64>,
    backoff: f64,
    class_file: Option<PathBuf>,
) -> anyhow::Result<ClassSize> {
    if kind == ControllerKind::HInf {
        anyhow::ensure!(
            h.is_none() && h_radius.is_none() && h_relative.is_none() && class_file.is_none(),
            Usage(
                "--h, --h-radius, --h-relative and --class-file size a nonfragile class; a regular (hinf) design has none"
                    .into()
            )
        );
    }
    // Refused here: clap's `requires` on it let it through beside --h or --h-radius.
    anyhow::ensure!(
        reference_backoff.is_none() || h_relative.is_some(),
        Usage(
            "--reference-backoff is the back-off of --h-relative's reference design; it does nothing without --h-relative"
                .into()
        )
    );
    Ok(match (h, h_radius, class_file) {
        _ if let Some(fraction) = h_relative => {
            ClassSize::Relative { fraction, reference_backoff: reference_backoff.unwrap_or(backoff) }
        }
        (Some(h), _, _) => ClassSize::Newtons(h),
        (None, Some(f), _) => ClassSize::RadiusFactor(f),
        (None, None, Some(path)) => {
            let (h, e) = commands::read_class_file(&path)?;
            ClassSize::Matrices { h, e }
        }
        (None, None, None) => ClassSize::RadiusFactor(commands::DEFAULT_RADIUS_FACTOR),
    })
}

fn run(cli: Cli) -> anyhow::Result<String> {
    match cli.command {
        Command::Design {
            vehicle,
            kind,
            subsystem,
            rho,
            backoff,
            objective,
            h2_descent,
            body_velocity_scale,
            max_typical_force,
            h,
            h_radius,
            h_relative,
            reference_backoff,
            class_file,
            e,
            x_typ,
            setting,
            comfort,
            lpv_rho_high,
            design_speed_kmh,
            raw_accel_weight,
            recipe,
            out,
        } => {
            if recipe {
                let req = commands::recipe_request(&vehicle, kind, subsystem, setting)?;
                let (mut file, mut text) = commands::run_design(&req)?;
                file.recipe = Some(gains::gainfile::RecipeSection::of_command(std::env::args()));
                file.save(&out)?;
                text.push_str(&format!("wrote {}\n", out.display()));
                return Ok(text);
            }
            let shaping = shaping_of(comfort, design_speed_kmh, raw_accel_weight, &vehicle)?;
            anyhow::ensure!(rho.is_finite() && rho > 0.0, "--rho must be finite and > 0, got {rho}");
            anyhow::ensure!(
                kind == ControllerKind::NonfragileHInf || e.is_none(),
                Usage("--e weights a nonfragile class; a regular (hinf) design has none".into())
            );
            let e = e.unwrap_or_default();
            let class = class_size(kind, h, h_radius, h_relative, reference_backoff, backoff, class_file)?;
            let settings = SynthesisSettings {
                backoff,
                max_typical_force_n: max_typical_force,
                lpv_rho_high,
                objective,
                h2_descent: h2_descent.unwrap_or_default(),
                body_velocity_scale,
                ..Default::default()
            };
            settings.validate()?;
            let req = DesignRequest {
                vehicle,
                kind,
                subsystem,
                weights: Weights { rho },
                settings,
                class,
                weighting: e,
                x_typ,
                setting,
                shaping,
            };
            let (mut file, mut text) = commands::run_design(&req)?;
            file.recipe = Some(gains::gainfile::RecipeSection::of_command(std::env::args()));
            file.save(&out)?;
            text.push_str(&format!("wrote {}\n", out.display()));
            Ok(text)
        }
        Command::Check { file, vehicle, samples, seed, h, class_of } => {
            commands::run_check(&file, vehicle.as_deref(), samples, seed, h, class_of.as_deref())
        }
        Command::Fragility { file, samples, seed, h } => commands::run_fragility(&file, samples, seed, h),
        Command::Regenerate { vehicle, setting, out_dir } => {
            let out_dir = out_dir.unwrap_or_else(|| {
                PathBuf::from(match setting {
                    Setting::SemiActive => "gains/default",
                    Setting::Active => "gains/active",
                })
            });
            commands::run_regenerate(&vehicle, &out_dir, setting)
        }
    }
}
