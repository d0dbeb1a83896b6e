//! Robots from URDF files, end to end: the scenario loads, simulates and calibrates, and the
//! URDF-native kinematic calibration recovers a simulated kinematic error.

use armcal::metrics::MismatchComparison;
use armcal::problem::Status;
use armcal::scenario::Scenario;

use crate::common::{root, simulate};

fn path() -> std::path::PathBuf {
    root().join("scenarios/axyb_ur5_panda_urdf.toml")
}

fn scenario(edit: impl Fn(&mut toml::Table)) -> Scenario {
    let mut table: toml::Table = toml::from_str(&std::fs::read_to_string(path()).unwrap()).unwrap();
    edit(&mut table);
    armcal::scenario::from_str(
        &toml::to_string(&table).unwrap(),
        &path(),
        &armcal::default_registry().unwrap(),
    )
    .unwrap()
}

fn noise_free(table: &mut toml::Table) {
    let block = table["constraints"].as_array_mut().unwrap()[0]
        .as_table_mut()
        .unwrap();
    let sim = block["simulation"].as_table_mut().unwrap();
    sim.insert("rotation_noise".into(), 0.0.into());
    sim.insert("position_noise".into(), 0.0.into());
}

/// The URDF-native parameters the arm's own motion cannot tell apart are left at the file's
/// values and named: 6 × 7 + 6 = 48 selected, 30 identifiable (4 per revolute joint and 6 for
/// the base pose), 18 named with the combination they repeat.
#[test]
fn redundant_urdf_parameters_are_reduced_and_named() {
    let s = scenario(|_| {});
    let k = &s.problem.system.kinematic_unknowns;
    assert_eq!(k.len() + s.reduced_parameters.len(), 48);
    assert_eq!(k.len(), 30);
    let yaw1 = s
        .reduced_parameters
        .iter()
        .find(|r| r.name == "active.link1.dyaw")
        .expect("the first joint's yaw repeats its offset");
    assert_eq!(yaw1.same_as, "+1.0000·active.link1.offset");
    assert!(k.iter().all(|u| !u.name.starts_with("passive.")));
}

/// Noise-free pose data and a kinematic error of 0.05° / 0.1 mm per parameter: calibrating
/// the URDF-native parameters (no priors) with the transforms leaves every validation pose
/// predicted to 1e-6 (mm and deg); taking the URDF as true leaves a misfit of ~0.1 mm, and
/// the solve says so.
#[test]
fn kinematic_calibration_of_a_urdf_robot_recovers_a_simulated_error() {
    let s = scenario(|t| {
        noise_free(t);
        let robot = t["robots"].as_array_mut().unwrap()[0]
            .as_table_mut()
            .unwrap();
        robot.remove("calibrate");
        robot.insert(
            "calibrate".into(),
            toml::Value::Array(vec![toml::Value::Table(toml::Table::new())]),
        );
    });
    let sim = s.simulation.as_ref().unwrap();
    assert_ne!(sim.truth.chains[0], s.problem.system.nominal.chains[0]);
    let data = simulate(&s, &sim.plan, "measurements", sim.seed).dataset;
    let validation = simulate(&s, sim.validation.as_ref().unwrap(), "validation", sim.seed).dataset;
    let nominal = &s.problem.system.nominal;
    let solve = |label: &str| {
        let entry = s
            .solvers
            .iter()
            .find(|e| e.solver.label() == label)
            .unwrap();
        let report = entry.solver.solve(&s.problem, &data, nominal).unwrap();
        let m = MismatchComparison::compute(&s.problem, &report.values, &validation).unwrap();
        (report, m)
    };
    let (free, m_free) = solve("lm (kinematics free)");
    assert_eq!(free.status, Status::Converged, "{:?}", free.termination);
    assert!(
        m_free.after.max < 1e-9,
        "validation mismatch {:e} m after the kinematic calibration",
        m_free.after.max
    );
    let (fixed, m_fixed) = solve("lm (transforms only)");
    assert!(
        m_fixed.after.mean > 1e-5,
        "the URDF's kinematics are off by 0.1 mm per parameter: mismatch {:e} m",
        m_fixed.after.mean
    );
    assert_ne!(fixed.status, Status::Converged);
}
