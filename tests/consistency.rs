//! A solve whose misfit is far above the noise the scenario states ends `inconsistent`, not
//! `converged`, whatever its step criteria say.

use armcal::problem::Status;

use crate::common::{reference_table, scenario_from, simulate};

/// The data come from a system whose feature point sits 40 mm further out on the passive
/// flange than the scenario says: every solver fits the wrong model and must say so.
#[test]
fn a_target_40_mm_from_its_stated_pose_is_inconsistent() {
    let mut moved = reference_table();
    let frames = moved["frames"].as_array_mut().unwrap();
    let target = frames
        .iter_mut()
        .find(|f| f["name"].as_str() == Some("target"))
        .unwrap()
        .as_table_mut()
        .unwrap();
    target.insert(
        "pose".into(),
        toml::from_str::<toml::Table>("p = { xyz = [0, 0, 90] }").unwrap()["p"].clone(),
    );
    let truth_scenario = scenario_from(&moved);
    let sim = truth_scenario.simulation.as_ref().unwrap();
    let data = simulate(&truth_scenario, &sim.plan, "measurements", sim.seed).dataset;

    // The reference scenario as written (target at 50 mm) with `lm` beside `zhu2019`.
    let mut table = reference_table();
    table["solvers"]
        .as_array_mut()
        .unwrap()
        .push(toml::Value::Table(toml::from_str("name = \"lm\"").unwrap()));
    let stated = scenario_from(&table);
    for entry in &stated.solvers {
        let report = entry
            .solver
            .solve(&stated.problem, &data, &stated.problem.system.nominal)
            .unwrap();
        let c = report.consistency.unwrap();
        assert_eq!(
            report.status,
            Status::Inconsistent,
            "{}: χ² {:.1} over {} dof (bound {:.1})",
            report.solver,
            c.statistic,
            c.dof,
            c.threshold
        );
        assert!(!c.consistent && c.statistic > 10.0 * c.threshold, "{c:?}");
    }

    // On data from the stated system `lm` is consistent and converges; the paper's method,
    // which does not reach the noise floor, stays within a few times the bound (χ² 1.75× it at
    // seed 2019), far from the model error's more than 10×.
    let sim = stated.simulation.as_ref().unwrap();
    let data = simulate(&stated, &sim.plan, "measurements", sim.seed).dataset;
    for entry in &stated.solvers {
        let report = entry
            .solver
            .solve(&stated.problem, &data, &stated.problem.system.nominal)
            .unwrap();
        let c = report.consistency.unwrap();
        if report.solver == "lm" {
            assert_eq!(report.status, Status::Converged, "{}", report.solver);
            assert!(c.consistent);
        } else {
            assert!(c.statistic < 3.0 * c.threshold, "{}: {c:?}", report.solver);
        }
    }
}
