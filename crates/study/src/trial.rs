//! One trial: simulate once, run every solver on the same data, and the bound of that pose set.

use armcal_geometry::se3;
use armcal_lsq::Information;
use armcal_metrics::TransformError;
use armcal_problem::{Registry, SolveReport};
use armcal_scenario::Scenario;

use crate::results::ResultRow;
use crate::{BOUND, StudyError, StudySpec};

/// Rotation and position coordinates of an unknown's tangent (`lm`'s names).
const ROTATION: [&str; 3] = ["rot_x", "rot_y", "rot_z"];
const POSITION: [&str; 3] = ["pos_x", "pos_y", "pos_z"];

/// What one trial gives: its rows, and for the example trial what the figures of one run show.
#[derive(Debug, Clone, Default)]
pub(crate) struct TrialOutput {
    pub rows: Vec<ResultRow>,
    pub example: Option<crate::Example>,
}

/// Runs trial `trial` at noise factor `noise` on `scenario` (already scaled to that noise).
pub(crate) fn run_trial(
    scenario: &mut Scenario,
    registry: &Registry,
    spec: &StudySpec,
    poses: &crate::poses::Poses,
    noise: f64,
    trial: usize,
    keep_example: bool,
) -> Result<TrialOutput, StudyError> {
    let seed = spec.trial_seed(trial);
    if !scenario.reseed(seed) {
        return Err(StudyError::NoSimulation {
            path: scenario.path.clone(),
        });
    }
    let simulated = match poses.rows(seed) {
        None => armcal_pipeline::simulate(scenario),
        Some((design, designed_on)) => {
            armcal_pipeline::simulate_design(scenario, designed_on, &design)
        }
    }
    .map_err(|e| StudyError::Trial {
        trial,
        noise,
        message: e.to_string(),
    })?;
    let problem = &scenario.problem;
    let data = &simulated.measurements.dataset;
    let validation = simulated.validation.as_ref().map(|v| &v.dataset);
    let truth = &simulated.truth;
    let row = |solver: &str, status: &str, quantity: String, value: f64| ResultRow {
        noise,
        trial,
        seed,
        solver: solver.to_string(),
        status: status.to_string(),
        quantity,
        value,
    };
    let mut rows = Vec::new();

    // The bound of this pose set at the truth; a pose set the analysis cannot handle has none.
    let bound = armcal_lm::identification(problem, data, truth, true).ok();
    if let Some(info) = &bound {
        for (quantity, sigma) in bound_quantities(problem, info) {
            rows.push(row(BOUND, "bound", quantity, sigma));
        }
    }

    let mut example = keep_example.then(|| crate::Example {
        noise,
        seed,
        ..Default::default()
    });
    for name in &spec.solvers {
        let solver = armcal_pipeline::solver_for(scenario, registry, Some(name))
            .map_err(|e| StudyError::Spec(e.to_string()))?;
        let calibration =
            match armcal_pipeline::calibrate(problem, solver.as_solver(), data, validation) {
                Ok(c) => c,
                Err(_) => {
                    rows.push(row(name, "failed", "failed".into(), 1.0));
                    continue;
                }
            };
        let report = &calibration.report;
        let status = status_name(report.status);
        let errors = calibration.truth_errors(problem, truth);
        for (quantity, value) in error_quantities(&errors) {
            rows.push(row(name, &status, quantity, value));
        }
        if let Some(info) = &bound {
            for (quantity, value) in tangent_errors(problem, report, truth, info) {
                rows.push(row(name, &status, quantity, value));
            }
        }
        if let Some(m) = &calibration.mismatch {
            rows.push(row(
                name,
                &status,
                "validation.after_mean_mm".into(),
                m.after.mean * 1e3,
            ));
            rows.push(row(
                name,
                &status,
                "validation.after_max_mm".into(),
                m.after.max * 1e3,
            ));
        }
        rows.push(row(
            name,
            &status,
            "iterations".into(),
            report.iterations as f64,
        ));
        rows.push(row(
            name,
            &status,
            format!("{VERDICT_PREFIX}{}", verdict_name(calibration.verdict.kind)),
            1.0,
        ));
        if let Some(example) = &mut example {
            example.record(name, report, problem, validation);
        }
    }
    Ok(TrialOutput { rows, example })
}

/// The quantity of a trial's verdict row: `verdict.<kind>` with the value 1
/// (`verdict.trustworthy`, `verdict.inconsistent_data`, …), counted per solver by the summary.
pub(crate) const VERDICT_PREFIX: &str = "verdict.";

/// A verdict's kind as the JSON writes it (`weakly_determined`).
pub(crate) fn verdict_name(kind: armcal_pipeline::VerdictKind) -> String {
    serde_json::to_value(kind)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_else(|| format!("{kind:?}"))
}

/// A status as `results.csv` writes it (`converged`, `max_iterations`, …).
pub(crate) fn status_name(status: armcal_problem::Status) -> String {
    serde_json::to_value(status)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_else(|| format!("{status:?}"))
}

/// The errors against the truth, as `truth_errors` reports them: `<name>.rot_deg`,
/// `<name>.pos_mm`, or for a line-like unknown `<name>.axis_deg` and `<name>.perp_mm`.
pub(crate) fn error_quantities(errors: &[TransformError]) -> Vec<(String, f64)> {
    let mut out = Vec::new();
    for e in errors {
        let name = e.name();
        let fields = [
            ("rot_deg", e.rot_rad.map(f64::to_degrees)),
            ("axis_deg", e.axis_rad.map(f64::to_degrees)),
            ("pos_mm", e.pos_m.map(|v| v * 1e3)),
            ("perp_mm", e.perp_m.map(|v| v * 1e3)),
        ];
        for (suffix, value) in fields {
            if let Some(v) = value {
                out.push((format!("{name}.{suffix}"), v));
            }
        }
    }
    out
}

/// A coordinate's bound in report units (deg for rotations, mm for positions), if the data
/// determine it.
fn coordinate_sigma(info: &Information, unknown: &str, coordinate: &str) -> Option<f64> {
    let name = format!("{unknown}.{coordinate}");
    if info.in_null_space(&name) {
        return None;
    }
    let sigma = info.sigma(&name)?;
    Some(if coordinate.starts_with("rot") {
        sigma.to_degrees()
    } else {
        sigma * 1e3
    })
}

/// The bound of every quantity the data determine: per coordinate (`<unknown>.rot_x_deg`,
/// …), and per error quantity the root of the sum of its coordinates' variances (the bound
/// of its root mean square): all three for `rot_deg`/`pos_mm`, the free ones (those the
/// constraint can see) for `axis_deg`/`perp_mm`.
pub(crate) fn bound_quantities(
    problem: &armcal_problem::Problem,
    info: &Information,
) -> Vec<(String, f64)> {
    let mut out = Vec::new();
    for u in &problem.system.unknowns {
        for (group, whole, part, unit) in [
            (&ROTATION, "rot_deg", "axis_deg", "deg"),
            (&POSITION, "pos_mm", "perp_mm", "mm"),
        ] {
            let free: Vec<&str> = group
                .iter()
                .copied()
                .filter(|c| info.names.contains(&format!("{}.{c}", u.name)))
                .collect();
            let sigmas: Option<Vec<f64>> = free
                .iter()
                .map(|c| coordinate_sigma(info, &u.name, c))
                .collect();
            let Some(sigmas) = sigmas.filter(|s| !s.is_empty()) else {
                continue;
            };
            for (c, s) in free.iter().zip(&sigmas) {
                out.push((format!("{}.{c}_{unit}", u.name), *s));
            }
            let total = sigmas.iter().map(|s| s * s).sum::<f64>().sqrt();
            let quantity = if free.len() == 3 { whole } else { part };
            out.push((format!("{}.{quantity}", u.name), total));
        }
    }
    out
}

/// The signed error of each coordinate the bound covers: `δ = Log(T_true⁻¹·T_estimate)`, the
/// right perturbation of `lm`'s parameterisation, in deg and mm.
fn tangent_errors(
    problem: &armcal_problem::Problem,
    report: &SolveReport,
    truth: &armcal_graph::Values,
    info: &Information,
) -> Vec<(String, f64)> {
    let mut out = Vec::new();
    for u in &problem.system.unknowns {
        let delta = se3::log(&(truth.unknowns[u.id.0].inverse() * report.values.unknowns[u.id.0]));
        for (k, c) in ROTATION.iter().chain(&POSITION).enumerate() {
            if coordinate_sigma(info, &u.name, c).is_none() {
                continue;
            }
            let (value, unit) = if k < 3 {
                (delta[k].to_degrees(), "deg")
            } else {
                (delta[k] * 1e3, "mm")
            };
            out.push((format!("{}.{c}_{unit}", u.name), value));
        }
    }
    out
}
