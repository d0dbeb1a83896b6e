//! What a basin study writes: `basin.csv` (one row per run), `basin.json` (the settings and
//! the rates per solver and initial error), `basin.md` (the tables) and one figure per solver.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use armcal_plots::Series;
use serde_json::{Value, json};

use super::BasinRun;
use crate::StudyError;

/// The columns of `basin.csv`, in order.
pub const BASIN_COLUMNS: [&str; 12] = [
    "solver",
    "rotation_deg",
    "translation_mm",
    "trial",
    "seed",
    "status",
    "verdict",
    "correct",
    "worst_sigma",
    "worst_quantity",
    "rot_error_deg",
    "pos_error_mm",
];

/// Counts of one solver at one initial error.
#[derive(Debug, Default, Clone, Copy)]
struct Cell {
    runs: usize,
    converged: usize,
    correct: usize,
    succeeded: usize,
    false_convergence: usize,
}

fn cells(run: &BasinRun, solver: &str) -> Vec<(f64, f64, Cell)> {
    let spec = &run.spec;
    let mut out = Vec::new();
    for &r in &spec.rotations_deg {
        for &t in &spec.translations_mm {
            let mut cell = Cell::default();
            for row in run.rows.iter().filter(|row| {
                row.solver == solver && row.rotation_deg == r && row.translation_mm == t
            }) {
                cell.runs += 1;
                cell.converged += usize::from(row.status == "converged");
                cell.correct += usize::from(row.correct);
                cell.succeeded += usize::from(row.succeeded());
                cell.false_convergence += usize::from(row.false_convergence());
            }
            out.push((r, t, cell));
        }
    }
    out
}

fn rate(n: usize, of: usize) -> f64 {
    if of == 0 {
        f64::NAN
    } else {
        n as f64 / of as f64
    }
}

/// The settings and, per solver and initial error, the runs, how many converged, succeeded
/// (converged and correct) and converged falsely, and each status's count.
pub fn basin_summary(run: &BasinRun) -> Value {
    let mut solvers = serde_json::Map::new();
    for solver in &run.spec.solvers {
        let label = solver.trim();
        let grid: Vec<Value> = cells(run, label)
            .into_iter()
            .map(|(r, t, c)| {
                let mut statuses = BTreeMap::<&str, usize>::new();
                for row in run.rows.iter().filter(|row| {
                    row.solver == label && row.rotation_deg == r && row.translation_mm == t
                }) {
                    *statuses.entry(row.status.as_str()).or_default() += 1;
                }
                json!({
                    "rotation_deg": r,
                    "translation_mm": t,
                    "runs": c.runs,
                    "converged": c.converged,
                    "correct": c.correct,
                    "succeeded": c.succeeded,
                    "false_convergence": c.false_convergence,
                    "success_rate": rate(c.succeeded, c.runs),
                    "status": statuses,
                })
            })
            .collect();
        let false_total: usize = run
            .rows
            .iter()
            .filter(|row| row.solver == label && row.false_convergence())
            .count();
        solvers.insert(
            label.to_string(),
            json!({ "false_convergence": false_total, "grid": grid }),
        );
    }
    json!({
        "scenario": run.scenario_name,
        "command": run.command,
        "spec": run.spec,
        "solvers": solvers,
    })
}

/// Writes `basin.csv`, `basin.json`, `basin.md` and `basin_<solver>.svg|png` into `dir`
/// (created if missing).
///
/// # Errors
/// A file that cannot be written, a figure that cannot be drawn.
pub fn write_basin(dir: &Path, run: &BasinRun) -> Result<(), StudyError> {
    std::fs::create_dir_all(dir).map_err(|e| StudyError::io(dir, e))?;
    crate::results::write_rows(&dir.join("basin.csv"), &run.rows)?;
    let summary = basin_summary(run);
    let path = dir.join("basin.json");
    let text = serde_json::to_string_pretty(&summary).map_err(|e| StudyError::io(&path, e))?;
    std::fs::write(&path, text + "\n").map_err(|e| StudyError::io(&path, e))?;
    let mut md = markdown(run);
    for (i, solver) in run.spec.solvers.iter().enumerate() {
        let label = solver.trim();
        let stem = format!("basin_{}", i + 1);
        let series: Vec<Series> = run
            .spec
            .translations_mm
            .iter()
            .map(|&t| {
                Series::new(
                    format!("{t} mm"),
                    cells(run, label)
                        .into_iter()
                        .filter(|(_, ct, _)| *ct == t)
                        .map(|(r, _, c)| (r, rate(c.succeeded, c.runs))),
                )
            })
            .collect();
        let figure = armcal_plots::rate_vs(
            &format!("{label}: success rate"),
            "initial rotation error (°)",
            "converged and correct",
            &series,
        )
        .map_err(|e| StudyError::Figure {
            name: stem.clone(),
            message: e.to_string(),
        })?;
        figure.write(dir, &stem).map_err(|e| StudyError::Figure {
            name: stem.clone(),
            message: e.to_string(),
        })?;
        let _ = writeln!(md, "\n![{label}]({stem}.svg)");
    }
    let path = dir.join("basin.md");
    std::fs::write(&path, md).map_err(|e| StudyError::io(&path, e))
}

/// Per solver, the success rate (converged and correct) by initial rotation (rows) and
/// translation (columns) error, and the false convergences.
fn markdown(run: &BasinRun) -> String {
    let spec = &run.spec;
    let mut md = format!(
        "# Convergence basin: {}\n\n`{}`\n\n{} trials per initial error; the start of `{}` \
         moved from the truth; each cell: the runs that succeeded (`converged` and every \
         bounded error within {} σ of the Cramér–Rao bound), and in brackets those that were \
         correct whatever their status (an `inconsistent` estimate can be close).\n",
        run.scenario_name, run.command, spec.trials, spec.frame, spec.tolerance_sigma
    );
    for solver in &spec.solvers {
        let label = solver.trim();
        let grid = cells(run, label);
        let false_total: usize = grid.iter().map(|(_, _, c)| c.false_convergence).sum();
        let _ = write!(
            md,
            "\n## {label}\n\nfalse convergences: {false_total}\n\n| rotation \\ translation |"
        );
        for t in &spec.translations_mm {
            let _ = write!(md, " {t} mm |");
        }
        md.push_str("\n|---|");
        md.push_str(&"---|".repeat(spec.translations_mm.len()));
        md.push('\n');
        for r in &spec.rotations_deg {
            let _ = write!(md, "| {r}° |");
            for (_, _, c) in grid.iter().filter(|(cr, _, _)| cr == r) {
                let _ = write!(
                    md,
                    " {:.0}% ({:.0}%) |",
                    100.0 * rate(c.succeeded, c.runs),
                    100.0 * rate(c.correct, c.runs)
                );
            }
            md.push('\n');
        }
    }
    md
}
