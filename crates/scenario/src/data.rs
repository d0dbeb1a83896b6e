//! Measurement CSV files (`docs/data-format.md`): a header row, a `block` column naming the
//! constraint block (when there are several), a `constraint` column with the id of the
//! virtual constraint, one column `<robot>.q<j>` per joint and the blocks' measurement
//! columns, in SI units.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use armcal_kinematics::JointKind;
use armcal_problem::{BlockReach, Column, Dataset, Problem, RobotId, Row, Sample, System};

/// The name of the column holding the virtual-constraint id.
pub const CONSTRAINT_COLUMN: &str = "constraint";

/// The name of the column holding a row's constraint block (required when a scenario has
/// several blocks).
pub const BLOCK_COLUMN: &str = "block";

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
    /// A joint value outside its joint's limits.
    #[error(
        "{}:{line}: column `{column}`: {value} {unit} is outside the joint's limits [{:.4}, {:.4}] {unit}{} (the scenario's `limits`)",
        path.display(),
        limits[0],
        limits[1],
        if *unit == "radians" {
            format!(" = [{:.1}°, {:.1}°]", limits[0].to_degrees(), limits[1].to_degrees())
        } else {
            String::new()
        }
    )]
    OutOfLimits {
        /// The file.
        path: PathBuf,
        /// The 1-based line.
        line: usize,
        /// The column's name.
        column: String,
        /// The value read.
        value: f64,
        /// The joint's limits (SI).
        limits: [f64; 2],
        /// The unit of the value and the limits.
        unit: &'static str,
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

/// One joint column: its name, robot, unit and limits.
struct JointColumn {
    name: String,
    robot: usize,
    unit: &'static str,
    /// The joint's limits (SI), if any.
    limits: Option<[f64; 2]>,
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
                limits: link.limits,
            });
        }
    }
    out
}

/// How far (rad or m) a logged joint value may lie outside its limits: rounding of the unit
/// conversion, not a reading.
const LIMIT_SLACK: f64 = 1e-9;

/// The measurement columns of a problem's blocks ([`armcal_problem::Constraint::columns`]):
/// each name once, in the order the blocks first declare them. Blocks may share a column
/// (every pose block reads `camera.x` …); a row's block says whose it is.
pub fn measurement_columns(problem: &Problem) -> Vec<Column> {
    let mut out: Vec<Column> = Vec::new();
    for block in &problem.constraints {
        for c in block.columns() {
            if !out.iter().any(|o| o.name == c.name) {
                out.push(c);
            }
        }
    }
    out
}

/// Per block: the positions in [`measurement_columns`] of its own columns, in its order,
/// and the robots whose joints its rows must give.
struct BlockColumns {
    measured: Vec<usize>,
    robots: Vec<bool>,
}

#[allow(
    clippy::expect_used,
    reason = "the measured columns are collected from these blocks"
)]
fn block_columns(problem: &Problem, measured: &[Column]) -> Vec<BlockColumns> {
    let system = &problem.system;
    if problem.constraints.is_empty() {
        // No block yet: rows carry joints only, of every robot.
        return vec![BlockColumns {
            measured: Vec::new(),
            robots: vec![true; system.robots.len()],
        }];
    }
    problem
        .constraints
        .iter()
        .map(|block| {
            let reach = BlockReach::of(system, block.as_ref()).ok();
            let mut robots = vec![true; system.robots.len()];
            if let Some(reach) = reach.filter(|r| r.declared) {
                for (r, needed) in robots.iter_mut().enumerate() {
                    *needed = reach.robots.contains(&RobotId(r));
                }
            }
            BlockColumns {
                measured: block
                    .columns()
                    .iter()
                    .map(|c| {
                        measured
                            .iter()
                            .position(|m| m.name == c.name)
                            .expect("measurement_columns holds every block's columns")
                    })
                    .collect(),
                robots,
            }
        })
        .collect()
}

/// Whether data files of `problem` carry the column `block`: when it has several blocks.
fn has_block_column(problem: &Problem) -> bool {
    problem.constraints.len() > 1
}

/// The columns a data file for `problem` must have, in the order [`write_dataset`] writes
/// them: `block` (when the problem has several blocks), `constraint`, then `<robot>.q1`,
/// `<robot>.q2`, … for every robot in id order, then the blocks' measurement columns.
pub fn expected_columns(problem: &Problem) -> Vec<String> {
    has_block_column(problem)
        .then(|| BLOCK_COLUMN.to_string())
        .into_iter()
        .chain(std::iter::once(CONSTRAINT_COLUMN.to_string()))
        .chain(joint_columns(&problem.system).into_iter().map(|c| c.name))
        .chain(measurement_columns(problem).into_iter().map(|c| c.name))
        .collect()
}

/// Reads a measurement CSV for `problem`.
///
/// Columns may come in any order and extra columns are ignored. Each row becomes a [`Row`]
/// with `block` = the index of the block its `block` cell names (the only block when the
/// problem has one and the file no `block` column), `line` = its `constraint` cell, the joint
/// values per robot (in [`armcal_problem::RobotId`] order; empty for a robot off the block's
/// paths whose cells are empty), its block's measurement values and `source_line` = its
/// 1-based line in the file. A joint value outside its joint's limits is an error.
pub fn read_dataset(path: &Path, problem: &Problem) -> Result<Dataset, DataFileError> {
    let bytes = read_file(path)?;
    dataset_from_bytes(&bytes, path, problem)
}

/// [`read_dataset`] of a file's contents: `bytes` are read as the file `path` would be, and
/// `path` is named in errors and kept as the dataset's [`Dataset::source`]; the file itself
/// is not read.
pub fn dataset_from_bytes(
    bytes: &[u8],
    path: &Path,
    problem: &Problem,
) -> Result<Dataset, DataFileError> {
    let system = &problem.system;
    let joints = joint_columns(system);
    let measured = measurement_columns(problem);
    let per_block = block_columns(problem, &measured);
    let expected = expected_columns(problem);
    let block_names = match problem.block_names() {
        names if names.is_empty() => vec!["(none)"],
        names => names,
    };
    // A single-block file may still name its block.
    let optional: Vec<String> = if has_block_column(problem) {
        Vec::new()
    } else {
        vec![BLOCK_COLUMN.to_string()]
    };
    let first_joint = expected.len() - joints.len() - measured.len();
    let mut rows = Vec::new();
    for (line, cells, extra) in read_table(bytes, path, &expected, &optional)? {
        let bad = |column: &str, text: &str, expected: String| DataFileError::BadCell {
            path: path.into(),
            line,
            column: column.to_string(),
            text: text.to_string(),
            expected,
        };
        let block_cell = if has_block_column(problem) {
            Some(cells[0].as_str())
        } else {
            extra[0].as_deref()
        };
        let block = match block_cell {
            None => 0,
            Some(text) => block_names.iter().position(|n| *n == text).ok_or_else(|| {
                bad(
                    BLOCK_COLUMN,
                    text,
                    format!(
                        "expected the name of a constraint block: {}",
                        block_names.join(", ")
                    ),
                )
            })?,
        };
        let id_text = &cells[first_joint - 1];
        let id: u32 = id_text.parse().map_err(|_| {
            bad(
                CONSTRAINT_COLUMN,
                id_text,
                "expected a non-negative integer (the id of the virtual constraint)".into(),
            )
        })?;
        let needs = &per_block[block].robots;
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
        for robot in &system.robots {
            let columns: Vec<(&JointColumn, &String)> = joints
                .iter()
                .zip(&cells[first_joint..])
                .filter(|(c, _)| c.robot == robot.id.0)
                .collect();
            let blank = columns.iter().filter(|(_, t)| t.is_empty()).count();
            if blank == columns.len() && !columns.is_empty() && !needs[robot.id.0] {
                continue; // a robot off this block's paths: no reading needed
            }
            for (col, text) in columns {
                if text.is_empty() {
                    let why = if needs[robot.id.0] {
                        format!(
                            "expected a number in {}: robot `{}` is on the path of block `{}`",
                            col.unit, robot.name, block_names[block]
                        )
                    } else {
                        format!(
                            "expected a number in {}, or every joint of robot `{}` empty (it is off the path of block `{}`)",
                            col.unit, robot.name, block_names[block]
                        )
                    };
                    return Err(bad(&col.name, text, why));
                }
                let v = number(&col.name, col.unit, text)?;
                if let Some([lo, hi]) = col.limits {
                    if v < lo - LIMIT_SLACK || v > hi + LIMIT_SLACK {
                        return Err(DataFileError::OutOfLimits {
                            path: path.into(),
                            line,
                            column: col.name.clone(),
                            value: v,
                            limits: [lo, hi],
                            unit: col.unit,
                        });
                    }
                }
                sample.joints[robot.id.0].push(v);
            }
        }
        let measured_cells = &cells[first_joint + joints.len()..];
        let measurement = per_block[block]
            .measured
            .iter()
            .map(|&k| {
                let (col, text) = (&measured[k], &measured_cells[k]);
                number(&col.name, col.quantity.unit(), text)
            })
            .collect::<Result<Vec<f64>, _>>()?;
        rows.push(Row {
            block,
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

/// A row of a table: its 1-based line, the cells of the expected columns and those of the
/// optional columns (`None` where the file does not have the column).
pub(crate) type TableRow = (usize, Vec<String>, Vec<Option<String>>);

/// The contents of a data file.
pub(crate) fn read_file(path: &Path) -> Result<Vec<u8>, DataFileError> {
    std::fs::read(path).map_err(|error| DataFileError::Read {
        path: path.into(),
        error,
    })
}

/// The cells of the `expected` columns of a CSV file's contents `bytes` (in that order), row by
/// row, with each row's 1-based line, and the cells of the `optional` columns the file has.
/// Columns may come in any order; other columns are ignored; blank lines are skipped. An empty
/// file, missing or duplicated columns, short rows and a file without rows are errors naming
/// the file `path` (and line).
pub(crate) fn read_table(
    bytes: &[u8],
    path: &Path,
    expected: &[String],
    optional: &[String],
) -> Result<Vec<TableRow>, DataFileError> {
    // The csv crate's line counter skips blank lines; count them from byte offsets instead.
    let lines = Lines::new(bytes);
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true) // short rows are reported below, with their line
        .trim(csv::Trim::All)
        .from_reader(bytes);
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
        if index.insert(name, i).is_some() && expected.iter().chain(optional).any(|e| e == name) {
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
    let optional: Vec<Option<usize>> = optional
        .iter()
        .map(|n| index.get(n.as_str()).copied())
        .collect();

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
        let cell = |i: usize| record.get(i).unwrap_or("").to_string();
        rows.push((
            line,
            columns.iter().map(|&i| cell(i)).collect(),
            optional.iter().map(|i| i.map(cell)).collect(),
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
/// to the same `f64`, so [`read_dataset`] returns exactly what was written. Cells a row's
/// block does not use (another block's measurement columns, the joints of a robot off its
/// paths that the row has no values for) are left empty.
pub fn write_dataset(path: &Path, problem: &Problem, data: &Dataset) -> Result<(), DataFileError> {
    let system = &problem.system;
    let joints = joint_columns(system);
    let measured = measurement_columns(problem);
    let per_block = block_columns(problem, &measured);
    let mut records = Vec::with_capacity(data.rows.len());
    for (i, row) in data.rows.iter().enumerate() {
        let bad = |message: String| DataFileError::BadRow {
            path: path.into(),
            row: i + 1,
            message,
        };
        let Some(block) = per_block.get(row.block) else {
            return Err(bad(format!(
                "the row belongs to block #{}, but the problem has {} ({})",
                row.block,
                problem.constraints.len(),
                problem.block_names().join(", ")
            )));
        };
        let mut record = Vec::with_capacity(joints.len() + measured.len() + 2);
        if has_block_column(problem) {
            record.push(problem.constraints[row.block].name.clone());
        }
        record.push(row.line.to_string());
        for robot in &system.robots {
            let dof = joints.iter().filter(|c| c.robot == robot.id.0).count();
            let q = row
                .sample
                .joints
                .get(robot.id.0)
                .map_or(&[][..], Vec::as_slice);
            if q.is_empty() && dof > 0 && !block.robots[robot.id.0] {
                record.extend(std::iter::repeat_n(String::new(), dof));
                continue;
            }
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
        if row.measurement.len() != block.measured.len() {
            let names: Vec<&str> = block
                .measured
                .iter()
                .map(|&k| measured[k].name.as_str())
                .collect();
            return Err(bad(format!(
                "{} measurement values, expected {} ({})",
                row.measurement.len(),
                names.len(),
                names.join(", ")
            )));
        }
        if let Some(v) = row.measurement.iter().find(|v| !v.is_finite()) {
            return Err(bad(format!("a non-finite measurement value {v}")));
        }
        let mut cells = vec![String::new(); measured.len()];
        for (&k, v) in block.measured.iter().zip(&row.measurement) {
            cells[k] = format!("{v:?}");
        }
        record.extend(cells);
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
