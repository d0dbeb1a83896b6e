//! `armcal run`, `simulate` and `calibrate` on an eye-to-hand cell
//! (`scenarios/axyb_eye_to_hand_ur5.toml`: a fixed camera, a board on a UR5's flange), with
//! the logged poses written either way round (`measured`).

mod common;

use std::path::{Path, PathBuf};

use common::{armcal, stderr, stdout};

fn scenario() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/axyb_eye_to_hand_ur5.toml")
}

/// The scenario copied into `dir` (its URDF path made absolute) with `measured = direction`.
fn copy_with(dir: &Path, direction: &str) -> String {
    let urdf = scenario().parent().unwrap().join("robots/ur5.urdf");
    let text = std::fs::read_to_string(scenario())
        .unwrap()
        .replacen(
            "urdf = \"robots/ur5.urdf\"",
            &format!("urdf = {:?}", urdf.display().to_string()),
            1,
        )
        .replacen(
            "measured = \"camera_from_target\"",
            &format!("measured = \"{direction}\""),
            1,
        );
    let path = dir.join(format!("{direction}.toml"));
    std::fs::write(&path, text).unwrap();
    path.display().to_string()
}

#[test]
fn run_calibrates_an_eye_to_hand_cell_with_the_kinematics_free() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("run.json");
    let o = armcal(&[
        "run",
        scenario().to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
        "--no-timings",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(out.contains("arm.base_from_camera: xyz = ["), "{out}");
    assert!(out.contains("arm.flange_from_target: xyz = ["), "{out}");
    assert!(
        out.contains(
            "Validation mismatch (distance between the measured and the predicted target origin in the camera frame)"
        ),
        "{out}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let [fixed, free] = [&report["comparison"][0], &report["comparison"][1]];
    // The URDF's kinematics are off by 0.05° / 0.1 mm per parameter: the transforms alone
    // cannot fit the poses, and the solve says so; with the kinematics free they fit to
    // about the PnP noise (0.3 mm per axis: 0.52 mm RMS over three).
    assert_eq!(fixed["status"], "inconsistent", "{fixed}");
    assert_eq!(free["status"], "converged", "{free}");
    assert_eq!(free["transforms"]["camera"]["parent"], "arm.base");
    assert_eq!(free["transforms"]["target"]["parent"], "arm.flange");
    let after = free["mismatch"]["after_mean"].as_f64().unwrap();
    assert!(after < 0.6, "{after} mm");
    assert!(free["mismatch"]["before_mean"].as_f64().unwrap() > 10.0);
}

/// Simulated CSVs logged as `camera_from_target` and as `target_from_camera` calibrate to the
/// same transforms.
#[test]
fn calibrate_reads_the_poses_the_way_round_the_block_declares() {
    let dir = tempfile::tempdir().unwrap();
    let mut printed = Vec::new();
    for direction in ["camera_from_target", "target_from_camera"] {
        let path = copy_with(dir.path(), direction);
        let sim = dir.path().join(direction);
        let o = armcal(&["simulate", &path, "--out", sim.to_str().unwrap()]);
        assert!(o.status.success(), "{}", stderr(&o));
        let o = armcal(&[
            "calibrate",
            &path,
            "--data",
            sim.join("measurements.csv").to_str().unwrap(),
            "--no-timings",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let out = stdout(&o);
        let transforms: Vec<String> = out
            .lines()
            .filter(|l| l.contains("_from_") && l.contains("xyz = ["))
            .map(str::to_string)
            .collect();
        assert_eq!(transforms.len(), 4, "{out}");
        printed.push(transforms);
    }
    assert_eq!(printed[0], printed[1]);
}
