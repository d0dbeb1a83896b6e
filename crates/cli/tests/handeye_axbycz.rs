//! `armcal handeye --problem axbycz` end to end: the real dual-arm ABB cell vendored under
//! `tests/data/real/raghavvs-dualarm-abb/` (as the pose-triple CSV made from the published
//! files, see its README), exact synthetic triples, and bad input.

use std::path::Path;

use armcal_geometry::{Iso3, Vector6, se3};
use serde_json::Value;

mod common;
use common::{armcal, stderr, stdout, write_triples};

fn abb_csv() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/real/raghavvs-dualarm-abb/abb_triples.csv")
        .display()
        .to_string()
}

fn matrix(j: &Value, frame: &str) -> (nalgebra::Matrix4<f64>, String) {
    let t = &j["transforms"][frame];
    let m = nalgebra::Matrix4::from_fn(|i, k| t["matrix"][i][k].as_f64().unwrap());
    (m, t["parent"].as_str().unwrap().to_string())
}

fn run_json(args: &[&str]) -> Value {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.json");
    let mut all = args.to_vec();
    all.extend(["--json", out.to_str().unwrap()]);
    let o = armcal(&all);
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap()
}

/// The JSON of both methods on the ABB cell: the three transforms under the names of
/// `docs/cli.md` (X = `camera` in `active.flange`, Y = `passive.base` in `active.base`, Z =
/// `target` in `passive.flange`), each the library's estimate on the same file to 1e-6 mm
/// (the command is a shell over `armcal_axbycz::triples::calibrate`), the misfit below the
/// closed-form start's, and the status the library's: `lm` inconsistent (the noise it
/// estimates is beyond any cell), `wu2016` not converged (the misfit is far above its stated noise; `tests/real_data.rs`).
#[test]
fn abb_cell_end_to_end() {
    let stops = armcal_scenario::read_pose_triples(Path::new(&abb_csv())).unwrap();
    let a: Vec<Iso3> = stops.iter().map(|s| s.active).collect();
    let b: Vec<Iso3> = stops.iter().map(|s| s.camera).collect();
    let c: Vec<Iso3> = stops.iter().map(|s| s.passive).collect();
    for (flag, method) in [
        ("wu2016", armcal_axbycz::triples::Method::Wu2016),
        ("lm", armcal_axbycz::triples::Method::Lm),
    ] {
        let j = run_json(&[
            "handeye",
            &abb_csv(),
            "--problem",
            "axbycz",
            "--method",
            flag,
        ]);
        let settings = armcal_axbycz::triples::Settings {
            method,
            ..Default::default()
        };
        let lib = armcal_axbycz::triples::calibrate(&a, &b, &c, &settings).unwrap();
        assert_eq!(j["solver"], flag);
        assert_eq!(j["problem"], "axbycz");
        assert_eq!(j["poses"], 131);
        assert_eq!(j["units"]["length"], "mm");
        assert_eq!(
            j["status"],
            serde_json::to_value(lib.status()).unwrap(),
            "{flag}"
        );
        assert_eq!(
            j["converged"],
            lib.status() == armcal_problem::Status::Converged
        );
        for (frame, parent, t) in [
            ("camera", "active.flange", lib.estimate.x),
            ("passive.base", "active.base", lib.estimate.y),
            ("target", "passive.flange", lib.estimate.z),
        ] {
            let (m, p) = matrix(&j, frame);
            assert_eq!(p, parent, "{flag}: {frame}");
            let mut expected = t.to_homogeneous();
            expected.fixed_view_mut::<3, 1>(0, 3).scale_mut(1e3);
            assert!(
                (m - expected).abs().max() < 1e-6,
                "{flag}: {frame}\n{m}\n{expected}"
            );
        }
        let (rot, pos) = (
            j["misfit"]["rot_deg_rms"].as_f64().unwrap(),
            j["misfit"]["pos_mm_rms"].as_f64().unwrap(),
        );
        assert!(
            (rot - lib.misfit.rot_deg_rms).abs() < 1e-9
                && (pos - lib.misfit.pos_mm_rms).abs() < 1e-9
        );
        let start = &j["misfit"]["start"];
        assert!(pos < start["pos_mm_rms"].as_f64().unwrap(), "{flag}: {j:#}");
        // Neither converges: wu2016 hits its iteration limit, lm needs an implausible noise.
        assert_eq!(
            j["converged"].as_bool(),
            Some(false),
            "{flag}: {}",
            j["verdict"]["summary"]
        );
        assert_eq!(j["hint"].is_null(), flag == "lm");
        assert_eq!(j["least_squares"]["noise"]["estimated"], flag == "lm");
        assert!(j["least_squares"]["standard_deviations"]["passive.base"]["pos_mm"].is_array());
        assert!(
            j["misfit"]["methods"]["wu2016"].is_object()
                && j["misfit"]["methods"]["lm"].is_object()
        );
    }
}

/// Exact triples written as CSV (12 µm rounding of the 12 decimals aside) give the truth and
/// `converged`, by both methods; the text output names the three transforms.
#[test]
fn exact_triples_give_the_truth() {
    let pose = |k: f64| {
        se3::exp(&Vector6::new(
            0.3 * k.sin(),
            0.7 * k.cos(),
            1.1 * k,
            0.2,
            -0.1 * k,
            0.4,
        ))
    };
    let (x, y, z) = (pose(0.3), pose(1.7), pose(-0.9));
    let a: Vec<Iso3> = (0..15).map(|i| pose(2.1 + i as f64)).collect();
    let c: Vec<Iso3> = (0..15).map(|i| pose(-0.4 - 0.7 * i as f64)).collect();
    let b: Vec<Iso3> = a
        .iter()
        .zip(&c)
        .map(|(a, c)| (a * x).inverse() * y * c * z)
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("exact.csv");
    write_triples(&path, &a, &b, &c);
    let path = path.display().to_string();
    for method in ["wu2016", "lm"] {
        let j = run_json(&["handeye", &path, "--problem", "axbycz", "--method", method]);
        assert_eq!(j["status"], "converged", "{method}: {j:#}");
        assert_eq!(j["converged"], true);
        for (frame, t) in [("camera", x), ("passive.base", y), ("target", z)] {
            let (m, _) = matrix(&j, frame);
            let mut expected = t.to_homogeneous();
            expected.fixed_view_mut::<3, 1>(0, 3).scale_mut(1e3);
            assert!(
                (m - expected).abs().max() < 1e-6,
                "{method}: {frame}\n{m}\n{expected}"
            );
        }
        assert!(j["misfit"]["pos_mm_rms"].as_f64().unwrap() < 1e-6);
    }
    let o = armcal(&["handeye", &path, "--problem", "axbycz"]);
    let text = stdout(&o);
    assert!(o.status.success(), "{}", stderr(&o));
    for line in [
        "verdict (wu2016): trustworthy",
        "active.flange_from_camera: xyz = ",
        "active.base_from_passive.base: xyz = ",
        "passive.flange_from_target: xyz = ",
        "loop misfit ‖A·X·B − Y·C·Z‖ (RMS): ",
    ] {
        assert!(text.contains(line), "{line}\n{text}");
    }
}

/// Bad input: a cell, a quaternion, a missing column name the file, the line and the column; a
/// method or flag of another problem is refused.
#[test]
fn bad_triple_files_and_flags() {
    let good = std::fs::read_to_string(abb_csv()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, text: String| {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        path.display().to_string()
    };
    let header: Vec<&str> = good.lines().next().unwrap().split(',').collect();
    let column = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    let mut cells: Vec<String> = lines[4].split(',').map(String::from).collect();
    cells[column("c.y")] = "abc".into();
    lines[4] = cells.join(",");
    let path = write("cell.csv", lines.join("\n"));
    let o = armcal(&["handeye", &path, "--problem", "axbycz"]);
    let err = stderr(&o);
    assert!(
        !o.status.success() && err.contains(&format!("{path}:5")) && err.contains("c.y"),
        "{err}"
    );

    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    let mut cells: Vec<String> = lines[2].split(',').map(String::from).collect();
    cells[column("a.qw")] = "0.2".into();
    lines[2] = cells.join(",");
    let path = write("quat.csv", lines.join("\n"));
    let o = armcal(&["handeye", &path, "--problem", "axbycz"]);
    let err = stderr(&o);
    assert!(
        !o.status.success()
            && err.contains(":3")
            && err.contains("a.qw")
            && err.contains("unit quaternion"),
        "{err}"
    );

    let pairs = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios/data/moveit_eye_to_hand.csv")
        .display()
        .to_string();
    let o = armcal(&["handeye", &pairs, "--problem", "axbycz"]);
    let err = stderr(&o);
    assert!(
        !o.status.success() && err.contains("missing columns `a.x`"),
        "{err}"
    );

    let abb = abb_csv();
    for (args, message) in [
        (vec!["--method", "park"], "not a method of --problem axbycz"),
        (vec!["--eye-to-hand"], "--eye-to-hand does not apply"),
        (vec!["--loss", "cauchy"], "--loss applies to"),
    ] {
        let mut all = vec!["handeye", abb.as_str(), "--problem", "axbycz"];
        all.extend(args);
        let o = armcal(&all);
        assert!(
            !o.status.success() && stderr(&o).contains(message),
            "{}",
            stderr(&o)
        );
    }
    let o = armcal(&["handeye", &pairs, "--problem", "axxb", "--method", "wu2016"]);
    assert!(
        !o.status.success()
            && stderr(&o).contains("--method wu2016 is a method of --problem axbycz")
    );
}

/// `--help` names the triple CSV's columns as the reader takes them (`a.*`, `b.*`, `c.*`).
#[test]
fn help_names_the_triple_columns() {
    let o = armcal(&["handeye", "--help"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let help = stdout(&o);
    let header = armcal_scenario::triple_columns();
    for prefix in ["a.", "b.", "c."] {
        assert!(header.iter().any(|c| c.starts_with(prefix)), "{header:?}");
        assert!(
            help.contains(&format!("{prefix}*")),
            "{prefix}* missing from: {help}"
        );
    }
    assert!(!help.contains("active.*"), "{help}");
}
