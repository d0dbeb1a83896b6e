//! Levenberg–Marquardt with Nielsen's damping update, run by argmin's executor.

use std::time::Instant;

use argmin::core::observers::{Observe, ObserverMode};
use argmin::core::{
    Executor, IterState, KV, Problem, Solver, State, TerminationReason, TerminationStatus,
};
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::model::{Layout, Linearization, Model};
use crate::normal::{Normal, Reduction};
use crate::null_space::{NullSpace, Priors, null_space};
use crate::{NullDirection, ParameterBlock, Residuals};

/// Settings of [`LevenbergMarquardt`]. Each tolerance is disabled by setting it to 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LmSettings {
    /// Iteration limit (each trial step counts).
    pub max_iterations: usize,
    /// Stop when `(F − F_new)/F ≤ function_tolerance` after an accepted step.
    pub function_tolerance: f64,
    /// Stop when `‖Bᵀg‖∞ ≤ gradient_tolerance` (the gradient in the scaled step coordinates:
    /// each free coordinate's over the norm of its data column).
    pub gradient_tolerance: f64,
    /// Stop when the scaled step `‖h‖ ≤ parameter_tolerance·(‖y‖ + parameter_tolerance)`.
    pub parameter_tolerance: f64,
    /// τ of the initial damping `μ₀ = τ·max diag(BᵀJᵀJB)`, in the scaled step coordinates.
    pub initial_damping: f64,
    /// Directions whose scaled singular value is below `null_space_tolerance·σ_max` are
    /// unobservable: they are held at their initial value and reported.
    pub null_space_tolerance: f64,
    /// Stop when the step's predicted decrease says it moves the estimate by at most
    /// `step_tolerance` standard deviations (`2·ΔL ≤ step_tolerance²`, with at most mild
    /// damping, μ ≤ 1). Meaningful only for whitened residuals, where the normal matrix is the
    /// information; 0 (the default) turns it off. [`STEP_IN_SIGMAS`] is the value for
    /// whitened models.
    pub step_tolerance: f64,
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
    /// Dense Cholesky (faer) of the normal equations.
    Dense,
    /// Sparse Cholesky (faer) of the normal equations, its symbolic factorisation computed
    /// once per solve. Same null-space analysis and covariance as [`LinearSolver::Dense`].
    Sparse,
}

/// [`LmSettings::step_tolerance`] for whitened residuals: a step shorter than this many
/// standard deviations of the estimate could not change any answer.
pub const STEP_IN_SIGMAS: f64 = 1e-6;

/// How often a solve restarts because the rank at its solution differs from the rank it held.
const MAX_RANK_CHANGES: usize = 3;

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
            step_tolerance: 0.0,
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

/// Covariance of the free, observable coordinates: `B·(BᵀJ̃ᵀJ̃B)⁻¹·Bᵀ` in the full coordinate
/// space (`J̃` with priors, `B` the basis of the observable directions).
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
    /// Unobservable directions (held at their initial values): the null space of the data
    /// and the priors together, exactly what the solve held fixed.
    pub null_space: Vec<NullDirection>,
    /// The directions the data alone do not determine, at the solution: those not in
    /// [`LmReport::null_space`] only the priors fix (their σ is the priors'). Equal to it
    /// without priors.
    pub data_null_space: Vec<NullDirection>,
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
    /// The rank analysis failed (an SVD that did not converge); only [`crate::information`]
    /// reports it (a solve ends `numerically_singular` instead).
    #[error("the null-space analysis failed: {0}")]
    NullSpace(String),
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
        nonneg("step_tolerance", settings.step_tolerance)?;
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
    ///
    /// If the null space cannot be analysed (an SVD that does not converge), the solve ends
    /// `numerically_singular` with the termination `null_space_svd`: at the start without a
    /// step, at the re-check at the solution with the solution found.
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
        let model = Model::new(residuals, &blocks, layout, sparse)?;
        let first = model.linearize(&blocks)?;
        let tolerance = self.settings.null_space_tolerance;
        let initial_cost = first.cost;
        let null = match null_space(&model, &first, tolerance, Priors::Included) {
            Ok(null) => null,
            Err(_) => {
                return Ok(LmReport {
                    status: LmStatus::NumericallySingular,
                    termination: ("null_space_svd".into(), 0.0, 0.0),
                    iterations: 0,
                    initial_cost,
                    final_cost: initial_cost,
                    history: Vec::new(),
                    blocks,
                    null_space: Vec::new(),
                    data_null_space: Vec::new(),
                    covariance: None,
                    residual_count: first.rows,
                    residual_rms: first.data_rms,
                    elapsed_secs: started.elapsed().as_secs_f64(),
                });
            }
        };
        let (mut core, mut reason) = self.run(&model, null, first, blocks.clone());
        // The rank can differ at the solution. A residual that scales with a parameter sees
        // it while it is large: more directions are free there, and the solve starts again
        // with those held too. Or a direction invisible at the start (a lever arm of zero
        // length) is determined at the solution: the solve goes on from there with it free.
        let mut recheck_failed = false;
        for _ in 0..MAX_RANK_CHANGES {
            let Ok(at_solution) = null_space(&model, &core.current, tolerance, Priors::Included)
            else {
                recheck_failed = true;
                break;
            };
            let (start, first) = match at_solution.directions.len().cmp(&core.directions.len()) {
                std::cmp::Ordering::Equal => break,
                std::cmp::Ordering::Greater => (blocks.clone(), model.linearize(&blocks)?),
                std::cmp::Ordering::Less => (core.blocks.clone(), core.current.clone()),
            };
            let history = std::mem::take(&mut core.history);
            let (again, again_reason) = self.run(&model, at_solution, first, start);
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
        let data_null_space = if model.prior_held.iter().any(|p| *p) {
            match null_space(&model, &core.current, tolerance, Priors::Excluded) {
                Ok(data) => data.directions,
                Err(_) => {
                    recheck_failed = true;
                    Vec::new()
                }
            }
        } else {
            core.directions.clone()
        };
        let (mut status, mut termination) = core.outcome(reason.as_ref());
        if recheck_failed {
            status = LmStatus::NumericallySingular;
            termination = ("null_space_svd".into(), 0.0, 0.0);
        }
        let covariance = core
            .reduction
            .covariance(&core.normal)
            .map(|matrix| Covariance {
                names: model.layout.names.clone(),
                matrix,
            });
        let final_lin = &core.current;
        Ok(LmReport {
            status,
            termination,
            iterations: core.history.len(),
            initial_cost,
            final_cost: final_lin.cost,
            history: core.history.clone(),
            blocks: core.blocks.clone(),
            null_space: core.directions.clone(),
            data_null_space,
            covariance,
            residual_count: final_lin.rows,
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

/// argmin's view of the problem: the LM core does the work, argmin runs the loop.
struct LsqProblem;

/// argmin's state: the parameter is the count of accepted steps; the blocks live in the core.
type LmState = IterState<usize, (), (), (), (), f64>;

struct LmCore<'m, 'r> {
    model: &'m Model<'r>,
    settings: LmSettings,
    /// The directions held, and the reduced normal equations that hold them.
    directions: Vec<NullDirection>,
    reduction: Reduction,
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
        let reduction = Reduction::new(&model.pattern, null.basis, model.sparse);
        let normal = reduction.assemble(&current.normal);
        LmCore {
            model,
            settings,
            directions: null.directions,
            reduction,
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

    /// The blocks moved by the reduced step `h`.
    fn apply(&self, h: &[f64]) -> Vec<ParameterBlock> {
        let delta = self.reduction.basis().step(h);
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
        let Some(h) = self.reduction.solve_damped(&self.normal, self.mu) else {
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
        let step = h.iter().map(|v| v * v).sum::<f64>().sqrt();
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
        // With whitened residuals an (at most mildly damped) step that the model says lowers
        // the cost by ½‖h‖²_A ≤ ½·step_tolerance² moves the estimate by less than
        // step_tolerance standard deviations: nothing left to estimate.
        let step_tolerance = self.settings.step_tolerance;
        let stop = if self.mu <= 1.0 && 2.0 * predicted <= step_tolerance * step_tolerance {
            Some((
                "step_in_standard_deviations",
                (2.0 * predicted.max(0.0)).sqrt(),
                step_tolerance,
            ))
        } else if predicted <= f64::EPSILON * cost {
            // Not even the model expects progress: a minimum to working precision. The test is
            // against machine epsilon, and that is the threshold reported.
            Some((
                "predicted_decrease",
                predicted / cost.max(1e-300),
                f64::EPSILON,
            ))
        } else {
            None
        };
        if let Some((reason, value, threshold)) = stop {
            self.history.push(LmIteration {
                iteration,
                cost,
                step,
                damping: self.mu,
                accepted: false,
            });
            self.finish(LmStatus::Converged, reason, value, threshold);
            return Ok((state, None));
        }
        let candidate = self.apply(&h);
        let trial = self.model.linearize(&candidate).ok();
        match trial {
            Some(t) if t.cost.is_finite() && predicted > 0.0 && t.cost < cost => {
                let rho = (cost - t.cost) / predicted;
                let decrease = (cost - t.cost) / cost.max(1e-300);
                self.blocks = candidate;
                self.normal = self.reduction.assemble(&t.normal);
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
