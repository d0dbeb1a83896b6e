//! Logged data: one row per stop of the robots.

use std::collections::BTreeMap;
use std::path::PathBuf;

use armcal_graph::Sample;

/// One logged stop.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// The id of the virtual constraint this row belongs to (the CSV column `constraint`).
    pub line: u32,
    /// Joint angles (and measured transforms) at this stop.
    pub sample: Sample,
    /// The values of the constraint's measurement columns ([`crate::Constraint::columns`]),
    /// in their declared order and in SI units; empty for constraints without any (the
    /// optical axis records joint angles only).
    pub measurement: Vec<f64>,
    /// The 1-based line of the data file the row came from (0 when simulated).
    pub source_line: usize,
}

/// The rows of a data file (or of a simulation).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Dataset {
    /// The rows in file order.
    pub rows: Vec<Row>,
    /// Where the rows came from, if from a file.
    pub source: Option<PathBuf>,
}

impl Dataset {
    /// Row indices grouped by constraint id, in increasing id order.
    pub fn groups(&self) -> BTreeMap<u32, Vec<usize>> {
        let mut out: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
        for (i, r) in self.rows.iter().enumerate() {
            out.entry(r.line).or_default().push(i);
        }
        out
    }

    /// Where row `i` came from, for error messages (`data.csv:12` or `simulated row 12`).
    pub fn locate(&self, i: usize) -> String {
        match (&self.source, self.rows.get(i)) {
            (Some(path), Some(r)) => format!("{}:{}", path.display(), r.source_line),
            _ => format!("simulated row {}", i + 1),
        }
    }
}

/// What a measurement column holds, which fixes its SI unit in data files.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// A length, in metres.
    Length,
    /// An angle, in radians.
    Angle,
    /// A pure number (a quaternion component, a pixel count).
    Unitless,
}

impl Quantity {
    /// The unit's name for messages (`metres`).
    pub fn unit(self) -> &'static str {
        match self {
            Quantity::Length => "metres",
            Quantity::Angle => "radians",
            Quantity::Unitless => "units",
        }
    }
}

/// A data column that a constraint reads besides the joint angles.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Column {
    /// The CSV header (`camera.qw`, `psd.u`).
    pub name: String,
    /// What it holds.
    pub quantity: Quantity,
}

impl Column {
    /// A column named `name` holding `quantity`.
    pub fn new(name: impl Into<String>, quantity: Quantity) -> Self {
        Column {
            name: name.into(),
            quantity,
        }
    }
}

/// Data that cannot support a calibration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DataError {
    /// Too few virtual constraints (or samples) for the unknowns.
    #[error("{what}: need at least {needed}, got {got}")]
    TooFew {
        what: String,
        needed: usize,
        got: usize,
    },
    /// A row that a constraint cannot use.
    #[error("{location}: {message}")]
    BadRow { location: String, message: String },
}
