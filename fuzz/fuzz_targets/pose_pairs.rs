//! The pose-pair CSV reader of `armcal handeye`: `armcal_scenario::pose_pairs_from_bytes`.

#![no_main]

use std::path::Path;

use armcal_fuzz::{POSE_PAIRS_PATH, check_message};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    match armcal::scenario::pose_pairs_from_bytes(data, Path::new(POSE_PAIRS_PATH)) {
        Ok(pairs) => {
            assert!(!pairs.is_empty());
            for pair in &pairs {
                assert!(pair.line >= 2, "a data row on line {}", pair.line);
                for pose in [&pair.robot, &pair.camera] {
                    assert!(pose.translation.vector.iter().all(|v| v.is_finite()));
                    assert!((pose.rotation.norm() - 1.0).abs() < 1e-9);
                }
            }
        }
        Err(e) => check_message(&e.to_string(), POSE_PAIRS_PATH),
    }
});
