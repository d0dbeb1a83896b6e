//! `summary.json`: per noise level, per solver, per quantity the statistics over the trials,
//! the bound, each solver's efficiency, and the bound's own check. A pure function of the
//! rows (in canonical order) and the spec, so a merge of shards gives the same bytes.

use std::collections::BTreeMap;

use serde_json::{Value, json};

use crate::{BOUND, ResultRow, StudySpec};

/// The solver whose Monte Carlo spread checks the bound (the efficient estimator).
pub const BOUND_CHECK_SOLVER: &str = "lm";

/// The solver of the bound's check among `solvers`: `lm`, else the `lm` entry that estimates
/// the kinematics too (the bound frees them), else the first `lm` entry.
pub(crate) fn bound_check_solver(solvers: &[String]) -> Option<&String> {
    let lm = |s: &&String| s.as_str() == BOUND_CHECK_SOLVER || s.starts_with("lm (");
    solvers
        .iter()
        .find(|s| s.as_str() == BOUND_CHECK_SOLVER)
        .or_else(|| {
            solvers
                .iter()
                .find(|s| lm(s) && s.contains("kinematics free"))
        })
        .or_else(|| solvers.iter().find(lm))
}

/// Whether a quantity is a signed tangent coordinate (`…_deg`/`…_mm` with an axis) rather
/// than an error magnitude.
pub(crate) fn is_coordinate(quantity: &str) -> bool {
    ["rot_x_", "rot_y_", "rot_z_", "pos_x_", "pos_y_", "pos_z_"]
        .iter()
        .any(|c| {
            quantity
                .rsplit('.')
                .next()
                .is_some_and(|last| last.starts_with(c))
        })
}

/// Whether a quantity is an error against the truth (a parameter group of the efficiency).
pub(crate) fn is_error(quantity: &str) -> bool {
    ["rot_deg", "pos_mm", "axis_deg", "perp_mm"]
        .iter()
        .any(|s| quantity.ends_with(&format!(".{s}")))
}

fn statistics(values: &[f64]) -> Value {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let rms = (values.iter().map(|v| v * v).sum::<f64>() / n).sqrt();
    let std = if values.len() > 1 {
        (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        0.0
    };
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let quantile = |q: f64| sorted[((q * (n - 1.0)).round() as usize).min(sorted.len() - 1)];
    json!({
        "count": values.len(),
        "mean": mean,
        "rms": rms,
        "std": std,
        "median": quantile(0.5),
        "p95": quantile(0.95),
        "max": sorted[sorted.len() - 1],
    })
}

/// The summary of a study's rows (see the module documentation and `docs/studies.md`).
pub fn summarise(spec: &StudySpec, scenario_name: &str, rows: &[ResultRow]) -> Value {
    let mut levels = Vec::new();
    for &noise in &spec.noise {
        let at: Vec<&ResultRow> = rows.iter().filter(|r| r.noise == noise).collect();
        // quantity → values, per solver, in row order (canonical: by trial).
        let collect = |solver: &str| {
            let mut out: BTreeMap<String, Vec<f64>> = BTreeMap::new();
            for r in at.iter().filter(|r| r.solver == solver) {
                out.entry(r.quantity.clone()).or_default().push(r.value);
            }
            out
        };
        let bound = collect(BOUND);
        // The bound's RMS standard deviation over the trials: √(mean σ²).
        let bound_rms: BTreeMap<String, f64> = bound
            .iter()
            .map(|(q, s)| {
                let ms = s.iter().map(|v| v * v).sum::<f64>() / s.len() as f64;
                (q.clone(), ms.sqrt())
            })
            .collect();

        let mut solvers = serde_json::Map::new();
        for name in &spec.solvers {
            let mut status: BTreeMap<String, usize> = BTreeMap::new();
            let mut trials_seen = std::collections::BTreeSet::new();
            for r in at.iter().filter(|r| r.solver == *name) {
                if trials_seen.insert(r.trial) {
                    *status.entry(r.status.clone()).or_default() += 1;
                }
            }
            let mut values = collect(name);
            let verdicts: BTreeMap<String, usize> = values
                .iter()
                .filter_map(|(q, v)| {
                    let kind = q.strip_prefix(crate::trial::VERDICT_PREFIX)?;
                    Some((kind.to_string(), v.len()))
                })
                .collect();
            values.retain(|q, _| !q.starts_with(crate::trial::VERDICT_PREFIX));
            let quantities: serde_json::Map<String, Value> = values
                .iter()
                .map(|(q, v)| (q.clone(), statistics(v)))
                .collect();
            // CRLB mean square over the solver's mean square, per error quantity.
            let efficiency: serde_json::Map<String, Value> = values
                .iter()
                .filter(|(q, _)| is_error(q))
                .filter_map(|(q, v)| {
                    let b = bound_rms.get(q)?;
                    let ms = v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64;
                    (ms > 0.0).then(|| (q.clone(), json!(b * b / ms)))
                })
                .collect();
            solvers.insert(
                name.clone(),
                json!({
                    "status": status,
                    "verdict": verdicts,
                    "quantities": quantities,
                    "efficiency": efficiency
                }),
            );
        }

        // The bound's own check: the spread of the efficient solver's signed coordinate
        // errors against the predicted standard deviations.
        let check = bound_check_solver(&spec.solvers).map(|checked| {
            let values = collect(checked);
            let mut coordinates = serde_json::Map::new();
            let mut worst: f64 = 0.0;
            for (q, predicted) in bound_rms.iter().filter(|(q, _)| is_coordinate(q)) {
                let Some(v) = values.get(q).filter(|v| v.len() > 1) else {
                    continue;
                };
                let n = v.len() as f64;
                let mean = v.iter().sum::<f64>() / n;
                let spread = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
                let ratio = spread / predicted;
                worst = worst.max((ratio - 1.0).abs());
                coordinates.insert(
                    q.clone(),
                    json!({ "predicted_sigma": predicted, "observed_std": spread, "ratio": ratio }),
                );
            }
            json!({
                "solver": checked,
                "coordinates": coordinates,
                "largest_relative_deviation": worst,
            })
        });

        let bound_json: serde_json::Map<String, Value> = bound_rms
            .iter()
            .map(|(q, b)| {
                (
                    q.clone(),
                    json!({ "rms_sigma": b, "trials": bound[q].len() }),
                )
            })
            .collect();
        levels.push(json!({
            "noise": noise,
            "solvers": solvers,
            "bound": bound_json,
            "bound_check": check,
        }));
    }
    json!({
        "scenario": scenario_name,
        "armcal_version": env!("CARGO_PKG_VERSION"),
        "trials": spec.trials,
        "seed": spec.seed,
        "noise": spec.noise,
        "solvers": spec.solvers,
        "levels": levels,
    })
}
