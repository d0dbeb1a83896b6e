//! Running a basin study: the trials in parallel, each trial's runs in its slot.

use std::sync::atomic::{AtomicUsize, Ordering};

use armcal_geometry::{Iso3, Vector3, so3};
use armcal_pipeline::SolverRef;
use armcal_problem::{BuildContext, Registry};
use armcal_scenario::Scenario;
use nalgebra::{Translation3, UnitQuaternion};
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{BasinRow, BasinSolver, BasinSpec};
use crate::trial::{bound_quantities, error_quantities, status_name, verdict_name};
use crate::{Progress, StudyError};

/// A basin study's findings: its settings, the scenario and every run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BasinRun {
    /// The settings.
    pub spec: BasinSpec,
    /// The scenario's `name`.
    pub scenario_name: String,
    /// The scenario file, as given.
    pub scenario_path: String,
    /// The command that produced it, for the report.
    pub command: String,
    /// The runs, by trial, then rotation error, translation error and solver as listed.
    #[serde(skip)]
    pub rows: Vec<BasinRow>,
}

/// Runs `spec` on `scenario` on the current rayon pool; the rows do not depend on the thread
/// count. `progress` is called after each trial.
///
/// # Errors
/// Bad settings, a frame that is not an unknown, a solver that does not build or cannot take
/// the problem, a scenario without `[simulation]`, and a trial whose simulation fails.
pub fn basin(
    scenario: &Scenario,
    registry: &Registry,
    spec: &BasinSpec,
    command: &str,
    progress: &(dyn Fn(Progress) + Sync),
) -> Result<BasinRun, StudyError> {
    spec.validate()?;
    if scenario.simulation.is_none() {
        return Err(StudyError::NoSimulation {
            path: scenario.path.clone(),
        });
    }
    let system = &scenario.problem.system;
    let Some(moved) = system.unknown_named(&spec.frame) else {
        let names: Vec<&str> = system.unknowns.iter().map(|u| u.name.as_str()).collect();
        return Err(StudyError::Spec(format!(
            "--frame `{}`: not an unknown of this scenario (its unknowns: {})",
            spec.frame,
            names.join(", ")
        )));
    };
    let moved = moved.id.0;
    let parsed = spec
        .solvers
        .iter()
        .map(|s| BasinSolver::parse(s))
        .collect::<Result<Vec<_>, _>>()?;
    let solvers = parsed
        .iter()
        .map(|s| build(scenario, registry, s))
        .collect::<Result<Vec<_>, _>>()?;
    for (s, solver) in parsed.iter().zip(&solvers) {
        solver
            .as_solver()
            .supports(&scenario.problem)
            .map_err(|e| StudyError::Spec(format!("--solvers `{}`: {e}", s.label)))?;
    }

    own_copy(scenario, registry)?;
    let total = spec.trials;
    let done = AtomicUsize::new(0);
    let outputs: Vec<Result<Vec<BasinRow>, StudyError>> = (0..spec.trials)
        .into_par_iter()
        .map_init(
            || own_copy(scenario, registry),
            |copy, trial| {
                let rows = match copy {
                    Ok(scenario) => run_trial(scenario, spec, &parsed, &solvers, moved, trial),
                    Err(e) => Err(StudyError::Spec(e.to_string())),
                };
                let n = done.fetch_add(1, Ordering::Relaxed) + 1;
                progress(Progress { done: n, total });
                rows
            },
        )
        .collect();
    let mut rows = Vec::new();
    for out in outputs {
        rows.extend(out?);
    }
    Ok(BasinRun {
        spec: spec.clone(),
        scenario_name: scenario.name.clone(),
        scenario_path: scenario.path.display().to_string(),
        command: command.to_string(),
        rows,
    })
}

/// A worker's own scenario, to reseed (a scenario is rebuilt, not cloned: its plugins' state
/// is built from the text).
fn own_copy(scenario: &Scenario, registry: &Registry) -> Result<Scenario, StudyError> {
    scenario
        .with_noise_factor(1.0, registry)
        .map_err(|e| StudyError::Spec(e.to_string()))
}

/// The solver a [`BasinSolver`] names: as a study finds it without settings, built from the
/// registry with them.
fn build<'a>(
    scenario: &'a Scenario,
    registry: &Registry,
    solver: &BasinSolver,
) -> Result<SolverRef<'a>, StudyError> {
    let failed = |e: String| StudyError::Spec(format!("--solvers `{}`: {e}", solver.label));
    if solver.settings.is_empty() {
        return armcal_pipeline::solver_for(scenario, registry, Some(&solver.name))
            .map_err(|e| failed(e.to_string()));
    }
    let kind = registry
        .solver(&solver.name)
        .map_err(|e| failed(e.to_string()))?;
    let ctx = BuildContext {
        system: &scenario.problem.system,
        units: scenario.units,
        registry,
    };
    kind.build(&solver.settings, &ctx)
        .map(SolverRef::Built)
        .map_err(|e| failed(e.to_string()))
}

/// A unit vector drawn uniformly on the sphere.
fn direction(rng: &mut armcal_sim::SimRng) -> Vector3<f64> {
    loop {
        let v = Vector3::from_fn(|_, _| StandardNormal.sample(rng));
        let n: f64 = v.norm();
        if n > 1e-6 {
            return v / n;
        }
    }
}

/// The truth moved by `rotation` (rad) about `axis` (right perturbation) and `translation` (m)
/// along `toward` (parent frame).
fn moved_start(
    truth: &Iso3,
    axis: &Vector3<f64>,
    rotation: f64,
    toward: &Vector3<f64>,
    translation: f64,
) -> Iso3 {
    let r = truth.rotation * UnitQuaternion::from_rotation_matrix(&so3::exp(&(axis * rotation)));
    Iso3::from_parts(
        Translation3::from(truth.translation.vector + toward * translation),
        r,
    )
}

fn run_trial(
    scenario: &mut Scenario,
    spec: &BasinSpec,
    parsed: &[BasinSolver],
    solvers: &[SolverRef<'_>],
    moved: usize,
    trial: usize,
) -> Result<Vec<BasinRow>, StudyError> {
    let seed = spec.seed.wrapping_add(trial as u64);
    let fail = |message: String| StudyError::Trial {
        trial,
        noise: 1.0,
        message,
    };
    if !scenario.reseed(seed) {
        return Err(StudyError::NoSimulation {
            path: scenario.path.clone(),
        });
    }
    let simulated = armcal_pipeline::simulate(scenario).map_err(|e| fail(e.to_string()))?;
    let data = &simulated.measurements.dataset;
    let validation = simulated.validation.as_ref().map(|v| &v.dataset);
    let truth = &simulated.truth;
    let bound = armcal_lm::identification(&scenario.problem, data, truth, true)
        .map_err(|e| fail(format!("the Cramér–Rao bound of this pose set: {e}")))?;
    let bounds = bound_quantities(&scenario.problem, &bound);
    if bounds.is_empty() {
        return Err(fail("the data determine no error quantity".into()));
    }
    let mut rng = armcal_sim::stream(seed, "basin");
    let axis = direction(&mut rng);
    let toward = direction(&mut rng);

    let mut problem = scenario.problem.clone();
    let mut rows = Vec::new();
    for &rotation_deg in &spec.rotations_deg {
        for &translation_mm in &spec.translations_mm {
            problem.system.nominal.unknowns[moved] = moved_start(
                &truth.unknowns[moved],
                &axis,
                rotation_deg.to_radians(),
                &toward,
                translation_mm * 1e-3,
            );
            for (label, solver) in parsed.iter().zip(solvers) {
                let row = |status: String, verdict: String| BasinRow {
                    solver: label.label.clone(),
                    rotation_deg,
                    translation_mm,
                    trial,
                    seed,
                    status,
                    verdict,
                    correct: false,
                    worst_sigma: f64::INFINITY,
                    worst_quantity: String::new(),
                    rot_error_deg: f64::NAN,
                    pos_error_mm: f64::NAN,
                };
                let calibration = match armcal_pipeline::calibrate(
                    &problem,
                    solver.as_solver(),
                    data,
                    validation,
                ) {
                    Ok(c) => c,
                    Err(_) => {
                        rows.push(row("failed".into(), "failed".into()));
                        continue;
                    }
                };
                let report = &calibration.report;
                let status = status_name(report.status);
                let verdict = verdict_name(calibration.verdict.kind);
                let errors = error_quantities(&calibration.truth_errors(&problem, truth));
                // Totals only (`rot_deg`, `pos_mm`, `axis_deg`, `perp_mm`): the coordinates'
                // signed errors are not kept in the error list.
                let (worst_quantity, worst_sigma) = bounds
                    .iter()
                    .filter_map(|(q, sigma)| {
                        let (_, v) = errors.iter().find(|(e, _)| e == q)?;
                        Some((
                            q,
                            if v.is_finite() {
                                v / sigma
                            } else {
                                f64::INFINITY
                            },
                        ))
                    })
                    .fold((String::new(), 0.0), |(wq, w), (q, s)| {
                        if s > w { (q.clone(), s) } else { (wq, w) }
                    });
                let estimate = &report.values.unknowns[moved];
                let delta = truth.unknowns[moved].inverse() * estimate;
                let mut out = row(status, verdict);
                out.correct = worst_sigma <= spec.tolerance_sigma;
                out.worst_sigma = worst_sigma;
                out.worst_quantity = worst_quantity;
                out.rot_error_deg = delta.rotation.angle().to_degrees();
                out.pos_error_mm =
                    (estimate.translation.vector - truth.unknowns[moved].translation.vector).norm()
                        * 1e3;
                rows.push(out);
            }
        }
    }
    Ok(rows)
}
