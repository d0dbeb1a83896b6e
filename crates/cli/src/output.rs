//! What `armcal run` and `armcal calibrate` print (their JSON is the pipeline's).

use armcal_geometry::Vector3;
use armcal_metrics::Subject;
use armcal_pipeline::{Calibration, Simulated};
use armcal_problem::{Dataset, Status};
use armcal_scenario::Scenario;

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
    let digits = length_digits(units);
    let system = &scenario.problem.system;
    let report = &result.report;
    outln!("scenario: {} ({})", scenario.name, scenario.path.display());
    outln!("verdict ({}): {}", report.solver, result.verdict.summary);
    print_reduced(scenario);
    if let Some(sim) = simulated {
        let blocks = scenario.problem.constraints.len();
        outln!(
            "simulated: {}{} virtual constraints × {} points (seed {}), {} candidate poses rejected as unreachable",
            if blocks > 1 {
                format!("{blocks} blocks, ")
            } else {
                String::new()
            },
            sim.plan.constraints,
            sim.plan.points_per_constraint,
            sim.seed,
            sim.measurements.rejected
        );
    }
    outln!(
        "data: {} rows in {} virtual constraints",
        data.rows.len(),
        data.line_count()
    );
    outln!();
    outln!(
        "solver `{}`: {} after {} iterations ({}), {:.3} ms",
        report.solver,
        status_name(report.status),
        report.iterations,
        report.termination,
        report.elapsed_secs * 1e3
    );
    if let Some(c) = &report.consistency {
        let verdict = if c.consistent {
            "consistent with the stated noise"
        } else if c.statistic <= 2.0 * c.threshold {
            "above the bound of the stated noise: a model error, misassigned rows, too small a stated σ, or an estimator that does not reach the noise floor (refine with `lm`; rarely, chance)"
        } else {
            "far above the stated noise: the model, the data or the stated σ is wrong"
        };
        outln!(
            "misfit: χ² = {:.4} over {} degrees of freedom ({:.3} per degree; {:.1}% bound {:.4}): {verdict}",
            c.statistic,
            c.dof,
            c.reduced(),
            100.0 * (1.0 - c.level),
            c.threshold
        );
    }
    if let Some(r) = &report.residuals {
        outln!(
            "residuals: RMS {:.4} of the whitened data rows (≈ 1 when the stated noise is right), over {} rows",
            r.rms,
            r.rows
        );
    }
    outln!();
    print_transforms(scenario, report);
    outln!();
    // The paper's tables report these quantities for its optical-axis cell only.
    let paper = scenario
        .problem
        .constraints
        .iter()
        .any(|b| b.kind() == "optical_axis");
    outln!(
        "Estimated errors (estimate − nominal){}:",
        if paper {
            ", as in the paper's Tables 3 and 4"
        } else {
            ""
        }
    );
    let truth = simulated.map(|s| &s.truth);
    outln!(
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
    for c in armcal_pipeline::changes(system, report, truth) {
        let mut rows: Vec<TableRow<'_>> = Vec::new();
        if c.axis_only {
            rows.push((
                "Δz (z axis, parent frame)",
                c.estimate.delta_z,
                c.truth.map(|t| t.delta_z),
            ));
        } else {
            rows.push((
                "ω (rad, R_cp·Exp(ω))",
                c.estimate.omega,
                c.truth.map(|t| t.omega),
            ));
        }
        let to_len = |v: Vector3<f64>| v.map(|x| units.length_from_si(x));
        let p_label = format!("Δp ({len}, parent frame)");
        rows.push((
            &p_label,
            to_len(c.estimate.delta_p),
            c.truth.map(|t| to_len(t.delta_p)),
        ));
        for (label, v, t) in rows {
            let truth_cols = t.map_or(String::new(), |t| {
                let prec = if label.starts_with("Δp") { digits } else { 4 };
                format!("   | {:>9.prec$} {:>10.prec$} {:>10.prec$}", t.x, t.y, t.z)
            });
            outln!(
                "  {:<16} {:<28} {:>10.prec$} {:>10.prec$} {:>10.prec$}{}",
                c.frame,
                label,
                v.x,
                v.y,
                v.z,
                truth_cols,
                prec = if label.starts_with("Δp") { digits } else { 4 }
            );
        }
    }
    if !report.provenance.is_empty() {
        outln!();
        outln!("Where the estimates come from:");
        for (what, from) in &report.provenance {
            outln!("  {what:<24} {from}");
        }
    }
    if !report.unobservable.is_empty() {
        outln!();
        outln!("Not determined by these data (kept at nominal):");
        for u in &report.unobservable {
            match u.direction {
                Some(_) => outln!("  {:<22} {}", u.parameter, u.description),
                None => outln!("  {}   (these parameters trade off)", u.parameter),
            }
        }
    }
    if let Some(m) = &result.mismatch {
        outln!();
        let line = |before: &armcal_metrics::Summary, after: &armcal_metrics::Summary| {
            format!(
                "before: mean {:.d3$} {len}, max {:.d3$} {len}   after: mean {:.d4$} {len}, max {:.d4$} {len}   reduction of the mean: {:.2}%",
                units.length_from_si(before.mean),
                units.length_from_si(before.max),
                units.length_from_si(after.mean),
                units.length_from_si(after.max),
                100.0 * (1.0 - after.mean / before.mean),
                d3 = digits - 1,
                d4 = digits
            )
        };
        if let [only] = m.blocks.as_slice() {
            outln!("Validation mismatch ({}):", only.meaning);
            outln!("  {}", line(&m.before, &m.after));
        } else {
            outln!("Validation mismatch, per block:");
            for b in &m.blocks {
                outln!(
                    "  {:<16} {}   ({})",
                    b.block,
                    line(&b.before, &b.after),
                    b.meaning
                );
            }
        }
    }
    if let Some(t) = truth {
        outln!();
        outln!("Errors against the truth:");
        for e in result.truth_errors(&scenario.problem, t) {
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
            if e.subject == Subject::HeldForGauge {
                parts.push("held for the gauge: not an estimate".into());
            }
            outln!("  {:<16} {}", e.name(), parts.join(", "));
        }
    }
    outln!();
    let step = if report.termination.reason == "rotation_step" {
        "‖R(t+1)−R(t)‖"
    } else {
        "step"
    };
    outln!("Convergence of `{}`:", report.solver);
    outln!("  {:>4} {:>14} {:>14}", "t", step, "cost");
    for h in &report.history {
        outln!(
            "  {:>4} {:>14.3e} {:>14.3e}",
            h.iteration,
            h.step,
            h.cost.unwrap_or(f64::NAN)
        );
    }
}

/// The status as the JSON writes it (`max_iterations`).
/// Decimals that show a length to 0.1 µm in the scenario's unit: 4 in mm, 7 in m (a
/// sub-millimetre mismatch in metres must not print as 0.000).
fn length_digits(units: &armcal_problem::Units) -> usize {
    let per_unit = units.length_to_si(1.0);
    (per_unit / 1e-7).log10().round().max(0.0) as usize
}

/// Each calibrated transform itself, `parent_from_child`: the translation in the scenario's
/// length unit, the rotation as a unit quaternion (w, x, y, z) and as roll, pitch, yaw in its
/// angle unit.
fn print_transforms(scenario: &Scenario, report: &armcal_problem::SolveReport) {
    let units = &scenario.units;
    let (len, ang) = (units.length_name(), units.angle_name());
    let digits = length_digits(units);
    outln!(
        "Calibrated transforms (parent_from_child; xyz in {len}, quaternion w x y z, rpy in {ang}):"
    );
    for u in &scenario.problem.system.unknowns {
        let t = &report.values.unknowns[u.id.0];
        let p = t.translation.vector.map(|x| units.length_from_si(x));
        let q = t.rotation.quaternion();
        let [roll, pitch, yaw] = armcal_geometry::pose::rpy(t);
        outln!(
            "  {}_from_{}: xyz = [{:.digits$}, {:.digits$}, {:.digits$}], q = [{:.8}, {:.8}, {:.8}, {:.8}], rpy = [{:.6}, {:.6}, {:.6}]",
            u.parent_name,
            u.name,
            p.x,
            p.y,
            p.z,
            q.w,
            q.i,
            q.j,
            q.k,
            units.angle_from_si(roll),
            units.angle_from_si(pitch),
            units.angle_from_si(yaw)
        );
    }
}

fn status_key(s: Status) -> String {
    serde_json::to_value(s)
        .ok()
        .and_then(|v| v.as_str().map(String::from))
        .unwrap_or_default()
}

fn status_name(s: Status) -> &'static str {
    match s {
        Status::Converged => "converged",
        Status::MaxIterations => "stopped at the iteration limit",
        Status::Diverged => "DIVERGED",
        Status::NumericallySingular => "numerically singular",
        Status::Inconsistent => "INCONSISTENT with the stated noise",
    }
}

/// The side-by-side table of `armcal run` with several solvers.
pub fn print_comparison(
    scenario: &Scenario,
    simulated: Option<&Simulated>,
    results: &[Calibration],
) {
    let units = &scenario.units;
    let len = units.length_name();
    outln!();
    outln!("Comparison of solvers on the same data:");
    let mut header = format!(
        "  {:<16} {:<18} {:<10} {:>5} {:>10}",
        "solver", "verdict", "status", "iter", "time (ms)"
    );
    if results.iter().any(|r| r.mismatch.is_some()) {
        header += &format!(
            " {:>16} {:>16}",
            format!("mean after ({len})"),
            format!("max after ({len})")
        );
    }
    if let (Some(sim), Some(first)) = (simulated, results.first()) {
        // The entries of the rows below: every unknown, and a gauge's combinations.
        for e in first.truth_errors(&scenario.problem, &sim.truth) {
            header += &format!("  {:>28}", format!("{} error", e.name()));
        }
    }
    outln!("{header}");
    for r in results {
        let report = &r.report;
        let mut line = format!(
            "  {:<16} {:<18} {:<10} {:>5} {:>10.3}",
            report.solver,
            r.verdict.kind.words(),
            status_key(report.status),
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
            for e in r.truth_errors(&scenario.problem, &sim.truth) {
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
        outln!("{line}");
    }
}

/// The selected kinematic parameters left at their file values because they repeat others.
fn print_reduced(scenario: &Scenario) {
    const SHOWN: usize = 3;
    let reduced = &scenario.reduced_parameters;
    if reduced.is_empty() || scenario.problem.system.kinematic_unknowns.is_empty() {
        return;
    }
    let shown: Vec<String> = reduced
        .iter()
        .take(SHOWN)
        .map(|r| format!("{} ≡ {}", r.name, r.same_as))
        .collect();
    let more = reduced.len().saturating_sub(SHOWN);
    outln!(
        "kinematics: {} selected parameters left at the file's values, each repeating others: {}{}",
        reduced.len(),
        shown.join("; "),
        if more > 0 {
            format!("; and {more} more (JSON `kinematics.<robot>.reduced`)")
        } else {
            String::new()
        }
    );
}

#[cfg(test)]
mod tests {
    use armcal_problem::{AngleUnit, LengthUnit, Units};

    #[test]
    fn lengths_keep_a_tenth_of_a_micrometre_in_either_unit() {
        let units = |length| Units {
            length,
            angle: AngleUnit::Deg,
        };
        assert_eq!(super::length_digits(&units(LengthUnit::Mm)), 4);
        assert_eq!(super::length_digits(&units(LengthUnit::M)), 7);
    }
}
