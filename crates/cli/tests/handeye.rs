//! `armcal handeye` on real data (MoveIt's eye-to-hand samples) and on bad files.

use std::path::Path;
use std::process::{Command, Output};

use nalgebra::{Matrix3, Rotation3, Vector3};
use serde_json::Value;

fn armcal(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_armcal"))
        .args(args)
        .output()
        .expect("armcal runs")
}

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
    for (problem, method) in [
        ("axxb", "tsai"),
        ("axxb", "park"),
        ("axxb", "daniilidis"),
        ("axyb", "shah"),
    ] {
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
    assert!(String::from_utf8_lossy(&o.stderr).contains("shah"));
}
