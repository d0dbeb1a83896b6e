//! Every closed form recovers the truth from noise-free poses, and bad data give errors.

use armcal_geometry::{Iso3, Vector6, se3};
use armcal_handeye::testing::scene;
use armcal_handeye::{HandEyeError, axxb, axyb};

fn pose(xi: [f64; 6]) -> Iso3 {
    se3::exp(&Vector6::from_row_slice(&xi))
}

fn close(a: &Iso3, b: &Iso3) -> (f64, f64) {
    let rot = (a.rotation.inverse() * b.rotation).angle();
    let rel = (a.translation.vector - b.translation.vector).norm() / b.translation.vector.norm();
    (rot, rel)
}

#[test]
fn axxb_closed_forms_recover_the_truth() {
    let (robot, camera, x, _) = scene(12);
    for (name, method) in [
        (
            "tsai",
            axxb::tsai as fn(&[Iso3], &[Iso3]) -> Result<Iso3, HandEyeError>,
        ),
        ("park", axxb::park),
        ("daniilidis", axxb::daniilidis),
    ] {
        let estimate = method(&robot, &camera).unwrap();
        let (rot, rel) = close(&estimate, &x);
        assert!(
            rot < 1e-9 && rel < 1e-9,
            "{name}: rotation {rot:e} rad, translation {rel:e} relative"
        );
    }
}

#[test]
fn axyb_shah_recovers_the_truth() {
    let (robot, camera, x, y) = scene(12);
    // A·X·B = Y, i.e. A·X = Y·B⁻¹.
    let b_inv: Vec<Iso3> = camera.iter().map(|b| b.inverse()).collect();
    let (ex, ey) = axyb::shah(&robot, &b_inv).unwrap();
    for (name, e, t) in [("X", ex, x), ("Y", ey, y)] {
        let (rot, rel) = close(&e, &t);
        assert!(
            rot < 1e-9 && rel < 1e-9,
            "shah {name}: rotation {rot:e} rad, translation {rel:e} relative"
        );
    }
}

#[test]
fn bad_data_give_clear_errors() {
    let (robot, camera, _, _) = scene(12);
    assert!(matches!(
        axxb::park(&robot[..2], &camera[..2]),
        Err(HandEyeError::TooFewPoses {
            needed: 3,
            got: 2,
            ..
        })
    ));
    assert!(matches!(
        axxb::tsai(&robot, &camera[..5]),
        Err(HandEyeError::LengthMismatch { .. })
    ));
    let mut nan = robot.clone();
    nan[4].translation.vector.x = f64::NAN;
    assert_eq!(
        axxb::daniilidis(&nan, &camera),
        Err(HandEyeError::NonFinite { index: 4 })
    );
    // All rotations about one axis.
    let x = pose([0.1, -0.2, 0.3, 0.05, -0.02, 0.1]);
    let y = pose([0.3, 0.2, -1.0, 0.8, 0.1, -0.2]);
    let planar: Vec<Iso3> = (0..8)
        .map(|i| pose([0.0, 0.0, 0.3 * i as f64, 0.1 * i as f64, 0.0, 0.5]))
        .collect();
    let cam: Vec<Iso3> = planar.iter().map(|a| (a * x).inverse() * y).collect();
    for result in [
        axxb::park(&planar, &cam),
        axxb::tsai(&planar, &cam),
        axxb::daniilidis(&planar, &cam),
    ] {
        let err = result.unwrap_err();
        assert!(matches!(err, HandEyeError::Degenerate(_)), "{err}");
        assert!(err.to_string().contains("one axis"));
    }
}
