//! Studies of the reference scenario: reproducible whatever the thread count and however the
//! trials are sharded; the bound predicts `lm`'s spread; the figures are valid files.

use std::path::{Path, PathBuf};

use armcal_study::{Shard, StudyRun, StudySpec};

mod common;
use common::{on_threads, reference};

fn spec(trials: usize, noise: &[f64], shard: Shard) -> StudySpec {
    StudySpec {
        trials,
        noise: noise.to_vec(),
        solvers: vec!["zhu2019".into(), "lm".into()],
        seed: 7,
        shard,
        design: None,
    }
}

fn run_on(threads: usize, spec: &StudySpec) -> StudyRun {
    let scenario = reference();
    let registry = armcal::default_registry().unwrap();
    on_threads(threads, || {
        armcal_study::run(&scenario, &registry, spec, "test", &|_| {})
    })
    .unwrap()
}

fn read(dir: &Path, name: &str) -> Vec<u8> {
    std::fs::read(dir.join(name)).unwrap()
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let spec = spec(12, &[0.5, 1.0], Shard::ALL);
    let dirs = [tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap()];
    for (threads, dir) in [1, 2].iter().zip(&dirs) {
        armcal_study::write_outputs(dir.path(), &run_on(*threads, &spec)).unwrap();
    }
    let (a, b) = (dirs[0].path(), dirs[1].path());
    assert_eq!(read(a, "results.csv"), read(b, "results.csv"));
    assert_eq!(read(a, "summary.json"), read(b, "summary.json"));
    // Every trial × solver has its rows, and the bound has its own.
    let text = String::from_utf8(read(a, "results.csv")).unwrap();
    assert!(text.starts_with("noise,trial,seed,solver,status,quantity,value\n"));
    for needle in [
        "0.5,0,7,crlb,bound,active.base.pos_mm,",
        "1.0,11,18,lm,",
        "1.0,11,18,zhu2019,",
        ",lm,converged,camera.perp_mm,",
        ",validation.after_mean_mm,",
    ] {
        assert!(text.contains(needle), "{needle}");
    }
}

#[test]
fn shards_merge_into_the_unsharded_study() {
    let whole = tempfile::tempdir().unwrap();
    armcal_study::write_outputs(whole.path(), &run_on(2, &spec(9, &[1.0, 2.0], Shard::ALL)))
        .unwrap();
    let shards: Vec<tempfile::TempDir> = (1..=2).map(|_| tempfile::tempdir().unwrap()).collect();
    for (i, dir) in shards.iter().enumerate() {
        let shard = Shard {
            index: i + 1,
            count: 2,
        };
        armcal_study::write_outputs(dir.path(), &run_on(1, &spec(9, &[1.0, 2.0], shard))).unwrap();
    }
    let paths: Vec<PathBuf> = shards.iter().map(|d| d.path().to_path_buf()).collect();
    // Shard 2 alone lacks trial 0 and so the example.
    assert!(!paths[1].join("example.json").exists());
    let merged = tempfile::tempdir().unwrap();
    armcal_study::write_outputs(
        merged.path(),
        &armcal_study::merge(&paths, "merge").unwrap(),
    )
    .unwrap();
    for name in ["summary.json", "results.csv", "example.json"] {
        assert_eq!(
            read(whole.path(), name),
            read(merged.path(), name),
            "{name}"
        );
    }
    // A shard missing, or given twice, is refused.
    let err = armcal_study::merge(&paths[..1], "merge").unwrap_err();
    assert!(err.to_string().contains("trial 1 is covered by 0"), "{err}");
    let twice = [paths[0].clone(), paths[0].clone(), paths[1].clone()];
    let err = armcal_study::merge(&twice, "merge").unwrap_err();
    assert!(err.to_string().contains("trial 0 is covered by 2"), "{err}");
    // Shards of another study are refused.
    let other = tempfile::tempdir().unwrap();
    armcal_study::write_outputs(
        other.path(),
        &run_on(2, &spec(9, &[1.0], Shard { index: 2, count: 2 })),
    )
    .unwrap();
    let err =
        armcal_study::merge(&[paths[0].clone(), other.path().to_path_buf()], "merge").unwrap_err();
    assert!(err.to_string().contains("different study"), "{err}");
}

/// The bound is real: at the paper's noise `lm`'s Monte Carlo spread matches the predicted
/// standard deviations within 10% per coordinate, and its efficiency exceeds 0.9 (400 trials:
/// the standard error of a standard deviation is then 3.5%).
#[test]
fn the_bound_predicts_lms_spread() {
    let study = run_on(2, &spec(400, &[1.0], Shard::ALL));
    let summary = armcal_study::summarise(&study.spec, &study.scenario_name, &study.rows);
    let level = &summary["levels"][0];
    let check = &level["bound_check"];
    let worst = check["largest_relative_deviation"].as_f64().unwrap();
    assert!(worst < 0.10, "{check:#}");
    assert_eq!(
        check["coordinates"].as_object().unwrap().len(),
        10,
        "{check:#}"
    );
    let efficiency = level["solvers"]["lm"]["efficiency"].as_object().unwrap();
    assert_eq!(efficiency.len(), 4);
    for (q, e) in efficiency {
        assert!(e.as_f64().unwrap() > 0.9, "{q}: {e}");
    }
    // The paper's method does not reach the bound on the base-base transform.
    let zhu = level["solvers"]["zhu2019"]["efficiency"]["active.base.pos_mm"]
        .as_f64()
        .unwrap();
    assert!(zhu < 0.5, "{zhu}");
    // Every trial has a verdict; the efficient `lm` is trustworthy in nearly all, and the
    // paper's method is mostly short of the data's optimum ("suboptimal", refine with lm).
    let verdicts = |s: &str| level["solvers"][s]["verdict"].as_object().unwrap().clone();
    let count = |s: &str, k: &str| verdicts(s).get(k).and_then(|v| v.as_u64()).unwrap_or(0);
    for s in ["lm", "zhu2019"] {
        let total: u64 = verdicts(s).values().filter_map(|v| v.as_u64()).sum();
        assert_eq!(total, 400, "{s}: {:?}", verdicts(s));
    }
    assert!(count("lm", "trustworthy") >= 390, "{:?}", verdicts("lm"));
    assert!(
        count("zhu2019", "suboptimal") > 200,
        "{:?}",
        verdicts("zhu2019")
    );
    assert!(
        !level["solvers"]["lm"]["quantities"]
            .as_object()
            .unwrap()
            .keys()
            .any(|q| q.starts_with("verdict.")),
        "verdict rows are counted, not averaged"
    );
}

#[test]
fn figures_are_valid_svg_and_png_and_the_report_inlines_them() {
    let dir = tempfile::tempdir().unwrap();
    armcal_study::write_outputs(
        dir.path(),
        &run_on(2, &spec(6, &[0.5, 1.0, 2.0], Shard::ALL)),
    )
    .unwrap();
    let mut stems = Vec::new();
    for entry in std::fs::read_dir(dir.path()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "svg") {
            let text = std::fs::read_to_string(&path).unwrap();
            roxmltree::Document::parse(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            let png = path.with_extension("png");
            let decoder =
                png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
            let info = decoder.read_info().unwrap().info().clone();
            assert_eq!((info.width, info.height), (800, 500), "{}", png.display());
            stems.push(path.file_stem().unwrap().to_string_lossy().to_string());
        }
    }
    stems.sort();
    for expected in [
        "convergence",
        "distribution_active_base_pos_mm",
        "noise_active_base_rot_deg",
        "noise_camera_perp_mm",
        "validation",
    ] {
        assert!(
            stems.iter().any(|s| s == expected),
            "{expected} in {stems:?}"
        );
    }
    let html = std::fs::read_to_string(dir.path().join("report.html")).unwrap();
    assert_eq!(
        html.matches("<img src=\"data:image/svg+xml;base64,")
            .count(),
        stems.len()
    );
    assert!(!html.contains("src=\"noise_"), "no image is linked by file");
    let md = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    assert!(md.contains("| `active.base.pos_mm` |") && md.contains("schema_version = 1"));
}

#[test]
fn bad_settings_are_refused() {
    let scenario = reference();
    let registry = armcal::default_registry().unwrap();
    let mut bad = spec(0, &[1.0], Shard::ALL);
    let err = |s: &StudySpec| {
        armcal_study::run(&scenario, &registry, s, "test", &|_| {})
            .unwrap_err()
            .to_string()
    };
    assert!(err(&bad).contains("--trials"));
    bad.trials = 2;
    bad.noise = vec![1.0, -1.0];
    assert!(err(&bad).contains("--noise"));
    bad.noise = vec![1.0];
    bad.solvers = vec!["nope".into()];
    assert!(err(&bad).contains("nope"), "{}", err(&bad));
    bad.solvers = vec!["lm".into(), "lm".into()];
    assert!(err(&bad).contains("twice"));
    // A pose-pair method on optical-axis data is refused, not run into `failed` rows.
    bad.solvers = vec!["tsai".into()];
    assert!(err(&bad).contains("tsai"), "{}", err(&bad));
}
