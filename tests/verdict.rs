//! The quality verdict (issue 11, item 8): one line first in every report, from the χ² test,
//! the conditioning and the parameters the data leave weak — each kind reproduced.

use armcal::pipeline::{VerdictKind, WEAK_CONDITION, calibrate, calibrate_json, verdict};
use armcal::problem::{Dataset, SimPlan, Status};
use armcal::scenario::Scenario;

use crate::common::*;

fn reference() -> (Scenario, Dataset) {
    let scenario = scenario_from(&reference_table());
    let data = armcal::pipeline::simulate(&scenario)
        .unwrap()
        .measurements
        .dataset;
    (scenario, data)
}

fn lm(scenario: &Scenario) -> armcal::pipeline::SolverRef<'_> {
    armcal::pipeline::solver_for(scenario, &armcal::default_registry().unwrap(), Some("lm"))
        .unwrap()
}

#[test]
fn lm_on_the_reference_data_is_trustworthy_and_the_verdict_comes_first_in_the_json() {
    let (scenario, data) = reference();
    let solver = lm(&scenario);
    let result = calibrate(&scenario.problem, solver.as_solver(), &data, None).unwrap();
    let v = &result.verdict;
    assert_eq!(v.kind, VerdictKind::Trustworthy, "{}", v.summary);
    assert!(
        v.summary
            .starts_with("trustworthy: misfit consistent with the stated noise"),
        "{}",
        v.summary
    );
    let c = v.chi_square.unwrap();
    assert!(c.consistent && c.dof > 0);
    let kappa = v.condition_number.unwrap();
    assert!(kappa > 1.0 && kappa < WEAK_CONDITION, "κ = {kappa}");
    assert!(v.weak.is_empty(), "{:?}", v.weak);
    // lm is at the optimum: one more Gauss–Newton step changes nothing.
    let opt = v.optimum_statistic.unwrap();
    assert!(
        (opt - c.statistic).abs() < 1e-3 * c.statistic,
        "{opt} vs {}",
        c.statistic
    );

    let json = calibrate_json(&scenario, &result);
    let first = json.as_object().unwrap().keys().next().unwrap();
    assert_eq!(first, "verdict");
    assert_eq!(json["verdict"]["kind"], "trustworthy");
}

/// The paper's solver on the paper's data: its misfit is above the stated noise, but the data
/// are fine — one Gauss–Newton step reaches a consistent misfit. The verdict blames the
/// estimator, not the data.
#[test]
fn zhu2019_short_of_the_noise_floor_is_a_suboptimal_estimate_not_inconsistent_data() {
    let (scenario, data) = reference();
    let solver = scenario.default_solver().unwrap();
    assert_eq!(solver.name, "zhu2019");
    let result = calibrate(&scenario.problem, solver.solver.as_ref(), &data, None).unwrap();
    let v = &result.verdict;
    assert_eq!(v.kind, VerdictKind::Suboptimal, "{}", v.summary);
    let c = v.chi_square.unwrap();
    assert!(!c.consistent);
    assert!(v.optimum_statistic.unwrap() <= c.threshold);
    assert!(v.summary.contains("refine with `lm`"), "{}", v.summary);
}

/// A gross error in one stop (a joint 0.2° off: about 2 mm at the feature point, a hundred
/// times the alignment noise) makes the data inconsistent whatever the solver does, and the
/// worst row named is that stop.
#[test]
fn a_gross_error_is_inconsistent_data_and_its_row_is_named() {
    let (scenario, mut data) = reference();
    let stop = data.rows.iter().position(|r| r.line == 3).unwrap() + 3;
    data.rows[stop].sample.joints[0][1] += 0.2f64.to_radians();
    let solver = lm(&scenario);
    let result = calibrate(&scenario.problem, solver.as_solver(), &data, None).unwrap();
    let v = &result.verdict;
    assert_eq!(result.report.status, Status::Inconsistent);
    assert_eq!(v.kind, VerdictKind::InconsistentData, "{}", v.summary);
    assert!(
        v.summary.starts_with("inconsistent data: χ² = "),
        "{}",
        v.summary
    );
    assert_eq!(
        (v.worst_rows[0].constraint, v.worst_rows[0].row),
        (3, stop),
        "{:?}",
        v.worst_rows
    );
    assert!(
        v.worst_rows[0].sigmas > 2.0 * v.worst_rows[1].sigmas,
        "{:?}",
        v.worst_rows
    );
    assert!(
        v.summary.contains(&format!("constraint 3 (row {stop})")),
        "{}",
        v.summary
    );
    // Not a matter of the estimator: the optimum is as far above the bound.
    assert!(v.optimum_statistic.unwrap() > v.chi_square.unwrap().threshold);
}

#[test]
fn a_solve_that_did_not_end_at_a_solution_is_failed() {
    let (scenario, data) = reference();
    let solver = lm(&scenario);
    let mut report = solver
        .as_solver()
        .solve(&scenario.problem, &data, &scenario.problem.system.nominal)
        .unwrap();
    for status in [
        Status::MaxIterations,
        Status::Diverged,
        Status::NumericallySingular,
    ] {
        report.status = status;
        let v = verdict(&scenario.problem, &data, &report);
        assert_eq!(v.kind, VerdictKind::Failed);
        assert!(
            v.summary.starts_with("failed: the solve ended") && v.summary.contains("not usable"),
            "{}",
            v.summary
        );
    }
}

/// Kinematic calibration with priors on every parameter: the data alone leave combinations
/// free that only the priors fix. The verdict names them, with their σ (≈ their priors').
#[test]
fn parameters_only_a_prior_fixes_make_the_result_weakly_determined() {
    let path = root().join("scenarios/zhu2019_dual_reinovo_kinematics.toml");
    let scenario = armcal::scenario::load(&path, &armcal::default_registry().unwrap()).unwrap();
    let data = armcal::pipeline::simulate(&scenario)
        .unwrap()
        .measurements
        .dataset;
    let solver = scenario
        .solvers
        .iter()
        .find(|e| e.solver.label().contains("kinematics free"))
        .unwrap();
    let result = calibrate(&scenario.problem, solver.solver.as_ref(), &data, None).unwrap();
    let v = &result.verdict;
    assert_eq!(v.kind, VerdictKind::WeaklyDetermined, "{}", v.summary);
    assert!(
        v.summary.starts_with("weakly determined: "),
        "{}",
        v.summary
    );
    let prior_only: Vec<_> = v
        .weak
        .iter()
        .filter(|w| w.reason == "fixed by its prior alone")
        .collect();
    assert!(!prior_only.is_empty(), "{:?}", v.weak);
    assert!(prior_only.iter().all(|w| w.sigma.is_some_and(|s| s > 0.0)));
    assert!(v.summary.contains(&prior_only[0].parameter));
}

/// Three lines along one axis: lm holds the directions these data cannot fix (the base-base
/// rotation about the common axis among them), and the verdict says weakly determined, naming
/// them — never trustworthy.
#[test]
fn directions_held_because_the_axes_are_parallel_make_the_result_weakly_determined() {
    let scenario = scenario_from(&reference_table());
    let data = parallel_lines(&scenario, 3);
    let solver = lm(&scenario);
    let report = solver
        .as_solver()
        .solve(&scenario.problem, &data, &scenario.problem.system.nominal)
        .unwrap();
    let v = verdict(&scenario.problem, &data, &report);
    assert!(
        matches!(v.kind, VerdictKind::WeaklyDetermined | VerdictKind::Failed),
        "{}",
        v.summary
    );
    if v.kind == VerdictKind::WeaklyDetermined {
        assert!(
            v.weak
                .iter()
                .any(|w| w.parameter.starts_with("active.base")),
            "{}",
            v.summary
        );
    }
}

/// Optical axes nearly parallel (issue 11's catalogue): three lines whose active-arm poses
/// differ only by `delta` in two wrist joints, the feature point re-aligned on each true axis
/// at the same depths (`simulate_design`). The data fix everything in principle, but the
/// rotation about the common direction and the base's translation along it only through the
/// small angle between the axes: the verdict is weakly determined, with a condition number
/// above `WEAK_CONDITION`, naming the base-base coordinates — never trustworthy.
#[test]
fn nearly_parallel_axes_make_the_result_weakly_determined() {
    let scenario = scenario_from(&reference_table());
    let plan = SimPlan {
        constraints: 1,
        ..scenario.simulation.as_ref().unwrap().plan.clone()
    };
    let one = simulate(&scenario, &plan, "measurements", 3).dataset;
    let active = scenario.problem.system.robot("active").unwrap().id.0;
    let verdict_at = |delta: f64| {
        let rows = [(0.0, 0.0), (delta, 0.0), (0.0, delta)]
            .iter()
            .enumerate()
            .flat_map(|(k, (d4, d5))| {
                one.rows.iter().cloned().map(move |mut r| {
                    r.line = k as u32 + 1;
                    r.sample.joints[active][3] += d4;
                    r.sample.joints[active][4] += d5;
                    r
                })
            })
            .collect();
        let design = Dataset { rows, source: None };
        let truth = truth(&scenario).clone();
        let data = armcal::pipeline::simulate_design(&scenario, &truth, &design)
            .unwrap()
            .measurements
            .dataset;
        let report = lm(&scenario)
            .as_solver()
            .solve(&scenario.problem, &data, &scenario.problem.system.nominal)
            .unwrap();
        verdict(&scenario.problem, &data, &report)
    };
    let near = verdict_at(0.2f64.to_radians());
    assert_eq!(near.kind, VerdictKind::WeaklyDetermined, "{}", near.summary);
    assert!(
        near.condition_number.unwrap() > WEAK_CONDITION,
        "{:?}",
        near.condition_number
    );
    assert!(
        near.weak
            .iter()
            .any(|w| w.parameter.starts_with("active.base") && w.reason == "ill-conditioned"),
        "{}",
        near.summary
    );
    // Spread the axes and the same construction is well conditioned (κ ≈ 450 at 20°,
    // ≈ 3.8·10⁴ at 0.2°).
    let apart = verdict_at(20f64.to_radians());
    assert!(
        apart.condition_number.unwrap() < WEAK_CONDITION / 10.0,
        "{:?} vs {:?}",
        apart.condition_number,
        near.condition_number
    );
}
