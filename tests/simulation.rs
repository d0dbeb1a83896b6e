//! The fast simulation draws the reference scenario's poses from the same distributions as the
//! exhaustive one it replaced (issue 9): the same camera-robot poses conditioned on every point
//! of the line being reachable, the same plate tilts under C1 (eq. 13), the same depths under
//! C2 (eq. 14), within the joint limits.
//!
//! `tests/data/simulation_before.csv` holds the pose statistics of 100 seeds simulated by the
//! exhaustive simulation (commit c321cf8: every candidate tried by IK with restarts, no reach
//! test, no stall exit), written by `pose_statistics` below with
//! `ARMCAL_WRITE_SIMULATION_REFERENCE=tests/data/simulation_before.csv cargo test --release
//! --test integration simulation::` run on that commit. Each statistic is compared by a
//! two-sample Kolmogorov–Smirnov test.

use std::fmt::Write;

use armcal::geometry::Vector3;
use armcal::problem::Sample;
use armcal::scenario::Scenario;

use crate::common::{reference_path, root};

const SEEDS: u64 = 100;
const COLUMNS: [&str; 5] = [
    "distance_from_base_mm",
    "camera_from_base_mm",
    "plate_tilt_deg",
    "axis_elevation_deg",
    "passive_q3_deg",
];

/// One row per simulated point (measurements and validation) over `SEEDS` seeds: the point's
/// distance from the point robot's base, the camera's, the plate normal's tilt from facing the
/// camera, the axis's elevation in the point robot's base, and the point robot's elbow joint.
/// The depths along the axis are checked to be the scenario's (eq. 15: they are not random).
fn pose_statistics(scenario: &mut Scenario) -> Vec<[f64; 5]> {
    let mut rows = Vec::new();
    for seed in 0..SEEDS {
        scenario.reseed(seed);
        let simulated = armcal::pipeline::simulate(scenario).unwrap();
        let system = &scenario.problem.system;
        let truth = &simulated.truth;
        let passive = system.robot("passive").unwrap();
        let camera = system.graph.frame("camera").unwrap();
        let target = system.graph.frame("target").unwrap();
        let sets = std::iter::once(&simulated.measurements).chain(simulated.validation.as_ref());
        for set in sets {
            for row in &set.dataset.rows {
                let sample = Sample {
                    joints: row.sample.joints.clone(),
                    measured: Vec::new(),
                };
                let base_from_camera = system
                    .graph
                    .transform(passive.base, camera, truth, &sample)
                    .unwrap();
                let base_from_point = system
                    .graph
                    .transform(passive.base, target, truth, &sample)
                    .unwrap();
                let axis = base_from_camera.rotation * Vector3::z();
                let offset =
                    base_from_point.translation.vector - base_from_camera.translation.vector;
                let normal = base_from_point.rotation * Vector3::z();
                let depth = offset.dot(&axis) * 1e3;
                let stops = if std::ptr::eq(set, &simulated.measurements) {
                    4.0
                } else {
                    7.0
                };
                let step = 200.0 / (stops - 1.0);
                let nearest = 300.0 + ((depth - 300.0) / step).round() * step;
                assert!(
                    (depth - nearest).abs() < 1e-6 && (300.0..=500.0 + 1e-9).contains(&nearest),
                    "{depth}"
                );
                rows.push([
                    base_from_point.translation.vector.norm() * 1e3,
                    base_from_camera.translation.vector.norm() * 1e3,
                    normal.angle(&-axis).to_degrees(),
                    axis.z.asin().to_degrees(),
                    row.sample.joints[passive.id.0][2].to_degrees(),
                ]);
            }
        }
    }
    rows
}

/// The two-sample Kolmogorov–Smirnov statistic `sup |F₁ − F₂|`.
fn ks_statistic(a: &[f64], b: &[f64]) -> f64 {
    let sorted = |v: &[f64]| {
        let mut v = v.to_vec();
        v.sort_by(f64::total_cmp);
        v
    };
    let (a, b) = (sorted(a), sorted(b));
    let (mut i, mut j, mut d) = (0, 0, 0.0_f64);
    while i < a.len() && j < b.len() {
        let x = a[i].min(b[j]);
        while i < a.len() && a[i] <= x {
            i += 1;
        }
        while j < b.len() && b[j] <= x {
            j += 1;
        }
        d = d.max((i as f64 / a.len() as f64 - j as f64 / b.len() as f64).abs());
    }
    d
}

fn read_reference() -> Vec<[f64; 5]> {
    let path = root().join("tests/data/simulation_before.csv");
    let mut reader = csv::Reader::from_path(&path).unwrap();
    assert_eq!(
        reader.headers().unwrap().iter().collect::<Vec<_>>(),
        COLUMNS
    );
    reader
        .records()
        .map(|r| {
            let r = r.unwrap();
            std::array::from_fn(|k| r[k].parse().unwrap())
        })
        .collect()
}

#[test]
fn poses_follow_the_exhaustive_simulations_distributions() {
    let registry = armcal::default_registry().unwrap();
    let mut scenario = armcal::scenario::load(&reference_path(), &registry).unwrap();
    let now = pose_statistics(&mut scenario);
    if let Ok(path) = std::env::var("ARMCAL_WRITE_SIMULATION_REFERENCE") {
        let mut text = COLUMNS.join(",") + "\n";
        for row in &now {
            let cells: Vec<String> = row.iter().map(|v| format!("{v:.6}")).collect();
            writeln!(text, "{}", cells.join(",")).unwrap();
        }
        std::fs::write(root().join(path), text).unwrap();
        return;
    }
    let before = read_reference();
    assert_eq!(now.len(), before.len(), "42 points per seed in both");
    // Points of one line share its camera pose, so the effective sample is nearer the number of
    // lines (9 per seed) than of points: the critical value at level 1e-3, c = 1.95, is taken
    // for 9·SEEDS lines on each side.
    let lines = 9.0 * SEEDS as f64;
    let critical = 1.95 * (2.0 / lines).sqrt();
    let mut report = String::new();
    let mut worst: f64 = 0.0;
    for (k, name) in COLUMNS.iter().enumerate() {
        let a: Vec<f64> = before.iter().map(|r| r[k]).collect();
        let b: Vec<f64> = now.iter().map(|r| r[k]).collect();
        let d = ks_statistic(&a, &b);
        worst = worst.max(d / critical);
        writeln!(report, "{name}: D = {d:.4} (critical {critical:.4})").unwrap();
    }
    eprintln!("{report}");
    assert!(worst < 1.0, "{report}");
}

#[test]
fn the_comparison_detects_a_different_distribution() {
    // The test above can fail: the same statistic tells the reference's plate tilts from tilts
    // limited to 40° (a C1 range of [50°, 130°] instead of [45°, 135°]).
    let before = read_reference();
    let tilts: Vec<f64> = before.iter().map(|r| r[2]).collect();
    let narrowed: Vec<f64> = tilts.iter().map(|t| t * 40.0 / 45.0).collect();
    let lines = 9.0 * SEEDS as f64;
    assert!(ks_statistic(&tilts, &narrowed) > 1.95 * (2.0 / lines).sqrt());
    assert!(ks_statistic(&tilts, &tilts) == 0.0);
}
