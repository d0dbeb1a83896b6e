//! Loading the reference scenario, with edits, and running it.

use std::path::PathBuf;

use armcal::metrics::{MismatchComparison, TransformError, truth_errors};
use armcal::problem::{Dataset, SimOutput, SimPlan, SolveReport, Values};
use armcal::scenario::Scenario;

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn reference_path() -> PathBuf {
    root().join("scenarios/zhu2019_dual_reinovo.toml")
}

/// The reference scenario as a TOML table, to edit.
pub fn reference_table() -> toml::Table {
    toml::from_str(&std::fs::read_to_string(reference_path()).unwrap()).unwrap()
}

/// Builds a scenario from an edited table (relative paths resolve against `scenarios/`).
pub fn scenario_from(table: &toml::Table) -> Scenario {
    let text = toml::to_string(table).unwrap();
    armcal::scenario::from_str(
        &text,
        &reference_path(),
        &armcal::default_registry().unwrap(),
    )
    .unwrap()
}

/// A sub-table by dotted path, for edits.
pub fn table_at<'a>(table: &'a mut toml::Table, path: &[&str]) -> &'a mut toml::Table {
    path.iter()
        .fold(table, |t, key| match t.get_mut(*key).unwrap() {
            toml::Value::Table(t) => t,
            toml::Value::Array(a) => a[0].as_table_mut().unwrap(),
            other => panic!("{key} is {other:?}"),
        })
}

pub fn simulate(scenario: &Scenario, plan: &SimPlan, purpose: &str, seed: u64) -> SimOutput {
    let sim = scenario.simulation.as_ref().unwrap();
    armcal::pipeline::simulate_blocks(&scenario.problem, &sim.truth, plan, seed, purpose).unwrap()
}

/// Everything one run of a scenario gives.
pub struct Outcome {
    pub report: SolveReport,
    pub errors: Vec<TransformError>,
    pub mismatch: MismatchComparison,
    pub data: Dataset,
}

pub fn run(scenario: &Scenario, seed: u64) -> Outcome {
    let sim = scenario.simulation.as_ref().unwrap();
    let data = simulate(scenario, &sim.plan, "measurements", seed).dataset;
    let validation = simulate(
        scenario,
        sim.validation.as_ref().unwrap(),
        "validation",
        seed,
    )
    .dataset;
    let solver = scenario.default_solver().unwrap();
    let report = solver
        .solver
        .solve(&scenario.problem, &data, &scenario.problem.system.nominal)
        .unwrap();
    let errors = truth_errors(
        &scenario.problem,
        &report.values,
        &sim.truth,
        &report.unobservable,
    );
    let mismatch =
        MismatchComparison::compute(&scenario.problem, &report.values, &validation).unwrap();
    Outcome {
        report,
        errors,
        mismatch,
        data,
    }
}

pub fn error_of<'a>(errors: &'a [TransformError], frame: &str) -> &'a TransformError {
    errors.iter().find(|e| e.frame == frame).unwrap()
}

pub fn truth(scenario: &Scenario) -> &Values {
    &scenario.simulation.as_ref().unwrap().truth
}

/// Removes the alignment noise of the reference scenario's optical-axis simulation.
pub fn make_noise_free(table: &mut toml::Table) {
    let sim = table_at(table, &["constraints", "simulation"]);
    sim.insert(
        "alignment".into(),
        toml::Value::Table(toml::from_str(r#"model = "none""#).unwrap()),
    );
}

/// Three virtual constraints along one and the same axis (every μ_k parallel): one simulated
/// line copied under ids 1, 2, 3.
pub fn parallel_lines(scenario: &Scenario, seed: u64) -> Dataset {
    let plan = SimPlan {
        constraints: 1,
        ..scenario.simulation.as_ref().unwrap().plan.clone()
    };
    let one = simulate(scenario, &plan, "measurements", seed).dataset;
    let rows = (1..=3)
        .flat_map(|id| {
            one.rows.iter().cloned().map(move |mut r| {
                r.line = id;
                r
            })
        })
        .collect();
    Dataset { rows, source: None }
}
