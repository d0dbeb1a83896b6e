//! `armcal`: calibrate multi-arm robot systems from logged joint angles.
//!
//! Subcommands: `run` (simulate if needed, calibrate, validate, report), `simulate` (write
//! simulated data), `calibrate` (from logged data), `study` (Monte Carlo), `observe` and
//! `design` (observability and pose selection), `export` (a result as URDF, YAML or JSON for
//! other tools), `list` (registered constraint types and solvers). See `docs/cli.md`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use armcal_pipeline::Calibration;
use armcal_problem::{Dataset, Registry, Solver};
use armcal_scenario::Scenario;
use clap::{Parser, Subcommand};

// First: its macros are for the modules below.
#[macro_use]
mod stdout;

mod basin;
mod design;
mod export;
mod handeye;
mod output;
mod study;

/// Calibrate systems of robot arms: robot-robot and hand-eye transforms from joint angles.
#[derive(Debug, Parser)]
#[command(name = "armcal", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Simulate (if the scenario has no data), calibrate, validate and print the comparison.
    Run {
        /// The scenario file (TOML).
        scenario: PathBuf,
        /// Run only this solver: a `[[solvers]]` entry's label or name, or a registered solver
        /// (default settings); by default every solver the scenario lists, compared.
        #[arg(long)]
        solver: Option<String>,
        /// Write the result as JSON to this file.
        #[arg(long, value_name = "OUT")]
        json: Option<PathBuf>,
        /// Simulate from this seed instead of the scenario's `[simulation] seed`.
        #[arg(long, value_name = "S")]
        seed: Option<u64>,
        /// Leave the elapsed times out of the JSON, so that runs compare byte for byte.
        #[arg(long)]
        no_timings: bool,
        /// Write the figures of the run (each solver's convergence, the validation mismatch
        /// per point) into this directory, as SVG and PNG.
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
    },
    /// Monte Carlo study: many trials at several noise levels, every solver on the same data,
    /// the Cramér–Rao bound beside them; writes results.csv, summary.json, figures and reports.
    Study(study::StudyArgs),
    /// Convergence basin: every solver started from the truth moved by a grid of rotation and
    /// translation errors of one unknown; writes basin.csv, basin.json, basin.md and figures.
    Basin(basin::BasinArgs),
    /// The observability of a scenario's poses (simulated, or logged with --data): indices
    /// O1–O5, criteria, predicted standard deviations and unobservable directions.
    Observe(design::ObserveArgs),
    /// Choose the best K of N candidate poses by a design criterion; writes them in the
    /// measurement CSV's layout and compares them with a random choice of the same size.
    Design(design::DesignArgs),
    /// Combine the outputs of `armcal study --shard i/n` runs into what one unsharded run
    /// writes.
    StudyMerge {
        /// The shards' output directories.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// The directory to write into (created if missing).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
    /// Simulate the scenario's data collection and write measurements.csv, validation.csv and
    /// truth.json.
    Simulate {
        /// The scenario file (TOML); it must have a [simulation] table.
        scenario: PathBuf,
        /// The directory to write into (created if missing).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Simulate from this seed instead of the scenario's `[simulation] seed`.
        #[arg(long, value_name = "S")]
        seed: Option<u64>,
    },
    /// Calibrate from logged joint angles with every solver the scenario lists, compared (the
    /// scenario's [simulation] table is ignored).
    Calibrate {
        /// The scenario file (TOML).
        scenario: PathBuf,
        /// The measurement CSV.
        #[arg(long, value_name = "FILE")]
        data: PathBuf,
        /// A validation CSV (same format) to compute the mismatch before and after.
        #[arg(long, value_name = "FILE")]
        validation: Option<PathBuf>,
        /// Run only this solver: a `[[solvers]]` entry's label or name, or a registered solver
        /// (default settings); by default every solver the scenario lists, compared.
        #[arg(long)]
        solver: Option<String>,
        /// Write the result as JSON to this file.
        #[arg(long, value_name = "OUT")]
        json: Option<PathBuf>,
        /// Leave the elapsed times out of the JSON, so that runs compare byte for byte.
        #[arg(long)]
        no_timings: bool,
    },
    /// Hand-eye calibration from plain pose pairs (robot pose and camera-measured target pose
    /// per stop), or AXB = YCZ from pose triples of two arms, without a scenario.
    Handeye {
        /// The pose-pair CSV: robot.x … robot.qz (T_base_gripper), camera.x … camera.qz
        /// (T_camera_target); for axbycz the pose-triple CSV: a.* (first arm, T_base_flange),
        /// b.* (T_camera_target), c.* (second arm, T_base_flange); positions in mm, Hamilton
        /// quaternions.
        file: PathBuf,
        /// `axxb` (hand-eye from relative motions), `axyb` (hand-eye and robot-world) or
        /// `axbycz` (hand-eye, robot-robot and tool-flange of two arms).
        #[arg(long, value_enum)]
        problem: handeye::Problem,
        /// The method: tsai, park, daniilidis (axxb); shah, li (axyb); wu2016 (axbycz); lm
        /// (all: maximum likelihood, noise levels estimated). Default: park / shah / wu2016.
        #[arg(long, value_enum)]
        method: Option<handeye::Method>,
        /// The camera is fixed in the robot's base and the target rides on the gripper.
        #[arg(long)]
        eye_to_hand: bool,
        /// Write the result as JSON to this file.
        #[arg(long, value_name = "OUT")]
        json: Option<PathBuf>,
        /// The robust loss of the maximum likelihood (`--method lm`, and its reference run
        /// that judges the other methods), per stop: trivial (least squares), huber, cauchy.
        #[arg(long, value_enum, default_value = "trivial")]
        loss: handeye::LossKind,
        /// The loss's scale, in standard deviations of a stop's whitened 6-vector residual
        /// (√6 ≈ 2.4 on average for a clean stop).
        #[arg(long, value_name = "C", default_value_t = 5.0)]
        loss_scale: f64,
        /// axbycz: the stated rotation noise per axis (deg) that wu2016 weighs with and its χ²
        /// test judges; default 0.05 (the axbycz constraint's).
        #[arg(long, value_name = "DEG")]
        sigma_rot_deg: Option<f64>,
        /// axbycz: the stated position noise per axis (mm); default 0.3.
        #[arg(long, value_name = "MM")]
        sigma_pos_mm: Option<f64>,
    },
    /// Convert a result JSON (run, calibrate or handeye --json) into URDF joints (each
    /// calibrated mount, and a calibrated URDF robot's corrected joints), ROS hand-eye YAML or
    /// normalized JSON, in metres and radians.
    Export(export::ExportArgs),
    /// List the registered constraint types and solvers.
    List,
}

/// The plugins this program ships: the workspace's one registry.
fn registry() -> Result<Registry> {
    Ok(armcal::default_registry()?)
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    let registry = registry()?;
    match cli.command {
        Command::Study(args) => study::study(args, &registry),
        Command::Basin(args) => basin::basin(args, &registry),
        Command::Observe(args) => design::observe(&args, &registry),
        Command::Design(args) => design::design(&args, &registry),
        Command::StudyMerge { dirs, out } => study::merge(&dirs, &out),
        Command::Handeye {
            file,
            problem,
            method,
            eye_to_hand,
            json,
            loss,
            loss_scale,
            sigma_rot_deg,
            sigma_pos_mm,
        } => {
            if problem != handeye::Problem::Axbycz
                && (sigma_rot_deg.is_some() || sigma_pos_mm.is_some())
            {
                anyhow::bail!(
                    "--sigma-rot-deg and --sigma-pos-mm apply to --problem axbycz (axxb and axyb estimate the noise with --method lm)"
                );
            }
            if problem == handeye::Problem::Axbycz {
                if eye_to_hand {
                    anyhow::bail!(
                        "--eye-to-hand does not apply to --problem axbycz: the camera is on the first arm (a.*) and the target on the second (c.*)"
                    );
                }
                if loss != handeye::LossKind::Trivial {
                    anyhow::bail!(
                        "--loss applies to --method lm of axxb and axyb, not to --problem axbycz"
                    );
                }
                let result = handeye::run_axbycz(&file, method, sigma_rot_deg, sigma_pos_mm)?;
                handeye::print_axbycz(&result);
                if let Some(path) = json {
                    write_json(&path, &handeye::axbycz_json(&result))?;
                }
                return Ok(());
            }
            let loss = handeye::loss(loss, loss_scale)?;
            let result = handeye::run(&file, problem, method, eye_to_hand, loss)?;
            handeye::print(&result);
            if let Some(path) = json {
                write_json(&path, &handeye::to_json(&result))?;
            }
            Ok(())
        }
        Command::List => {
            outln!("constraint types:");
            for name in registry.constraint_names() {
                let kind = registry.constraint(name)?;
                outln!("  {name:<14} {}", kind.summary());
            }
            outln!("solvers:");
            for name in registry.solver_names() {
                let kind = registry.solver(name)?;
                let accepts = match kind.accepts() {
                    [] => "any constraint type".to_string(),
                    kinds => kinds.join(", "),
                };
                outln!("  {name:<14} {} (accepts: {accepts})", kind.summary());
            }
            Ok(())
        }
        Command::Simulate {
            scenario,
            out,
            seed,
        } => simulate_command(&load_seeded(&scenario, &registry, seed)?, &out),
        Command::Run {
            scenario,
            solver,
            json,
            seed,
            no_timings,
            out,
        } => {
            let scenario = load_seeded(&scenario, &registry, seed)?;
            let solvers = armcal_pipeline::solvers_for(&scenario, &registry, solver.as_deref())?;
            let (data, validation, simulated) = match &scenario.data {
                Some(files) => {
                    let data = read(&scenario, &files.measurements)?;
                    let validation = files
                        .validation
                        .as_deref()
                        .map(|v| read(&scenario, v))
                        .transpose()?;
                    (data, validation, None)
                }
                None => {
                    let sim = armcal_pipeline::simulate(&scenario)?;
                    (
                        sim.measurements.dataset.clone(),
                        sim.validation.as_ref().map(|v| v.dataset.clone()),
                        Some(sim),
                    )
                }
            };
            let results = compare(
                &scenario,
                &solvers,
                simulated.as_ref(),
                &data,
                validation.as_ref(),
            )?;
            if let Some(dir) = out {
                write_run_figures(&dir, &scenario, validation.as_ref(), &results)?;
            }
            if let Some(path) = json {
                write_report(&path, &scenario, simulated.as_ref(), &results, no_timings)?;
            }
            Ok(())
        }
        Command::Calibrate {
            scenario,
            data,
            validation,
            solver,
            json,
            no_timings,
        } => {
            let scenario = load(&scenario, &registry)?;
            let solvers = armcal_pipeline::solvers_for(&scenario, &registry, solver.as_deref())?;
            let data = read(&scenario, &data)?;
            let validation = validation
                .as_deref()
                .map(|v| read(&scenario, v))
                .transpose()?;
            let results = compare(&scenario, &solvers, None, &data, validation.as_ref())?;
            if let Some(path) = json {
                write_report(&path, &scenario, None, &results, no_timings)?;
            }
            Ok(())
        }
        Command::Export(args) => export::export(&args),
    }
}

/// Every solver on the same data, each one's report printed, then the side-by-side table when
/// there are several (`run` and `calibrate` alike).
fn compare(
    scenario: &Scenario,
    solvers: &[armcal_pipeline::SolverRef<'_>],
    simulated: Option<&armcal_pipeline::Simulated>,
    data: &Dataset,
    validation: Option<&Dataset>,
) -> Result<Vec<Calibration>> {
    let mut results = Vec::with_capacity(solvers.len());
    for solver in solvers {
        let result = calibrate(scenario, solver.as_solver(), data, validation)?;
        output::print_run(scenario, simulated, data, &result);
        results.push(result);
    }
    if results.len() > 1 {
        output::print_comparison(scenario, simulated, &results);
    }
    Ok(results)
}

/// The JSON report: the first solver's keys at the top, `comparison` with several.
fn write_report(
    path: &Path,
    scenario: &Scenario,
    simulated: Option<&armcal_pipeline::Simulated>,
    results: &[Calibration],
    no_timings: bool,
) -> Result<()> {
    let mut report = armcal_pipeline::run_json(scenario, simulated, results);
    if no_timings {
        armcal_pipeline::without_timings(&mut report);
    }
    write_json(path, &report)
}

fn load(path: &Path, registry: &Registry) -> Result<Scenario> {
    Ok(armcal_scenario::load(path, registry)?)
}

/// The scenario, simulated from `seed` when one is given (`--seed`).
fn load_seeded(path: &Path, registry: &Registry, seed: Option<u64>) -> Result<Scenario> {
    let mut scenario = load(path, registry)?;
    if let Some(seed) = seed {
        if scenario.data.is_some() {
            bail!(
                "{}: --seed {seed}: the scenario reads logged data ([data]); a seed only changes simulated data",
                path.display()
            );
        }
        if !scenario.reseed(seed) {
            bail!(
                "{}: --seed {seed}: the scenario has no [simulation] table to draw from",
                path.display()
            );
        }
    }
    Ok(scenario)
}

fn read(scenario: &Scenario, path: &Path) -> Result<Dataset> {
    Ok(armcal_scenario::read_dataset(path, &scenario.problem)?)
}

/// The figures of one run: each solver's convergence and the validation per point.
fn write_run_figures(
    dir: &Path,
    scenario: &Scenario,
    validation: Option<&Dataset>,
    results: &[Calibration],
) -> Result<()> {
    let seed = scenario.simulation.as_ref().map_or(0, |s| s.seed);
    let reports: Vec<(&str, &armcal_problem::SolveReport)> = results
        .iter()
        .map(|r| (r.report.solver.as_str(), &r.report))
        .collect();
    let example = armcal_study::Example::of_run(seed, &scenario.problem, validation, &reports);
    for (stem, figure) in armcal_study::run_figures(&example)? {
        figure
            .write(dir, &stem)
            .with_context(|| format!("writing {stem} into {}", dir.display()))?;
        outln!("wrote {}", dir.join(format!("{stem}.svg")).display());
    }
    Ok(())
}

fn simulate_command(scenario: &Scenario, out: &Path) -> Result<()> {
    let sim = armcal_pipeline::simulate(scenario)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let system = &scenario.problem.system;
    let measurements = out.join("measurements.csv");
    armcal_scenario::write_dataset(&measurements, &scenario.problem, &sim.measurements.dataset)?;
    outln!(
        "wrote {} ({} rows, {} candidate poses rejected)",
        measurements.display(),
        sim.measurements.dataset.rows.len(),
        sim.measurements.rejected
    );
    if let Some(v) = &sim.validation {
        let path = out.join("validation.csv");
        armcal_scenario::write_dataset(&path, &scenario.problem, &v.dataset)?;
        outln!("wrote {} ({} rows)", path.display(), v.dataset.rows.len());
    }
    let truth = out.join("truth.json");
    write_json(
        &truth,
        &armcal_scenario::truth_json(system, &sim.truth, &scenario.units),
    )?;
    outln!("wrote {}", truth.display());
    Ok(())
}

fn calibrate(
    scenario: &Scenario,
    solver: &dyn Solver,
    data: &Dataset,
    validation: Option<&Dataset>,
) -> Result<Calibration> {
    Ok(armcal_pipeline::calibrate(
        &scenario.problem,
        solver,
        data,
        validation,
    )?)
}

fn write_json(path: &Path, value: &serde_json::Value) -> Result<()> {
    let text = serde_json::to_string_pretty(value)?;
    std::fs::write(path, text + "\n").with_context(|| format!("writing {}", path.display()))
}
