//! Eye-to-hand cells in scenarios: the target, not the camera, rides on the robot that moves
//! (`scenarios/axyb_eye_to_hand_ur5.toml`: a camera fixed in the world; or a camera on a
//! robot that holds still, `moving_robot`), and the block's `measured` key says which way
//! round the logged poses are written. Each test says which way an answer could go wrong.

use armcal::geometry::Iso3;
use armcal::metrics::MismatchComparison;
use armcal::problem::measured_pose::decode;
use armcal::problem::{Dataset, SolveReport, Status, Values};
use armcal::scenario::Scenario;

use crate::common::{root, simulate, table_at};

fn ur5_path() -> std::path::PathBuf {
    root().join("scenarios/axyb_eye_to_hand_ur5.toml")
}

fn table(path: &std::path::Path) -> toml::Table {
    toml::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn try_build(table: &toml::Table, path: &std::path::Path) -> Result<Scenario, String> {
    armcal::scenario::from_str(
        &toml::to_string(table).unwrap(),
        path,
        &armcal::default_registry().unwrap(),
    )
    .map_err(|e| e.to_string())
}

fn build(table: &toml::Table, path: &std::path::Path) -> Scenario {
    try_build(table, path).unwrap_or_else(|e| panic!("{e}"))
}

/// The UR5 cell, edited.
fn ur5(edit: impl Fn(&mut toml::Table)) -> Scenario {
    let mut t = table(&ur5_path());
    edit(&mut t);
    build(&t, &ur5_path())
}

fn noise_free(t: &mut toml::Table) {
    let sim = table_at(t, &["constraints", "simulation"]);
    sim.insert("rotation_noise".into(), 0.0.into());
    sim.insert("position_noise".into(), 0.0.into());
}

/// The robots' kinematics taken as known and true: the closed forms' problem.
fn known_kinematics(t: &mut toml::Table) {
    for robot in t["robots"].as_array_mut().unwrap() {
        robot.as_table_mut().unwrap().remove("calibrate");
    }
    table_at(t, &["simulation"]).remove("kinematic_error");
}

/// `[[solvers]]` replaced by one block per name (default settings).
fn solvers(t: &mut toml::Table, names: &[&str]) {
    let blocks = names
        .iter()
        .map(|n| {
            let mut b = toml::Table::new();
            b.insert("name".into(), (*n).into());
            toml::Value::Table(b)
        })
        .collect();
    t.insert("solvers".into(), toml::Value::Array(blocks));
}

fn constraint_type(t: &mut toml::Table, kind: &str) {
    table_at(t, &["constraints"]).insert("type".into(), kind.into());
}

fn data(s: &Scenario) -> (Dataset, Dataset) {
    let sim = s.simulation.as_ref().unwrap();
    let data = simulate(s, &sim.plan, "measurements", sim.seed).dataset;
    let validation = simulate(s, sim.validation.as_ref().unwrap(), "validation", sim.seed).dataset;
    (data, validation)
}

fn solve(s: &Scenario, label: &str, data: &Dataset) -> SolveReport {
    let entry = s
        .solvers
        .iter()
        .find(|e| e.solver.label() == label)
        .unwrap_or_else(|| panic!("no solver `{label}`"));
    entry
        .solver
        .solve(&s.problem, data, &s.problem.system.nominal)
        .unwrap_or_else(|e| panic!("{label}: {e}"))
}

/// The largest rotation (rad) and translation (m) error over the unknowns.
fn worst_error(estimate: &Values, truth: &Values) -> (f64, f64) {
    estimate
        .unknowns
        .iter()
        .zip(&truth.unknowns)
        .fold((0.0, 0.0), |(r, p), (e, t)| {
            (
                f64::max(r, (e.rotation.inverse() * t.rotation).angle()),
                f64::max(p, (e.translation.vector - t.translation.vector).norm()),
            )
        })
}

/// A camera fixed in the world and noise-free poses of a board on the UR5's flange: every
/// closed form (on `axyb` and on `axxb`) and `lm` give the board's mounting X and the camera's
/// pose Y exactly. Swapping the roles wrongly (X taken as flange_from_camera, or the poses not
/// inverted for the closed forms) would leave errors of the size of the transforms.
#[test]
fn a_fixed_camera_gives_the_truth_through_every_solver() {
    for (kind, names) in [
        ("axyb", &["shah", "li", "lm"][..]),
        ("axxb", &["tsai", "park", "daniilidis", "lm"][..]),
    ] {
        let s = ur5(|t| {
            noise_free(t);
            known_kinematics(t);
            constraint_type(t, kind);
            solvers(t, names);
        });
        let truth = &s.simulation.as_ref().unwrap().truth;
        let (data, validation) = data(&s);
        for name in names {
            let report = solve(&s, name, &data);
            assert_eq!(report.status, Status::Converged, "{kind} {name}");
            let (rot, pos) = worst_error(&report.values, truth);
            assert!(
                rot < 1e-9 && pos < 1e-9,
                "{kind} {name}: {rot:e} rad, {pos:e} m"
            );
            let m = MismatchComparison::compute(&s.problem, &report.values, &validation).unwrap();
            assert!(m.after.max < 1e-9, "{kind} {name}: {:e} m", m.after.max);
            assert!(
                m.before.mean > 1e-3,
                "the nominal values are off: {:e}",
                m.before.mean
            );
        }
    }
}

/// The eye-to-hand cell with the UR5's kinematics free (no priors) on noise-free poses and a
/// kinematic error of 0.05° / 0.1 mm per parameter: `lm` predicts every validation pose to
/// 1e-9 m and says converged; with the URDF taken as true it cannot, and does not say so.
#[test]
fn a_fixed_camera_calibrates_the_moving_robots_kinematics() {
    let s = ur5(|t| {
        noise_free(t);
        let robot = t["robots"].as_array_mut().unwrap()[0]
            .as_table_mut()
            .unwrap();
        robot.insert(
            "calibrate".into(),
            toml::Value::Array(vec![toml::Value::Table(toml::Table::new())]),
        );
    });
    let sim = s.simulation.as_ref().unwrap();
    assert_ne!(sim.truth.chains[0], s.problem.system.nominal.chains[0]);
    assert_eq!(s.problem.system.kinematic_unknowns.len(), 30);
    let (data, validation) = data(&s);
    let free = solve(&s, "lm (kinematics free)", &data);
    assert_eq!(free.status, Status::Converged, "{:?}", free.termination);
    let m = MismatchComparison::compute(&s.problem, &free.values, &validation).unwrap();
    assert!(m.after.max < 1e-9, "{:e} m", m.after.max);
    let fixed = solve(&s, "lm (transforms only)", &data);
    assert_ne!(fixed.status, Status::Converged);
    let m = MismatchComparison::compute(&s.problem, &fixed.values, &validation).unwrap();
    assert!(m.after.mean > 1e-5, "{:e} m", m.after.mean);
}

fn measured(t: &mut toml::Table, direction: &str) {
    table_at(t, &["constraints"]).insert("measured".into(), direction.into());
}

/// The same cell logged as `target_from_camera`: the simulation writes every pose inverted,
/// and reading them back gives the same residuals, estimates and mismatch as the
/// `camera_from_target` log, to rounding. The mismatch stays the distance between the board
/// origins in the camera frame (not in the board's frame, which the raw columns would give).
#[test]
fn poses_logged_either_way_round_give_the_same_answer() {
    let forward = ur5(|_| {});
    let inverse = ur5(|t| measured(t, "target_from_camera"));
    let (data_f, validation_f) = data(&forward);
    let (data_i, validation_i) = data(&inverse);
    assert_eq!(data_f.rows.len(), data_i.rows.len());
    for (f, i) in data_f.rows.iter().zip(&data_i.rows) {
        assert_eq!(f.sample.joints, i.sample.joints, "the same stops");
        let (f, i) = (
            decode(&f.measurement).unwrap(),
            decode(&i.measurement).unwrap(),
        );
        let d = (f * i).to_homogeneous() - Iso3::identity().to_homogeneous();
        assert!(d.amax() < 1e-12, "the inverse of the pose: {d}");
    }
    let nominal = &forward.problem.system.nominal;
    for (f, i) in data_f.rows.iter().zip(&data_i.rows) {
        let (mut rf, mut ri) = ([0.0; 6], [0.0; 6]);
        forward.problem.constraints[0]
            .constraint
            .residual(&forward.problem.system, nominal, f, &mut rf)
            .unwrap();
        inverse.problem.constraints[0]
            .constraint
            .residual(&inverse.problem.system, nominal, i, &mut ri)
            .unwrap();
        let d = rf
            .iter()
            .zip(&ri)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(d < 1e-9, "residuals differ by {d:e}");
    }
    for label in ["lm (transforms only)", "lm (kinematics free)"] {
        let f = solve(&forward, label, &data_f);
        let i = solve(&inverse, label, &data_i);
        assert_eq!(f.status, i.status, "{label}");
        let (rot, pos) = worst_error(&f.values, &i.values);
        assert!(rot < 1e-9 && pos < 1e-9, "{label}: {rot:e} rad, {pos:e} m");
        let mf = MismatchComparison::compute(&forward.problem, &f.values, &validation_f).unwrap();
        let mi = MismatchComparison::compute(&inverse.problem, &i.values, &validation_i).unwrap();
        assert!((mf.after.mean - mi.after.mean).abs() < 1e-9, "{label}");
        assert!((mf.before.max - mi.before.max).abs() < 1e-12, "{label}");
    }
}

/// Poses logged as `target_from_camera` but read as the default `camera_from_target`: the
/// solve does not pass them off as a calibration; it reports the misfit as inconsistent.
#[test]
fn poses_read_the_wrong_way_round_are_inconsistent() {
    let inverse = ur5(|t| {
        measured(t, "target_from_camera");
        known_kinematics(t);
    });
    let (data, _) = data(&inverse);
    let declared_default = ur5(known_kinematics);
    let report = solve(&declared_default, "lm (transforms only)", &data);
    assert_eq!(
        report.status,
        Status::Inconsistent,
        "{:?}",
        report.termination
    );
    let right = solve(&inverse, "lm (transforms only)", &data);
    assert_eq!(right.status, Status::Converged);
}

fn reinovo_path() -> std::path::PathBuf {
    root().join("scenarios/axyb_dual_reinovo.toml")
}

/// `scenarios/axyb_dual_reinovo.toml` turned round: the active arm holds its camera still at
/// `[0, 0, 0, 0, 90°, 0]`, looking at the passive arm, and the passive arm moves the board
/// (`moving_robot = "passive"`). The board's mounting is the hand-eye unknown X, the active
/// base the world side Y (the camera's mounting known).
fn reinovo_turned_round(t: &mut toml::Table) {
    table_at(t, &["constraints"]).insert("moving_robot".into(), "passive".into());
    let sim = table_at(t, &["constraints", "simulation"]);
    sim.remove("target_robot_joints");
    sim.insert(
        "camera_robot_joints".into(),
        toml::Value::try_from([0.0, 0.0, 0.0, 0.0, 90.0, 0.0]).unwrap(),
    );
    for frame in t["frames"].as_array_mut().unwrap() {
        let frame = frame.as_table_mut().unwrap();
        match frame["name"].as_str().unwrap() {
            "camera" => {
                frame.remove("unknown");
            }
            "target" => {
                frame.insert("unknown".into(), true.into());
            }
            _ => {}
        }
    }
    let truth = table_at(t, &["simulation", "truth"]);
    truth.remove("camera");
    truth.insert(
        "target".into(),
        toml::from_str("rotation = [0.7, -0.5, 0.4]\ntranslation = [2.0, 3.0, -1.5]").unwrap(),
    );
}

/// A camera on a robot that holds still, the target on one that moves: noise-free poses give
/// the truth through `shah`, `li` and `lm`, and the block names its moving robot.
#[test]
fn a_camera_on_a_still_robot_gives_the_truth() {
    let mut t = table(&reinovo_path());
    reinovo_turned_round(&mut t);
    noise_free(&mut t);
    solvers(&mut t, &["shah", "li", "lm"]);
    let s = build(&t, &reinovo_path());
    let truth = &s.simulation.as_ref().unwrap().truth;
    let (data, validation) = data(&s);
    // The active arm is held at one reading; the passive arm moves.
    let q0 = &data.rows[0].sample.joints;
    assert!(data.rows.iter().all(|r| r.sample.joints[0] == q0[0]));
    assert!(data.rows.iter().any(|r| r.sample.joints[1] != q0[1]));
    for name in ["shah", "li", "lm"] {
        let report = solve(&s, name, &data);
        let (rot, pos) = worst_error(&report.values, truth);
        assert!(rot < 1e-9 && pos < 1e-9, "{name}: {rot:e} rad, {pos:e} m");
        let m = MismatchComparison::compute(&s.problem, &report.values, &validation).unwrap();
        assert!(m.after.max < 1e-9, "{name}: {:e} m", m.after.max);
    }

    // The same data read as eye-in-hand (the default: the camera's robot moves) are refused
    // at the first row where the passive arm moved, with the key that fixes it.
    let mut wrong = t.clone();
    table_at(&mut wrong, &["constraints"]).remove("moving_robot");
    table_at(&mut wrong, &["constraints", "simulation"]).remove("camera_robot_joints");
    let wrong = build(&wrong, &reinovo_path());
    let e = wrong.problem.check(&data).unwrap_err().to_string();
    assert!(
        e.contains("robot `passive` moved")
            && e.contains("needs the target side held still")
            && e.contains("say `moving_robot = \"passive\"`"),
        "{e}"
    );
    // And turned round, a moving camera robot is named the same way.
    let e = s.problem.check(&wrong_way(&data)).unwrap_err().to_string();
    assert!(
        e.contains("robot `active` moved") && e.contains("needs the camera side held still"),
        "{e}"
    );
}

/// The dataset with the active arm's first joint moved in every row after the first.
fn wrong_way(data: &Dataset) -> Dataset {
    let mut d = data.clone();
    for (i, row) in d.rows.iter_mut().enumerate().skip(1) {
        row.sample.joints[0][0] += 0.01 * i as f64;
    }
    d
}

/// Keys that do not fit the cell are errors naming the key and what was expected.
#[test]
fn eye_to_hand_keys_that_do_not_fit_are_named() {
    let err = |path: &std::path::Path, edit: &dyn Fn(&mut toml::Table)| {
        let mut t = table(path);
        edit(&mut t);
        try_build(&t, path).unwrap_err()
    };
    let ur5 = ur5_path();
    let sim = |t: &mut toml::Table, key: &str, value: toml::Value| {
        table_at(t, &["constraints", "simulation"]).insert(key.into(), value);
    };
    let vector = toml::Value::try_from([0.0; 6]).unwrap();
    let ranges = toml::Value::try_from([[-90.0, 90.0]; 6]).unwrap();

    let e = err(&ur5, &|t| sim(t, "target_robot_joints", vector.clone()));
    assert!(
        e.contains("key `constraints[0].simulation.target_robot_joints`")
            && e.contains("robot `arm` carries the target and moves between stops")
            && e.contains("`[lo, hi]` range per joint"),
        "{e}"
    );
    let e = err(&ur5, &|t| sim(t, "camera_robot_joints", vector.clone()));
    assert!(
        e.contains("key `constraints[0].simulation.camera_robot_joints`")
            && e.contains("the camera is not carried by a robot"),
        "{e}"
    );
    let e = err(&ur5, &|t| {
        table_at(t, &["constraints"]).insert("moving_robot".into(), "gantry".into());
    });
    assert!(
        e.contains("key `constraints[0].moving_robot`")
            && e.contains("no robot `gantry`; the robots are arm"),
        "{e}"
    );
    let e = err(&ur5, &|t| {
        table_at(t, &["constraints"]).insert("measured".into(), "camera_to_target".into());
    });
    assert!(
        e.contains("key `constraints[0].measured`")
            && e.contains("expected `camera_from_target` or `target_from_camera`"),
        "{e}"
    );
    // The board moved off the flange onto the base too: nothing moves between stops.
    let e = err(&ur5, &|t| {
        for frame in t["frames"].as_array_mut().unwrap() {
            let frame = frame.as_table_mut().unwrap();
            if frame["name"].as_str() == Some("target") {
                frame.insert("parent".into(), "arm.base".into());
            }
        }
    });
    assert!(
        e.contains("key `constraints[0].camera`")
            && e.contains(
                "neither the camera `camera` nor the target `target` is carried by a robot's flange"
            ),
        "{e}"
    );

    let reinovo = reinovo_path();
    let e = err(&reinovo, &|t| {
        reinovo_turned_round(t);
        sim(t, "camera_robot_joints", ranges.clone());
    });
    assert!(
        e.contains("key `constraints[0].simulation.camera_robot_joints`")
            && e.contains("robot `active` carries the camera and holds still: expected one joint value per joint"),
        "{e}"
    );
    let e = err(&reinovo, &|t| {
        reinovo_turned_round(t);
        sim(
            t,
            "camera_robot_joints",
            toml::Value::try_from([0.0; 5]).unwrap(),
        );
    });
    assert!(
        e.contains("key `constraints[0].simulation.camera_robot_joints`")
            && e.contains("5 joint values given; robot `active` has 6 joints"),
        "{e}"
    );
}

/// `axbycz` reads `measured` as `axyb` does: the same stops logged as `target_from_camera`
/// give the same `lm` estimate; it refuses `moving_robot`, since both of its arms move.
#[test]
fn axbycz_reads_the_measured_direction_and_refuses_a_moving_robot() {
    let path = root().join("scenarios/axbycz_dual_reinovo.toml");
    let forward = build(&table(&path), &path);
    let mut t = table(&path);
    measured(&mut t, "target_from_camera");
    let inverse = build(&t, &path);
    let (data_f, _) = data(&forward);
    let (data_i, _) = data(&inverse);
    let f = solve(&forward, "lm", &data_f);
    let i = solve(&inverse, "lm", &data_i);
    assert_eq!(f.status, Status::Converged);
    assert_eq!(i.status, Status::Converged);
    let (rot, pos) = worst_error(&f.values, &i.values);
    assert!(rot < 1e-9 && pos < 1e-9, "{rot:e} rad, {pos:e} m");

    let mut t = table(&path);
    table_at(&mut t, &["constraints"]).insert("moving_robot".into(), "active".into());
    let e = try_build(&t, &path).unwrap_err();
    assert!(
        e.contains("key `constraints[0].moving_robot`") && e.contains("moves both arms"),
        "{e}"
    );
}

/// The known-kinematics figures of `docs/constraints/axyb.md#eye-to-hand-cells` (and the
/// README): the shipped cell without `[[robots.calibrate]]` and the kinematic error, the same
/// seed, each solver's error of the camera's pose Y and the board's mounting X against the
/// truth, and its validation mismatch, to the digits the doc prints.
#[test]
fn the_documented_known_kinematics_figures_hold() {
    // (type, solver label, camera °, camera mm, target °, target mm, mismatch mean mm)
    let documented = [
        ("axyb", "shah", 0.033, 0.18, 0.028, 0.11, 0.432),
        ("axyb", "li", 0.033, 0.39, 0.028, 0.12, 0.532),
        ("axyb", "lm (from shah)", 0.034, 0.19, 0.028, 0.11, 0.433),
        ("axxb", "tsai", 0.033, 0.36, 0.028, 0.38, 0.420),
        ("axxb", "park", 0.035, 0.36, 0.030, 0.38, 0.420),
        ("axxb", "daniilidis", 0.033, 0.17, 0.028, 0.11, 0.428),
    ];
    for kind in ["axyb", "axxb"] {
        let s = ur5(|t| {
            known_kinematics(t);
            constraint_type(t, kind);
            let solvers = if kind == "axyb" {
                "[[solvers]]\nname = \"shah\"\n[[solvers]]\nname = \"li\"\n[[solvers]]\nname = \"lm\"\ninit = \"shah\"\nlabel = \"lm (from shah)\""
            } else {
                "[[solvers]]\nname = \"tsai\"\n[[solvers]]\nname = \"park\"\n[[solvers]]\nname = \"daniilidis\""
            };
            let table: toml::Table = toml::from_str(solvers).unwrap();
            t.insert("solvers".into(), table["solvers"].clone());
        });
        let truth = &s.simulation.as_ref().unwrap().truth;
        let (data, validation) = data(&s);
        for (_, label, cam_deg, cam_mm, tgt_deg, tgt_mm, mean_mm) in
            documented.iter().filter(|d| d.0 == kind)
        {
            let report = solve(&s, label, &data);
            assert_eq!(report.status, Status::Converged, "{label}");
            let error = |i: usize| {
                let (e, t) = (&report.values.unknowns[i], &truth.unknowns[i]);
                (
                    (e.rotation.inverse() * t.rotation).angle().to_degrees(),
                    (e.translation.vector - t.translation.vector).norm() * 1e3,
                )
            };
            let m = MismatchComparison::compute(&s.problem, &report.values, &validation).unwrap();
            let got = [
                error(0).0,
                error(0).1,
                error(1).0,
                error(1).1,
                m.after.mean * 1e3,
            ];
            let want = [*cam_deg, *cam_mm, *tgt_deg, *tgt_mm, *mean_mm];
            let digits = [1e-3, 1e-2, 1e-3, 1e-2, 1e-3];
            for ((g, w), d) in got.iter().zip(want).zip(digits) {
                assert!(
                    (g - w).abs() <= 0.5 * d + 1e-12,
                    "{kind} {label}: {got:?}, documented {want:?}"
                );
            }
        }
    }
}

/// Eye-to-hand stops that turn only the UR5's last joint (every motion about the flange's z
/// axis, which the board's normal nearly follows): the closed forms refuse as degenerate and
/// name the rotation about, and the position along, that axis in the board's mounting X
/// (`target`), not in the camera; `lm` names a null space rather than guessing.
#[test]
fn eye_to_hand_motions_about_one_axis_are_named_in_the_board() {
    for kind in ["axyb", "axxb"] {
        let s = ur5(|t| {
            noise_free(t);
            known_kinematics(t);
            constraint_type(t, kind);
            solvers(t, &["lm"]);
        });
        let system = &s.problem.system;
        let truth = &s.simulation.as_ref().unwrap().truth;
        let (camera, target) = (
            system.graph.frame("camera").unwrap(),
            system.graph.frame("target").unwrap(),
        );
        let (seed, _) = data(&s);
        let mut turns = Dataset::default();
        for k in 0..5 {
            let mut row = seed.rows[0].clone();
            row.sample.joints[0][5] += 0.2 * k as f64;
            let t = system
                .graph
                .transform(camera, target, truth, &row.sample)
                .unwrap();
            row.measurement = armcal::problem::measured_pose::encode(&t).to_vec();
            turns.rows.push(row);
        }
        let registry = armcal::default_registry().unwrap();
        let ctx = armcal::problem::BuildContext {
            system,
            units: s.units,
            registry: &registry,
        };
        let names: &[&str] = if kind == "axyb" {
            &["shah", "li"]
        } else {
            &["tsai", "park", "daniilidis"]
        };
        for name in names {
            let solver = registry
                .solver(name)
                .unwrap()
                .build(&toml::Table::new(), &ctx)
                .unwrap();
            let e = solver
                .solve(&s.problem, &turns, &system.nominal)
                .unwrap_err();
            let armcal::problem::SolveError::Degenerate {
                reason,
                unobservable,
            } = &e
            else {
                panic!("{kind} {name}: {e}");
            };
            assert!(reason.contains("one axis"), "{name}: {reason}");
            assert_eq!(unobservable.len(), 2, "{name}: {e}");
            for u in unobservable {
                let d = u.direction.as_ref().unwrap();
                assert_eq!(d.frame, "target", "{name}");
                assert!(
                    u.description.contains("of the target")
                        || u.description.contains("target position"),
                    "{name}: {}",
                    u.description
                );
                let z = nalgebra::Vector3::from(d.axis)
                    .dot(&nalgebra::Vector3::z())
                    .abs();
                assert!(z > 0.99, "{name}: {:?}", d.axis);
            }
        }
        let lm = solve(&s, "lm", &turns);
        // lm names the two directions (with the camera's matching ones), not a guess.
        let named: Vec<&str> = lm
            .unobservable
            .iter()
            .map(|u| u.parameter.as_str())
            .collect();
        assert_eq!(named.len(), 2, "{kind} lm: {named:?}");
        assert!(
            named.iter().any(|p| p.contains("target.rot_z")),
            "{kind}: {named:?}"
        );
        assert!(
            named.iter().any(|p| p.contains("target.pos_z")),
            "{kind}: {named:?}"
        );
    }
}
