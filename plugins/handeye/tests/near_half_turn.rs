//! The AX = XB closed forms near 180°: a hand-eye rotation X of nearly 180° (where Tsai &
//! Lenz's Cayley vector `tan(θ_X/2)·n` is unbounded) and relative motions of nearly 180°
//! (where a motion's quaternion sign is ambiguous within the noise). Before the all-pairs
//! rewrite, `tsai` turned X by 157–170° on such sets.

use armcal_handeye::axxb;
use armcal_handeye::testing::{Sigma, noisy, random_scene_rolled};
use std::f64::consts::{FRAC_PI_2, PI};

fn sigma() -> Sigma {
    Sigma {
        rot: 1f64.to_radians(),
        pos: 1e-3,
    }
}

/// Seeds of `random_scene_rolled(28, seed, roll)` whose X turns by 176.8–178.9°, at 1°/1 mm
/// (noise seed = scene seed): consecutive-motion Tsai was off by 170° (964), 157° (930),
/// 157° (690) and 143° (1154).
const HALF_TURN_SETS: [(u64, f64); 4] = [(964, PI), (930, FRAC_PI_2), (690, PI), (1154, FRAC_PI_2)];

#[test]
fn a_hand_eye_rotation_near_180_degrees_is_recovered_by_every_closed_form() {
    for (seed, roll) in HALF_TURN_SETS {
        let (robot, camera, x, _) = random_scene_rolled(28, seed, roll);
        assert!(x.rotation.angle().to_degrees() > 176.0, "seed {seed}");
        let (r, c) = noisy(&robot, &camera, seed, sigma(), sigma());
        for (name, method) in [
            ("tsai", axxb::tsai as fn(&[_], &[_]) -> _),
            ("park", axxb::park),
            ("daniilidis", axxb::daniilidis),
        ] {
            let e = method(&r, &c).unwrap();
            let rot = (e.rotation.inverse() * x.rotation).angle().to_degrees();
            let pos = (e.translation.vector - x.translation.vector).norm() * 1e3;
            // About 0.6° / 5 mm is typical at this noise (docs/performance.md).
            assert!(
                rot < 2.5 && pos < 20.0,
                "{name} on seed {seed}: {rot:.2}°, {pos:.1} mm"
            );
        }
    }
}
