//! Gross outliers (issue 11, item 6): one stop in ten an alignment failure 20 mm off the axis
//! (`scenarios/zhu2019_dual_reinovo_outliers.toml`). `lm` with the block's Cauchy loss recovers
//! the truth within 3σ of its result on the same scenario without outliers, and its verdict
//! lists exactly the failed stops as down-weighted; the paper's method, which has no loss,
//! reports its result as inconsistent data.

use armcal::geometry::se3;
use armcal::pipeline::{VerdictKind, calibrate};
use armcal::problem::{Dataset, Status, row_fits};
use armcal::scenario::Scenario;

use crate::common::*;

fn outliers_path() -> std::path::PathBuf {
    root().join("scenarios/zhu2019_dual_reinovo_outliers.toml")
}

fn load(text: &str) -> Scenario {
    armcal::scenario::from_str(text, &outliers_path(), &armcal::default_registry().unwrap())
        .unwrap()
}

fn data(scenario: &Scenario) -> Dataset {
    armcal::pipeline::simulate(scenario)
        .unwrap()
        .measurements
        .dataset
}

fn robust_lm(scenario: &Scenario) -> &dyn armcal::problem::Solver {
    scenario
        .solvers
        .iter()
        .find(|e| e.solver.label() == "lm (Cauchy loss, from nominal)")
        .unwrap()
        .solver
        .as_ref()
}

#[test]
fn robust_lm_recovers_the_clean_result_and_names_the_failed_stops() {
    let text = std::fs::read_to_string(outliers_path()).unwrap();
    let scenario = load(&text);
    let clean = load(&text.replace("outliers = { fraction = 0.1, offset = 20 }", ""));
    assert!(clean.text.len() < scenario.text.len());
    let (dirty_data, clean_data) = (data(&scenario), data(&clean));

    // The failed stops, known from the truth: their residual there is hundreds of σ.
    let truth = truth(&scenario);
    let failed: Vec<usize> = row_fits(&scenario.problem, &dirty_data, truth)
        .iter()
        .enumerate()
        .filter(|(_, f)| f.squared.sqrt() > 100.0)
        .map(|(i, _)| i)
        .collect();
    assert!(
        (2..=10).contains(&failed.len()),
        "{} failed stops of {}",
        failed.len(),
        dirty_data.rows.len()
    );

    let dirty = calibrate(&scenario.problem, robust_lm(&scenario), &dirty_data, None).unwrap();
    let reference = calibrate(&clean.problem, robust_lm(&clean), &clean_data, None).unwrap();
    assert_eq!(reference.report.status, Status::Converged);
    assert_eq!(dirty.report.status, Status::Converged);
    assert_eq!(
        dirty.verdict.kind,
        VerdictKind::Trustworthy,
        "{}",
        dirty.verdict.summary
    );
    // Left out of the χ² test: the failed stops, and perhaps a clean one beyond 3σ.
    let left_out = dirty.report.consistency.unwrap().outliers;
    assert!(
        (failed.len()..=failed.len() + 2).contains(&left_out),
        "{left_out} left out, {} failed",
        failed.len()
    );
    // Every failed stop is down-weighted (a clean row beyond 3σ may be too).
    let down: Vec<usize> = dirty.verdict.downweighted.iter().map(|w| w.row).collect();
    assert!(
        failed.iter().all(|i| down.contains(i)),
        "{failed:?} vs {down:?}"
    );
    assert!(down.len() <= failed.len() + 2, "{down:?}");
    assert!(
        dirty
            .verdict
            .summary
            .contains("down-weighted by the robust loss")
    );

    // Within 3σ (the clean solve's) of the clean result, coordinate by coordinate.
    let sigma: std::collections::BTreeMap<_, _> = reference
        .report
        .standard_deviations
        .iter()
        .cloned()
        .collect();
    for u in &scenario.problem.system.unknowns {
        let d = se3::minus(
            &dirty.report.values.unknowns[u.id.0],
            &reference.report.values.unknowns[u.id.0],
        );
        for (k, c) in ["rot_x", "rot_y", "rot_z", "pos_x", "pos_y", "pos_z"]
            .iter()
            .enumerate()
        {
            let Some(s) = sigma.get(&format!("{}.{c}", u.name)) else {
                continue;
            };
            assert!(
                d[k].abs() <= 3.0 * s,
                "{}.{c}: {:.3e} from the clean result, σ {:.3e}",
                u.name,
                d[k],
                s
            );
        }
    }

    // The paper's method has no loss: its result is inconsistent data, not "converged".
    let paper = scenario.default_solver().unwrap();
    assert_eq!(paper.name, "zhu2019");
    let result = calibrate(&scenario.problem, paper.solver.as_ref(), &dirty_data, None).unwrap();
    assert_eq!(result.report.status, Status::Inconsistent);
    assert_eq!(
        result.verdict.kind,
        VerdictKind::InconsistentData,
        "{}",
        result.verdict.summary
    );
    assert!(result.verdict.downweighted.is_empty());
}
