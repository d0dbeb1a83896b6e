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
