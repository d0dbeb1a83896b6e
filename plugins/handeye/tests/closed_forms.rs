//! Every closed form recovers the truth from noise-free poses, degrades linearly with noise,
//! and bad data give errors that say what is wrong.

use armcal_geometry::{Iso3, Vector6, se3};
use armcal_handeye::testing::{Sigma, noisy, random_scene, scene};
use armcal_handeye::{HandEyeError, axxb, axyb};
use nalgebra::UnitQuaternion;

type AxxbFn = fn(&[Iso3], &[Iso3]) -> Result<Iso3, HandEyeError>;
type AxybFn = fn(&[Iso3], &[Iso3]) -> Result<(Iso3, Iso3), HandEyeError>;

const AXXB: [(&str, AxxbFn); 3] = [
    ("tsai", axxb::tsai),
    ("park", axxb::park),
    ("daniilidis", axxb::daniilidis),
];
const AXYB: [(&str, AxybFn); 2] = [("shah", axyb::shah), ("li", axyb::li)];

fn pose(xi: [f64; 6]) -> Iso3 {
    se3::exp(&Vector6::from_row_slice(&xi))
}

/// Rotation error (rad) and translation error relative to the true translation.
fn close(a: &Iso3, b: &Iso3) -> (f64, f64) {
    let rot = (a.rotation.inverse() * b.rotation).angle();
    let rel = (a.translation.vector - b.translation.vector).norm() / b.translation.vector.norm();
    (rot, rel)
}

/// A·X·B = Y, i.e. A·X = Y·B⁻¹ for the AX = YB methods.
fn inverted(camera: &[Iso3]) -> Vec<Iso3> {
    camera.iter().map(|b| b.inverse()).collect()
}

/// A named scene: robot poses, camera poses, X, Y.
type Scene = (String, Vec<Iso3>, Vec<Iso3>, Iso3, Iso3);

/// The fixed scene and random ones (seeded), with 3 (the minimum), 5, 12 and 28 poses.
fn scenes() -> Vec<Scene> {
    let (r, c, x, y) = scene(12);
    let mut out = vec![("scene(12)".to_string(), r, c, x, y)];
    for (seed, n) in [(0, 3), (1, 5), (2, 12), (3, 28), (4, 28), (5, 12)] {
        let (r, c, x, y) = random_scene(n, seed);
        out.push((format!("random_scene({n}, {seed})"), r, c, x, y));
    }
    out
}

#[test]
fn axxb_closed_forms_recover_the_truth() {
    for (scene, robot, camera, x, _) in scenes() {
        for (name, method) in AXXB {
            let estimate = method(&robot, &camera).unwrap();
            let (rot, rel) = close(&estimate, &x);
            assert!(
                rot < 1e-9 && rel < 1e-9,
                "{name} on {scene}: rotation {rot:e} rad, translation {rel:e} relative"
            );
        }
    }
}

#[test]
fn axyb_closed_forms_recover_the_truth() {
    for (scene, robot, camera, x, y) in scenes() {
        for (name, method) in AXYB {
            let (ex, ey) = method(&robot, &inverted(&camera)).unwrap();
            for (what, e, t) in [("X", ex, x), ("Y", ey, y)] {
                let (rot, rel) = close(&e, &t);
                assert!(
                    rot < 1e-9 && rel < 1e-9,
                    "{name} {what} on {scene}: rotation {rot:e} rad, translation {rel:e} relative"
                );
            }
        }
    }
}

/// Each closed form is a smooth function of the data, exact at zero noise: its error is
/// first order in the noise, so a hundredth of the noise gives a hundredth of the error (to
/// a factor 2 for the second-order terms and the draw). A biased or inconsistent method
/// (wrong convention, a residual that does not vanish at the truth) fails this.
#[test]
fn errors_are_first_order_in_the_noise() {
    let (robot, camera, x, y) = random_scene(28, 9);
    let sigma = |scale: f64| Sigma {
        rot: 1f64.to_radians() * scale,
        pos: 1e-3 * scale,
    };
    let errors = |scale: f64| {
        let (r, c) = noisy(&robot, &camera, 9, sigma(scale), sigma(scale));
        let mut out = Vec::new();
        for (name, method) in AXXB {
            out.push((name, close(&method(&r, &c).unwrap(), &x)));
        }
        for (name, method) in AXYB {
            let (ex, ey) = method(&r, &inverted(&c)).unwrap();
            out.push((name, close(&ex, &x)));
            out.push((name, close(&ey, &y)));
        }
        out
    };
    for ((name, (rot, rel)), (_, (rot_small, rel_small))) in
        errors(1.0).into_iter().zip(errors(0.01))
    {
        assert!(
            rot_small < 0.02 * rot && rel_small < 0.02 * rel,
            "{name}: {rot:e}/{rel:e} at 1°/1 mm but {rot_small:e}/{rel_small:e} at 0.01°/0.01 mm"
        );
        assert!(
            rot_small > 0.005 * rot,
            "{name}: the error is not first order"
        );
    }
}

/// `li` weighs rotation and translation rows in units of the data's RMS translation, so
/// writing the same poses in millimetres changes nothing but the unit of the result;
/// `li_scaled` with a fixed unit is not invariant (OpenCV's behaviour).
#[test]
fn li_does_not_depend_on_the_length_unit() {
    let (robot, camera, _, _) = random_scene(20, 4);
    let s = Sigma {
        rot: 0.01,
        pos: 1e-3,
    };
    let (r, c) = noisy(&robot, &camera, 4, s, s);
    let b = inverted(&c);
    let in_mm = |poses: &[Iso3]| -> Vec<Iso3> {
        poses
            .iter()
            .map(|t| Iso3::from_parts((t.translation.vector * 1e3).into(), t.rotation))
            .collect()
    };
    let (x_m, y_m) = axyb::li(&r, &b).unwrap();
    let (x_mm, y_mm) = axyb::li(&in_mm(&r), &in_mm(&b)).unwrap();
    for (m, mm) in [(x_m, x_mm), (y_m, y_mm)] {
        assert!((m.rotation.inverse() * mm.rotation).angle() < 1e-12);
        assert!((m.translation.vector * 1e3 - mm.translation.vector).norm() < 1e-9);
    }
    let (x_fixed_m, _) = axyb::li_scaled(&r, &b, 1e-3).unwrap();
    let (x_fixed_mm, _) = axyb::li_scaled(&in_mm(&r), &in_mm(&b), 1e-3).unwrap();
    assert!((x_fixed_m.rotation.inverse() * x_fixed_mm.rotation).angle() > 1e-6);
    assert!(matches!(
        axyb::li_scaled(&r, &b, 0.0),
        Err(HandEyeError::InvalidOption(_))
    ));
}

fn all_methods(robot: &[Iso3], camera: &[Iso3]) -> Vec<(&'static str, Result<(), HandEyeError>)> {
    let mut out: Vec<(&'static str, Result<(), HandEyeError>)> = AXXB
        .iter()
        .map(|(name, m)| (*name, m(robot, camera).map(|_| ())))
        .collect();
    let b = inverted(camera);
    out.extend(
        AXYB.iter()
            .map(|(name, m)| (*name, m(robot, &b).map(|_| ()))),
    );
    out
}

#[test]
fn bad_data_give_clear_errors() {
    let (robot, camera, x, y) = random_scene(12, 6);
    for (name, result) in all_methods(&robot[..2], &camera[..2]) {
        match result {
            Err(
                e @ HandEyeError::TooFewPoses {
                    needed: 3, got: 2, ..
                },
            ) => {
                assert!(e.to_string().contains("at least 3 poses"), "{name}: {e}");
            }
            other => panic!("{name}: {other:?}"),
        }
    }
    for (name, result) in all_methods(&robot, &camera[..5]) {
        assert_eq!(
            result,
            Err(HandEyeError::LengthMismatch { a: 12, b: 5 }),
            "{name}"
        );
    }
    let mut nan = robot.clone();
    nan[4].translation.vector.x = f64::NAN;
    for (name, result) in all_methods(&nan, &camera) {
        assert_eq!(result, Err(HandEyeError::NonFinite { index: 4 }), "{name}");
    }
    // A rotation that is not one: an Iso3 built with an unnormalised quaternion.
    let mut skewed = robot.clone();
    skewed[7].rotation = UnitQuaternion::new_unchecked(skewed[7].rotation.into_inner() * 0.9);
    for (name, result) in all_methods(&skewed, &camera) {
        match result {
            Err(e @ HandEyeError::NotARotation { index: 7, .. }) => {
                assert!(e.to_string().contains("norms 0.9"), "{name}: {e}");
            }
            other => panic!("{name}: {other:?}"),
        }
    }
    // All rotations about one axis (a SCARA-like robot): exactly, and within 0.05°.
    let planar: Vec<Iso3> = (0..8)
        .map(|i| pose([0.0, 0.0, 0.3 * i as f64, 0.1 * i as f64, 0.0, 0.5]))
        .collect();
    let tilted: Vec<Iso3> = planar
        .iter()
        .enumerate()
        .map(|(i, a)| a * pose([0.0005 * (i % 2) as f64, 0.0, 0.0, 0.0, 0.0, 0.0]))
        .collect();
    for robot in [planar, tilted] {
        let cam: Vec<Iso3> = robot.iter().map(|a| (a * x).inverse() * y).collect();
        for (name, result) in all_methods(&robot, &cam) {
            let err = result.unwrap_err();
            assert!(matches!(err, HandEyeError::Degenerate(_)), "{name}: {err}");
            let text = err.to_string();
            assert!(
                text.contains("one axis") && text.contains("translation along it"),
                "{name}: {text}"
            );
        }
    }
    // Pure translations carry no rotation at all.
    let shifted: Vec<Iso3> = (0..6)
        .map(|i| pose([0.0, 0.0, 0.0, 0.1 * i as f64, 0.02 * i as f64, 0.5]))
        .collect();
    let cam: Vec<Iso3> = shifted.iter().map(|a| (a * x).inverse() * y).collect();
    for (name, result) in all_methods(&shifted, &cam) {
        let err = result.unwrap_err();
        assert!(err.to_string().contains("do not rotate"), "{name}: {err}");
    }
}

#[test]
fn matrices_are_checked_on_the_way_in() {
    let (robot, _, _, _) = random_scene(3, 1);
    let m = robot[1].to_homogeneous();
    let back = armcal_handeye::pose_from_matrix(&m, 1).unwrap();
    assert!((back.to_homogeneous() - m).norm() < 1e-14);
    let mut sheared = m;
    sheared[(0, 1)] += 0.01;
    let err = armcal_handeye::pose_from_matrix(&sheared, 5).unwrap_err();
    assert!(matches!(err, HandEyeError::NotARotation { index: 5, .. }));
    assert!(err.to_string().contains("not a rotation matrix"), "{err}");
}

/// Daniilidis' null space holds two unit dual quaternions; with noise the paper's choice (the
/// larger rotation part) can pick the spurious one, X off by 180° (2 of the peers' 100 noisy
/// scenes, about 1% of `random_scene`s). Over 100 scenes at N = 28, 1°/1 mm, it stays within
/// 5° of the truth (its mean error there is about 0.5°).
#[test]
fn daniilidis_picks_the_right_root_with_noise() {
    let s = Sigma {
        rot: 1f64.to_radians(),
        pos: 1e-3,
    };
    // Seeds 304 and 380 of these picked the spurious root with the paper's rule.
    for seed in 300..400 {
        let (robot, camera, x, _) = random_scene(28, 1000 + seed);
        let (r, c) = noisy(&robot, &camera, seed, s, s);
        let (rot, _) = close(&axxb::daniilidis(&r, &c).unwrap(), &x);
        assert!(
            rot.to_degrees() < 5.0,
            "seed {seed}: {} deg",
            rot.to_degrees()
        );
    }
}
