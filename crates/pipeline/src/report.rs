//! The JSON report of a calibration (`docs/cli.md`): the keys users' scripts read.

use armcal_metrics::{Summary, TransformError};
use armcal_problem::{SolveReport, Status};
use armcal_scenario::Scenario;
use serde_json::{Map, Value, json};

use crate::{Calibration, Simulated};

/// A calibration's JSON: solver, status, transforms, mismatch, unobservable directions,
/// residuals, history and (when the scenario frees kinematic parameters) the kinematics.
pub fn calibrate_json(scenario: &Scenario, result: &Calibration) -> Value {
    let units = &scenario.units;
    let system = &scenario.problem.system;
    let report = &result.report;
    let transforms = armcal_scenario::transforms_json(system, &report.values, units);
    let mut out = json!({
        "verdict": result.verdict,
        "solver": report.solver,
        "converged": report.status == Status::Converged,
        "status": report.status,
        "termination": report.termination,
        "iterations": report.iterations,
        "elapsed_secs": report.elapsed_secs,
        "units": { "length": units.length_name() },
        "transforms": transforms,
        "unobservable": report.unobservable,
        "residuals": report.residuals,
        "consistency": report.consistency,
        "history": report.history.iter().map(|h| json!({ "iteration": h.iteration, "step": h.step, "cost": h.cost })).collect::<Vec<_>>(),
    });
    if let Some(m) = &result.mismatch {
        let summary = |before: &Summary, after: &Summary| {
            json!({
                "before_mean": units.length_from_si(before.mean),
                "before_max": units.length_from_si(before.max),
                "after_mean": units.length_from_si(after.mean),
                "after_max": units.length_from_si(after.max),
            })
        };
        let mut mismatch = summary(&m.before, &m.after);
        if scenario.problem.constraints.len() > 1 {
            mismatch["blocks"] = Value::Object(
                m.blocks
                    .iter()
                    .map(|b| {
                        let mut v = summary(&b.before, &b.after);
                        v["meaning"] = json!(b.meaning);
                        (b.block.clone(), v)
                    })
                    .collect(),
            );
        }
        out["mismatch"] = mismatch;
    }
    if let Some(sigmas) = frame_sigmas_json(scenario, report) {
        out["standard_deviations"] = sigmas;
    }
    if !system.kinematic_unknowns.is_empty() {
        out["kinematics"] = kinematics_json(scenario, report);
    }
    if !report.provenance.is_empty() {
        out["sources"] = Value::Object(
            report
                .provenance
                .iter()
                .map(|(u, from)| (u.clone(), json!(from)))
                .collect(),
        );
    }
    out
}

/// `standard_deviations`: per unknown frame the solver estimated, `{ "rot_deg": [3], "pos_mm":
/// [3] }` about and along the frame's own axes (the right tangent `rot_x … pos_z`), `null` for
/// a coordinate it did not estimate; the shape of `armcal handeye`'s `lm.standard_deviations`.
/// `None` when the solver computes no covariance (`zhu2019`, the closed forms).
fn frame_sigmas_json(scenario: &Scenario, report: &SolveReport) -> Option<Value> {
    let sigma = |name: String| {
        report
            .standard_deviations
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, s)| *s)
    };
    let frames: Map<String, Value> = scenario
        .problem
        .system
        .unknowns
        .iter()
        .filter_map(|u| {
            let rot = ["rot_x", "rot_y", "rot_z"]
                .map(|c| sigma(format!("{}.{c}", u.name)).map(f64::to_degrees));
            let pos = ["pos_x", "pos_y", "pos_z"]
                .map(|c| sigma(format!("{}.{c}", u.name)).map(|s| s * 1e3));
            let any = rot.iter().chain(&pos).any(Option::is_some);
            any.then(|| (u.name.clone(), json!({ "rot_deg": rot, "pos_mm": pos })))
        })
        .collect();
    (!frames.is_empty()).then_some(Value::Object(frames))
}

/// Each robot's table (the scenario's `links` layout, file units) and, per row, one standard
/// deviation for each parameter the solver estimated.
fn kinematics_json(scenario: &Scenario, report: &SolveReport) -> Value {
    let units = &scenario.units;
    let system = &scenario.problem.system;
    let mut out = Map::new();
    for robot in &system.robots {
        let chain = &report.values.chains[robot.id.0];
        let mut sigma: Vec<Map<String, Value>> = vec![Map::new(); chain.links.len()];
        for (link, param) in chain.parameters() {
            let name = format!("{}.link{}.{}", robot.name, link + 1, param.name());
            if let Some((_, s)) = report.standard_deviations.iter().find(|(n, _)| *n == name) {
                let s = if param.is_length() {
                    units.length_from_si(*s)
                } else {
                    units.angle_from_si(*s)
                };
                sigma[link].insert(param.name().into(), json!(s));
            }
        }
        let prefix = format!("{}.", robot.name);
        let reduced: Vec<Value> = scenario
            .reduced_parameters
            .iter()
            .filter(|r| r.name.starts_with(&prefix))
            .map(|r| json!({ "parameter": r.name, "same_as": r.same_as }))
            .collect();
        out.insert(
            robot.name.clone(),
            json!({
                "links": armcal_scenario::chain_json(chain, units),
                "sigma": sigma,
                "reduced": reduced,
            }),
        );
    }
    Value::Object(out)
}

/// `truth_errors`: per unknown frame, its observable error parts (degrees, millimetres); a
/// gauge's combination is keyed `<parent>_from_<frame>`.
pub fn truth_errors_json(errors: &[TransformError]) -> Value {
    Value::Object(
        errors
            .iter()
            .map(|e| {
                let mut m = Map::new();
                m.insert("parent".into(), json!(e.parent));
                if let Some(r) = e.rot_rad {
                    m.insert("rot_deg".into(), json!(r.to_degrees()));
                }
                if let Some(p) = e.pos_m {
                    m.insert("pos_mm".into(), json!(p * 1e3));
                }
                if let Some(a) = e.axis_rad {
                    m.insert("axis_deg".into(), json!(a.to_degrees()));
                }
                if let Some(p) = e.perp_m {
                    m.insert("perp_mm".into(), json!(p * 1e3));
                }
                (e.name(), Value::Object(m))
            })
            .collect(),
    )
}

/// [`calibrate_json`] plus, when simulated, `truth_errors`.
fn solver_json(scenario: &Scenario, simulated: Option<&Simulated>, result: &Calibration) -> Value {
    let mut out = calibrate_json(scenario, result);
    if let Some(sim) = simulated {
        out["truth_errors"] =
            truth_errors_json(&result.truth_errors(&scenario.problem, &sim.truth));
    }
    out
}

/// A run's JSON: the first solver's [`calibrate_json`] plus `truth_errors` and the
/// simulation's counts; with several solvers, `comparison` holds one such object per solver,
/// in order.
///
/// # Panics
/// If `results` is empty.
pub fn run_json(
    scenario: &Scenario,
    simulated: Option<&Simulated>,
    results: &[Calibration],
) -> Value {
    let mut out = solver_json(scenario, simulated, &results[0]);
    if let Some(sim) = simulated {
        out["simulation"] = json!({
            "seed": sim.seed,
            "rows": sim.measurements.dataset.rows.len(),
            "rejected": sim.measurements.rejected,
            "validation_rows": sim.validation.as_ref().map(|v| v.dataset.rows.len()),
        });
    }
    if results.len() > 1 {
        out["comparison"] = Value::Array(
            results
                .iter()
                .map(|r| solver_json(scenario, simulated, r))
                .collect(),
        );
    }
    out
}

/// Removes every `elapsed_secs` from a report, so that two runs of the same scenario and seed
/// compare byte for byte (`armcal run --no-timings`).
///
/// ```
/// let mut report = serde_json::json!({
///     "solver": "lm", "elapsed_secs": 0.0012,
///     "comparison": [{ "solver": "lm", "elapsed_secs": 0.0012 }],
/// });
/// armcal_pipeline::without_timings(&mut report);
/// assert_eq!(report, serde_json::json!({ "solver": "lm", "comparison": [{ "solver": "lm" }] }));
/// ```
pub fn without_timings(report: &mut Value) {
    match report {
        Value::Object(map) => {
            map.remove("elapsed_secs");
            map.values_mut().for_each(without_timings);
        }
        Value::Array(items) => items.iter_mut().for_each(without_timings),
        _ => {}
    }
}
