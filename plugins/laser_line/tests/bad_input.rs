//! Bad data and bad scenario blocks: each is refused with a message naming the row, column or
//! key, and nothing evaluates to NaN.

mod common;

use armcal_geometry::{UnitQuaternion, Vector3};
use armcal_problem::{DataError, Dataset};
use common::*;

fn check(s: &armcal_scenario::Scenario, data: &Dataset) -> Result<(), DataError> {
    s.problem.constraints[0].check(&s.problem.system, data)
}

fn data() -> (armcal_scenario::Scenario, Dataset) {
    let s = reference();
    let d = simulate(&s, 1);
    (s, d)
}

#[test]
fn a_csv_with_nan_names_the_column_and_line() {
    let (s, d) = data();
    let dir = std::env::temp_dir().join(format!("armcal-laser-line-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("m.csv");
    armcal_scenario::write_dataset(&path, &s.problem, &d).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    assert!(lines[0].ends_with(",detector.u,detector.v"), "{}", lines[0]);
    // Row 3 (line 4 of the file): its `detector.v` becomes NaN.
    let mut cells: Vec<&str> = lines[3].split(',').collect();
    *cells.last_mut().unwrap() = "NaN";
    lines[3] = cells.join(",");
    std::fs::write(&path, lines.join("\n")).unwrap();
    let err = armcal_scenario::read_dataset(&path, &s.problem)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains(":4:") && err.contains("detector.v") && err.contains("finite"),
        "{err}"
    );
    // Read back without the NaN, the file's line numbers locate the rows in `check`.
    armcal_scenario::write_dataset(&path, &s.problem, &d).unwrap();
    let mut back = armcal_scenario::read_dataset(&path, &s.problem).unwrap();
    assert_eq!(
        back.rows,
        d.rows
            .iter()
            .enumerate()
            .map(|(i, r)| armcal_problem::Row {
                source_line: i + 2,
                ..r.clone()
            })
            .collect::<Vec<_>>()
    );
    back.rows[4].measurement[0] = 0.0051;
    let err = check(&s, &back).unwrap_err().to_string();
    assert!(
        err.contains("m.csv:6") && err.contains("`detector.u`") && err.contains("half-size"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn rows_with_non_finite_or_missing_readings_are_refused() {
    let (s, mut d) = data();
    d.rows[2].measurement[1] = f64::NAN;
    let err = check(&s, &d).unwrap_err().to_string();
    assert!(
        err.contains("simulated row 3") && err.contains("`detector.v` is NaN"),
        "{err}"
    );
    let c = s.problem.constraints[0].as_ref();
    let system = &s.problem.system;
    let mut out = [0.0; 2];
    let e = c
        .residual(system, &system.nominal, &d.rows[2], &mut out)
        .unwrap_err()
        .to_string();
    assert!(e.contains("detector.u") && e.contains("finite"), "{e}");
    assert!(
        c.linearize(system, &system.nominal, &d.rows[2], false)
            .is_err()
    );

    d.rows[2].measurement = vec![0.001];
    let err = check(&s, &d).unwrap_err().to_string();
    assert!(
        err.contains("simulated row 3") && err.contains("1 measurement values, expected 2"),
        "{err}"
    );
    assert!(
        c.residual(system, &system.nominal, &d.rows[2], &mut out)
            .is_err()
    );
}

#[test]
fn readings_beyond_the_half_size_are_refused() {
    let (s, mut d) = data();
    d.rows[7].measurement[1] = -0.0052;
    let err = check(&s, &d).unwrap_err().to_string();
    assert!(
        err.contains("simulated row 8")
            && err.contains("`detector.v` = -0.0052 m")
            && err.contains("half-size 0.005 m"),
        "{err}"
    );
}

/// The laser's nominal beam turned 90° about its x axis, on data taken with the detector
/// facing the true beam squarely: at the nominal values the beam runs along the detector
/// plane.
#[test]
fn a_beam_parallel_to_the_detector_is_refused_and_evaluates_finitely() {
    let mut t = noise_free_table();
    simulation_block(&mut t).insert("tilt".into(), toml::Value::Array(vec![0.into(), 0.into()]));
    let mut s = scenario(&t);
    let d = simulate_plan(&s, &plan(3, 2), "parallel", 4);
    let truth = truth(&s).clone();
    let mut nominal = truth.clone();
    nominal.unknowns[1].rotation *=
        UnitQuaternion::from_scaled_axis(Vector3::x() * std::f64::consts::FRAC_PI_2);
    s.problem.system.nominal = truth;
    check(&s, &d).unwrap();
    s.problem.system.nominal = nominal.clone();
    let err = check(&s, &d).unwrap_err().to_string();
    assert!(
        err.contains("simulated row 1")
            && err.contains("parallel")
            && err.contains("max_incidence = 80.00°"),
        "{err}"
    );
    let c = s.problem.constraints[0].as_ref();
    for row in &d.rows {
        let lin = c
            .linearize(&s.problem.system, &nominal, row, false)
            .unwrap();
        assert!(lin.residual.iter().all(|v| v.is_finite()));
        assert!(
            lin.unknowns
                .iter()
                .all(|(_, m)| m.iter().all(|v| v.is_finite()))
        );
        assert!(
            c.mismatch(&s.problem.system, &nominal, row)
                .unwrap()
                .is_finite()
        );
    }
}

#[test]
fn too_few_rows_or_laser_poses_are_refused_with_the_count() {
    let s = scenario(&noise_free_table());
    // 2 rows: 4 equations for 10 free coordinates (active.base 6, the laser line 4).
    let d = simulate_plan(&s, &plan(2, 1), "few", 1);
    match check(&s, &d).unwrap_err() {
        DataError::TooFew { what, needed, got } => {
            assert_eq!((needed, got), (5, 2));
            assert!(
                what.contains("[active.base, laser]") && what.contains("10 free coordinates"),
                "{what}"
            );
        }
        other => panic!("{other}"),
    }
    // 2 laser poses × 4 readings: 8 rows but only 2 lines, 8 independent equations.
    let d = simulate_plan(&s, &plan(2, 4), "few", 2);
    match check(&s, &d).unwrap_err() {
        DataError::TooFew { what, needed, got } => {
            assert_eq!((needed, got), (10, 8));
            assert!(
                what.contains("2 laser pose(s)") && what.contains("at most 4"),
                "{what}"
            );
        }
        other => panic!("{other}"),
    }
    // 5 poses × 1 reading: 10 equations, enough — and enough for lm without noise.
    let d = simulate_plan(&s, &plan(5, 1), "few", 3);
    check(&s, &d).unwrap();
    // 3 poses × 2 readings: 12 equations.
    let d = simulate_plan(&s, &plan(3, 2), "few", 4);
    check(&s, &d).unwrap();
    // No rows at all.
    assert!(check(&s, &Dataset::default()).is_err());
}

fn scenario_error(edit: impl FnOnce(&mut toml::Table)) -> String {
    let mut t = reference_table();
    edit(&mut t);
    try_scenario(&t).unwrap_err().to_string()
}

#[test]
fn misspelt_keys_are_named() {
    let e = scenario_error(|t| {
        let v = constraint_block(t).remove("half_size").unwrap();
        constraint_block(t).insert("half_sise".into(), v);
    });
    assert!(
        e.contains("key `constraints[0].half_sise`") && e.contains("unknown field"),
        "{e}"
    );
    let e = scenario_error(|t| {
        simulation_block(t).insert("spot_nosie".into(), 0.1.into());
    });
    assert!(
        e.contains("key `constraints[0].simulation.spot_nosie`") && e.contains("unknown field"),
        "{e}"
    );
    let e = scenario_error(|t| {
        simulation_block(t).remove("distance");
    });
    assert!(
        e.contains("constraints[0].simulation") && e.contains("distance"),
        "{e}"
    );
}

/// An edit of the reference scenario's table.
type Edit = Box<dyn FnOnce(&mut toml::Table)>;

#[test]
fn bad_values_are_named_with_their_key() {
    let arr = |v: &[f64]| toml::Value::Array(v.iter().map(|x| (*x).into()).collect());
    let cases: Vec<(&str, Edit)> = vec![
        (
            "constraints[0].sigma",
            Box::new(|t| {
                constraint_block(t).insert("sigma".into(), (-1.0).into());
            }),
        ),
        (
            "constraints[0].half_size",
            Box::new(|t| {
                constraint_block(t).insert("half_size".into(), 0.0.into());
            }),
        ),
        (
            "constraints[0].max_incidence",
            Box::new(|t| {
                constraint_block(t).insert("max_incidence".into(), 90.0.into());
            }),
        ),
        (
            "constraints[0].loss.scale",
            Box::new(|t| {
                constraint_block(t).insert(
                    "loss".into(),
                    toml::from_str::<toml::Table>("l = { type = \"huber\", scale = 0.0 }").unwrap()
                        ["l"]
                        .clone(),
                );
            }),
        ),
        (
            "constraints[0].laser",
            Box::new(|t| {
                constraint_block(t).insert("laser".into(), "lazer".into());
            }),
        ),
        (
            "constraints[0].detector",
            Box::new(|t| {
                constraint_block(t).insert("detector".into(), "laser".into());
            }),
        ),
        (
            "constraints[0].simulation.distance",
            Box::new(move |t| {
                simulation_block(t).insert("distance".into(), arr(&[500.0, 300.0]));
            }),
        ),
        (
            "constraints[0].simulation.tilt",
            Box::new(move |t| {
                simulation_block(t).insert("tilt".into(), arr(&[0.0, 85.0]));
            }),
        ),
        (
            "constraints[0].simulation.offset",
            Box::new(|t| {
                simulation_block(t).insert("offset".into(), 6.0.into());
            }),
        ),
        (
            "constraints[0].simulation.spot_noise",
            Box::new(|t| {
                simulation_block(t).insert("spot_noise".into(), (-0.1).into());
            }),
        ),
        (
            "constraints[0].simulation.orientation_tries",
            Box::new(|t| {
                simulation_block(t).insert("orientation_tries".into(), 0.into());
            }),
        ),
        (
            "constraints[0].simulation.laser_robot_joints",
            Box::new(move |t| {
                simulation_block(t).insert(
                    "laser_robot_joints".into(),
                    toml::Value::Array(vec![arr(&[-90.0, 90.0]); 3]),
                );
            }),
        ),
        (
            "constraints[0].simulation.laser_robot_joints",
            Box::new(move |t| {
                let mut b = vec![arr(&[-90.0, 90.0]); 6];
                b[2] = arr(&[10.0, -10.0]);
                simulation_block(t).insert("laser_robot_joints".into(), toml::Value::Array(b));
            }),
        ),
    ];
    for (key, edit) in cases {
        let e = scenario_error(edit);
        assert!(
            e.contains(&format!("key `{key}`")),
            "expected key `{key}`: {e}"
        );
    }
}

/// The simulation needs the laser and the detector on different robots; said when the file
/// is read.
#[test]
fn a_simulation_with_both_frames_on_one_robot_is_refused() {
    let e = scenario_error(|t| {
        let frames = t["frames"].as_array_mut().unwrap();
        let d = frames
            .iter_mut()
            .find(|f| f["name"].as_str() == Some("detector"))
            .unwrap();
        d.as_table_mut()
            .unwrap()
            .insert("parent".into(), "active.flange".into());
    });
    assert!(
        e.contains("key `constraints[0].simulation`") && e.contains("both on robot `active`"),
        "{e}"
    );
}
