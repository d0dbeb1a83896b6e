//! What the three fuzz targets share: the registry, the problems the measurement target reads
//! data for, and the check every error must pass (it names the file it is about).
//!
//! A panic, a hang (`-timeout`) or an allocation beyond `-rss_limit_mb` is a finding; an
//! `Err` is the expected answer to a bad input.

use std::path::Path;
use std::sync::LazyLock;

use armcal::problem::{Problem, Registry};

/// The path the scenario target names its input by.
pub const SCENARIO_PATH: &str = "fuzz/scenario.toml";

/// The path the measurement target names its input by.
pub const MEASUREMENTS_PATH: &str = "fuzz/measurements.csv";

/// The path the pose-pair target names its input by.
pub const POSE_PAIRS_PATH: &str = "fuzz/pose_pairs.csv";

/// `armcal::default_registry()`, built once.
pub static REGISTRY: LazyLock<Registry> =
    LazyLock::new(|| armcal::default_registry().expect("the default registry builds"));

/// The scenarios of `scenarios/` the measurement target reads data for, in selector order (the
/// first byte of an input, minus `b'0'`, modulo their number, picks one).
pub const SCENARIOS: [(&str, &str); 10] = [
    (
        "scenarios/axbycz_dual_reinovo.toml",
        include_str!("../../scenarios/axbycz_dual_reinovo.toml"),
    ),
    (
        "scenarios/axxb_dual_reinovo.toml",
        include_str!("../../scenarios/axxb_dual_reinovo.toml"),
    ),
    (
        "scenarios/axyb_dual_reinovo.toml",
        include_str!("../../scenarios/axyb_dual_reinovo.toml"),
    ),
    (
        "scenarios/four_arm_ring.toml",
        include_str!("../../scenarios/four_arm_ring.toml"),
    ),
    (
        "scenarios/four_arm_star.toml",
        include_str!("../../scenarios/four_arm_star.toml"),
    ),
    (
        "scenarios/laser_line_dual_reinovo.toml",
        include_str!("../../scenarios/laser_line_dual_reinovo.toml"),
    ),
    (
        "scenarios/three_arm_mixed.toml",
        include_str!("../../scenarios/three_arm_mixed.toml"),
    ),
    (
        "scenarios/three_arm_ring.toml",
        include_str!("../../scenarios/three_arm_ring.toml"),
    ),
    (
        "scenarios/zhu2019_dual_reinovo.toml",
        include_str!("../../scenarios/zhu2019_dual_reinovo.toml"),
    ),
    (
        "scenarios/zhu2019_dual_reinovo_kinematics.toml",
        include_str!("../../scenarios/zhu2019_dual_reinovo_kinematics.toml"),
    ),
];

/// The problems of [`SCENARIOS`], built once.
pub static PROBLEMS: LazyLock<Vec<Problem>> = LazyLock::new(|| {
    SCENARIOS
        .iter()
        .map(|(path, text)| {
            armcal::scenario::from_str(text, Path::new(path), &REGISTRY)
                .unwrap_or_else(|e| panic!("{e}"))
                .problem
        })
        .collect()
});

/// Splits an input of the measurement target into its problem and the CSV bytes.
pub fn select(data: &[u8]) -> Option<(&'static Problem, &[u8])> {
    let (&selector, csv) = data.split_first()?;
    let problems = &*PROBLEMS;
    Some((
        &problems[usize::from(selector.wrapping_sub(b'0')) % problems.len()],
        csv,
    ))
}

/// An error must name the file it is about, first.
pub fn check_message(message: &str, path: &str) {
    assert!(
        message.starts_with(path),
        "an error that does not start with the file `{path}`: {message}"
    );
}
