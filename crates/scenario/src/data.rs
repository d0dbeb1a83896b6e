//! Measurement CSV files (`docs/data-format.md`): a header row, a `constraint` column with the
//! id of the virtual constraint, and one column `<robot>.q<j>` per joint, in SI units.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use armcal_kinematics::JointKind;
use armcal_problem::{Column, Dataset, Problem, Row, Sample, System};

/// The name of the column holding the virtual-constraint id.
pub const CONSTRAINT_COLUMN: &str = "constraint";

/// A data file that cannot be read or written. Messages name the file and, for a bad cell,
/// its line and column:
/// ``data/m.csv:4: column `active.q3`: cannot read "abc": expected a number in radians``.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DataFileError {
    /// The file could not be opened or read.
    #[error("{}: cannot read: {error}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        error: std::io::Error,
    },
    /// The file could not be written.
    #[error("{}: cannot write: {error}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        error: std::io::Error,
    },
    /// The file is empty: not even a header row.
    #[error("{}: the file is empty; expected a header row with the columns {}", path.display(), expected.join(","))]
    Empty {
        /// The file.
        path: PathBuf,
        /// The columns the system needs.
        expected: Vec<String>,
    },
    /// A header without data rows.
    #[error("{}: no data rows after the header", path.display())]
    NoRows {
        /// The file.
        path: PathBuf,
    },
    /// Required columns are missing from the header.
    #[error(
        "{}:1: missing column{} {}; expected the columns {} (other columns are ignored)",
        path.display(),
        if missing.len() == 1 { "" } else { "s" },
        missing.iter().map(|c| format!("`{c}`")).collect::<Vec<_>>().join(", "),
        expected.join(",")
    )]
    MissingColumns {
        /// The file.
        path: PathBuf,
        /// The missing columns.
        missing: Vec<String>,
        /// All columns the system needs.
        expected: Vec<String>,
    },
    /// A required column appears twice, so which one to use is ambiguous.
    #[error("{}:1: column `{column}` appears more than once", path.display())]
    DuplicateColumn {
        /// The file.
        path: PathBuf,
        /// The column.
        column: String,
    },
    /// A row with fewer cells than the header.
    #[error("{}:{line}: the row has {cells} cells but the header has {expected} columns", path.display())]
    ShortRow {
        /// The file.
        path: PathBuf,
        /// The 1-based line.
        line: usize,
        /// Cells in the row.
        cells: usize,
        /// Columns in the header.
        expected: usize,
    },
    /// A cell that is not what its column needs.
    #[error("{}:{line}: column `{column}`: cannot read {text:?}: {expected}", path.display())]
    BadCell {
        /// The file.
        path: PathBuf,
        /// The 1-based line.
        line: usize,
        /// The column's name.
        column: String,
        /// The cell as written.
        text: String,
        /// What was expected ("expected a number in radians", "expected a finite number", …).
        expected: String,
    },
    /// The file is not valid CSV (e.g. not UTF-8, an unterminated quote).
    #[error("{}{}: {message}", path.display(), line.map(|l| format!(":{l}")).unwrap_or_default())]
    Csv {
        /// The file.
        path: PathBuf,
        /// The 1-based line, if known.
        line: Option<usize>,
        /// The CSV reader's message.
        message: String,
    },
    /// A dataset that does not match the system it is written for.
    #[error("{}: row {row}: {message}", path.display())]
    BadRow {
        /// The file being written.
        path: PathBuf,
        /// The 1-based row of the dataset.
        row: usize,
        /// What is wrong.
        message: String,
    },
}

/// One joint column: its name, robot and joint index, and the unit its values are in.
struct JointColumn {
    name: String,
    robot: usize,
    unit: &'static str,
}

fn joint_columns(system: &System) -> Vec<JointColumn> {
    let mut out = Vec::new();
    for robot in &system.robots {
        let Some(chain) = system.nominal.chains.get(robot.id.0) else {
            continue;
        };
        let joints = chain.links.iter().filter(|l| l.is_joint());
        for (j, link) in joints.enumerate() {
            out.push(JointColumn {
                name: format!("{}.q{}", robot.name, j + 1),
                robot: robot.id.0,
                unit: if link.joint == JointKind::Prismatic {
                    "metres"
                } else {
                    "radians"
                },
            });
        }
    }
    out
}

/// The measurement columns of a problem's constraints (see [`armcal_problem::Constraint::columns`]).
///
/// At most one constraint may declare any, since [`Row::measurement`] holds one constraint's
/// values; the scenario loader rejects a second.
pub fn measurement_columns(problem: &Problem) -> Vec<Column> {
    problem
        .constraints
        .iter()
        .map(|c| c.columns())
        .find(|c| !c.is_empty())
        .unwrap_or_default()
}

/// The columns a data file for `problem` must have, in the order [`write_dataset`] writes
/// them: `constraint`, then `<robot>.q1`, `<robot>.q2`, … for every robot in id order, then
/// the constraint's measurement columns.
pub fn expected_columns(problem: &Problem) -> Vec<String> {
    std::iter::once(CONSTRAINT_COLUMN.to_string())
        .chain(joint_columns(&problem.system).into_iter().map(|c| c.name))
        .chain(measurement_columns(problem).into_iter().map(|c| c.name))
        .collect()
}

/// Reads a measurement CSV for `problem`.
///
/// Columns may come in any order and extra columns are ignored. Each row becomes a [`Row`]
/// with `line` = the `constraint` cell, the joint values per robot (in [`armcal_problem::RobotId`]
/// order), the measurement columns' values and `source_line` = its 1-based line in the file.
pub fn read_dataset(path: &Path, problem: &Problem) -> Result<Dataset, DataFileError> {
    let system = &problem.system;
    let joints = joint_columns(system);
    let measured = measurement_columns(problem);
    let expected = expected_columns(problem);
    let mut rows = Vec::new();
    for (line, cells) in read_table(path, &expected)? {
        let bad = |column: &str, text: &str, expected: String| DataFileError::BadCell {
            path: path.into(),
            line,
            column: column.to_string(),
            text: text.to_string(),
            expected,
        };
        let id: u32 = cells[0].parse().map_err(|_| {
            bad(
                CONSTRAINT_COLUMN,
                &cells[0],
                "expected a non-negative integer (the id of the virtual constraint)".into(),
            )
        })?;
        let mut sample = Sample {
            joints: vec![Vec::new(); system.robots.len()],
            measured: vec![],
        };
        let number = |column: &str, unit: &str, text: &str| {
            parse_finite(text).map_err(|e| {
                bad(
                    column,
                    text,
                    e.unwrap_or_else(|| format!("expected a number in {unit}")),
                )
            })
        };
        for (col, text) in joints.iter().zip(&cells[1..]) {
            let v = number(&col.name, col.unit, text)?;
            if let Some(robot) = sample.joints.get_mut(col.robot) {
                robot.push(v);
            }
        }
        let measurement = measured
            .iter()
            .zip(&cells[1 + joints.len()..])
            .map(|(col, text)| number(&col.name, col.quantity.unit(), text))
            .collect::<Result<Vec<f64>, _>>()?;
        rows.push(Row {
            line: id,
            sample,
            measurement,
            source_line: line,
        });
    }
    Ok(Dataset {
        rows,
        source: Some(path.to_path_buf()),
    })
}

/// A finite number; `Err(None)` if the text is not a number, `Err(Some(..))` if it is not finite.
pub(crate) fn parse_finite(text: &str) -> Result<f64, Option<String>> {
    let v: f64 = text.parse().map_err(|_| None)?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Some("expected a finite number".into()))
    }
}

/// The cells of the `expected` columns of a CSV file (in that order), row by row, with each
/// row's 1-based line. Columns may come in any order; other columns are ignored; blank lines
/// are skipped. An empty file, missing or duplicated columns, short rows and a file without
/// rows are errors naming the file (and line).
pub(crate) fn read_table(
    path: &Path,
    expected: &[String],
) -> Result<Vec<(usize, Vec<String>)>, DataFileError> {
    let bytes = std::fs::read(path).map_err(|error| DataFileError::Read {
        path: path.into(),
        error,
    })?;
    // The csv crate's line counter skips blank lines; count them from byte offsets instead.
    let lines = Lines::new(&bytes);
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true) // short rows are reported below, with their line
        .trim(csv::Trim::All)
        .from_reader(bytes.as_slice());
    let csv_error = |e: csv::Error| csv_error(path, &lines, e);

    let header = reader.headers().map_err(csv_error)?.clone();
    if header.is_empty() || (header.len() == 1 && header.get(0) == Some("")) {
        return Err(DataFileError::Empty {
            path: path.into(),
            expected: expected.to_vec(),
        });
    }
    let mut index: BTreeMap<&str, usize> = BTreeMap::new();
    for (i, name) in header.iter().enumerate() {
        if index.insert(name, i).is_some() && expected.iter().any(|e| e == name) {
            return Err(DataFileError::DuplicateColumn {
                path: path.into(),
                column: name.to_string(),
            });
        }
    }
    let missing: Vec<String> = expected
        .iter()
        .filter(|n| !index.contains_key(n.as_str()))
        .cloned()
        .collect();
    if !missing.is_empty() {
        return Err(DataFileError::MissingColumns {
            path: path.into(),
            missing,
            expected: expected.to_vec(),
        });
    }
    let columns: Vec<usize> = expected.iter().map(|n| index[n.as_str()]).collect();

    let mut rows = Vec::new();
    for record in reader.records() {
        let record = record.map_err(csv_error)?;
        let line = record.position().map_or(0, |p| lines.line(p));
        // A blank line reads as one empty cell; skip it rather than call it a short row.
        if record.len() == 1 && record.get(0) == Some("") {
            continue;
        }
        if record.len() < header.len() {
            return Err(DataFileError::ShortRow {
                path: path.into(),
                line,
                cells: record.len(),
                expected: header.len(),
            });
        }
        rows.push((
            line,
            columns
                .iter()
                .map(|&i| record.get(i).unwrap_or("").to_string())
                .collect(),
        ));
    }
    if rows.is_empty() {
        return Err(DataFileError::NoRows { path: path.into() });
    }
    Ok(rows)
}

/// 1-based line numbers of records.
struct Lines<'a> {
    bytes: &'a [u8],
    newlines: Vec<usize>,
}

impl<'a> Lines<'a> {
    fn new(bytes: &'a [u8]) -> Self {
        let newlines = bytes
            .iter()
            .enumerate()
            .filter(|(_, b)| **b == b'\n')
            .map(|(i, _)| i)
            .collect();
        Lines { bytes, newlines }
    }

    /// A record's position is where the reader started, before any blank lines it skipped.
    fn line(&self, p: &csv::Position) -> usize {
        let mut offset = usize::try_from(p.byte())
            .unwrap_or(usize::MAX)
            .min(self.bytes.len());
        while matches!(self.bytes.get(offset), Some(b'\n' | b'\r')) {
            offset += 1;
        }
        self.newlines.partition_point(|&n| n < offset) + 1
    }
}

fn csv_error(path: &Path, lines: &Lines<'_>, e: csv::Error) -> DataFileError {
    let line = e.position().map(|p| lines.line(p));
    let message = e.to_string();
    match e.into_kind() {
        csv::ErrorKind::Io(error) => DataFileError::Read {
            path: path.into(),
            error,
        },
        _ => DataFileError::Csv {
            path: path.into(),
            line,
            message,
        },
    }
}

/// Writes a dataset as a measurement CSV for `problem`, with the columns of
/// [`expected_columns`]. Values are written with the shortest representation that reads back
/// to the same `f64`, so [`read_dataset`] returns exactly what was written.
pub fn write_dataset(path: &Path, problem: &Problem, data: &Dataset) -> Result<(), DataFileError> {
    let system = &problem.system;
    let joints = joint_columns(system);
    let measured = measurement_columns(problem);
    let mut records = Vec::with_capacity(data.rows.len());
    for (i, row) in data.rows.iter().enumerate() {
        let bad = |message: String| DataFileError::BadRow {
            path: path.into(),
            row: i + 1,
            message,
        };
        let mut record = vec![row.line.to_string()];
        for robot in &system.robots {
            let dof = joints.iter().filter(|c| c.robot == robot.id.0).count();
            let q = row
                .sample
                .joints
                .get(robot.id.0)
                .map_or(&[][..], Vec::as_slice);
            if q.len() != dof {
                return Err(bad(format!(
                    "robot `{}` has {} joint values, expected {dof}",
                    robot.name,
                    q.len()
                )));
            }
            if let Some(v) = q.iter().find(|v| !v.is_finite()) {
                return Err(bad(format!(
                    "robot `{}` has a non-finite joint value {v}",
                    robot.name
                )));
            }
            // `{:?}` is Rust's shortest round-trip formatting of an f64.
            record.extend(q.iter().map(|v| format!("{v:?}")));
        }
        if row.measurement.len() != measured.len() {
            return Err(bad(format!(
                "{} measurement values, expected {} ({})",
                row.measurement.len(),
                measured.len(),
                measured
                    .iter()
                    .map(|c| c.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        if let Some(v) = row.measurement.iter().find(|v| !v.is_finite()) {
            return Err(bad(format!("a non-finite measurement value {v}")));
        }
        record.extend(row.measurement.iter().map(|v| format!("{v:?}")));
        records.push(record);
    }
    let write_error = |e: csv::Error| {
        let message = e.to_string();
        let error = match e.into_kind() {
            csv::ErrorKind::Io(error) => error,
            _ => std::io::Error::other(message),
        };
        DataFileError::Write {
            path: path.into(),
            error,
        }
    };
    let mut writer = csv::Writer::from_path(path).map_err(write_error)?;
    writer
        .write_record(expected_columns(problem))
        .map_err(write_error)?;
    for record in &records {
        writer.write_record(record).map_err(write_error)?;
    }
    writer.flush().map_err(|error| DataFileError::Write {
        path: path.into(),
        error,
    })
}
