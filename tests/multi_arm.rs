//! Three or more arms: many constraint blocks in one frame graph, one solve, and the
//! baselines on the same data.

use std::path::PathBuf;

use armcal::metrics::{Subject, TransformError};
use armcal::problem::{Dataset, SolveReport, Status, Values};
use armcal::scenario::Scenario;

use crate::common::root;

/// The four reference scenarios of docs/multi-arm.md.
const SCENARIOS: [&str; 4] = [
    "three_arm_ring",
    "four_arm_ring",
    "four_arm_star",
    "three_arm_mixed",
];

fn path(name: &str) -> PathBuf {
    root().join(format!("scenarios/{name}.toml"))
}

fn table(name: &str) -> toml::Table {
    toml::from_str(&std::fs::read_to_string(path(name)).unwrap()).unwrap()
}

fn try_build(name: &str, table: &toml::Table) -> Result<Scenario, String> {
    let text = toml::to_string(table).unwrap();
    armcal::scenario::from_str(&text, &path(name), &armcal::default_registry().unwrap())
        .map_err(|e| e.to_string())
}

fn build(name: &str, table: &toml::Table) -> Scenario {
    try_build(name, table).unwrap()
}

fn load(name: &str) -> Scenario {
    build(name, &table(name))
}

/// Every block's simulated measurement noise removed.
fn noise_free(mut table: toml::Table) -> toml::Table {
    for block in table["constraints"].as_array_mut().unwrap() {
        let Some(sim) = block
            .as_table_mut()
            .unwrap()
            .get_mut("simulation")
            .and_then(|s| s.as_table_mut())
        else {
            continue;
        };
        for key in ["spot_noise", "rotation_noise", "position_noise"] {
            if sim.contains_key(key) {
                sim.insert(key.into(), 0.0.into());
            }
        }
        if sim.contains_key("alignment") {
            sim.insert(
                "alignment".into(),
                toml::Value::Table(toml::from_str("model = \"none\"").unwrap()),
            );
        }
    }
    table
}

/// The scenario's measurements for `seed` (every block at its own plan).
fn measurements(s: &Scenario, seed: u64) -> Dataset {
    let sim = s.simulation.as_ref().unwrap();
    let plans: Vec<_> = sim.blocks.iter().map(|b| b.measurements.clone()).collect();
    armcal::pipeline::simulate_plans(&s.problem, &sim.truth, &plans, seed, "measurements")
        .unwrap()
        .dataset
}

fn truth(s: &Scenario) -> &Values {
    &s.simulation.as_ref().unwrap().truth
}

fn errors(s: &Scenario, report: &SolveReport) -> Vec<TransformError> {
    armcal::metrics::truth_errors(&s.problem, &report.values, truth(s), &report.unobservable)
}

/// The largest rotation (rad) and position (m) error over every unknown's observable parts.
fn worst(errors: &[TransformError]) -> (f64, f64) {
    errors.iter().fold((0.0, 0.0), |(r, p), e| {
        (
            r.max(e.rot_rad.or(e.axis_rad).unwrap_or(0.0)),
            p.max(e.pos_m.or(e.perp_m).unwrap_or(0.0)),
        )
    })
}

#[test]
fn every_unknown_of_the_four_scenarios_is_recovered_noise_free() {
    for name in SCENARIOS {
        let s = build(name, &noise_free(table(name)));
        let sim = s.simulation.as_ref().unwrap();
        let data = measurements(&s, sim.seed);
        for entry in &s.solvers {
            let report = entry
                .solver
                .solve(&s.problem, &data, &s.problem.system.nominal)
                .unwrap();
            let errors = errors(&s, &report);
            assert_eq!(errors.len(), s.problem.system.unknowns.len());
            let (rot, pos) = worst(&errors);
            // 1e-6 rad and 1e-6 mm.
            assert!(
                rot < 1e-6 && pos < 1e-9,
                "{name} {}: {rot:e} rad, {:e} mm",
                report.solver,
                pos * 1e3
            );
            assert_eq!(report.status, Status::Converged, "{name} {}", report.solver);
        }
    }
}

/// Over the same seeds as `cargo bench --bench multi_arm_seeds` (which runs 100): the
/// spanning-tree chaining of the blocks' own estimates loses to the joint solve in the rings
/// (loop closure gives each base a second path), not in the star; the fused pose graph
/// matches the joint solve in the rings.
#[test]
fn the_joint_solve_beats_chaining_in_the_rings_and_not_in_the_star() {
    for (name, at_least) in [
        ("three_arm_ring", 1.3),
        ("four_arm_ring", 1.4),
        ("four_arm_star", 0.95),
    ] {
        let s = load(name);
        let names: Vec<&str> = s.solvers.iter().map(|e| e.solver.name()).collect();
        assert_eq!(names, ["lm", "pairwise", "posegraph"]);
        let mut squares = [0.0f64; 3];
        for seed in 1000..1010 {
            let data = measurements(&s, seed);
            for (k, entry) in s.solvers.iter().enumerate() {
                let report = entry
                    .solver
                    .solve(&s.problem, &data, &s.problem.system.nominal)
                    .unwrap();
                squares[k] += errors(&s, &report)
                    .iter()
                    .filter(|e| e.frame.ends_with(".base"))
                    .map(|e| e.pos_m.unwrap().powi(2))
                    .sum::<f64>();
            }
        }
        let [joint, pairwise, posegraph] = squares.map(f64::sqrt);
        assert!(
            pairwise >= at_least * joint,
            "{name}: pairwise/joint = {:.3}, expected ≥ {at_least}",
            pairwise / joint
        );
        if name.contains("ring") {
            assert!(
                (posegraph / joint - 1.0).abs() <= 0.1,
                "{name}: posegraph/joint = {:.3}",
                posegraph / joint
            );
        }
    }
}

/// From bases 30° and 300 mm off, the joint solve from the fused pose graph ends where it
/// ends from the truth.
#[test]
fn from_30_degrees_and_300_mm_the_joint_solve_reaches_the_answer_from_the_truth() {
    for name in ["three_arm_ring", "four_arm_ring"] {
        let s = load(name);
        let sim = s.simulation.as_ref().unwrap();
        let data = measurements(&s, sim.seed);
        let lm = &s.solvers[0].solver;
        let from_truth = lm.solve(&s.problem, &data, truth(&s)).unwrap();
        let mut far = truth(&s).clone();
        for (k, u) in s.problem.system.unknowns.iter().enumerate() {
            if !u.name.ends_with(".base") {
                continue;
            }
            let axis = nalgebra::Vector3::new(1.0, -2.0 + k as f64, 3.0).normalize();
            let wrong = armcal::geometry::Iso3::from_parts(
                nalgebra::Translation3::from(axis.cross(&nalgebra::Vector3::z()).normalize() * 0.3),
                nalgebra::UnitQuaternion::from_scaled_axis(axis * 30f64.to_radians()),
            );
            far.unknowns[u.id.0] = wrong * far.unknowns[u.id.0];
        }
        let from_far = lm.solve(&s.problem, &data, &far).unwrap();
        assert_eq!(from_far.status, Status::Converged, "{name}");
        // The same answer in everything the data determine (a camera's roll and depth are
        // held, wherever the path there left them).
        let (rot, pos) = worst(&armcal::metrics::truth_errors(
            &s.problem,
            &from_far.values,
            &from_truth.values,
            &from_truth.unobservable,
        ));
        assert!(rot < 1e-8 && pos < 1e-8, "{name}: {rot:e} rad, {pos:e} m");
    }
}

/// The failure that passed silently before blocks owned their rows: rows evaluated by the
/// wrong block. Attributed to each other's blocks, the rows of the star are inconsistent
/// with every model, and no solver calls that converged.
#[test]
fn rows_given_to_the_wrong_block_are_never_converged() {
    let s = load("four_arm_star");
    let sim = s.simulation.as_ref().unwrap();
    let mut data = measurements(&s, sim.seed);
    let blocks = s.problem.constraints.len();
    for row in &mut data.rows {
        row.block = (row.block + 1) % blocks;
    }
    for entry in &s.solvers {
        match entry
            .solver
            .solve(&s.problem, &data, &s.problem.system.nominal)
        {
            Ok(report) => assert_ne!(
                report.status,
                Status::Converged,
                "{}: {:?}",
                report.solver,
                report.consistency
            ),
            Err(e) => eprintln!("{}: {e}", entry.solver.name()),
        }
    }
}

#[test]
fn a_mixed_dataset_round_trips_through_its_csv_with_empty_cells() {
    let s = load("three_arm_mixed");
    let sim = armcal::pipeline::simulate(&s).unwrap();
    let data = sim.measurements.dataset;
    assert_eq!(data.rows_per_block(3), [28, 28, 60]);
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("m.csv");
    armcal::scenario::write_dataset(&file, &s.problem, &data).unwrap();
    let text = std::fs::read_to_string(&file).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    assert_eq!(&header[..3], ["block", "constraint", "r0.q1"]);
    assert!(header.contains(&"r2.detector.u") && header.contains(&"camera.qz"));
    // An optical-axis row: r2 is off its path, and it reads no measurement column.
    let row: Vec<&str> = text.lines().nth(1).unwrap().split(',').collect();
    assert_eq!(row[0], "r0_r1");
    let cell = |name: &str| row[header.iter().position(|h| *h == name).unwrap()];
    assert_eq!(
        (cell("r2.q1"), cell("r2.detector.u"), cell("camera.x")),
        ("", "", "")
    );
    assert!(!cell("r1.q6").is_empty());
    let back = armcal::scenario::read_dataset(&file, &s.problem).unwrap();
    assert_eq!(back.rows.len(), data.rows.len());
    for (i, (a, b)) in data.rows.iter().zip(&back.rows).enumerate() {
        assert_eq!(
            (a.block, a.line, &a.sample, &a.measurement),
            (b.block, b.line, &b.sample, &b.measurement)
        );
        assert_eq!(b.source_line, i + 2);
    }
    // Each block's solver sees its own rows: the joint solve on the file is the joint solve.
    let report = s.solvers[0]
        .solver
        .solve(&s.problem, &back, &s.problem.system.nominal)
        .unwrap();
    assert_eq!(report.status, Status::Converged);
}

/// The fourth kind, AX = YB, in the same scenario: r0's camera also measures a checkerboard
/// that r2 holds still.
#[test]
fn blocks_of_four_kinds_mix_in_one_scenario() {
    let mut t = table("three_arm_mixed");
    let extra: toml::Table = toml::from_str(
        r#"
[[frames]]
name = "r2.board"
parent = "r2.flange"
pose = { xyz = [0, 0, 60] }

[[constraints]]
name = "r0_r2"
type = "axyb"
camera = "r0.camera"
target = "r2.board"
sigma_rotation = 0.05
sigma_position = 0.3

[constraints.simulation]
distance = [300, 700]
max_tilt = 40
target_robot_joints = [0, -30, 0, 0, 90, 0]
rotation_noise = 0.05
position_noise = 0.3
"#,
    )
    .unwrap();
    for key in ["frames", "constraints"] {
        let more = extra[key].as_array().unwrap().clone();
        t[key].as_array_mut().unwrap().extend(more);
    }
    let blocks = t["simulation"]["blocks"].as_table().unwrap().clone();
    let mut blocks = blocks;
    blocks.insert(
        "r0_r2".into(),
        toml::Value::Table(toml::from_str("constraints = 20\npoints_per_constraint = 1\nvalidation = { constraints = 5, points_per_constraint = 1 }").unwrap()),
    );
    t["simulation"]
        .as_table_mut()
        .unwrap()
        .insert("blocks".into(), toml::Value::Table(blocks));
    let s = build("three_arm_mixed", &t);
    let kinds: Vec<&str> = s.problem.constraints.iter().map(|b| b.kind()).collect();
    assert_eq!(kinds, ["optical_axis", "laser_line", "axbycz", "axyb"]);
    let sim = armcal::pipeline::simulate(&s).unwrap();
    let data = sim.measurements.dataset;
    assert_eq!(data.rows_per_block(4), [28, 28, 60, 20]);
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("m.csv");
    armcal::scenario::write_dataset(&file, &s.problem, &data).unwrap();
    let back = armcal::scenario::read_dataset(&file, &s.problem).unwrap();
    let report = s.solvers[0]
        .solver
        .solve(&s.problem, &back, &s.problem.system.nominal)
        .unwrap();
    assert_eq!(report.status, Status::Converged, "{:?}", report.consistency);
    let (rot, pos) = worst(&errors(&s, &report));
    assert!(
        rot < 0.05f64.to_radians() && pos < 1e-3,
        "{rot} rad, {pos} m"
    );
    // AX = YB sees the camera's roll that the optical axis cannot.
    assert!(
        !report
            .unobservable
            .iter()
            .any(|u| u.parameter == "r0.camera.rot_z"),
        "{:?}",
        report.unobservable
    );
}

#[test]
fn the_baselines_say_where_each_unknown_comes_from() {
    let s = load("three_arm_ring");
    let sim = s.simulation.as_ref().unwrap();
    let data = measurements(&s, sim.seed);
    let solve = |k: usize| {
        s.solvers[k]
            .solver
            .solve(&s.problem, &data, &s.problem.system.nominal)
            .unwrap()
    };
    let pairwise = solve(1);
    let source = |r: &SolveReport, what: &str| {
        r.provenance
            .iter()
            .find(|(u, _)| u == what)
            .map(|(_, from)| from.clone())
            .unwrap_or_default()
    };
    assert_eq!(source(&pairwise, "r1.base"), "block r0_r1 (zhu2019 → lm)");
    assert_eq!(source(&pairwise, "r2.base"), "block r2_r0 (zhu2019 → lm)");
    assert_eq!(source(&pairwise, "r1.camera"), "block r1_r2 (zhu2019 → lm)");
    let posegraph = solve(2);
    assert_eq!(
        source(&posegraph, "r2.base"),
        "fused from blocks r1_r2, r2_r0"
    );
    let rotations = source(&posegraph, "rotations below r0.base");
    assert!(
        rotations.contains("certified globally optimal"),
        "{rotations}"
    );
}

/// Parts of the system no block can determine are errors at load, naming them.
#[test]
fn what_no_block_reaches_is_an_error_naming_it() {
    let name = "three_arm_ring";
    let with = |edit: &dyn Fn(&mut toml::Table)| {
        let mut t = table(name);
        edit(&mut t);
        try_build(name, &t).unwrap_err()
    };
    let err = with(&|t| {
        t["frames"].as_array_mut().unwrap().push(toml::Value::Table(
            toml::from_str("name = \"r1.tool\"\nparent = \"r1.flange\"\nunknown = true").unwrap(),
        ));
    });
    assert!(
        err.contains("frames[")
            && err.contains("unknown transform `r1.tool` (r1.flange → r1.tool) lies on no constraint block's path"),
        "{err}"
    );
    let err = with(&|t| {
        let r0 = t["robots"].as_array().unwrap()[0].clone();
        let mut r3 = r0.as_table().unwrap().clone();
        r3.insert("name".into(), "r3".into());
        t["robots"]
            .as_array_mut()
            .unwrap()
            .push(toml::Value::Table(r3));
        t["frames"].as_array_mut().unwrap().push(toml::Value::Table(
            toml::from_str(
                "name = \"r3.base\"\nparent = \"r0.base\"\npose = { xyz = [0, 1500, 0] }",
            )
            .unwrap(),
        ));
    });
    assert!(
        err.contains("robots[3].name")
            && err.contains("robot `r3` (r3.base → r3.flange) is reached by no constraint block"),
        "{err}"
    );
    let err = with(&|t| {
        t["constraints"].as_array_mut().unwrap()[1]
            .as_table_mut()
            .unwrap()
            .insert("camera".into(), "r9.camera".into());
    });
    assert!(
        err.contains("constraints[1].camera") && err.contains("unknown frame `r9.camera`"),
        "{err}"
    );
    let err = with(&|t| {
        t["constraints"].as_array_mut().unwrap()[2]
            .as_table_mut()
            .unwrap()
            .insert("name".into(), "r0_r1".into());
    });
    assert!(
        err.contains("constraints[2].name")
            && err.contains("`r0_r1` is already used by constraints[0]"),
        "{err}"
    );
}

/// Two unknown bases joined by one block: the block sees only `r0.base⁻¹·r1.base`, so one
/// is held (the gauge) and the pair is reported as the combination, not as two estimates.
#[test]
fn two_unknown_bases_joined_by_one_block_are_a_named_combination() {
    let mut t = table("three_arm_ring");
    t["robots"].as_array_mut().unwrap().truncate(2);
    let frames = t["frames"].as_array_mut().unwrap();
    frames.retain(|f| {
        let n = f["name"].as_str().unwrap();
        !n.starts_with("r2.") && n != "r1.camera"
    });
    frames.insert(
        0,
        toml::Value::Table(toml::from_str("name = \"world\"").unwrap()),
    );
    frames.insert(
        1,
        toml::Value::Table(
            toml::from_str("name = \"r0.base\"\nparent = \"world\"\nunknown = true").unwrap(),
        ),
    );
    for f in frames.iter_mut() {
        if f["name"].as_str() == Some("r1.base") {
            f.as_table_mut()
                .unwrap()
                .insert("parent".into(), "world".into());
        }
    }
    t["constraints"].as_array_mut().unwrap().truncate(1);
    let truths = t["simulation"]["truth"].as_table().unwrap().clone();
    let kept: toml::Table = truths
        .into_iter()
        .filter(|(k, _)| k == "r1.base" || k == "r0.camera")
        .collect();
    t["simulation"]
        .as_table_mut()
        .unwrap()
        .insert("truth".into(), toml::Value::Table(kept));
    t["solvers"].as_array_mut().unwrap()[0]
        .as_table_mut()
        .unwrap()
        .remove("init");
    let s = build("three_arm_ring", &t);
    let sim = s.simulation.as_ref().unwrap();
    let data = measurements(&s, sim.seed);
    for entry in &s.solvers {
        let report = entry
            .solver
            .solve(&s.problem, &data, &s.problem.system.nominal)
            .unwrap();
        assert_eq!(report.status, Status::Converged, "{}", report.solver);
        let gauge = report
            .unobservable
            .iter()
            .find(|u| u.parameter.starts_with("r0.base (gauge"))
            .unwrap_or_else(|| panic!("{}: {:?}", report.solver, report.unobservable));
        assert!(
            gauge.parameter.contains("with r1.base")
                && gauge.description.contains("r0.base_from_r1.base"),
            "{gauge:?}"
        );
        let errors = errors(&s, &report);
        let held = errors.iter().find(|e| e.frame == "r0.base").unwrap();
        assert_eq!((held.rot_rad, held.pos_m), (None, None));
        assert_eq!(held.subject, Subject::HeldForGauge);
        let combination = errors
            .iter()
            .find(|e| e.frame == "r1.base" && e.parent == "r0.base")
            .unwrap();
        assert_eq!(combination.subject, Subject::Combination);
        // The report keys the combination apart from the unknown `r1.base` (parent `world`).
        let json = armcal::pipeline::truth_errors_json(&errors);
        assert_eq!(json["r1.base"]["parent"], "world", "{json}");
        assert_eq!(json["r0.base_from_r1.base"]["parent"], "r0.base", "{json}");
        assert!(json["r0.base"].get("pos_mm").is_none(), "{json}");
        assert!(
            combination.rot_rad.unwrap() < 0.01f64.to_radians()
                && combination.pos_m.unwrap() < 2e-4,
            "{}: {combination:?}",
            report.solver
        );
    }
}

/// Rows (in `lm`) and blocks (in `pairwise`, `posegraph`) are evaluated in parallel, each into
/// its own slot: one thread or four give the same numbers, to the bit.
#[test]
fn the_thread_count_changes_no_number() {
    let s = load("three_arm_mixed");
    let data = measurements(&s, s.simulation.as_ref().unwrap().seed);
    let solve_all = |threads: usize| -> Vec<(String, Status, Vec<f64>)> {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                s.solvers
                    .iter()
                    .map(|entry| {
                        let r = entry
                            .solver
                            .solve(&s.problem, &data, &s.problem.system.nominal)
                            .unwrap();
                        let numbers = r
                            .values
                            .unknowns
                            .iter()
                            .flat_map(|t| t.to_homogeneous().iter().copied().collect::<Vec<_>>())
                            .chain(r.residuals.map(|x| x.final_cost))
                            .collect();
                        (r.solver, r.status, numbers)
                    })
                    .collect()
            })
    };
    let one = solve_all(1);
    let four = solve_all(4);
    assert_eq!(one.len(), 3);
    for (a, b) in one.iter().zip(&four) {
        assert_eq!(a.0, b.0);
        assert_eq!(a.1, b.1, "{}", a.0);
        let same =
            a.2.iter()
                .zip(&b.2)
                .all(|(x, y)| x.to_bits() == y.to_bits());
        assert!(
            same && a.2.len() == b.2.len(),
            "{}: {:?} vs {:?}",
            a.0,
            a.2,
            b.2
        );
    }
}
