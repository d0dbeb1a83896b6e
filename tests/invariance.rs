//! Invariances every solver owes its user (issue 11, item 2).
//!
//! 1. **Order.** The rows of a data file, the ids of its virtual constraints (lines) and the
//!    order of a scenario's constraint blocks are bookkeeping: permuting any of them changes no
//!    estimate by more than 1e-9 relative. Checked for every `[[solvers]]` entry of the shipped
//!    scenarios — between them every registered solver — on the scenario's own simulated data.
//!    Two kinds of solver are held to what they can promise instead, each explained where it
//!    is tested:
//!    - `daniilidis` orients the motion of each pair of stops by the order of the rows, and its
//!      normal matrix is not even in the motion: the order is part of its input by design
//!      ([`ORDER_DEPENDENT`], [`order_dependent_closed_forms_depend_on_the_order_only_through_the_noise`]);
//!    - the solvers of several blocks (`lm`, `pairwise`, `posegraph` on three arms) stop on
//!      their step tests at points that move with the rounding of the sums, by up to ~2e-9
//!      relative (1e-5 σ): they are held to 1e-4 of each standard deviation
//!      ([`Fixture::tolerance`]).
//!
//!    The same for the hand-eye maximum likelihood of `armcal handeye` (a library function,
//!    not a registered solver), on the stops of a random scene.
//! 2. **Units.** The same scenario written in metres and radians instead of millimetres and
//!    degrees is the same problem: the same SI system, the same simulated data, the same
//!    calibrated transforms (1e-9 relative).
//!
//! Permutations are drawn by proptest with a fixed ChaCha seed and a fixed, small case count
//! (each case is a solve per solver); block orders are enumerated exhaustively. With
//! `--nocapture` each test prints the largest difference it saw per scenario and solver.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::Instant;

use armcal::geometry::{Iso3, se3};
use armcal::problem::{Dataset, Problem, SolveReport, Units};
use armcal::scenario::Scenario;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, RngSeed, TestCaseError, TestRunner};

/// The seed of every property below.
const SEED: u64 = 0x11_0002;

/// The invariance tolerance, relative to each quantity's magnitude.
const RELATIVE: f64 = 1e-9;

/// The tolerance of the solvers of several blocks, in standard deviations of the estimate
/// (see [`Fixture::tolerance`]).
const SIGMA_FRACTION: f64 = 1e-4;

/// The magnitude below which a length counts as this (m) and an angle as this (rad) when
/// forming a relative difference: differences of quantities near zero are measured against
/// the scale of the cell, not against the quantity itself.
const LENGTH_FLOOR: f64 = 1e-3;
const ANGLE_FLOOR: f64 = 1.0;

fn config(cases: u32) -> Config {
    Config {
        cases,
        rng_algorithm: RngAlgorithm::ChaCha,
        rng_seed: RngSeed::Fixed(SEED),
        failure_persistence: None,
        ..Config::default()
    }
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn scenario_path(name: &str) -> PathBuf {
    root().join(format!("scenarios/{name}.toml"))
}

fn table(name: &str) -> toml::Table {
    toml::from_str(&std::fs::read_to_string(scenario_path(name)).unwrap()).unwrap()
}

fn build(path: &Path, table: &toml::Table) -> Scenario {
    let text = toml::to_string(table).unwrap();
    armcal::scenario::from_str(&text, path, &armcal::default_registry().unwrap())
        .unwrap_or_else(|e| panic!("{e}\n{text}"))
}

fn measurements(scenario: &Scenario) -> Dataset {
    armcal::pipeline::simulate(scenario)
        .unwrap()
        .measurements
        .dataset
}

// ---------------------------------------------------------------------------------------
// Comparing two solves.

/// The largest relative difference between two estimates of the same problem: over every
/// unknown transform, the rotation angle between them (rad, against [`ANGLE_FLOOR`]) and the
/// translation difference against the translation's norm (floored at [`LENGTH_FLOOR`]), and
/// over every kinematic parameter (the robots' whole tables), the difference against the
/// parameter's magnitude, with the name of the worst quantity.
fn difference(problem: &Problem, a: &SolveReport, b: &SolveReport) -> (f64, String) {
    let mut worst = (0.0, String::from("nothing"));
    let mut note = |d: f64, what: String| {
        if d > worst.0 || d.is_nan() {
            worst = (d, what);
        }
    };
    for (u, (ta, tb)) in problem
        .system
        .unknowns
        .iter()
        .zip(a.values.unknowns.iter().zip(&b.values.unknowns))
    {
        note(
            (ta.rotation.inverse() * tb.rotation).angle() / ANGLE_FLOOR,
            format!("{} rotation", u.name),
        );
        let (pa, pb) = (ta.translation.vector, tb.translation.vector);
        note(
            (pa - pb).norm() / pa.norm().max(pb.norm()).max(LENGTH_FLOOR),
            format!("{} translation", u.name),
        );
    }
    for (r, (ca, cb)) in a.values.chains.iter().zip(&b.values.chains).enumerate() {
        let names = ca.parameter_names();
        let kinds = ca.parameters();
        for (k, (pa, pb)) in ca
            .parameter_values()
            .into_iter()
            .zip(cb.parameter_values())
            .enumerate()
        {
            let floor = if kinds[k].1.is_length() {
                LENGTH_FLOOR
            } else {
                ANGLE_FLOOR
            };
            note(
                (pa - pb).abs() / pa.abs().max(pb.abs()).max(floor),
                format!("{} {}", problem.system.robots[r].name, names[k]),
            );
        }
    }
    worst
}

/// What the two solves report besides the numbers: the status and the names of the
/// unobservable directions (as a set).
fn verdict(report: &SolveReport) -> (String, Vec<String>) {
    let mut names: Vec<String> = report
        .unobservable
        .iter()
        .map(|u| u.parameter.clone())
        .collect();
    names.sort();
    (format!("{:?}", report.status), names)
}

/// The largest change of a determined coordinate in units of its standard deviation, and the
/// largest relative change of a coordinate without one (held: unobservable or a gauge), over
/// every unknown transform: the right-tangent difference `Log(a⁻¹·b)` coordinate by
/// coordinate, named as the solvers name them (`camera.rot_x`, `r1.base.pos_z`).
fn sigma_difference(
    problem: &Problem,
    a: &SolveReport,
    b: &SolveReport,
    sigmas: &[(String, f64)],
) -> ((f64, String), (f64, String)) {
    let (mut in_sigma, mut held) = ((0.0, String::new()), (0.0, String::new()));
    for (u, (ta, tb)) in problem
        .system
        .unknowns
        .iter()
        .zip(a.values.unknowns.iter().zip(&b.values.unknowns))
    {
        let d = se3::minus(tb, ta);
        for (k, axis) in ["rot_x", "rot_y", "rot_z", "pos_x", "pos_y", "pos_z"]
            .iter()
            .enumerate()
        {
            let name = format!("{}.{axis}", u.name);
            let (ratio, worst) = match sigmas.iter().find(|(n, _)| *n == name) {
                Some((_, sigma)) => (d[k].abs() / sigma, &mut in_sigma),
                None if k < 3 => (d[k].abs() / ANGLE_FLOOR, &mut held),
                None => (
                    d[k].abs() / ta.translation.vector.norm().max(LENGTH_FLOOR),
                    &mut held,
                ),
            };
            if ratio > worst.0 || ratio.is_nan() {
                *worst = (ratio, name);
            }
        }
    }
    (in_sigma, held)
}

/// How close two solves must be.
#[derive(Clone, Copy)]
enum Tolerance<'a> {
    /// [`RELATIVE`] for every quantity ([`difference`]).
    Relative,
    /// [`SIGMA_FRACTION`] of the standard deviation for every determined coordinate of the
    /// unknown transforms, [`RELATIVE`] for the held ones ([`sigma_difference`]).
    Sigma(&'a [(String, f64)]),
}

/// The largest differences seen per fixture and solver, for the summary a test prints
/// (`--nocapture`): relative, and in standard deviations where the criterion is those.
#[derive(Default)]
struct Record(std::sync::Mutex<std::collections::BTreeMap<String, [(f64, String); 2]>>);

impl Record {
    fn note(&self, key: String, which: usize, d: f64, quantity: &str) {
        let mut map = self.0.lock().unwrap();
        let entry = &mut map.entry(key).or_default()[which];
        if d >= entry.0 {
            *entry = (d, quantity.to_string());
        }
    }

    fn print(&self, title: &str) {
        self.print_as(title, ["relative", "σ"]);
    }

    fn print_as(&self, title: &str, units: [&str; 2]) {
        let map = self.0.lock().unwrap();
        let lines: Vec<String> = map
            .iter()
            .map(|(k, [(d, q), (s, qs)])| {
                let sigma = if qs.is_empty() {
                    String::new()
                } else {
                    format!("; {s:.1e} {} ({qs})", units[1])
                };
                format!("  {k}: {d:.1e} {} ({q}){sigma}", units[0])
            })
            .collect();
        eprintln!("{title}, largest difference:\n{}", lines.join("\n"));
    }
}

#[allow(clippy::too_many_arguments)]
fn same_solve(
    what: &str,
    problem: &Problem,
    base: &SolveReport,
    other: &SolveReport,
    tolerance: Tolerance<'_>,
    record: &Record,
    key: &str,
) -> Result<(), TestCaseError> {
    let key = format!("{key}, {}", base.solver);
    let (d, quantity) = difference(problem, base, other);
    record.note(key.clone(), 0, d, &quantity);
    match tolerance {
        Tolerance::Relative => prop_assert!(
            d <= RELATIVE,
            "{what}, {}: {quantity} differs by {d:e} relative (tolerance {RELATIVE:e})",
            base.solver
        ),
        Tolerance::Sigma(sigmas) => {
            let ((s, determined), (h, held)) = sigma_difference(problem, base, other, sigmas);
            record.note(key, 1, s, &determined);
            prop_assert!(
                s <= SIGMA_FRACTION,
                "{what}, {}: {determined} moves by {s:e} of its standard deviation (tolerance \
                 {SIGMA_FRACTION:e}; {quantity}: {d:e} relative)",
                base.solver
            );
            prop_assert!(
                h <= RELATIVE,
                "{what}, {}: the held coordinate {held} moves by {h:e} relative",
                base.solver
            );
        }
    }
    prop_assert_eq!(
        verdict(base),
        verdict(other),
        "{}, {}: status or unobservable directions differ",
        what,
        base.solver
    );
    Ok(())
}

// ---------------------------------------------------------------------------------------
// The permutations.

/// The rows in the order `perm` (row `i` of the result is row `perm[i]`).
fn reorder_rows(data: &Dataset, perm: &[usize]) -> Dataset {
    Dataset {
        rows: perm.iter().map(|&i| data.rows[i].clone()).collect(),
        source: None,
    }
}

/// Each block's line ids relabelled by a bijection of that block's ids, rows left in place:
/// `ids[b]` are the block's ids in increasing order, `images[b]` a permutation of them.
fn relabel_lines(data: &Dataset, ids: &[Vec<u32>], images: &[Vec<u32>]) -> Dataset {
    let mut out = data.clone();
    for row in &mut out.rows {
        let k = ids[row.block].binary_search(&row.line).unwrap();
        row.line = images[row.block][k];
    }
    out
}

fn line_ids(data: &Dataset, blocks: usize) -> Vec<Vec<u32>> {
    (0..blocks)
        .map(|b| {
            let mut ids: Vec<u32> = data
                .rows
                .iter()
                .filter(|r| r.block == b)
                .map(|r| r.line)
                .collect();
            ids.sort_unstable();
            ids.dedup();
            ids
        })
        .collect()
}

fn permutation(n: usize) -> impl Strategy<Value = Vec<usize>> {
    Just((0..n).collect::<Vec<usize>>()).prop_shuffle()
}

/// A permutation of each block's line ids.
fn id_permutations(ids: &[Vec<u32>]) -> impl Strategy<Value = Vec<Vec<u32>>> + use<> {
    ids.iter()
        .map(|v| Just(v.clone()).prop_shuffle())
        .collect::<Vec<_>>()
}

/// Every permutation of `0..n` (n ≤ 4 here).
fn all_permutations(n: usize) -> Vec<Vec<usize>> {
    if n == 0 {
        return vec![vec![]];
    }
    let mut out = Vec::new();
    for p in all_permutations(n - 1) {
        for k in 0..=p.len() {
            let mut q = p.clone();
            q.insert(k, n - 1);
            out.push(q);
        }
    }
    out
}

// ---------------------------------------------------------------------------------------
// The scenarios.

/// One scenario with its simulated data and a reference solve per `[[solvers]]` entry.
struct Fixture {
    name: &'static str,
    table: toml::Table,
    scenario: Scenario,
    data: Dataset,
    reports: Vec<SolveReport>,
    /// The standard deviation of every determined coordinate, from the joint solve (`lm`), for
    /// the scenarios of several blocks.
    sigmas: Option<Vec<(String, f64)>>,
}

impl Fixture {
    fn new(name: &'static str, edit: impl FnOnce(&mut toml::Table)) -> Fixture {
        let mut table = table(name);
        edit(&mut table);
        let scenario = build(&scenario_path(name), &table);
        let data = measurements(&scenario);
        let started = Instant::now();
        let reports = solve_all(&scenario, &data);
        eprintln!(
            "{name}: {} rows, {} solvers in {:.2} s",
            data.rows.len(),
            reports.len(),
            started.elapsed().as_secs_f64()
        );
        let sigmas = (scenario.problem.constraints.len() > 1).then(|| {
            let k = scenario
                .solvers
                .iter()
                .position(|e| e.name == "lm")
                .unwrap();
            reports[k].standard_deviations.clone()
        });
        Fixture {
            name,
            table,
            scenario,
            data,
            reports,
            sigmas,
        }
    }

    /// How close a reordered solve must come to the reference one: 1e-9 relative, except for
    /// the solvers of several blocks (`lm` from `posegraph`, `pairwise`, `posegraph`), which
    /// are held to 1e-4 of each determined coordinate's standard deviation (that of the joint
    /// `lm` solve) and to 1e-9 relative for the held (unobservable, gauge) coordinates.
    ///
    /// They do not reach 1e-9 relative for every order: in 30 random row orders of each
    /// three-arm scenario the largest changes were 2.4e-9 relative (`pairwise`, `r1.laser`
    /// translation, three_arm_mixed) and 1.0e-5 σ (`pairwise`, `r2.base.pos_z`,
    /// three_arm_ring); `posegraph` 1.9e-9 / 6.9e-6 σ, `lm` from `posegraph` 2.0e-9 /
    /// 8.7e-7 σ. Every single-block solver stayed below 7e-11 relative. The diagnosis: the
    /// changes are where the least squares stop, not a different answer. Each stage (each
    /// block's `lm` refinement, whose σ for a composite only one block sees is far larger than
    /// the joint one; the fusion; the joint `lm`) ends on its step test, 1e-6 of its standard
    /// deviation, and the order of the sums changes the rounding and with it the last
    /// iterate. E.g. `posegraph` on three_arm_mixed takes five steps of ~1e-5 σ at a cost
    /// constant to 17 digits before its step falls below 1e-6 σ (9.06e-7), while some orders
    /// converge in 7 iterations to a point 4e-12 m away. Tightening the joint `lm`'s
    /// `step_tolerance` to 1e-12 leaves its spread unchanged (it then stops on
    /// `predicted_decrease` at the same points); the block and fusion stages have no setting.
    fn tolerance(&self) -> Tolerance<'_> {
        match &self.sigmas {
            Some(s) => Tolerance::Sigma(s),
            None => Tolerance::Relative,
        }
    }

    fn problem(&self) -> &Problem {
        &self.scenario.problem
    }

    fn blocks(&self) -> usize {
        self.problem().constraints.len()
    }
}

fn solve_all(scenario: &Scenario, data: &Dataset) -> Vec<SolveReport> {
    scenario
        .solvers
        .iter()
        .map(|entry| {
            entry
                .solver
                .solve(&scenario.problem, data, &scenario.problem.system.nominal)
                .unwrap_or_else(|e| panic!("{}: {e}", entry.solver.label()))
        })
        .collect()
}

/// The closed forms whose estimate depends on the order of the stops by design: `daniilidis`
/// accumulates the motion of every pair of stops `i < j` as `A_j⁻¹·A_i` — oriented by the
/// order of the rows — and its normal matrix `Σ DᵀD`, `D = L(q_A) − R(q_B)`, is not even in
/// the motion: the inverse motion has `D` replaced by `Dᵀ` (`L(q*) = L(q)ᵀ`). `tsai` (the
/// scatter of the stops' quaternions) and `park` (`Σ β·αᵀ`, even in the motion) are not in
/// the list: they use every pair too (`plugins/handeye/src/axxb.rs`, `pairs`), and are held
/// to 1e-9 like every other solver.
const ORDER_DEPENDENT: [&str; 1] = ["daniilidis"];

fn is_order_dependent(entry: &armcal::scenario::SolverEntry) -> bool {
    ORDER_DEPENDENT.contains(&entry.name.as_str())
}

fn fixtures() -> &'static [Fixture] {
    static FIXTURES: OnceLock<Vec<Fixture>> = OnceLock::new();
    FIXTURES.get_or_init(|| {
        vec![
            Fixture::new("zhu2019_dual_reinovo", |t| {
                // The paper's solver and lm on the same data.
                let solvers: toml::Table = toml::from_str(
                    "[[solvers]]\nname = \"zhu2019\"\nepsilon_r = 1e-12\nmax_iterations = 100\n\
                     [[solvers]]\nname = \"lm\"\n",
                )
                .unwrap();
                t.insert("solvers".into(), solvers["solvers"].clone());
            }),
            Fixture::new("axxb_dual_reinovo", |_| {}),
            Fixture::new("axyb_dual_reinovo", |_| {}),
            Fixture::new("axbycz_dual_reinovo", |_| {}),
            Fixture::new("laser_line_dual_reinovo", |_| {}),
            Fixture::new("three_arm_mixed", |_| {}),
            Fixture::new("three_arm_ring", |_| {}),
        ]
    })
}

/// The registered solvers the fixtures run: all of them.
#[test]
fn the_fixtures_run_every_registered_solver() {
    let registry = armcal::default_registry().unwrap();
    let run: std::collections::BTreeSet<&str> = fixtures()
        .iter()
        .flat_map(|f| f.scenario.solvers.iter().map(|e| e.name.as_str()))
        .collect();
    let missing: Vec<&str> = registry
        .solver_names()
        .filter(|n| !run.contains(n))
        .collect();
    assert!(
        missing.is_empty(),
        "solvers no invariance test runs: {missing:?}"
    );
}

// ---------------------------------------------------------------------------------------
// Order.

/// Solves `data` (a reordering of the fixture's) with every solver of `scenario` and compares
/// each with the fixture's reference solve.
fn check_reordered(
    fixture: &Fixture,
    scenario: &Scenario,
    data: &Dataset,
    what: &str,
    skip: impl Fn(&armcal::scenario::SolverEntry) -> bool,
    record: &Record,
) -> Result<(), TestCaseError> {
    for (entry, base) in scenario.solvers.iter().zip(&fixture.reports) {
        if skip(entry) {
            continue;
        }
        let report = entry
            .solver
            .solve(&scenario.problem, data, &scenario.problem.system.nominal)
            .map_err(|e| TestCaseError::fail(format!("{what}, {}: {e}", entry.solver.label())))?;
        same_solve(
            &format!("{} ({what})", fixture.name),
            &scenario.problem,
            base,
            &report,
            fixture.tolerance(),
            record,
            fixture.name,
        )?;
    }
    Ok(())
}

/// Shuffling the rows (every solver except [`ORDER_DEPENDENT`]).
#[test]
fn permuting_the_rows_changes_no_estimate() {
    let record = Record::default();
    for f in fixtures() {
        let mut runner = TestRunner::new(config(4));
        runner
            .run(&permutation(f.data.rows.len()), |perm| {
                let data = reorder_rows(&f.data, &perm);
                check_reordered(
                    f,
                    &f.scenario,
                    &data,
                    "rows permuted",
                    is_order_dependent,
                    &record,
                )
            })
            .unwrap_or_else(|e| panic!("{}: {e}", f.name));
    }
    record.print("rows permuted");
}

/// Relabelling the virtual constraints of every block by a permutation of their ids, the rows
/// left where they are (every solver).
#[test]
fn relabelling_the_virtual_constraints_changes_no_estimate() {
    let record = Record::default();
    for f in fixtures() {
        let ids = line_ids(&f.data, f.blocks());
        let mut runner = TestRunner::new(config(4));
        runner
            .run(&id_permutations(&ids), |images| {
                let data = relabel_lines(&f.data, &ids, &images);
                check_reordered(
                    f,
                    &f.scenario,
                    &data,
                    "line ids permuted",
                    |_| false,
                    &record,
                )
            })
            .unwrap_or_else(|e| panic!("{}: {e}", f.name));
    }
    record.print("line ids permuted");
}

/// Both at once: the rows shuffled and the ids relabelled, so that the lines also arrive in
/// another order (every solver except [`ORDER_DEPENDENT`]).
#[test]
fn permuting_rows_and_lines_together_changes_no_estimate() {
    let record = Record::default();
    for f in fixtures() {
        let ids = line_ids(&f.data, f.blocks());
        let mut runner = TestRunner::new(config(3));
        runner
            .run(
                &(permutation(f.data.rows.len()), id_permutations(&ids)),
                |(perm, images)| {
                    let data = relabel_lines(&reorder_rows(&f.data, &perm), &ids, &images);
                    check_reordered(
                        f,
                        &f.scenario,
                        &data,
                        "rows and ids permuted",
                        is_order_dependent,
                        &record,
                    )
                },
            )
            .unwrap_or_else(|e| panic!("{}: {e}", f.name));
    }
    record.print("rows and ids permuted");
}

/// The scenario with its `[[constraints]]` blocks in the order `perm` (block `i` of the new
/// scenario is block `perm[i]` of the old), and the data with each row's block renumbered.
fn reorder_blocks(f: &Fixture, perm: &[usize]) -> (Scenario, Dataset) {
    let mut table = f.table.clone();
    let blocks = table["constraints"].as_array().unwrap().clone();
    let reordered: Vec<toml::Value> = perm.iter().map(|&i| blocks[i].clone()).collect();
    table.insert("constraints".into(), toml::Value::Array(reordered));
    let scenario = build(&scenario_path(f.name), &table);
    let mut new_index = vec![0; perm.len()];
    for (new, &old) in perm.iter().enumerate() {
        new_index[old] = new;
        assert_eq!(
            scenario.problem.constraints[new].name,
            f.problem().constraints[old].name
        );
    }
    let mut data = f.data.clone();
    for row in &mut data.rows {
        row.block = new_index[row.block];
    }
    (scenario, data)
}

/// Every order of the blocks of the multi-block scenarios (every solver).
#[test]
fn permuting_the_blocks_changes_no_estimate() {
    let record = Record::default();
    let mut checked = 0;
    for f in fixtures().iter().filter(|f| f.blocks() > 1) {
        for perm in all_permutations(f.blocks()).into_iter().skip(1) {
            let (scenario, data) = reorder_blocks(f, &perm);
            // The simulation keys its streams by block name: the reordered scenario simulates
            // the same rows, renumbered.
            let simulated = measurements(&scenario);
            let mut renumbered = simulated.rows.clone();
            renumbered.sort_by_key(|r| (r.block, r.line));
            let mut expected = data.rows.clone();
            expected.sort_by_key(|r| (r.block, r.line));
            assert!(
                renumbered == expected,
                "{}: blocks {perm:?} simulate other data",
                f.name
            );
            let what = format!("blocks {perm:?}");
            check_reordered(f, &scenario, &data, &what, |_| false, &record)
                .unwrap_or_else(|e| panic!("{}: {e}", f.name));
            checked += 1;
        }
    }
    record.print("blocks permuted");
    assert!(checked >= 10, "{checked} block orders checked");
}

/// What the order-dependent closed forms ([`ORDER_DEPENDENT`]) do guarantee, on the AX = XB
/// scenario: (a) on noise-free data every order gives the same estimate (1e-9), since every
/// motion then satisfies `A·X = X·B` exactly whichever way it is oriented; (b) on the
/// scenario's noisy data another order gives another estimate of the same truth, which moves by
/// a fraction of the noise of one measurement: below a fifth of the stated σ (0.05° and
/// 0.3 mm per axis), i.e. 0.01° and 0.06 mm (`daniilidis` moves by up to 0.0004° and 0.013 mm).
#[test]
fn order_dependent_closed_forms_depend_on_the_order_only_through_the_noise() {
    let noisy = fixtures()
        .iter()
        .find(|f| f.name == "axxb_dual_reinovo")
        .unwrap();
    let mut exact_table = noisy.table.clone();
    let block = exact_table["constraints"].as_array_mut().unwrap()[0]
        .as_table_mut()
        .unwrap();
    let sigma_rotation = block["sigma_rotation"].as_float().unwrap().to_radians();
    let sigma_position = block["sigma_position"].as_float().unwrap() * 1e-3;
    let sim = block["simulation"].as_table_mut().unwrap();
    sim.insert("rotation_noise".into(), 0.0.into());
    sim.insert("position_noise".into(), 0.0.into());
    let exact = build(&scenario_path(noisy.name), &exact_table);
    let exact_data = measurements(&exact);
    let exact_reports = solve_all(&exact, &exact_data);
    let problem = noisy.problem();
    let solve = |k: usize, s: &Scenario, data: &Dataset| {
        s.solvers[k]
            .solver
            .solve(&s.problem, data, &s.problem.system.nominal)
            .unwrap()
    };
    let (exact_record, noisy_moves) = (Record::default(), Record::default());
    let mut checked = 0;
    let mut runner = TestRunner::new(config(6));
    runner
        .run(&permutation(noisy.data.rows.len()), |perm| {
            for (k, entry) in noisy.scenario.solvers.iter().enumerate() {
                if !is_order_dependent(entry) {
                    continue;
                }
                let report = solve(k, &exact, &reorder_rows(&exact_data, &perm));
                same_solve(
                    "axxb_dual_reinovo (noise-free, rows permuted)",
                    &exact.problem,
                    &exact_reports[k],
                    &report,
                    Tolerance::Relative,
                    &exact_record,
                    "noise-free",
                )?;
                let report = solve(k, &noisy.scenario, &reorder_rows(&noisy.data, &perm));
                for (u, (ta, tb)) in problem.system.unknowns.iter().zip(
                    noisy.reports[k]
                        .values
                        .unknowns
                        .iter()
                        .zip(&report.values.unknowns),
                ) {
                    let rot = (ta.rotation.inverse() * tb.rotation).angle() / sigma_rotation;
                    let pos =
                        (ta.translation.vector - tb.translation.vector).norm() / sigma_position;
                    let key = format!("{}, {}", entry.name, u.name);
                    noisy_moves.note(key.clone(), 0, rot, "rotation");
                    noisy_moves.note(key, 1, pos, "position");
                    prop_assert!(
                        rot < 0.2 && pos < 0.2,
                        "{}: a permutation moves {} by {rot:.3} σ in rotation, {pos:.3} σ in \
                         position (a measurement's σ)",
                        entry.name,
                        u.name
                    );
                }
            }
            Ok(())
        })
        .unwrap();
    checked += noisy
        .scenario
        .solvers
        .iter()
        .filter(|e| is_order_dependent(e))
        .count();
    assert_eq!(
        checked,
        ORDER_DEPENDENT.len(),
        "every order-dependent solver is checked"
    );
    exact_record.print("axxb noise-free, rows permuted");
    noisy_moves.print_as(
        "axxb noisy, rows permuted: the estimate moves by",
        ["σ of a measurement", "σ of a measurement"],
    );
}

/// The hand-eye maximum likelihood of `armcal handeye` (`armcal_handeye::ml`: the pose-file
/// path, not a registered solver; in scenarios `lm` is the maximum likelihood) on a random
/// scene of 20 noisy stops (1°/1 mm on both streams), with its default options: permuting the
/// stops changes neither `X` nor `Y` by more than 1e-9 relative.
#[test]
fn permuting_the_stops_of_the_hand_eye_maximum_likelihood_changes_no_estimate() {
    use armcal::handeye::{ml, testing};
    let (robot, camera, _, _) = testing::random_scene(20, 11);
    let sigma = ml::Sigma {
        rot: 1f64.to_radians(),
        pos: 1e-3,
    };
    let (robot, camera) = testing::noisy(&robot, &camera, 11, sigma, sigma);
    let options = ml::Options::default();
    let base = ml::axyb(&robot, &camera, &options).unwrap();
    let record = Record::default();
    let mut runner = TestRunner::new(config(8));
    runner
        .run(&permutation(robot.len()), |perm| {
            let r: Vec<Iso3> = perm.iter().map(|&i| robot[i]).collect();
            let c: Vec<Iso3> = perm.iter().map(|&i| camera[i]).collect();
            let report = ml::axyb(&r, &c, &options).unwrap();
            prop_assert_eq!(report.status, base.status);
            for (name, ta, tb) in [("X", &base.x, &report.x), ("Y", &base.y, &report.y)] {
                let rot = (ta.rotation.inverse() * tb.rotation).angle() / ANGLE_FLOOR;
                let (pa, pb) = (ta.translation.vector, tb.translation.vector);
                let pos = (pa - pb).norm() / pa.norm().max(LENGTH_FLOOR);
                record.note(name.into(), 0, rot.max(pos), "rotation or translation");
                prop_assert!(
                    rot.max(pos) <= RELATIVE,
                    "{name}: {rot:e} rad, {pos:e} relative"
                );
            }
            Ok(())
        })
        .unwrap();
    record.print("hand-eye maximum likelihood, stops permuted");
}

// ---------------------------------------------------------------------------------------
// Units.

/// A number of the file in its length unit, its angle unit, or neither.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Dim {
    Length,
    Angle,
    Unitless,
}

/// Converts every number of `value` (a number or nested arrays of numbers) by `dim`.
fn convert(value: &mut toml::Value, dim: Dim, from: &Units) {
    match value {
        toml::Value::Array(a) => a.iter_mut().for_each(|v| convert(v, dim, from)),
        toml::Value::Integer(i) => {
            let x = *i as f64;
            *value = toml::Value::Float(scale(x, dim, from));
        }
        toml::Value::Float(x) => *x = scale(*x, dim, from),
        other => panic!("not a number: {other:?}"),
    }
}

fn scale(x: f64, dim: Dim, from: &Units) -> f64 {
    match dim {
        Dim::Length => from.length_to_si(x),
        Dim::Angle => from.angle_to_si(x),
        Dim::Unitless => x,
    }
}

/// Converts the keys of `table` by `keys` (key → dimension); a key not listed is an error,
/// so that a key this converter does not know cannot slip through unconverted.
fn convert_keys(table: &mut toml::Table, keys: &[(&str, Dim)], from: &Units, at: &str) {
    for (key, value) in table.iter_mut() {
        let Some((_, dim)) = keys.iter().find(|(k, _)| k == key) else {
            panic!("{at}.{key}: this converter does not know the key");
        };
        if *dim == Unitless {
            continue;
        }
        convert(value, *dim, from);
    }
}

fn tables<'a>(value: &'a mut toml::Value) -> Box<dyn Iterator<Item = &'a mut toml::Table> + 'a> {
    match value {
        toml::Value::Array(a) => Box::new(a.iter_mut().map(|v| v.as_table_mut().unwrap())),
        toml::Value::Table(t) => Box::new(std::iter::once(t)),
        other => panic!("not a table: {other:?}"),
    }
}

use Dim::{Angle, Length, Unitless};

/// The scenario `table` (in `from` units) rewritten in metres and radians: every number that
/// docs/scenario-format.md and the constraint pages give a unit converted, the `[units]`
/// table replaced. Every key must be known here.
fn in_metres_and_radians(table: &toml::Table, from: &Units) -> toml::Table {
    let mut t = table.clone();
    t.insert(
        "units".into(),
        toml::Value::Table(toml::from_str("length = \"m\"\nangle = \"rad\"").unwrap()),
    );
    for robot in tables(t.get_mut("robots").unwrap()) {
        for link in tables(robot.get_mut("links").unwrap()) {
            let prismatic = link.get("joint").and_then(|j| j.as_str()) == Some("prismatic");
            let limits = if prismatic { Length } else { Angle };
            convert_keys(
                link,
                &[
                    ("model", Unitless),
                    ("joint", Unitless),
                    ("alpha", Angle),
                    ("a", Length),
                    ("d", Length),
                    ("theta", Angle),
                    ("beta", Angle),
                    ("limits", limits),
                ],
                from,
                "robots.links",
            );
        }
        if let Some(calibrate) = robot.get_mut("calibrate") {
            for entry in tables(calibrate) {
                if let Some(prior) = entry.get_mut("prior") {
                    convert_keys(
                        prior.as_table_mut().unwrap(),
                        &[("angle", Angle), ("length", Length)],
                        from,
                        "robots.calibrate.prior",
                    );
                }
                for key in entry.keys() {
                    assert!(
                        ["links", "parameters", "prior"].contains(&key.as_str()),
                        "{key}"
                    );
                }
            }
        }
        for key in robot.keys() {
            assert!(
                ["name", "links", "calibrate"].contains(&key.as_str()),
                "{key}"
            );
        }
    }
    for frame in tables(t.get_mut("frames").unwrap()) {
        if let Some(pose) = frame.get_mut("pose").and_then(|p| p.as_table_mut()) {
            if let Some(matrix) = pose.get_mut("matrix").and_then(|m| m.as_array_mut()) {
                for row in matrix.iter_mut().take(3) {
                    convert(&mut row.as_array_mut().unwrap()[3], Length, from);
                }
            }
            convert_keys(
                pose,
                &[
                    ("xyz", Length),
                    ("rpy", Angle),
                    ("quat_wxyz", Unitless),
                    ("matrix", Unitless),
                ],
                from,
                "frames.pose",
            );
        }
        if let Some(prior) = frame.get_mut("prior") {
            convert_keys(
                prior.as_table_mut().unwrap(),
                &[("rotation", Angle), ("translation", Length)],
                from,
                "frames.prior",
            );
        }
        for key in frame.keys() {
            assert!(
                ["name", "parent", "pose", "unknown", "prior"].contains(&key.as_str()),
                "{key}"
            );
        }
    }
    for block in tables(t.get_mut("constraints").unwrap()) {
        convert_keys(
            block,
            &[
                ("type", Unitless),
                ("name", Unitless),
                ("camera", Unitless),
                ("point", Unitless),
                ("target", Unitless),
                ("laser", Unitless),
                ("detector", Unitless),
                // optical_axis, laser_line: σ of the offset or reading.
                ("sigma", Length),
                // axxb, axyb, axbycz.
                ("sigma_rotation", Angle),
                ("sigma_position", Length),
                // laser_line.
                ("half_size", Length),
                ("max_incidence", Angle),
                // A table: handled below.
                ("simulation", Unitless),
            ],
            from,
            "constraints",
        );
        let Some(sim) = block.get_mut("simulation").and_then(|s| s.as_table_mut()) else {
            continue;
        };
        if let Some(alignment) = sim.get_mut("alignment").and_then(|a| a.as_table_mut()) {
            // Pixel model: pixels and focal lengths in pixels (unitless); Gaussian: lengths.
            convert_keys(
                alignment,
                &[
                    ("model", Unitless),
                    ("du_max", Unitless),
                    ("dv_max", Unitless),
                    ("kx", Unitless),
                    ("ky", Unitless),
                    ("sigma", Length),
                    ("max", Length),
                ],
                from,
                "constraints.simulation.alignment",
            );
        }
        convert_keys(
            sim,
            &[
                ("alignment", Unitless),
                ("distance", Length),
                ("plate_angle", Angle),
                ("tilt", Angle),
                ("offset", Length),
                ("spot_noise", Length),
                ("max_tilt", Angle),
                ("max_facing_angle", Angle),
                ("rotation_noise", Angle),
                ("position_noise", Length),
                // Joint boxes and configurations: the shipped robots are revolute.
                ("camera_robot_joints", Angle),
                ("target_robot_joints", Angle),
                ("laser_robot_joints", Angle),
                ("ik_restarts", Unitless),
                ("orientation_tries", Unitless),
                ("tries", Unitless),
            ],
            from,
            "constraints.simulation",
        );
    }
    let sim = t.get_mut("simulation").unwrap().as_table_mut().unwrap();
    if let Some(truth) = sim.get_mut("truth").and_then(|v| v.as_table_mut()) {
        for (frame, value) in truth.iter_mut() {
            let entry = value.as_table_mut().unwrap();
            // A table's own angle unit overrides the file's: its rotations stay as written.
            let rotation = if entry.contains_key("angle_unit") {
                Unitless
            } else {
                Angle
            };
            convert_keys(
                entry,
                &[
                    ("angle_unit", Unitless),
                    ("rotation", rotation),
                    ("child_from_parent_rotation", rotation),
                    ("random_rotation", rotation),
                    ("z_axis", Unitless),
                    ("translation", Length),
                    ("random_translation", Length),
                ],
                from,
                &format!("simulation.truth.{frame}"),
            );
        }
    }
    if let Some(error) = sim
        .get_mut("kinematic_error")
        .and_then(|v| v.as_table_mut())
    {
        convert_keys(
            error,
            &[
                ("angle", Angle),
                ("length", Length),
                ("alpha", Angle),
                ("theta", Angle),
                ("beta", Angle),
                ("a", Length),
                ("d", Length),
                ("robots", Unitless),
            ],
            from,
            "simulation.kinematic_error",
        );
    }
    convert_keys(
        sim,
        &[
            ("seed", Unitless),
            ("constraints", Unitless),
            ("points_per_constraint", Unitless),
            ("max_attempts", Unitless),
            ("joint_noise", Angle),
            ("validation", Unitless),
            ("blocks", Unitless),
            ("truth", Unitless),
            ("kinematic_error", Unitless),
        ],
        from,
        "simulation",
    );
    // Solver settings are dimensionless (tolerances, counts, names): docs/solvers/*.md.
    for solver in tables(t.get_mut("solvers").unwrap()) {
        for key in solver.keys() {
            assert!(
                [
                    "name",
                    "label",
                    "init",
                    "kinematics",
                    "epsilon_r",
                    "max_iterations",
                    "refine",
                    "block_solvers"
                ]
                .contains(&key.as_str()),
                "solvers.{key}: this converter does not know the key"
            );
        }
    }
    for key in t.keys() {
        assert!(
            [
                "schema_version",
                "name",
                "description",
                "units",
                "robots",
                "frames",
                "constraints",
                "simulation",
                "solvers"
            ]
            .contains(&key.as_str()),
            "{key}: this converter does not know the key"
        );
    }
    t
}

/// The largest relative difference of two SI datasets' joint values and measurements
/// (against max(|x|, 1)), or why they cannot be compared.
fn data_difference(a: &Dataset, b: &Dataset) -> Result<f64, String> {
    if a.rows.len() != b.rows.len() {
        return Err(format!("{} rows against {}", a.rows.len(), b.rows.len()));
    }
    let mut worst: f64 = 0.0;
    let mut note = |x: f64, y: f64| worst = worst.max((x - y).abs() / x.abs().max(1.0));
    for (i, (ra, rb)) in a.rows.iter().zip(&b.rows).enumerate() {
        if (ra.block, ra.line) != (rb.block, rb.line) {
            return Err(format!("row {i}: block/line differ"));
        }
        for (qa, qb) in ra.sample.joints.iter().zip(&rb.sample.joints) {
            qa.iter().zip(qb).for_each(|(x, y)| note(*x, *y));
        }
        ra.measurement
            .iter()
            .zip(&rb.measurement)
            .for_each(|(x, y)| note(*x, *y));
        for (ta, tb) in ra.sample.measured.iter().zip(&rb.sample.measured) {
            note(0.0, iso_difference(ta, tb));
        }
    }
    Ok(worst)
}

fn iso_difference(a: &Iso3, b: &Iso3) -> f64 {
    (a.to_homogeneous() - b.to_homogeneous()).abs().max()
}

/// The same scenario in metres and radians: the same SI system (nominal and true values,
/// priors), the same simulated data and the same calibrated transforms, for every solver of
/// every fixture and for the kinematic scenario (priors in both units).
#[test]
fn metres_and_radians_give_the_same_calibration() {
    let kinematics = {
        // A smaller version of the kinematic scenario: its solves are the slow ones.
        let mut t = table("zhu2019_dual_reinovo_kinematics");
        let sim = t["simulation"].as_table_mut().unwrap();
        sim.insert("constraints".into(), 12.into());
        sim.insert("points_per_constraint".into(), 4.into());
        t
    };
    let mut cases: Vec<(&str, &str, toml::Table)> = fixtures()
        .iter()
        .map(|f| (f.name, f.name, f.table.clone()))
        .collect();
    let file = "zhu2019_dual_reinovo_kinematics";
    cases.push((file, file, kinematics));
    // The keys no shipped scenario uses: joint noise, a Gaussian alignment (lengths), random
    // true errors (an angle and a length), a frame prior in both units, rpy poses.
    let mut edited = fixtures()[0].table.clone();
    let sim = edited["simulation"].as_table_mut().unwrap();
    sim.insert("joint_noise".into(), 0.01.into());
    let camera = sim["truth"]["camera"].clone();
    let mut camera = camera.as_table().unwrap().clone();
    camera.insert("random_rotation".into(), 0.2.into());
    camera.insert("random_translation".into(), 1.5.into());
    sim["truth"]
        .as_table_mut()
        .unwrap()
        .insert("camera".into(), camera.into());
    let block = edited["constraints"].as_array_mut().unwrap()[0]
        .as_table_mut()
        .unwrap();
    block["simulation"].as_table_mut().unwrap().insert(
        "alignment".into(),
        toml::Value::Table(
            toml::from_str("model = \"gaussian\"\nsigma = 0.03\nmax = 0.087").unwrap(),
        ),
    );
    let frames = edited["frames"].as_array_mut().unwrap();
    let camera_frame = frames[1].as_table_mut().unwrap();
    camera_frame.insert(
        "pose".into(),
        toml::Value::Table(toml::from_str("xyz = [-60, 60, 26]\nrpy = [0.5, -0.3, 1.0]").unwrap()),
    );
    camera_frame.insert(
        "prior".into(),
        toml::Value::Table(toml::from_str("rotation = 2.0\ntranslation = 5.0").unwrap()),
    );
    cases.push((
        "zhu2019_dual_reinovo (edited)",
        "zhu2019_dual_reinovo",
        edited,
    ));
    let record = Record::default();
    for (name, file, original) in cases {
        let started = Instant::now();
        let path = scenario_path(file);
        let mm = build(&path, &original);
        assert_eq!(
            (mm.units.length_name(), mm.units.angle_name()),
            ("mm", "deg")
        );
        let si_table = in_metres_and_radians(&original, &mm.units);
        let m = build(&path, &si_table);
        assert_eq!((m.units.length_name(), m.units.angle_name()), ("m", "rad"));
        // The same SI system.
        let (sys_mm, sys_m) = (&mm.problem.system, &m.problem.system);
        for (label, a, b) in [
            ("nominal", &sys_mm.nominal, &sys_m.nominal),
            (
                "truth",
                &mm.simulation.as_ref().unwrap().truth,
                &m.simulation.as_ref().unwrap().truth,
            ),
        ] {
            for (u, (ta, tb)) in sys_mm
                .unknowns
                .iter()
                .zip(a.unknowns.iter().zip(&b.unknowns))
            {
                let d = iso_difference(ta, tb);
                assert!(d < 1e-12, "{name}: {label} {}: {d:e}", u.name);
            }
            for (ca, cb) in a.chains.iter().zip(&b.chains) {
                for (x, y) in ca.parameter_values().iter().zip(cb.parameter_values()) {
                    assert!(
                        (x - y).abs() < 1e-12,
                        "{name}: {label} kinematics {x} vs {y}"
                    );
                }
                assert_eq!(ca.joint_limits().len(), cb.joint_limits().len());
                for (la, lb) in ca.joint_limits().iter().zip(cb.joint_limits()) {
                    let (la, lb) = (la.unwrap_or_default(), lb.unwrap_or_default());
                    assert!((la[0] - lb[0]).abs() < 1e-12 && (la[1] - lb[1]).abs() < 1e-12);
                }
            }
        }
        for (ua, ub) in sys_mm.unknowns.iter().zip(&sys_m.unknowns) {
            assert_eq!(ua.name, ub.name);
            assert_eq!(ua.prior_sigma.is_some(), ub.prior_sigma.is_some());
            if let (Some(a), Some(b)) = (&ua.prior_sigma, &ub.prior_sigma) {
                for (x, y) in a.iter().zip(b) {
                    assert!(
                        x == y || (x - y).abs() < 1e-15,
                        "{name}: prior of {}",
                        ua.name
                    );
                }
            }
        }
        for (ka, kb) in sys_mm
            .kinematic_unknowns
            .iter()
            .zip(&sys_m.kinematic_unknowns)
        {
            assert_eq!(ka.name, kb.name);
            let (a, b) = (ka.prior_sigma.unwrap_or(0.0), kb.prior_sigma.unwrap_or(0.0));
            assert_eq!(ka.prior_sigma.is_some(), kb.prior_sigma.is_some());
            assert!(
                (a - b).abs() <= 1e-15 * a.abs(),
                "{name}: prior of {}",
                ka.name
            );
        }
        // The same simulated data.
        let (data_mm, data_m) = (measurements(&mm), measurements(&m));
        let d = data_difference(&data_mm, &data_m).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(d < 1e-12, "{name}: the simulated data differ by {d:e}");
        // The same calibration, each scenario on its own data and the metre scenario on the
        // millimetre scenario's data.
        let (reports_mm, reports_m) = (solve_all(&mm, &data_mm), solve_all(&m, &data_m));
        let cross = solve_all(&m, &data_mm);
        for ((a, b), c) in reports_mm.iter().zip(&reports_m).zip(&cross) {
            for (what, other) in [("own data", b), ("the same data", c)] {
                same_solve(
                    &format!("{name} in metres and radians, {what}"),
                    &mm.problem,
                    a,
                    other,
                    Tolerance::Relative,
                    &record,
                    &format!("{name} ({what})"),
                )
                .unwrap_or_else(|e| panic!("{e}"));
            }
        }
        eprintln!(
            "{name}: units checked in {:.2} s",
            started.elapsed().as_secs_f64()
        );
    }
    record.print("metres and radians");
}
