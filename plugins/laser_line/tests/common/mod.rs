//! The reference scenario (`scenarios/laser_line_dual_reinovo.toml`), loaded with a registry
//! of this plugin and `lm`, with edits.

#![allow(dead_code)]

use std::path::PathBuf;

use armcal_graph::Values;
use armcal_problem::{Dataset, Registry, SimPlan};
use armcal_scenario::{Scenario, ScenarioError};

pub fn scenario_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/laser_line_dual_reinovo.toml")
}

pub fn registry() -> Registry {
    let mut r = Registry::new();
    r.add_plugin(&armcal_laser_line::LaserLinePlugin)
        .unwrap()
        .add_plugin(&armcal_lm::LmPlugin)
        .unwrap();
    r
}

/// The reference scenario file as a TOML table, to edit.
pub fn reference_table() -> toml::Table {
    toml::from_str(&std::fs::read_to_string(scenario_path()).unwrap()).unwrap()
}

/// The reference scenario file, loaded from disk.
pub fn reference() -> Scenario {
    armcal_scenario::load(&scenario_path(), &registry()).unwrap()
}

/// A scenario from an edited table.
pub fn try_scenario(table: &toml::Table) -> Result<Scenario, ScenarioError> {
    let text = toml::to_string(table).unwrap();
    armcal_scenario::from_str(&text, &scenario_path(), &registry())
}

pub fn scenario(table: &toml::Table) -> Scenario {
    try_scenario(table).unwrap()
}

/// The first `[[constraints]]` block, to edit.
pub fn constraint_block(table: &mut toml::Table) -> &mut toml::Table {
    table["constraints"].as_array_mut().unwrap()[0]
        .as_table_mut()
        .unwrap()
}

/// Its `[constraints.simulation]` block.
pub fn simulation_block(table: &mut toml::Table) -> &mut toml::Table {
    constraint_block(table)["simulation"]
        .as_table_mut()
        .unwrap()
}

/// The reference table without spot noise.
pub fn noise_free_table() -> toml::Table {
    let mut t = reference_table();
    simulation_block(&mut t).insert("spot_noise".into(), 0.0.into());
    t
}

pub fn truth(s: &Scenario) -> &Values {
    &s.simulation.as_ref().unwrap().truth
}

/// Simulated data for a plan, from the stream `(seed, purpose)`.
pub fn simulate_plan(s: &Scenario, plan: &SimPlan, purpose: &str, seed: u64) -> Dataset {
    armcal_pipeline::simulate_blocks(&s.problem, truth(s), plan, seed, purpose)
        .unwrap()
        .dataset
}

/// The scenario's measurement set for a seed.
pub fn simulate(s: &Scenario, seed: u64) -> Dataset {
    simulate_plan(
        s,
        &s.simulation.as_ref().unwrap().plan,
        "measurements",
        seed,
    )
}

/// A plan of `n` laser poses with `m` readings each.
pub fn plan(n: usize, m: usize) -> SimPlan {
    SimPlan {
        constraints: n,
        points_per_constraint: m,
        joint_noise_rad: 0.0,
        first_id: 1,
        block: 0,
        max_attempts: 100_000,
    }
}
