//! `lm` on laser-line data of the reference system: exact recovery without noise, recovery
//! within the reported uncertainty with the spot noise of section 7, the reference scenario
//! file as `armcal run` loads it, and a laser fixed in the world (Newman & Osborn's set-up).

mod common;

use armcal_geometry::{Iso3, Vector3, se3, so3};
use armcal_problem::{SolveReport, Status};
use armcal_scenario::Scenario;
use common::*;

fn solve(s: &Scenario, data: &armcal_problem::Dataset) -> SolveReport {
    s.solvers[0]
        .solver
        .solve(&s.problem, data, &s.problem.system.nominal)
        .unwrap()
}

/// The observable error of an estimated laser frame against the true one, as right-tangent
/// coordinates of the estimate: `(θx, θy)` turning the estimated beam onto the true one, and
/// `(ρx, ρy)` moving the estimated origin onto the true beam within the estimate's x-y plane.
fn laser_error(est: &Iso3, truth: &Iso3) -> [f64; 4] {
    let z = est.rotation.inverse() * (truth.rotation * Vector3::z());
    let p = est
        .inverse_transform_point(&truth.translation.vector.into())
        .coords;
    // The true beam p + t·z meets the estimate's plane z = 0 at t = −p_z/z_z.
    let q = p - z * (p.z / z.z);
    [-z.y / z.z, z.x / z.z, q.x, q.y]
}

fn sd(report: &SolveReport, name: &str) -> f64 {
    report
        .standard_deviations
        .iter()
        .find(|(n, _)| n == name)
        .unwrap_or_else(|| {
            panic!(
                "no standard deviation for {name}: {:?}",
                report.standard_deviations
            )
        })
        .1
}

#[test]
fn noise_free_data_give_the_truth() {
    let s = scenario(&noise_free_table());
    let t = truth(&s);
    for seed in [5, 6] {
        let data = simulate(&s, seed);
        assert_eq!(data.rows.len(), 28);
        let report = solve(&s, &data);
        assert_eq!(report.status, Status::Converged, "{:?}", report.termination);
        let (base, base_true) = (report.values.unknowns[0], t.unknowns[0]);
        let rot = so3::angle_between(
            &base.rotation.to_rotation_matrix(),
            &base_true.rotation.to_rotation_matrix(),
        );
        let pos = (base.translation.vector - base_true.translation.vector).norm();
        assert!(
            rot < 1e-9,
            "seed {seed}: base-base rotation error {rot:e} rad"
        );
        assert!(
            pos < 1e-9,
            "seed {seed}: base-base position error {pos:e} m"
        );
        let e = laser_error(&report.values.unknowns[1], &t.unknowns[1]);
        assert!(
            e.iter().all(|v| v.abs() < 1e-9),
            "seed {seed}: laser line error {e:?}"
        );
        let names: Vec<&str> = report
            .unobservable
            .iter()
            .map(|u| u.parameter.as_str())
            .collect();
        assert_eq!(names, ["laser.rot_z", "laser.pos_z"], "seed {seed}");
        // The same numbers as `armcal run` prints them: the laser's observable parts only.
        let errors =
            armcal_metrics::truth_errors(&s.problem, &report.values, t, &report.unobservable);
        assert!(errors[0].rot_rad.unwrap() < 1e-9 && errors[0].pos_m.unwrap() < 1e-9);
        assert_eq!((errors[1].rot_rad, errors[1].pos_m), (None, None));
        assert!(errors[1].axis_rad.unwrap() < 1e-9 && errors[1].perp_m.unwrap() < 1e-9);
        // Exactly consistent data: the fit leaves nothing.
        assert!(
            report.residuals.unwrap().rms < 1e-6,
            "{:?}",
            report.residuals
        );
    }
}

/// With the spot noise σ of the weighting, each observable coordinate's error is within 4 of
/// `lm`'s standard deviations `sqrt(diag((JᵀJ)⁻¹))` (whitened J: the a-priori covariance for
/// σ; a 4σ excursion has probability 6e-5 per coordinate), and the whitened residual RMS is
/// near `sqrt((2N − 10)/2N) = 0.91` for N = 28 readings and 10 free coordinates (its spread is
/// about 0.1, hence [0.6, 1.25]).
#[test]
fn noisy_data_give_the_truth_within_the_reported_uncertainty() {
    let s = reference();
    let t = truth(&s);
    for seed in [2019, 7] {
        let data = simulate(&s, seed);
        let report = solve(&s, &data);
        assert_eq!(report.status, Status::Converged, "{:?}", report.termination);
        let rms = report.residuals.unwrap().rms;
        assert!(
            (0.6..1.25).contains(&rms),
            "seed {seed}: whitened RMS {rms}"
        );
        let base = se3::log(&(report.values.unknowns[0].inverse() * t.unknowns[0]));
        for (k, c) in ["rot_x", "rot_y", "rot_z", "pos_x", "pos_y", "pos_z"]
            .iter()
            .enumerate()
        {
            let bound = 4.0 * sd(&report, &format!("active.base.{c}"));
            assert!(
                base[k].abs() < bound,
                "seed {seed}: active.base.{c} off by {:e} > {bound:e}",
                base[k]
            );
        }
        let laser = laser_error(&report.values.unknowns[1], &t.unknowns[1]);
        for (k, c) in ["rot_x", "rot_y", "pos_x", "pos_y"].iter().enumerate() {
            let bound = 4.0 * sd(&report, &format!("laser.{c}"));
            assert!(
                laser[k].abs() < bound,
                "seed {seed}: laser.{c} off by {:e} > {bound:e}",
                laser[k]
            );
        }
        // For orientation: σ = 0.067 mm over 28 readings at 300–500 mm gives about 1e-4 rad
        // and 0.1 mm on the base-base transform; the bounds above are of that size.
        assert!(sd(&report, "active.base.rot_x") < 5e-4);
        assert!(sd(&report, "active.base.pos_x") < 5e-4);
    }
}

#[test]
fn the_reference_scenario_loads_and_lm_accepts_it() {
    let s = reference();
    let c = &s.problem.constraints[0];
    assert_eq!(c.kind(), "laser_line");
    assert_eq!(c.label(), "laser_line(laser → detector)");
    let columns: Vec<String> = c.columns().into_iter().map(|c| c.name).collect();
    assert_eq!(columns, ["detector.u", "detector.v"]);
    let w = c.weighting();
    assert!((w.sigma - 0.0667e-3).abs() < 1e-12);
    let names: Vec<&str> = s.solvers.iter().map(|e| e.name.as_str()).collect();
    assert_eq!(names, ["lm"]);
    s.solvers[0].solver.supports(&s.problem).unwrap();
    let sim = s.simulation.as_ref().unwrap();
    assert_eq!(
        (sim.plan.constraints, sim.plan.points_per_constraint),
        (7, 4)
    );
    // The same robots and base-base truth as the optical-axis reference scenario.
    let zhu: toml::Table = toml::from_str(
        &std::fs::read_to_string(scenario_path().with_file_name("zhu2019_dual_reinovo.toml"))
            .unwrap(),
    )
    .unwrap();
    let ours = reference_table();
    assert_eq!(ours["robots"], zhu["robots"]);
    assert_eq!(
        ours["simulation"]["truth"]["active.base"],
        zhu["simulation"]["truth"]["active.base"]
    );
}

#[test]
fn simulated_readings_follow_the_settings() {
    let s = reference();
    let c = s.problem.constraints[0].as_ref();
    let ll = c
        .as_any()
        .downcast_ref::<armcal_laser_line::LaserLine>()
        .unwrap();
    let sim = ll.simulation.as_ref().unwrap();
    let system = &s.problem.system;
    let mut p = plan(3, 5);
    p.first_id = 40;
    let data = simulate_plan(&scenario(&noise_free_table()), &p, "settings", 11);
    let groups = data.groups();
    assert_eq!(groups.keys().copied().collect::<Vec<_>>(), [40, 41, 42]);
    for rows in groups.values() {
        assert_eq!(rows.len(), 5);
        // The laser robot holds its pose (no joint noise in this plan).
        let q0 = &data.rows[rows[0]].sample.joints[0];
        assert!(rows.iter().all(|&i| &data.rows[i].sample.joints[0] == q0));
    }
    let t = truth(&s);
    for row in &data.rows {
        let detector_from_laser = system
            .graph
            .transform(ll.detector, ll.laser, t, &row.sample)
            .unwrap();
        let hit = armcal_laser_line::beam_hit(&detector_from_laser);
        // Noise-free readings are the true hits, inside the drawn offset square.
        let r: Vec<f64> = row
            .measurement
            .iter()
            .zip(hit.uv.iter())
            .map(|(m, h)| m - h)
            .collect();
        assert!(r.iter().all(|v| v.abs() < 1e-12), "{r:?}");
        assert!(row.measurement.iter().all(|v| v.abs() <= sim.offset + 1e-9));
        assert!(hit.incidence >= sim.tilt[0] - 1e-6 && hit.incidence <= sim.tilt[1] + 1e-6);
        assert!(hit.distance >= sim.distance[0] - 1e-6 && hit.distance <= sim.distance[1] + 1e-6);
    }
    c.check(system, &data).unwrap();

    // Joint noise is drawn per row and per arm: the logged laser joints of a group differ.
    p.joint_noise_rad = 1e-3;
    let noisy = simulate_plan(&scenario(&noise_free_table()), &p, "settings", 11);
    for rows in noisy.groups().values() {
        let (a, b) = (
            &noisy.rows[rows[0]].sample.joints[0],
            &noisy.rows[rows[1]].sample.joints[0],
        );
        let diff = a
            .iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(diff > 1e-5 && diff < 1e-2, "{diff}");
    }
}

/// Newman & Osborn's set-up: the laser fixed in the world (here the passive base), the robot
/// carrying the detector along its single beam; the line alone is calibrated.
#[test]
fn a_laser_fixed_in_the_world_is_recovered() {
    let mut t = noise_free_table();
    let frames = t["frames"].as_array_mut().unwrap();
    let laser = frames
        .iter_mut()
        .find(|f| f["name"].as_str() == Some("laser"))
        .unwrap()
        .as_table_mut()
        .unwrap();
    laser.insert("parent".into(), "passive.base".into());
    // 900 mm in front of the passive robot, 400 mm up, the beam along −x.
    laser.insert(
        "pose".into(),
        toml::from_str::<toml::Table>("p = { xyz = [900, 0, 400], rpy = [0, -90, 0] }").unwrap()["p"].clone(),
    );
    // The active robot no longer takes part: a robot no block reaches is an error, so it goes.
    frames.retain(|f| f["name"].as_str() != Some("active.base"));
    t["robots"]
        .as_array_mut()
        .unwrap()
        .retain(|r| r["name"].as_str() != Some("active"));
    t["simulation"]
        .as_table_mut()
        .unwrap()
        .get_mut("truth")
        .unwrap()
        .as_table_mut()
        .unwrap()
        .remove("active.base");
    let s = scenario(&t);
    assert_eq!(s.problem.system.unknowns.len(), 1);
    let data = simulate_plan(&s, &plan(2, 3), "fixed", 3);
    let report = solve(&s, &data);
    assert_eq!(report.status, Status::Converged, "{:?}", report.termination);
    let e = laser_error(&report.values.unknowns[0], &truth(&s).unknowns[0]);
    assert!(e.iter().all(|v| v.abs() < 1e-9), "{e:?}");
}
