//! `armcal observe`, `armcal design` and `armcal study --design`: the files and messages users
//! rely on.

use std::process::Output;

mod common;
use common::{armcal, reference, stderr, stdout};

fn text(o: &Output) -> (String, String) {
    (stdout(o), stderr(o))
}

#[test]
fn design_writes_poses_that_observe_and_calibrate_read() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("design.csv");
    let json = dir.path().join("design.json");
    let o = armcal(&[
        "design",
        &reference(),
        "--candidates",
        "60",
        "--select",
        "7",
        "--criterion",
        "c:active.base.translation",
        "--out",
        csv.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    for expected in [
        "60 candidates",
        "design by c:active.base.translation",
        "relaxation (eq. 15 depths): bound",
        "designed         random",
        "σ active.base.translation (mm)",
        "O1",
        "O5",
        "wrote",
    ] {
        assert!(out.contains(expected), "missing `{expected}` in:\n{out}");
    }
    // One row per stop, in the measurement CSV's layout: 7 lines × 4 depths.
    let data = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = data.lines().collect();
    assert!(
        lines[0].starts_with("constraint,active.q1,"),
        "{}",
        lines[0]
    );
    assert_eq!(lines.len(), 1 + 28);
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(j["candidates"], 60);
    assert!(j["chosen_observability"]["indices"]["o1"].as_f64().unwrap() > 0.0);
    assert!(j["design"]["relaxation"]["bound"].as_f64().is_some());

    // The design, read back as logged data: its analysis, and a calibration from it.
    let o = armcal(&["observe", &reference(), "--data", csv.to_str().unwrap()]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        out.contains("56 residual rows, 10 free coordinates"),
        "{out}"
    );
    assert!(out.contains("unobservable directions: none"), "{out}");
    let o = armcal(&["calibrate", &reference(), "--data", csv.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o).1);

    // Two of its lines leave the base-base rotation free: named, not guessed.
    let two: Vec<&str> = std::iter::once(lines[0])
        .chain(
            lines[1..]
                .iter()
                .copied()
                .filter(|l| l.starts_with("1,") || l.starts_with("2,")),
        )
        .collect();
    let two_csv = dir.path().join("two.csv");
    std::fs::write(&two_csv, two.join("\n") + "\n").unwrap();
    let o = armcal(&[
        "observe",
        &reference(),
        "--data",
        two_csv.to_str().unwrap(),
        "--json",
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    let named: Vec<String> = j["unobservable"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|d| d["coordinates"].as_array().unwrap().iter())
        .map(|c| c[0].as_str().unwrap().to_string())
        .collect();
    assert!(
        named.iter().any(|n| n.starts_with("active.base.rot_")),
        "{named:?}"
    );
    assert!(j["criteria"]["log_det"].is_null());
}

#[test]
fn observe_analyses_the_simulated_poses_without_data() {
    let o = armcal(&["observe", &reference()]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    for expected in [
        "56 residual rows",
        "indices  O1 ",
        "criteria D (log det M)",
        "active.base.translation",
        "camera.pos_y",
        "unobservable directions: none",
    ] {
        assert!(out.contains(expected), "missing `{expected}` in:\n{out}");
    }
}

#[test]
fn bad_design_flags_say_what_was_expected() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("d.csv");
    let csv = csv.to_str().unwrap();
    for (args, expected) in [
        (
            vec!["--criterion", "F"],
            "expected D, A, E or c:<frame>.translation",
        ),
        (
            vec!["--criterion", "c:passive.base.translation"],
            "the estimated frames are active.base, camera",
        ),
        (vec!["--select", "0", "--candidates", "20"], "--select 0"),
        (
            vec!["--select", "21", "--candidates", "20"],
            "has 20 candidate lines",
        ),
        (vec!["--candidates", "0"], "--candidates must be at least 1"),
    ] {
        let scenario = reference();
        let mut all = vec!["design", scenario.as_str(), "--out", csv];
        all.extend(args.iter().copied());
        let o = armcal(&all);
        let (_, err) = text(&o);
        assert!(!o.status.success(), "{args:?}");
        assert!(err.contains(expected), "{args:?}: {err}");
    }
    // Design flags belong to --design.
    let o = armcal(&[
        "study",
        &reference(),
        "--trials",
        "2",
        "--candidates",
        "9",
        "--out",
        csv,
    ]);
    assert!(!o.status.success());
    assert!(text(&o).1.contains("--design"), "{}", text(&o).1);
}

#[test]
fn a_study_replays_a_design_and_records_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("study");
    let o = armcal(&[
        "study",
        &reference(),
        "--trials",
        "3",
        "--solvers",
        "lm",
        "--design",
        "D",
        "--candidates",
        "40",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o).1);
    let study: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("study.json")).unwrap()).unwrap();
    assert_eq!(study["spec"]["design"]["poses"], "D");
    assert_eq!(study["spec"]["design"]["candidates"], 40);
    assert_eq!(study["spec"]["design"]["choose_stops"], true);
    let results = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert!(results.contains(",crlb,bound,active.base.pos_mm,"));
    // One design in every trial: the same bound, but for the re-aligned stops' noise.
    let bounds: Vec<f64> = results
        .lines()
        .filter(|l| l.contains(",crlb,bound,active.base.pos_mm,"))
        .map(|l| l.rsplit(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(bounds.len(), 3);
    assert!(
        bounds.iter().all(|b| (b / bounds[0] - 1.0).abs() < 0.01),
        "{bounds:?}"
    );
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        report.contains("designed by D from 40 candidates"),
        "{report}"
    );
}
