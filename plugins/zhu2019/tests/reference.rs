//! The zhu2019 solver on the paper's system, built directly (no scenario file).

use armcal_geometry::{Iso3, Vector3};
use armcal_graph::{FrameGraph, Link, RobotId, UnknownId, Values};
use armcal_kinematics::testing::{reinovo_table1, reinovo_table2};
use armcal_optical_axis::{AlignmentNoise, OpticalAxis, SimulationSettings};
use armcal_problem::{Problem, Robot, SimPlan, Solver, System, Unknown};
use armcal_sim::{Perturbation, stream};
use armcal_zhu2019::{Settings, Zhu2019};
use nalgebra::{Translation3, UnitQuaternion};

fn reference(alignment: AlignmentNoise, box_deg: Option<Vec<[f64; 2]>>) -> (Problem, Values) {
    let mut b = FrameGraph::builder();
    for f in ["passive.base", "passive.flange", "active.base", "active.flange", "camera", "target"] {
        b.frame(f);
    }
    b.link("passive.base", "passive.flange", Link::Chain(RobotId(1)))
        .link("active.base", "active.flange", Link::Chain(RobotId(0)))
        .link("passive.base", "active.base", Link::Unknown(UnknownId(0)))
        .link("active.flange", "camera", Link::Unknown(UnknownId(1)))
        .link("passive.flange", "target", Link::Fixed(Iso3::translation(0.0, 0.0, 0.05)));
    let graph = b.build().unwrap();
    let f = |n: &str| graph.frame(n).unwrap();
    let robots = vec![
        Robot { name: "active".into(), id: RobotId(0), base: f("active.base"), flange: f("active.flange") },
        Robot { name: "passive".into(), id: RobotId(1), base: f("passive.base"), flange: f("passive.flange") },
    ];
    let unknowns = vec![
        Unknown { id: UnknownId(0), frame: f("active.base"), parent: f("passive.base"), name: "active.base".into(), parent_name: "passive.base".into() },
        Unknown { id: UnknownId(1), frame: f("camera"), parent: f("active.flange"), name: "camera".into(), parent_name: "active.flange".into() },
    ];
    let p_from_a = Iso3::from_parts(
        Translation3::new(1.2, 0.0, 0.0),
        UnitQuaternion::from_scaled_axis(Vector3::z() * std::f64::consts::PI),
    );
    let h_from_e = Iso3::translation(-0.060, 0.060, 0.026);
    let nominal = Values { unknowns: vec![p_from_a, h_from_e], chains: vec![reinovo_table1(), reinovo_table2()] };
    let truth = Values {
        unknowns: vec![
            Perturbation {
                child_from_parent_rotation: Some(Vector3::new(-0.0122, 0.0805, -0.1579)),
                translation: Some(Vector3::new(0.0182, 0.1130, 0.0115)),
                ..Default::default()
            }
            .apply(&p_from_a),
            Perturbation {
                z_axis: Some(Vector3::new(-0.0978, -0.0076, -0.0001)),
                translation: Some(Vector3::new(0.0073, -0.0068, -0.00057)),
                ..Default::default()
            }
            .apply(&h_from_e),
        ],
        chains: nominal.chains.clone(),
    };
    let (camera, target) = (f("camera"), f("target"));
    let system = System { graph, robots, unknowns, nominal };
    let constraint = OpticalAxis {
        camera,
        point: target,
        camera_name: "camera".into(),
        point_name: "target".into(),
        simulation: Some(SimulationSettings {
            distance: [0.3, 0.5],
            plate_angle: [45f64.to_radians(), 135f64.to_radians()],
            alignment,
            camera_robot_joints: box_deg.map(|b| b.iter().map(|[l, h]| [l.to_radians(), h.to_radians()]).collect()),
            ik_restarts: 4,
            orientation_tries: 3,
        }),
    };
    (Problem { system, constraints: vec![Box::new(constraint)] }, truth)
}

fn plan(n: usize, m: usize) -> SimPlan {
    SimPlan { constraints: n, points_per_constraint: m, joint_noise_rad: 0.0, first_id: 1, max_attempts: 100_000 }
}

#[test]
fn explore_acceptance() {
    let (problem, truth) = reference(AlignmentNoise::None, None);
    let mut rng = stream(1, "measurements");
    let out = problem.constraints[0].simulate(&problem.system, &truth, &plan(7, 4), &mut rng).unwrap();
    eprintln!("rejected {} for 7 lines", out.rejected);
    let solver = Zhu2019::new(Settings::default()).unwrap();
    let report = solver.solve(&problem, &out.dataset, &problem.system.nominal).unwrap();
    eprintln!("status {:?} iterations {} term {}", report.status, report.iterations, report.termination);
    for h in &report.history { eprintln!("  it {} step {:.3e} cost {:?}", h.iteration, h.step, h.cost); }
    let errors = armcal_metrics::truth_errors(&problem, &report.values, &truth, &report.unobservable);
    eprintln!("{errors:#?}");
}

#[test]
fn explore_noise() {
    let (problem, truth) = reference(AlignmentNoise::Pixel { du_max: 0.1, dv_max: 0.1, kx: 813.0, ky: 813.0 }, None);
    for seed in 0..5 {
        let mut rng = stream(seed, "measurements");
        let out = problem.constraints[0].simulate(&problem.system, &truth, &plan(7, 4), &mut rng).unwrap();
        let mut rng = stream(seed, "validation");
        let val = problem.constraints[0].simulate(&problem.system, &truth, &plan(2, 7), &mut rng).unwrap();
        let solver = Zhu2019::new(Settings::default()).unwrap();
        let report = solver.solve(&problem, &out.dataset, &problem.system.nominal).unwrap();
        let cmp = armcal_metrics::MismatchComparison::compute(&problem, &report.values, &val.dataset).unwrap();
        let errors = armcal_metrics::truth_errors(&problem, &report.values, &truth, &report.unobservable);
        eprintln!(
            "seed {seed}: {:?} it {} before mean {:.2} max {:.2} mm, after mean {:.4} max {:.4} mm ({:.2}%), rot {:.2e} deg pos {:.3} mm axis {:.2e} deg perp {:.3} mm",
            report.status, report.iterations, cmp.before.mean * 1e3, cmp.before.max * 1e3, cmp.after.mean * 1e3, cmp.after.max * 1e3,
            cmp.mean_reduction_percent(), errors[0].rot_rad.unwrap().to_degrees(), errors[0].pos_m.unwrap() * 1e3,
            errors[1].axis_rad.unwrap().to_degrees(), errors[1].perp_m.unwrap() * 1e3
        );
    }
}
