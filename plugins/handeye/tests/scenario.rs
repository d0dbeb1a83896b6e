//! The `axxb` and `axyb` constraints and their closed-form solvers, through the reference
//! scenarios `scenarios/axxb_dual_reinovo.toml` and `scenarios/axyb_dual_reinovo.toml`.

use std::path::PathBuf;

use armcal_geometry::{Iso3, Vector3, se3};
use armcal_handeye::HandEyePlugin;
use armcal_problem::{
    Constraint, DataError, Dataset, Linearization, Registry, SimPlan, SolveError, SolveReport,
    Solver, Values, finite_differences, measured_pose,
};
use armcal_scenario::Scenario;

const AXXB_SOLVERS: [&str; 3] = ["tsai", "park", "daniilidis"];
const AXYB_SOLVERS: [&str; 2] = ["shah", "li"];

fn closed_forms(kind: &str) -> &'static [&'static str] {
    if kind == "axxb" {
        &AXXB_SOLVERS
    } else {
        &AXYB_SOLVERS
    }
}

fn registry() -> Registry {
    let mut r = Registry::new();
    r.add_plugin(&HandEyePlugin)
        .unwrap()
        .add_plugin(&armcal_lm::LmPlugin)
        .unwrap();
    r
}

fn path(kind: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join(format!("../../scenarios/{kind}_dual_reinovo.toml"))
}

fn text(kind: &str) -> String {
    std::fs::read_to_string(path(kind)).unwrap()
}

/// The scenario text with `from` replaced by `to` (which must occur).
fn edit(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "`{from}` is not in the scenario");
    text.replacen(from, to, 1)
}

fn noise_free(text: &str) -> String {
    let t = edit(text, "rotation_noise = 0.05", "rotation_noise = 0");
    edit(&t, "position_noise = 0.3", "position_noise = 0")
}

fn try_load(kind: &str, text: &str) -> Result<Scenario, armcal_scenario::ScenarioError> {
    armcal_scenario::from_str(text, &path(kind), &registry())
}

fn load(kind: &str, text: &str) -> Scenario {
    try_load(kind, text).unwrap()
}

fn truth(s: &Scenario) -> &Values {
    &s.simulation.as_ref().unwrap().truth
}

fn constraint(s: &Scenario) -> &dyn Constraint {
    s.problem.constraints[0].as_ref()
}

/// `stops` simulated rows of the scenario's measurement plan.
fn simulate(s: &Scenario, stops: usize, seed: u64) -> Dataset {
    let sim = s.simulation.as_ref().unwrap();
    let plan = SimPlan {
        constraints: stops,
        points_per_constraint: 1,
        ..sim.plan.clone()
    };
    armcal_pipeline::simulate_blocks(&s.problem, &sim.truth, &plan, seed, "measurements")
        .unwrap()
        .dataset
}

/// `(rotation error (rad), translation error relative to the truth's)` per unknown.
fn errors(estimate: &Values, truth: &Values) -> Vec<(f64, f64)> {
    estimate
        .unknowns
        .iter()
        .zip(&truth.unknowns)
        .map(|(e, t)| {
            (
                (e.rotation.inverse() * t.rotation).angle(),
                (e.translation.vector - t.translation.vector).norm() / t.translation.vector.norm(),
            )
        })
        .collect()
}

fn solver(s: &Scenario, name: &str) -> Box<dyn Solver> {
    let registry = registry();
    let ctx = armcal_problem::BuildContext {
        system: &s.problem.system,
        units: s.units,
        registry: &registry,
    };
    registry
        .solver(name)
        .unwrap()
        .build(&toml::Table::new(), &ctx)
        .unwrap()
}

fn try_solve(s: &Scenario, name: &str, data: &Dataset) -> Result<SolveReport, SolveError> {
    solver(s, name).solve(&s.problem, data, &s.problem.system.nominal)
}

fn solve(s: &Scenario, name: &str, data: &Dataset) -> SolveReport {
    let solver = solver(s, name);
    solver.supports(&s.problem).unwrap();
    solver
        .solve(&s.problem, data, &s.problem.system.nominal)
        .unwrap()
}

#[test]
fn solvers_declare_the_constraint_types_they_accept() {
    let r = registry();
    let kinds: Vec<&str> = r.constraint_names().collect();
    assert!(
        kinds.contains(&"axxb") && kinds.contains(&"axyb"),
        "{kinds:?}"
    );
    for name in AXXB_SOLVERS {
        assert_eq!(r.solver(name).unwrap().accepts(), ["axxb"], "{name}");
    }
    for name in AXYB_SOLVERS {
        assert_eq!(r.solver(name).unwrap().accepts(), ["axyb"], "{name}");
    }
    assert!(r.solver("lm").unwrap().accepts().is_empty());
    // What accepts() declares is what supports() does on the reference scenarios, and every
    // solver a scenario lists supports it.
    for kind in ["axxb", "axyb"] {
        let s = load(kind, &text(kind));
        for name in AXXB_SOLVERS.iter().chain(&AXYB_SOLVERS) {
            let accepted = r.solver(name).unwrap().accepts().contains(&kind);
            match solver(&s, name).supports(&s.problem) {
                Ok(()) => assert!(accepted, "{name} supports {kind} but does not accept it"),
                Err(e) => {
                    assert!(!accepted, "{name} refuses {kind}: {e}");
                    assert!(
                        e.reason.contains(&format!("this problem's is `{kind}`")),
                        "{e}"
                    );
                }
            }
        }
        for entry in &s.solvers {
            entry.solver.supports(&s.problem).unwrap();
        }
    }
}

fn worst_relative_error(analytic: &Linearization, numeric: &Linearization) -> f64 {
    let mut worst: f64 = 0.0;
    for (id, n) in &numeric.unknowns {
        match analytic.unknowns.iter().find(|(j, _)| j == id) {
            Some((_, a)) => worst = worst.max((a - n).norm() / n.norm().max(1e-3)),
            // Unknowns off the path do not move the residual.
            None => assert!(n.norm() < 1e-9, "unknown {id:?} moves the residual"),
        }
    }
    for (id, n) in &numeric.chains {
        match analytic.chains.iter().find(|(j, _)| j == id) {
            Some((_, a)) => worst = worst.max((a - n).norm() / n.norm().max(1e-3)),
            None => assert!(n.norm() < 1e-9, "robot {id:?} moves the residual"),
        }
    }
    worst
}

#[test]
fn jacobians_match_finite_differences() {
    let s = load("axyb", &text("axyb"));
    let data = simulate(&s, 3, 11);
    let (c, system) = (constraint(&s), &s.problem.system);
    // Far from the solution (nominal) and near it (truth, residual = PnP noise).
    for values in [&system.nominal, truth(&s)] {
        for row in &data.rows {
            for kinematics in [false, true] {
                let analytic = c.linearize(system, values, row, kinematics).unwrap();
                let numeric = finite_differences(c, system, values, row, kinematics).unwrap();
                for (a, n) in analytic.residual.iter().zip(&numeric.residual) {
                    assert!((a - n).abs() < 1e-15, "residuals differ");
                }
                assert_eq!(analytic.chains.is_empty(), !kinematics);
                let err = worst_relative_error(&analytic, &numeric);
                assert!(err < 1e-6, "relative Jacobian error {err:e}");
            }
        }
    }
}

#[test]
fn noise_free_data_give_the_truth_through_every_solver() {
    for kind in ["axxb", "axyb"] {
        let s = load(kind, &noise_free(&text(kind)));
        let data = simulate(&s, 6, 2019);
        for name in closed_forms(kind).iter().chain(&["lm"]) {
            let report = solve(&s, name, &data);
            assert_eq!(report.status, armcal_problem::Status::Converged, "{name}");
            assert!(
                report.unobservable.is_empty(),
                "{name}: {:?}",
                report.unobservable
            );
            for (u, (rot, rel)) in s
                .problem
                .system
                .unknowns
                .iter()
                .zip(errors(&report.values, truth(&s)))
            {
                assert!(
                    rot < 1e-9 && rel < 1e-9,
                    "{kind} {name} {}: rotation {rot:e} rad, translation {rel:e} relative",
                    u.name
                );
            }
            let stats = report.residuals.unwrap();
            assert!(
                stats.final_cost < 1e-12 * stats.initial_cost,
                "{name}: {stats:?}"
            );
        }
    }
}

/// The most a method's RMS error (rotation or translation, per unknown) exceeds `lm`'s, from
/// `monte_carlo` (40 seeds of 20 stops at 0.05°, 0.3 mm): Shah 1.30×, Tsai–Lenz 1.45×,
/// Park–Martin 1.45×, Daniilidis 1.47×, Li 1.64× (its translations absorb the rotation
/// noise), rounded up.
fn efficiency(name: &str) -> f64 {
    match name {
        "lm" => 1.0,
        "li" => 1.8,
        _ => 1.5,
    }
}

/// With 20 stops of PnP noise (0.05°, 0.3 mm per axis) every solver's error of each unknown is
/// within four of its own standard deviations: 4·[`efficiency`] times the norm of `lm`'s
/// standard deviations of the unknown's rotation (resp. translation) coordinates. `lm`'s
/// covariance is the Cramér–Rao bound of these data (its RMS error over 40 seeds matches it:
/// 0.035° against σ 0.039° for the camera's rotation); a Gaussian error beyond 4σ has
/// probability 6e-5.
#[test]
fn noisy_errors_stay_within_four_standard_deviations() {
    let mut lm_estimates = Vec::new();
    for kind in ["axxb", "axyb"] {
        let s = load(kind, &text(kind));
        let data = simulate(&s, 20, 2019);
        let lm = solve(&s, "lm", &data);
        let sigma = |name: &str, coords: [&str; 3]| -> f64 {
            coords
                .iter()
                .map(|c| {
                    let key = format!("{name}.{c}");
                    let (_, s) = lm
                        .standard_deviations
                        .iter()
                        .find(|(n, _)| *n == key)
                        .unwrap();
                    s * s
                })
                .sum::<f64>()
                .sqrt()
        };
        for name in closed_forms(kind).iter().chain(&["lm"]) {
            let report = solve(&s, name, &data);
            for u in &s.problem.system.unknowns {
                let (est, tru) = (report.values.unknowns[u.id.0], truth(&s).unknowns[u.id.0]);
                let e = se3::log(&(tru.inverse() * est));
                let (rot, pos) = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
                let (s_rot, s_pos) = (
                    sigma(&u.name, ["rot_x", "rot_y", "rot_z"]),
                    sigma(&u.name, ["pos_x", "pos_y", "pos_z"]),
                );
                let k = 4.0 * efficiency(name);
                assert!(
                    rot < k * s_rot && pos < k * s_pos,
                    "{kind} {name} {}: {:.4}° (σ {:.4}°), {:.3} mm (σ {:.3} mm)",
                    u.name,
                    rot.to_degrees(),
                    s_rot.to_degrees(),
                    pos * 1e3,
                    s_pos * 1e3
                );
            }
        }
        lm_estimates.push(lm.values);
    }
    // One residual, one likelihood: the maximum-likelihood AX = XB is the AX = YB one.
    for (a, b) in lm_estimates[0]
        .unknowns
        .iter()
        .zip(&lm_estimates[1].unknowns)
    {
        assert!(se3::log(&(a.inverse() * b)).norm() < 1e-9);
    }
}

#[test]
fn a_moving_target_robot_is_refused_naming_the_row() {
    let s = load("axyb", &noise_free(&text("axyb")));
    let mut data = simulate(&s, 5, 1);
    let passive = s.problem.system.robot("passive").unwrap().id;
    data.rows[3].sample.joints[passive.0][2] += 0.01;
    let err = constraint(&s).check(&s.problem.system, &data).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.starts_with("simulated row 4: robot `passive` moved: joint 3 (passive.q3)")
            && msg.contains("axbycz"),
        "{msg}"
    );
    for name in ["shah", "lm"] {
        let e = try_solve(&s, name, &data).unwrap_err();
        assert!(
            matches!(&e, SolveError::Data(DataError::BadRow { .. })),
            "{name}: {e}"
        );
    }
    // Encoder jitter of a still arm is not motion.
    data.rows[3].sample.joints[passive.0][2] -= 0.01 - 5e-5;
    constraint(&s).check(&s.problem.system, &data).unwrap();
}

#[test]
fn too_few_stops_are_refused() {
    let s = load("axxb", &noise_free(&text("axxb")));
    let data = simulate(&s, 3, 5);
    let two = Dataset {
        rows: data.rows[..2].to_vec(),
        source: None,
    };
    for name in ["park", "lm"] {
        let e = try_solve(&s, name, &two).unwrap_err();
        assert!(
            matches!(
                &e,
                SolveError::Data(DataError::TooFew {
                    needed: 3,
                    got: 2,
                    ..
                })
            ),
            "{name}: {e}"
        );
    }
    // Three rows, two of them the same row logged twice: refused by every solver.
    let mut repeated = data.clone();
    repeated.rows[2] = repeated.rows[0].clone();
    let e = try_solve(&s, "tsai", &repeated).unwrap_err();
    assert!(
        e.to_string().contains("the same stop as simulated row 1"),
        "{e}"
    );
    // Two readings of one pose (a joint a picoradian apart): only two poses.
    repeated.rows[2].sample.joints[0][0] += 1e-12;
    let e = try_solve(&s, "tsai", &repeated).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("distinct poses of the camera robot `active`")
            && e.to_string().contains("need at least 3, got 2"),
        "{e}"
    );
}

#[test]
fn a_non_unit_quaternion_is_named_with_its_row() {
    let s = load("axyb", &noise_free(&text("axyb")));
    let mut data = simulate(&s, 4, 2);
    data.rows[1].measurement[3] *= 1.5;
    let msg = constraint(&s)
        .check(&s.problem.system, &data)
        .unwrap_err()
        .to_string();
    assert!(
        msg.starts_with(
            "simulated row 2: columns camera.x … camera.qz (T_camera_target): the quaternion"
        ) && msg.contains("expected 1"),
        "{msg}"
    );
    assert!(try_solve(&s, "shah", &data).is_err());
    // A residual of such a row (e.g. the validation mismatch, which runs no check) is an
    // error, not NaN.
    let e = constraint(&s)
        .mismatch(&s.problem.system, truth(&s), &data.rows[1])
        .unwrap_err();
    assert!(e.to_string().contains("the quaternion"), "{e}");
}

#[test]
fn motions_about_one_axis_are_reported_as_degenerate() {
    for kind in ["axxb", "axyb"] {
        let s = load(kind, &noise_free(&text(kind)));
        let system = &s.problem.system;
        let active = system.robot("active").unwrap().id;
        let (camera, target) = (
            system.graph.frame("camera").unwrap(),
            system.graph.frame("target").unwrap(),
        );
        // One stop that views the target, then turns of the last joint only: every motion is
        // about the flange's z axis.
        let seed = simulate(&s, 1, 4).rows[0].clone();
        let mut data = Dataset::default();
        for k in 0..5 {
            let mut row = seed.clone();
            row.sample.joints[active.0][5] += 0.2 * k as f64;
            let t = system
                .graph
                .transform(camera, target, truth(&s), &row.sample)
                .unwrap();
            row.measurement = measured_pose::encode(&t).to_vec();
            data.rows.push(row);
        }
        for name in closed_forms(kind) {
            let e = try_solve(&s, name, &data).unwrap_err();
            let SolveError::Degenerate {
                reason,
                unobservable,
            } = &e
            else {
                panic!("{name}: {e}");
            };
            assert!(
                reason.starts_with(&format!("{name}: ")) && reason.contains("one axis"),
                "{name}: {reason}"
            );
            // About and along the joint-6 axis, which the camera (nearly aligned with the
            // flange) sees as its own z axis.
            assert_eq!(unobservable.len(), 2, "{name}: {e}");
            for u in unobservable {
                let d = u.direction.as_ref().unwrap();
                assert_eq!(d.frame, "camera");
                let z = Vector3::from(d.axis).dot(&Vector3::z()).abs();
                assert!(z > 0.99, "{name}: {:?}", d.axis);
            }
        }
    }
}

#[test]
fn unknown_and_bad_keys_are_named() {
    let t = text("axyb");
    let cases = [
        (
            edit(&t, "sigma_rotation = 0.05", "sigma_rotaton = 0.05"),
            "constraints[0].sigma_rotaton",
            "unknown field `sigma_rotaton`",
        ),
        (
            edit(&t, "max_tilt = 35", "max_tilts = 35"),
            "constraints[0].simulation.max_tilts",
            "unknown field `max_tilts`",
        ),
        (
            edit(&t, "name = \"shah\"", "name = \"shah\"\nsmoothing = 1"),
            "solvers[0].smoothing",
            "unknown field `smoothing`",
        ),
        (
            edit(&t, "sigma_position = 0.3", "sigma_position = -0.3"),
            "constraints[0].sigma_position",
            "expected a positive length",
        ),
        (
            edit(&t, "[0, 0, 0, 0, 90, 0]", "[0, 0, 0, 90, 0]"),
            "constraints[0].simulation.target_robot_joints",
            "5 joint values given; robot `passive` has 6 joints",
        ),
        (
            edit(&t, "[0, 0, 0, 0, 90, 0]", "[0, 0, 0, 0, 190, 0]"),
            "constraints[0].simulation.target_robot_joints[4]",
            "outside its limits",
        ),
        (
            edit(&t, "target = \"target\"", "target = \"camera\""),
            "constraints[0].target",
            "different frame",
        ),
    ];
    for (text, key, message) in cases {
        let e = try_load("axyb", &text).unwrap_err();
        assert_eq!(e.key(), Some(key), "{e}");
        assert!(e.to_string().contains(message), "{e}");
    }
    // AX = XB needs its world side free: a known one would bias X without a word.
    let known_world = edit(
        &without_truth(&text("axxb"), "active.base"),
        "pose = { matrix = [[-1, 0, 0, 1200], [0, -1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]] }\nunknown = true\n",
        "pose = { matrix = [[-1, 0, 0, 1200], [0, -1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]] }\n",
    );
    let e = try_load("axxb", &known_world).unwrap_err();
    assert_eq!(e.key(), Some("constraints[0].target"), "{e}");
    assert!(
        e.to_string()
            .contains("the path active.base → target crosses no unknown transform"),
        "{e}"
    );
}

/// The scenario without the `[simulation.truth."<frame>"]` table of `frame` (for a frame
/// made known).
fn without_truth(text: &str, frame: &str) -> String {
    let header = format!("[simulation.truth.\"{frame}\"]");
    let start = text.find(&header).unwrap();
    let end = text[start + header.len()..]
        .find("\n[")
        .map_or(text.len(), |i| start + header.len() + i + 1);
    format!("{}{}", &text[..start], &text[end..])
}

#[test]
fn with_the_target_unknown_too_only_the_world_side_composite_is_seen() {
    let t = edit(
        &noise_free(&text("axxb")),
        "pose = { xyz = [0, 0, 50] }",
        "pose = { xyz = [0, 0, 50] }\nunknown = true",
    );
    let s = load("axxb", &t);
    let names = constraint(&s)
        .unobservable(&s.problem.system)
        .into_iter()
        .map(|u| u.parameter)
        .collect::<Vec<_>>();
    assert_eq!(
        names,
        ["active.base, target: only their composite active.base_from_target is seen"]
    );
    let data = simulate(&s, 6, 7);
    let camera = s.problem.system.unknown_named("camera").unwrap().id;
    for name in ["park", "lm"] {
        let report = solve(&s, name, &data);
        let (rot, rel) = errors(&report.values, truth(&s))[camera.0];
        assert!(rot < 1e-9 && rel < 1e-9, "{name}: {rot:e} rad, {rel:e}");
        assert!(!report.unobservable.is_empty(), "{name}");
    }
    // The closed form leaves both parts of the composite where they were.
    let park = solve(&s, "park", &data);
    for name in ["active.base", "target"] {
        let id = s.problem.system.unknown_named(name).unwrap().id;
        assert_eq!(
            park.values.unknowns[id.0],
            s.problem.system.nominal.unknowns[id.0]
        );
    }
}

#[test]
fn closed_forms_refuse_problems_they_cannot_solve_with_a_reason() {
    let t = text("axyb");
    let refuse = |text: &str| {
        let s = load("axyb", text);
        solver(&s, "shah").supports(&s.problem).unwrap_err().reason
    };
    let kinematics = edit(
        &t,
        "# Table 2: the passive robot",
        "[[robots.calibrate]]\nparameters = [\"theta\"]\n\n# Table 2: the passive robot",
    );
    assert!(
        refuse(&kinematics).ends_with("use lm"),
        "{}",
        refuse(&kinematics)
    );
    let mount = edit(
        &t,
        "name = \"camera\"\nparent = \"active.flange\"",
        "name = \"camera\"\nparent = \"mount\"",
    );
    let mount = edit(
        &mount,
        "# T_T^F",
        "[[frames]]\nname = \"mount\"\nparent = \"active.flange\"\nunknown = true\n\n# T_T^F",
    );
    assert!(
        refuse(&mount).contains("crosses 2 unknowns (mount, camera)"),
        "{}",
        refuse(&mount)
    );
    // Both transforms known (and so no truth tables for them).
    let (truth_start, solvers) = (
        t.find("# Table 3's ω").unwrap(),
        t.find("[[solvers]]").unwrap(),
    );
    let known = format!("{}{}", &t[..truth_start], &t[solvers..]).replace("unknown = true\n", "");
    assert!(
        refuse(&known).contains("nothing to estimate"),
        "{}",
        refuse(&known)
    );
}

#[test]
fn the_simulation_views_the_target_from_the_range_and_holds_the_target_robot_still() {
    let s = load("axyb", &noise_free(&text("axyb")));
    let system = &s.problem.system;
    let (camera, target) = (
        system.graph.frame("camera").unwrap(),
        system.graph.frame("target").unwrap(),
    );
    let passive = system.robot("passive").unwrap().id;
    let data = simulate(&s, 5, 3);
    for (i, row) in data.rows.iter().enumerate() {
        assert_eq!(row.line, 1 + i as u32);
        let measured = measured_pose::decode(&row.measurement).unwrap();
        let t = system
            .graph
            .transform(camera, target, truth(&s), &row.sample)
            .unwrap();
        assert!(se3::log(&(t.inverse() * measured)).norm() < 1e-12);
        let p = t.translation.vector;
        assert!((0.3 - 1e-6..=0.6 + 1e-6).contains(&p.norm()), "{p:?}");
        // The board faces the camera within max_tilt (35°).
        let normal = t.rotation * Vector3::z();
        assert!(normal.angle(&-p) <= 35f64.to_radians() + 1e-6);
        let q = &row.sample.joints[passive.0];
        assert!(
            (q[4] - 90f64.to_radians()).abs() < 1e-12 && q[0] == 0.0,
            "{q:?}"
        );
    }
    // With joint noise, an arm at rest logs one reading.
    let noisy = load(
        "axyb",
        &edit(
            &noise_free(&text("axyb")),
            "points_per_constraint = 1\n",
            "points_per_constraint = 1\njoint_noise = 0.01\n",
        ),
    );
    let data = simulate(&noisy, 4, 3);
    let q0 = &data.rows[0].sample.joints[passive.0];
    assert!((q0[4] - 90f64.to_radians()).abs() > 0.0);
    assert!(data.rows.iter().all(|r| r.sample.joints[passive.0] == *q0));
    constraint(&noisy)
        .check(&noisy.problem.system, &data)
        .unwrap();
}

/// Per seed, per unknown: `(rotation error (rad), position error (m))`.
type Study = Vec<Vec<(f64, f64)>>;

/// The accuracy study behind [`efficiency`] and the
/// tables of `docs/constraints/axxb.md` and `axyb.md`: RMS errors over 40 seeds of 20 stops.
/// `cargo test --release -p armcal-handeye --test scenario -- --ignored --nocapture`
#[test]
#[ignore = "accuracy study, ~4 s"]
fn monte_carlo() {
    let seeds = 40;
    for kind in ["axyb", "axxb"] {
        let s = load(kind, &text(kind));
        let runs: Vec<(&str, Study)> = closed_forms(kind)
            .iter()
            .chain(&["lm"])
            .map(|name| {
                let per_seed = (0..seeds)
                    .map(|seed| {
                        let report = solve(&s, name, &simulate(&s, 20, seed));
                        report
                            .values
                            .unknowns
                            .iter()
                            .zip(&truth(&s).unknowns)
                            .map(|(e, t): (&Iso3, &Iso3)| {
                                (
                                    (e.rotation.inverse() * t.rotation).angle(),
                                    (e.translation.vector - t.translation.vector).norm(),
                                )
                            })
                            .collect()
                    })
                    .collect();
                (*name, per_seed)
            })
            .collect();
        let rms = |per_seed: &Study, u: usize| {
            let n = per_seed.len() as f64;
            (
                (per_seed.iter().map(|e| e[u].0.powi(2)).sum::<f64>() / n).sqrt(),
                (per_seed.iter().map(|e| e[u].1.powi(2)).sum::<f64>() / n).sqrt(),
            )
        };
        let lm = &runs.last().unwrap().1;
        for (name, per_seed) in &runs {
            for (u, unknown) in s.problem.system.unknowns.iter().enumerate() {
                let (rot, pos) = rms(per_seed, u);
                let (lm_rot, lm_pos) = rms(lm, u);
                println!(
                    "{kind} {name:<10} {:<12} RMS {:.4}° {:.3} mm ({:.2}×, {:.2}× lm)",
                    unknown.name,
                    rot.to_degrees(),
                    pos * 1e3,
                    rot / lm_rot,
                    pos / lm_pos
                );
                let f = efficiency(name);
                assert!(rot <= f * lm_rot && pos <= f * lm_pos, "{kind} {name}");
            }
        }
    }
}
