//! `results.csv`: one row per noise level × trial × solver × quantity.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::StudyError;

/// The columns of `results.csv`, in order.
pub const COLUMNS: [&str; 7] = [
    "noise", "trial", "seed", "solver", "status", "quantity", "value",
];

/// One row of `results.csv`.
///
/// `solver` is a solver's name, or [`crate::BOUND`] for the Cramér–Rao bound of that trial's
/// pose set (its `value` a standard deviation, its `status` `bound`). `quantity` names what
/// `value` is, with its unit as a suffix (`docs/studies.md` lists them): an error against the
/// truth (`active.base.rot_deg`), a signed tangent coordinate of the error
/// (`active.base.pos_x_mm`), the validation mismatch after calibration
/// (`validation.after_mean_mm`), or the solver's `iterations`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResultRow {
    /// The noise factor.
    pub noise: f64,
    /// The trial, 0-based.
    pub trial: usize,
    /// The trial's simulation seed.
    pub seed: u64,
    /// The solver (or `crlb`).
    pub solver: String,
    /// The solver's status (`converged`, `inconsistent`, …; `failed` when it refused the data).
    pub status: String,
    /// What the value is.
    pub quantity: String,
    /// The value (shortest representation that reads back exactly).
    pub value: f64,
}

/// Writes the rows in order.
pub fn write(path: &Path, rows: &[ResultRow]) -> Result<(), StudyError> {
    write_rows(path, rows)
}

/// Writes serialisable rows as CSV, a header from their field names.
pub(crate) fn write_rows<T: Serialize>(path: &Path, rows: &[T]) -> Result<(), StudyError> {
    let io = |e: csv::Error| StudyError::Csv {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let mut w = csv::Writer::from_path(path).map_err(io)?;
    for row in rows {
        w.serialize(row).map_err(io)?;
    }
    w.flush().map_err(|e| StudyError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

/// Reads a `results.csv`; errors name the file, the line and what was expected.
pub fn read(path: &Path) -> Result<Vec<ResultRow>, StudyError> {
    let fail = |message: String| StudyError::Csv {
        path: path.to_path_buf(),
        message,
    };
    let mut r = csv::Reader::from_path(path).map_err(|e| fail(e.to_string()))?;
    let headers: Vec<String> = r
        .headers()
        .map_err(|e| fail(e.to_string()))?
        .iter()
        .map(str::to_string)
        .collect();
    if headers != COLUMNS {
        return Err(fail(format!(
            "line 1: expected the columns {}, got {}",
            COLUMNS.join(","),
            headers.join(",")
        )));
    }
    r.deserialize()
        .enumerate()
        .map(|(i, row)| row.map_err(|e| fail(format!("line {}: {e}", i + 2))))
        .collect()
}
