//! The constraint contract: what a kind of measurement must provide.

use std::any::Any;
use std::fmt::Debug;

use armcal_geometry::{Vector6, se3};
use armcal_graph::{GraphError, PathJacobian, RobotId, UnknownId, Values};
use nalgebra::DMatrix;

use crate::Loss;

use crate::{Column, DataError, Dataset, FrameId, Row, System, Unobservable};

/// How much data a simulation should produce; kind-specific settings (distances, angles,
/// noise) live in the constraint itself.
#[derive(Debug, Clone, PartialEq)]
pub struct SimPlan {
    /// Number of virtual constraints (e.g. optical-axis poses of the active robot), `n`.
    pub constraints: usize,
    /// Samples per virtual constraint, `m`.
    pub points_per_constraint: usize,
    /// Standard deviation of the noise added to every logged joint value (rad); 0 for none.
    pub joint_noise_rad: f64,
    /// The id given to the first virtual constraint (later ones count up).
    pub first_id: u32,
    /// The block the simulated rows belong to ([`Row::block`]).
    pub block: usize,
    /// Give up after this many rejected candidate poses.
    pub max_attempts: usize,
}

/// A simulation that has found nothing after this many candidate poses gives up
/// ([`SimPlan::hopeless`]): a scenario whose robots never reach a feasible pose would otherwise
/// search for [`SimPlan::max_attempts`] (200,000 by default) candidates, minutes with no output.
/// Feasible scenarios find their first pose within a few hundred candidates.
pub const FIRST_FEASIBLE_WITHIN: usize = 2_000;

impl SimPlan {
    /// Whether a search that has found `found` feasible poses after `attempts` candidates
    /// should stop: at [`SimPlan::max_attempts`], or with none found after
    /// [`FIRST_FEASIBLE_WITHIN`]. Counted in attempts, not time, so that the answer is the same
    /// on every machine.
    ///
    /// ```
    /// # use armcal_problem::{SimPlan, FIRST_FEASIBLE_WITHIN};
    /// let plan = SimPlan { constraints: 8, points_per_constraint: 7, joint_noise_rad: 0.0, first_id: 1, block: 0, max_attempts: 200_000 };
    /// assert!(!plan.hopeless(0, FIRST_FEASIBLE_WITHIN - 1));
    /// assert!(plan.hopeless(0, FIRST_FEASIBLE_WITHIN));
    /// assert!(!plan.hopeless(1, 100_000) && plan.hopeless(1, 200_000));
    /// ```
    pub fn hopeless(&self, found: usize, attempts: usize) -> bool {
        attempts >= self.max_attempts || (found == 0 && attempts >= FIRST_FEASIBLE_WITHIN)
    }

    /// The same plan without joint noise (candidate stops satisfy their constraint exactly).
    pub fn without_joint_noise(&self) -> SimPlan {
        SimPlan {
            joint_noise_rad: 0.0,
            ..self.clone()
        }
    }
}

/// The result of a simulation.
#[derive(Debug, Clone, PartialEq)]
pub struct SimOutput {
    /// The logged data (noisy joint angles), as a user would record them.
    pub dataset: Dataset,
    /// Candidate poses rejected as unreachable or violating the pose constraints.
    pub rejected: usize,
    /// The rejected candidates by reason (the counts sum to `rejected`).
    pub rejections: std::collections::BTreeMap<String, usize>,
}

impl SimOutput {
    /// No rows yet (room for `rows`), nothing rejected.
    pub fn with_capacity(rows: usize) -> Self {
        SimOutput {
            dataset: Dataset {
                rows: Vec::with_capacity(rows),
                source: None,
            },
            rejected: 0,
            rejections: Default::default(),
        }
    }

    /// Counts one rejected candidate under `reason`.
    pub fn reject(&mut self, reason: &str) {
        self.rejected += 1;
        // A reason is counted many times and inserted once.
        match self.rejections.get_mut(reason) {
            Some(n) => *n += 1,
            None => {
                self.rejections.insert(reason.to_string(), 1);
            }
        }
    }

    /// Adds another output's rows and rejections to this one.
    pub fn extend(&mut self, other: SimOutput) {
        self.dataset.rows.extend(other.dataset.rows);
        self.rejected += other.rejected;
        for (reason, n) in other.rejections {
            *self.rejections.entry(reason).or_default() += n;
        }
    }
}

/// Why a simulation failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// Not enough feasible poses were found.
    #[error(
        "found only {found} of {wanted} feasible virtual constraints after {attempts} attempts ({reason})"
    )]
    Infeasible {
        found: usize,
        wanted: usize,
        attempts: usize,
        reason: String,
    },
    /// The system does not have the structure this constraint needs.
    #[error("{0}")]
    Structure(String),
    /// Evaluating the graph failed.
    #[error(transparent)]
    Graph(#[from] GraphError),
}

impl SimError {
    /// The error of a constraint whose block has no `[constraints.simulation]` table, asked
    /// to simulate all the same.
    pub fn no_simulation_block<C: Constraint + ?Sized>(constraint: &C) -> Self {
        SimError::Structure(format!(
            "constraint {} has no [constraints.simulation] block: nothing says how to simulate it",
            constraint.label()
        ))
    }
}

/// How least-squares solvers weigh a constraint's residuals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weighting {
    /// One standard deviation of each residual row (SI units).
    pub sigma: f64,
    /// The robust loss of each row's residual vector (in units of sigma).
    pub loss: Loss,
}

/// A row's residual with its derivatives: with respect to each unknown transform on its
/// path (right tangent, 6 columns) and to the kinematic parameters of each robot chain on it
/// (columns ordered as `Chain::parameters`). Unlisted unknowns and robots do not affect it.
#[derive(Debug, Clone, PartialEq)]
pub struct Linearization {
    /// The residual (SI units, not whitened).
    pub residual: Vec<f64>,
    /// `∂r/∂ε` per unknown.
    pub unknowns: Vec<(UnknownId, DMatrix<f64>)>,
    /// `∂r/∂κ` per robot chain.
    pub chains: Vec<(RobotId, DMatrix<f64>)>,
}

impl Linearization {
    /// The linearization of a residual `r(T)` of one transform `T = from_from_to`, carried
    /// to every unknown and chain on its path by the chain rule: with `D = ∂r/∂[θ; ρ]` at `T`
    /// (right tangent, `residual.len()` × 6) and the path's `∂T/∂ε`, `∂T/∂κ`
    /// ([`FrameGraph::transform_jacobian`](armcal_graph::FrameGraph::transform_jacobian)),
    /// `∂r/∂ε = D·∂T/∂ε` and `∂r/∂κ = D·∂T/∂κ`.
    ///
    /// # Panics
    /// If `d_residual` does not have 6 columns.
    ///
    /// ```
    /// use armcal_geometry::Iso3;
    /// use armcal_graph::{PathJacobian, UnknownId};
    /// use armcal_problem::Linearization;
    /// use nalgebra::{DMatrix, Matrix6};
    ///
    /// // r = the translation of T: ∂r/∂[θ; ρ] = [0 | R] = [0 | I] at T = I.
    /// let path = PathJacobian {
    ///     transform: Iso3::identity(),
    ///     unknowns: vec![(UnknownId(0), Matrix6::identity() * 2.0)],
    ///     chains: vec![],
    /// };
    /// let d = DMatrix::from_fn(3, 6, |i, j| if j == i + 3 { 1.0 } else { 0.0 });
    /// let l = Linearization::through(vec![0.0; 3], &d, &path);
    /// assert_eq!(l.unknowns[0].1, &d * 2.0);
    /// ```
    pub fn through(residual: Vec<f64>, d_residual: &DMatrix<f64>, path: &PathJacobian) -> Self {
        assert_eq!(
            d_residual.ncols(),
            6,
            "∂r/∂[θ; ρ] has one column per tangent coordinate"
        );
        Linearization {
            residual,
            unknowns: path
                .unknowns
                .iter()
                .map(|(id, m)| {
                    (
                        *id,
                        d_residual * DMatrix::from_column_slice(6, 6, m.as_slice()),
                    )
                })
                .collect(),
            chains: path
                .chains
                .iter()
                .map(|(id, m)| (*id, d_residual * m))
                .collect(),
        }
    }
}

/// A residual-producing model of one kind of measurement.
///
/// Implementations live in plugins; the core never names them. A specialised solver that
/// needs a concrete type finds it with [`Constraint::as_any`].
///
/// ```
/// use armcal_problem::*;
/// use std::any::Any;
///
/// /// The distance of a frame's origin from a fixed plane z = 0 of another frame.
/// #[derive(Debug)]
/// struct OnPlane { plane: FrameId, point: FrameId }
///
/// impl Constraint for OnPlane {
///     fn kind(&self) -> &'static str { "on_plane" }
///     fn residual_dim(&self) -> usize { 1 }
///     fn check(&self, _: &System, _: &Dataset) -> Result<(), DataError> { Ok(()) }
///     fn residual(&self, s: &System, v: &Values, row: &Row, out: &mut [f64]) -> Result<(), GraphError> {
///         let plane_from_point = s.graph.transform(self.plane, self.point, v, &row.sample)?;
///         out[0] = plane_from_point.translation.vector.z;
///         Ok(())
///     }
///     fn simulate(&self, _: &System, _: &Values, _: &SimPlan, _: &mut dyn rand::RngCore) -> Result<SimOutput, SimError> {
///         Err(SimError::Structure("on_plane cannot simulate".into()))
///     }
///     fn as_any(&self) -> &dyn Any { self }
/// }
/// ```
pub trait Constraint: Send + Sync + Debug + Any {
    /// The registry name of the constraint's kind (`optical_axis`).
    fn kind(&self) -> &'static str;

    /// A short human-readable label (`optical_axis(camera → target)`).
    fn label(&self) -> String {
        self.kind().to_string()
    }

    /// Residuals per row.
    fn residual_dim(&self) -> usize;

    /// The frames it relates, by role (`("camera", id)`), for listings and solvers.
    fn frames(&self) -> Vec<(&'static str, FrameId)> {
        Vec::new()
    }

    /// The data columns it reads besides the joint angles, in the order of
    /// [`Row::measurement`]. Default none.
    fn columns(&self) -> Vec<Column> {
        Vec::new()
    }

    /// Checks that the data can support the calibration (enough virtual constraints, enough
    /// points on each), naming what is missing.
    fn check(&self, system: &System, data: &Dataset) -> Result<(), DataError>;

    /// The residual of one row, in SI units, written to `out` (`residual_dim` entries).
    fn residual(
        &self,
        system: &System,
        values: &Values,
        row: &Row,
        out: &mut [f64],
    ) -> Result<(), GraphError>;

    /// The mismatch of one row (m): the size of its residual as a physical distance. For the
    /// optical axis, the distance of the feature point from the camera's axis (eqs. 39, 42).
    fn mismatch(&self, system: &System, values: &Values, row: &Row) -> Result<f64, GraphError> {
        let mut r = vec![0.0; self.residual_dim()];
        self.residual(system, values, row, &mut r)?;
        Ok(r.iter().map(|x| x * x).sum::<f64>().sqrt())
    }

    /// What [`Constraint::mismatch`] measures, for reports ("distance of the feature point
    /// from the camera's axis, eqs. 39–42").
    fn mismatch_meaning(&self) -> String {
        format!("norm of each {} residual", self.kind())
    }

    /// How least-squares solvers should weigh this constraint's residuals.
    fn weighting(&self) -> Weighting {
        Weighting {
            sigma: 1.0,
            loss: Loss::Trivial,
        }
    }

    /// The residual of one row with its Jacobians (with respect to the kinematic parameters
    /// only if `kinematics`). The default takes central differences over every unknown and
    /// every robot's kinematic parameters; implementations should override
    /// it with analytic Jacobians (checked against this default in tests).
    fn linearize(
        &self,
        system: &System,
        values: &Values,
        row: &Row,
        kinematics: bool,
    ) -> Result<Linearization, GraphError> {
        finite_differences(self, system, values, row, kinematics)
    }

    /// Why `values` cannot be the system that measured `rows` (this block's rows) although
    /// they may fit the residuals: a discrete ambiguity the residual cannot see, such as a
    /// camera whose optical axis is reversed, every feature point behind it. `None` (the
    /// default) when nothing rules them out. `armcal_pipeline::calibrate` marks a solve whose
    /// estimate a block finds implausible `inconsistent`, naming the block and this reason.
    fn implausible(&self, _system: &System, _values: &Values, _rows: &[&Row]) -> Option<String> {
        None
    }

    /// Directions this kind of measurement can never observe, whatever the data.
    fn unobservable(&self, _system: &System) -> Vec<Unobservable> {
        Vec::new()
    }

    /// Simulates the data collection on the true system `truth`.
    fn simulate(
        &self,
        system: &System,
        truth: &Values,
        plan: &SimPlan,
        rng: &mut dyn rand::RngCore,
    ) -> Result<SimOutput, SimError>;

    /// The candidate stops a pose design chooses from: data collected on `nominal` (the system
    /// as known before calibration) that satisfy the constraint exactly — no measurement noise,
    /// no joint noise — under the kind's feasibility rules, each virtual constraint (`line`)
    /// one candidate, with the rejected candidates counted by reason. The default simulates on
    /// `nominal` without joint noise (a kind whose simulation adds measurement noise should
    /// override it to leave the noise out).
    fn candidates(
        &self,
        system: &System,
        nominal: &Values,
        plan: &SimPlan,
        rng: &mut dyn rand::RngCore,
    ) -> Result<SimOutput, SimError> {
        let plan = plan.without_joint_noise();
        self.simulate(system, nominal, &plan, rng)
    }

    /// Collects a designed pose set on the true system `truth`: the robots driven to the
    /// design's stops (`design`, rows of [`Constraint::candidates`] on `designed_on`, the
    /// system the design was made for: the nominal one, for a user) and the constraint
    /// re-established there as a user would (for the optical axis: the
    /// feature point re-aligned on the true axis at the designed depth), with the noise of the
    /// simulation settings and the plan's joint noise. The default refuses: a kind must say
    /// how its stops are re-established.
    fn replay(
        &self,
        _system: &System,
        _designed_on: &Values,
        _truth: &Values,
        _design: &[Row],
        _plan: &SimPlan,
        _rng: &mut dyn rand::RngCore,
    ) -> Result<SimOutput, SimError> {
        Err(SimError::Structure(format!(
            "constraint {} cannot replay a designed pose set (its kind does not implement Constraint::replay)",
            self.label()
        )))
    }

    /// For solvers that handle one concrete constraint type.
    fn as_any(&self) -> &dyn Any;
}

/// Central finite differences of a constraint's residual over every unknown transform (right
/// tangent) and every robot's kinematic parameters; the reference for analytic Jacobians.
pub fn finite_differences<C: Constraint + ?Sized>(
    constraint: &C,
    system: &System,
    values: &Values,
    row: &Row,
    kinematics: bool,
) -> Result<Linearization, GraphError> {
    let dim = constraint.residual_dim();
    let eval = |v: &Values| -> Result<Vec<f64>, GraphError> {
        let mut r = vec![0.0; dim];
        constraint.residual(system, v, row, &mut r)?;
        Ok(r)
    };
    let residual = eval(values)?;
    let column = |plus: &Values, minus: &Values, h: f64| -> Result<Vec<f64>, GraphError> {
        let (a, b) = (eval(plus)?, eval(minus)?);
        Ok(a.iter().zip(&b).map(|(x, y)| (x - y) / (2.0 * h)).collect())
    };
    let h = 1e-6;
    let mut unknowns = Vec::new();
    for u in 0..values.unknowns.len() {
        let mut m = DMatrix::zeros(dim, 6);
        for k in 0..6 {
            let mut d = Vector6::zeros();
            d[k] = h;
            let (mut plus, mut minus) = (values.clone(), values.clone());
            plus.unknowns[u] = se3::plus(&values.unknowns[u], &d);
            minus.unknowns[u] = se3::plus(&values.unknowns[u], &(-d));
            for (i, v) in column(&plus, &minus, h)?.into_iter().enumerate() {
                m[(i, k)] = v;
            }
        }
        unknowns.push((UnknownId(u), m));
    }
    let mut chains = Vec::new();
    for r in (0..values.chains.len()).filter(|_| kinematics) {
        let kappa = values.chains[r].parameter_values();
        let mut m = DMatrix::zeros(dim, kappa.len());
        for k in 0..kappa.len() {
            let (mut plus, mut minus) = (values.clone(), values.clone());
            let mut p = kappa.clone();
            p[k] += h;
            let chain_error = |source| GraphError::Kinematics {
                parent: format!("robot {r}"),
                child: "its parameters".into(),
                source,
            };
            plus.chains[r]
                .set_parameter_values(&p)
                .map_err(chain_error)?;
            p[k] -= 2.0 * h;
            minus.chains[r]
                .set_parameter_values(&p)
                .map_err(chain_error)?;
            for (i, v) in column(&plus, &minus, h)?.into_iter().enumerate() {
                m[(i, k)] = v;
            }
        }
        chains.push((RobotId(r), m));
    }
    Ok(Linearization {
        residual,
        unknowns,
        chains,
    })
}
