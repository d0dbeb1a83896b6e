//! `armcal handeye` on real data (MoveIt's eye-to-hand samples), on exact synthetic pose pairs
//! written as CSV, and on bad files.

use std::path::Path;

use armcal_geometry::Iso3;
use nalgebra::{Matrix3, Rotation3, Vector3};
use serde_json::Value;

mod common;
use common::{armcal, write_pairs};

/// Every `(--problem, --method)` pair the front door takes.
const METHODS: [(&str, &str); 7] = [
    ("axxb", "tsai"),
    ("axxb", "park"),
    ("axxb", "daniilidis"),
    ("axxb", "lm"),
    ("axyb", "shah"),
    ("axyb", "li"),
    ("axyb", "lm"),
];

fn moveit() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios/data/moveit_eye_to_hand.csv")
        .display()
        .to_string()
}

fn transform(j: &Value, frame: &str) -> (Matrix3<f64>, Vector3<f64>, String) {
    let m = &j["transforms"][frame]["matrix"];
    let at = |i: usize, k: usize| m[i][k].as_f64().unwrap();
    (
        Matrix3::from_fn(at),
        Vector3::new(at(0, 3), at(1, 3), at(2, 3)),
        j["transforms"][frame]["parent"]
            .as_str()
            .unwrap()
            .to_string(),
    )
}

/// The reference of MoveIt's own test (handeye_solver_test.cpp, SolveAXEQXB, 1% tolerance):
/// the camera in the robot base at (0.659, −0.249, 0.830) m, Euler XYZ (0.230, −2.540, 1.950).
#[test]
fn moveit_real_data_eye_to_hand_matches_its_reference() {
    let expected_r = (Rotation3::from_axis_angle(&Vector3::x_axis(), 0.230)
        * Rotation3::from_axis_angle(&Vector3::y_axis(), -2.540)
        * Rotation3::from_axis_angle(&Vector3::z_axis(), 1.950))
    .into_inner();
    let expected_t = Vector3::new(659.0, -249.0, 830.0);
    let dir = tempfile::tempdir().unwrap();
    for (problem, method) in METHODS {
        let out = dir.path().join(format!("{method}.json"));
        let o = armcal(&[
            "handeye",
            &moveit(),
            "--problem",
            problem,
            "--method",
            method,
            "--eye-to-hand",
            "--json",
            out.to_str().unwrap(),
        ]);
        assert!(
            o.status.success(),
            "{method}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let j: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
        assert_eq!(j["solver"], method);
        let (r, t, parent) = transform(&j, "camera");
        assert_eq!(
            parent, "base",
            "eye-to-hand: the camera is fixed in the base"
        );
        let angle = Rotation3::from_matrix_unchecked(r.transpose() * expected_r).angle();
        assert!(
            angle < 0.01,
            "{method}: rotation {angle} rad from MoveIt's reference"
        );
        assert!(
            (t - expected_t).norm() < 0.01 * expected_t.norm(),
            "{method}: {t:?} mm"
        );
        if problem == "axyb" {
            assert_eq!(transform(&j, "target").2, "gripper");
        }
    }
}

#[test]
fn bad_pose_files_name_file_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let good = std::fs::read_to_string(moveit()).unwrap();
    let write = |name: &str, text: String| {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        path.display().to_string()
    };
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    let mut cells: Vec<String> = lines[2].split(',').map(String::from).collect();
    cells[8] = "NaN".into();
    lines[2] = cells.join(",");
    let path = write("nan.csv", lines.join("\n"));
    let o = armcal(&["handeye", &path, "--problem", "axxb"]);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(
        !o.status.success() && err.contains(&format!("{path}:3")) && err.contains("camera.y"),
        "{err}"
    );

    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    let mut cells: Vec<String> = lines[1].split(',').map(String::from).collect();
    cells[3] = "0.5".into();
    lines[1] = cells.join(",");
    let path = write("quat.csv", lines.join("\n"));
    let o = armcal(&["handeye", &path, "--problem", "axxb"]);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(
        !o.status.success() && err.contains(":2") && err.contains("unit quaternion"),
        "{err}"
    );

    let path = write(
        "two.csv",
        good.lines().take(3).collect::<Vec<_>>().join("\n"),
    );
    let o = armcal(&["handeye", &path, "--problem", "axyb"]);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(!o.status.success() && err.contains("at least 3"), "{err}");

    let o = armcal(&[
        "handeye",
        &moveit(),
        "--problem",
        "axyb",
        "--method",
        "park",
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(err.contains("shah, li or lm"), "{err}");
    let o = armcal(&["handeye", &moveit(), "--problem", "axxb", "--method", "li"]);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(
        !o.status.success() && err.contains("daniilidis or lm"),
        "{err}"
    );
}

/// Every method recovers the truth from exact eye-in-hand pairs written as CSV (to the
/// 12 digits written), with the parents of the eye-in-hand set-up; `lm` adds its report.
#[test]
fn every_method_recovers_exact_pairs_from_csv() {
    let (robot, camera, x, y) = armcal_handeye::testing::random_scene(12, 5);
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("pairs.csv");
    write_pairs(&csv, &robot, &camera);
    let truth_x = x.to_homogeneous();
    let truth_y = y.to_homogeneous();
    for (problem, method) in METHODS {
        let out = dir.path().join(format!("{problem}-{method}.json"));
        let o = armcal(&[
            "handeye",
            csv.to_str().unwrap(),
            "--problem",
            problem,
            "--method",
            method,
            "--json",
            out.to_str().unwrap(),
        ]);
        assert!(
            o.status.success(),
            "{method}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let j: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
        assert_eq!(j["converged"], true);
        assert_eq!(j["units"]["length"], "mm");
        let check = |frame: &str, parent: &str, truth: &nalgebra::Matrix4<f64>| {
            let (r, t, p) = transform(&j, frame);
            assert_eq!(p, parent, "{method}: {frame}'s parent");
            // Through the quaternion (atan2): Rotation3::angle's acos resolves only ~1e-8 rad.
            let angle = nalgebra::UnitQuaternion::from_rotation_matrix(
                &Rotation3::from_matrix_unchecked(r.transpose() * truth.fixed_view::<3, 3>(0, 0)),
            )
            .angle();
            let dt = (t - truth.fixed_view::<3, 1>(0, 3) * 1e3).norm();
            assert!(
                angle < 1e-8 && dt < 1e-6,
                "{problem} {method} {frame}: {angle:e} rad, {dt:e} mm"
            );
        };
        check("camera", "gripper", &truth_x);
        if problem == "axyb" {
            check("target", "base", &truth_y);
        } else {
            assert!(j["transforms"].get("target").is_none(), "{method}");
        }
        if method == "lm" {
            let lm = &j["lm"];
            assert_eq!(lm["status"], "converged", "{lm}");
            assert!(lm["iterations"].as_u64().unwrap() >= 1);
            assert!(lm["termination"]["reason"].is_string());
            assert!(lm["cost_history"].as_array().unwrap().len() >= 2);
            assert_eq!(lm["noise"]["estimated"], true);
            for frame in if problem == "axyb" {
                vec!["camera", "target"]
            } else {
                vec!["camera"]
            } {
                let s = &lm["standard_deviations"][frame];
                assert_eq!(s["rot_deg"].as_array().unwrap().len(), 3, "{frame}");
                assert_eq!(s["pos_mm"].as_array().unwrap().len(), 3, "{frame}");
            }
        } else {
            assert!(j.get("lm").is_none());
        }
    }
}

/// The synthetic example of docs/data-format.md (1°/1 mm on both streams): lm estimates the
/// noise it was made with, and its standard deviations are of the size of its error.
#[test]
fn lm_on_the_synthetic_example_reports_its_noise_and_uncertainty() {
    let csv = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios/data/eye_in_hand_28.csv")
        .display()
        .to_string();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("lm.json");
    let o = armcal(&[
        "handeye",
        &csv,
        "--problem",
        "axyb",
        "--method",
        "lm",
        "--json",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("maximum likelihood from shah: Converged"),
        "{stdout}"
    );
    let j: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let noise = &j["lm"]["noise"];
    // 1° per axis on each stream; √2 mm per axis for the two translation noises together;
    // 28 stops estimate a standard deviation to about ±15%.
    for (key, truth) in [
        ("robot_rot_deg", 1.0),
        ("camera_rot_deg", 1.0),
        ("pos_mm", 2f64.sqrt()),
    ] {
        let v = noise[key].as_f64().unwrap();
        assert!((v / truth - 1.0).abs() < 0.3, "{key}: {v}");
    }
    // The truth (eye_in_hand_28.SOURCE.txt) is within 4 standard deviations per axis of the
    // camera's position in its own frame.
    let (r, t, _) = transform(&j, "camera");
    let truth = Vector3::new(27.378398, 97.337008, 40.372004);
    let own = r.transpose() * (truth - t);
    let s = &j["lm"]["standard_deviations"]["camera"]["pos_mm"];
    for k in 0..3 {
        let sk = s[k].as_f64().unwrap();
        assert!(
            sk > 0.1 && own[k].abs() < 4.0 * sk,
            "axis {k}: {} mm, σ {sk} mm",
            own[k]
        );
    }
}

#[test]
fn degenerate_and_bad_pairs_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    // A SCARA-like robot: every rotation about the base's z axis.
    let (_, _, x, y) = armcal_handeye::testing::random_scene(3, 1);
    let robot: Vec<Iso3> = (0..10)
        .map(|i| {
            let f = i as f64;
            Iso3::new(
                Vector3::new(0.3 + 0.02 * f, 0.1 * f.sin(), 0.4),
                Vector3::z() * (0.3 * f),
            )
        })
        .collect();
    let camera: Vec<Iso3> = robot.iter().map(|a| (a * x).inverse() * y).collect();
    let csv = dir.path().join("scara.csv");
    write_pairs(&csv, &robot, &camera);
    for (problem, method) in [
        ("axxb", "park"),
        ("axyb", "shah"),
        ("axyb", "li"),
        ("axyb", "lm"),
    ] {
        let o = armcal(&[
            "handeye",
            csv.to_str().unwrap(),
            "--problem",
            problem,
            "--method",
            method,
        ]);
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert!(
            !o.status.success() && err.contains("scara.csv") && err.contains("one axis"),
            "{method}: {err}"
        );
    }
    // A quaternion of norm 0.5: the file, the line and the four columns are named.
    let good = std::fs::read_to_string(moveit()).unwrap();
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    let mut cells: Vec<String> = lines[4].split(',').map(String::from).collect();
    for c in &mut cells[10..14] {
        *c = format!("{}", c.parse::<f64>().unwrap() * 0.5);
    }
    lines[4] = cells.join(",");
    let path = dir.path().join("half.csv");
    std::fs::write(&path, lines.join("\n")).unwrap();
    let o = armcal(&[
        "handeye",
        path.to_str().unwrap(),
        "--problem",
        "axyb",
        "--method",
        "lm",
    ]);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(!o.status.success(), "{err}");
    for needle in [
        ":5:",
        "camera.qw",
        "camera.qx",
        "camera.qy",
        "camera.qz",
        "has norm 0.5",
        "1e-3",
    ] {
        assert!(err.contains(needle), "{needle} missing from {err}");
    }
}
