//! The convergence basin: how far from the truth a solver may start and still find it.
//!
//! For each trial (seed `seed + t`, simulated once, as a study's trial is) and each initial
//! error of the grid, the nominal value of one unknown (the base-base transform) is replaced by
//! the truth moved by exactly that error — a rotation of `rotation_deg` about a random axis (a
//! right perturbation, `R·Exp(θ·n)`) and a translation of `translation_mm` in a random
//! direction (in the parent frame); the axis and the direction are drawn once per trial from
//! `armcal_sim::stream(seed, "basin")`, so every error of one trial moves the start along the
//! same ray — and every solver runs from there on the same data. A run is **correct** when every
//! error quantity the Cramér–Rao bound of that pose set covers is within `tolerance_sigma`
//! times its bound (`<unknown>.rot_deg`, `.pos_mm`, …, as `results.csv` of a study names
//! them); it **succeeds** when it is also `converged`. A run that reports `converged` and is
//! not correct is a **false convergence**: the one outcome an honest solver must never give
//! (`docs/robustness.md`, "Convergence basin").

mod outputs;
mod run;

use serde::{Deserialize, Serialize};

pub use outputs::{BASIN_COLUMNS, basin_summary, write_basin};
pub use run::{BasinRun, basin};

use crate::StudyError;

/// What a basin study runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BasinSpec {
    /// The unknown whose start is moved (e.g. `active.base`).
    pub frame: String,
    /// Initial rotation errors, degrees.
    pub rotations_deg: Vec<f64>,
    /// Initial translation errors, millimetres.
    pub translations_mm: Vec<f64>,
    /// Trials (data sets) per initial error.
    pub trials: usize,
    /// Trial `t` simulates from seed `seed + t`.
    pub seed: u64,
    /// The solvers, as [`BasinSolver::parse`] reads them.
    pub solvers: Vec<String>,
    /// A run is correct within this many bound standard deviations.
    pub tolerance_sigma: f64,
}

/// The tolerance of [`BasinSpec::tolerance_sigma`] by default: 5 bound σ (an efficient
/// estimator's error exceeds it with a probability below 10⁻³ in three coordinates).
pub const DEFAULT_TOLERANCE_SIGMA: f64 = 5.0;

impl BasinSpec {
    /// Checks the settings.
    ///
    /// # Errors
    /// [`StudyError::Spec`] naming the flag and what it needs.
    pub fn validate(&self) -> Result<(), StudyError> {
        let fail = |m: String| Err(StudyError::Spec(m));
        if self.trials == 0 {
            return fail("--trials must be at least 1".into());
        }
        for (flag, values, max) in [
            ("--rotation", &self.rotations_deg, 180.0),
            ("--translation", &self.translations_mm, 1e7),
        ] {
            if values.is_empty() {
                return fail(format!("{flag}: expected at least one initial error"));
            }
            if let Some(v) = values
                .iter()
                .find(|v| !(v.is_finite() && **v >= 0.0 && **v <= max))
            {
                return fail(format!("{flag}: expected values from 0 to {max}, got {v}"));
            }
        }
        if self.solvers.is_empty() {
            return fail("--solvers: expected at least one solver".into());
        }
        if !(self.tolerance_sigma.is_finite() && self.tolerance_sigma > 0.0) {
            return fail(format!(
                "--tolerance-sigma: expected a positive number, got {}",
                self.tolerance_sigma
            ));
        }
        Ok(())
    }
}

/// A solver of a basin study: a label or registry name as a study takes it (`zhu2019`, `lm`),
/// optionally followed by settings that replace its defaults, `key=value` separated by spaces,
/// each value a TOML value or else a string (`lm init=posegraph`, `lm init=zhu2019
/// max_iterations=50`). The whole text is the solver's label in the outputs.
#[derive(Debug, Clone, PartialEq)]
pub struct BasinSolver {
    /// The text as given.
    pub label: String,
    /// The label or registry name.
    pub name: String,
    /// The settings given after the name.
    pub settings: toml::Table,
}

impl BasinSolver {
    /// Reads `name [key=value …]`.
    ///
    /// ```
    /// use armcal_study::BasinSolver;
    /// let s = BasinSolver::parse("lm init=zhu2019 max_iterations=50").unwrap();
    /// assert_eq!(s.name, "lm");
    /// assert_eq!(s.settings["init"].as_str(), Some("zhu2019"));
    /// assert_eq!(s.settings["max_iterations"].as_integer(), Some(50));
    /// ```
    ///
    /// # Errors
    /// [`StudyError::Spec`] for an empty text or a setting without `=`.
    pub fn parse(text: &str) -> Result<Self, StudyError> {
        let text = text.trim();
        let mut words = text.split_whitespace();
        let Some(name) = words.next() else {
            return Err(StudyError::Spec("--solvers: an empty solver".into()));
        };
        let mut settings = toml::Table::new();
        for word in words {
            let Some((key, value)) = word.split_once('=') else {
                return Err(StudyError::Spec(format!(
                    "--solvers `{text}`: expected settings as key=value, got `{word}`"
                )));
            };
            let value = format!("v = {value}")
                .parse::<toml::Table>()
                .ok()
                .and_then(|mut t| t.remove("v"))
                .unwrap_or_else(|| toml::Value::String(value.to_string()));
            settings.insert(key.to_string(), value);
        }
        Ok(BasinSolver {
            label: text.to_string(),
            name: name.to_string(),
            settings,
        })
    }
}

/// One run of a basin study: one solver from one initial error on one trial's data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BasinRow {
    /// The solver's label.
    pub solver: String,
    /// The initial rotation error, degrees.
    pub rotation_deg: f64,
    /// The initial translation error, millimetres.
    pub translation_mm: f64,
    /// The trial, 0-based.
    pub trial: usize,
    /// Its simulation seed.
    pub seed: u64,
    /// The solver's status (`failed` when it refused the data).
    pub status: String,
    /// The verdict's kind (`trustworthy`, `inconsistent_data`, …; `failed` as the status).
    pub verdict: String,
    /// Within the tolerance of the truth on every bounded quantity.
    pub correct: bool,
    /// The largest error, in bound standard deviations, over the bounded quantities.
    pub worst_sigma: f64,
    /// The quantity of [`BasinRow::worst_sigma`] (`camera.pos_mm`).
    pub worst_quantity: String,
    /// The moved unknown's rotation error after the solve, degrees.
    pub rot_error_deg: f64,
    /// Its position error after the solve, millimetres.
    pub pos_error_mm: f64,
}

impl BasinRow {
    /// `converged` and correct.
    pub fn succeeded(&self) -> bool {
        self.status == "converged" && self.correct
    }

    /// `converged` but not correct: the solver claimed an answer it does not have.
    pub fn false_convergence(&self) -> bool {
        self.status == "converged" && !self.correct
    }
}
