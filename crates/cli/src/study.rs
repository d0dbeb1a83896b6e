//! `armcal study` and `armcal study-merge`: flags, the thread pool and the progress display
//! over `armcal-study`.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use armcal_problem::Registry;
use armcal_scenario::Scenario;
use armcal_study::{Progress, Shard, StudySpec};

/// The settings of `armcal study`.
#[derive(Debug, clap::Args)]
pub struct StudyArgs {
    /// The scenario file (TOML); it must have a [simulation] table.
    pub scenario: PathBuf,
    /// Trials per noise level.
    #[arg(long, value_name = "N")]
    pub trials: usize,
    /// Noise factors, each multiplying every measurement noise the scenario states.
    #[arg(long, value_name = "LIST", value_delimiter = ',', default_value = "1")]
    pub noise: Vec<f64>,
    /// Solvers, comma-separated: labels of the scenario's [[solvers]] entries or registered
    /// names; by default every entry the scenario lists.
    #[arg(long, value_name = "LIST", value_delimiter = ',')]
    pub solvers: Vec<String>,
    /// Trial t simulates from seed S + t; by default the scenario's seed.
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// Worker threads (default: one per core); the results do not depend on it.
    #[arg(long, value_name = "T")]
    pub threads: Option<usize>,
    /// Run only shard i of n (trials t with t mod n = i − 1); merge with study-merge.
    #[arg(long, value_name = "i/n", default_value = "1/1")]
    pub shard: Shard,
    /// Replace the scenario's random poses by a design: a criterion (D, A, E,
    /// c:<frame>.translation, c:<frame>.rotation) designed once from the candidates and
    /// replayed in every trial; `random`, a random choice of the same size from the same
    /// candidates in each trial; or a design CSV written by `armcal design`.
    #[arg(long, value_name = "D")]
    pub design: Option<String>,
    /// With --design: candidate lines per block, generated on the nominal system from the
    /// scenario's seed.
    #[arg(long, value_name = "N", default_value_t = 500, requires = "design")]
    pub candidates: usize,
    /// With --design: lines per block (default: the scenario's `constraints`).
    #[arg(long, value_name = "K", requires = "design")]
    pub select: Option<usize>,
    /// With --design: keep eq. 15's evenly spaced depths instead of letting the design choose.
    #[arg(long, requires = "design")]
    pub fixed_depths: bool,
    /// The directory to write into (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// The command line as run, for the report.
pub fn command_line() -> String {
    std::env::args()
        .map(|a| {
            if a.contains(char::is_whitespace) {
                format!("'{a}'")
            } else {
                a
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// A progress bar on a terminal, a plain line every few seconds otherwise (logs, batch jobs).
pub fn reporter(total_hint: &str) -> impl Fn(Progress) + Sync {
    let terminal = std::io::stderr().is_terminal();
    let bar = terminal.then(|| {
        let bar = indicatif::ProgressBar::new(0);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{prefix} [{bar:40}] {pos}/{len} trials, {elapsed} elapsed, ETA {eta}",
            )
            .expect("a valid template")
            .progress_chars("=> "),
        );
        bar.set_prefix(total_hint.to_string());
        bar
    });
    let started = Instant::now();
    let last = Mutex::new(Instant::now());
    move |p: Progress| match &bar {
        Some(bar) => {
            bar.set_length(p.total as u64);
            bar.set_position(p.done as u64);
            if p.done == p.total {
                bar.finish_and_clear();
            }
        }
        None => {
            let mut last = last.lock().expect("progress lock");
            if p.done == p.total || last.elapsed() >= Duration::from_secs(5) {
                *last = Instant::now();
                eprintln!(
                    "study: {}/{} trials, {:.1} s",
                    p.done,
                    p.total,
                    started.elapsed().as_secs_f64()
                );
            }
        }
    }
}

/// `--seed`, else the scenario's `[simulation] seed` (`what` needs one: "a study").
pub fn first_seed(scenario: &Scenario, seed: Option<u64>, what: &str) -> Result<u64> {
    match seed {
        Some(s) => Ok(s),
        None => scenario
            .simulation
            .as_ref()
            .map(|s| s.seed)
            .with_context(|| {
                format!(
                    "{}: {what} needs a [simulation] table",
                    scenario.path.display()
                )
            }),
    }
}

/// `--solvers`, else every solver the scenario lists.
pub fn solvers_or_listed(scenario: &Scenario, solvers: Vec<String>) -> Vec<String> {
    if solvers.is_empty() {
        scenario.solvers.iter().map(|s| s.solver.label()).collect()
    } else {
        solvers
    }
}

/// The worker threads: `--threads`, else one per core.
pub fn worker_pool(threads: Option<usize>) -> Result<rayon::ThreadPool> {
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(t) = threads {
        anyhow::ensure!(t > 0, "--threads must be at least 1");
        pool = pool.num_threads(t);
    }
    pool.build().context("starting the worker threads")
}

/// `armcal study`.
pub fn study(args: StudyArgs, registry: &Registry) -> Result<()> {
    let scenario = armcal_scenario::load(&args.scenario, registry)?;
    let seed = first_seed(&scenario, args.seed, "a study")?;
    let solvers = solvers_or_listed(&scenario, args.solvers);
    let spec = StudySpec {
        trials: args.trials,
        noise: args.noise,
        solvers,
        seed,
        shard: args.shard,
        design: args.design.map(|poses| armcal_study::StudyDesign {
            poses,
            candidates: args.candidates,
            select: args.select,
            choose_stops: !args.fixed_depths,
        }),
    };
    let pool = worker_pool(args.threads)?;
    let started = Instant::now();
    let progress = reporter(&scenario.name);
    let run =
        pool.install(|| armcal_study::run(&scenario, registry, &spec, &command_line(), &progress))?;
    let elapsed = started.elapsed().as_secs_f64();
    armcal_study::write_outputs(&args.out, &run)?;
    print_statuses(&armcal_study::summarise(
        &run.spec,
        &run.scenario_name,
        &run.rows,
    ));
    outln!(
        "{} trials × {} noise levels × {} solvers in {elapsed:.1} s ({} threads); wrote {}",
        spec.my_trials().len(),
        spec.noise.len(),
        spec.solvers.len(),
        pool.current_num_threads(),
        args.out.join("report.html").display()
    );
    Ok(())
}

/// Each solver's verdicts per noise level, so that a study of failures does not pass unseen.
fn print_statuses(summary: &serde_json::Value) {
    for level in summary["levels"].as_array().into_iter().flatten() {
        let Some(solvers) = level["solvers"].as_object() else {
            continue;
        };
        for (name, solver) in solvers {
            let counts = |key: &str| {
                solver[key]
                    .as_object()
                    .into_iter()
                    .flatten()
                    .map(|(k, n)| format!("{k} {n}"))
                    .collect::<Vec<String>>()
                    .join(", ")
            };
            outln!(
                "noise factor {}: {name}: {}; verdicts: {}",
                level["noise"],
                counts("status"),
                counts("verdict")
            );
        }
    }
}

/// `armcal study-merge`.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<()> {
    let study = armcal_study::merge(dirs, &command_line())?;
    armcal_study::write_outputs(out, &study)?;
    outln!(
        "merged {} shards ({} rows); wrote {}",
        dirs.len(),
        study.rows.len(),
        out.join("report.html").display()
    );
    Ok(())
}
