//! Every analytic residual Jacobian matches central finite differences.

use armcal::problem::{Constraint, Linearization, finite_differences};

use crate::common::{reference_table, scenario_from, simulate};

fn relative_error(a: &Linearization, b: &Linearization) -> f64 {
    let mut worst: f64 = 0.0;
    let pairs = a
        .unknowns
        .iter()
        .map(|(id, m)| (m, &b.unknowns.iter().find(|(j, _)| j == id).unwrap().1));
    let chains = a
        .chains
        .iter()
        .map(|(id, m)| (m, &b.chains.iter().find(|(j, _)| j == id).unwrap().1));
    for (x, y) in pairs.chain(chains) {
        let scale = y.norm().max(1e-3);
        worst = worst.max((x - y).norm() / scale);
    }
    worst
}

#[test]
fn optical_axis_jacobians_match_finite_differences() {
    let scenario = scenario_from(&reference_table());
    let sim = scenario.simulation.as_ref().unwrap();
    let data = simulate(&scenario, &sim.plan, "measurements", 4).dataset;
    let c: &dyn Constraint = scenario.problem.constraints[0].as_ref();
    // At the nominal values and at the truth (residuals far from and near zero).
    for values in [&scenario.problem.system.nominal, &sim.truth] {
        for row in data.rows.iter().step_by(3) {
            let analytic = c
                .linearize(&scenario.problem.system, values, row, true)
                .unwrap();
            let numeric =
                finite_differences(c, &scenario.problem.system, values, row, true).unwrap();
            for (a, n) in analytic.residual.iter().zip(&numeric.residual) {
                assert!((a - n).abs() < 1e-15, "residuals differ");
            }
            // Unknowns and chains not on the path have zero numeric Jacobians.
            for (id, m) in &numeric.unknowns {
                if !analytic.unknowns.iter().any(|(j, _)| j == id) {
                    assert!(m.norm() < 1e-9);
                }
            }
            let err = relative_error(&analytic, &numeric);
            assert!(err < 1e-6, "relative Jacobian error {err:e}");
        }
    }
}
