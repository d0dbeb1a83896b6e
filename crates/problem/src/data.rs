//! Logged data: one row per stop of the robots.

use std::borrow::Cow;
use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;

use armcal_graph::Sample;

/// One logged stop.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// The constraint block the row belongs to: its index in
    /// [`Problem::constraints`](crate::Problem::constraints) (the CSV column `block` names it).
    /// Only that block's constraint evaluates the row.
    pub block: usize,
    /// The id of the virtual constraint this row belongs to (the CSV column `constraint`),
    /// unique within its block.
    pub line: u32,
    /// Joint angles (and measured transforms) at this stop. A robot off the block's paths may
    /// have no joint values (an empty vector: empty cells in a data file).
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
    /// The rows of one block, as a dataset of their own: borrowed when every row belongs to
    /// it (a single-block problem), a filtered copy otherwise. Rows keep their
    /// [`Row::source_line`], so [`Dataset::locate`] still names the file's lines.
    ///
    /// ```
    /// use armcal_problem::{Dataset, Row, Sample};
    /// let row = |block, line| Row { block, line, sample: Sample::default(), measurement: vec![], source_line: 0 };
    /// let data = Dataset { rows: vec![row(0, 1), row(1, 1), row(0, 2)], source: None };
    /// assert_eq!(data.of_block(0).rows.len(), 2);
    /// assert_eq!(data.of_block(1).rows[0].block, 1);
    /// assert_eq!(data.line_count(), 3);
    /// ```
    pub fn of_block(&self, block: usize) -> Cow<'_, Dataset> {
        if self.rows.iter().all(|r| r.block == block) {
            return Cow::Borrowed(self);
        }
        Cow::Owned(Dataset {
            rows: self
                .rows
                .iter()
                .filter(|r| r.block == block)
                .cloned()
                .collect(),
            source: self.source.clone(),
        })
    }

    /// The number of rows of each block, for `blocks` blocks (rows of a block index at or past
    /// `blocks` are not counted).
    pub fn rows_per_block(&self, blocks: usize) -> Vec<usize> {
        let mut out = vec![0; blocks];
        for r in &self.rows {
            if let Some(n) = out.get_mut(r.block) {
                *n += 1;
            }
        }
        out
    }

    /// The number of distinct virtual constraints: `(block, id)` pairs.
    pub fn line_count(&self) -> usize {
        self.rows
            .iter()
            .map(|r| (r.block, r.line))
            .collect::<BTreeSet<_>>()
            .len()
    }

    /// Row indices grouped by constraint id, in increasing id order. Ids are unique within a
    /// block: group the rows of one block ([`Dataset::of_block`]).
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
    /// What one block of a problem with several found wrong with its rows.
    #[error("block `{block}`: {error}")]
    InBlock {
        block: String,
        error: Box<DataError>,
    },
}
