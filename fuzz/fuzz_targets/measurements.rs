//! The measurement CSV reader: the first byte picks one of the scenarios of `scenarios/`
//! (`armcal_fuzz::SCENARIOS`), the rest is read by `armcal_scenario::dataset_from_bytes` for
//! its problem; a dataset that reads is then checked by `Problem::check`, as `armcal
//! calibrate` does before solving.

#![no_main]

use std::path::Path;

use armcal_fuzz::{MEASUREMENTS_PATH, check_message, select};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((problem, csv)) = select(data) else {
        return;
    };
    match armcal::scenario::dataset_from_bytes(csv, Path::new(MEASUREMENTS_PATH), problem) {
        Ok(dataset) => {
            assert!(!dataset.rows.is_empty());
            for row in &dataset.rows {
                assert!(row.block < problem.constraints.len().max(1));
                assert!(
                    row.source_line >= 2,
                    "a data row on line {}",
                    row.source_line
                );
                assert!(row.measurement.iter().all(|v| v.is_finite()));
                assert!(row.sample.joints.iter().flatten().all(|v| v.is_finite()));
            }
            // Its errors are the problem crate's and the plugins'; only no panic is asked.
            let _ = problem.check(&dataset);
        }
        Err(e) => check_message(&e.to_string(), MEASUREMENTS_PATH),
    }
});
