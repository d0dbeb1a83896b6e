//! The candidate pool: poses a design may choose, with each stop's share of the information.
//!
//! Every block's constraint generates candidates on the NOMINAL system under its own
//! feasibility rules ([`armcal_problem::Constraint::candidates`]; for the optical axis the angle
//! C1 of eq. 13, the distance C2 of eq. 14, reachability by IK within the joint limits, the
//! point in view on the axis), each virtual constraint (`line`) one candidate. A candidate line
//! carries `stops` stops (the optical axis: depths evenly spaced over the distance range, eq.
//! 15), of which a design takes the block's `points_per_constraint`: by default those at the
//! depths eq. 15 gives, or any, when the design chooses the depths too.

use std::collections::BTreeMap;

use armcal_problem::{Dataset, Problem, SimPlan, Values};
use armcal_scenario::Scenario;
use nalgebra::DMatrix;

use crate::DesignError;
use crate::observability::{information_matrix, scaled_jacobian};
use crate::scaling::Scaling;

/// How many candidates to generate, and from which random stream.
#[derive(Debug, Clone, PartialEq)]
pub struct PoolSpec {
    /// Candidate lines per block.
    pub candidates: usize,
    /// Stops per candidate line; `None` for `3·(m − 1) + 1` with `m` the block's
    /// `points_per_constraint` (so that eq. 15's depths are among them), 1 when `m` = 1.
    pub stops: Option<usize>,
    /// The seed of the candidates' streams (`stream(seed, "candidates…")`).
    pub seed: u64,
}

/// One candidate: a virtual constraint of one block, and its stops' rows in [`Pool::data`].
#[derive(Debug, Clone, PartialEq)]
pub struct Line {
    /// The block.
    pub block: usize,
    /// Its id in the generated data.
    pub id: u32,
    /// Its stops: indices into [`Pool::data`]'s rows, in the order generated (by depth).
    pub rows: Vec<usize>,
}

/// See the module documentation (its source file).
#[derive(Debug, Clone)]
pub struct Pool {
    /// The system the candidates were generated on (the nominal one, for a user).
    pub values: Values,
    /// Every candidate stop, on [`Pool::values`].
    pub data: Dataset,
    /// The candidates.
    pub lines: Vec<Line>,
    /// Per block, the stops a design takes from each line (`points_per_constraint`).
    pub per_line: Vec<usize>,
    /// Per block, the lines of a design by default (the scenario's `constraints`).
    pub lines_per_block: Vec<usize>,
    /// The free coordinates.
    pub names: Vec<String>,
    /// Their scaling.
    pub scaling: Scaling,
    /// The priors' information in scaled coordinates (`n × n`, zero without priors).
    pub prior: DMatrix<f64>,
    /// Per row of [`Pool::data`], its whitened scaled Jacobian rows.
    pub factors: Vec<DMatrix<f64>>,
    /// Candidates rejected, by reason.
    pub rejections: BTreeMap<String, usize>,
}

impl Pool {
    /// Generates the pool of `scenario` (which needs a `[simulation]` table: it says how to
    /// generate poses) on its nominal system.
    ///
    /// # Errors
    /// No `[simulation]`, a block that cannot generate enough candidates, or an analysis that
    /// fails.
    pub fn generate(scenario: &Scenario, spec: &PoolSpec) -> Result<Self, DesignError> {
        Self::generate_on(scenario, spec, &scenario.problem.system.nominal)
    }

    /// [`Pool::generate`] on the system `values` instead of the nominal one (a study designs
    /// on the system its trials collect on, as its random draws are made).
    pub fn generate_on(
        scenario: &Scenario,
        spec: &PoolSpec,
        values: &Values,
    ) -> Result<Self, DesignError> {
        let sim = scenario
            .simulation
            .as_ref()
            .ok_or_else(|| DesignError::NoSimulation(scenario.path.display().to_string()))?;
        if spec.candidates == 0 {
            return Err(DesignError::Input("--candidates must be at least 1".into()));
        }
        let problem = &scenario.problem;
        let mut per_line = Vec::new();
        let mut lines_per_block = Vec::new();
        let plans: Vec<SimPlan> = sim
            .blocks
            .iter()
            .map(|b| {
                let base = &b.measurements;
                let m = base.points_per_constraint;
                let stops = spec
                    .stops
                    .unwrap_or(if m > 1 { 3 * (m - 1) + 1 } else { 1 });
                per_line.push(m);
                lines_per_block.push(base.constraints);
                let scale = spec.candidates.div_ceil(base.constraints.max(1)).max(1);
                SimPlan {
                    constraints: spec.candidates,
                    points_per_constraint: stops,
                    joint_noise_rad: 0.0,
                    first_id: 1,
                    block: 0,
                    max_attempts: base.max_attempts.saturating_mul(scale),
                }
            })
            .collect();
        for (b, plan) in plans.iter().enumerate() {
            if plan.points_per_constraint < per_line[b] {
                return Err(DesignError::Input(format!(
                    "--stops {}: fewer stops per candidate than the {} each line needs (points_per_constraint)",
                    plan.points_per_constraint, per_line[b]
                )));
            }
        }
        let nominal = values;
        let out = armcal_pipeline::candidates(problem, nominal, &plans, spec.seed)
            .map_err(|e| DesignError::Candidates(e.to_string()))?;
        let data = out.dataset;
        let info = armcal_lm::identification(problem, &data, nominal, true)
            .map_err(|e| DesignError::Analysis(e.to_string()))?;
        let scaling = Scaling::of(problem, &info.names);
        let jacobian = scaled_jacobian(&info.jacobian, &scaling.scale);
        let n = info.names.len();
        let prior =
            information_matrix(&DMatrix::zeros(0, n), &info.prior_precision, &scaling.scale);
        let factors = split_rows(problem, &data, &jacobian)?;
        let mut lines: Vec<Line> = Vec::new();
        let mut index: BTreeMap<(usize, u32), usize> = BTreeMap::new();
        for (i, row) in data.rows.iter().enumerate() {
            let l = *index.entry((row.block, row.line)).or_insert_with(|| {
                lines.push(Line {
                    block: row.block,
                    id: row.line,
                    rows: Vec::new(),
                });
                lines.len() - 1
            });
            lines[l].rows.push(i);
        }
        Ok(Pool {
            values: values.clone(),
            data,
            lines,
            per_line,
            lines_per_block,
            names: info.names,
            scaling,
            prior,
            factors,
            rejections: out.rejections,
        })
    }

    /// The number of free coordinates.
    pub fn dim(&self) -> usize {
        self.names.len()
    }

    /// The default stops of line `l` (positions in its `rows`): eq. 15's evenly spaced subset.
    pub fn default_stops(&self, l: usize) -> Vec<usize> {
        let p = self.lines[l].rows.len();
        let m = self.per_line[self.lines[l].block].min(p);
        if m <= 1 {
            return vec![0; m];
        }
        (0..m)
            .map(|i| ((i * (p - 1)) as f64 / (m - 1) as f64).round() as usize)
            .collect()
    }

    /// A uniformly random choice of `select[b]` lines of each block `b`, at their default
    /// stops.
    pub fn random(&self, select: &[usize], rng: &mut impl rand::Rng) -> crate::Choice {
        let mut lines = Vec::new();
        for (b, &k) in select.iter().enumerate() {
            let of_block: Vec<usize> = (0..self.lines.len())
                .filter(|&l| self.lines[l].block == b)
                .collect();
            let mut picked: Vec<usize> =
                rand::seq::index::sample(rng, of_block.len(), k.min(of_block.len()))
                    .into_iter()
                    .map(|i| of_block[i])
                    .collect();
            picked.sort_unstable();
            lines.extend(picked.into_iter().map(|l| (l, self.default_stops(l))));
        }
        crate::Choice { lines }
    }

    /// The information of one stop (row `r` of [`Pool::data`]), scaled.
    pub fn stop_information(&self, r: usize) -> DMatrix<f64> {
        self.factors[r].tr_mul(&self.factors[r])
    }

    /// The information of line `l` at the stops `stops` (positions in its rows).
    pub fn line_information(&self, l: usize, stops: &[usize]) -> DMatrix<f64> {
        let mut m = DMatrix::zeros(self.dim(), self.dim());
        for &s in stops {
            m += self.stop_information(self.lines[l].rows[s]);
        }
        m
    }

    /// The stacked factor of line `l` at its default stops (the relaxation's `A_i`).
    pub fn line_factor(&self, l: usize) -> DMatrix<f64> {
        let stops = self.default_stops(l);
        let rows: usize = stops
            .iter()
            .map(|&s| self.factors[self.lines[l].rows[s]].nrows())
            .sum();
        let mut a = DMatrix::zeros(rows, self.dim());
        let mut r0 = 0;
        for &s in &stops {
            let f = &self.factors[self.lines[l].rows[s]];
            a.rows_mut(r0, f.nrows()).copy_from(f);
            r0 += f.nrows();
        }
        a
    }

    /// The data of a choice: the chosen stops of the chosen lines, each block's lines numbered
    /// from 1 in the order chosen.
    pub fn dataset(&self, choice: &crate::Choice) -> Dataset {
        let mut rows = Vec::new();
        let mut next: BTreeMap<usize, u32> = BTreeMap::new();
        let mut order: Vec<&(usize, Vec<usize>)> = choice.lines.iter().collect();
        order.sort_by_key(|(l, _)| self.lines[*l].block);
        for (l, stops) in order {
            let line = &self.lines[*l];
            let id = next.entry(line.block).or_insert(0);
            *id += 1;
            for &s in stops {
                let mut row = self.data.rows[line.rows[s]].clone();
                row.line = *id;
                rows.push(row);
            }
        }
        Dataset { rows, source: None }
    }
}

/// Each data row's rows of the identification Jacobian (groups come block by block, each
/// block's rows in data order).
fn split_rows(
    problem: &Problem,
    data: &Dataset,
    jacobian: &DMatrix<f64>,
) -> Result<Vec<DMatrix<f64>>, DesignError> {
    let mut factors = vec![DMatrix::zeros(0, jacobian.ncols()); data.rows.len()];
    let mut r0 = 0;
    for (b, block) in problem.constraints.iter().enumerate() {
        let dim = block.residual_dim();
        for (i, row) in data.rows.iter().enumerate() {
            if row.block != b {
                continue;
            }
            if r0 + dim > jacobian.nrows() {
                return Err(DesignError::Analysis(
                    "the identification Jacobian has fewer rows than the candidates".into(),
                ));
            }
            factors[i] = jacobian.rows(r0, dim).into_owned();
            r0 += dim;
        }
    }
    if r0 != jacobian.nrows() {
        return Err(DesignError::Analysis(format!(
            "the identification Jacobian has {} rows, the candidates {r0}",
            jacobian.nrows()
        )));
    }
    Ok(factors)
}
