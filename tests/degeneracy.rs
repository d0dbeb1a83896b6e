//! The degeneracy catalogue (issue 11, item 4; `docs/robustness.md`): each way the data or the
//! scenario can leave an answer undetermined, reproduced, with the message that names the cause
//! and the parameters affected. (Parallel axes, too few lines, joint limits and huge joint
//! values are in `bad_input.rs`; the hand-eye cases in `crates/cli/tests/handeye_robustness.rs`.)

use armcal::problem::{DataError, SolveError, Solver};

use crate::common::*;

fn zhu2019() -> armcal::zhu2019::Zhu2019 {
    armcal::zhu2019::Zhu2019::new(Default::default()).unwrap()
}

/// The error of loading `table` as a scenario beside the reference.
fn load_error(table: &toml::Table) -> String {
    armcal::scenario::from_str(
        &toml::to_string(table).unwrap(),
        &reference_path(),
        &armcal::default_registry().unwrap(),
    )
    .unwrap_err()
    .to_string()
}

/// Every stop of one line at the same joint values, read with encoder noise: the points lie at
/// one depth, scattered by the noise alone, and the fitted direction would be the noise's.
#[test]
fn a_line_whose_points_lie_at_one_depth_names_the_line_and_the_rotations() {
    let scenario = scenario_from(&reference_table());
    let mut data = simulate(
        &scenario,
        &scenario.simulation.as_ref().unwrap().plan,
        "measurements",
        1,
    )
    .dataset;
    let rows: Vec<usize> = (0..data.rows.len())
        .filter(|i| data.rows[*i].line == 2)
        .collect();
    let first = data.rows[rows[0]].sample.clone();
    for (k, &i) in rows.iter().enumerate() {
        data.rows[i].sample = first.clone();
        // A few µrad of encoder noise: distinct readings of one pose.
        data.rows[i].sample.joints[0][0] += 2e-6 * k as f64;
        data.rows[i].sample.joints[1][2] -= 1e-6 * k as f64;
    }
    let err = zhu2019()
        .solve(&scenario.problem, &data, &scenario.problem.system.nominal)
        .unwrap_err();
    let text = err.to_string();
    assert!(
        matches!(err, SolveError::Data(DataError::BadRow { .. })),
        "{err:?}"
    );
    for expected in [
        "virtual constraint 2 lie at one depth",
        "is not determined",
        "active.base",
        "camera",
        "distinct depths",
    ] {
        assert!(text.contains(expected), "`{expected}` missing from: {text}");
    }
}

/// A stop logged twice counts twice: refused, with both rows named.
#[test]
fn a_stop_logged_twice_is_refused_naming_both_rows() {
    let scenario = scenario_from(&reference_table());
    let mut data = simulate(
        &scenario,
        &scenario.simulation.as_ref().unwrap().plan,
        "measurements",
        1,
    )
    .dataset;
    let copy = data.rows[5].clone();
    data.rows.insert(9, copy);
    let err = scenario.problem.check(&data).unwrap_err();
    let text = err.to_string();
    assert!(
        text.starts_with("simulated row 10: the same stop as simulated row 6"),
        "{text}"
    );
    assert!(text.contains("remove one"), "{text}");
    // Every solver refuses it the same way (the check runs before any solve).
    let result = armcal::pipeline::calibrate(
        &scenario.problem,
        scenario.default_solver().unwrap().solver.as_ref(),
        &data,
        None,
    );
    assert!(result.is_err());
}

/// A scenario whose robots never reach a feasible pose stops after
/// `FIRST_FEASIBLE_WITHIN` candidates with the reason, instead of searching 200,000 (minutes
/// with no output): here the target is carried 50 m from the passive flange.
#[test]
fn a_simulation_that_finds_no_feasible_pose_stops_early_and_says_why() {
    let mut table = reference_table();
    let frames = table.get_mut("frames").unwrap().as_array_mut().unwrap();
    let target = frames
        .iter_mut()
        .find(|f| f.get("name").and_then(|n| n.as_str()) == Some("target"))
        .unwrap();
    target.as_table_mut().unwrap().insert(
        "pose".into(),
        toml::Value::Table(toml::from_str("xyz = [0, 0, 50000]").unwrap()),
    );
    let scenario = scenario_from(&table);
    let plan = &scenario.simulation.as_ref().unwrap().plan;
    let sim = scenario.simulation.as_ref().unwrap();
    let err =
        armcal::pipeline::simulate_blocks(&scenario.problem, &sim.truth, plan, 1, "measurements")
            .unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains(&format!(
            "found only 0 of {} feasible virtual constraints after {} attempts",
            plan.constraints,
            armcal::problem::FIRST_FEASIBLE_WITHIN
        )),
        "{text}"
    );
}

/// An unknown transform that no block's path crosses cannot be determined by any data: the
/// scenario is refused at load, naming it, instead of reporting it "calibrated" at nominal.
#[test]
fn an_unknown_no_constraint_touches_is_refused_at_load() {
    let mut table = reference_table();
    let frames = table.get_mut("frames").unwrap().as_array_mut().unwrap();
    frames.push(toml::Value::Table(
        toml::from_str(
            r#"
            name = "gripper"
            parent = "passive.flange"
            pose = { xyz = [0, 0, 120] }
            unknown = true
            "#,
        )
        .unwrap(),
    ));
    let err = load_error(&table);
    for expected in [
        "unknown transform `gripper` (passive.flange → gripper) lies on no constraint block's path",
        "no data can determine it",
    ] {
        assert!(err.contains(expected), "`{expected}` missing from: {err}");
    }
}

/// A prismatic joint's offset is its `d`, a length: an angle prior on it is refused, naming
/// the key, rather than applied to nothing (or, worse, read as a length).
#[test]
fn a_rotation_prior_on_a_prismatic_joint_offset_is_refused_naming_the_key() {
    let mut table = reference_table();
    let robots = table.get_mut("robots").unwrap().as_array_mut().unwrap();
    let passive = robots[1].as_table_mut().unwrap();
    let links = passive.get_mut("links").unwrap().as_array_mut().unwrap();
    let first = links[0].as_table_mut().unwrap();
    first.insert("joint".into(), toml::Value::String("prismatic".into()));
    first.insert(
        "limits".into(),
        toml::Value::Array(vec![toml::Value::Float(0.0), toml::Value::Float(300.0)]),
    );
    passive.insert(
        "calibrate".into(),
        toml::Value::Array(vec![toml::Value::Table(
            toml::from_str(
                r#"links = [1]
parameters = ["d"]
prior = { angle = 0.1 }"#,
            )
            .unwrap(),
        )]),
    );
    let err = load_error(&table);
    for expected in [
        "robots[1].calibrate[0].prior.angle",
        "no parameter selected by this entry is an angle (alpha, theta, beta;",
    ] {
        assert!(err.contains(expected), "`{expected}` missing from: {err}");
    }
}

/// A camera 1e300 mm from its flange (a typo, or a length in the wrong unit) is refused at
/// load, naming the key; it sent the simulation's inverse kinematics after an unreachable
/// target for minutes, and a solve from such a nominal ended `converged` with an infinite cost.
#[test]
fn an_absurd_translation_is_refused_at_load_naming_the_key() {
    let text = std::fs::read_to_string(root().join("scenarios/axxb_dual_reinovo.toml"))
        .unwrap()
        .replace(
            "[[1, 0, 0, -60], [0, 1, 0, 60]",
            "[[1, 0, 0, 1e300], [0, 1, 0, 60]",
        );
    let err = armcal::scenario::from_str(
        &text,
        &root().join("scenarios/axxb_dual_reinovo.toml"),
        &armcal::default_registry().unwrap(),
    )
    .unwrap_err()
    .to_string();
    for expected in [
        "frames[1].pose.matrix",
        "a translation of 1e300 mm is beyond any robot cell: at most 1e7 mm (10 km)",
    ] {
        assert!(err.contains(expected), "`{expected}` missing from: {err}");
    }
}
