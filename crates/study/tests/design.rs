//! Studies of designed pose sets (`--design`) on the reference scenario: designed and random
//! choices from the same 500 candidates compared by Monte Carlo, and the predicted standard
//! deviations against `lm`'s spread.

use std::path::Path;

use armcal_study::{ResultRow, Shard, StudyDesign, StudyRun, StudySpec};

mod common;
use common::{on_threads, reference};

fn study(poses: &str, trials: usize, threads: usize) -> StudyRun {
    let spec = StudySpec {
        trials,
        noise: vec![1.0],
        solvers: vec!["lm".into()],
        seed: 2019,
        shard: Shard::ALL,
        design: Some(StudyDesign {
            poses: poses.into(),
            candidates: 500,
            select: None,
            choose_stops: false,
        }),
    };
    let registry = armcal::default_registry().unwrap();
    on_threads(threads, || {
        armcal_study::run(&reference(), &registry, &spec, "test", &|_| {})
    })
    .unwrap()
}

fn values(rows: &[ResultRow], solver: &str, quantity: &str) -> Vec<f64> {
    rows.iter()
        .filter(|r| r.solver == solver && r.quantity == quantity)
        .map(|r| r.value)
        .collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn spread(v: &[f64]) -> f64 {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
}

#[test]
fn designed_pose_sets_beat_random_ones_by_monte_carlo() {
    const Q: &str = "active.base.pos_mm";
    let random = study("random", 100, 2);
    let (random_error, random_bound) = (
        median(values(&random.rows, "lm", Q)),
        median(values(&random.rows, "crlb", Q)),
    );
    // A random choice in every trial: the bound differs from trial to trial.
    let bounds = values(&random.rows, "crlb", Q);
    assert!(
        bounds
            .iter()
            .any(|b| (b - bounds[0]).abs() > 1e-3 * bounds[0])
    );
    for (poses, limit) in [("D", 0.6), ("c:active.base.translation", 0.5)] {
        let designed = study(poses, 100, 2);
        let error = median(values(&designed.rows, "lm", Q)) / random_error;
        let bound = median(values(&designed.rows, "crlb", Q)) / random_bound;
        eprintln!(
            "{poses}: Monte Carlo median error {:.4} mm (ratio {error:.3}), bound median {:.4} mm (ratio {bound:.3}); random {random_error:.4} / {random_bound:.4} mm",
            error * random_error,
            bound * random_bound
        );
        assert!(error <= limit, "{poses}: Monte Carlo error ratio {error}");
        assert!(bound <= limit, "{poses}: bound ratio {bound}");
        // lm's verdicts: the χ² test may reject a consistent trial now and then, not more.
        let statuses: Vec<&str> = designed
            .rows
            .iter()
            .filter(|r| r.solver == "lm" && r.quantity == Q)
            .map(|r| r.status.as_str())
            .collect();
        let converged = statuses.iter().filter(|s| **s == "converged").count();
        assert!(converged >= 95, "{poses}: {statuses:?}");
    }
}

#[test]
fn the_predicted_standard_deviations_are_lm_s_spread() {
    // The D design's poses, replayed in 100 trials: lm's spread per coordinate against what
    // the analysis predicts for those poses.
    let scenario = reference();
    let run = study("D", 100, 2);
    let truth = &scenario.simulation.as_ref().unwrap().truth;
    let pool = armcal_design::Pool::generate_on(
        &scenario,
        &armcal_design::PoolSpec {
            candidates: 500,
            stops: None,
            seed: 2019,
        },
        truth,
    )
    .unwrap();
    let design = armcal_design::design(
        &pool,
        &armcal_design::DesignSpec {
            criterion: armcal_design::Criterion::D,
            select: None,
            choose_stops: false,
            starts: armcal_design::DEFAULT_STARTS,
            seed: 2019,
        },
    )
    .unwrap();
    let predicted =
        armcal_design::Observability::of(&scenario.problem, &pool.dataset(&design.choice), truth)
            .unwrap();
    // Per coordinate (100 trials estimate a spread to ±7 %) and per quantity, the root sum
    // of squares over an unknown's rotation or translation coordinates (what the c criterion
    // and the error magnitudes measure), as 3 coordinates estimate it to ±4 %.
    let groups: [(&str, &[&str], &str); 4] = [
        ("active.base.rotation", &["rot_x", "rot_y", "rot_z"], "deg"),
        (
            "active.base.translation",
            &["pos_x", "pos_y", "pos_z"],
            "mm",
        ),
        ("camera.rotation", &["rot_x", "rot_y"], "deg"),
        ("camera.translation", &["pos_x", "pos_y"], "mm"),
    ];
    let (mut worst_coordinate, mut worst_quantity): (f64, f64) = (0.0, 0.0);
    for (quantity, coordinates, unit) in groups {
        let frame = quantity.rsplit_once('.').unwrap().0;
        let (mut predicted_ss, mut observed_ss) = (0.0, 0.0);
        for c in coordinates {
            let observed = spread(&values(&run.rows, "lm", &format!("{frame}.{c}_{unit}")));
            let sigma = predicted.sigma(&format!("{frame}.{c}")).unwrap();
            eprintln!(
                "{frame}.{c}: predicted {sigma:.3e}, observed {observed:.3e}, ratio {:.3}",
                observed / sigma
            );
            worst_coordinate = worst_coordinate.max((observed / sigma - 1.0).abs());
            predicted_ss += sigma * sigma;
            observed_ss += observed * observed;
        }
        let ratio = (observed_ss / predicted_ss).sqrt();
        assert!(
            (predicted.sigma(quantity).unwrap() - predicted_ss.sqrt()).abs()
                < 1e-9 * predicted_ss.sqrt(),
            "{quantity}: the quantity is the root sum of squares of its coordinates"
        );
        eprintln!("{quantity}: ratio {ratio:.3}");
        worst_quantity = worst_quantity.max((ratio - 1.0).abs());
    }
    assert!(
        worst_quantity <= 0.10,
        "largest relative deviation per quantity {worst_quantity}"
    );
    assert!(
        worst_coordinate <= 0.15,
        "largest relative deviation per coordinate {worst_coordinate}"
    );
}

#[test]
fn designed_studies_do_not_depend_on_the_thread_count() {
    let (a, b) = (study("random", 6, 1), study("random", 6, 2));
    assert_eq!(a.rows, b.rows);
    assert_eq!(a.spec.design.as_ref().unwrap().poses, "random");
}

/// The reference scenario with its nominal system exact: no `[simulation.truth…]` tables.
fn exact_nominal() -> armcal_scenario::Scenario {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/zhu2019_dual_reinovo.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut keep = true;
    let kept: Vec<&str> = text
        .lines()
        .filter(|l| {
            if l.starts_with('[') {
                keep = !l.starts_with("[simulation.truth");
            }
            keep
        })
        .collect();
    armcal_scenario::from_str(
        &kept.join("\n"),
        &path,
        &armcal::default_registry().unwrap(),
    )
    .unwrap()
}

/// The reference scenario with its true base 1 m further along the nominal's x.
fn far_truth() -> armcal_scenario::Scenario {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/zhu2019_dual_reinovo.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let old = "translation = [18.2, 113.0, 11.5]";
    assert!(text.contains(old));
    let text = text.replace(old, "translation = [1000, 113.0, 11.5]");
    armcal_scenario::from_str(&text, &path, &armcal::default_registry().unwrap()).unwrap()
}

fn design_csv(scenario: &armcal_scenario::Scenario, dir: &Path) -> std::path::PathBuf {
    let planned = armcal_design::plan(
        scenario,
        &armcal_design::PoolSpec {
            candidates: 60,
            stops: None,
            seed: 2019,
        },
        &armcal_design::DesignSpec {
            criterion: armcal_design::Criterion::D,
            select: None,
            choose_stops: true,
            starts: armcal_design::DEFAULT_STARTS,
            seed: 2019,
        },
    )
    .unwrap();
    let csv = dir.join("design.csv");
    armcal_scenario::write_dataset(&csv, &scenario.problem, &planned.chosen).unwrap();
    csv
}

fn file_spec(csv: &Path, trials: usize) -> StudySpec {
    StudySpec {
        trials,
        noise: vec![1.0],
        solvers: vec!["lm".into()],
        seed: 5,
        shard: Shard::ALL,
        design: Some(StudyDesign {
            poses: csv.display().to_string(),
            candidates: 60,
            select: None,
            choose_stops: true,
        }),
    }
}

#[test]
fn a_design_file_is_re_aligned_on_the_truth_or_refused_by_line() {
    let dir = tempfile::tempdir().unwrap();
    let registry = armcal::default_registry().unwrap();
    // Where the nominal system is the truth, the written design replays as designed.
    let exact = exact_nominal();
    let csv = design_csv(&exact, dir.path());
    let run = armcal_study::run(&exact, &registry, &file_spec(&csv, 4), "test", &|_| {}).unwrap();
    let errors = values(&run.rows, "lm", "active.base.pos_mm");
    let bounds = values(&run.rows, "crlb", "active.base.pos_mm");
    assert_eq!(errors.len(), 4);
    assert!(
        errors.iter().zip(&bounds).all(|(e, b)| *e < 5.0 * b),
        "{errors:?} {bounds:?}"
    );
    // Where the true base is far from the nominal (here 1 m further along x), a designed stop
    // cannot be re-established on the true system, and the study says which.
    let far = far_truth();
    let csv = design_csv(&far, dir.path());
    let err = armcal_study::run(&far, &registry, &file_spec(&csv, 2), "test", &|_| {})
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("designed stop of line") && err.contains("cannot re-align the point"),
        "{err}"
    );
}
