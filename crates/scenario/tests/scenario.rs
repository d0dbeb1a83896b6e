//! Loading scenarios: a full valid file, and every kind of error with its line and key.

mod common;

use std::f64::consts::PI;
use std::path::Path;

use armcal_geometry::{Iso3, Vector3};
use armcal_kinematics::{Chain, JointKind, Param};
use armcal_problem::{GraphError, Link, RegistryError, RobotId};
use armcal_scenario::{KinematicError, Scenario, ScenarioError};
use armcal_sim::Perturbation;
use common::{TestLine, TestSolver, fixture, registry};
use rand_distr::{Distribution, StandardNormal};

const DEG: f64 = PI / 180.0;

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * (1.0 + b.abs())
}

fn iso_close(a: &Iso3, b: &Iso3) -> bool {
    (a.to_homogeneous() - b.to_homogeneous()).norm() < 1e-12
}

fn load_full() -> Scenario {
    armcal_scenario::load(&fixture("full.toml"), &registry()).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn full_scenario_builds_in_si() {
    let s = load_full();
    assert_eq!(s.name, "full_fixture");
    assert!(
        s.description
            .as_deref()
            .unwrap()
            .starts_with("Dual Reinovo")
    );
    assert_eq!(s.units.length_name(), "mm");
    let sys = &s.problem.system;

    // Robots: ids in file order, implied frames.
    let names: Vec<&str> = sys.robots.iter().map(|r| r.name.as_str()).collect();
    assert_eq!(names, ["active", "passive", "slider"]);
    for (i, r) in sys.robots.iter().enumerate() {
        assert_eq!(r.id.0, i);
        assert_eq!(sys.graph.name(r.base), format!("{}.base", r.name));
        assert_eq!(sys.graph.name(r.flange), format!("{}.flange", r.name));
        let (parent, link) = sys.graph.parent(r.flange).unwrap();
        assert_eq!((parent, link), (r.base, &Link::Chain(r.id)));
    }

    // Chains: mm → m, deg → rad, all three models, fixed and prismatic joints.
    let active = &sys.nominal.chains[0];
    assert_eq!(active.links.len(), 7);
    assert_eq!(active.dof(), 6);
    let l1 = &active.links[0];
    assert!(
        close(l1.get(Param::ALPHA).unwrap_or(0.0), 89.97 * DEG)
            && close(l1.get(Param::A).unwrap_or(0.0), 0.1059)
            && close(l1.get(Param::D).unwrap_or(0.0), 0.1365)
            && close(l1.get(Param::THETA).unwrap_or(0.0), -0.15 * DEG)
    );
    let [lo, hi] = l1.limits.unwrap();
    assert!(close(lo, -170.0 * DEG) && close(hi, 170.0 * DEG));
    let l2 = &active.links[1];
    assert_eq!(l2.model.name(), "hayati");
    assert!(
        close(l2.get(Param::BETA).unwrap_or(0.0), 0.05 * DEG)
            && close(l2.get(Param::A).unwrap_or(0.0), 0.2878)
            && l2.get(Param::D).unwrap_or(0.0) == 0.0
    );
    assert_eq!(active.links[6].joint, JointKind::Fixed);
    let slider = &sys.nominal.chains[2];
    assert_eq!(slider.links[0].model.name(), "modified_dh");
    assert_eq!(slider.links[0].joint, JointKind::Prismatic);
    assert_eq!(slider.links[0].limits, Some([0.0, 0.5])); // length unit for a prismatic joint
    assert!(close(slider.links[1].limits.unwrap()[1], PI / 2.0));

    // Unknowns in declaration order, named by their child frame.
    let unknowns: Vec<(&str, &str)> = sys
        .unknowns
        .iter()
        .map(|u| (u.name.as_str(), u.parent_name.as_str()))
        .collect();
    assert_eq!(
        unknowns,
        [("active.base", "passive.base"), ("camera", "active.flange")]
    );
    for (i, u) in sys.unknowns.iter().enumerate() {
        assert_eq!(u.id.0, i);
        assert_eq!(
            sys.graph.parent(u.frame).unwrap(),
            (u.parent, &Link::Unknown(u.id))
        );
    }

    // The three pose forms.
    let t_pa = &sys.nominal.unknowns[0]; // xyz + rpy: the paper's T_A^P
    let expected = [
        [-1.0, 0.0, 0.0, 1.2],
        [0.0, -1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ];
    let m = t_pa.to_homogeneous();
    for (i, row) in expected.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            assert!(
                (m[(i, j)] - v).abs() < 1e-12,
                "T_A^P[{i}][{j}] = {}",
                m[(i, j)]
            );
        }
    }
    let world = sys.graph.frame("world").unwrap();
    let passive_base = sys.graph.frame("passive.base").unwrap();
    let (parent, link) = sys.graph.parent(passive_base).unwrap();
    assert_eq!(parent, world);
    assert_eq!(link, &Link::Fixed(Iso3::translation(0.0, 0.0, 0.75))); // matrix form
    let slider_base = sys.graph.frame("slider.base").unwrap();
    let Link::Fixed(t) = sys.graph.parent(slider_base).unwrap().1 else {
        panic!("slider.base is fixed")
    };
    assert!((t.rotation * Vector3::x() - Vector3::y()).norm() < 1e-12); // quat_wxyz: 90° about z
    assert!(close(t.translation.vector.y, 2.0));
    assert!(sys.graph.parent(world).is_none());

    // Plugin blocks: the constraint saw its sub-table, the solvers their settings, in order.
    assert_eq!(s.problem.constraints.len(), 1);
    let line = s.problem.constraints[0]
        .as_any()
        .downcast_ref::<TestLine>()
        .unwrap();
    assert_eq!(line.camera, sys.graph.frame("camera").unwrap());
    assert_eq!(line.distance, Some([0.3, 0.5]));
    let solvers: Vec<&str> = s.solvers.iter().map(|e| e.name.as_str()).collect();
    assert_eq!(solvers, ["test_solver", "other_solver"]);
    assert_eq!(s.default_solver().unwrap().name, "test_solver");
    assert_eq!(s.solvers[0].solver.name(), "test_solver");

    // Data paths relative to the scenario file.
    let data = s.data.as_ref().unwrap();
    assert_eq!(data.measurements, fixture("data/measurements.csv"));
    assert_eq!(
        data.validation.as_deref(),
        Some(fixture("data/validation.csv").as_path())
    );
}

#[test]
fn simulation_truth_is_nominal_with_perturbations_applied() {
    let s = load_full();
    let sys = &s.problem.system;
    let sim = s.simulation.as_ref().unwrap();
    assert_eq!(sim.seed, 2019);
    assert_eq!(
        (
            sim.plan.constraints,
            sim.plan.points_per_constraint,
            sim.plan.first_id
        ),
        (7, 4, 1)
    );
    assert!(close(sim.plan.joint_noise_rad, 0.01 * DEG));
    assert_eq!(sim.plan.max_attempts, 200_000);
    let v = sim.validation.as_ref().unwrap();
    assert_eq!(
        (v.constraints, v.points_per_constraint, v.first_id),
        (2, 7, 1)
    );
    // Kinematic error on the listed robots only (checked in detail below).
    assert_ne!(sim.truth.chains[0], sys.nominal.chains[0]);
    assert_eq!(sim.truth.chains[2], sys.nominal.chains[2]);

    // `active.base` in rad (its own angle_unit), translation in mm.
    let p = Perturbation {
        child_from_parent_rotation: Some(Vector3::new(-0.0122, 0.0805, -0.1579)),
        translation: Some(Vector3::new(0.0182, 0.113, 0.0115)),
        ..Default::default()
    };
    assert!(iso_close(
        &sim.truth.unknowns[0],
        &p.apply(&sys.nominal.unknowns[0])
    ));
    // R_P^A(true) = R_P^A(nominal)·Exp(ω) (ERRATA: direction of ω).
    let omega =
        (sys.nominal.unknowns[0].rotation * sim.truth.unknowns[0].rotation.inverse()).scaled_axis();
    assert!((omega - Vector3::new(-0.0122, 0.0805, -0.1579)).norm() < 1e-12);

    let p = Perturbation {
        rotation: Some(Vector3::zeros()),
        z_axis: Some(Vector3::new(-0.0978, -0.0076, -0.0001)),
        translation: Some(Vector3::new(0.0073, -0.0068, -0.00057)),
        ..Default::default()
    };
    assert!(iso_close(
        &sim.truth.unknowns[1],
        &p.apply(&sys.nominal.unknowns[1])
    ));
    let z = sim.truth.unknowns[1].rotation * Vector3::z();
    assert!((z - Vector3::new(-0.0978, -0.0076, 0.9999).normalize()).norm() < 1e-12);
}

#[test]
fn truth_json_reports_unknowns_in_file_units() {
    let s = load_full();
    let sim = s.simulation.as_ref().unwrap();
    let json = armcal_scenario::truth_json(&s.problem.system, &sim.truth, &s.units);
    assert_eq!(
        json["units"],
        serde_json::json!({ "length": "mm", "angle": "deg" })
    );
    let camera = &json["transforms"]["camera"];
    assert_eq!(camera["parent"], "active.flange");
    assert!((camera["matrix"][0][3].as_f64().unwrap() - (-60.0 + 7.3)).abs() < 1e-9);
    assert_eq!(json["transforms"]["active.base"]["parent"], "passive.base");
    assert_eq!(json["transforms"].as_object().unwrap().len(), 2);
    // The true kinematics of every robot, as `links` tables.
    let kinematics = json["kinematics"].as_object().unwrap();
    assert_eq!(kinematics.len(), 3);
    for (r, robot) in s.problem.system.robots.iter().enumerate() {
        assert_eq!(
            kinematics[&robot.name],
            armcal_scenario::chain_json(&sim.truth.chains[r], &s.units)
        );
    }
    let beta = json["kinematics"]["active"][1]["beta"].as_f64().unwrap();
    assert!(
        (beta - sim.truth.chains[0].links[1].get(Param::BETA).unwrap_or(0.0) / DEG).abs() < 1e-9
    );
    assert_ne!(sim.truth.chains[0], s.problem.system.nominal.chains[0]);
}

#[test]
fn calibrate_entries_select_kinematic_unknowns() {
    let s = load_full();
    let sys = &s.problem.system;
    let got: Vec<(usize, usize, &str, Option<f64>)> = sys
        .kinematic_unknowns
        .iter()
        .map(|k| (k.robot.0, k.index, k.name.as_str(), k.prior_sigma))
        .collect();
    let (angle, length) = (Some(0.1 * DEG), Some(0.0005));
    let mut want = vec![
        // Entry 2 (link 1: d, theta) comes first: chain order, not entry order.
        (0, 2, "active.link1.d", Some(0.002)),
        (0, 3, "active.link1.theta", None),
        // The Hayati row: beta, no d.
        (0, 4, "active.link2.alpha", angle),
        (0, 5, "active.link2.a", length),
        (0, 6, "active.link2.theta", angle),
        (0, 7, "active.link2.beta", angle),
        // The fixed row.
        (0, 24, "active.link7.alpha", angle),
        (0, 25, "active.link7.a", length),
        (0, 26, "active.link7.d", length),
        (0, 27, "active.link7.theta", angle),
    ];
    let passive: Vec<String> = sys.nominal.chains[1]
        .parameter_names()
        .iter()
        .map(|n| format!("passive.{n}"))
        .collect();
    want.extend(
        passive
            .iter()
            .enumerate()
            .map(|(i, n)| (1, i, n.as_str(), None)),
    );
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(&want) {
        assert_eq!((g.0, g.1, g.2), (w.0, w.1, w.2));
        match (g.3, w.3) {
            (Some(a), Some(b)) => assert!(close(a, b), "{}: {a} vs {b}", g.2),
            (a, b) => assert_eq!(a, b, "{}", g.2),
        }
    }
    // Names and indices agree with the chains.
    for k in &sys.kinematic_unknowns {
        let chain = &sys.nominal.chains[k.robot.0];
        let robot = &sys.robots[k.robot.0].name;
        assert_eq!(
            k.name,
            format!("{robot}.{}", chain.parameter_names()[k.index])
        );
    }
}

#[test]
fn frame_priors_are_in_si_and_infinite_where_missing() {
    let s = load_full();
    let u = &s.problem.system.unknowns;
    let inf = f64::INFINITY;
    assert_eq!(u[0].prior_sigma, Some([inf, inf, inf, 0.01, 0.01, 0.01]));
    let [r, _, _, t, _, _] = u[1].prior_sigma.unwrap();
    assert!(close(r, DEG) && close(t, 0.005));
    assert_eq!(&u[1].prior_sigma.unwrap()[..3], &[r; 3]);
    assert_eq!(&u[1].prior_sigma.unwrap()[3..], &[t; 3]);
    // No `prior`, no prior; nor kinematic unknowns.
    let s = armcal_scenario::from_str(BASE, Path::new("x.toml"), &registry()).unwrap();
    assert_eq!(s.problem.system.unknowns[0].prior_sigma, None);
    assert!(s.problem.system.kinematic_unknowns.is_empty());
}

#[test]
fn kinematic_error_is_the_documented_gaussian_draw() {
    let s = load_full();
    let sys = &s.problem.system;
    let sim = s.simulation.as_ref().unwrap();
    let k = sim.kinematic_error.as_ref().unwrap();
    // Robots in id order whatever the file's order; overrides per parameter; SI.
    assert_eq!(k.robots, [RobotId(0), RobotId(1)]);
    assert!(close(k.alpha, 0.05 * DEG) && close(k.theta, 0.05 * DEG));
    assert!(close(k.beta, 0.01 * DEG));
    assert!(close(k.a, 0.0001) && close(k.d, 0.0001));
    assert_eq!(k.sigma(Param::BETA), k.beta);

    // One stream, robots in id order, parameters in Chain::parameters() order.
    let mut rng = armcal_sim::stream(sim.seed, "kinematic_error");
    let mut z = Vec::new();
    for r in 0..2 {
        let (nominal, truth) = (&sys.nominal.chains[r], &sim.truth.chains[r]);
        for (i, (link, p)) in nominal.parameters().into_iter().enumerate() {
            let n: f64 = StandardNormal.sample(&mut rng);
            let want = nominal.links[link].get(p).unwrap() + k.sigma(p) * n;
            assert_eq!(truth.parameter_values()[i], want, "robot {r} {p:?}");
            let delta = truth.links[link].get(p).unwrap() - nominal.links[link].get(p).unwrap();
            assert!(delta != 0.0 && delta.abs() < 6.0 * k.sigma(p), "{delta}");
            z.push(delta / k.sigma(p));
        }
        // Only parameters change: models, joints and limits are kept.
        for (t, n) in truth.links.iter().zip(&nominal.links) {
            assert_eq!(
                (t.model.name(), t.joint, t.limits),
                (n.model.name(), n.joint, n.limits)
            );
        }
    }
    // 2 robots × 28 parameters of N(0, 1): a plausible spread.
    assert_eq!(z.len(), 56);
    let rms = (z.iter().map(|v| v * v).sum::<f64>() / z.len() as f64).sqrt();
    assert!((0.6..1.4).contains(&rms), "rms {rms}");
    // The unlisted robot is nominal.
    assert_eq!(sim.truth.chains[2], sys.nominal.chains[2]);
}

/// BASE with a simulation, and this `[simulation.kinematic_error]` body.
fn with_kinematic_error(seed: u64, body: &str) -> String {
    format!(
        "{BASE}\n[simulation]\nseed = {seed}\nconstraints = 3\npoints_per_constraint = 3\n[simulation.kinematic_error]\n{body}"
    )
}

fn true_chains(text: &str) -> (Vec<Chain>, Vec<Chain>, Option<KinematicError>) {
    let s = armcal_scenario::from_str(text, Path::new("x.toml"), &registry())
        .unwrap_or_else(|e| panic!("{e}"));
    let sim = s.simulation.unwrap();
    (
        s.problem.system.nominal.chains,
        sim.truth.chains,
        sim.kinematic_error,
    )
}

#[test]
fn kinematic_error_is_deterministic_per_seed_and_only_on_listed_robots() {
    let body = "angle = 0.05\nlength = 0.1\n";
    let (nominal, a, k) = true_chains(&with_kinematic_error(7, body));
    let (_, b, _) = true_chains(&with_kinematic_error(7, body));
    let (_, c, _) = true_chains(&with_kinematic_error(8, body));
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert!(a.iter().zip(&nominal).all(|(t, n)| t != n));
    // Default: every robot.
    assert_eq!(k.unwrap().robots, [RobotId(0), RobotId(1)]);

    // Only `passive`.
    let (_, only, k) = true_chains(&with_kinematic_error(
        7,
        "angle = 0.05\nlength = 0.1\nrobots = [\"passive\"]\n",
    ));
    assert_eq!(k.unwrap().robots, [RobotId(1)]);
    assert_eq!(only[0], nominal[0]);
    assert_ne!(only[1], nominal[1]);

    // A zero sigma leaves its parameters exactly nominal and keeps the others' draws.
    let (_, no_theta, _) = true_chains(&with_kinematic_error(
        7,
        "angle = 0.05\nlength = 0.1\ntheta = 0\n",
    ));
    for (r, chain) in no_theta.iter().enumerate() {
        for (link, p) in chain.parameters() {
            let v = chain.links[link].get(p);
            if p == Param::THETA {
                assert_eq!(v, nominal[r].links[link].get(p));
            } else {
                assert_eq!(v, a[r].links[link].get(p));
            }
        }
    }
    // No sigma at all: nothing changes, but the table is recorded.
    let (_, zero, k) = true_chains(&with_kinematic_error(7, ""));
    assert_eq!(zero, nominal);
    assert_eq!(k.unwrap().alpha, 0.0);
    // Without the table, no kinematic error.
    let text =
        format!("{BASE}\n[simulation]\nseed = 1\nconstraints = 3\npoints_per_constraint = 3\n");
    let (nominal, truth, k) = true_chains(&text);
    assert_eq!((truth, k), (nominal, None));
}

/// A scenario whose only robot has these link rows (TOML inline tables).
fn one_robot(units: &str, rows: &[String]) -> String {
    format!(
        "schema_version = 1\nname = \"rt\"\n[units]\n{units}\n[[robots]]\nname = \"arm\"\nlinks = [\n{}\n]\n[[solvers]]\nname = \"test_solver\"\n",
        rows.join(",\n")
    )
}

/// chain_json's rows as TOML inline tables (JSON strings, numbers and arrays are TOML values).
fn toml_rows(rows: &serde_json::Value) -> Vec<String> {
    rows.as_array()
        .unwrap()
        .iter()
        .map(|row| {
            let fields: Vec<String> = row
                .as_object()
                .unwrap()
                .iter()
                .map(|(k, v)| format!("{k} = {v}"))
                .collect();
            format!("{{ {} }}", fields.join(", "))
        })
        .collect()
}

#[test]
fn chain_json_rows_read_back_as_the_same_chain() {
    let s = load_full();
    let chains = &s.simulation.as_ref().unwrap().truth.chains;
    for (units_toml, units) in [
        ("length = \"mm\"\nangle = \"deg\"", s.units),
        (
            "length = \"m\"\nangle = \"rad\"",
            armcal_problem::Units {
                length: armcal_problem::LengthUnit::M,
                angle: armcal_problem::AngleUnit::Rad,
            },
        ),
    ] {
        let exact = units.length_name() == "m";
        for chain in chains {
            let rows = armcal_scenario::chain_json(chain, &units);
            let text = one_robot(units_toml, &toml_rows(&rows));
            let back = armcal_scenario::from_str(&text, Path::new("rt.toml"), &registry())
                .unwrap_or_else(|e| panic!("{e}\n{text}"));
            let back = &back.problem.system.nominal.chains[0];
            if exact {
                assert_eq!(back, chain);
                continue;
            }
            assert_eq!(back.links.len(), chain.links.len());
            for (b, c) in back.links.iter().zip(&chain.links) {
                assert_eq!((b.model.name(), b.joint), (c.model.name(), c.joint));
                for p in [Param::ALPHA, Param::A, Param::D, Param::THETA, Param::BETA] {
                    let (bp, cp) = (b.get(p).unwrap_or(0.0), c.get(p).unwrap_or(0.0));
                    assert!(close(bp, cp), "{p:?}: {bp} vs {cp}");
                }
                match (b.limits, c.limits) {
                    (Some(x), Some(y)) => assert!(close(x[0], y[0]) && close(x[1], y[1])),
                    (x, y) => assert_eq!(x, y),
                }
            }
        }
    }
    // The layout: `joint` only when not revolute, `d` not on Hayati rows, `beta` only there,
    // limits in the length unit for a prismatic joint.
    let rows = armcal_scenario::chain_json(&s.problem.system.nominal.chains[0], &s.units);
    assert!(rows[0].get("joint").is_none() && rows[0].get("beta").is_none());
    assert!(rows[1].get("d").is_none() && rows[1]["model"] == "hayati");
    assert_eq!(rows[6]["joint"], "fixed");
    assert!((rows[0]["limits"][1].as_f64().unwrap() - 170.0).abs() < 1e-9);
    let rows = armcal_scenario::chain_json(&s.problem.system.nominal.chains[2], &s.units);
    assert_eq!(rows[0]["joint"], "prismatic");
    assert!((rows[0]["limits"][1].as_f64().unwrap() - 500.0).abs() < 1e-9);
}

#[test]
fn neither_data_nor_simulation_is_valid() {
    let s = armcal_scenario::from_str(BASE, Path::new("x.toml"), &registry()).unwrap();
    assert!(s.data.is_none() && s.simulation.is_none());
    assert_eq!(s.problem.system.unknowns.len(), 1);
    assert_eq!(s.solvers[0].solver.name(), "test_solver");
}

// ---------------------------------------------------------------------------------------
// Errors. Each is checked for the file, the line (and column where stable) and the key.

/// A small valid scenario the error cases modify.
const BASE: &str = r#"schema_version = 1
name = "base"

[units]
length = "mm"
angle = "deg"

[[robots]]
name = "active"
links = [
  { model = "dh", alpha = 90, a = 100, d = 130, theta = 0 },
  { model = "hayati", alpha = 0.2, a = 290, theta = 90, beta = 0.05 },
  { model = "dh", joint = "fixed", alpha = 0, a = 0.1, d = 2.2, theta = -90 },
]

[[robots]]
name = "passive"
links = [{ model = "dh", alpha = 90, a = 100, d = 130, theta = 0 }]

[[frames]]
name = "active.base"
parent = "passive.base"
pose = { xyz = [1200, 0, 0], rpy = [0, 0, 180] }
unknown = true

[[frames]]
name = "camera"
parent = "active.flange"
pose = { xyz = [0, 0, 26] }

[[frames]]
name = "target"
parent = "passive.flange"
pose = { xyz = [0, 0, 50] }

[[constraints]]
type = "test_line"
camera = "camera"
point = "target"
[constraints.simulation]
distance = [300, 500]

[[solvers]]
name = "test_solver"
max_iterations = 100
"#;

fn load_err(text: &str) -> ScenarioError {
    match armcal_scenario::from_str(text, Path::new("scenarios/x.toml"), &registry()) {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => e,
    }
}

/// The 1-based line of the `nth` (0-based) line containing `needle`.
fn line_of(text: &str, needle: &str, nth: usize) -> usize {
    text.lines()
        .enumerate()
        .filter(|(_, l)| l.contains(needle))
        .nth(nth)
        .unwrap_or_else(|| panic!("`{needle}` not in text"))
        .0
        + 1
}

fn replace(old: &str, new: &str) -> String {
    assert!(BASE.contains(old), "`{old}` not in BASE");
    BASE.replacen(old, new, 1)
}

fn graph_error(e: &ScenarioError) -> &GraphError {
    match e {
        ScenarioError::Graph { error, .. } => error,
        _ => panic!("not a graph error: {e}"),
    }
}

/// Asserts the message starts with `scenarios/x.toml:<line>:` and names `key`.
fn assert_at(e: &ScenarioError, line: usize, key: &str) {
    let msg = e.to_string();
    assert!(
        msg.starts_with(&format!("scenarios/x.toml:{line}:")),
        "wrong line (want {line}): {msg}"
    );
    assert!(
        msg.contains(&format!("key `{key}`: ")),
        "no key `{key}`: {msg}"
    );
    assert_eq!(e.key(), Some(key), "{msg}");
    assert_eq!(e.location().unwrap().line, Some(line));
}

#[test]
fn malformed_toml_gives_line_and_column() {
    let text = replace("point = \"target\"", "point = \"target");
    let e = load_err(&text);
    assert!(matches!(e, ScenarioError::Syntax { .. }), "{e}");
    let line = line_of(&text, "point = \"target", 0);
    assert!(
        e.to_string()
            .starts_with(&format!("scenarios/x.toml:{line}:")),
        "{e}"
    );
    assert!(e.location().unwrap().column.is_some());
}

#[test]
fn unknown_top_level_key() {
    let text = replace("name = \"base\"", "name = \"base\"\ncolour = \"red\"");
    let e = load_err(&text);
    assert_at(&e, 3, "colour");
    assert_eq!(e.location().unwrap().column, Some(1));
    assert!(
        e.to_string()
            .contains("unknown field `colour`, expected one of"),
        "{e}"
    );
}

#[test]
fn unknown_key_in_a_link_row() {
    let text = replace("a = 290, theta = 90,", "a = 290, theta = 90, offset = 3,");
    let e = load_err(&text);
    assert_at(&e, line_of(&text, "offset", 0), "robots[0].links[1].offset");
}

#[test]
fn unknown_key_in_a_robot() {
    let text = replace("name = \"passive\"", "name = \"passive\"\ncolor = 1");
    assert_at(
        &load_err(&text),
        line_of(&text, "color", 0),
        "robots[1].color",
    );
}

#[test]
fn unknown_key_in_a_frame_and_its_pose() {
    let text = replace(
        "pose = { xyz = [0, 0, 26] }",
        "pose = { xyz = [0, 0, 26] }\nfixed = true",
    );
    assert_at(
        &load_err(&text),
        line_of(&text, "fixed = true", 0),
        "frames[1].fixed",
    );
    let text = replace(
        "pose = { xyz = [0, 0, 26] }",
        "pose = { xyz = [0, 0, 26], ypr = [0, 0, 0] }",
    );
    assert_at(
        &load_err(&text),
        line_of(&text, "ypr", 0),
        "frames[1].pose.ypr",
    );
}

#[test]
fn wrong_type_names_the_key_and_the_expected_type() {
    let text = replace("alpha = 0, a = 0.1", "alpha = \"a\", a = 0.1");
    let e = load_err(&text);
    let line = line_of(&text, "alpha = \"a\"", 0);
    let column = text.lines().nth(line - 1).unwrap().find("\"a\"").unwrap() + 1;
    assert_eq!(
        e.to_string(),
        format!(
            "scenarios/x.toml:{line}:{column}: key `robots[0].links[2].alpha`: invalid type: string \"a\", expected f64"
        )
    );
}

#[test]
fn wrong_units_and_missing_keys() {
    let e = load_err(&replace("angle = \"deg\"", "angle = \"grad\""));
    assert_at(&e, 6, "units.angle");
    assert!(e.to_string().contains("expected `deg` or `rad`"), "{e}");

    let text = replace("name = \"passive\"\n", "");
    let e = load_err(&text);
    assert_eq!(e.key(), Some("robots[1].name"), "{e}");
    assert!(e.to_string().contains("missing field `name`"), "{e}");

    let e = load_err(&replace("schema_version = 1", "schema_version = 2"));
    assert_at(&e, 1, "schema_version");
    assert!(
        e.to_string().contains("unsupported schema_version 2"),
        "{e}"
    );
}

#[test]
fn hayati_row_with_d_and_dh_row_without_d() {
    let text = replace("a = 290, theta = 90,", "a = 290, d = 5, theta = 90,");
    let e = load_err(&text);
    assert_at(&e, line_of(&text, "d = 5", 0), "robots[0].links[1].d");
    assert!(
        e.to_string()
            .contains("a `hayati` link has no `d`: it takes alpha, a, theta and beta"),
        "{e}"
    );

    let text = replace("a = 0.1, d = 2.2, theta = -90", "a = 0.1, theta = -90");
    let e = load_err(&text);
    assert_at(
        &e,
        line_of(&text, "a = 0.1, theta", 0),
        "robots[0].links[2].d",
    );
    assert!(e.to_string().contains("missing field `d`"), "{e}");

    let text = replace("theta = 0 },\n", "theta = 0, beta = 1 },\n");
    assert_at(
        &load_err(&text),
        line_of(&text, "beta = 1", 0),
        "robots[0].links[0].beta",
    );
}

#[test]
fn unknown_key_in_a_constraint_block_is_located_through_parse_spec() {
    let text = replace(
        "distance = [300, 500]",
        "distance = [300, 500]\ndistanse = 1",
    );
    let e = load_err(&text);
    assert!(matches!(e, ScenarioError::Spec { .. }), "{e}");
    assert_at(
        &e,
        line_of(&text, "distanse", 0),
        "constraints[0].simulation.distanse",
    );
    assert!(e.to_string().contains("unknown field `distanse`"), "{e}");

    let text = replace("camera = \"camera\"", "camera = 3");
    let e = load_err(&text);
    assert_at(&e, line_of(&text, "camera = 3", 0), "constraints[0].camera");

    let text = replace("camera = \"camera\"", "camera = \"lens\"");
    let e = load_err(&text);
    assert_at(
        &e,
        line_of(&text, "camera = \"lens\"", 0),
        "constraints[0].camera",
    );
    assert!(e.to_string().contains("unknown frame `lens`"), "{e}");

    let text = replace("point = \"target\"", "point = \"target\"\nextra = 1");
    assert_at(
        &load_err(&text),
        line_of(&text, "extra = 1", 0),
        "constraints[0].extra",
    );
}

#[test]
fn unknown_constraint_type_lists_the_registered_ones() {
    let text = replace("type = \"test_line\"", "type = \"laser_line\"");
    let e = load_err(&text);
    assert_at(&e, line_of(&text, "laser_line", 0), "constraints[0].type");
    assert!(
        matches!(&e, ScenarioError::Registry { error, .. } if matches!(**error, RegistryError::Unknown { .. })),
        "{e}"
    );
    assert!(
        e.to_string()
            .contains("unknown constraint type `laser_line`; registered: test_line"),
        "{e}"
    );

    let text = replace("type = \"test_line\"\n", "");
    let e = load_err(&text);
    assert_eq!(e.key(), Some("constraints[0].type"));
    assert!(
        e.to_string()
            .contains("missing field `type` (one of: test_line)"),
        "{e}"
    );
}

#[test]
fn solver_errors() {
    let text = replace("name = \"test_solver\"", "name = \"newton\"");
    let e = load_err(&text);
    assert_at(&e, line_of(&text, "newton", 0), "solvers[0].name");
    assert!(
        e.to_string()
            .contains("unknown solver `newton`; registered: other_solver, test_solver"),
        "{e}"
    );

    let text = replace("max_iterations = 100", "max_iters = 100");
    assert_at(
        &load_err(&text),
        line_of(&text, "max_iters", 0),
        "solvers[0].max_iters",
    );

    let text = replace(
        "[[solvers]]\nname = \"test_solver\"\nmax_iterations = 100\n",
        "",
    );
    let e = load_err(&text);
    assert_eq!(e.key(), Some("solvers"));
    assert!(e.to_string().contains("at least one solver"), "{e}");
}

#[test]
fn duplicate_frame() {
    let text = replace(
        "[[frames]]\nname = \"target\"",
        "[[frames]]\nname = \"camera\"",
    );
    let e = load_err(&text);
    assert!(
        *graph_error(&e) == GraphError::DuplicateFrame("camera".into()),
        "{e}"
    );
    assert_at(&e, line_of(&text, "name = \"camera\"", 1), "frames[2].name");
}

#[test]
fn missing_parent_frame() {
    let text = replace("parent = \"passive.flange\"", "parent = \"nowhere\"");
    let e = load_err(&text);
    assert!(
        matches!(graph_error(&e), GraphError::UnknownFrame { .. }),
        "{e}"
    );
    assert_at(&e, line_of(&text, "nowhere", 0), "frames[2].parent");
    assert!(e.to_string().contains("unknown frame `nowhere`"), "{e}");
}

#[test]
fn frame_with_two_parents() {
    let text = format!("{BASE}\n[[frames]]\nname = \"active.flange\"\nparent = \"target\"\n");
    let e = load_err(&text);
    assert!(
        matches!(graph_error(&e), GraphError::TwoParents { .. }),
        "{e}"
    );
    assert_at(
        &e,
        line_of(&text, "parent = \"target\"", 0),
        "frames[3].parent",
    );
    assert!(e.to_string().contains("two parents"), "{e}");
}

#[test]
fn disconnected_frame() {
    let text = format!("{BASE}\n[[frames]]\nname = \"island\"\n");
    let e = load_err(&text);
    assert!(
        matches!(graph_error(&e), GraphError::Disconnected { .. }),
        "{e}"
    );
    assert_at(&e, line_of(&text, "name = \"island\"", 0) - 1, "frames[3]");
    assert!(e.to_string().contains("island"), "{e}");
}

#[test]
fn frame_loop() {
    let text = replace("parent = \"passive.base\"", "parent = \"active.flange\"");
    let e = load_err(&text);
    assert!(matches!(graph_error(&e), GraphError::Cycle { .. }), "{e}");
    assert_at(
        &e,
        line_of(&text, "parent = \"active.flange\"", 0),
        "frames[0].parent",
    );
}

#[test]
fn truth_only_for_unknown_frames() {
    let sim = "\n[simulation]\nseed = 1\nconstraints = 3\npoints_per_constraint = 3\n";
    let text = format!("{BASE}{sim}[simulation.truth.target]\ntranslation = [1, 0, 0]\n");
    let e = load_err(&text);
    assert_at(
        &e,
        line_of(&text, "[simulation.truth.target]", 0),
        "simulation.truth.target",
    );
    assert!(
        e.to_string().contains("frame `target` is not unknown"),
        "{e}"
    );
    assert!(e.to_string().contains("unknown frame: active.base"), "{e}");

    let text =
        format!("{BASE}{sim}[simulation.truth.\"passive.flange2\"]\ntranslation = [1, 0, 0]\n");
    let e = load_err(&text);
    assert_at(
        &e,
        line_of(&text, "passive.flange2", 0),
        "simulation.truth.\"passive.flange2\"",
    );
    assert!(
        e.to_string()
            .contains("there is no frame `passive.flange2`"),
        "{e}"
    );

    let text = format!("{BASE}{sim}[simulation.truth.\"active.base\"]\ntranslaton = [1, 0, 0]\n");
    let e = load_err(&text);
    assert_at(
        &e,
        line_of(&text, "translaton", 0),
        "simulation.truth.\"active.base\".translaton",
    );

    let text = format!("{BASE}{sim}[simulation.truth.\"active.base\"]\nz_axis = [0, 0, -1]\n");
    assert_at(
        &load_err(&text),
        line_of(&text, "z_axis", 0),
        "simulation.truth.\"active.base\".z_axis",
    );
}

#[test]
fn simulation_values_are_checked() {
    let text =
        format!("{BASE}\n[simulation]\nseed = -1\nconstraints = 3\npoints_per_constraint = 3\n");
    let e = load_err(&text);
    assert_at(&e, line_of(&text, "seed = -1", 0), "simulation.seed");
    let text =
        format!("{BASE}\n[simulation]\nseed = 1\nconstraints = 0\npoints_per_constraint = 3\n");
    assert_at(
        &load_err(&text),
        line_of(&text, "constraints = 0", 0),
        "simulation.constraints",
    );
    let text = format!(
        "{BASE}\n[simulation]\nseed = 1\nconstraints = 3\npoints_per_constraint = 3\njoint_noise = -0.1\n"
    );
    assert_at(
        &load_err(&text),
        line_of(&text, "joint_noise", 0),
        "simulation.joint_noise",
    );
}

#[test]
fn pose_forms_are_exclusive_and_checked() {
    let text = replace(
        "pose = { xyz = [0, 0, 26] }",
        "pose = { rpy = [0, 0, 1], quat_wxyz = [1, 0, 0, 0] }",
    );
    assert_at(
        &load_err(&text),
        line_of(&text, "quat_wxyz", 0),
        "frames[1].pose.quat_wxyz",
    );
    let text = replace(
        "pose = { xyz = [0, 0, 26] }",
        "pose = { matrix = [[1, 0, 0, 0], [0, 2, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]] }",
    );
    let e = load_err(&text);
    assert_at(&e, line_of(&text, "matrix", 0), "frames[1].pose.matrix");
    assert!(e.to_string().contains("not a rotation matrix"), "{e}");
    let text = replace(
        "pose = { xyz = [0, 0, 26] }",
        "pose = { xyz = [0, nan, 26] }",
    );
    assert!(
        load_err(&text)
            .to_string()
            .contains("expected a finite number")
    );
}

#[test]
fn unreadable_file() {
    let e = armcal_scenario::load(Path::new("/nonexistent/x.toml"), &registry()).unwrap_err();
    assert!(matches!(e, ScenarioError::Read { .. }));
    assert!(
        e.to_string()
            .starts_with("/nonexistent/x.toml: cannot read the scenario file"),
        "{e}"
    );
}

#[test]
fn solver_settings_reach_the_solver() {
    let s = armcal_scenario::from_str(BASE, Path::new("x.toml"), &registry()).unwrap();
    let solver = format!("{:?}", s.solvers[0].solver);
    assert_eq!(
        solver,
        format!(
            "{:?}",
            TestSolver {
                name: "test_solver",
                max_iterations: 100
            }
        )
    );
}

/// BASE with these `[[robots.calibrate]]` entries for the first robot (`active`: a DH row, a
/// Hayati row and a fixed DH row).
fn with_calibrate(entries: &str) -> String {
    replace(
        "[[robots]]\nname = \"passive\"",
        &format!("{entries}\n[[robots]]\nname = \"passive\""),
    )
}

#[test]
fn calibrate_in_base_selects_per_link_models() {
    let text = with_calibrate(
        "[[robots.calibrate]]\nlinks = [2, 3]\nparameters = [\"beta\", \"d\", \"theta\"]\nprior = { angle = 0.5 }",
    );
    let s = armcal_scenario::from_str(&text, Path::new("x.toml"), &registry())
        .unwrap_or_else(|e| panic!("{e}"));
    let names: Vec<(&str, usize, Option<f64>)> = s
        .problem
        .system
        .kinematic_unknowns
        .iter()
        .map(|k| (k.name.as_str(), k.index, k.prior_sigma))
        .collect();
    let a = Some(0.5 * DEG);
    // Link 2 is Hayati (theta, beta; no d), link 3 DH (d, theta; no beta).
    assert_eq!(
        names,
        [
            ("active.link2.theta", 6, a),
            ("active.link2.beta", 7, a),
            ("active.link3.d", 10, None),
            ("active.link3.theta", 11, a),
        ]
    );
    // Inline form, defaults: everything.
    let text = replace("theta = -90 },\n]", "theta = -90 },\n]\ncalibrate = [{}]");
    let s = armcal_scenario::from_str(&text, Path::new("x.toml"), &registry())
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.problem.system.kinematic_unknowns.len(), 12);
}

#[test]
fn calibrate_link_index_out_of_range() {
    for bad in ["4", "0", "-1"] {
        let text = with_calibrate(&format!("[[robots.calibrate]]\nlinks = [1, {bad}]"));
        let e = load_err(&text);
        assert_at(
            &e,
            line_of(&text, "links = [1,", 0),
            "robots[0].calibrate[0].links[1]",
        );
        assert!(
            e.to_string().contains(&format!(
                "link {bad} is out of range: the robot has links 1 to 3"
            )),
            "{e}"
        );
    }
    let text = with_calibrate("[[robots.calibrate]]\nlinks = [2, 2]");
    let e = load_err(&text);
    assert_at(
        &e,
        line_of(&text, "links = [2, 2]", 0),
        "robots[0].calibrate[0].links[1]",
    );
    assert!(e.to_string().contains("link 2 is listed twice"), "{e}");
    let text = with_calibrate("[[robots.calibrate]]\nlinks = [1.5]");
    let e = load_err(&text);
    assert_at(
        &e,
        line_of(&text, "links = [1.5]", 0),
        "robots[0].calibrate[0].links[0]",
    );
    assert!(
        e.to_string()
            .contains("invalid type: floating point `1.5`, expected a 1-based link index"),
        "{e}"
    );
    let text = with_calibrate("[[robots.calibrate]]\nlinks = []");
    assert_at(
        &load_err(&text),
        line_of(&text, "links = []", 0),
        "robots[0].calibrate[0].links",
    );
}

#[test]
fn calibrate_parameter_no_selected_link_has() {
    let text =
        with_calibrate("[[robots.calibrate]]\nlinks = [1, 3]\nparameters = [\"a\", \"beta\"]");
    let e = load_err(&text);
    assert_at(
        &e,
        line_of(&text, "parameters =", 0),
        "robots[0].calibrate[0].parameters[1]",
    );
    assert!(
        e.to_string()
            .contains("no selected link has a `beta`: only `hayati` links do"),
        "{e}"
    );
    let text = with_calibrate("[[robots.calibrate]]\nlinks = [2]\nparameters = [\"d\"]");
    let e = load_err(&text);
    assert_at(
        &e,
        line_of(&text, "parameters =", 0),
        "robots[0].calibrate[0].parameters[0]",
    );
    assert!(
        e.to_string()
            .contains("no selected link has a `d`: only `dh` and `modified_dh` links do"),
        "{e}"
    );
    // Not a parameter at all, or not a list.
    let text = with_calibrate("[[robots.calibrate]]\nparameters = [\"gamma\"]");
    let e = load_err(&text);
    assert_at(
        &e,
        line_of(&text, "gamma", 0),
        "robots[0].calibrate[0].parameters[0]",
    );
    // Names are the models' own (open), so the message lists what the selected links have.
    assert!(
        e.to_string().contains(
            "no selected link has a `gamma`: the selected links have alpha, a, d, theta, beta"
        ),
        "{e}"
    );
    let text = with_calibrate("[[robots.calibrate]]\nparameters = \"some\"");
    let e = load_err(&text);
    assert_at(
        &e,
        line_of(&text, "\"some\"", 0),
        "robots[0].calibrate[0].parameters",
    );
    assert!(
        e.to_string()
            .contains("expected \"all\" or a list of parameter names"),
        "{e}"
    );
    let text = with_calibrate("[[robots.calibrate]]\nlinks = 2");
    let e = load_err(&text);
    assert_at(
        &e,
        line_of(&text, "links = 2", 0),
        "robots[0].calibrate[0].links",
    );
    assert!(
        e.to_string()
            .contains("expected \"all\" or a list of 1-based link indices"),
        "{e}"
    );
}

#[test]
fn calibrate_entries_may_not_overlap() {
    let text = with_calibrate(
        "[[robots.calibrate]]\nlinks = [2]\n[[robots.calibrate]]\nparameters = [\"alpha\", \"theta\"]",
    );
    let e = load_err(&text);
    assert_at(
        &e,
        line_of(&text, "parameters =", 0),
        "robots[0].calibrate[1].parameters[0]",
    );
    assert!(
        e.to_string().contains(
            "parameter `active.link2.alpha` is selected twice: `robots[0].calibrate[0]` already selects it"
        ),
        "{e}"
    );
    // Overlap through the links, and through two "all" entries (reported at the entry).
    let text = with_calibrate(
        "[[robots.calibrate]]\nparameters = [\"theta\"]\n[[robots.calibrate]]\nlinks = [3, 1]",
    );
    let e = load_err(&text);
    assert_at(
        &e,
        line_of(&text, "links = [3, 1]", 0),
        "robots[0].calibrate[1].links[1]",
    );
    assert!(e.to_string().contains("`active.link1.theta`"), "{e}");
    let text = with_calibrate("[[robots.calibrate]]\n[[robots.calibrate]]");
    let e = load_err(&text);
    assert_at(
        &e,
        line_of(&text, "[[robots.calibrate]]", 1),
        "robots[0].calibrate[1]",
    );
    // Disjoint entries are fine.
    let text = with_calibrate(
        "[[robots.calibrate]]\nparameters = [\"theta\"]\n[[robots.calibrate]]\nparameters = [\"a\", \"alpha\"]",
    );
    let s = armcal_scenario::from_str(&text, Path::new("x.toml"), &registry()).unwrap();
    assert_eq!(s.problem.system.kinematic_unknowns.len(), 9);
}

#[test]
fn calibrate_priors_are_checked() {
    let text = with_calibrate("[[robots.calibrate]]\nprior = { angle = 0 }");
    let e = load_err(&text);
    assert_at(
        &e,
        line_of(&text, "prior", 0),
        "robots[0].calibrate[0].prior.angle",
    );
    assert!(
        e.to_string().contains("expected a standard deviation > 0"),
        "{e}"
    );
    let text = with_calibrate("[[robots.calibrate]]\nprior = { lenght = 1 }");
    let e = load_err(&text);
    assert_at(
        &e,
        line_of(&text, "lenght", 0),
        "robots[0].calibrate[0].prior.lenght",
    );
    let text = with_calibrate(
        "[[robots.calibrate]]\nparameters = [\"theta\"]\nprior = { angle = 1, length = 1 }",
    );
    let e = load_err(&text);
    assert_at(
        &e,
        line_of(&text, "prior", 0),
        "robots[0].calibrate[0].prior.length",
    );
    assert!(
        e.to_string()
            .contains("no parameter selected by this entry is a length (a, d;"),
        "{e}"
    );
}

#[test]
fn unknown_key_in_a_calibrate_entry() {
    let text = with_calibrate("[[robots.calibrate]]\nlink = [1]");
    let e = load_err(&text);
    assert_at(
        &e,
        line_of(&text, "link = [1]", 0),
        "robots[0].calibrate[0].link",
    );
    assert!(
        e.to_string()
            .contains("unknown field `link`, expected one of `links`, `parameters`, `prior`"),
        "{e}"
    );
}

#[test]
fn prior_only_on_unknown_frames() {
    let text = replace(
        "pose = { xyz = [0, 0, 26] }",
        "pose = { xyz = [0, 0, 26] }\nprior = { rotation = 1 }",
    );
    let e = load_err(&text);
    assert_at(&e, line_of(&text, "prior = ", 0), "frames[1].prior");
    assert!(
        e.to_string().contains(
            "frame `camera` is not unknown: a `prior` is only allowed with `unknown = true`"
        ),
        "{e}"
    );
    let text = replace(
        "unknown = true",
        "unknown = true\nprior = { rotation = -1 }",
    );
    assert_at(
        &load_err(&text),
        line_of(&text, "prior = ", 0),
        "frames[0].prior.rotation",
    );
    let text = replace("unknown = true", "unknown = true\nprior = { xyz = 1 }");
    assert_at(
        &load_err(&text),
        line_of(&text, "prior = ", 0),
        "frames[0].prior.xyz",
    );
}

#[test]
fn kinematic_error_is_checked() {
    let text = with_kinematic_error(1, "angle = 0.1\nrobots = [\"active\", \"pasive\"]\n");
    let e = load_err(&text);
    assert_at(
        &e,
        line_of(&text, "robots = [", 0),
        "simulation.kinematic_error.robots[1]",
    );
    assert!(
        e.to_string()
            .contains("there is no robot `pasive`; robots: active, passive"),
        "{e}"
    );
    let text = with_kinematic_error(1, "robots = [\"active\", \"active\"]\n");
    let e = load_err(&text);
    assert!(
        e.to_string().contains("robot `active` is listed twice"),
        "{e}"
    );
    let text = with_kinematic_error(1, "robots = []\n");
    assert_at(
        &load_err(&text),
        line_of(&text, "robots = []", 0),
        "simulation.kinematic_error.robots",
    );
    let text = with_kinematic_error(1, "angle = 0.1\nsigma = 1\n");
    let e = load_err(&text);
    assert_at(
        &e,
        line_of(&text, "sigma = 1", 0),
        "simulation.kinematic_error.sigma",
    );
    assert!(e.to_string().contains("unknown field `sigma`"), "{e}");
    let text = with_kinematic_error(1, "length = 0.1\nd = -1\n");
    let e = load_err(&text);
    assert_at(
        &e,
        line_of(&text, "d = -1", 0),
        "simulation.kinematic_error.d",
    );
    assert!(
        e.to_string().contains("expected a standard deviation ≥ 0"),
        "{e}"
    );
}

/// `reseed(s)` is the file with `seed = s`: the same simulation, the truth's kinematic error
/// drawn again; a scenario without `[simulation]` has nothing to reseed.
#[test]
fn reseeding_is_editing_the_seed_in_the_file() {
    let body = "angle = 0.05\nlength = 0.1\n";
    let load = |text: &str| armcal_scenario::from_str(text, Path::new("x.toml"), &registry());
    let mut reseeded = load(&with_kinematic_error(7, body)).unwrap();
    assert!(reseeded.reseed(8));
    let edited = load(&with_kinematic_error(8, body)).unwrap();
    assert_eq!(reseeded.simulation, edited.simulation);
    assert_ne!(
        reseeded.simulation.unwrap().truth,
        load(&with_kinematic_error(7, body))
            .unwrap()
            .simulation
            .unwrap()
            .truth
    );
    let mut without = load(BASE).unwrap();
    assert!(!without.reseed(8));
    assert!(without.simulation.is_none());
}
