//! Every output parses back, with another reader, to the transforms it was made from: URDF
//! with `urdf-rs`, YAML with `serde_yaml_ng`, JSON with `serde_json`; bad input names the
//! file and the key.

use std::f64::consts::FRAC_PI_2;

use armcal_export::{CalibrationResult, Document, ExportError, Format, render};
use armcal_geometry::{Iso3, Matrix4, Translation3, UnitQuaternion, Vector3, pose};
use proptest::prelude::*;
use serde_json::{Value, json};

/// A result JSON of `transforms` (child, parent, pose in metres) written in `unit`.
fn result_json(unit: &str, transforms: &[(&str, &str, Iso3)]) -> Value {
    let scale = if unit == "mm" { 1e3 } else { 1.0 };
    let mut map = serde_json::Map::new();
    for (child, parent, t) in transforms {
        let mut rows = pose::to_rows(t);
        for row in rows.iter_mut().take(3) {
            row[3] *= scale;
        }
        map.insert(
            child.to_string(),
            json!({ "parent": parent, "matrix": rows }),
        );
    }
    json!({ "solver": "lm", "status": "converged", "units": { "length": unit }, "transforms": map })
}

/// The matrices of a result JSON in metres, by child frame.
fn matrices_m(value: &Value) -> Vec<(String, String, Matrix4<f64>)> {
    let scale = match value["units"]["length"].as_str().unwrap() {
        "mm" => 1e-3,
        _ => 1.0,
    };
    value["transforms"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(child, t)| {
            let rows = t["matrix"].as_array().unwrap();
            let mut m = Matrix4::from_fn(|i, j| rows[i][j].as_f64().unwrap());
            for i in 0..3 {
                m[(i, 3)] *= scale;
            }
            (child.clone(), t["parent"].as_str().unwrap().to_string(), m)
        })
        .collect()
}

/// `‖A − B‖ ≤ 1e-9·‖A‖` (Frobenius): the 1e-9 relative the formats must keep.
fn assert_close(a: &Matrix4<f64>, b: &Matrix4<f64>, what: &str) {
    let err = (a - b).norm() / a.norm();
    assert!(err < 1e-9, "{what}: relative error {err:.3e}\n{a}\n{b}");
}

fn sample() -> Vec<(&'static str, &'static str, Iso3)> {
    let t = |xyz: [f64; 3], q: UnitQuaternion<f64>| {
        Iso3::from_parts(Translation3::new(xyz[0], xyz[1], xyz[2]), q)
    };
    vec![
        (
            "active.base",
            "passive.base",
            t(
                [1.2003456789, -0.0123456789, 0.0004],
                UnitQuaternion::from_euler_angles(0.01, -0.02, 3.1),
            ),
        ),
        (
            "camera",
            "active.flange",
            // At gimbal lock: pitch exactly π/2.
            t(
                [0.0, 0.05, 0.1234],
                UnitQuaternion::from_euler_angles(0.7, FRAC_PI_2, -2.0),
            ),
        ),
        (
            "target",
            "passive.flange",
            t(
                [-1e-7, 0.0, 2.5],
                UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -FRAC_PI_2 + 1e-9),
            ),
        ),
    ]
}

fn parse(value: &Value) -> CalibrationResult {
    armcal_export::from_json("result.json", value).unwrap()
}

/// The URDF's joints, parsed by urdf-rs, rebuilt as matrices: `(name, parent, child, T)`.
fn urdf_joints(text: &str) -> Vec<(String, String, String, Matrix4<f64>)> {
    let robot = urdf_rs::read_from_string(text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    robot
        .joints
        .iter()
        .map(|j| {
            assert_eq!(j.joint_type, urdf_rs::JointType::Fixed, "{}", j.name);
            let (x, r) = (&j.origin.xyz, &j.origin.rpy);
            let t = pose::from_xyz_rpy([x[0], x[1], x[2]], [r[0], r[1], r[2]]).unwrap();
            (
                j.name.clone(),
                j.parent.link.clone(),
                j.child.link.clone(),
                t.to_homogeneous(),
            )
        })
        .collect()
}

fn check_urdf(value: &Value) {
    let text = render(&parse(value), Format::Urdf).unwrap();
    // urdf-rs defaults a missing type to fixed: the text must say it.
    assert_eq!(
        text.matches("type=\"fixed\"").count(),
        matrices_m(value).len()
    );
    let joints = urdf_joints(&text);
    let expected = matrices_m(value);
    assert_eq!(joints.len(), expected.len(), "{text}");
    for ((name, parent, child, m), (e_child, e_parent, e_m)) in joints.iter().zip(&expected) {
        assert_eq!(name, &format!("{e_parent}_from_{e_child}"));
        assert_eq!((parent, child), (e_parent, e_child));
        assert_close(e_m, m, name);
    }
    let robot = urdf_rs::read_from_string(&text).unwrap();
    for (child, parent, _) in &expected {
        for frame in [child, parent] {
            assert!(robot.links.iter().any(|l| &l.name == frame), "{frame}");
        }
    }
}

#[test]
fn urdf_parses_back_to_the_same_transforms_in_metres() {
    for unit in ["mm", "m"] {
        check_urdf(&result_json(unit, &sample()));
    }
    let text = render(&parse(&result_json("mm", &sample())), Format::Urdf).unwrap();
    assert!(
        text.contains("Lengths in metres (the result's were in mm)"),
        "{text}"
    );
    assert!(text.contains("solver lm, status converged"), "{text}");
}

#[test]
fn yaml_parses_back_to_the_same_transforms() {
    let value = result_json("mm", &sample());
    let yaml = render(&parse(&value), Format::Yaml).unwrap();
    let doc: Document = serde_yaml_ng::from_str(&yaml).unwrap_or_else(|e| panic!("{e}\n{yaml}"));
    // The keys ROS hand-eye tools read, by name in the text as well.
    for key in [
        "transforms:",
        "parent_frame: passive.base",
        "child_frame: active.base",
        "name: passive.base_from_active.base",
        "unit: m",
        "translation:",
        "rotation:",
    ] {
        assert!(yaml.contains(key), "missing `{key}` in\n{yaml}");
    }
    assert!(!yaml.contains("matrix"), "{yaml}");
    let raw: serde_yaml_ng::Value = serde_yaml_ng::from_str(&yaml).unwrap();
    let first = &raw["transforms"][0];
    for key in ["x", "y", "z", "w"] {
        assert!(first["rotation"][key].as_f64().is_some(), "rotation.{key}");
    }
    let expected = matrices_m(&value);
    assert_eq!(doc.transforms.len(), expected.len());
    assert_eq!(doc.source_unit, "mm");
    for (entry, (child, parent, m)) in doc.transforms.iter().zip(&expected) {
        assert_eq!((&entry.parent_frame, &entry.child_frame), (parent, child));
        assert_eq!(entry.name, format!("{parent}_from_{child}"));
        assert!(entry.rotation.w >= 0.0);
        assert_close(m, &entry.pose().unwrap().to_homogeneous(), &entry.name);
    }
}

#[test]
fn json_parses_back_to_the_same_transforms() {
    let value = result_json("m", &sample());
    let text = render(&parse(&value), Format::Json).unwrap();
    let doc: Document = serde_json::from_str(&text).unwrap();
    let expected = matrices_m(&value);
    for (entry, (child, parent, m)) in doc.transforms.iter().zip(&expected) {
        assert_eq!(entry.name, format!("{parent}_from_{child}"));
        assert_eq!(entry.unit, "m");
        assert_close(m, &entry.pose().unwrap().to_homogeneous(), &entry.name);
        let rows = entry.matrix.unwrap();
        assert_close(m, &Matrix4::from_fn(|i, j| rows[i][j]), &entry.name);
    }
    // Exported again from its own output: the same document.
    let again: Document =
        serde_json::from_str(&render(&parse(&value), Format::Json).unwrap()).unwrap();
    assert_eq!(doc, again);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Random rotations (some at or within 1e-7 of pitch ±π/2) and translations up to 3 m,
    /// written in mm: URDF and YAML both give the matrices back to 1e-9 relative.
    #[test]
    fn random_transforms_survive_urdf_and_yaml(
        q in prop::array::uniform4(-1.0..1.0f64),
        xyz in prop::array::uniform3(-3.0..3.0f64),
        lock in 0..3u8,
        tiny in -1e-7..1e-7f64,
        roll in -3.0..3.0f64,
        yaw in -3.0..3.0f64,
    ) {
        let rotation = match lock {
            0 => {
                let q = armcal_geometry::Vector3::new(q[1], q[2], q[3]);
                prop_assume!(q.norm() > 1e-3);
                UnitQuaternion::from_scaled_axis(q * 3.0)
            }
            1 => UnitQuaternion::from_euler_angles(roll, FRAC_PI_2 + tiny, yaw),
            _ => UnitQuaternion::from_euler_angles(roll, -FRAC_PI_2 + tiny, yaw),
        };
        let t = Iso3::from_parts(Translation3::new(xyz[0], xyz[1], xyz[2]), rotation);
        let value = result_json("mm", &[("camera", "tool0", t)]);
        check_urdf(&value);
        let yaml = render(&parse(&value), Format::Yaml).unwrap();
        let doc: Document = serde_yaml_ng::from_str(&yaml).unwrap();
        let (_, _, m) = &matrices_m(&value)[0];
        assert_close(m, &doc.transforms[0].pose().unwrap().to_homogeneous(), "yaml");
    }
}

#[test]
fn standard_deviations_are_carried_in_rad_and_m() {
    let mut value = result_json("mm", &sample());
    value["standard_deviations"] = json!({
        "active.base": { "rot_deg": [0.01, 0.02, 0.03], "pos_mm": [0.1, 0.2, 0.3] },
        "camera": { "rot_deg": [0.001, 0.002, null], "pos_mm": [0.04, 0.05, null] },
    });
    let result = parse(&value);
    let s = result.transforms[0].sigma.unwrap();
    assert!((s.rotation_rad[1].unwrap() - 0.02f64.to_radians()).abs() < 1e-18);
    assert!((s.translation_m[2].unwrap() - 3e-4).abs() < 1e-18);
    assert_eq!(result.transforms[1].sigma.unwrap().rotation_rad[2], None);
    assert_eq!(result.transforms[2].sigma, None);

    let yaml = render(&result, Format::Yaml).unwrap();
    let doc: Document = serde_yaml_ng::from_str(&yaml).unwrap();
    assert_eq!(doc.transforms[0].sigma, Some(s));
    assert_eq!(doc.transforms[1].sigma, result.transforms[1].sigma);
    assert!(
        yaml.contains("rotation_rad") && yaml.contains("translation_m"),
        "{yaml}"
    );
    let doc: Document = serde_json::from_str(&render(&result, Format::Json).unwrap()).unwrap();
    assert_eq!(doc.transforms[0].sigma, Some(s));

    let urdf = render(&result, Format::Urdf).unwrap();
    assert!(
        urdf.contains("translation [1.000e-4, 2.000e-4, 3.000e-4] m"),
        "{urdf}"
    );
    assert!(urdf.contains("not estimated"), "{urdf}");
    urdf_rs::read_from_string(&urdf).unwrap();

    // `armcal handeye --method lm` keeps them under `lm`.
    let mut handeye = result_json("mm", &sample()[1..2]);
    handeye["lm"] = json!({ "standard_deviations": {
        "camera": { "rot_deg": [1.0, 1.0, 1.0], "pos_mm": [1.0, 2.0, 3.0] } } });
    let s = parse(&handeye).transforms[0].sigma.unwrap();
    assert_eq!(s.translation_m, [Some(1e-3), Some(2e-3), Some(3e-3)]);
}

#[test]
fn what_is_not_exported_is_said() {
    let mut value = result_json("mm", &sample());
    value["kinematics"] =
        json!({ "active": { "links": [], "sigma": [] }, "passive": { "links": [], "sigma": [] } });
    value["comparison"] = json!([{ "solver": "zhu2019" }, { "solver": "lm (from zhu2019)" }]);
    let result = parse(&value);
    assert_eq!(result.notes.len(), 2, "{:?}", result.notes);
    assert!(
        result.notes[0].contains("zhu2019, lm (from zhu2019)"),
        "{:?}",
        result.notes
    );
    assert!(
        result.notes[1].contains("active, passive"),
        "{:?}",
        result.notes
    );
    let urdf = render(&result, Format::Urdf).unwrap();
    assert_eq!(urdf.matches("<!-- not exported:").count(), 2, "{urdf}");
    urdf_rs::read_from_string(&urdf).unwrap();
    let doc: Document = serde_yaml_ng::from_str(&render(&result, Format::Yaml).unwrap()).unwrap();
    assert_eq!(doc.notes, result.notes);
}

/// XML-special characters in frame names, and `--` in a file name (not allowed in a comment).
#[test]
fn names_are_escaped() {
    let t = Iso3::identity();
    let value = result_json("m", &[("cam<1>&\"x\"", "tool--0", t)]);
    let result = armcal_export::from_json("a--b.json", &value).unwrap();
    let urdf = render(&result, Format::Urdf).unwrap();
    let robot = urdf_rs::read_from_string(&urdf).unwrap_or_else(|e| panic!("{e}\n{urdf}"));
    assert_eq!(robot.joints[0].child.link, "cam<1>&\"x\"");
    assert_eq!(robot.joints[0].parent.link, "tool--0");
}

fn error(value: &Value) -> String {
    match armcal_export::from_json("bad.json", value) {
        Ok(r) => panic!("accepted: {r:?}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_input_names_the_file_and_the_key() {
    let good = result_json("mm", &sample());
    let expect = |value: Value, key: &str| {
        let e = error(&value);
        assert!(
            e.starts_with("bad.json: ") && e.contains(&format!("`{key}`")),
            "{key}: {e}"
        );
        e
    };
    let mut v = good.clone();
    v.as_object_mut().unwrap().remove("transforms");
    assert!(expect(v, "transforms").contains("missing"));
    let mut v = good.clone();
    v.as_object_mut().unwrap().remove("units");
    expect(v, "units.length");
    let mut v = good.clone();
    v["units"]["length"] = json!("inch");
    assert!(expect(v, "units.length").contains("unknown length unit `inch`"));
    let mut v = good.clone();
    v["transforms"] = json!({});
    expect(v, "transforms");
    let mut v = good.clone();
    v["transforms"] = json!([1, 2]);
    expect(v, "transforms");
    let mut v = good.clone();
    v["transforms"]["camera"]["matrix"][0][1] = json!(0.3);
    assert!(expect(v, "transforms.camera.matrix").contains("not a rigid transform"));
    let mut v = good.clone();
    v["transforms"]["camera"]["matrix"][3] = json!([0, 0, 1, 1]);
    assert!(expect(v, "transforms.camera.matrix").contains("last row"));
    let mut v = good.clone();
    // A mirror: orthonormal, determinant −1.
    v["transforms"]["camera"]["matrix"] =
        json!([[-1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]);
    expect(v, "transforms.camera.matrix");
    let mut v = good.clone();
    v["transforms"]["camera"]["matrix"] = json!([[1, 0, 0], [0, 1, 0], [0, 0, 1]]);
    assert!(expect(v, "transforms.camera.matrix").contains("4×4"));
    let mut v = good.clone();
    v["transforms"]["camera"]["matrix"][1][1] = json!("one");
    expect(v, "transforms.camera.matrix");
    let mut v = good.clone();
    v["transforms"]["camera"]
        .as_object_mut()
        .unwrap()
        .remove("parent");
    expect(v, "transforms.camera.parent");
    let mut v = good.clone();
    v["standard_deviations"] = json!({ "camera": { "rot_deg": [1, 2], "pos_mm": [1, 2, 3] } });
    expect(v, "standard_deviations.camera.rot_deg");
    let mut v = good.clone();
    v["standard_deviations"] = json!({ "camera": { "rot_deg": [1, 2, -3], "pos_mm": [1, 2, 3] } });
    expect(v, "standard_deviations.camera.rot_deg");
    expect(json!([1, 2, 3]), "(top level)");

    let e = armcal_export::parse("x.json", "transforms: {}").unwrap_err();
    assert!(matches!(e, ExportError::NotJson { .. }));
    assert!(e.to_string().starts_with("x.json: not JSON"), "{e}");
    let missing = std::path::Path::new("/nonexistent/result.json");
    let e = armcal_export::read(missing).unwrap_err().to_string();
    assert!(e.starts_with("/nonexistent/result.json: "), "{e}");
}

#[test]
fn a_file_is_read_and_named() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.json");
    std::fs::write(
        &path,
        serde_json::to_string(&result_json("mm", &sample())).unwrap(),
    )
    .unwrap();
    let result = armcal_export::read(&path).unwrap();
    assert_eq!(result.file, path.display().to_string());
    let doc: Document = serde_yaml_ng::from_str(&render(&result, Format::Yaml).unwrap()).unwrap();
    assert_eq!(doc.source, path.display().to_string());
    assert_eq!(doc.solver.as_deref(), Some("lm"));
    assert_eq!(doc.status.as_deref(), Some("converged"));
}
