//! The AX = XB closed forms on all motion pairs: exact without noise (all pairs, and the
//! strided pairs beyond `ALL_PAIRS_UP_TO`), and with noise within a stated bound of the
//! maximum-likelihood estimate's error over several seeds (consecutive motions alone were
//! 2.8× its rotation error for Tsai, 1.35× for Park).

use armcal_geometry::Iso3;
use armcal_handeye::testing::{Sigma, noisy, random_scene, random_scene_rolled};
use armcal_handeye::{HandEyeError, axxb, ml};
use std::f64::consts::PI;

type AxxbFn = fn(&[Iso3], &[Iso3]) -> Result<Iso3, HandEyeError>;

const AXXB: [(&str, AxxbFn); 3] = [
    ("tsai", axxb::tsai),
    ("park", axxb::park),
    ("daniilidis", axxb::daniilidis),
];

/// Rotation error (deg) and translation error (mm).
fn errors(e: &Iso3, truth: &Iso3) -> (f64, f64) {
    (
        (e.rotation.inverse() * truth.rotation).angle().to_degrees(),
        (e.translation.vector - truth.translation.vector).norm() * 1e3,
    )
}

fn one_degree_one_mm() -> Sigma {
    Sigma {
        rot: 1f64.to_radians(),
        pos: 1e-3,
    }
}

#[test]
fn exact_data_give_the_truth_with_all_pairs_and_with_strided_pairs() {
    // 300 stops: beyond ALL_PAIRS_UP_TO, the strided pairs; 964: X turns by 178.9°.
    let cases = [
        (3, 0, PI / 2.0),
        (5, 1, PI),
        (28, 964, PI),
        (28, 2, PI / 2.0),
        (300, 3, PI),
    ];
    const { assert!(300 > axxb::ALL_PAIRS_UP_TO) };
    for (n, seed, roll) in cases {
        let (robot, camera, x, _) = random_scene_rolled(n, seed, roll);
        for (name, method) in AXXB {
            let (rot, pos) = errors(&method(&robot, &camera).unwrap(), &x);
            assert!(
                rot < 1e-7 && pos < 1e-6,
                "{name}, N = {n}, seed {seed}: {rot:e}°, {pos:e} mm"
            );
        }
    }
}

/// Over 20 seeds at N = 28, 1°/1 mm: every closed form's mean rotation error within 1.25× the
/// maximum-likelihood estimate's and its translation error within 2× (measured here: 1.07–1.11×
/// and 1.56–1.69×; 1.08–1.14× and 1.26–1.28× on the peers' 100 sets, where consecutive motions
/// gave Tsai 2.8× / 2.4×), and below 0.8° / 6 mm (OpenCV's TSAI: 0.88° / 5.0 mm, PARK 0.58° /
/// 4.3 mm on the peers' sets); no set worse than 2°.
#[test]
fn noisy_accuracy_is_close_to_maximum_likelihood() {
    let seeds = 20;
    let mut sums = [[0.0; 2]; 4];
    for seed in 0..seeds {
        let (robot, camera, x, _) = random_scene(28, 500 + seed);
        let (r, c) = noisy(
            &robot,
            &camera,
            seed,
            one_degree_one_mm(),
            one_degree_one_mm(),
        );
        for (k, (name, method)) in AXXB.iter().enumerate() {
            let (rot, pos) = errors(&method(&r, &c).unwrap(), &x);
            assert!(rot < 2.0, "{name}, seed {seed}: {rot}°");
            sums[k][0] += rot / seeds as f64;
            sums[k][1] += pos / seeds as f64;
        }
        let lm = ml::axxb(&r, &c, &ml::Options::default()).unwrap();
        let (rot, pos) = errors(&lm.x, &x);
        sums[3][0] += rot / seeds as f64;
        sums[3][1] += pos / seeds as f64;
    }
    let [_, _, _, lm] = sums;
    for (k, (name, _)) in AXXB.iter().enumerate() {
        let [rot, pos] = sums[k];
        assert!(
            rot < 0.8 && pos < 6.0 && rot < 1.25 * lm[0] && pos < 2.0 * lm[1],
            "{name}: mean {rot:.3}° / {pos:.2} mm, ML {:.3}° / {:.2} mm",
            lm[0],
            lm[1]
        );
    }
}

/// With more stops the error shrinks like 1/√N on the strided pairs too: at N = 1000 (33
/// strides, 33,000 of the 499,500 pairs) about a sixth of the N = 28 error.
#[test]
fn many_stops_use_a_budget_of_pairs_and_still_improve() {
    let (robot, camera, x, _) = random_scene(1000, 77);
    let (r, c) = noisy(
        &robot,
        &camera,
        77,
        one_degree_one_mm(),
        one_degree_one_mm(),
    );
    assert_eq!(axxb::pairs(1000).count(), 33_000);
    for (name, method) in AXXB {
        let (rot, pos) = errors(&method(&r, &c).unwrap(), &x);
        assert!(rot < 0.2 && pos < 1.5, "{name}: {rot}°, {pos} mm");
    }
}
