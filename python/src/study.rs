//! `armcal.study`: a Monte Carlo comparison study, run by `armcal_study::run` on a worker
//! pool, summarised by `armcal_study::summarise` (what `armcal study` prints and writes).

use std::path::PathBuf;

use armcal_study::{Shard, StudySpec};
use pyo3::prelude::*;

use crate::convert::json_to_py;
use crate::error::{Error, argument};

/// Runs `trials` trials per noise factor of `noise` (default `[1.0]`), every solver of
/// `solvers` (default: the scenario's listed ones) on each trial's data, with the Cramér–Rao
/// bound beside them; trial `t` simulates from seed `seed + t` (default: the scenario's). The
/// summary (`summary.json` of `armcal study`) does not depend on `threads` (default: one per
/// core). With `out`, the study's files are written there too (`docs/studies.md`).
#[pyfunction]
#[pyo3(signature = (path, trials, noise=None, solvers=None, seed=None, threads=None, out=None))]
#[allow(clippy::too_many_arguments)]
pub fn study(
    py: Python<'_>,
    path: PathBuf,
    trials: usize,
    noise: Option<Vec<f64>>,
    solvers: Option<Vec<String>>,
    seed: Option<u64>,
    threads: Option<usize>,
    out: Option<PathBuf>,
) -> PyResult<Py<PyAny>> {
    let registry = armcal::default_registry().map_err(Error::from)?;
    let scenario = armcal::scenario::load(&path, &registry).map_err(Error::from)?;
    let seed = match seed.or(scenario.simulation.as_ref().map(|s| s.seed)) {
        Some(s) => s,
        None => {
            return Err(Error::Other(format!(
                "{}: a study needs a [simulation] table",
                path.display()
            ))
            .into());
        }
    };
    let solvers = match solvers {
        Some(s) if !s.is_empty() => s,
        _ => scenario.solvers.iter().map(|s| s.solver.label()).collect(),
    };
    let spec = StudySpec {
        trials,
        noise: noise.unwrap_or_else(|| vec![1.0]),
        solvers,
        seed,
        shard: Shard::ALL,
        design: None,
    };
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(t) = threads {
        if t == 0 {
            return Err(argument("threads must be at least 1").into());
        }
        pool = pool.num_threads(t);
    }
    let pool = pool
        .build()
        .map_err(|e| Error::Other(format!("starting the worker threads: {e}")))?;
    let command = format!(
        "armcal.study({:?}, trials={trials})",
        path.display().to_string()
    );
    let summary = py.detach(|| -> Result<serde_json::Value, Error> {
        let run =
            pool.install(|| armcal_study::run(&scenario, &registry, &spec, &command, &|_| {}))?;
        if let Some(dir) = &out {
            armcal_study::write_outputs(dir, &run)?;
        }
        Ok(armcal_study::summarise(
            &run.spec,
            &run.scenario_name,
            &run.rows,
        ))
    })?;
    json_to_py(py, &summary)
}
