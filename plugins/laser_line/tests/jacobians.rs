//! The analytic `linearize` against `armcal_problem::finite_differences`, on the reference
//! system: at the nominal and at the true values, with the kinematics of both robots unknown,
//! and with an unknown on the detector side of the path (walked backwards).

mod common;

use armcal_geometry::{Vector6, se3};
use armcal_graph::Values;
use armcal_problem::{Constraint, Linearization, Row, System, finite_differences};
use common::*;

fn max_abs(m: &nalgebra::DMatrix<f64>) -> f64 {
    m.iter().fold(0.0, |a, v| a.max(v.abs()))
}

/// Every block of the analytic linearisation equals the finite-difference one within 1e-6 of
/// its largest entry (central differences with h = 1e-6 are good to ~1e-9 here).
fn assert_matches(
    c: &dyn Constraint,
    system: &System,
    values: &Values,
    row: &Row,
    kinematics: bool,
) {
    let analytic: Linearization = c.linearize(system, values, row, kinematics).unwrap();
    let numeric = finite_differences(c, system, values, row, kinematics).unwrap();
    for (a, n) in analytic.residual.iter().zip(&numeric.residual) {
        assert!((a - n).abs() < 1e-15, "residuals differ: {a} vs {n}");
    }
    for (id, n) in &numeric.unknowns {
        let zero = nalgebra::DMatrix::zeros(2, 6);
        let a = analytic
            .unknowns
            .iter()
            .find(|(i, _)| i == id)
            .map_or(&zero, |(_, m)| m);
        let err = max_abs(&(a - n));
        assert!(
            err <= 1e-6 * max_abs(n).max(1e-3),
            "unknown {id:?}: {err:e}\nanalytic {a}\nnumeric {n}"
        );
    }
    assert_eq!(analytic.chains.len(), if kinematics { 2 } else { 0 });
    for (robot, n) in &numeric.chains {
        let a = &analytic.chains.iter().find(|(r, _)| r == robot).unwrap().1;
        let err = max_abs(&(a - n));
        assert!(
            err <= 1e-6 * max_abs(n).max(1e-3),
            "robot {robot:?}: {err:e}\nanalytic {a}\nnumeric {n}"
        );
    }
}

#[test]
fn transforms_at_nominal_and_truth() {
    let s = reference();
    let data = simulate_plan(&s, &plan(2, 3), "jacobians", 1);
    let c = s.problem.constraints[0].as_ref();
    let system = &s.problem.system;
    for values in [&system.nominal, truth(&s)] {
        for row in &data.rows {
            assert_matches(c, system, values, row, false);
        }
    }
}

#[test]
fn with_the_kinematics_of_both_robots_unknown() {
    let mut t = reference_table();
    for robot in t["robots"].as_array_mut().unwrap() {
        let calibrate: toml::Value =
            toml::from_str::<toml::Table>("c = [{}]").unwrap()["c"].clone();
        robot
            .as_table_mut()
            .unwrap()
            .insert("calibrate".into(), calibrate);
    }
    let s = scenario(&t);
    let system = &s.problem.system;
    assert_eq!(system.kinematic_unknowns.len(), 56);
    let data = simulate_plan(&s, &plan(2, 2), "jacobians", 2);
    let c = s.problem.constraints[0].as_ref();
    for row in &data.rows {
        assert_matches(c, system, &system.nominal, row, true);
    }
}

#[test]
fn with_an_unknown_detector_mount_and_moved_values() {
    let mut t = reference_table();
    let frames = t["frames"].as_array_mut().unwrap();
    let detector = frames
        .iter_mut()
        .find(|f| f["name"].as_str() == Some("detector"))
        .unwrap();
    detector
        .as_table_mut()
        .unwrap()
        .insert("unknown".into(), true.into());
    let s = scenario(&t);
    let system = &s.problem.system;
    assert_eq!(system.unknowns.len(), 3);
    let data = simulate_plan(&s, &plan(2, 2), "jacobians", 3);
    let c = s.problem.constraints[0].as_ref();
    // Away from both the nominal and the true values, with every unknown moved.
    let mut values = truth(&s).clone();
    for (k, u) in values.unknowns.iter_mut().enumerate() {
        let f = k as f64 + 1.0;
        *u = se3::plus(
            u,
            &Vector6::new(0.01 * f, -0.02, 0.015, 0.003, -0.002 * f, 0.004),
        );
    }
    for row in &data.rows {
        assert_matches(c, system, &values, row, false);
    }
}
