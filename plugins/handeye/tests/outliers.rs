//! Outliers in hand-eye data: 10% of the pose pairs mixed up (the camera poses of 4 of 40
//! stops exchanged in pairs, `testing::swap_pairs`), 1°/1 mm noise on both streams. The
//! maximum likelihood with a robust loss recovers the clean result and names the swapped
//! stops; the closed forms, which have no loss, are judged inconsistent with a hint to use it.
//! `docs/robustness.md` ("Hand-eye outliers") has the numbers this prints with `--nocapture`.

use armcal_geometry::{Iso3, se3};
use armcal_handeye::judgement::{self, Method, Problem, Settings};
use armcal_handeye::ml::{self, Loss, Options, Sigma};
use armcal_handeye::testing::{noisy, random_scene, swap_pairs};
use armcal_problem::Status;

const STOPS: usize = 40;
const SEEDS: u64 = 10;

fn peers_noise() -> Sigma {
    Sigma {
        rot: 1f64.to_radians(),
        pos: 1e-3,
    }
}

fn cauchy() -> Loss {
    Loss::Cauchy { scale: 5.0 }
}

/// Rotation error (deg) and translation error (mm).
fn error(a: &Iso3, b: &Iso3) -> (f64, f64) {
    (
        (a.rotation.inverse() * b.rotation).angle().to_degrees(),
        (a.translation.vector - b.translation.vector).norm() * 1e3,
    )
}

/// The largest coordinate of `a ⊟ b` in units of `sigma`.
fn in_sigmas(a: &Iso3, b: &Iso3, sigma: &nalgebra::Vector6<f64>) -> f64 {
    let d = se3::minus(a, b);
    (0..6).map(|k| (d[k] / sigma[k]).abs()).fold(0.0, f64::max)
}

/// A seed's data: robot poses, clean camera poses, swapped camera poses, the swapped stops,
/// and the truth `X`.
fn data(seed: u64) -> (Vec<Iso3>, Vec<Iso3>, Vec<Iso3>, Vec<usize>, Iso3) {
    let (robot, camera, x, _) = random_scene(STOPS, 500 + seed);
    let (r, c) = noisy(&robot, &camera, seed, peers_noise(), peers_noise());
    let (swapped, stops) = swap_pairs(&c, 0.1, seed);
    (r, c, swapped, stops, x)
}

/// The robust maximum likelihood on the swapped data: within 3σ (the clean fit's own σ) of the
/// clean result on every coordinate of X and Y, every swapped stop down-weighted (and at most
/// one clean stop with them), the noise levels within 25% of the clean fit's.
#[test]
fn the_robust_maximum_likelihood_recovers_the_clean_result_and_names_the_swapped_stops() {
    let robust = Options {
        loss: cauchy(),
        ..Options::default()
    };
    let (mut worst, mut extra, mut sum_robust, mut sum_clean, mut sum_plain) =
        (0.0f64, 0, [0.0; 2], [0.0; 2], [0.0; 2]);
    let (mut noise_off, mut plain_off, mut sigmas) = (0.0f64, f64::INFINITY, f64::INFINITY);
    for seed in 0..SEEDS {
        let (r, c, swapped, stops, x) = data(seed);
        assert_eq!(stops.len(), 4);
        let clean = ml::axyb(&r, &c, &Options::default()).unwrap();
        let report = ml::axyb(&r, &swapped, &robust).unwrap();
        assert_eq!(
            report.status,
            Status::Converged,
            "seed {seed}: {:?}",
            report.termination
        );
        let (sx, sy) = (clean.sigma_x(), clean.sigma_y());
        let deviation =
            in_sigmas(&report.x, &clean.x, &sx).max(in_sigmas(&report.y, &clean.y, &sy));
        assert!(
            deviation < 3.0,
            "seed {seed}: {deviation:.2}σ from the clean result"
        );
        worst = worst.max(deviation);
        for s in &stops {
            assert!(
                report.downweighted.contains(s),
                "seed {seed}: swapped stop {s} not in {:?}",
                report.downweighted
            );
            assert!(report.stop_sigmas[*s] > 20.0, "seed {seed}: stop {s}");
        }
        let clean_flagged = report.downweighted.len() - stops.len();
        assert!(clean_flagged <= 1, "seed {seed}: {:?}", report.downweighted);
        extra += clean_flagged;
        assert_eq!(
            report.excluded, stops,
            "seed {seed}: the refit leaves out the swapped stops"
        );
        for (what, a, b) in [
            (
                "robot rotation",
                report.noise.robot_rot,
                clean.noise.robot_rot,
            ),
            (
                "camera rotation",
                report.noise.camera_rot,
                clean.noise.camera_rot,
            ),
            ("position", report.noise.pos, clean.noise.pos),
        ] {
            assert!(
                (a / b - 1.0).abs() < 0.25,
                "seed {seed}, {what}: {a} vs clean {b}"
            );
            noise_off = noise_off.max((a / b - 1.0).abs());
        }
        for s in &stops {
            sigmas = sigmas.min(report.stop_sigmas[*s]);
        }
        // The χ² test runs on the others.
        assert_eq!(report.consistency.outliers, report.downweighted.len());
        assert!(report.consistency.consistent);
        // Least squares on the same data is dragged far off.
        let plain = ml::axyb(&r, &swapped, &Options::default()).unwrap();
        // …and says `converged`: its estimated noise levels absorb the outliers.
        assert_eq!(plain.status, Status::Converged, "seed {seed}");
        let dragged = in_sigmas(&plain.x, &clean.x, &sx);
        assert!(dragged > 3.0, "seed {seed}");
        plain_off = plain_off.min(dragged);
        for (acc, e) in [
            (&mut sum_robust, error(&report.x, &x)),
            (&mut sum_clean, error(&clean.x, &x)),
            (&mut sum_plain, error(&plain.x, &x)),
        ] {
            acc[0] += e.0 / SEEDS as f64;
            acc[1] += e.1 / SEEDS as f64;
        }
    }
    eprintln!(
        "{SEEDS} seeds, N = {STOPS}, 4 swapped: mean X error clean {:.3}° {:.2} mm, robust {:.3}° {:.2} mm, least squares {:.3}° {:.2} mm; robust within {worst:.2}σ of clean (least squares at least {plain_off:.1}σ off), its noise levels within {:.0}% of clean; swapped stops at least {sigmas:.0}σ off; {extra} clean stops down-weighted in all",
        sum_clean[0],
        sum_clean[1],
        sum_robust[0],
        sum_robust[1],
        sum_plain[0],
        sum_plain[1],
        100.0 * noise_off
    );
}

/// The closed forms on the same data, judged with the robust maximum likelihood as the
/// reference. A closed form has no loss; each one either is judged `inconsistent` (its χ² on
/// the stops the maximum likelihood keeps, under its noise levels, above the bound) with a hint
/// naming `--method lm`, or passes because the swapped stops did not drag it beyond what the
/// data can tell (then within 5σ of the clean result; the all-pairs AX = XB forms average the
/// swapped stops' motions with 36 good ones). `lm` itself is `converged`, without a hint.
#[test]
fn the_closed_forms_are_judged_inconsistent_or_are_not_dragged() {
    let methods = [
        (Problem::Axxb, Method::Tsai),
        (Problem::Axxb, Method::Park),
        (Problem::Axxb, Method::Daniilidis),
        (Problem::Axyb, Method::Shah),
        (Problem::Axyb, Method::Li),
        (Problem::Axxb, Method::Lm),
        (Problem::Axyb, Method::Lm),
    ];
    // Per method: inconsistent verdicts, and the largest deviation (σ) of a consistent one.
    let mut summary = [(0usize, 0.0f64); 7];
    for seed in 0..SEEDS {
        let (r, c, swapped, stops, _) = data(seed);
        let clean = ml::axyb(&r, &c, &Options::default()).unwrap();
        for (k, &(problem, method)) in methods.iter().enumerate() {
            let settings = Settings {
                method: Some(method),
                ml: Options {
                    loss: cauchy(),
                    ..Options::default()
                },
                ..Settings::new(problem)
            };
            let result = judgement::calibrate(&r, &swapped, &settings).unwrap();
            let outliers = result.verdict.outliers.as_ref().unwrap();
            assert_eq!(outliers.downweighted, stops, "seed {seed}");
            let test = outliers.of(method).unwrap();
            let deviation = in_sigmas(&result.transforms[0].2, &clean.x, &clean.sigma_x());
            match result.status() {
                Status::Inconsistent => {
                    assert_ne!(method, Method::Lm, "seed {seed} {problem:?}");
                    assert!(!test.consistent, "seed {seed} {method:?}");
                    let hint = result.hint().unwrap();
                    assert!(hint.starts_with("use --method lm"), "{hint}");
                    summary[k].0 += 1;
                }
                Status::Converged => {
                    assert!(test.consistent && result.hint().is_none());
                    assert!(
                        deviation < 5.0,
                        "seed {seed} {method:?}: consistent but {deviation:.1}σ from the clean result"
                    );
                    summary[k].1 = summary[k].1.max(deviation);
                }
                other => panic!("seed {seed} {method:?}: {other:?}"),
            }
        }
    }
    for (&(problem, method), (inconsistent, deviation)) in methods.iter().zip(summary) {
        let consistent = if inconsistent < SEEDS as usize {
            format!("the consistent ones within {deviation:.1}σ of the clean result")
        } else {
            "none consistent".into()
        };
        eprintln!(
            "{} {}: inconsistent in {inconsistent} of {SEEDS}; {consistent}",
            problem.name(),
            method.name()
        );
    }
    for (k, (inconsistent, _)) in summary.iter().enumerate() {
        let (_, method) = methods[k];
        if matches!(method, Method::Shah | Method::Li) {
            assert_eq!(*inconsistent, SEEDS as usize, "{method:?}");
        }
    }
}

/// Without a loss nothing is down-weighted and there is no outlier test: the judgement is the
/// misfit ratio alone, as before. What it says on these data is printed (for the docs).
#[test]
fn without_a_loss_the_judgement_has_no_outlier_test() {
    let (mut inconsistent, mut total) = (0, 0);
    for seed in 0..SEEDS {
        let (r, _, swapped, _, _) = data(seed);
        for (problem, method) in [
            (Problem::Axxb, Method::Park),
            (Problem::Axxb, Method::Tsai),
            (Problem::Axxb, Method::Daniilidis),
            (Problem::Axyb, Method::Shah),
            (Problem::Axyb, Method::Li),
        ] {
            let settings = Settings {
                method: Some(method),
                ..Settings::new(problem)
            };
            let result = judgement::calibrate(&r, &swapped, &settings).unwrap();
            assert!(result.verdict.outliers.is_none());
            total += 1;
            if result.status() == Status::Inconsistent {
                inconsistent += 1;
            }
        }
    }
    eprintln!(
        "without a loss: {inconsistent} of {total} closed-form estimates judged inconsistent by the misfit ratio alone"
    );
}
