//! The `axbycz` constraint and the `wu2016` solver on the reference scenario
//! (`scenarios/axbycz_dual_reinovo.toml`): parsing, Jacobians, data checks, simulation, and
//! recovery of the truth by `wu2016` and `lm`.

use std::path::{Path, PathBuf};

use armcal_axbycz::{Axbycz, AxbyczPlugin, Wu2016};
use armcal_geometry::{Vector6, se3};
use armcal_lm::LmPlugin;
use armcal_problem::measured_pose::encode;
use armcal_problem::{
    BuildContext, Constraint, DataError, Dataset, Registry, SimPlan, SolveError, Solver, Status,
    Values, finite_differences,
};
use armcal_scenario::Scenario;

fn registry() -> Registry {
    let mut r = Registry::new();
    r.add_plugin(&AxbyczPlugin)
        .unwrap()
        .add_plugin(&LmPlugin)
        .unwrap();
    r
}

fn scenario_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/axbycz_dual_reinovo.toml")
}

/// The reference scenario's text with each `from` (which must occur) replaced by `to`.
fn text_with(edits: &[(&str, &str)]) -> String {
    let mut text = std::fs::read_to_string(scenario_path()).unwrap();
    for (from, to) in edits {
        assert!(
            text.contains(from),
            "the scenario no longer contains `{from}`"
        );
        text = text.replacen(from, to, 1);
    }
    text
}

fn load(edits: &[(&str, &str)]) -> Result<Scenario, armcal_scenario::ScenarioError> {
    armcal_scenario::from_str(&text_with(edits), &scenario_path(), &registry())
}

/// The scenario without PnP noise.
const NOISE_FREE: [(&str, &str); 2] = [
    ("rotation_noise = 0.05", "rotation_noise = 0"),
    ("position_noise = 0.3", "position_noise = 0"),
];

fn axbycz(scenario: &Scenario) -> &Axbycz {
    scenario.problem.constraints[0]
        .as_any()
        .downcast_ref::<Axbycz>()
        .unwrap()
}

/// A small simulation: `groups` passive configurations × `views` camera poses.
fn simulate(scenario: &Scenario, groups: usize, views: usize, purpose: &str) -> (Dataset, Values) {
    let sim = scenario.simulation.as_ref().unwrap();
    let plan = SimPlan {
        constraints: groups,
        points_per_constraint: views,
        ..sim.plan.clone()
    };
    let out =
        armcal_pipeline::simulate_blocks(&scenario.problem, &sim.truth, &plan, sim.seed, purpose)
            .unwrap();
    assert_eq!(out.dataset.rows.len(), groups * views);
    (out.dataset, sim.truth.clone())
}

/// Largest rotation (rad) and relative translation error over the unknowns.
fn worst_error(estimate: &Values, truth: &Values) -> (f64, f64) {
    estimate
        .unknowns
        .iter()
        .zip(&truth.unknowns)
        .map(|(e, t)| {
            let d = t.inverse() * e;
            (
                d.rotation.angle(),
                (e.translation.vector - t.translation.vector).norm() / t.translation.vector.norm(),
            )
        })
        .fold((0.0, 0.0), |(r, p), (a, b)| {
            (f64::max(r, a), f64::max(p, b))
        })
}

#[test]
fn the_analytic_jacobian_matches_finite_differences() {
    let scenario = load(&[]).unwrap();
    let (data, truth) = simulate(&scenario, 2, 2, "jacobian");
    let system = &scenario.problem.system;
    let c = &scenario.problem.constraints[0];
    // Away from the truth, so that the residual (and J_r⁻¹) is not trivial.
    let mut values = truth.clone();
    for (k, u) in values.unknowns.iter_mut().enumerate() {
        let k = k as f64;
        *u *= se3::exp(&Vector6::new(
            0.02,
            -0.03 * k,
            0.01,
            0.004,
            0.002 * k,
            -0.003,
        ));
    }
    for kinematics in [false, true] {
        for row in &data.rows {
            let analytic = c.linearize(system, &values, row, kinematics).unwrap();
            let numeric = finite_differences(c.as_ref(), system, &values, row, kinematics).unwrap();
            for (a, b) in analytic.residual.iter().zip(&numeric.residual) {
                assert!((a - b).abs() < 1e-15);
            }
            for (id, m) in &numeric.unknowns {
                let a = analytic
                    .unknowns
                    .iter()
                    .find(|(i, _)| i == id)
                    .map(|(_, m)| m);
                let a = a.unwrap_or_else(|| panic!("no analytic block for {id:?}"));
                let scale = m.norm().max(1.0);
                assert!(
                    (a - m).norm() < 1e-6 * scale,
                    "unknown {id:?}: {}",
                    (a - m).norm()
                );
            }
            assert_eq!(analytic.chains.is_empty(), !kinematics);
            for (id, m) in &numeric.chains {
                let a = &analytic.chains.iter().find(|(i, _)| i == id).unwrap().1;
                assert!((a - m).norm() < 1e-6 * m.norm().max(1.0), "robot {id:?}");
            }
        }
    }
}

#[test]
fn noise_free_scenario_data_give_the_truth_with_wu2016_and_lm() {
    let scenario = load(&NOISE_FREE).unwrap();
    let (data, truth) = simulate(&scenario, 4, 4, "noise-free");
    let problem = &scenario.problem;
    let nominal = &problem.system.nominal;
    let mismatch = |v: &Values| -> f64 {
        data.rows
            .iter()
            .map(|r| {
                problem.constraints[0]
                    .mismatch(&problem.system, v, r)
                    .unwrap()
            })
            .fold(0.0, f64::max)
    };
    assert!(mismatch(nominal) > 0.05, "the nominal values are far off");
    for entry in &scenario.solvers {
        entry.solver.supports(problem).unwrap();
        let report = entry.solver.solve(problem, &data, nominal).unwrap();
        assert_eq!(report.status, Status::Converged, "{}", entry.name);
        let (rot, pos) = worst_error(&report.values, &truth);
        assert!(
            rot < 1e-9 && pos < 1e-9,
            "{}: {rot:.3e} rad, {pos:.3e}",
            entry.name
        );
        assert!(mismatch(&report.values) < 1e-10);
    }
    // lm alone, from the nominal values (10° and 113 mm off), reaches the same point.
    let ctx = BuildContext {
        system: &problem.system,
        units: scenario.units,
        registry: &registry(),
    };
    let table: toml::Table = toml::from_str("kinematics = false").unwrap();
    let lm = registry()
        .solver("lm")
        .unwrap()
        .build(&table, &ctx)
        .unwrap();
    let report = lm.solve(problem, &data, nominal).unwrap();
    let (rot, pos) = worst_error(&report.values, &truth);
    assert!(
        rot < 1e-9 && pos < 1e-9,
        "lm from nominal: {rot:.3e} rad, {pos:.3e}"
    );
}

#[test]
fn wu2016_from_the_init_values_and_with_a_known_target() {
    // The target mounting known: Z is still estimated, as a check of the data.
    let scenario = load(&[
        NOISE_FREE[0],
        NOISE_FREE[1],
        ("pose = { xyz = [0, 0, 50] }\nunknown = true", "pose = { xyz = [0, 0, 50] }"),
        ("[simulation.truth.target]\nrotation = [1.5, -2.0, 2.5]\ntranslation = [3.0, -2.5, 1.5]\n", ""),
    ])
    .unwrap();
    assert_eq!(scenario.problem.system.unknowns.len(), 2);
    let (data, truth) = simulate(&scenario, 4, 4, "known target");
    let problem = &scenario.problem;
    for start in ["closed_form", "init"] {
        let table: toml::Table = toml::from_str(&format!("start = \"{start}\"")).unwrap();
        let solver: Wu2016 = Wu2016::new(armcal_problem::parse_spec(&table).unwrap()).unwrap();
        let report = solver
            .solve(problem, &data, &problem.system.nominal)
            .unwrap();
        let (rot, pos) = worst_error(&report.values, &truth);
        assert!(
            rot < 1e-9 && pos < 1e-9,
            "{start}: {rot:.3e} rad, {pos:.3e}"
        );
        let check = &report.history.last().unwrap().quantities["known_z_mismatch"];
        assert!(check[0] < 1e-9 && check[1] < 1e-9, "{check:?}");
    }
}

#[test]
fn an_unknown_key_in_the_block_is_reported_with_the_key() {
    let err = load(&[(
        "sigma_position = 0.3",
        "sigma_position = 0.3\nsigma_positon = 0.3",
    )])
    .unwrap_err();
    assert_eq!(err.key(), Some("constraints[0].sigma_positon"), "{err}");
    let err = load(&[("max_tilt = 30", "max_tilt = 30\nmax_tlt = 3")]).unwrap_err();
    assert_eq!(
        err.key(),
        Some("constraints[0].simulation.max_tlt"),
        "{err}"
    );
    let err = load(&[("sigma_rotation = 0.05", "sigma_rotation = -1")]).unwrap_err();
    assert_eq!(err.key(), Some("constraints[0].sigma_rotation"), "{err}");
    assert!(err.to_string().contains("positive angle"), "{err}");
    let err = load(&[("distance = [300, 600]", "distance = [600, 300]")]).unwrap_err();
    assert_eq!(
        err.key(),
        Some("constraints[0].simulation.distance"),
        "{err}"
    );
    let err = load(&[(
        "distance = [300, 600]",
        "distance = [300, 600]\ncamera_robot_joints = [[0, 1]]",
    )])
    .unwrap_err();
    assert!(
        err.to_string()
            .contains("1 joint ranges given; the robot has 6 joints"),
        "{err}"
    );
    let err = load(&[("target = \"target\"", "target = \"camera\"")]).unwrap_err();
    assert!(err.to_string().contains("both on robot `active`"), "{err}");
    let err = load(&[(
        "name = \"wu2016\"",
        "name = \"wu2016\"\nstart = \"nominal\"",
    )])
    .unwrap_err();
    assert_eq!(err.key(), Some("solvers[0].start"), "{err}");
}

#[test]
fn bad_rows_and_too_few_configurations_are_named() {
    let scenario = load(&[]).unwrap();
    let (data, _) = simulate(&scenario, 3, 2, "check");
    let system = &scenario.problem.system;
    let c = &scenario.problem.constraints[0];
    c.check(system, &data).unwrap();
    let mut bad = data.clone();
    bad.rows[4].measurement[3] = 3.0;
    let err = c.check(system, &bad).unwrap_err();
    assert!(
        matches!(&err, DataError::BadRow { location, message } if location == "simulated row 5" && message.contains("camera.qz")),
        "{err}"
    );
    // Two passive configurations only: Y and Z do not separate.
    let mut two = data.clone();
    two.rows.truncate(4);
    let err = c.check(system, &two).unwrap_err();
    assert!(
        err.to_string().contains("robot `passive`")
            && err.to_string().contains("need at least 3, got 2"),
        "{err}"
    );
}

#[test]
fn wu2016_refuses_what_it_cannot_solve_and_names_degenerate_data() {
    // Kinematic unknowns: refused, pointing to lm.
    let scenario = load(&[(
        "[[robots]]\nname = \"passive\"",
        "[[robots.calibrate]]\nlinks = [2]\n\n[[robots]]\nname = \"passive\"",
    )])
    .unwrap();
    let solver = Wu2016::new(Default::default()).unwrap();
    let why = solver.supports(&scenario.problem).unwrap_err();
    assert!(why.reason.contains("use lm"), "{why}");

    // Only the passive arm's first joint moves between configurations: its rotations are all
    // about its base z axis, so the rotation about it (and the translation along it) is traded
    // between Y (stored as `active.base`) and Z (`target`).
    let scenario = load(&NOISE_FREE).unwrap();
    let (mut data, truth) = simulate(&scenario, 3, 4, "degenerate");
    let problem = &scenario.problem;
    let passive = problem.system.robot("passive").unwrap().id;
    let held = data.rows[0].sample.joints[passive.0].clone();
    let c = axbycz(&scenario);
    for row in &mut data.rows {
        let mut q = held.clone();
        q[0] += 0.3 * f64::from(row.line);
        row.sample.joints[passive.0] = q;
        let b = problem
            .system
            .graph
            .transform(c.camera, c.target, &truth, &row.sample)
            .unwrap();
        row.measurement = encode(&b).to_vec();
    }
    c.check(&problem.system, &data).unwrap();
    let err = solver
        .solve(problem, &data, &problem.system.nominal)
        .unwrap_err();
    let SolveError::Degenerate {
        reason,
        unobservable,
    } = &err
    else {
        panic!("{err}")
    };
    assert!(
        reason.contains("the passive arm's pose (C) are about one axis"),
        "{reason}"
    );
    assert!(reason.contains("Y = `active.base`"), "{reason}");
    let names: Vec<&str> = unobservable.iter().map(|u| u.parameter.as_str()).collect();
    assert_eq!(unobservable.len(), 2, "{names:?}");
    // Y = active.base_from_passive.base is the stored link inverted: a rotation of Y about the
    // passive base's z axis is a rotation of `active.base` about its own z axis.
    assert_eq!(names, ["active.base.rot_z", "active.base.pos_z"]);
    assert!(
        unobservable[0].description.contains("traded with target"),
        "{:?}",
        unobservable[0]
    );
}

/// `wu2016` reports the engine's standard deviations on the scenario's unknowns, named as
/// `lm` names them; both whiten by the constraint's σ, and at their nearly equal estimates
/// they agree within 1% (the whitened rows of (W8) are, to first order, an isometric image of
/// the constraint's pose residual).
#[test]
fn wu2016_reports_the_engines_standard_deviations_as_lm_does() {
    let scenario = load(&[]).unwrap();
    let (data, _) = simulate(&scenario, 6, 5, "sigmas");
    let problem = &scenario.problem;
    let nominal = &problem.system.nominal;
    let report = |name: &str| {
        let entry = scenario.solvers.iter().find(|e| e.name == name).unwrap();
        entry.solver.solve(problem, &data, nominal).unwrap()
    };
    let (wu, lm) = (report("wu2016"), report("lm"));
    assert_eq!(
        wu.standard_deviations.len(),
        18,
        "{:?}",
        wu.standard_deviations
    );
    for (name, sigma) in &wu.standard_deviations {
        let (_, other) = lm
            .standard_deviations
            .iter()
            .find(|(n, _)| n == name)
            .unwrap_or_else(|| panic!("lm has no {name}: {:?}", lm.standard_deviations));
        assert!(
            (sigma / other - 1.0).abs() < 0.01,
            "{name}: wu2016 {sigma:.3e}, lm {other:.3e}"
        );
    }
    let c = wu.consistency.unwrap();
    assert_eq!(
        c.dof,
        6 * data.rows.len() - 18,
        "the χ² test on the constraint's rows"
    );
}
