//! `armcal observe` and `armcal design`: flags and printing over `armcal-design`.

use std::path::PathBuf;

use anyhow::{Context, Result};
use armcal_design::{Criterion, DesignSpec, PoolSpec};
use armcal_problem::Registry;

/// The settings of `armcal observe`.
#[derive(Debug, clap::Args)]
pub struct ObserveArgs {
    /// The scenario file (TOML).
    pub scenario: PathBuf,
    /// A measurement CSV of logged (or planned) poses; without it, the scenario's simulated
    /// measurements.
    #[arg(long, value_name = "CSV")]
    pub data: Option<PathBuf>,
    /// Print the analysis as JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// The settings of `armcal design`.
#[derive(Debug, clap::Args)]
pub struct DesignArgs {
    /// The scenario file (TOML); its [simulation] table says how to generate poses.
    pub scenario: PathBuf,
    /// Candidate lines (virtual constraints) per block.
    #[arg(long, value_name = "N", default_value_t = 500)]
    pub candidates: usize,
    /// Lines per block to choose (default: the scenario's `constraints`).
    #[arg(long, value_name = "K")]
    pub select: Option<usize>,
    /// D, A, E, or c:QUANTITY with QUANTITY `<frame>.translation` or `<frame>.rotation` of an
    /// unknown frame (e.g. c:active.base.translation).
    #[arg(long, value_name = "D|A|E|c:QUANTITY", default_value = "D")]
    pub criterion: Criterion,
    /// Keep eq. 15's evenly spaced depths (stops) on each line instead of letting the design
    /// choose them.
    #[arg(long)]
    pub fixed_depths: bool,
    /// Stops generated per candidate line (default 3·(m − 1) + 1 for m stops per line).
    #[arg(long, value_name = "N")]
    pub stops: Option<usize>,
    /// The seed of the candidates and of the random comparison (default: the scenario's).
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// Where to write the chosen poses (measurement CSV layout, one row per stop).
    #[arg(long, value_name = "FILE.csv")]
    pub out: PathBuf,
    /// Also write the design and both analyses as JSON.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
}

/// `armcal observe`.
pub fn observe(args: &ObserveArgs, registry: &Registry) -> Result<()> {
    let scenario = armcal_scenario::load(&args.scenario, registry)?;
    let data = args
        .data
        .as_ref()
        .map(|p| armcal_scenario::read_dataset(p, &scenario.problem))
        .transpose()?;
    let o = armcal_design::observe(&scenario, data.as_ref())?;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&o)?);
    } else {
        out!("{}", armcal_design::observability_text(&o));
    }
    Ok(())
}

/// `armcal design`.
pub fn design(args: &DesignArgs, registry: &Registry) -> Result<()> {
    let scenario = armcal_scenario::load(&args.scenario, registry)?;
    let seed = match args.seed {
        Some(s) => s,
        None => scenario
            .simulation
            .as_ref()
            .map(|s| s.seed)
            .with_context(|| {
                format!(
                    "{}: no [simulation] table: nothing says how to generate candidate poses",
                    args.scenario.display()
                )
            })?,
    };
    let pool = PoolSpec {
        candidates: args.candidates,
        stops: args.stops,
        seed,
    };
    let spec = DesignSpec {
        criterion: args.criterion.clone(),
        select: args.select,
        choose_stops: !args.fixed_depths,
        starts: armcal_design::DEFAULT_STARTS,
        seed,
    };
    let planned = armcal_design::plan(&scenario, &pool, &spec)?;
    armcal_scenario::write_dataset(&args.out, &scenario.problem, &planned.chosen)?;
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&planned)?;
        std::fs::write(path, text + "\n").with_context(|| format!("writing {}", path.display()))?;
    }
    out!(
        "{}",
        armcal_design::comparison_text(&planned, &args.criterion.to_string())
    );
    outln!(
        "wrote {} ({} stops)",
        args.out.display(),
        planned.chosen.rows.len()
    );
    Ok(())
}
