//! Combining shard outputs into what one unsharded run writes.

use std::path::{Path, PathBuf};

use crate::{Example, ResultRow, Shard, StudyError, StudyRun};

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, StudyError> {
    let text = std::fs::read_to_string(path).map_err(|e| StudyError::io(path, e))?;
    serde_json::from_str(&text).map_err(|e| StudyError::io(path, e))
}

/// Reads the outputs of shards (`armcal study … --shard i/n --out DIR`) and returns the study
/// an unsharded run would have found: the same settings (shard `1/1`), every row in canonical
/// order, the example trial. The shards must come from the same scenario and settings and
/// together cover every trial once.
///
/// # Errors
/// [`StudyError::Merge`] naming the directory whose settings differ, a trial missing or
/// present twice; read errors naming the file.
pub fn merge(dirs: &[PathBuf], command: &str) -> Result<StudyRun, StudyError> {
    let Some(first) = dirs.first() else {
        return Err(StudyError::Merge("no directories to merge".into()));
    };
    let mut base: StudyRun = read_json(&first.join("study.json"))?;
    let mut rows: Vec<ResultRow> = Vec::new();
    let mut example: Option<Example> = None;
    let mut covered = vec![0usize; base.spec.trials];
    for dir in dirs {
        let study: StudyRun = read_json(&dir.join("study.json"))?;
        let mut a = study.spec.clone();
        let mut b = base.spec.clone();
        a.shard = Shard::ALL;
        b.shard = Shard::ALL;
        if a != b || study.scenario_text != base.scenario_text {
            return Err(StudyError::Merge(format!(
                "{} holds a different study (scenario or settings) from {}",
                dir.display(),
                first.display()
            )));
        }
        for t in study.spec.my_trials() {
            covered[t] += 1;
        }
        rows.extend(crate::results::read(&dir.join("results.csv"))?);
        let path = dir.join("example.json");
        if path.exists() {
            example = example.or(Some(read_json(&path)?));
        }
    }
    if let Some(t) = covered.iter().position(|c| *c != 1) {
        return Err(StudyError::Merge(format!(
            "trial {t} is covered by {} of the shards given (each trial must be in exactly one)",
            covered[t]
        )));
    }
    // Canonical order: by noise level as listed, then trial; a trial's rows keep their order.
    let level = |noise: f64| base.spec.noise.iter().position(|f| *f == noise);
    if let Some(r) = rows.iter().find(|r| level(r.noise).is_none()) {
        return Err(StudyError::Merge(format!(
            "a row has noise factor {}, which the study does not list",
            r.noise
        )));
    }
    rows.sort_by_key(|r| (level(r.noise), r.trial));
    base.spec.shard = Shard::ALL;
    base.rows = rows;
    base.example = example;
    base.command = command.to_string();
    Ok(base)
}
