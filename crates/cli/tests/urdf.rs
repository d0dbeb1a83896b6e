//! `armcal run`, `simulate` and `calibrate` on a scenario whose robots come from URDF files.

mod common;

use std::path::Path;

use common::{armcal, stderr, stdout};

fn scenario() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios/axyb_ur5_panda_urdf.toml")
        .display()
        .to_string()
}

#[test]
fn run_simulate_and_calibrate_work_on_urdf_robots() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("run.json");
    let o = armcal(&[
        "run",
        &scenario(),
        "--json",
        json.to_str().unwrap(),
        "--no-timings",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(
        out.contains("kinematics: 18 selected parameters left at the file's values"),
        "{out}"
    );
    assert!(
        out.contains("active.link1.dyaw ≡ +1.0000·active.link1.offset"),
        "{out}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    // The kinematics-free solve is the second entry; its table is the URDF's joints.
    let free = &report["comparison"][1];
    assert_eq!(free["status"], "converged", "{free}");
    let links = free["kinematics"]["active"]["links"].as_array().unwrap();
    assert_eq!(links.len(), 7);
    assert_eq!(links[0]["model"], "urdf");
    assert_eq!(links[0]["name"], "shoulder_pan_joint");
    assert_eq!(links[0]["urdf_joint"]["parent_link"], "base_link");
    assert_eq!(links[0]["urdf_joint"]["xyz_m"].as_array().unwrap().len(), 3);
    assert_eq!(
        free["kinematics"]["active"]["reduced"]
            .as_array()
            .unwrap()
            .len(),
        18
    );

    // Logged data in, the same calibration out.
    let sim = dir.path().join("sim");
    let o = armcal(&["simulate", &scenario(), "--out", sim.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let data = sim.join("measurements.csv");
    let header = std::fs::read_to_string(&data).unwrap();
    assert!(
        header.lines().next().unwrap().contains("passive.q7"),
        "{header}"
    );
    let o = armcal(&[
        "calibrate",
        &scenario(),
        "--data",
        data.to_str().unwrap(),
        "--no-timings",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn a_missing_tip_link_names_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(scenario())
        .unwrap()
        .replace("tip_link = \"tool0\"", "tip_link = \"tool9\"")
        .replace(
            "\"robots/",
            &format!(
                "\"{}/",
                Path::new(&scenario())
                    .parent()
                    .unwrap()
                    .join("robots")
                    .display()
            ),
        );
    let path = dir.path().join("s.toml");
    std::fs::write(&path, text).unwrap();
    let o = armcal(&["run", path.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("robots[0].tip_link") && e.contains("no link `tool9`"),
        "{e}"
    );
}

/// The calibrated UR5 exported as URDF joints: the file parses (urdf-rs), each joint's origin
/// is the result's corrected one to 1e-12, and the exported chain's forward kinematics is the
/// calibrated chain's (composed here from the result's rows) to 1e-12 m at spread joint
/// values: the joint offsets folded into the origins lose nothing.
#[test]
fn calibrated_urdf_joints_export_and_parse_back() {
    use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("free.json");
    let o = armcal(&[
        "run",
        &scenario(),
        "--solver",
        "lm (kinematics free)",
        "--json",
        json.to_str().unwrap(),
        "--no-timings",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let urdf_path = dir.path().join("cell.urdf");
    let o = armcal(&[
        "export",
        json.to_str().unwrap(),
        "--format",
        "urdf",
        "--out",
        urdf_path.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&urdf_path).unwrap();
    let parsed = urdf_rs::read_from_string(&text).unwrap();
    let rows = report["kinematics"]["active"]["links"].as_array().unwrap();
    let iso = |xyz: &[f64], rpy: &[f64]| {
        Isometry3::from_parts(
            Translation3::new(xyz[0], xyz[1], xyz[2]),
            UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
        )
    };
    let nums = |v: &serde_json::Value| -> Vec<f64> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    for row in rows {
        let j = &row["urdf_joint"];
        let name = row["name"].as_str().unwrap();
        let joint = parsed.joints.iter().find(|p| p.name == name).expect(name);
        let want = iso(&nums(&j["xyz_m"]), &nums(&j["rpy_rad"]));
        let got = iso(&joint.origin.xyz[..], &joint.origin.rpy[..]);
        assert!(
            (got.to_homogeneous() - want.to_homogeneous()).abs().max() < 1e-12,
            "{name}"
        );
    }
    // The exported chain against the rows composed by hand.
    let chain = armcal_urdf::chain_from_str(&text, "base_link", "tool0").unwrap();
    for s in 0..5 {
        let q: Vec<f64> = (0..6)
            .map(|j| ((s * 7 + j * 3) % 11) as f64 * 0.5 - 2.5)
            .collect();
        let mut qs = q.iter();
        let mut by_hand = Isometry3::identity();
        for row in rows {
            let j = &row["urdf_joint"];
            by_hand *= iso(&nums(&j["xyz_m"]), &nums(&j["rpy_rad"]));
            if j["type"] != "fixed" {
                let axis = Unit::new_normalize(Vector3::from_vec(nums(&j["axis"])));
                by_hand *= UnitQuaternion::from_axis_angle(&axis, *qs.next().unwrap());
            }
        }
        let got = chain.forward(&q).unwrap();
        assert!(
            (got.to_homogeneous() - by_hand.to_homogeneous())
                .abs()
                .max()
                < 1e-12
        );
    }
    // And the calibration moved the joints: the exported origins are not the file's.
    let nominal = armcal_urdf::load_chain(
        &Path::new(&scenario())
            .parent()
            .unwrap()
            .join("robots/ur5.urdf"),
        "base_link",
        "tool0",
    )
    .unwrap();
    let q = [0.3, -1.0, 1.2, -0.5, 0.8, 0.1];
    let moved = (chain.forward(&q).unwrap().translation.vector
        - nominal.forward(&q).unwrap().translation.vector)
        .norm();
    assert!(moved > 1e-5, "the calibrated tool0 moved {moved:e} m");
}
