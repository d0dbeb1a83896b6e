//! The convergence basin of the reference scenario: a run that says `converged` is correct
//! (within the stated multiple of the Cramér–Rao bound of the truth), whatever the start; the
//! reversed-camera mirror solution is caught; the outputs are complete and do not depend on
//! the thread count.

use armcal_study::{BasinRow, BasinRun, BasinSpec, DEFAULT_TOLERANCE_SIGMA};

mod common;
use common::{on_threads, reference};

fn spec(trials: usize, seed: u64, rotations: &[f64], translations: &[f64]) -> BasinSpec {
    BasinSpec {
        frame: "active.base".into(),
        rotations_deg: rotations.to_vec(),
        translations_mm: translations.to_vec(),
        trials,
        seed,
        solvers: vec![
            "zhu2019".into(),
            "lm".into(),
            "lm init=zhu2019".into(),
            "lm init=posegraph".into(),
        ],
        tolerance_sigma: DEFAULT_TOLERANCE_SIGMA,
    }
}

fn run_on(threads: usize, spec: &BasinSpec) -> BasinRun {
    let scenario = reference();
    let registry = armcal::default_registry().unwrap();
    on_threads(threads, || {
        armcal_study::basin(&scenario, &registry, spec, "test", &|_| {})
    })
    .unwrap()
}

fn rows<'a>(run: &'a BasinRun, solver: &'a str) -> impl Iterator<Item = &'a BasinRow> {
    run.rows.iter().filter(move |r| r.solver == solver)
}

/// Converged means correct, over the whole grid of the documented study (a subset of its
/// trials): starts 5°–90° and 50–1000 mm from the truth.
#[test]
fn every_converged_run_is_within_tolerance_of_the_truth() {
    let spec = spec(12, 2019, &[5.0, 30.0, 90.0], &[50.0, 500.0, 1000.0]);
    let run = run_on(2, &spec);
    assert_eq!(run.rows.len(), 12 * 9 * 4);
    let false_convergences: Vec<&BasinRow> =
        run.rows.iter().filter(|r| r.false_convergence()).collect();
    assert!(
        false_convergences.is_empty(),
        "converged but wrong: {false_convergences:#?}"
    );
    // The study is not empty of outcomes either way: near the truth lm always succeeds, and
    // far from it some runs fail (and say so).
    assert!(
        rows(&run, "lm")
            .filter(|r| r.rotation_deg == 5.0 && r.translation_mm == 50.0)
            .all(BasinRow::succeeded)
    );
    let failed = run.rows.iter().filter(|r| !r.succeeded()).count();
    assert!(
        failed > 0,
        "no run failed: the grid is too easy to test anything"
    );
}

/// Trial 84 of the documented study (seed 2103), the base started 90° and 500 mm from the
/// truth: `lm` fits the lines with the camera turned half a turn — a χ² as good as the
/// truth's, reported `converged` and `trustworthy` before the optical-axis constraint judged
/// the mirror implausible. Seeded by zhu2019, `lm` tries the given start too when the seed
/// leads nowhere, and finds the truth.
#[test]
fn a_reversed_camera_is_reported_inconsistent_not_converged() {
    let mut spec = spec(1, 2103, &[90.0], &[500.0]);
    spec.solvers = vec!["lm".into(), "lm init=zhu2019".into()];
    let run = run_on(1, &spec);
    let row = &run.rows[0];
    assert_eq!(row.worst_quantity, "camera.axis_deg", "{row:?}");
    assert!(row.worst_sigma > 1e4, "{row:?}");
    assert_eq!(row.status, "inconsistent", "{row:?}");
    assert_eq!(row.verdict, "inconsistent_data", "{row:?}");
    assert!(run.rows[1].succeeded(), "{:?}", run.rows[1]);
}

/// Both ways the optical axis rules a mirror out: the camera turned half a turn about its x
/// axis (every stop behind it), and turned and slid along the line past the points (in
/// front again, but its axis reversed against the nominal mounting).
#[test]
fn a_mirrored_camera_is_implausible_either_way() {
    let mut scenario = reference();
    assert!(scenario.reseed(2103));
    let simulated = armcal_pipeline::simulate(&scenario).unwrap();
    let problem = &scenario.problem;
    let data = &simulated.measurements.dataset;
    let truth = &simulated.truth;
    assert!(problem.implausible(data, truth).is_empty());

    let camera = problem.system.unknown_named("camera").unwrap().id.0;
    let half_turn = armcal_geometry::Iso3::rotation(nalgebra::Vector3::x() * std::f64::consts::PI);
    let mut behind = truth.clone();
    behind.unknowns[camera] *= half_turn;
    let reasons = problem.implausible(data, &behind);
    assert_eq!(reasons.len(), 1, "{reasons:?}");
    assert!(
        reasons[0].contains("behind the camera at 28 of 28 stops"),
        "{reasons:?}"
    );

    // 5 m along the true axis, beyond every stop, then the half turn: the stops are in front.
    let mut slid = truth.clone();
    slid.unknowns[camera] =
        truth.unknowns[camera] * armcal_geometry::Iso3::translation(0.0, 0.0, 5.0) * half_turn;
    let reasons = problem.implausible(data, &slid);
    assert_eq!(reasons.len(), 1, "{reasons:?}");
    assert!(
        reasons[0].contains("optical axis points")
            && reasons[0].contains("away from the nominal one"),
        "{reasons:?}"
    );
}

#[test]
fn outputs_are_complete_and_independent_of_the_thread_count() {
    let spec = spec(3, 7, &[5.0, 60.0], &[50.0, 1000.0]);
    let one = run_on(1, &spec);
    let two = run_on(2, &spec);
    assert_eq!(one.rows, two.rows);
    let dir = tempfile::tempdir().unwrap();
    armcal_study::write_basin(dir.path(), &two).unwrap();
    let csv = std::fs::read_to_string(dir.path().join("basin.csv")).unwrap();
    assert_eq!(
        csv.lines().next().unwrap(),
        armcal_study::BASIN_COLUMNS.join(",")
    );
    assert_eq!(csv.lines().count(), 1 + 3 * 4 * 4);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("basin.json")).unwrap())
            .unwrap();
    let cells = summary["solvers"]["lm"]["grid"].as_array().unwrap();
    assert_eq!(cells.len(), 4);
    assert_eq!(cells[0]["runs"], 3);
    let md = std::fs::read_to_string(dir.path().join("basin.md")).unwrap();
    assert!(
        md.contains("## lm init=zhu2019") && md.contains("| 60° |"),
        "{md}"
    );
    for i in 1..=4 {
        let svg = std::fs::read_to_string(dir.path().join(format!("basin_{i}.svg"))).unwrap();
        roxmltree::Document::parse(&svg).unwrap();
    }
}

#[test]
fn bad_settings_name_the_flag() {
    let scenario = reference();
    let registry = armcal::default_registry().unwrap();
    let run = |spec: &BasinSpec| {
        armcal_study::basin(&scenario, &registry, spec, "test", &|_| {})
            .unwrap_err()
            .to_string()
    };
    let mut s = spec(1, 1, &[5.0], &[50.0]);
    s.frame = "nowhere".into();
    assert!(run(&s).contains("--frame `nowhere`"), "{}", run(&s));
    let mut s = spec(1, 1, &[200.0], &[50.0]);
    assert!(run(&s).contains("--rotation"), "{}", run(&s));
    s = spec(1, 1, &[5.0], &[50.0]);
    s.solvers = vec!["lm init".into()];
    assert!(run(&s).contains("key=value"), "{}", run(&s));
    s.solvers = vec!["lm no_such_setting=1".into()];
    assert!(
        run(&s).contains("--solvers `lm no_such_setting=1`"),
        "{}",
        run(&s)
    );
}
