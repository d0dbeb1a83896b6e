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
    let o = armcal(&["run", &scenario(), "--json", json.to_str().unwrap(), "--no-timings"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(out.contains("kinematics: 18 selected parameters left at the file's values"), "{out}");
    assert!(out.contains("active.link1.dyaw ≡ +1.0000·active.link1.offset"), "{out}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    // The kinematics-free solve is the second entry; its table is the URDF's joints.
    let free = &report["comparison"][1];
    assert_eq!(free["status"], "converged", "{free}");
    let links = free["kinematics"]["active"]["links"].as_array().unwrap();
    assert_eq!(links.len(), 7);
    assert_eq!(links[0]["model"], "urdf");
    assert_eq!(links[0]["name"], "shoulder_pan_joint");
    assert!(links[0]["origin"]["xyz"].as_array().unwrap().len() == 3);
    assert_eq!(free["kinematics"]["active"]["reduced"].as_array().unwrap().len(), 18);

    // Logged data in, the same calibration out.
    let sim = dir.path().join("sim");
    let o = armcal(&["simulate", &scenario(), "--out", sim.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let data = sim.join("measurements.csv");
    let header = std::fs::read_to_string(&data).unwrap();
    assert!(header.lines().next().unwrap().contains("passive.q7"), "{header}");
    let o = armcal(&["calibrate", &scenario(), "--data", data.to_str().unwrap(), "--no-timings"]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn a_missing_tip_link_names_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(scenario())
        .unwrap()
        .replace("tip_link = \"tool0\"", "tip_link = \"tool9\"")
        .replace("\"robots/", &format!("\"{}/", Path::new(&scenario()).parent().unwrap().join("robots").display()));
    let path = dir.path().join("s.toml");
    std::fs::write(&path, text).unwrap();
    let o = armcal(&["run", path.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(e.contains("robots[0].tip_link") && e.contains("no link `tool9`"), "{e}");
}
