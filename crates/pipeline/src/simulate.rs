//! Simulating a whole scenario: every block, each from a random stream of its own.

use armcal_kinematics::Chain;
use armcal_problem::{
    BlockReach, Constraint, Dataset, Problem, RobotId, SimError, SimOutput, SimPlan, Values,
};
use armcal_scenario::Scenario;

use crate::PipelineError;

/// Simulated measurements and validation set, with the truth they came from.
#[derive(Debug, Clone)]
pub struct Simulated {
    /// The measurements.
    pub measurements: SimOutput,
    /// The validation set, when the scenario has `[simulation.validation]`.
    pub validation: Option<SimOutput>,
    /// The seed of every random stream.
    pub seed: u64,
    /// The measurement plan (per block).
    pub plan: SimPlan,
    /// The true system.
    pub truth: Values,
}

/// Simulates the scenario's `[simulation]`: the measurements (purpose `measurements`) and, if
/// asked for, the validation set (purpose `validation`), on the scenario's true system.
///
/// An error if the scenario has no `[simulation]` table.
pub fn simulate(scenario: &Scenario) -> Result<Simulated, PipelineError> {
    with_measurements(scenario, |problem, sim, plans| {
        simulate_plans(problem, &sim.truth, plans, sim.seed, "measurements")
    })
}

/// [`simulate`] with the measurements a designed pose set gives ([`replay`] of `design`, rows
/// of [`candidates`] on `designed_on`) in place of the scenario's random draws; the
/// validation set as [`simulate`] draws it.
pub fn simulate_design(
    scenario: &Scenario,
    designed_on: &Values,
    design: &Dataset,
) -> Result<Simulated, PipelineError> {
    with_measurements(scenario, |problem, sim, plans| {
        replay(
            problem,
            designed_on,
            &sim.truth,
            design,
            plans,
            sim.seed,
            "measurements",
        )
    })
}

/// The scenario's simulation with the measurements `measure` collects (given the problem, the
/// `[simulation]` table and the per-block measurement plans) and the validation set drawn.
fn with_measurements(
    scenario: &Scenario,
    measure: impl FnOnce(
        &Problem,
        &armcal_scenario::Simulation,
        &[SimPlan],
    ) -> Result<SimOutput, PipelineError>,
) -> Result<Simulated, PipelineError> {
    let Some(sim) = &scenario.simulation else {
        return Err(PipelineError::NoSimulation {
            path: scenario.path.clone(),
        });
    };
    let problem = &scenario.problem;
    let plans: Vec<SimPlan> = sim.blocks.iter().map(|b| b.measurements.clone()).collect();
    let measurements = measure(problem, sim, &plans)?;
    let validation = sim
        .blocks
        .iter()
        .map(|b| b.validation.clone())
        .collect::<Option<Vec<SimPlan>>>()
        .filter(|v| !v.is_empty())
        .map(|plans| simulate_plans(problem, &sim.truth, &plans, sim.seed, "validation"))
        .transpose()?;
    Ok(Simulated {
        measurements,
        validation,
        seed: sim.seed,
        plan: sim.plan.clone(),
        truth: sim.truth.clone(),
    })
}

/// The random stream block `b` of `problem` draws from for `purpose`: `stream(seed, purpose)`
/// when the problem has one block, `stream(seed, "<purpose>:<block name>")` with several, so
/// that editing one block's simulation changes no other block's data.
pub fn block_stream(problem: &Problem, b: usize, seed: u64, purpose: &str) -> armcal_sim::SimRng {
    if problem.constraints.len() == 1 {
        armcal_sim::stream(seed, purpose)
    } else {
        armcal_sim::stream(seed, &format!("{purpose}:{}", problem.constraints[b].name))
    }
}

/// One data collection of every block of `problem` on the true values `truth`: `plan` for
/// each block (its ids start at `plan.first_id` in every block), each block from its own
/// [`block_stream`]. Rows come block by block. The logged joints of a robot off a block's
/// paths are left out (empty: empty cells in a data file), and every logged joint value lies
/// within its joint's limits (a controller reports no reading beyond them: joint noise that
/// would cross a limit stops at it).
///
/// ```no_run
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// let registry = armcal_problem::Registry::new(); // with the plugins the scenario uses
/// let scenario = armcal_scenario::load("scenarios/three_arm_ring.toml".as_ref(), &registry)?;
/// let sim = scenario.simulation.as_ref().unwrap();
/// let out = armcal_pipeline::simulate_blocks(&scenario.problem, &sim.truth, &sim.plan, 7, "measurements")?;
/// assert_eq!(out.dataset.rows_per_block(3), vec![28, 28, 28]);
/// # Ok(()) }
/// ```
pub fn simulate_blocks(
    problem: &Problem,
    truth: &Values,
    plan: &SimPlan,
    seed: u64,
    purpose: &str,
) -> Result<SimOutput, PipelineError> {
    let plans = vec![plan.clone(); problem.constraints.len()];
    simulate_plans(problem, truth, &plans, seed, purpose)
}

/// [`simulate_blocks`] with a plan per block (`plans[b]` for block `b`; blocks past the end
/// of `plans` are not simulated).
pub fn simulate_plans(
    problem: &Problem,
    truth: &Values,
    plans: &[SimPlan],
    seed: u64,
    purpose: &str,
) -> Result<SimOutput, PipelineError> {
    collect(problem, truth, plans, seed, purpose, |block, plan, rng| {
        block.simulate(&problem.system, truth, plan, rng)
    })
}

/// The candidate stops of a pose design ([`armcal_problem::Constraint::candidates`]) of every
/// block on `nominal`: `plans[b]` for block `b`, each block from its [`block_stream`] for
/// `purpose` `candidates`; rows as [`simulate_plans`] gives them.
pub fn candidates(
    problem: &Problem,
    nominal: &Values,
    plans: &[SimPlan],
    seed: u64,
) -> Result<SimOutput, PipelineError> {
    collect(
        problem,
        nominal,
        plans,
        seed,
        "candidates",
        |block, plan, rng| block.candidates(&problem.system, nominal, plan, rng),
    )
}

/// A designed pose set `design` (rows of [`candidates`] on `designed_on`) collected on the
/// true system ([`armcal_problem::Constraint::replay`]): each block replays its own rows,
/// from its [`block_stream`] for `purpose`, with `plans[b]`'s joint noise.
pub fn replay(
    problem: &Problem,
    designed_on: &Values,
    truth: &Values,
    design: &Dataset,
    plans: &[SimPlan],
    seed: u64,
    purpose: &str,
) -> Result<SimOutput, PipelineError> {
    collect(problem, truth, plans, seed, purpose, |block, plan, rng| {
        let rows: Vec<_> = design
            .rows
            .iter()
            .filter(|r| r.block == plan.block)
            .cloned()
            .collect();
        block.replay(&problem.system, designed_on, truth, &rows, plan, rng)
    })
}

/// Runs `each` on every block with its plan and stream, and joins the outputs: rows block by
/// block, off-path robots' joints cleared, every joint within its limits.
fn collect(
    problem: &Problem,
    values: &Values,
    plans: &[SimPlan],
    seed: u64,
    purpose: &str,
    each: impl Fn(&dyn Constraint, &SimPlan, &mut dyn rand::RngCore) -> Result<SimOutput, SimError>,
) -> Result<SimOutput, PipelineError> {
    let system = &problem.system;
    let mut all = SimOutput::with_capacity(0);
    for ((b, block), plan) in problem.constraints.iter().enumerate().zip(plans) {
        let mut rng = block_stream(problem, b, seed, purpose);
        let block_plan = SimPlan {
            block: b,
            ..plan.clone()
        };
        let failed = |error: SimError| PipelineError::Simulation {
            block: block.name.clone(),
            label: block.label(),
            purpose: purpose.to_string(),
            error: Box::new(error),
        };
        let mut out = each(block.as_ref(), &block_plan, &mut rng).map_err(failed)?;
        let reach =
            BlockReach::of(system, block.as_ref()).map_err(|e| failed(SimError::Graph(e)))?;
        let rows = std::mem::take(&mut out.dataset.rows);
        all.extend(out);
        for mut row in rows {
            row.block = b;
            for (r, q) in row.sample.joints.iter_mut().enumerate() {
                if reach.declared && !reach.robots.contains(&RobotId(r)) {
                    q.clear();
                } else if let Some(chain) = values.chains.get(r) {
                    clamp_to_limits(chain, q);
                }
            }
            all.dataset.rows.push(row);
        }
    }
    Ok(all)
}

/// Each joint value clipped to its joint's limits.
fn clamp_to_limits(chain: &Chain, q: &mut [f64]) {
    for (v, limits) in q.iter_mut().zip(chain.joint_limits()) {
        if let Some([lo, hi]) = limits {
            *v = v.clamp(lo, hi);
        }
    }
}
