//! `armcal basin`: flags and the thread pool over `armcal_study::basin`.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use armcal_problem::Registry;
use armcal_study::BasinSpec;

use crate::study::{command_line, first_seed, reporter, solvers_or_listed, worker_pool};

/// The settings of `armcal basin`.
#[derive(Debug, clap::Args)]
pub struct BasinArgs {
    /// The scenario file (TOML); it must have a [simulation] table.
    pub scenario: PathBuf,
    /// Data sets (trials) per initial error; trial t simulates from seed S + t.
    #[arg(long, value_name = "N")]
    pub trials: usize,
    /// Initial rotation errors of the moved unknown, degrees.
    #[arg(
        long,
        value_name = "LIST",
        value_delimiter = ',',
        default_value = "5,15,30,60,90"
    )]
    pub rotation: Vec<f64>,
    /// Initial translation errors of the moved unknown, millimetres.
    #[arg(
        long,
        value_name = "LIST",
        value_delimiter = ',',
        default_value = "50,200,500,1000"
    )]
    pub translation: Vec<f64>,
    /// The unknown whose start is moved; by default the scenario's first unknown.
    #[arg(long, value_name = "FRAME")]
    pub frame: Option<String>,
    /// Solvers, comma-separated: labels or registered names, each optionally followed by
    /// settings `key=value` (`lm init=zhu2019`); by default every entry the scenario lists.
    #[arg(long, value_name = "LIST", value_delimiter = ',')]
    pub solvers: Vec<String>,
    /// A run is correct within this many Cramér–Rao standard deviations of the truth.
    #[arg(long, value_name = "K", default_value_t = armcal_study::DEFAULT_TOLERANCE_SIGMA)]
    pub tolerance_sigma: f64,
    /// The first trial's seed; by default the scenario's.
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// Worker threads (default: one per core); the results do not depend on it.
    #[arg(long, value_name = "T")]
    pub threads: Option<usize>,
    /// The directory to write into (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// `armcal basin`.
pub fn basin(args: BasinArgs, registry: &Registry) -> Result<()> {
    let scenario = armcal_scenario::load(&args.scenario, registry)?;
    let seed = first_seed(&scenario, args.seed, "a basin study")?;
    let frame = match args.frame {
        Some(f) => f,
        None => scenario
            .problem
            .system
            .unknowns
            .first()
            .map(|u| u.name.clone())
            .with_context(|| format!("{}: no unknown to move", args.scenario.display()))?,
    };
    let solvers = solvers_or_listed(&scenario, args.solvers);
    let spec = BasinSpec {
        frame,
        rotations_deg: args.rotation,
        translations_mm: args.translation,
        trials: args.trials,
        seed,
        solvers,
        tolerance_sigma: args.tolerance_sigma,
    };
    let pool = worker_pool(args.threads)?;
    let started = Instant::now();
    let progress = reporter(&scenario.name);
    let run = pool
        .install(|| armcal_study::basin(&scenario, registry, &spec, &command_line(), &progress))?;
    armcal_study::write_basin(&args.out, &run)?;
    let summary = armcal_study::basin_summary(&run);
    for (label, s) in summary["solvers"].as_object().into_iter().flatten() {
        let grid = s["grid"].as_array().cloned().unwrap_or_default();
        let runs: u64 = grid.iter().filter_map(|c| c["runs"].as_u64()).sum();
        let ok: u64 = grid.iter().filter_map(|c| c["succeeded"].as_u64()).sum();
        outln!(
            "{label}: {ok}/{runs} runs converged and correct, {} false convergences",
            s["false_convergence"]
        );
    }
    outln!(
        "{} trials × {} initial errors × {} solvers in {:.1} s ({} threads); wrote {}",
        spec.trials,
        spec.rotations_deg.len() * spec.translations_mm.len(),
        spec.solvers.len(),
        started.elapsed().as_secs_f64(),
        pool.current_num_threads(),
        args.out.join("basin.md").display()
    );
    Ok(())
}
