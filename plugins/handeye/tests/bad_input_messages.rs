//! The catalogue of bad pose pairs (issue 11, item 4), for every method that takes them: each
//! refusal names its cause and the parameters it affects; motions near 180° are not bad input
//! and get an accurate estimate.

use armcal_geometry::{Iso3, Matrix4, Vector3};
use armcal_handeye::testing::{Sigma, noisy, random_scene};
use armcal_handeye::{HandEyeError, axxb, axyb, ml, pose_from_matrix};
use nalgebra::{Quaternion, UnitQuaternion};

/// Every method on eye-in-hand pairs (`A_i·X·B_i = Y`), its error if any.
fn all(robot: &[Iso3], camera: &[Iso3]) -> Vec<(&'static str, Result<Iso3, HandEyeError>)> {
    let b: Vec<Iso3> = camera.iter().map(|c| c.inverse()).collect();
    let o = ml::Options::default();
    vec![
        ("tsai", axxb::tsai(robot, camera)),
        ("park", axxb::park(robot, camera)),
        ("daniilidis", axxb::daniilidis(robot, camera)),
        ("shah", axyb::shah(robot, &b).map(|(x, _)| x)),
        ("li", axyb::li(robot, &b).map(|(x, _)| x)),
        ("lm axyb", ml::axyb(robot, camera, &o).map(|r| r.x)),
        ("lm axxb", ml::axxb(robot, camera, &o).map(|r| r.x)),
    ]
}

#[test]
fn motions_about_one_axis_name_the_axis_and_the_free_parameters() {
    let (_, _, x, y) = random_scene(3, 1);
    // A SCARA-like robot: every rotation about the flange's axis n (its own z, tilted).
    let n = Vector3::new(0.0, 0.6, 0.8);
    let robot: Vec<Iso3> = (0..10)
        .map(|i| {
            let f = i as f64;
            Iso3::new(
                Vector3::new(0.3 + 0.02 * f, 0.1 * f.sin(), 0.4),
                n * (0.3 * f),
            )
        })
        .collect();
    let camera: Vec<Iso3> = robot.iter().map(|a| (a * x).inverse() * y).collect();
    for (name, result) in all(&robot, &camera) {
        let err = result.unwrap_err();
        assert!(matches!(err, HandEyeError::Degenerate(_)), "{name}: {err}");
        let text = err.to_string();
        for needle in [
            "rotate about one axis, [0.000, 0.600, 0.800]",
            "the rotation about it and the translation along it are not determined",
            "for X (the camera)",
            "rotate the gripper about a second axis",
        ] {
            assert!(
                text.contains(needle),
                "{name}: `{needle}` missing from {text}"
            );
        }
    }
}

/// Motions near 180° are ordinary data: the quaternion signs come from the stops, not from the
/// motions' scalar parts (ambiguous there), and every method is accurate.
#[test]
fn relative_rotations_near_180_degrees_are_handled() {
    let (_, _, x, y) = random_scene(3, 4);
    // Stops alternating between two orientations half a turn apart (about varied axes).
    let robot: Vec<Iso3> = (0..16)
        .map(|i| {
            let f = i as f64;
            let small = Vector3::new(0.2 * (1.3 * f).sin(), 0.2 * (0.7 * f).cos(), 0.1 * f.sin());
            let flip = if i % 2 == 1 {
                let axis = Vector3::new((0.9 * f).cos(), (0.9 * f).sin(), 0.3).normalize();
                UnitQuaternion::from_scaled_axis(axis * (std::f64::consts::PI - 0.002 * f))
            } else {
                UnitQuaternion::identity()
            };
            let r = UnitQuaternion::from_scaled_axis(small) * flip;
            Iso3::from_parts(Vector3::new(0.4, 0.1 * f.cos(), 0.5).into(), r)
        })
        .collect();
    let camera: Vec<Iso3> = robot.iter().map(|a| (a * x).inverse() * y).collect();
    let near = axxb::motions(&robot, &camera)
        .iter()
        .filter(|(a, _)| a.rotation.angle().to_degrees() > 170.0)
        .count();
    assert!(near >= 10, "{near} motions beyond 170°");
    let s = Sigma {
        rot: 0.5f64.to_radians(),
        pos: 0.5e-3,
    };
    let (r, c) = noisy(&robot, &camera, 11, s, s);
    for (name, result) in all(&r, &c) {
        let e = result.unwrap();
        let rot = (e.rotation.inverse() * x.rotation).angle().to_degrees();
        assert!(rot < 1.5, "{name}: {rot}°");
    }
}

#[test]
fn rotations_that_are_not_rotations_name_the_pose() {
    let (robot, camera, _, _) = random_scene(12, 6);
    // A matrix that is not orthonormal: refused on the way in, naming the pose.
    let mut m: Matrix4<f64> = robot[5].to_homogeneous();
    m[(0, 1)] += 0.02;
    let err = pose_from_matrix(&m, 5).unwrap_err();
    assert!(matches!(err, HandEyeError::NotARotation { index: 5, .. }));
    let text = err.to_string();
    assert!(
        text.starts_with("pose 5 (0-based): not a rotation matrix"),
        "{text}"
    );
    // A quaternion far from unit norm in an unchecked Iso3.
    let mut skewed = robot.clone();
    skewed[7].rotation = UnitQuaternion::new_unchecked(skewed[7].rotation.into_inner() * 1.2);
    for (name, result) in all(&skewed, &camera) {
        let text = result.unwrap_err().to_string();
        assert!(
            text.starts_with("pose 7 (0-based): the rotation quaternions have norms 1.2")
                && text.contains("(robot)"),
            "{name}: {text}"
        );
    }
    // A NaN in a rotation.
    let mut nan = camera.clone();
    nan[2].rotation = UnitQuaternion::new_unchecked(Quaternion::new(f64::NAN, 0.0, 0.0, 1.0));
    for (name, result) in all(&robot, &nan) {
        let err = result.unwrap_err();
        assert_eq!(err, HandEyeError::NonFinite { index: 2 }, "{name}");
        assert!(
            err.to_string().contains("NaN or infinite entry"),
            "{name}: {err}"
        );
    }
}

/// A translation of 1e297 m (`armcal handeye` read 1e300 mm) overflowed the normal equations:
/// every method returned an estimate and a loop misfit of `inf`. It is refused, naming the
/// pose, the stream and the bound.
#[test]
fn absurd_translations_are_refused() {
    let (mut robot, camera, _, _) = random_scene(12, 8);
    robot[4].translation.vector.x = 1e297;
    for (name, result) in all(&robot, &camera) {
        let err = result.unwrap_err();
        assert!(
            matches!(
                err,
                HandEyeError::TranslationOutOfRange {
                    index: 4,
                    stream: "robot",
                    ..
                }
            ),
            "{name}: {err}"
        );
        let text = err.to_string();
        assert!(
            text.contains("robot translation component 1e297 is beyond ±1e9")
                && text.contains("wrong unit or a corrupt value"),
            "{name}: {text}"
        );
    }
}
