//! The maximum-likelihood solver: exact on exact data, more accurate than the closed forms
//! with noise, errors consistent with its covariance, noise levels estimated, bad input
//! refused.

use armcal_geometry::{Iso3, Vector6, se3};
use armcal_handeye::ml::{self, Noise, Options, Side, Sigma};
use armcal_handeye::testing::{noisy, random_scene, scene};
use armcal_handeye::{HandEyeError, axxb, axyb};
use armcal_problem::Status;
use nalgebra::SVector;

fn close(a: &Iso3, b: &Iso3) -> (f64, f64) {
    let rot = (a.rotation.inverse() * b.rotation).angle();
    let rel = (a.translation.vector - b.translation.vector).norm() / b.translation.vector.norm();
    (rot, rel)
}

/// Rotation error (deg) and translation error (mm).
fn error(a: &Iso3, b: &Iso3) -> (f64, f64) {
    (
        (a.rotation.inverse() * b.rotation).angle().to_degrees(),
        (a.translation.vector - b.translation.vector).norm() * 1e3,
    )
}

fn peers_noise() -> Sigma {
    Sigma {
        rot: 1f64.to_radians(),
        pos: 1e-3,
    }
}

#[test]
fn exact_data_give_the_truth() {
    let mut cases = vec![scene(12)];
    cases.extend([(3, 0), (5, 1), (28, 2), (28, 3)].map(|(n, s)| random_scene(n, s)));
    for (robot, camera, x, y) in cases {
        for report in [
            ml::axyb(&robot, &camera, &Options::default()).unwrap(),
            ml::axxb(&robot, &camera, &Options::default()).unwrap(),
        ] {
            assert_eq!(report.status, Status::Converged, "{:?}", report.termination);
            for (what, e, t) in [("X", report.x, x), ("Y", report.y, y)] {
                let (rot, rel) = close(&e, &t);
                assert!(
                    rot < 1e-9 && rel < 1e-9,
                    "{} start, {what}: {rot:e} rad, {rel:e} relative",
                    report.start
                );
            }
        }
    }
}

/// Over 10 seeds at N = 28, 1°/1 mm on both streams (the peers' benchmark), the ML estimate
/// is more accurate than Shah's (from which it starts) and than Park's in each of the mean
/// rotation and translation errors of X and Y.
#[test]
fn ml_beats_the_closed_forms_on_average() {
    let (mut shah, mut park, mut ml) = ([0.0; 4], [0.0; 2], [0.0; 4]);
    for seed in 0..10 {
        let (robot, camera, x, y) = random_scene(28, seed);
        let (r, c) = noisy(&robot, &camera, seed, peers_noise(), peers_noise());
        let b: Vec<Iso3> = c.iter().map(|b| b.inverse()).collect();
        let (sx, sy) = axyb::shah(&r, &b).unwrap();
        let report = ml::axyb(&r, &c, &Options::default()).unwrap();
        assert!(report.status.is_usable(), "{:?}", report.termination);
        for (acc, e) in [
            (&mut shah, [error(&sx, &x), error(&sy, &y)]),
            (&mut ml, [error(&report.x, &x), error(&report.y, &y)]),
        ] {
            acc[0] += e[0].0;
            acc[1] += e[0].1;
            acc[2] += e[1].0;
            acc[3] += e[1].1;
        }
        let px = error(&axxb::park(&r, &c).unwrap(), &x);
        park[0] += px.0;
        park[1] += px.1;
    }
    for k in 0..4 {
        assert!(ml[k] < shah[k], "component {k}: ML {ml:?} vs Shah {shah:?}");
    }
    assert!(
        ml[0] < park[0] && ml[1] < park[1],
        "ML {ml:?} vs Park {park:?}"
    );
}

/// The reported covariance describes the actual error: `χ² = dᵀ·Σ⁻¹·d` of the 12-vector of
/// true errors has mean 12 when it is right. The covariance is first order (the expected
/// information at the estimate), about 10% optimistic at N = 28 with 1° noise (mean χ² ≈ 13
/// over 100 seeds); the bounds allow for that and for the spread of a 10-seed mean (±2.5).
#[test]
fn errors_are_consistent_with_the_reported_covariance() {
    let mut sum = 0.0;
    for seed in 0..10 {
        let (robot, camera, x, y) = random_scene(28, 100 + seed);
        let (r, c) = noisy(&robot, &camera, seed, peers_noise(), peers_noise());
        let report = ml::axyb(&r, &c, &Options::default()).unwrap();
        let mut d = SVector::<f64, 12>::zeros();
        d.fixed_rows_mut::<6>(0)
            .copy_from(&se3::log(&(report.x.inverse() * x)));
        d.fixed_rows_mut::<6>(6)
            .copy_from(&se3::log(&(report.y.inverse() * y)));
        let chi2 = (d.transpose() * report.covariance.try_inverse().unwrap() * d)[(0, 0)];
        // P(χ²₁₂ > 40) = 7e-5.
        assert!(chi2 < 40.0, "seed {seed}: χ² = {chi2}");
        sum += chi2;
        let sx = report.sigma_x();
        assert!(sx.iter().all(|v| *v > 0.0 && v.is_finite()));
    }
    let mean = sum / 10.0;
    assert!((8.0..19.0).contains(&mean), "mean χ² {mean}");
}

/// The noise levels are estimated: each within 25% of the truth on average over 10 seeds
/// (a variance from 28 stops has a relative spread of about 15–30%).
#[test]
fn noise_levels_are_estimated() {
    let robot_sigma = Sigma {
        rot: 0.5f64.to_radians(),
        pos: 0.5e-3,
    };
    let camera_sigma = Sigma {
        rot: 1f64.to_radians(),
        pos: 1e-3,
    };
    let mut mean = [0.0; 3];
    for seed in 0..10 {
        let (robot, camera, _, _) = random_scene(28, 200 + seed);
        let (r, c) = noisy(&robot, &camera, seed, robot_sigma, camera_sigma);
        let report = ml::axyb(&r, &c, &Options::default()).unwrap();
        assert!(report.noise.estimated);
        assert!(
            (report.rms_whitened - 1.0).abs() < 1e-3,
            "{}",
            report.rms_whitened
        );
        mean[0] += report.noise.robot_rot / 10.0;
        mean[1] += report.noise.camera_rot / 10.0;
        mean[2] += report.noise.pos / 10.0;
    }
    let truth = [
        robot_sigma.rot,
        camera_sigma.rot,
        (robot_sigma.pos.powi(2) + camera_sigma.pos.powi(2)).sqrt(),
    ];
    for k in 0..3 {
        assert!(
            (mean[k] / truth[k] - 1.0).abs() < 0.25,
            "component {k}: {} vs {}",
            mean[k],
            truth[k]
        );
    }
}

#[test]
fn known_noise_levels_are_used_as_given() {
    let (robot, camera, x, _) = random_scene(28, 7);
    let (r, c) = noisy(&robot, &camera, 7, peers_noise(), peers_noise());
    let given = Options {
        noise: Some(Noise {
            robot: peers_noise(),
            camera: peers_noise(),
        }),
        ..Options::default()
    };
    let report = ml::axyb(&r, &c, &given).unwrap();
    assert_eq!(report.status, Status::Converged);
    assert!(!report.noise.estimated);
    assert!((report.noise.pos - 2f64.sqrt() * 1e-3).abs() < 1e-15);
    // With the true levels the whitened residuals have unit RMS, up to sampling (±0.15).
    assert!(
        (report.rms_whitened - 1.0).abs() < 0.15,
        "{}",
        report.rms_whitened
    );
    let estimated = ml::axyb(&r, &c, &Options::default()).unwrap();
    let (a, b) = (error(&report.x, &x), error(&estimated.x, &x));
    assert!(
        (a.0 - b.0).abs() < 0.2 && (a.1 - b.1).abs() < 2.0,
        "{a:?} vs {b:?}"
    );
}

/// Eye-to-hand: the robot poses are inverted before solving, so their noise acts on the left.
/// The model that says so beats Shah; the one that does not is worse than it.
#[test]
fn the_side_of_the_robot_noise_matters() {
    let (mut left, mut right, mut shah) = (0.0, 0.0, 0.0);
    for seed in 0..6 {
        let (robot, camera, x, _) = random_scene(28, 300 + seed);
        let gripper: Vec<Iso3> = robot.iter().map(|a| a.inverse()).collect();
        let (g, c) = noisy(&gripper, &camera, seed, peers_noise(), peers_noise());
        let a: Vec<Iso3> = g.iter().map(|g| g.inverse()).collect();
        let as_left = Options {
            robot_side: Side::Left,
            ..Options::default()
        };
        left += error(&ml::axyb(&a, &c, &as_left).unwrap().x, &x).1;
        right += error(&ml::axyb(&a, &c, &Options::default()).unwrap().x, &x).1;
        let b: Vec<Iso3> = c.iter().map(|b| b.inverse()).collect();
        shah += error(&axyb::shah(&a, &b).unwrap().0, &x).1;
        // From Park's estimate it converges to the same one.
        let park = axxb::park(&a, &c).unwrap();
        let y0 = ml::target_from(&a, &c, &park).unwrap();
        let from_park = ml::refine(&a, &c, park, y0, &as_left).unwrap();
        let from_shah = ml::axyb(&a, &c, &as_left).unwrap();
        assert_eq!(from_park.start, "given");
        assert!(close(&from_park.x, &from_shah.x).0 < 1e-6);
    }
    assert!(
        left < shah && shah < right,
        "left {left}, Shah {shah}, right {right}"
    );
}

#[test]
fn the_report_tells_how_the_solve_went() {
    let (robot, camera, _, _) = random_scene(28, 11);
    let (r, c) = noisy(&robot, &camera, 11, peers_noise(), peers_noise());
    let report = ml::axyb(&r, &c, &Options::default()).unwrap();
    assert_eq!(report.start, "shah");
    assert_eq!(report.termination.reason, "step_in_standard_deviations");
    assert!(report.termination.value < report.termination.threshold);
    assert!(report.iterations >= 1 && report.iterations <= 50);
    assert!(report.cost_history.len() >= 2);
    assert!(report.cost_history.last() < report.cost_history.first());
    let one = Options {
        max_iterations: 1,
        ..Options::default()
    };
    let stopped = ml::axyb(&r, &c, &one).unwrap();
    assert_eq!(stopped.status, Status::MaxIterations);
    assert_eq!(stopped.termination.reason, "max_iterations");
    assert_eq!(stopped.iterations, 1);
}

#[test]
fn bad_input_is_refused() {
    let (robot, camera, x, y) = random_scene(12, 12);
    let o = Options::default();
    assert!(matches!(
        ml::axyb(&robot[..2], &camera[..2], &o),
        Err(HandEyeError::TooFewPoses { needed: 3, .. })
    ));
    assert!(matches!(
        ml::axxb(&robot, &camera[..4], &o),
        Err(HandEyeError::LengthMismatch { .. })
    ));
    let mut nan = camera.clone();
    nan[3].translation.vector.z = f64::INFINITY;
    assert_eq!(
        ml::axyb(&robot, &nan, &o),
        Err(HandEyeError::NonFinite { index: 3 })
    );
    let planar: Vec<Iso3> = (0..8)
        .map(|i| {
            se3::exp(&Vector6::new(
                0.0,
                0.0,
                0.3 * i as f64,
                0.1 * i as f64,
                0.0,
                0.5,
            ))
        })
        .collect();
    let cam: Vec<Iso3> = planar.iter().map(|a| (a * x).inverse() * y).collect();
    for result in [ml::axyb(&planar, &cam, &o), ml::axxb(&planar, &cam, &o)] {
        let err = result.unwrap_err();
        assert!(err.to_string().contains("one axis"), "{err}");
    }
    for bad in [
        Options {
            max_iterations: 0,
            ..o
        },
        Options {
            step_tolerance: f64::NAN,
            ..o
        },
        Options {
            noise: Some(Noise {
                robot: Sigma {
                    rot: -1.0,
                    pos: 0.0,
                },
                camera: peers_noise(),
            }),
            ..o
        },
        Options {
            noise: Some(Noise {
                robot: Sigma { rot: 0.0, pos: 0.0 },
                camera: Sigma { rot: 0.0, pos: 0.0 },
            }),
            ..o
        },
    ] {
        let err = ml::axyb(&robot, &camera, &bad).unwrap_err();
        assert!(matches!(err, HandEyeError::InvalidOption(_)), "{err}");
    }
}
