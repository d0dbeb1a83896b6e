//! What `armcal run` and `armcal calibrate` print, and their JSON.

use armcal_geometry::{Iso3, Vector3};
use armcal_problem::{Dataset, DirectionKind, Status, Unknown, Unobservable};
use armcal_scenario::Scenario;
use serde_json::{Value, json};

use crate::{Calibration, Simulated};

/// The change of one unknown from its nominal value, in the paper's parameterisation:
/// `ω` with `R_cp(estimate) = R_cp(nominal)·Exp(ω)` (eq. 33; Table 3's ω for `T_A^P`), the
/// z-axis change `Δz` (gnomonic: `z/(z·z̄) − z̄`, Table 3's `Δ^H z`), and the translation
/// change `Δp` in the parent frame (Table 4).
struct Change {
    omega: Vector3<f64>,
    delta_z: Vector3<f64>,
    delta_p: Vector3<f64>,
}

fn change(nominal: &Iso3, value: &Iso3) -> Change {
    let omega = (nominal.rotation * value.rotation.inverse()).scaled_axis();
    let (z0, z) = (
        nominal.rotation * Vector3::z(),
        value.rotation * Vector3::z(),
    );
    Change {
        omega,
        delta_z: z / z.dot(&z0) - z0,
        delta_p: value.translation.vector - nominal.translation.vector,
    }
}

fn unobservable_along(unobservable: &[Unobservable], u: &Unknown, kind: DirectionKind) -> bool {
    unobservable
        .iter()
        .filter_map(|x| x.direction.as_ref())
        .any(|d| d.frame == u.name && d.kind == kind)
}

/// One line of the Tables 3–4 comparison: label, estimate, truth.
type TableRow<'a> = (&'a str, Vector3<f64>, Option<Vector3<f64>>);

pub fn print_run(
    scenario: &Scenario,
    simulated: Option<&Simulated>,
    data: &Dataset,
    result: &Calibration,
) {
    let units = &scenario.units;
    let len = units.length_name();
    let system = &scenario.problem.system;
    let report = &result.report;
    println!("scenario: {} ({})", scenario.name, scenario.path.display());
    if let Some(sim) = simulated {
        println!(
            "simulated: {} virtual constraints × {} points (seed {}), {} candidate poses rejected as unreachable",
            sim.plan.constraints,
            sim.plan.points_per_constraint,
            sim.seed,
            sim.measurements.rejected
        );
    }
    println!(
        "data: {} rows in {} virtual constraints",
        data.rows.len(),
        data.groups().len()
    );
    println!();
    println!(
        "solver `{}`: {} after {} iterations ({}), {:.3} ms",
        report.solver,
        status_name(report.status),
        report.iterations,
        report.termination,
        report.elapsed_secs * 1e3
    );
    println!();
    println!("Estimated errors (estimate − nominal), as in the paper's Tables 3 and 4:");
    let truth = simulated.map(|s| &s.truth);
    println!(
        "  {:<16} {:<28} {:>10} {:>10} {:>10}{}",
        "unknown",
        "quantity",
        "x",
        "y",
        "z",
        if truth.is_some() {
            "   |  true x     true y     true z"
        } else {
            ""
        }
    );
    for u in &system.unknowns {
        let nominal = &system.nominal.unknowns[u.id.0];
        let est = change(nominal, &report.values.unknowns[u.id.0]);
        let tru = truth.map(|t| change(nominal, &t.unknowns[u.id.0]));
        let roll_free = unobservable_along(&report.unobservable, u, DirectionKind::Rotation);
        let mut rows: Vec<TableRow<'_>> = Vec::new();
        if roll_free {
            rows.push((
                "Δz (z axis, parent frame)",
                est.delta_z,
                tru.as_ref().map(|t| t.delta_z),
            ));
        } else {
            rows.push((
                "ω (rad, R_cp·Exp(ω))",
                est.omega,
                tru.as_ref().map(|t| t.omega),
            ));
        }
        let to_len = |v: Vector3<f64>| v.map(|x| units.length_from_si(x));
        let p_label = format!("Δp ({len}, parent frame)");
        rows.push((
            &p_label,
            to_len(est.delta_p),
            tru.as_ref().map(|t| to_len(t.delta_p)),
        ));
        for (label, v, t) in rows {
            let truth_cols = t.map_or(String::new(), |t| {
                format!("   | {:>9.4} {:>10.4} {:>10.4}", t.x, t.y, t.z)
            });
            println!(
                "  {:<16} {:<28} {:>10.4} {:>10.4} {:>10.4}{}",
                u.name, label, v.x, v.y, v.z, truth_cols
            );
        }
    }
    if !report.unobservable.is_empty() {
        println!();
        println!("Not determined by these data (kept at nominal):");
        for u in &report.unobservable {
            match u.direction {
                Some(_) => println!("  {:<22} {}", u.parameter, u.description),
                None => println!("  {}   (these parameters trade off)", u.parameter),
            }
        }
    }
    if let Some(m) = &result.mismatch {
        println!();
        let meaning: Vec<String> = scenario
            .problem
            .constraints
            .iter()
            .map(|c| c.mismatch_meaning())
            .collect();
        println!("Validation mismatch ({}):", meaning.join("; "));
        println!(
            "  before: mean {:.3} {len}, max {:.3} {len}   after: mean {:.4} {len}, max {:.4} {len}   reduction of the mean: {:.2}%",
            units.length_from_si(m.before.mean),
            units.length_from_si(m.before.max),
            units.length_from_si(m.after.mean),
            units.length_from_si(m.after.max),
            m.mean_reduction_percent()
        );
    }
    if let Some(t) = truth {
        println!();
        println!("Errors against the truth:");
        for e in
            armcal_metrics::truth_errors(&scenario.problem, &report.values, t, &report.unobservable)
        {
            let mut parts = Vec::new();
            if let Some(r) = e.rot_rad {
                parts.push(format!("rotation {:.3e}°", r.to_degrees()));
            }
            if let Some(a) = e.axis_rad {
                parts.push(format!("axis direction {:.3e}°", a.to_degrees()));
            }
            if let Some(p) = e.pos_m {
                parts.push(format!("position {:.3e} mm", p * 1e3));
            }
            if let Some(p) = e.perp_m {
                parts.push(format!("position across the axis {:.3e} mm", p * 1e3));
            }
            println!("  {:<16} {}", e.frame, parts.join(", "));
        }
    }
    println!();
    let step = if report.termination.reason == "rotation_step" {
        "‖R(t+1)−R(t)‖"
    } else {
        "step"
    };
    println!("Convergence of `{}`:", report.solver);
    println!("  {:>4} {:>14} {:>14}", "t", step, "cost");
    for h in &report.history {
        println!(
            "  {:>4} {:>14.3e} {:>14.3e}",
            h.iteration,
            h.step,
            h.cost.unwrap_or(f64::NAN)
        );
    }
}

fn status_name(s: Status) -> &'static str {
    match s {
        Status::Converged => "converged",
        Status::MaxIterations => "stopped at the iteration limit",
        Status::Diverged => "DIVERGED",
        Status::NumericallySingular => "numerically singular",
    }
}

/// `calibrate`'s JSON: solver, convergence, transforms, mismatch, unobservable directions.
pub fn calibrate_json(scenario: &Scenario, result: &Calibration) -> Value {
    let units = &scenario.units;
    let system = &scenario.problem.system;
    let report = &result.report;
    let transforms: serde_json::Map<String, Value> = system
        .unknowns
        .iter()
        .map(|u| {
            (
                u.name.clone(),
                armcal_scenario::transform_json(
                    &report.values.unknowns[u.id.0],
                    &u.parent_name,
                    units,
                ),
            )
        })
        .collect();
    let mut out = json!({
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
        "history": report.history.iter().map(|h| json!({ "iteration": h.iteration, "step": h.step, "cost": h.cost })).collect::<Vec<_>>(),
    });
    if let Some(m) = &result.mismatch {
        out["mismatch"] = json!({
            "before_mean": units.length_from_si(m.before.mean),
            "before_max": units.length_from_si(m.before.max),
            "after_mean": units.length_from_si(m.after.mean),
            "after_max": units.length_from_si(m.after.max),
        });
    }
    if !system.kinematic_unknowns.is_empty() {
        out["kinematics"] = kinematics_json(scenario, report);
    }
    out
}

/// Each robot's table (the scenario's `links` layout, file units) and, per row, one standard
/// deviation for each parameter the solver estimated.
fn kinematics_json(scenario: &Scenario, report: &armcal_problem::SolveReport) -> Value {
    let units = &scenario.units;
    let system = &scenario.problem.system;
    let mut out = serde_json::Map::new();
    for robot in &system.robots {
        let chain = &report.values.chains[robot.id.0];
        let mut sigma: Vec<serde_json::Map<String, Value>> =
            vec![serde_json::Map::new(); chain.links.len()];
        for (link, param) in chain.parameters() {
            let name = format!("{}.link{}.{}", robot.name, link + 1, param.name());
            if let Some((_, s)) = report.standard_deviations.iter().find(|(n, _)| *n == name) {
                let s = match param {
                    armcal_kinematics::Param::A | armcal_kinematics::Param::D => {
                        units.length_from_si(*s)
                    }
                    _ => units.angle_from_si(*s),
                };
                sigma[link].insert(param.name().into(), json!(s));
            }
        }
        out.insert(
            robot.name.clone(),
            json!({ "links": armcal_scenario::chain_json(chain, units), "sigma": sigma }),
        );
    }
    Value::Object(out)
}

/// `calibrate`'s JSON for one solver plus, when simulated, its `truth_errors`.
fn solver_json(scenario: &Scenario, simulated: Option<&Simulated>, result: &Calibration) -> Value {
    let mut out = calibrate_json(scenario, result);
    if let Some(sim) = simulated {
        let errors: serde_json::Map<String, Value> = armcal_metrics::truth_errors(
            &scenario.problem,
            &result.report.values,
            &sim.truth,
            &result.report.unobservable,
        )
        .into_iter()
        .map(|e| {
            let mut m = serde_json::Map::new();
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
            (e.frame, Value::Object(m))
        })
        .collect();
        out["truth_errors"] = Value::Object(errors);
    }
    out
}

/// `run`'s JSON: the first solver's `calibrate` object plus `truth_errors` and the simulation's
/// counts; with several solvers, `comparison` holds one such object per solver, in order.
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

/// The side-by-side table of `armcal run` with several solvers.
pub fn print_comparison(
    scenario: &Scenario,
    simulated: Option<&Simulated>,
    results: &[Calibration],
) {
    let units = &scenario.units;
    let len = units.length_name();
    println!();
    println!("Comparison of solvers on the same data:");
    let mut header = format!(
        "  {:<16} {:<10} {:>5} {:>10}",
        "solver", "status", "iter", "time (ms)"
    );
    if results.iter().any(|r| r.mismatch.is_some()) {
        header += &format!(
            " {:>16} {:>16}",
            format!("mean after ({len})"),
            format!("max after ({len})")
        );
    }
    if simulated.is_some() {
        for u in &scenario.problem.system.unknowns {
            header += &format!("  {:>28}", format!("{} error", u.name));
        }
    }
    println!("{header}");
    for r in results {
        let report = &r.report;
        let mut line = format!(
            "  {:<16} {:<10} {:>5} {:>10.3}",
            report.solver,
            format!("{:?}", report.status).to_lowercase(),
            report.iterations,
            report.elapsed_secs * 1e3
        );
        if let Some(m) = &r.mismatch {
            line += &format!(
                " {:>16.4} {:>16.4}",
                units.length_from_si(m.after.mean),
                units.length_from_si(m.after.max)
            );
        }
        if let Some(sim) = simulated {
            for e in armcal_metrics::truth_errors(
                &scenario.problem,
                &report.values,
                &sim.truth,
                &report.unobservable,
            ) {
                let rot = e
                    .rot_rad
                    .or(e.axis_rad)
                    .map_or("—".to_string(), |r| format!("{:.2e}°", r.to_degrees()));
                let pos = e
                    .pos_m
                    .or(e.perp_m)
                    .map_or("—".to_string(), |p| format!("{:.2e} mm", p * 1e3));
                line += &format!("  {:>28}", format!("{rot} {pos}"));
            }
        }
        println!("{line}");
    }
}
