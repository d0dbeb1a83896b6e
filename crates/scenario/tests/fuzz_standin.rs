//! The CI stand-in for the cargo-fuzz targets of `fuzz/` (which need a nightly toolchain): the
//! three user inputs this crate parses — scenario files, measurement CSVs and pose-pair CSVs —
//! fed arbitrary bytes, token soup and structured mutations of real files (lines deleted,
//! duplicated, repeated, swapped or inserted; a value or cell replaced by a random token, huge
//! numbers, NaN, inf, empty cells, unicode; characters inserted; truncation). Each must return
//! `Ok` or an error that names the file first: never panic.
//!
//! The seeds are those of the fuzz corpora: `scenarios/*.toml` and the crate's fixtures,
//! `fuzz/seeds/measurements/*` (a selector digit, then a CSV of `armcal simulate` for
//! scenario number `digit` of `SCENARIOS` below) and `scenarios/data/*.csv` with
//! `fuzz/seeds/pose_pairs/*`. Deterministic: a fixed proptest seed, no failure files.

use std::path::{Path, PathBuf};
use std::sync::LazyLock;

use armcal_problem::{Problem, Registry};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};

const SCENARIO_PATH: &str = "fuzz/scenario.toml";
const MEASUREMENTS_PATH: &str = "fuzz/measurements.csv";
const POSE_PAIRS_PATH: &str = "fuzz/pose_pairs.csv";

/// The scenarios the measurement seeds are for, in the order of `armcal_fuzz::SCENARIOS`
/// (`fuzz/src/lib.rs`): a seed's first byte, minus `b'0'`, is the index.
const SCENARIOS: [&str; 10] = [
    "axbycz_dual_reinovo",
    "axxb_dual_reinovo",
    "axyb_dual_reinovo",
    "four_arm_ring",
    "four_arm_star",
    "laser_line_dual_reinovo",
    "three_arm_mixed",
    "three_arm_ring",
    "zhu2019_dual_reinovo",
    "zhu2019_dual_reinovo_kinematics",
];

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

static REGISTRY: LazyLock<Registry> =
    LazyLock::new(|| armcal::default_registry().expect("the default registry builds"));

static PROBLEMS: LazyLock<Vec<Problem>> = LazyLock::new(|| {
    SCENARIOS
        .iter()
        .map(|name| {
            let path = root().join(format!("scenarios/{name}.toml"));
            armcal_scenario::load(&path, &REGISTRY)
                .unwrap_or_else(|e| panic!("{e}"))
                .problem
        })
        .collect()
});

/// The files of `dirs` whose names end in `ext`, sorted, as (name, contents).
fn files(dirs: &[&str], ext: &str) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for dir in dirs {
        let dir = root().join(dir);
        let entries = std::fs::read_dir(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
        for entry in entries {
            let path = entry.unwrap().path();
            if path.to_string_lossy().ends_with(ext) {
                let name = path.file_name().unwrap().to_string_lossy().into_owned();
                out.push((name, std::fs::read(&path).unwrap()));
            }
        }
    }
    out.sort();
    assert!(!out.is_empty(), "no seeds in {dirs:?}");
    out
}

/// The scenarios of [`SCENARIOS`] and the crate's fixtures (whose constraint and solvers are
/// the crate's test plugins: they exercise robots and frames, then fail at their blocks).
static SCENARIO_SEEDS: LazyLock<Vec<String>> = LazyLock::new(|| {
    SCENARIOS
        .iter()
        .map(|name| {
            let path = root().join(format!("scenarios/{name}.toml"));
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        })
        .chain(
            files(&["crates/scenario/tests/fixtures"], ".toml")
                .into_iter()
                .map(|(_, bytes)| String::from_utf8(bytes).unwrap()),
        )
        .collect()
});

/// (problem index, CSV text).
static MEASUREMENT_SEEDS: LazyLock<Vec<(usize, String)>> = LazyLock::new(|| {
    files(&["fuzz/seeds/measurements"], ".csv")
        .into_iter()
        .map(|(name, bytes)| {
            let (&selector, csv) = bytes.split_first().unwrap();
            let index = usize::from(selector.wrapping_sub(b'0'));
            assert!(index < SCENARIOS.len(), "{name}: selector {selector}");
            (index, String::from_utf8(csv.to_vec()).unwrap())
        })
        .collect()
});

static POSE_PAIR_SEEDS: LazyLock<Vec<String>> = LazyLock::new(|| {
    files(&["scenarios/data", "fuzz/seeds/pose_pairs"], ".csv")
        .into_iter()
        .map(|(_, bytes)| String::from_utf8(bytes).unwrap())
        .collect()
});

fn config(cases: u32) -> Config {
    Config {
        cases,
        rng_seed: RngSeed::Fixed(2019),
        failure_persistence: None,
        max_shrink_iters: 4096,
        ..Config::default()
    }
}

fn check_message(message: &str, path: &str) -> Result<(), TestCaseError> {
    prop_assert!(
        message.starts_with(path),
        "an error that does not start with the file `{}`: {}",
        path,
        message
    );
    Ok(())
}

/// What the scenario fuzz target does: load, and for a scenario that loads, reseed and scale
/// its noise (which parses the edited text again).
fn scenario(text: &str) -> Result<(), TestCaseError> {
    match armcal_scenario::from_str(text, Path::new(SCENARIO_PATH), &REGISTRY) {
        Ok(mut scenario) => {
            scenario.reseed(7);
            if let Err(e) = scenario.with_noise_factor(2.0, &REGISTRY) {
                check_message(&e.to_string(), SCENARIO_PATH)?;
            }
            Ok(())
        }
        Err(e) => check_message(&e.to_string(), SCENARIO_PATH),
    }
}

/// What the measurement fuzz target does: read, and check a dataset that reads.
fn measurements(problem: &Problem, csv: &[u8]) -> Result<(), TestCaseError> {
    match armcal_scenario::dataset_from_bytes(csv, Path::new(MEASUREMENTS_PATH), problem) {
        Ok(dataset) => {
            prop_assert!(!dataset.rows.is_empty());
            for row in &dataset.rows {
                prop_assert!(row.block < problem.constraints.len().max(1));
                prop_assert!(row.source_line >= 2);
                prop_assert!(row.measurement.iter().all(|v| v.is_finite()));
                prop_assert!(row.sample.joints.iter().flatten().all(|v| v.is_finite()));
            }
            let _ = problem.check(&dataset);
            Ok(())
        }
        Err(e) => check_message(&e.to_string(), MEASUREMENTS_PATH),
    }
}

/// What the pose-pair fuzz target does.
fn pose_pairs(csv: &[u8]) -> Result<(), TestCaseError> {
    match armcal_scenario::pose_pairs_from_bytes(csv, Path::new(POSE_PAIRS_PATH)) {
        Ok(pairs) => {
            prop_assert!(!pairs.is_empty());
            for pair in &pairs {
                prop_assert!(pair.line >= 2);
                for pose in [&pair.robot, &pair.camera] {
                    prop_assert!(pose.translation.vector.iter().all(|v| v.is_finite()));
                    prop_assert!((pose.rotation.norm() - 1.0).abs() < 1e-9);
                }
            }
            Ok(())
        }
        Err(e) => check_message(&e.to_string(), POSE_PAIRS_PATH),
    }
}

/// Values that break parsers: huge, tiny, non-finite, signed zero, other radices, empty, odd
/// quoting, unicode (combining, right-to-left, BOM, astral), other TOML types.
const SPECIALS: &[&str] = &[
    "1e308",
    "1e309",
    "-1e309",
    "1.7976931348623157e308",
    "4.9e-324",
    "1e-400",
    "18446744073709551615",
    "18446744073709551616",
    "9223372036854775807",
    "-9223372036854775808",
    "99999999999999999999999999999",
    "4294967296",
    "1000000000000",
    "nan",
    "NaN",
    "+nan",
    "-nan",
    "inf",
    "-inf",
    "+inf",
    "infinity",
    "0",
    "-0",
    "0.0",
    "-0.0",
    "1_000",
    "0x7f",
    "0o17",
    "0b11",
    "1e",
    "--1",
    ".5",
    "5.",
    "",
    " ",
    "\"\"",
    "\"\\u0000\"",
    "\"\\uD800\"",
    "é",
    "e\u{301}",
    "\u{202e}",
    "\u{feff}",
    "🤖",
    "\"🤖\"",
    "[]",
    "{}",
    "[[]]",
    "[ [1, 2], [3] ]",
    "[1e309, nan, inf]",
    "true",
    "\"all\"",
    "1979-05-27T07:32:00Z",
    "'''x'''",
    "\"\"\"x\"\"\"",
    "#",
    "\"",
    "\r",
    "\"a,b\"",
    "\"unterminated",
    "\"a\"\"b\"",
];

/// A token: a special value, a number, a short word, a quoted string or any printable text.
fn token() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => proptest::sample::select(SPECIALS).prop_map(str::to_string),
        1 => any::<f64>().prop_map(|v| format!("{v:?}")),
        1 => any::<f64>().prop_map(|v| format!("{v:e}")),
        1 => any::<i64>().prop_map(|v| v.to_string()),
        1 => any::<u64>().prop_map(|v| v.to_string()),
        1 => "[a-z_.]{0,12}",
        1 => "\"[^\"\\\\]{0,10}\"",
        1 => "\\PC{0,8}",
    ]
}

#[derive(Debug, Clone)]
enum Mutation {
    DeleteLine(usize),
    DuplicateLine(usize),
    /// A line repeated many times: giant numbers of links, frames, blocks, rows, cells.
    RepeatLine(usize, usize),
    SwapLines(usize, usize),
    InsertLine(usize, String),
    /// The k-th token of a line (a value, key or cell between `,=[]{} `) replaced.
    ReplaceToken(usize, usize, String),
    DeleteToken(usize, usize),
    /// A token appended to a line after a separator: an extra cell, a trailing value.
    AppendToken(usize, char, String),
    InsertChar(usize, char),
    /// Keep the first n characters (n modulo the length + 1).
    Truncate(usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let line = any::<usize>();
    prop_oneof![
        2 => line.prop_map(Mutation::DeleteLine),
        2 => line.prop_map(Mutation::DuplicateLine),
        1 => (line, 2usize..300).prop_map(|(l, n)| Mutation::RepeatLine(l, n)),
        2 => (line, any::<usize>()).prop_map(|(a, b)| Mutation::SwapLines(a, b)),
        1 => (line, proptest::collection::vec(token(), 0..4))
            .prop_map(|(l, t)| Mutation::InsertLine(l, t.join(","))),
        8 => (line, any::<usize>(), token()).prop_map(|(l, k, t)| Mutation::ReplaceToken(l, k, t)),
        2 => (line, any::<usize>()).prop_map(|(l, k)| Mutation::DeleteToken(l, k)),
        1 => (line, proptest::sample::select(&[',', ' ', '=', '.'][..]), token())
            .prop_map(|(l, c, t)| Mutation::AppendToken(l, c, t)),
        2 => (any::<usize>(), any::<char>()).prop_map(|(i, c)| Mutation::InsertChar(i, c)),
        1 => any::<usize>().prop_map(Mutation::Truncate),
    ]
}

fn is_separator(c: char) -> bool {
    matches!(c, ',' | '=' | '[' | ']' | '{' | '}' | ' ' | '\t')
}

/// The byte ranges of a line's tokens (maximal runs of non-separators).
fn tokens(line: &str) -> Vec<std::ops::Range<usize>> {
    let mut out = Vec::new();
    let mut start = None;
    for (i, c) in line.char_indices() {
        match (is_separator(c), start) {
            (false, None) => start = Some(i),
            (true, Some(s)) => {
                out.push(s..i);
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push(s..line.len());
    }
    out
}

fn apply(text: &str, mutations: &[Mutation]) -> String {
    let mut lines: Vec<String> = text.split('\n').map(str::to_string).collect();
    let mut tail: Option<usize> = None;
    for m in mutations {
        let n = lines.len().max(1);
        if lines.is_empty() {
            lines.push(String::new());
        }
        match m {
            Mutation::DeleteLine(l) => {
                lines.remove(l % n);
            }
            Mutation::DuplicateLine(l) => {
                let copy = lines[l % n].clone();
                lines.insert(l % n, copy);
            }
            Mutation::RepeatLine(l, times) => {
                let copy = lines[l % n].clone();
                let at = l % n;
                lines.splice(at..at, std::iter::repeat_n(copy, *times));
            }
            Mutation::SwapLines(a, b) => lines.swap(a % n, b % n),
            Mutation::InsertLine(l, line) => lines.insert(l % (n + 1), line.clone()),
            Mutation::ReplaceToken(l, k, _) | Mutation::DeleteToken(l, k) => {
                let line = &mut lines[l % n];
                let spans = tokens(line);
                if spans.is_empty() {
                    continue;
                }
                let new = match m {
                    Mutation::ReplaceToken(.., t) => t.as_str(),
                    _ => "",
                };
                line.replace_range(spans[k % spans.len()].clone(), new);
            }
            Mutation::AppendToken(l, sep, t) => {
                let line = &mut lines[l % n];
                line.push(*sep);
                line.push_str(t);
            }
            Mutation::InsertChar(i, c) => {
                let line = &mut lines[i % n];
                let at = line
                    .char_indices()
                    .map(|(b, _)| b)
                    .chain(std::iter::once(line.len()))
                    .nth((i / n) % (line.chars().count() + 1))
                    .unwrap_or(line.len());
                line.insert(at, *c);
            }
            Mutation::Truncate(k) => tail = Some(*k),
        }
    }
    let mut out = lines.join("\n");
    if let Some(k) = tail {
        let chars = out.chars().count();
        let keep = k % (chars + 1);
        let end = out.char_indices().nth(keep).map_or(out.len(), |(b, _)| b);
        out.truncate(end);
    }
    out
}

fn mutations() -> impl Strategy<Value = Vec<Mutation>> {
    proptest::collection::vec(mutation(), 1..5)
}

/// Arbitrary bytes, or text of the characters scenario and CSV files are made of.
fn soup() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        proptest::collection::vec(any::<u8>(), 0..512),
        "[a-z0-9_.=\\[\\]{}\",\n #+-]{0,300}".prop_map(String::into_bytes),
        proptest::collection::vec(token(), 0..40).prop_map(|t| t.join(",").into_bytes()),
    ]
}

#[test]
fn the_seeds_are_valid_inputs() {
    assert_eq!(PROBLEMS.len(), SCENARIOS.len()); // every scenario loads
    for (index, csv) in MEASUREMENT_SEEDS.iter() {
        let problem = &PROBLEMS[*index];
        let data =
            armcal_scenario::dataset_from_bytes(csv.as_bytes(), Path::new("seed.csv"), problem)
                .unwrap_or_else(|e| panic!("{}: {e}", SCENARIOS[*index]));
        assert_eq!(data.rows.len(), 12);
    }
    for csv in POSE_PAIR_SEEDS.iter() {
        armcal_scenario::pose_pairs_from_bytes(csv.as_bytes(), Path::new("seed.csv"))
            .unwrap_or_else(|e| panic!("{e}"));
    }
}

/// Every minimised fuzz finding (`tests/fixtures/fuzz/<target>/*`, `fuzz/README.md`) replayed
/// through its target's checks.
#[test]
fn fuzz_findings_stay_fixed() {
    let dir = root().join("crates/scenario/tests/fixtures/fuzz");
    for target in ["scenario", "measurements", "pose_pairs"] {
        let Ok(entries) = std::fs::read_dir(dir.join(target)) else {
            continue;
        };
        for entry in entries {
            let path = entry.unwrap().path();
            let bytes = std::fs::read(&path).unwrap();
            let result = match target {
                "scenario" => match std::str::from_utf8(&bytes) {
                    Ok(text) => scenario(text),
                    Err(_) => Ok(()),
                },
                "measurements" => match bytes.split_first() {
                    Some((&selector, csv)) => {
                        let problems = &*PROBLEMS;
                        let i = usize::from(selector.wrapping_sub(b'0')) % problems.len();
                        measurements(&problems[i], csv)
                    }
                    None => Ok(()),
                },
                _ => pose_pairs(&bytes),
            };
            if let Err(e) = result {
                panic!("{}: {e}", path.display());
            }
        }
    }
}

proptest! {
    #![proptest_config(config(1024))]

    #[test]
    fn scenario_parser_never_panics_on_arbitrary_bytes(bytes in soup()) {
        scenario(&String::from_utf8_lossy(&bytes))?;
    }

    #[test]
    fn measurement_reader_never_panics_on_arbitrary_bytes(bytes in soup(), which in any::<usize>()) {
        measurements(&PROBLEMS[which % PROBLEMS.len()], &bytes)?;
    }

    #[test]
    fn pose_pair_reader_never_panics_on_arbitrary_bytes(bytes in soup()) {
        pose_pairs(&bytes)?;
    }
}

proptest! {
    #![proptest_config(config(3072))]

    #[test]
    fn scenario_parser_never_panics_on_mutated_scenarios(seed in any::<usize>(), m in mutations()) {
        let seeds = &*SCENARIO_SEEDS;
        scenario(&apply(&seeds[seed % seeds.len()], &m))?;
    }

    #[test]
    fn measurement_reader_never_panics_on_mutated_files(seed in any::<usize>(), m in mutations()) {
        let seeds = &*MEASUREMENT_SEEDS;
        let (index, csv) = &seeds[seed % seeds.len()];
        measurements(&PROBLEMS[*index], apply(csv, &m).as_bytes())?;
    }

    #[test]
    fn pose_pair_reader_never_panics_on_mutated_files(seed in any::<usize>(), m in mutations()) {
        let seeds = &*POSE_PAIR_SEEDS;
        pose_pairs(apply(&seeds[seed % seeds.len()], &m).as_bytes())?;
    }
}

// Findings and the bounds that fix them (`armcal_scenario::limits`, `docs/robustness.md`).

fn zhu2019() -> String {
    std::fs::read_to_string(root().join("scenarios/zhu2019_dual_reinovo.toml")).unwrap()
}

/// The reference scenario with a chain of `n` more fixed frames hanging off the active flange.
fn with_frame_chain(n: usize) -> String {
    let mut text = zhu2019();
    for i in 0..n {
        let parent = match i {
            0 => "active.flange".to_string(),
            i => format!("f{}", i - 1),
        };
        text += &format!(
            "\n[[frames]]\nname = \"f{i}\"\nparent = \"{parent}\"\npose = {{ xyz = [0, 0, 1] }}\n"
        );
    }
    text
}

/// The 1-based line of the first line of `text` that is `line`.
fn line_of(text: &str, line: &str) -> usize {
    text.lines().position(|l| l == line).unwrap() + 1
}

fn load_error(text: &str) -> String {
    match armcal_scenario::from_str(text, Path::new(SCENARIO_PATH), &REGISTRY) {
        Ok(_) => panic!("the scenario loaded"),
        Err(e) => e.to_string(),
    }
}

/// Found by a 20,000-frame chain (880 kB, beyond the fuzzer's input length): the frame graph's
/// cycle check recursed once per frame of the chain and overflowed the stack (an abort, not
/// even a panic). Now the 1025th `[[frames]]` entry is an error at its line.
#[test]
fn a_chain_of_20000_frames_is_an_error_not_a_stack_overflow() {
    let text = with_frame_chain(20_000);
    // The scenario has 3 frames: frames[1024] is f1021, reported at its `[[frames]]`.
    let line = line_of(&text, "name = \"f1021\"") - 1;
    assert_eq!(
        load_error(&text),
        format!(
            "{SCENARIO_PATH}:{line}:1: key `frames[1024]`: too many frames: a scenario declares at most 1024"
        )
    );
}

/// The most frames a scenario may declare, in one chain, build (on a test thread's 2 MiB
/// stack).
#[test]
fn a_chain_of_1024_frames_loads() {
    let scenario =
        armcal_scenario::from_str(&with_frame_chain(1021), Path::new(SCENARIO_PATH), &REGISTRY)
            .unwrap_or_else(|e| panic!("{e}"));
    assert!(scenario.problem.system.graph.frame("f1020").is_ok());
}

#[test]
fn too_many_robots_links_blocks_and_solvers_are_errors_at_the_first_entry_past_the_bound() {
    // Links: 7 rows, then 58 more, the 65th on its own line.
    let text = zhu2019();
    let first = "  { model = \"dh\",     alpha = 89.97,  a = 105.9, d = 136.5, theta = -0.15,  limits = [-170, 170] },";
    let extra = "  { model = \"dh\", alpha = 0, a = 1, d = 0, theta = 0 },\n".repeat(58);
    let text = text.replacen(first, &format!("{first}\n{}", extra.trim_end()), 1);
    let line = line_of(&text, first) + 64;
    assert_eq!(
        load_error(&text),
        format!(
            "{SCENARIO_PATH}:{line}:3: key `robots[0].links[64]`: too many links: a robot has at most 64 (rows base → flange), `active` has 65"
        )
    );

    let robot = "\n[[robots]]\nname = \"r{i}\"\nlinks = [{ model = \"dh\", alpha = 0, a = 1, d = 0, theta = 0 }]\n";
    let mut text = zhu2019();
    for i in 0..63 {
        text += &robot.replace("{i}", &i.to_string());
    }
    let line = line_of(&text, "name = \"r62\"") - 1;
    assert_eq!(
        load_error(&text),
        format!(
            "{SCENARIO_PATH}:{line}:1: key `robots[64]`: too many robots: a scenario declares at most 64"
        )
    );

    let mut text = zhu2019();
    for _ in 0..64 {
        text += "\n[[solvers]]\nname = \"lm\"\n";
    }
    let e = load_error(&text);
    assert!(
        e.contains(": key `solvers[64]`: too many solvers: a scenario declares at most 64"),
        "{e}"
    );

    let mut text = zhu2019();
    for i in 0..256 {
        text += &format!("\n[[constraints]]\nname = \"b{i}\"\ntype = \"optical_axis\"\n");
    }
    let line = line_of(&text, "name = \"b255\"") - 1;
    assert_eq!(
        load_error(&text),
        format!(
            "{SCENARIO_PATH}:{line}:1: key `constraints[256]`: too many constraint blocks: a scenario declares at most 256"
        )
    );
}

/// A simulation of 10¹⁸ stops or attempts would run for ever: the sizes are bounded where
/// they are written.
#[test]
fn giant_simulations_are_errors_at_their_key() {
    let text = zhu2019();
    let set = |key: &str, value: &str| {
        let line = text
            .lines()
            .find(|l| l.starts_with(&format!("{key} = ")))
            .unwrap_or_else(|| panic!("no `{key}` in the reference scenario"));
        let edited = text.replacen(line, &format!("{key} = {value}"), 1);
        (
            line_of(&edited, &format!("{key} = {value}")),
            load_error(&edited),
        )
    };
    let (line, e) = set("constraints", "9223372036854775807");
    assert_eq!(
        e,
        format!(
            "{SCENARIO_PATH}:{line}:1: key `simulation.constraints`: expected at most 1000000, got 9223372036854775807"
        )
    );
    let (line, e) = set("points_per_constraint", "1000000");
    assert_eq!(
        e,
        format!(
            "{SCENARIO_PATH}:{line}:1: key `simulation.points_per_constraint`: 7 constraints × 1000000 points_per_constraint = 7000000 stops: expected at most 1000000 stops in one simulation"
        )
    );
    let mut text = zhu2019();
    text = text.replacen(
        "[simulation]\n",
        "[simulation]\nmax_attempts = 1000000000000\n",
        1,
    );
    let line = line_of(&text, "max_attempts = 1000000000000");
    assert_eq!(
        load_error(&text),
        format!(
            "{SCENARIO_PATH}:{line}:1: key `simulation.max_attempts`: expected at least 1 and at most 100000000, got 1000000000000"
        )
    );
}
