//! `armcal export`: the JSON of `run`, `calibrate` and `handeye` as URDF, YAML and JSON, end to
//! end through the binary, each output read back by another parser.

use std::path::Path;

use armcal_export::Document;
use armcal_geometry::{Matrix4, pose};
use serde_json::Value;

mod common;
use common::{armcal, reference, stderr, stdout};

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The result's transforms in metres: `(child, parent, T)`.
fn transforms_m(j: &Value) -> Vec<(String, String, Matrix4<f64>)> {
    let scale = match j["units"]["length"].as_str().unwrap() {
        "mm" => 1e-3,
        "m" => 1.0,
        u => panic!("unit {u}"),
    };
    j["transforms"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(child, t)| {
            let rows = t["matrix"].as_array().unwrap();
            let mut m = Matrix4::from_fn(|i, k| rows[i][k].as_f64().unwrap());
            for i in 0..3 {
                m[(i, 3)] *= scale;
            }
            (child.clone(), t["parent"].as_str().unwrap().into(), m)
        })
        .collect()
}

fn assert_close(a: &Matrix4<f64>, b: &Matrix4<f64>, what: &str) {
    let err = (a - b).norm() / a.norm();
    assert!(err < 1e-9, "{what}: relative error {err:.3e}\n{a}\n{b}");
}

fn export(result: &Path, format: &str) -> String {
    let o = armcal(&["export", result.to_str().unwrap(), "--format", format]);
    assert!(o.status.success(), "{format}: {}", stderr(&o));
    stdout(&o)
}

/// Checks the three formats of `result` against its transforms; returns the YAML document.
fn check_all_formats(result: &Path) -> Document {
    let expected = transforms_m(&json(result));

    let urdf = export(result, "urdf");
    let robot = urdf_rs::read_from_string(&urdf).unwrap_or_else(|e| panic!("{e}\n{urdf}"));
    assert_eq!(robot.joints.len(), expected.len(), "{urdf}");
    assert_eq!(urdf.matches("type=\"fixed\"").count(), expected.len());
    for (child, parent, m) in &expected {
        let name = format!("{parent}_from_{child}");
        let j = robot
            .joints
            .iter()
            .find(|j| j.name == name)
            .unwrap_or_else(|| panic!("{name}\n{urdf}"));
        assert_eq!((&j.parent.link, &j.child.link), (parent, child));
        let (x, r) = (&j.origin.xyz, &j.origin.rpy);
        let t = pose::from_xyz_rpy([x[0], x[1], x[2]], [r[0], r[1], r[2]]).unwrap();
        assert_close(m, &t.to_homogeneous(), &name);
    }

    let yaml = export(result, "yaml");
    let doc: Document = serde_yaml_ng::from_str(&yaml).unwrap_or_else(|e| panic!("{e}\n{yaml}"));
    let normalized: Document = serde_json::from_str(&export(result, "json")).unwrap();
    for d in [&doc, &normalized] {
        assert_eq!(d.transforms.len(), expected.len());
        for (entry, (child, parent, m)) in d.transforms.iter().zip(&expected) {
            assert_eq!(entry.name, format!("{parent}_from_{child}"));
            assert_eq!((&entry.parent_frame, &entry.child_frame), (parent, child));
            assert_eq!(entry.unit, "m");
            assert_close(m, &entry.pose().unwrap().to_homogeneous(), &entry.name);
        }
    }
    assert_eq!(
        doc.transforms.iter().map(|e| e.sigma).collect::<Vec<_>>(),
        normalized
            .transforms
            .iter()
            .map(|e| e.sigma)
            .collect::<Vec<_>>()
    );
    doc
}

#[test]
fn a_run_exports_to_urdf_yaml_and_json() {
    let dir = tempfile::tempdir().unwrap();
    let result = dir.path().join("run.json");
    let o = armcal(&["run", &reference(), "--json", result.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let doc = check_all_formats(&result);
    assert_eq!(doc.source_unit, "mm");
    assert_eq!(doc.solver.as_deref(), Some("zhu2019"));
    let names: Vec<&str> = doc.transforms.iter().map(|e| e.name.as_str()).collect();
    assert_eq!(
        names,
        ["passive.base_from_active.base", "active.flange_from_camera"]
    );
    // zhu2019 computes no covariance.
    assert!(doc.transforms.iter().all(|e| e.sigma.is_none()));

    // --out writes the file and says so; stdout then carries no document.
    let out = dir.path().join("cell.urdf");
    let o = armcal(&[
        "export",
        result.to_str().unwrap(),
        "--format",
        "urdf",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).starts_with(&format!("wrote {}", out.display())),
        "{}",
        stdout(&o)
    );
    assert!(!stdout(&o).contains("<robot"));
    let text = std::fs::read_to_string(&out).unwrap();
    assert_eq!(text, export(&result, "urdf"));
}

/// `lm` computes standard deviations: `calibrate --json` writes them per frame and the export
/// carries them, in rad and m.
#[test]
fn standard_deviations_flow_from_calibrate_to_the_export() {
    let dir = tempfile::tempdir().unwrap();
    let sim = dir.path().join("sim");
    assert!(
        armcal(&["simulate", &reference(), "--out", sim.to_str().unwrap()])
            .status
            .success()
    );
    let result = dir.path().join("lm.json");
    let o = armcal(&[
        "calibrate",
        &reference(),
        "--data",
        sim.join("measurements.csv").to_str().unwrap(),
        "--solver",
        "lm",
        "--json",
        result.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j = json(&result);
    let s = &j["standard_deviations"];
    let base = &s["active.base"];
    for key in ["rot_deg", "pos_mm"] {
        let v: Vec<f64> = base[key]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert!(
            v.len() == 3 && v.iter().all(|x| *x > 0.0 && *x < 1.0),
            "{key}: {s}"
        );
    }
    // The camera's roll and depth are not determined (`unobservable`): null.
    assert_eq!(s["camera"]["rot_deg"][2], Value::Null, "{s}");
    assert_eq!(s["camera"]["pos_mm"][2], Value::Null, "{s}");

    let doc = check_all_formats(&result);
    let sigma = doc.transforms[0].sigma.unwrap();
    let pos_mm = base["pos_mm"][0].as_f64().unwrap();
    assert!((sigma.translation_m[0].unwrap() - pos_mm / 1e3).abs() < 1e-15);
    let rot_deg = base["rot_deg"][1].as_f64().unwrap();
    assert!((sigma.rotation_rad[1].unwrap() - rot_deg.to_radians()).abs() < 1e-15);
    assert_eq!(doc.transforms[1].sigma.unwrap().rotation_rad[2], None);
    let urdf = export(&result, "urdf");
    assert!(
        urdf.contains("<!-- standard deviations in the child frame's axes"),
        "{urdf}"
    );
}

/// `armcal handeye --json` has the same `transforms`; `--method lm` its σ under `lm`.
#[test]
fn a_handeye_result_exports_too() {
    let dir = tempfile::tempdir().unwrap();
    let result = dir.path().join("handeye.json");
    let data =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/data/moveit_eye_to_hand.csv");
    let o = armcal(&[
        "handeye",
        data.to_str().unwrap(),
        "--problem",
        "axyb",
        "--eye-to-hand",
        "--method",
        "lm",
        "--json",
        result.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let doc = check_all_formats(&result);
    assert_eq!(doc.transforms.len(), 2);
    assert!(doc.transforms.iter().all(|e| e.sigma.is_some()), "{doc:?}");
}

#[test]
fn bad_input_is_an_error_naming_the_file_and_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, text: &str| {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        let o = armcal(&["export", path.to_str().unwrap(), "--format", "yaml"]);
        assert_eq!(o.status.code(), Some(1), "{name}: {}", stdout(&o));
        let err = stderr(&o);
        assert!(!err.contains("panicked"), "{err}");
        assert!(
            err.starts_with(&format!("error: {}", path.display())),
            "{err}"
        );
        assert!(o.stdout.is_empty());
        err
    };
    assert!(run("text.json", "not json at all").contains("not JSON"));
    let err = run("no_transforms.json", r#"{ "units": { "length": "mm" } }"#);
    assert!(
        err.contains("`transforms`") && err.contains("missing"),
        "{err}"
    );
    let err = run(
        "unit.json",
        r#"{ "units": { "length": "furlong" }, "transforms": {} }"#,
    );
    assert!(
        err.contains("`units.length`") && err.contains("furlong"),
        "{err}"
    );
    let err = run(
        "skew.json",
        r#"{ "units": { "length": "mm" }, "transforms": { "camera": { "parent": "tool0",
            "matrix": [[1, 0.5, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]] } } }"#,
    );
    assert!(
        err.contains("`transforms.camera.matrix`") && err.contains("not a rigid transform"),
        "{err}"
    );

    let missing = dir.path().join("absent.json");
    let o = armcal(&["export", missing.to_str().unwrap(), "--format", "json"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains(&missing.display().to_string()),
        "{}",
        stderr(&o)
    );
    // A format clap does not know: its usage error.
    let o = armcal(&["export", missing.to_str().unwrap(), "--format", "sdf"]);
    assert_eq!(o.status.code(), Some(2));
}
