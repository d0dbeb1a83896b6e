//! `armcal handeye` on hard and bad pose pairs (issue 11, items 4, 5 and 6): a hand-eye rotation
//! near 180°, an estimate whose loop misfit is far above what the data allow, swapped pose
//! pairs (outliers), translations of absurd size, quaternions off unit norm, NaN, and motions
//! about one axis. The pose pairs are
//! generated here with seeded noise (`armcal_handeye::testing`).

mod common;

use std::path::Path;

use armcal_geometry::Iso3;
use armcal_handeye::testing::{Sigma, noisy, random_scene, random_scene_rolled, swap_pairs};
use common::{armcal, stderr, stdout, write_pairs};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use serde_json::Value;

/// Replaces the cell of `column` on the 1-based `line` of a CSV file.
fn set_cell(path: &Path, line: usize, column: &str, f: impl Fn(&str) -> String) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let k = lines[0].split(',').position(|c| c == column).unwrap();
    let mut cells: Vec<String> = lines[line - 1].split(',').map(String::from).collect();
    cells[k] = f(&cells[k]);
    lines[line - 1] = cells.join(",");
    std::fs::write(path, lines.join("\n") + "\n").unwrap();
}

fn one_degree_one_mm() -> Sigma {
    Sigma {
        rot: 1f64.to_radians(),
        pos: 1e-3,
    }
}

/// Runs `armcal handeye FILE --problem P --method M --json OUT`: exit status, stdout, stderr,
/// the JSON if written.
fn handeye(csv: &Path, problem: &str, method: &str) -> (bool, String, String, Option<Value>) {
    handeye_with(csv, problem, method, &[])
}

/// [`handeye`] with more flags.
fn handeye_with(
    csv: &Path,
    problem: &str,
    method: &str,
    extra: &[&str],
) -> (bool, String, String, Option<Value>) {
    let out = csv.with_extension(format!("{problem}.{method}.json"));
    let _ = std::fs::remove_file(&out);
    let mut args = vec![
        "handeye",
        csv.to_str().unwrap(),
        "--problem",
        problem,
        "--method",
        method,
        "--json",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = armcal(&args);
    let j = std::fs::read_to_string(&out)
        .ok()
        .map(|t| serde_json::from_str(&t).unwrap());
    (o.status.success(), stdout(&o), stderr(&o), j)
}

/// The camera's rotation (deg) and position (mm) error against the truth.
fn camera_error(j: &Value, x: &Iso3) -> (f64, f64) {
    let m = &j["transforms"]["camera"]["matrix"];
    let at = |i: usize, k: usize| m[i][k].as_f64().unwrap();
    let r = Matrix3::from_fn(at);
    let t = Vector3::new(at(0, 3), at(1, 3), at(2, 3));
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    (
        (q.inverse() * x.rotation).angle().to_degrees(),
        (t - x.translation.vector * 1e3).norm(),
    )
}

/// The failure of issue 11: with the hand-eye rotation near 180° (here 178.9°) consecutive-
/// motion Tsai returned X 170° from the truth with exit 0 (the peers' set: 114° / 524 mm,
/// loop misfit 105°). Every AX = XB method now recovers it and the misfit test passes.
#[test]
fn a_hand_eye_rotation_near_180_degrees_gives_a_consistent_estimate() {
    let dir = tempfile::tempdir().unwrap();
    let (robot, camera, x, _) = random_scene_rolled(28, 964, std::f64::consts::PI);
    assert!(x.rotation.angle().to_degrees() > 178.0);
    let (r, c) = noisy(
        &robot,
        &camera,
        964,
        one_degree_one_mm(),
        one_degree_one_mm(),
    );
    let csv = dir.path().join("half_turn.csv");
    write_pairs(&csv, &r, &c);
    for method in ["tsai", "park", "daniilidis", "lm"] {
        let (ok, out, err, j) = handeye(&csv, "axxb", method);
        assert!(ok, "{method}: {err}");
        let j = j.unwrap();
        assert_eq!(j["status"], "converged", "{method}: {out}");
        assert_eq!(j["converged"], true, "{method}");
        assert_eq!(j["misfit"]["consistent"], true, "{method}");
        assert!(j["hint"].is_null(), "{method}");
        assert!(out.contains("misfit test: consistent"), "{method}: {out}");
        // The verdict comes first, in the text and the JSON.
        assert!(
            out.starts_with(&format!("verdict ({method}): trustworthy: loop misfit")),
            "{method}: {out}"
        );
        let first = j.as_object().unwrap().keys().next().unwrap().clone();
        assert_eq!(first, "verdict", "{method}");
        assert_eq!(j["verdict"]["kind"], "trustworthy", "{method}");
        let (rot, pos) = camera_error(&j, &x);
        assert!(rot < 2.5 && pos < 20.0, "{method}: {rot}°, {pos} mm");
    }
}

/// LI's translations are biased with noise (30–100 mm at 1°/1 mm where the data support
/// 4 mm): its loop misfit is about 10× the lowest, and `armcal handeye` says so, in the text,
/// on stderr and in the JSON, with the methods that fit.
#[test]
fn a_misfit_far_above_what_the_data_allow_is_inconsistent_with_a_hint() {
    let dir = tempfile::tempdir().unwrap();
    let (robot, camera, _, _) = random_scene(28, 21);
    let (r, c) = noisy(
        &robot,
        &camera,
        21,
        one_degree_one_mm(),
        one_degree_one_mm(),
    );
    let csv = dir.path().join("noisy.csv");
    write_pairs(&csv, &r, &c);
    let (ok, out, err, j) = handeye(&csv, "axyb", "li");
    assert!(ok, "{err}");
    let j = j.unwrap();
    assert!(
        out.contains("status: INCONSISTENT") && out.contains("more than 2× means that"),
        "{out}"
    );
    assert!(out.contains("hint: use --method lm (loop misfit"), "{out}");
    assert!(err.contains("warning: `li` does not fit the data"), "{err}");
    assert_eq!(j["status"], "inconsistent");
    assert_eq!(j["converged"], false);
    // The data are fine (lm fits them): the estimate falls short, and the verdict says so.
    assert_eq!(j["verdict"]["kind"], "suboptimal");
    assert!(
        out.starts_with("verdict (li): suboptimal estimate: loop misfit")
            && out.lines().next().unwrap().contains("use --method lm"),
        "{out}"
    );
    let misfit = &j["misfit"];
    assert_eq!(misfit["consistent"], false);
    assert_eq!(misfit["factor"], 2.0);
    assert!(misfit["ratio"]["pos"].as_f64().unwrap() > 2.0, "{misfit}");
    for method in ["shah", "li", "lm"] {
        assert!(misfit["methods"][method]["pos_mm_rms"].is_f64(), "{method}");
    }
    assert!(
        j["hint"].as_str().unwrap().starts_with("use --method lm"),
        "{}",
        j["hint"]
    );
    // The methods that fit are consistent on the same file.
    for method in ["shah", "lm"] {
        let (_, _, _, j) = handeye(&csv, "axyb", method);
        assert_eq!(j.unwrap()["status"], "converged", "{method}");
    }
}

/// Swapped pose pairs (issue 11, item 6): 4 of 40 stops logged with each other's camera
/// poses. With `--loss cauchy --loss-scale 5`, `lm` names exactly those four (stops and file
/// lines, in the text and the JSON) and is `converged`; Shah, dragged by them, is
/// `inconsistent` by the outlier test on the other stops, with the hint `--method lm`; without
/// a loss Shah passes the misfit ratio alone.
#[test]
fn swapped_pose_pairs_are_named_by_the_robust_lm_and_condemn_the_closed_forms() {
    let dir = tempfile::tempdir().unwrap();
    let (robot, camera, _, _) = random_scene(40, 500);
    let (r, c) = noisy(&robot, &camera, 0, one_degree_one_mm(), one_degree_one_mm());
    let (swapped, stops) = swap_pairs(&c, 0.1, 0);
    let csv = dir.path().join("swapped.csv");
    write_pairs(&csv, &r, &swapped);
    let robust = ["--loss", "cauchy", "--loss-scale", "5"];
    let (ok, out, err, j) = handeye_with(&csv, "axyb", "lm", &robust);
    assert!(ok, "{err}");
    let j = j.unwrap();
    assert_eq!(j["status"], "converged", "{out}");
    assert!(
        out.starts_with("verdict (lm): trustworthy:")
            && out
                .lines()
                .next()
                .unwrap()
                .contains("4 of 40 stops down-weighted"),
        "{out}"
    );
    let listed: Vec<u64> = j["lm"]["downweighted"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert_eq!(listed, stops.iter().map(|s| *s as u64).collect::<Vec<_>>());
    // The header is line 1: stop i is on line i + 2.
    assert_eq!(j["lm"]["downweighted_lines"][0], stops[0] as u64 + 2);
    assert_eq!(j["lm"]["loss"]["type"], "cauchy");
    assert!(
        out.contains(&format!(
            "down-weighted below ½: stop(s) {} (line {}",
            stops[0],
            stops[0] + 2
        )),
        "{out}"
    );
    let (ok, out, err, j) = handeye_with(&csv, "axyb", "shah", &robust);
    assert!(ok, "{err}");
    let j = j.unwrap();
    assert_eq!(j["status"], "inconsistent", "{out}");
    assert!(
        out.contains("outlier test:") && out.contains("INCONSISTENT"),
        "{out}"
    );
    assert_eq!(j["verdict"]["kind"], "inconsistent_data", "{out}");
    assert!(
        out.starts_with("verdict (shah): inconsistent data: the estimate does not fit the stops the robust maximum likelihood keeps (4 stops"),
        "{out}"
    );
    assert!(err.contains("outliers drag it"), "{err}");
    let test = &j["misfit"]["outliers"]["tests"]["shah"];
    assert!(test["statistic"].as_f64().unwrap() > test["threshold"].as_f64().unwrap());
    assert!(j["hint"].as_str().unwrap().starts_with("use --method lm"));
    let (_, _, _, j) = handeye(&csv, "axyb", "shah");
    let j = j.unwrap();
    assert!(j["misfit"]["outliers"].is_null());
    assert_eq!(j["status"], "converged");
    // A scale that is not positive is refused.
    let (ok, _, err, _) = handeye_with(
        &csv,
        "axyb",
        "lm",
        &["--loss", "huber", "--loss-scale", "0"],
    );
    assert!(!ok && err.contains("--loss-scale"), "{err}");
}

/// A position of 1e300 mm ran through (exit 0, loop misfit `inf mm`): it is an error naming the
/// file, the line, the column and the bound.
#[test]
fn a_translation_of_1e300_is_an_error_naming_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let (robot, camera, _, _) = random_scene(12, 3);
    let csv = dir.path().join("huge.csv");
    write_pairs(&csv, &robot, &camera);
    set_cell(&csv, 4, "robot.y", |_| "1e300".into());
    for (problem, method) in [
        ("axxb", "tsai"),
        ("axxb", "park"),
        ("axyb", "shah"),
        ("axyb", "lm"),
    ] {
        let (ok, _, err, j) = handeye(&csv, problem, method);
        assert!(!ok && j.is_none(), "{method}");
        for needle in [
            "huge.csv:4:",
            "column `robot.y` = 1e300 mm is beyond ±1e12 mm",
            "a wrong unit or a corrupt value",
            "hand-eye translation",
        ] {
            assert!(
                err.contains(needle),
                "{method}: `{needle}` missing from {err}"
            );
        }
    }
    // With --eye-to-hand the robot poses are inverted; the file's value is still named.
    let o = armcal(&[
        "handeye",
        csv.to_str().unwrap(),
        "--problem",
        "axxb",
        "--eye-to-hand",
    ]);
    assert!(!o.status.success() && stderr(&o).contains("`robot.y` = 1e300 mm"));
}

/// Quaternions are normalised within 1e-3 of unit norm (rounding in files written with few
/// digits) and refused beyond, naming the line and the four columns; NaN names its cell.
#[test]
fn quaternions_off_unit_norm_and_nan_are_normalised_or_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (robot, camera, _, _) = random_scene(12, 4);
    let csv = dir.path().join("pairs.csv");
    write_pairs(&csv, &robot, &camera);
    let (_, _, _, reference) = handeye(&csv, "axxb", "park");
    let reference = reference.unwrap();
    // Norm 1.0005: accepted, the same estimate.
    let scaled = dir.path().join("scaled.csv");
    std::fs::copy(&csv, &scaled).unwrap();
    for column in ["camera.qw", "camera.qx", "camera.qy", "camera.qz"] {
        set_cell(&scaled, 5, column, |c| {
            format!("{:.12}", c.parse::<f64>().unwrap() * 1.0005)
        });
    }
    let (ok, _, err, j) = handeye(&scaled, "axxb", "park");
    assert!(ok, "{err}");
    let (a, b) = (
        &j.unwrap()["transforms"]["camera"]["matrix"],
        &reference["transforms"]["camera"]["matrix"],
    );
    for i in 0..3 {
        for k in 0..4 {
            let d = a[i][k].as_f64().unwrap() - b[i][k].as_f64().unwrap();
            assert!(d.abs() < 1e-6, "({i}, {k}): {d}");
        }
    }
    // Norm 1.01: refused.
    for column in ["camera.qw", "camera.qx", "camera.qy", "camera.qz"] {
        set_cell(&scaled, 5, column, |c| {
            format!("{:.12}", c.parse::<f64>().unwrap() * 1.01)
        });
    }
    let (ok, _, err, _) = handeye(&scaled, "axxb", "tsai");
    assert!(!ok);
    for needle in [
        "scaled.csv:5:",
        "camera.qw",
        "camera.qz",
        "unit quaternion",
        "1e-3",
    ] {
        assert!(err.contains(needle), "`{needle}` missing from {err}");
    }
    // NaN: the line and the column.
    let nan = dir.path().join("nan.csv");
    std::fs::copy(&csv, &nan).unwrap();
    set_cell(&nan, 3, "robot.qx", |_| "NaN".into());
    let (ok, _, err, _) = handeye(&nan, "axxb", "daniilidis");
    assert!(
        !ok && err.contains("nan.csv:3") && err.contains("robot.qx"),
        "{err}"
    );
}

/// Motions about one axis: every AX = XB method names the axis (in the gripper frame) and the
/// camera's rotation about it and translation along it.
#[test]
fn motions_about_one_axis_name_the_axis_and_the_camera() {
    let dir = tempfile::tempdir().unwrap();
    let (_, _, x, y) = random_scene(3, 1);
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
    for method in ["tsai", "park", "daniilidis", "lm"] {
        let (ok, _, err, _) = handeye(&csv, "axxb", method);
        assert!(!ok, "{method}");
        for needle in [
            "scara.csv",
            "about one axis, [0.000, 0.000, 1.000]",
            "the rotation about it and the translation along it are not determined",
            "for X (the camera)",
        ] {
            assert!(
                err.contains(needle),
                "{method}: `{needle}` missing from {err}"
            );
        }
    }
}
