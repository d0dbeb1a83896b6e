//! The scenario parser: `armcal_scenario::from_str` with the default registry (every plugin's
//! block parser), then, for a scenario that loads, a reseed and `with_noise_factor(2)` (the
//! edited text is parsed again).

#![no_main]

use std::path::Path;

use armcal_fuzz::{REGISTRY, SCENARIO_PATH, check_message};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // `armcal_scenario::load` reads the file as UTF-8 and reports anything else itself.
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match armcal::scenario::from_str(text, Path::new(SCENARIO_PATH), &REGISTRY) {
        Ok(mut scenario) => {
            scenario.reseed(7);
            if let Err(e) = scenario.with_noise_factor(2.0, &REGISTRY) {
                check_message(&e.to_string(), SCENARIO_PATH);
            }
        }
        Err(e) => check_message(&e.to_string(), SCENARIO_PATH),
    }
});
