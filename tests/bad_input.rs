//! Bad input gives a clear error, never a panic or a silent wrong answer.

use armcal::problem::{DataError, SimPlan, SolveError, Solver};

use crate::common::{parallel_lines, reference_path, reference_table, scenario_from, simulate};

fn load_text(text: &str) -> String {
    armcal::scenario::from_str(
        text,
        &reference_path(),
        &armcal::default_registry().unwrap(),
    )
    .map(|_| ())
    .unwrap_err()
    .to_string()
}

#[test]
fn malformed_toml_names_the_line() {
    let text = std::fs::read_to_string(reference_path())
        .unwrap()
        .replace("name = \"active\"", "name = \"active");
    let err = load_text(&text);
    assert!(
        err.starts_with(&format!("{}:", reference_path().display())),
        "{err}"
    );
    let line = text
        .lines()
        .position(|l| l.contains("name = \"active"))
        .unwrap()
        + 1;
    assert!(
        err.contains(&format!(":{line}:")),
        "expected line {line}: {err}"
    );
}

#[test]
fn unknown_keys_name_the_key_and_line() {
    let text = std::fs::read_to_string(reference_path()).unwrap();
    let bad = text.replace(
        "plate_angle = [45, 135]",
        "plate_angle = [45, 135]\nplate_angel = 3",
    );
    let err = load_text(&bad);
    let line = bad
        .lines()
        .position(|l| l.starts_with("plate_angel"))
        .unwrap()
        + 1;
    assert!(
        err.contains("plate_angel") && err.contains(&format!(":{line}:")),
        "{err}"
    );

    let bad = text.replace("epsilon_r = 1e-12", "epsilon = 1e-12");
    let err = load_text(&bad);
    let line = bad
        .lines()
        .position(|l| l.starts_with("epsilon ="))
        .unwrap()
        + 1;
    assert!(
        err.contains("epsilon") && err.contains(&format!(":{line}:")),
        "{err}"
    );

    let bad = text.replace("[units]", "colour = \"red\"\n[units]");
    assert!(load_text(&bad).contains("colour"));
}

/// A negative stopping tolerance of `lm` is refused at load time, naming the key and its line.
#[test]
fn a_negative_step_tolerance_names_its_key() {
    let text = std::fs::read_to_string(reference_path()).unwrap()
        + "\n[[solvers]]\nname = \"lm\"\nstep_tolerance = -1\n";
    let err = load_text(&text);
    let line = text
        .lines()
        .position(|l| l.starts_with("step_tolerance"))
        .unwrap()
        + 1;
    assert!(
        err.contains("step_tolerance")
            && err.contains(&format!(":{line}:"))
            && err.contains("expected ≥ 0"),
        "{err}"
    );
}

#[test]
fn fewer_than_three_virtual_constraints_is_an_error() {
    let scenario = scenario_from(&reference_table());
    let plan = SimPlan {
        constraints: 2,
        ..scenario.simulation.as_ref().unwrap().plan.clone()
    };
    let data = simulate(&scenario, &plan, "measurements", 1).dataset;
    let err = scenario.solvers[0]
        .solver
        .solve(&scenario.problem, &data, &scenario.problem.system.nominal)
        .unwrap_err();
    assert!(
        matches!(
            err,
            SolveError::Data(DataError::TooFew {
                needed: 3,
                got: 2,
                ..
            })
        ),
        "{err}"
    );
    assert!(err.to_string().contains("virtual constraints"), "{err}");
}

#[test]
fn parallel_optical_axes_name_the_unobservable_parameters() {
    let scenario = scenario_from(&reference_table());
    let data = parallel_lines(&scenario, 3);
    let err = armcal::zhu2019::Zhu2019::new(Default::default())
        .unwrap()
        .solve(&scenario.problem, &data, &scenario.problem.system.nominal)
        .unwrap_err();
    let SolveError::Degenerate { unobservable, .. } = &err else {
        panic!("expected degenerate data, got {err}")
    };
    let names: Vec<&str> = unobservable.iter().map(|u| u.parameter.as_str()).collect();
    assert!(
        names.iter().any(|n| n.starts_with("active.base.rot")),
        "{names:?}"
    );
    assert!(err.to_string().contains("parallel"), "{err}");
}

/// Runs `f` on a thread and fails the test if it does not return within a minute: a hang is
/// a failure, not a stuck test suite.
fn within_a_minute<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(std::time::Duration::from_secs(60))
        .expect("did not return within a minute: hung")
}

/// Regression: a line of exactly two points panicked in the line fit (a third singular value
/// was indexed), whether simulated with `points_per_constraint = 2` or read from a CSV.
#[test]
fn virtual_lines_of_two_points_calibrate() {
    let mut table = reference_table();
    table["simulation"]
        .as_table_mut()
        .unwrap()
        .insert("points_per_constraint".into(), 2.into());
    let scenario = scenario_from(&table);
    let sim = scenario.simulation.as_ref().unwrap();
    let data = simulate(&scenario, &sim.plan, "measurements", sim.seed).dataset;
    assert!(data.groups().values().all(|rows| rows.len() == 2));
    let report = scenario.solvers[0]
        .solver
        .solve(&scenario.problem, &data, &scenario.problem.system.nominal)
        .unwrap();
    // The rotation iteration settles; the verdict on the misfit is the χ² test's (the paper's
    // method is not efficient at the stated alignment noise: see tests/reference.rs).
    assert_eq!(report.termination.reason, "rotation_step");
    assert!(report.consistency.unwrap().statistic.is_finite());

    // In a file: the first line keeps two of its four points.
    let scenario = scenario_from(&reference_table());
    let sim = scenario.simulation.as_ref().unwrap();
    let mut data = simulate(&scenario, &sim.plan, "measurements", sim.seed).dataset;
    let first = data.rows[0].line;
    let mut kept = 0;
    data.rows.retain(|r| {
        kept += usize::from(r.line == first);
        r.line != first || kept <= 2
    });
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("two.csv");
    armcal::scenario::write_dataset(&path, &scenario.problem, &data).unwrap();
    let back = armcal::scenario::read_dataset(&path, &scenario.problem).unwrap();
    assert_eq!(back.groups()[&first].len(), 2);
    scenario.solvers[0]
        .solver
        .solve(&scenario.problem, &back, &scenario.problem.system.nominal)
        .unwrap();
}

/// A reference measurement file with one cell replaced: `(row, column) → text`.
fn edited_csv(dir: &std::path::Path, row: usize, column: &str, text: &str) -> std::path::PathBuf {
    let scenario = scenario_from(&reference_table());
    let sim = scenario.simulation.as_ref().unwrap();
    let data = simulate(&scenario, &sim.plan, "measurements", sim.seed).dataset;
    let path = dir.join("m.csv");
    armcal::scenario::write_dataset(&path, &scenario.problem, &data).unwrap();
    let body = std::fs::read_to_string(&path).unwrap();
    let mut lines: Vec<Vec<String>> = body
        .lines()
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    let col = lines[0].iter().position(|c| c == column).unwrap();
    lines[row][col] = text.into();
    let text: String = lines.iter().map(|l| l.join(",") + "\n").collect();
    std::fs::write(&path, text).unwrap();
    path
}

/// Regression: a row with a joint value outside the scenario's limits was accepted silently
/// (one row at 4.0 rad against ±170° moved the base by 101 mm). It is an error naming the
/// row, the column and the limit; so is ±1e300, which used to hang `zhu2019`.
#[test]
fn joint_values_outside_the_limits_are_errors_naming_row_column_and_limit() {
    let dir = tempfile::tempdir().unwrap();
    let problem = scenario_from(&reference_table()).problem;
    for (row, column, text) in [
        (6, "active.q3", "4.0"),
        (1, "passive.q2", "1e300"),
        (1, "active.q1", "-1e300"),
    ] {
        let path = edited_csv(dir.path(), row, column, text);
        let err = armcal::scenario::read_dataset(&path, &problem)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains(&format!("m.csv:{}: column `{column}`", row + 1))
                && err.contains(
                    "outside the joint's limits [-2.9671, 2.9671] radians = [-170.0°, 170.0°]"
                ),
            "{err}"
        );
    }
}

/// Regression: without joint limits, ±1e300 in the first row of a line hung `zhu2019` at full
/// CPU (a NaN pose fed nalgebra's unbounded SVD iteration). It now ends, with an error or an
/// answer, but ends.
#[test]
fn a_huge_joint_value_without_limits_does_not_hang() {
    let text = std::fs::read_to_string(reference_path())
        .unwrap()
        .replace(", limits = [-170, 170]", "");
    let registry = armcal::default_registry().unwrap();
    let scenario = armcal::scenario::from_str(&text, &reference_path(), &registry).unwrap();
    let sim = scenario.simulation.as_ref().unwrap();
    let mut data = simulate(&scenario, &sim.plan, "measurements", sim.seed).dataset;
    data.rows[0].sample.joints[0][0] = 1e300;
    let outcome = within_a_minute(move || {
        scenario.solvers[0]
            .solver
            .solve(&scenario.problem, &data, &scenario.problem.system.nominal)
            .map(|r| r.status)
    });
    if let Ok(status) = outcome {
        assert_ne!(status, armcal::problem::Status::Converged);
    }
}

/// Regression: `joint_noise = 1e300` hung the simulation; a standard deviation beyond a
/// quarter turn is refused at its key, and noisy readings stay within the joint limits.
#[test]
fn absurd_joint_noise_is_refused_and_noisy_readings_stay_within_the_limits() {
    let text = std::fs::read_to_string(reference_path()).unwrap();
    let err = load_text(&text.replace("seed = 2019", "seed = 2019\njoint_noise = 1e300"));
    assert!(
        err.contains("simulation.joint_noise") && err.contains("below 90 deg"),
        "{err}"
    );
    let mut table = reference_table();
    table["simulation"]
        .as_table_mut()
        .unwrap()
        .insert("joint_noise".into(), 20.0.into());
    let scenario = scenario_from(&table);
    let sim = scenario.simulation.as_ref().unwrap();
    let data = simulate(&scenario, &sim.plan, "measurements", sim.seed).dataset;
    let limit = 170f64.to_radians();
    assert!(
        data.rows
            .iter()
            .flat_map(|r| r.sample.joints.iter().flatten())
            .all(|q| q.abs() <= limit),
        "a noisy reading beyond ±170°"
    );
}
