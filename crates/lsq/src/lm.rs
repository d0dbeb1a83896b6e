//! Levenberg–Marquardt with Nielsen's damping update, run by argmin's executor.

use std::time::Instant;

use argmin::core::observers::{Observe, ObserverMode};
use argmin::core::{
    Executor, IterState, KV, Problem, Solver, State, TerminationReason, TerminationStatus,
};
use faer::Side;
use faer::linalg::solvers::Solve;
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::linear::{self, Normal};
use crate::{GroupSpec, ParameterBlock, Residuals};

/// Settings of [`LevenbergMarquardt`]. Each tolerance is disabled by setting it to 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LmSettings {
    /// Iteration limit (each trial step counts).
    pub max_iterations: usize,
    /// Stop when `(F − F_new)/F ≤ function_tolerance` after an accepted step.
    pub function_tolerance: f64,
    /// Stop when `‖Jᵀr‖∞ ≤ gradient_tolerance`.
    pub gradient_tolerance: f64,
    /// Stop when the scaled step `‖h‖ ≤ parameter_tolerance·(‖y‖ + parameter_tolerance)`.
    pub parameter_tolerance: f64,
    /// τ of the initial damping `μ₀ = τ·max diag(JᵀJ)`.
    pub initial_damping: f64,
    /// Directions whose scaled singular value is below `null_space_tolerance·σ_max` are
    /// unobservable: they are held at their initial value and reported.
    pub null_space_tolerance: f64,
    /// How to solve the normal equations.
    pub linear_solver: LinearSolver,
    /// Log every iteration to standard error through an argmin observer.
    pub verbose: bool,
}

/// How to solve the normal equations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum LinearSolver {
    /// Dense below [`SPARSE_THRESHOLD`] free coordinates, sparse from there on.
    #[default]
    Auto,
    /// Dense Cholesky of `JᵀJ` (faer), with null-space analysis and covariance.
    Dense,
    /// Sparse Cholesky of the block-sparse `JᵀJ` assembled group by group (faer). No
    /// null-space analysis (a rank-deficient problem ends `numerically_singular`) and no
    /// covariance.
    Sparse,
}

/// Free coordinates from which [`LinearSolver::Auto`] goes sparse.
pub const SPARSE_THRESHOLD: usize = 300;

impl Default for LmSettings {
    fn default() -> Self {
        LmSettings {
            max_iterations: 100,
            function_tolerance: 1e-15,
            gradient_tolerance: 1e-12,
            parameter_tolerance: 1e-12,
            initial_damping: 1e-4,
            null_space_tolerance: 1e-7,
            linear_solver: LinearSolver::Auto,
            verbose: false,
        }
    }
}

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LmStatus {
    /// A tolerance was met.
    Converged,
    /// The iteration limit came first.
    MaxIterations,
    /// The cost became non-finite.
    Diverged,
    /// The damped normal equations could not be factored.
    NumericallySingular,
}

/// One iteration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LmIteration {
    /// 1-based.
    pub iteration: usize,
    /// The cost `½Σρ(‖r‖²)` after the iteration.
    pub cost: f64,
    /// The scaled step length.
    pub step: f64,
    /// The damping μ used.
    pub damping: f64,
    /// Whether the step was accepted.
    pub accepted: bool,
}

/// A direction of the free coordinates that the data do not determine.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NullDirection {
    /// Scaled singular value relative to the largest.
    pub relative_singular_value: f64,
    /// The coordinates involved, with weights (unit vector in scaled coordinates), largest
    /// first; weights below 0.05 are left out.
    pub weights: Vec<(String, f64)>,
}

/// Covariance of the free, observable coordinates: `(J̃ᵀJ̃)⁺` in the full coordinate space.
#[derive(Debug, Clone, PartialEq)]
pub struct Covariance {
    /// Coordinate names (free coordinates, in order).
    pub names: Vec<String>,
    /// The covariance matrix.
    pub matrix: DMatrix<f64>,
}

impl Covariance {
    /// One standard deviation per coordinate.
    pub fn sigma(&self) -> Vec<f64> {
        (0..self.matrix.nrows())
            .map(|i| self.matrix[(i, i)].max(0.0).sqrt())
            .collect()
    }
}

/// The outcome of a solve.
#[derive(Debug, Clone)]
pub struct LmReport {
    /// How it ended.
    pub status: LmStatus,
    /// The test that ended it: name, measured value, threshold.
    pub termination: (String, f64, f64),
    /// Iterations (trial steps).
    pub iterations: usize,
    /// Cost before the first step.
    pub initial_cost: f64,
    /// Cost at the end.
    pub final_cost: f64,
    /// Per-iteration history.
    pub history: Vec<LmIteration>,
    /// The solution.
    pub blocks: Vec<ParameterBlock>,
    /// Unobservable directions (held at their initial values).
    pub null_space: Vec<NullDirection>,
    /// Covariance of the observable coordinates.
    pub covariance: Option<Covariance>,
    /// Number of residual rows (including priors).
    pub residual_count: usize,
    /// Root mean square of the whitened data residuals at the end.
    pub residual_rms: f64,
    /// Wall-clock time (s).
    pub elapsed_secs: f64,
}

/// Errors that prevent a solve from starting.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LmError {
    /// The residuals could not be evaluated at the initial point.
    #[error(transparent)]
    Eval(#[from] crate::EvalError),
    /// Nothing to optimise.
    #[error("no free parameters")]
    NoFreeParameters,
    /// Settings out of range.
    #[error("setting `{0}`: {1}")]
    Settings(&'static str, String),
}

/// Levenberg–Marquardt on manifolds.
///
/// ```
/// use std::sync::Arc;
/// use armcal_lsq::*;
/// use nalgebra::DMatrix;
///
/// /// r = (x − 3, 2·(y + 1)) on R².
/// struct Quadratic(Vec<GroupSpec>);
/// impl Residuals for Quadratic {
///     fn groups(&self) -> &[GroupSpec] { &self.0 }
///     fn evaluate(&self, b: &[ParameterBlock], r: &mut [f64], j: Option<&mut [Vec<DMatrix<f64>>]>) -> Result<(), EvalError> {
///         r[0] = b[0].value[0] - 3.0;
///         r[1] = 2.0 * (b[0].value[1] + 1.0);
///         if let Some(j) = j { j[0][0] = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 2.0]); }
///         Ok(())
///     }
/// }
/// let problem = Quadratic(vec![GroupSpec { rows: 2, blocks: vec![0], loss: Loss::Trivial }]);
/// let blocks = vec![ParameterBlock::new("p", Arc::new(Euclidean(2)), vec![0.0, 0.0])];
/// let report = LevenbergMarquardt::new(LmSettings::default()).unwrap().solve(&problem, blocks).unwrap();
/// assert_eq!(report.status, LmStatus::Converged);
/// assert!((report.blocks[0].value[0] - 3.0).abs() < 1e-9 && (report.blocks[0].value[1] + 1.0).abs() < 1e-9);
/// ```
#[derive(Debug, Clone)]
pub struct LevenbergMarquardt {
    settings: LmSettings,
}

impl LevenbergMarquardt {
    /// A solver with checked settings.
    pub fn new(settings: LmSettings) -> Result<Self, LmError> {
        let nonneg = |name: &'static str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(LmError::Settings(name, format!("expected ≥ 0, got {v}")))
            }
        };
        nonneg("function_tolerance", settings.function_tolerance)?;
        nonneg("gradient_tolerance", settings.gradient_tolerance)?;
        nonneg("parameter_tolerance", settings.parameter_tolerance)?;
        if !(settings.initial_damping > 0.0 && settings.initial_damping.is_finite()) {
            return Err(LmError::Settings("initial_damping", "expected > 0".into()));
        }
        if !(settings.null_space_tolerance > 0.0 && settings.null_space_tolerance < 1.0) {
            return Err(LmError::Settings(
                "null_space_tolerance",
                "expected a number in (0, 1)".into(),
            ));
        }
        if settings.max_iterations == 0 {
            return Err(LmError::Settings(
                "max_iterations",
                "expected at least 1".into(),
            ));
        }
        Ok(LevenbergMarquardt { settings })
    }

    /// The settings.
    pub fn settings(&self) -> &LmSettings {
        &self.settings
    }

    /// Minimises `½Σρ(‖r_g‖²) + ½Σ‖prior‖²` from `blocks`.
    pub fn solve(
        &self,
        residuals: &dyn Residuals,
        blocks: Vec<ParameterBlock>,
    ) -> Result<LmReport, LmError> {
        let started = Instant::now();
        let layout = Layout::new(&blocks);
        if layout.n == 0 {
            return Err(LmError::NoFreeParameters);
        }
        let sparse = match self.settings.linear_solver {
            LinearSolver::Dense => false,
            LinearSolver::Sparse => true,
            LinearSolver::Auto => layout.n >= SPARSE_THRESHOLD,
        };
        let model = Model {
            residuals,
            layout,
            sparse,
        };
        let first = model.linearize(&blocks)?;
        let null = if sparse {
            NullSpace::none()
        } else {
            model.null_space(&first, self.settings.null_space_tolerance)
        };
        let initial_cost = first.cost;
        let (mut core, mut reason) = self.run(&model, null, first.clone(), blocks.clone());
        if !sparse {
            // Some directions are unobservable only at the solution (a residual that scales
            // with a parameter "sees" it while it is large): look again there, and if more
            // appear, solve again from the start with those held too.
            let at_solution = model.null_space(&core.current, self.settings.null_space_tolerance);
            if at_solution.directions.len() > core.null.directions.len() {
                let history = std::mem::take(&mut core.history);
                let (again, again_reason) = self.run(&model, at_solution, first, blocks);
                core = again;
                reason = again_reason;
                let mut all = history;
                let offset = all.len();
                all.extend(core.history.iter().cloned().map(|mut h| {
                    h.iteration += offset;
                    h
                }));
                core.history = all;
            }
        }
        let (mut status, mut termination) = core.outcome(reason.as_ref());
        let covariance = if sparse { None } else { core.covariance() };
        // Without a null-space analysis, a singular JᵀJ at the solution is the only sign that
        // some parameters are not determined: say so rather than return them as estimated.
        if sparse && status == LmStatus::Converged && core.normal.solve_damped(0.0).is_none() {
            status = LmStatus::NumericallySingular;
            termination = ("singular_normal_equations".into(), 0.0, 0.0);
        }
        let final_lin = &core.current;
        Ok(LmReport {
            status,
            termination,
            iterations: core.history.len(),
            initial_cost,
            final_cost: final_lin.cost,
            history: core.history.clone(),
            blocks: core.blocks.clone(),
            null_space: core.null.directions.clone(),
            covariance,
            residual_count: final_lin.r.len(),
            residual_rms: final_lin.data_rms,
            elapsed_secs: started.elapsed().as_secs_f64(),
        })
    }
}

impl LevenbergMarquardt {
    /// One LM run from `blocks` with steps restricted by `null`.
    fn run<'m, 'r>(
        &self,
        model: &'m Model<'r>,
        null: NullSpace,
        first: Linearization,
        blocks: Vec<ParameterBlock>,
    ) -> (LmCore<'m, 'r>, Option<TerminationReason>) {
        let initial_cost = first.cost;
        let mut core = LmCore::new(model, self.settings.clone(), null, first, blocks);
        let mut executor = Executor::new(LsqProblem, &mut core).configure(|s| {
            s.param(0)
                .max_iters(self.settings.max_iterations as u64)
                .cost(initial_cost)
        });
        // argmin calls an observer's init even with ObserverMode::Never: attach it only when asked.
        if self.settings.verbose {
            executor = executor.add_observer(Progress, ObserverMode::Always);
        }
        let result = executor.run();
        let reason = result
            .as_ref()
            .ok()
            .and_then(|r| match r.state.get_termination_status() {
                TerminationStatus::Terminated(reason) => Some(reason.clone()),
                TerminationStatus::NotTerminated => None,
            });
        (core, reason)
    }
}

/// Which tangent coordinates are optimised, and their column in the Jacobian.
#[derive(Debug, Clone)]
pub(crate) struct Layout {
    /// Per block, per tangent coordinate: its column, if free.
    pub columns: Vec<Vec<Option<usize>>>,
    /// Number of free coordinates.
    pub n: usize,
    /// Names of the free coordinates.
    pub names: Vec<String>,
}

impl Layout {
    fn new(blocks: &[ParameterBlock]) -> Layout {
        let mut n = 0;
        let mut names = Vec::new();
        let columns = blocks
            .iter()
            .map(|b| {
                (0..b.manifold.tangent_dim())
                    .map(|i| {
                        b.is_free(i).then(|| {
                            names.push(
                                b.coordinate_names
                                    .get(i)
                                    .cloned()
                                    .unwrap_or_else(|| format!("{}.{i}", b.name)),
                            );
                            n += 1;
                            n - 1
                        })
                    })
                    .collect()
            })
            .collect();
        Layout { columns, n, names }
    }
}

/// `JᵀJ` as (row, column, value) entries, duplicates adding up, and `Jᵀr`.
pub(crate) type SparseNormal = (Vec<(usize, usize, f64)>, Vec<f64>);

/// A linearisation at one point: robustified, whitened residuals and Jacobian rows.
#[derive(Debug, Clone)]
pub(crate) struct Linearization {
    /// Residuals (data rows, then prior rows), robustified.
    pub r: DVector<f64>,
    /// Jacobian in the free coordinates, same rows. Dense.
    pub j: DMatrix<f64>,
    /// Number of data rows (the rest are priors).
    pub data_rows: usize,
    /// The cost `½Σρ + ½Σprior²`.
    pub cost: f64,
    /// RMS of the raw whitened data residuals.
    pub data_rms: f64,
    /// With the sparse solver: `JᵀJ` as (row, column, value) entries (duplicates add up) and
    /// `Jᵀr`; `j` is then empty.
    pub sparse: Option<SparseNormal>,
}

pub(crate) struct Model<'a> {
    residuals: &'a dyn Residuals,
    pub layout: Layout,
    /// Assemble `JᵀJ` sparsely instead of a dense `J`.
    pub sparse: bool,
}

impl Model<'_> {
    fn groups(&self) -> &[GroupSpec] {
        self.residuals.groups()
    }

    /// Residuals and Jacobian at `blocks`.
    pub(crate) fn linearize(
        &self,
        blocks: &[ParameterBlock],
    ) -> Result<Linearization, crate::EvalError> {
        let groups = self.groups();
        let data_rows: usize = groups.iter().map(|g| g.rows).sum();
        let prior_rows: usize = blocks
            .iter()
            .filter(|b| b.prior.is_some())
            .map(|b| {
                (0..b.manifold.tangent_dim())
                    .filter(|i| b.is_free(*i))
                    .count()
            })
            .sum();
        let mut raw = vec![0.0; data_rows];
        let mut jac: Vec<Vec<DMatrix<f64>>> = groups
            .iter()
            .map(|g| {
                g.blocks
                    .iter()
                    .map(|b| DMatrix::zeros(g.rows, blocks[*b].manifold.tangent_dim()))
                    .collect()
            })
            .collect();
        self.residuals.evaluate(blocks, &mut raw, Some(&mut jac))?;
        let n = self.layout.n;
        let mut r = DVector::zeros(data_rows + prior_rows);
        let mut j = if self.sparse {
            DMatrix::zeros(0, n)
        } else {
            DMatrix::zeros(data_rows + prior_rows, n)
        };
        let mut normal: Vec<(usize, usize, f64)> = Vec::new();
        let mut gradient = vec![0.0; if self.sparse { n } else { 0 }];
        let mut cost = 0.0;
        let mut row0 = 0;
        let mut sum_sq = 0.0;
        for (g, group) in groups.iter().enumerate() {
            let rows = &raw[row0..row0 + group.rows];
            let s: f64 = rows.iter().map(|x| x * x).sum();
            sum_sq += s;
            let (rho, d_rho) = group.loss.evaluate(s);
            cost += 0.5 * rho;
            // Triggs' first-order correction: scale rows by √ρ'.
            let w = d_rho.max(0.0).sqrt();
            for (i, v) in rows.iter().enumerate() {
                r[row0 + i] = w * v;
            }
            if self.sparse {
                let weighted = &r.as_slice()[row0..row0 + group.rows];
                self.accumulate(group, &jac[g], w, weighted, &mut normal, &mut gradient);
            } else {
                for (k, &b) in group.blocks.iter().enumerate() {
                    for (c, col) in self.layout.columns[b].iter().enumerate() {
                        if let Some(col) = col {
                            for i in 0..group.rows {
                                j[(row0 + i, *col)] += w * jac[g][k][(i, c)];
                            }
                        }
                    }
                }
            }
            row0 += group.rows;
        }
        for (b, block) in blocks.iter().enumerate() {
            let Some(prior) = &block.prior else { continue };
            let mut d = vec![0.0; block.manifold.tangent_dim()];
            block.manifold.minus(&block.value, &prior.mean, &mut d);
            for (c, col) in self.layout.columns[b].iter().enumerate() {
                if let Some(col) = col {
                    r[row0] = d[c] / prior.sigma[c];
                    // ∂(x ⊟ μ)/∂δ ≈ I near the prior mean.
                    if self.sparse {
                        normal.push((*col, *col, 1.0 / (prior.sigma[c] * prior.sigma[c])));
                        gradient[*col] += r[row0] / prior.sigma[c];
                    } else {
                        j[(row0, *col)] = 1.0 / prior.sigma[c];
                    }
                    cost += 0.5 * r[row0] * r[row0];
                    row0 += 1;
                }
            }
        }
        let data_rms = if data_rows > 0 {
            (sum_sq / data_rows as f64).sqrt()
        } else {
            0.0
        };
        if !cost.is_finite() {
            return Err(crate::EvalError(format!("the cost is not finite ({cost})")));
        }
        let sparse = self.sparse.then_some((normal, gradient));
        Ok(Linearization {
            r,
            j,
            data_rows,
            cost,
            data_rms,
            sparse,
        })
    }

    /// Adds one group's `J̃ᵀJ̃` entries and `J̃ᵀr̃` (J̃ = w·J; `r` is already weighted).
    fn accumulate(
        &self,
        group: &GroupSpec,
        jac: &[DMatrix<f64>],
        w: f64,
        r: &[f64],
        normal: &mut Vec<(usize, usize, f64)>,
        gradient: &mut [f64],
    ) {
        let cols = |b: usize| {
            self.layout.columns[b]
                .iter()
                .enumerate()
                .filter_map(|(c, col)| col.map(|col| (c, col)))
        };
        for (k, &bk) in group.blocks.iter().enumerate() {
            for (ck, colk) in cols(bk) {
                gradient[colk] += (0..group.rows)
                    .map(|i| w * jac[k][(i, ck)] * r[i])
                    .sum::<f64>();
                for (l, &bl) in group.blocks.iter().enumerate() {
                    for (cl, coll) in cols(bl) {
                        let v: f64 = (0..group.rows)
                            .map(|i| jac[k][(i, ck)] * jac[l][(i, cl)])
                            .sum();
                        if v != 0.0 {
                            normal.push((colk, coll, w * w * v));
                        }
                    }
                }
            }
        }
    }

    /// Unobservable directions of the data Jacobian (priors excluded), by SVD of the
    /// column-scaled Jacobian.
    fn null_space(&self, lin: &Linearization, tolerance: f64) -> NullSpace {
        let n = self.layout.n;
        let data = lin.j.rows(0, lin.data_rows);
        let scale: Vec<f64> = (0..n).map(|c| data.column(c).norm()).collect();
        let max_scale = scale.iter().copied().fold(0.0, f64::max);
        let scale: Vec<f64> = scale
            .iter()
            .map(|s| {
                if *s > 1e-12 * max_scale.max(1e-300) {
                    *s
                } else {
                    1.0
                }
            })
            .collect();
        let scaled = faer::Mat::<f64>::from_fn(data.nrows(), n, |i, j| data[(i, j)] / scale[j]);
        let (sv, v) = linear::right_singular(&scaled);
        let smax = sv.first().copied().unwrap_or(0.0);
        let mut observable = Vec::new();
        let mut directions = Vec::new();
        for k in 0..n {
            let s = sv.get(k).copied().unwrap_or(0.0);
            let col = v.column(k).into_owned();
            if s > tolerance * smax {
                observable.push(col);
            } else {
                let mut weights: Vec<(String, f64)> = col
                    .iter()
                    .enumerate()
                    .filter(|(_, w)| w.abs() >= 0.05)
                    .map(|(i, w)| (self.layout.names[i].clone(), *w))
                    .collect();
                weights.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
                // A sign convention so that reports are reproducible: largest weight positive.
                if weights.first().is_some_and(|w| w.1 < 0.0) {
                    weights.iter_mut().for_each(|w| w.1 = -w.1);
                }
                directions.push(NullDirection {
                    relative_singular_value: if smax > 0.0 { s / smax } else { 0.0 },
                    weights,
                });
            }
        }
        // δ = C⁻¹·V_obs·y keeps every step away from the null directions.
        let basis = DMatrix::from_fn(n, observable.len(), |i, k| observable[k][i] / scale[i]);
        NullSpace {
            directions,
            basis: Some(basis),
        }
    }
}

pub(crate) struct NullSpace {
    pub directions: Vec<NullDirection>,
    /// n × r: the free coordinates' step from the reduced coordinates; `None` is the identity
    /// (no null space analysed).
    pub basis: Option<DMatrix<f64>>,
}

impl NullSpace {
    fn none() -> NullSpace {
        NullSpace {
            directions: Vec::new(),
            basis: None,
        }
    }
}

/// Logs each iteration (argmin's observer protocol) to standard error.
struct Progress;

impl Observe<LmState> for Progress {
    fn observe_init(
        &mut self,
        name: &str,
        state: &LmState,
        _kv: &KV,
    ) -> Result<(), argmin::core::Error> {
        eprintln!("{name}: initial cost {:.6e}", state.get_cost());
        Ok(())
    }

    fn observe_iter(&mut self, state: &LmState, _kv: &KV) -> Result<(), argmin::core::Error> {
        eprintln!(
            "  iteration {:>3}: cost {:.6e}, best {:.6e}, accepted steps {}",
            state.get_iter(),
            state.get_cost(),
            state.get_best_cost(),
            state.get_param().copied().unwrap_or(0)
        );
        Ok(())
    }
}

/// The normal equations of a linearisation in the reduced coordinates.
fn normal_equations(model: &Model<'_>, null: &NullSpace, lin: &Linearization) -> Normal {
    match (&lin.sparse, &null.basis) {
        (Some((entries, g)), _) => Normal::sparse(model.layout.n, entries, g),
        (None, Some(basis)) => Normal::dense(&(&lin.j * basis), &lin.r),
        (None, None) => Normal::dense(&lin.j, &lin.r),
    }
}

/// argmin's view of the problem: the LM core does the work, argmin runs the loop.
struct LsqProblem;

/// argmin's state: the parameter is the count of accepted steps; the blocks live in the core.
type LmState = IterState<usize, (), (), (), (), f64>;

struct LmCore<'m, 'r> {
    model: &'m Model<'r>,
    settings: LmSettings,
    null: NullSpace,
    current: Linearization,
    /// The normal equations of `current`, rebuilt only when a step is accepted (a rejected
    /// step only changes the damping).
    normal: Normal,
    blocks: Vec<ParameterBlock>,
    mu: f64,
    nu: f64,
    y_norm: f64,
    history: Vec<LmIteration>,
    stop: Option<Stop>,
}

#[derive(Debug, Clone)]
struct Stop {
    status: LmStatus,
    reason: &'static str,
    value: f64,
    threshold: f64,
}

impl<'m, 'r> LmCore<'m, 'r> {
    fn new(
        model: &'m Model<'r>,
        settings: LmSettings,
        null: NullSpace,
        current: Linearization,
        blocks: Vec<ParameterBlock>,
    ) -> Self {
        let normal = normal_equations(model, &null, &current);
        LmCore {
            model,
            settings,
            null,
            current,
            normal,
            blocks,
            mu: 0.0,
            nu: 2.0,
            y_norm: 0.0,
            history: Vec::new(),
            stop: None,
        }
    }

    fn apply(&self, h: &DVector<f64>) -> Vec<ParameterBlock> {
        let delta = match &self.null.basis {
            Some(basis) => basis * h,
            None => h.clone(),
        };
        let mut blocks = self.blocks.clone();
        for (b, block) in blocks.iter_mut().enumerate() {
            let cols = &self.model.layout.columns[b];
            if cols.iter().all(Option::is_none) {
                continue;
            }
            let d: Vec<f64> = cols.iter().map(|c| c.map_or(0.0, |c| delta[c])).collect();
            let mut out = vec![0.0; block.value.len()];
            block.manifold.plus(&block.value, &d, &mut out);
            block.value = out;
        }
        blocks
    }

    fn outcome(&self, reason: Option<&TerminationReason>) -> (LmStatus, (String, f64, f64)) {
        if let Some(stop) = &self.stop {
            return (
                stop.status,
                (stop.reason.to_string(), stop.value, stop.threshold),
            );
        }
        let last = self.history.last().map_or(f64::NAN, |h| h.step);
        match reason {
            Some(TerminationReason::MaxItersReached) | None => (
                LmStatus::MaxIterations,
                (
                    "max_iterations".into(),
                    self.history.len() as f64,
                    self.settings.max_iterations as f64,
                ),
            ),
            Some(other) => (LmStatus::Diverged, (other.text().to_string(), last, 0.0)),
        }
    }

    fn covariance(&self) -> Option<Covariance> {
        // (J_redᵀJ_red)⁻¹ mapped back: C = B·(J_redᵀJ_red)⁻¹·Bᵀ.
        let identity = DMatrix::identity(self.model.layout.n, self.model.layout.n);
        let basis = self.null.basis.as_ref().unwrap_or(&identity);
        let jr = &self.current.j * basis;
        let a = jr.transpose() * &jr;
        let r = a.nrows();
        let fa = faer::Mat::<f64>::from_fn(r, r, |i, j| a[(i, j)]);
        let llt = fa.llt(Side::Lower).ok()?;
        let inv = llt.solve(faer::Mat::<f64>::identity(r, r));
        let inv = DMatrix::from_fn(r, r, |i, j| inv[(i, j)]);
        Some(Covariance {
            names: self.model.layout.names.clone(),
            matrix: basis * inv * basis.transpose(),
        })
    }

    fn finish(&mut self, status: LmStatus, reason: &'static str, value: f64, threshold: f64) {
        self.stop = Some(Stop {
            status,
            reason,
            value,
            threshold,
        });
    }
}

impl Solver<LsqProblem, LmState> for &mut LmCore<'_, '_> {
    fn name(&self) -> &str {
        "levenberg_marquardt"
    }

    fn init(
        &mut self,
        _problem: &mut Problem<LsqProblem>,
        state: LmState,
    ) -> Result<(LmState, Option<KV>), argmin::core::Error> {
        self.mu = self.settings.initial_damping * self.normal.max_diagonal().max(1e-300);
        Ok((state, None))
    }

    fn next_iter(
        &mut self,
        _problem: &mut Problem<LsqProblem>,
        state: LmState,
    ) -> Result<(LmState, Option<KV>), argmin::core::Error> {
        let g_inf = self.normal.gradient_inf_norm();
        if g_inf <= self.settings.gradient_tolerance {
            self.finish(
                LmStatus::Converged,
                "gradient",
                g_inf,
                self.settings.gradient_tolerance,
            );
            return Ok((state, None));
        }
        let iteration = self.history.len() + 1;
        let Some(h) = self.normal.solve_damped(self.mu) else {
            // Not factorable even with damping: raise it once more, give up past a bound.
            self.mu *= self.nu;
            self.nu *= 2.0;
            self.history.push(LmIteration {
                iteration,
                cost: self.current.cost,
                step: f64::NAN,
                damping: self.mu,
                accepted: false,
            });
            if self.mu > 1e32 {
                self.finish(LmStatus::NumericallySingular, "cholesky", self.mu, 1e32);
            }
            return Ok((state, None));
        };
        let step = h.norm();
        if step
            <= self.settings.parameter_tolerance * (self.y_norm + self.settings.parameter_tolerance)
        {
            self.history.push(LmIteration {
                iteration,
                cost: self.current.cost,
                step,
                damping: self.mu,
                accepted: false,
            });
            self.finish(
                LmStatus::Converged,
                "parameter",
                step,
                self.settings.parameter_tolerance,
            );
            return Ok((state, None));
        }
        // L(0) − L(h) = ½·hᵀ(μ·D·h − g) for the damped Gauss–Newton model.
        let predicted = 0.5 * self.normal.predicted_decrease(&h, self.mu);
        let cost = self.current.cost;
        if predicted <= f64::EPSILON * cost {
            // Not even the model expects progress: a minimum to working precision.
            let relative = predicted / cost.max(1e-300);
            self.history.push(LmIteration {
                iteration,
                cost,
                step,
                damping: self.mu,
                accepted: false,
            });
            self.finish(
                LmStatus::Converged,
                "function",
                relative,
                self.settings.function_tolerance,
            );
            return Ok((state, None));
        }
        let candidate = self.apply(&h);
        let trial = self.model.linearize(&candidate).ok();
        match trial {
            Some(t) if t.cost.is_finite() && predicted > 0.0 && t.cost < cost => {
                let rho = (cost - t.cost) / predicted;
                let decrease = (cost - t.cost) / cost.max(1e-300);
                self.blocks = candidate;
                self.normal = normal_equations(self.model, &self.null, &t);
                self.current = t;
                self.y_norm = (self.y_norm * self.y_norm + step * step).sqrt();
                self.mu *= (1.0f64 / 3.0).max(1.0 - (2.0 * rho - 1.0).powi(3));
                self.nu = 2.0;
                self.history.push(LmIteration {
                    iteration,
                    cost: self.current.cost,
                    step,
                    damping: self.mu,
                    accepted: true,
                });
                if decrease <= self.settings.function_tolerance {
                    self.finish(
                        LmStatus::Converged,
                        "function",
                        decrease,
                        self.settings.function_tolerance,
                    );
                }
                let s = state.param(iteration).cost(self.current.cost);
                Ok((s, None))
            }
            _ => {
                self.mu *= self.nu;
                self.nu *= 2.0;
                self.history.push(LmIteration {
                    iteration,
                    cost,
                    step,
                    damping: self.mu,
                    accepted: false,
                });
                if self.mu > 1e32 {
                    // No step of any length decreases the cost: a minimum to working precision.
                    self.finish(LmStatus::Converged, "no_decrease", self.mu, 1e32);
                }
                Ok((state, None))
            }
        }
    }

    fn terminate(&mut self, _state: &LmState) -> TerminationStatus {
        match &self.stop {
            Some(s) if s.status == LmStatus::Converged => {
                TerminationStatus::Terminated(TerminationReason::SolverConverged)
            }
            Some(s) => {
                TerminationStatus::Terminated(TerminationReason::SolverExit(s.reason.to_string()))
            }
            None => TerminationStatus::NotTerminated,
        }
    }
}
