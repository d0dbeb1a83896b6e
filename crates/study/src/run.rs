//! Running a study's trials in parallel, and writing what it found.

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use armcal_problem::Registry;
use armcal_scenario::Scenario;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::trial::{TrialOutput, run_trial};
use crate::{Example, ResultRow, StudyError, StudySpec};

/// Trials done out of the total, after each trial (from any worker thread).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    /// Trials finished.
    pub done: usize,
    /// Trials to run.
    pub total: usize,
}

/// A study's findings: its settings, the scenario it ran, every row, and the example trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyRun {
    /// The settings (with the shard that ran).
    pub spec: StudySpec,
    /// The scenario's `name`.
    pub scenario_name: String,
    /// The scenario file, as given.
    pub scenario_path: String,
    /// The scenario's text, so that a report and a merge need no other file.
    pub scenario_text: String,
    /// The command that produced the study, for the report.
    pub command: String,
    /// The rows, in canonical order: by noise level (as listed), trial, then as each trial
    /// produced them.
    #[serde(skip)]
    pub rows: Vec<ResultRow>,
    /// The convergence and validation of the first trial at the factor nearest 1, when this
    /// run had it.
    #[serde(skip)]
    pub example: Option<Example>,
}

/// The noise level whose first trial is the example: the factor nearest 1.
pub(crate) fn example_level(noise: &[f64]) -> f64 {
    noise
        .iter()
        .copied()
        .min_by(|a, b| (a.ln().abs()).total_cmp(&b.ln().abs()))
        .unwrap_or(1.0)
}

/// Runs the shard's trials of `spec` on `scenario`: every noise level × trial in parallel on
/// the current rayon pool, each trial's rows in its slot, so the rows are the same whatever the
/// thread count. `progress` is called after each trial.
///
/// # Errors
/// Bad settings, a scenario without `[simulation]`, a noise factor the scenario's constraints
/// cannot take, and a trial whose simulation fails (infeasible poses).
pub fn run(
    scenario: &Scenario,
    registry: &Registry,
    spec: &StudySpec,
    command: &str,
    progress: &(dyn Fn(Progress) + Sync),
) -> Result<StudyRun, StudyError> {
    spec.validate()?;
    if scenario.simulation.is_none() {
        return Err(StudyError::NoSimulation {
            path: scenario.path.clone(),
        });
    }
    // A solver that cannot take this problem would give a study of `failed` rows.
    for name in &spec.solvers {
        let solver = armcal_pipeline::solver_for(scenario, registry, Some(name))
            .map_err(|e| StudyError::Spec(e.to_string()))?;
        solver
            .as_solver()
            .supports(&scenario.problem)
            .map_err(|e| StudyError::Spec(format!("--solvers: {e}")))?;
    }
    let poses = crate::poses::Poses::prepare(scenario, spec.design.as_ref())?;
    // Each level's scenario is built once up front (to fail early), then once per worker.
    for &factor in &spec.noise {
        scaled(scenario, registry, factor)?;
    }
    let trials = spec.my_trials();
    let tasks: Vec<(usize, usize)> = (0..spec.noise.len())
        .flat_map(|l| trials.iter().map(move |&t| (l, t)))
        .collect();
    let example_at = example_level(&spec.noise);
    let total = tasks.len();
    let done = AtomicUsize::new(0);
    let outputs: Vec<Result<TrialOutput, StudyError>> = tasks
        .par_iter()
        .map_init(Vec::<Option<Scenario>>::new, |cache, &(level, trial)| {
            if cache.is_empty() {
                cache.resize_with(spec.noise.len(), || None);
            }
            let factor = spec.noise[level];
            let scenario = match &mut cache[level] {
                Some(s) => s,
                empty => empty.insert(scaled(scenario, registry, factor)?),
            };
            let keep = trial == 0 && factor == example_at;
            let out = run_trial(scenario, registry, spec, &poses, factor, trial, keep);
            let n = done.fetch_add(1, Ordering::Relaxed) + 1;
            progress(Progress { done: n, total });
            out
        })
        .collect();
    let mut rows = Vec::new();
    let mut example = None;
    for out in outputs {
        let out = out?;
        rows.extend(out.rows);
        example = example.or(out.example);
    }
    Ok(StudyRun {
        spec: spec.clone(),
        scenario_name: scenario.name.clone(),
        scenario_path: scenario.path.display().to_string(),
        scenario_text: scenario.text.clone(),
        command: command.to_string(),
        rows,
        example,
    })
}

fn scaled(scenario: &Scenario, registry: &Registry, factor: f64) -> Result<Scenario, StudyError> {
    scenario
        .with_noise_factor(factor, registry)
        .map_err(|e| StudyError::Noise {
            factor,
            message: e.to_string(),
        })
}

/// Writes a study's outputs into `dir` (created if missing): `study.json`, `results.csv`,
/// `summary.json`, `example.json` (when the run had the example trial), the figures as SVG and
/// PNG, `report.md` and `report.html`.
pub fn write_outputs(dir: &Path, study: &StudyRun) -> Result<(), StudyError> {
    std::fs::create_dir_all(dir).map_err(|e| StudyError::io(dir, e))?;
    let json = |name: &str, value: &serde_json::Value| {
        let path = dir.join(name);
        let text = serde_json::to_string_pretty(value).map_err(|e| StudyError::io(&path, e))?;
        std::fs::write(&path, text + "\n").map_err(|e| StudyError::io(&path, e))
    };
    let value = |v: Result<serde_json::Value, serde_json::Error>, name: &str| {
        v.map_err(|e| StudyError::io(&dir.join(name), e))
    };
    json(
        "study.json",
        &value(serde_json::to_value(study), "study.json")?,
    )?;
    crate::results::write(&dir.join("results.csv"), &study.rows)?;
    let summary = crate::summarise(&study.spec, &study.scenario_name, &study.rows);
    json("summary.json", &summary)?;
    if let Some(example) = &study.example {
        json(
            "example.json",
            &value(serde_json::to_value(example), "example.json")?,
        )?;
    }
    let figures = crate::figures::draw(study, &summary)?;
    for f in &figures {
        f.figure
            .write(dir, &f.stem)
            .map_err(|e| StudyError::Figure {
                name: f.stem.clone(),
                message: e.to_string(),
            })?;
    }
    crate::report::write(dir, study, &summary, &figures)
}
