//! The zhu2019 solver on the paper's system built directly (no scenario file), with the
//! robot-robot unknown stored either way round.

use armcal_geometry::{Iso3, Vector3};
use armcal_graph::{FrameGraph, Link, RobotId, UnknownId, Values};
use armcal_kinematics::testing::{reinovo_table1, reinovo_table2};
use armcal_optical_axis::{AlignmentNoise, OpticalAxis, SimulationSettings};
use std::sync::Arc;

use armcal_problem::{Block, Problem, Robot, SimPlan, Solver, Status, System, Unknown};
use armcal_sim::{Perturbation, stream};
use armcal_zhu2019::{Settings, Zhu2019};
use nalgebra::{Translation3, UnitQuaternion};

/// The reference frames: both robots' chains, the robot-robot unknown `y_parent → y_child`,
/// the camera on the active flange and the target on the passive flange.
fn graph(y_parent: &str, y_child: &str, camera: Link, target: Link) -> FrameGraph {
    let mut b = FrameGraph::builder();
    for f in [
        "passive.base",
        "passive.flange",
        "active.base",
        "active.flange",
        "camera",
        "target",
    ] {
        b.frame(f);
    }
    b.link("passive.base", "passive.flange", Link::Chain(RobotId(1)))
        .link("active.base", "active.flange", Link::Chain(RobotId(0)))
        .link(y_parent, y_child, Link::Unknown(UnknownId(0)))
        .link("active.flange", "camera", camera)
        .link("passive.flange", "target", target);
    b.build().unwrap()
}

/// The reference system; with `y_reversed` the robot-robot link is declared
/// `active.base → passive.base` (storing `A_from_P`, the inverse of the paper's `T_A^P`).
fn reference(y_reversed: bool) -> (Problem, Values) {
    let (y_parent, y_child) = if y_reversed {
        ("active.base", "passive.base")
    } else {
        ("passive.base", "active.base")
    };
    let camera_link = Link::Unknown(UnknownId(1));
    let target_link = Link::Fixed(Iso3::translation(0.0, 0.0, 0.05));
    let graph = graph(y_parent, y_child, camera_link, target_link);
    let f = |n: &str| graph.frame(n).unwrap();
    let robot = |name: &str, id| Robot {
        name: name.into(),
        id: RobotId(id),
        base: f(&format!("{name}.base")),
        flange: f(&format!("{name}.flange")),
    };
    let unknown = |id, child: &str, parent: &str| Unknown {
        id: UnknownId(id),
        frame: f(child),
        parent: f(parent),
        name: child.into(),
        parent_name: parent.into(),
        prior_sigma: None,
    };
    let robots = vec![robot("active", 0), robot("passive", 1)];
    let unknowns = vec![
        unknown(0, y_child, y_parent),
        unknown(1, "camera", "active.flange"),
    ];
    let (camera, target) = (f("camera"), f("target"));

    // Section 6.1's nominal values and Tables 3–4's errors.
    let p_from_a = Iso3::from_parts(
        Translation3::new(1.2, 0.0, 0.0),
        UnitQuaternion::from_scaled_axis(Vector3::z() * std::f64::consts::PI),
    );
    let p_from_a_true = Perturbation {
        child_from_parent_rotation: Some(Vector3::new(-0.0122, 0.0805, -0.1579)),
        translation: Some(Vector3::new(0.0182, 0.1130, 0.0115)),
        ..Default::default()
    }
    .apply(&p_from_a);
    let h_from_e = Iso3::translation(-0.060, 0.060, 0.026);
    let h_from_e_true = Perturbation {
        z_axis: Some(Vector3::new(-0.0978, -0.0076, -0.0001)),
        translation: Some(Vector3::new(0.0073, -0.0068, -0.00057)),
        ..Default::default()
    }
    .apply(&h_from_e);
    let stored = |t: Iso3| if y_reversed { t.inverse() } else { t };
    let chains = vec![reinovo_table1(), reinovo_table2()];
    let nominal = Values {
        unknowns: vec![stored(p_from_a), h_from_e],
        chains: chains.clone(),
    };
    let truth = Values {
        unknowns: vec![stored(p_from_a_true), h_from_e_true],
        chains,
    };

    let constraint = OpticalAxis {
        camera,
        point: target,
        camera_name: "camera".into(),
        point_name: "target".into(),
        simulation: Some(SimulationSettings {
            distance: [0.3, 0.5],
            plate_angle: [45f64.to_radians(), 135f64.to_radians()],
            alignment: AlignmentNoise::None,
            camera_robot_joints: None,
            ik_restarts: 4,
            orientation_tries: 3,
            outliers: None,
        }),
        weighting: armcal_problem::Weighting {
            sigma: 1e-4,
            loss: armcal_problem::Loss::Trivial,
        },
    };
    let system = System {
        graph,
        robots,
        unknowns,
        nominal,
        kinematic_unknowns: Vec::new(),
    };
    (
        Problem {
            system,
            constraints: vec![Block::new("optical_axis", Arc::new(constraint))],
        },
        truth,
    )
}

fn plan() -> SimPlan {
    SimPlan {
        constraints: 7,
        points_per_constraint: 4,
        joint_noise_rad: 0.0,
        first_id: 1,
        block: 0,
        max_attempts: 100_000,
    }
}

#[test]
fn recovers_the_truth_whichever_way_the_robot_robot_link_is_stored() {
    for y_reversed in [false, true] {
        let (problem, truth) = reference(y_reversed);
        let mut rng = stream(11, "measurements");
        let data = problem.constraints[0]
            .simulate(&problem.system, &truth, &plan(), &mut rng)
            .unwrap()
            .dataset;
        let report = Zhu2019::new(Settings::default())
            .unwrap()
            .solve(&problem, &data, &problem.system.nominal)
            .unwrap();
        assert_eq!(report.status, Status::Converged);
        let errors =
            armcal_metrics::truth_errors(&problem, &report.values, &truth, &report.unobservable);
        let base = errors
            .iter()
            .find(|e| e.parent == "passive.base" || e.frame == "passive.base")
            .unwrap();
        assert!(
            base.rot_rad.unwrap() < 1e-9 && base.pos_m.unwrap() < 1e-9,
            "reversed {y_reversed}: {base:?}"
        );
        let camera = errors.iter().find(|e| e.frame == "camera").unwrap();
        assert!(
            camera.axis_rad.unwrap() < 1e-9 && camera.perp_m.unwrap() < 1e-9,
            "reversed {y_reversed}: {camera:?}"
        );
    }
}

#[test]
fn refuses_a_problem_without_a_hand_eye_unknown() {
    let (mut problem, _) = reference(false);
    // Make the camera a known frame: the solver has nothing to estimate it with.
    problem.system.graph = graph(
        "passive.base",
        "active.base",
        Link::Fixed(Iso3::identity()),
        Link::Fixed(Iso3::identity()),
    );
    problem.system.unknowns.truncate(1);
    let err = Zhu2019::new(Settings::default())
        .unwrap()
        .supports(&problem)
        .unwrap_err();
    assert!(err.to_string().contains("hand-eye"), "{err}");
}

#[test]
fn bad_settings_are_errors_at_build_time() {
    assert!(
        Zhu2019::new(Settings {
            epsilon_r: 0.0,
            ..Settings::default()
        })
        .is_err()
    );
    assert!(
        Zhu2019::new(Settings {
            max_iterations: 0,
            ..Settings::default()
        })
        .is_err()
    );
    assert!(
        Zhu2019::new(Settings {
            rank_tolerance: 2.0,
            ..Settings::default()
        })
        .is_err()
    );
}
