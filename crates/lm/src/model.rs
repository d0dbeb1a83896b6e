//! A calibration problem as least-squares residual groups.

use std::sync::Arc;

use rayon::prelude::*;

use armcal_graph::{RobotId, UnknownId, Values};
use armcal_lsq::{Euclidean, EvalError, GroupSpec, ParameterBlock, Prior, Residuals, Se3};
use armcal_problem::{BlockReach, Dataset, Problem, Unobservable};
use nalgebra::DMatrix;

/// Names of the tangent coordinates of an unknown transform (right perturbation, `[θ; ρ]`).
pub const SE3_COORDINATES: [&str; 6] = ["rot_x", "rot_y", "rot_z", "pos_x", "pos_y", "pos_z"];

/// The single-coordinate directions of unknown transforms that no block can observe: each
/// block whose paths cross the unknown declares it unobservable ([`Constraint::unobservable`]).
/// A camera's roll is unobservable to an optical axis, but not when a pose block sees the
/// same camera too.
///
/// [`Constraint::unobservable`]: armcal_problem::Constraint::unobservable
pub fn structural_unobservables(problem: &Problem) -> Vec<Unobservable> {
    let system = &problem.system;
    let declared: Vec<Vec<Unobservable>> = problem
        .constraints
        .iter()
        .map(|c| c.unobservable(system))
        .collect();
    // Which unknowns each block reaches (all of them for a block that does not say).
    let reaches: Vec<Vec<String>> = problem
        .constraints
        .iter()
        .map(|c| match BlockReach::of(system, c.as_ref()) {
            Ok(r) if r.declared => r
                .unknowns
                .iter()
                .map(|u| system.unknowns[u.0].name.clone())
                .collect(),
            _ => system.unknowns.iter().map(|u| u.name.clone()).collect(),
        })
        .collect();
    let mut out: Vec<Unobservable> = Vec::new();
    for u in declared.iter().flatten() {
        let named = SE3_COORDINATES.iter().any(|k| u.parameter.ends_with(k));
        let Some(direction) = u.direction.as_ref().filter(|_| named) else {
            continue;
        };
        let seen_by_another = reaches.iter().zip(&declared).any(|(reach, theirs)| {
            reach.contains(&direction.frame) && !theirs.iter().any(|t| t.parameter == u.parameter)
        });
        if !seen_by_another && !out.iter().any(|o| o.parameter == u.parameter) {
            out.push(u.clone());
        }
    }
    out
}

/// Which block holds what.
#[derive(Debug, Clone)]
pub struct Blocks {
    /// Block index of each unknown transform.
    pub unknowns: Vec<usize>,
    /// Per robot: its kinematics block, and the chain-parameter indices it holds.
    pub kinematics: Vec<Option<(usize, Vec<usize>)>>,
}

impl Blocks {
    /// The parameter blocks holding these unknowns and these robots' kinematics (robots whose
    /// kinematics are not estimated hold none).
    fn touched(
        &self,
        unknowns: impl IntoIterator<Item = UnknownId>,
        robots: impl IntoIterator<Item = RobotId>,
    ) -> Vec<usize> {
        let mut touched: Vec<usize> = unknowns.into_iter().map(|u| self.unknowns[u.0]).collect();
        touched.extend(
            robots
                .into_iter()
                .filter_map(|r| self.kinematics[r.0].as_ref().map(|k| k.0)),
        );
        touched
    }
}

/// The least-squares view of a problem on a dataset.
pub struct Model<'a> {
    problem: &'a Problem,
    data: &'a Dataset,
    /// The chains with every parameter not being estimated.
    base: Values,
    pub blocks: Blocks,
    groups: Vec<GroupSpec>,
    /// Per group: (constraint index, row index).
    rows: Vec<(usize, usize)>,
    /// Per parameter block: the unknown transform it holds, if it is one.
    unknown_of_block: Vec<Option<usize>>,
    /// Per group: its block, the cluster of the engine's null-space analysis (a block alone
    /// sees only its own composites: a ring's blocks pin their bases one after another).
    clusters: Vec<usize>,
    /// Whether kinematic parameters are estimated.
    kinematics: bool,
}

impl<'a> Model<'a> {
    /// Parameter blocks at `init` and the model. With `kinematics` false, the kinematic
    /// unknowns stay fixed at their `init` values; the unknowns in `held` (the gauge) too.
    pub fn new(
        problem: &'a Problem,
        data: &'a Dataset,
        init: &Values,
        kinematics: bool,
        held: &[UnknownId],
    ) -> Result<(Model<'a>, Vec<ParameterBlock>), EvalError> {
        let system = &problem.system;
        let mut params = Vec::new();
        let mut unknown_blocks = Vec::new();
        let structural = structural_unobservables(problem);
        for u in &system.unknowns {
            let mut b =
                ParameterBlock::new(&u.name, Arc::new(Se3), Se3::store(&init.unknowns[u.id.0]));
            b.coordinate_names = SE3_COORDINATES
                .iter()
                .map(|c| format!("{}.{c}", u.name))
                .collect();
            // What a constraint can never see (a line's roll, a point's depth) is held, not
            // estimated: away from the solution the residual would "see" it spuriously.
            b.frozen = b
                .coordinate_names
                .iter()
                .map(|n| structural.iter().any(|s| s.parameter == *n))
                .collect();
            b.fixed = held.contains(&u.id);
            b.prior = u.prior_sigma.map(|sigma| Prior {
                mean: Se3::store(&system.nominal.unknowns[u.id.0]),
                sigma: sigma.to_vec(),
            });
            unknown_blocks.push(params.len());
            params.push(b);
        }
        let mut kinematic_blocks = vec![None; system.robots.len()];
        if kinematics {
            for robot in &system.robots {
                let free: Vec<_> = system
                    .kinematic_unknowns
                    .iter()
                    .filter(|k| k.robot == robot.id)
                    .collect();
                if free.is_empty() {
                    continue;
                }
                let values = init.chains[robot.id.0].parameter_values();
                let nominal = system.nominal.chains[robot.id.0].parameter_values();
                let indices: Vec<usize> = free.iter().map(|k| k.index).collect();
                let mut b = ParameterBlock::new(
                    format!("{}.kinematics", robot.name),
                    Arc::new(Euclidean(indices.len())),
                    indices.iter().map(|i| values[*i]).collect(),
                );
                b.coordinate_names = free.iter().map(|k| k.name.clone()).collect();
                if free.iter().any(|k| k.prior_sigma.is_some()) {
                    b.prior = Some(Prior {
                        mean: indices.iter().map(|i| nominal[*i]).collect(),
                        sigma: free
                            .iter()
                            .map(|k| k.prior_sigma.unwrap_or(f64::INFINITY))
                            .collect(),
                    });
                }
                kinematic_blocks[robot.id.0] = Some((params.len(), indices));
                params.push(b);
            }
        }
        let blocks = Blocks {
            unknowns: unknown_blocks,
            kinematics: kinematic_blocks,
        };
        // One group per (constraint, row), touching the blocks its path crosses.
        let mut groups = Vec::new();
        let mut rows = Vec::new();
        let kinematics = kinematics && !system.kinematic_unknowns.is_empty();
        for (c, constraint) in problem.constraints.iter().enumerate() {
            let weighting = constraint.weighting();
            // A block's constraint sees its own rows only.
            let own: Vec<usize> = (0..data.rows.len())
                .filter(|&i| data.rows[i].block == c)
                .collect();
            let touched_by_row = |i: usize| {
                let lin = constraint
                    .linearize(system, init, &data.rows[i], kinematics)
                    .map_err(|e| EvalError(format!("{}: {e}", data.locate(i))))?;
                Ok::<_, EvalError>(blocks.touched(
                    lin.unknowns.iter().map(|(u, _)| *u),
                    lin.chains.iter().map(|(r, _)| *r),
                ))
            };
            // Every row of a block touches the blocks its declared paths cross: linearise one
            // row to check, not all. A constraint that declares no frames, or whose rows reach
            // further, is asked row by row.
            let reach = BlockReach::of(system, constraint.as_ref())
                .ok()
                .filter(|r| r.declared)
                .map(|r| blocks.touched(r.unknowns.iter().copied(), r.robots.iter().copied()));
            let shared = match (reach, own.first()) {
                (Some(reach), Some(&first)) => {
                    let first_touches = touched_by_row(first)?;
                    first_touches
                        .iter()
                        .all(|b| reach.contains(b))
                        .then_some(reach)
                }
                _ => None,
            };
            for i in own {
                let touched = match &shared {
                    Some(t) => t.clone(),
                    None => touched_by_row(i)?,
                };
                groups.push(GroupSpec {
                    rows: constraint.residual_dim(),
                    blocks: touched,
                    loss: weighting.loss,
                });
                rows.push((c, i));
            }
        }
        let base = init.clone();
        let clusters = rows.iter().map(|(c, _)| *c).collect();
        let mut unknown_of_block = vec![None; params.len()];
        for (u, b) in blocks.unknowns.iter().enumerate() {
            unknown_of_block[*b] = Some(u);
        }
        Ok((
            Model {
                problem,
                data,
                base,
                blocks,
                groups,
                rows,
                unknown_of_block,
                clusters,
                kinematics,
            },
            params,
        ))
    }

    /// The values a set of blocks stands for.
    #[allow(
        clippy::expect_used,
        reason = "the kinematics block holds a subset of the chain's own parameter vector"
    )]
    pub fn values(&self, params: &[ParameterBlock]) -> Values {
        let mut v = self.base.clone();
        for (u, b) in self.blocks.unknowns.iter().enumerate() {
            v.unknowns[u] = Se3::load(&params[*b].value);
        }
        for (r, k) in self.blocks.kinematics.iter().enumerate() {
            if let Some((b, indices)) = k {
                let mut kappa = v.chains[r].parameter_values();
                for (j, i) in indices.iter().enumerate() {
                    kappa[*i] = params[*b].value[j];
                }
                v.chains[r]
                    .set_parameter_values(&kappa)
                    .expect("same parameter count");
            }
        }
        v
    }
}

impl Residuals for Model<'_> {
    fn groups(&self) -> &[GroupSpec] {
        &self.groups
    }

    fn clusters(&self) -> Option<&[usize]> {
        Some(&self.clusters)
    }

    /// Rows are linearised in parallel (rayon), each into its own slots, so the numbers do
    /// not depend on the thread count; the first failing row in order is reported.
    fn evaluate(
        &self,
        params: &[ParameterBlock],
        residuals: &mut [f64],
        jacobians: Option<&mut [Vec<DMatrix<f64>>]>,
    ) -> Result<(), EvalError> {
        let values = self.values(params);
        let mut slices: Vec<&mut [f64]> = Vec::with_capacity(self.groups.len());
        let mut rest = residuals;
        for group in &self.groups {
            let (mine, others) = std::mem::take(&mut rest).split_at_mut(group.rows);
            slices.push(mine);
            rest = others;
        }
        let one = |g: usize, out: &mut [f64], jac: Option<&mut Vec<DMatrix<f64>>>| {
            let (c, i) = self.rows[g];
            let constraint = &self.problem.constraints[c];
            let sigma = constraint.weighting().sigma;
            let row = &self.data.rows[i];
            let system = &self.problem.system;
            let located =
                |e: armcal_problem::GraphError| EvalError(format!("{}: {e}", self.data.locate(i)));
            match jac {
                Some(jac) => {
                    let lin = constraint
                        .linearize(system, &values, row, self.kinematics)
                        .map_err(located)?;
                    for (o, r) in out.iter_mut().zip(&lin.residual) {
                        *o = r / sigma;
                    }
                    for (slot, block) in self.groups[g].blocks.iter().enumerate() {
                        jac[slot] = self.block_jacobian(&lin, *block, sigma);
                    }
                }
                None => {
                    constraint
                        .residual(system, &values, row, out)
                        .map_err(located)?;
                    out.iter_mut().for_each(|o| *o /= sigma);
                }
            }
            Ok(())
        };
        let results: Vec<Result<(), EvalError>> = match jacobians {
            Some(jac) => slices
                .into_par_iter()
                .zip(jac.par_iter_mut())
                .enumerate()
                .with_min_len(16)
                .map(|(g, (out, jac))| one(g, out, Some(jac)))
                .collect(),
            None => slices
                .into_par_iter()
                .enumerate()
                .with_min_len(16)
                .map(|(g, out)| one(g, out, None))
                .collect(),
        };
        results.into_iter().collect()
    }
}

impl Model<'_> {
    /// The whitened Jacobian of one row with respect to one block.
    #[allow(
        clippy::expect_used,
        reason = "the model builds every block as one of the two"
    )]
    fn block_jacobian(
        &self,
        lin: &armcal_problem::Linearization,
        block: usize,
        sigma: f64,
    ) -> DMatrix<f64> {
        if let Some(u) = self.unknown_of_block.get(block).copied().flatten() {
            let m = lin
                .unknowns
                .iter()
                .find(|(id, _)| id.0 == u)
                .map(|(_, m)| m.clone());
            return m.unwrap_or_else(|| DMatrix::zeros(lin.residual.len(), 6)) / sigma;
        }
        let (robot, indices) = self
            .blocks
            .kinematics
            .iter()
            .enumerate()
            .find_map(|(r, k)| {
                k.as_ref()
                    .filter(|(b, _)| *b == block)
                    .map(|(_, idx)| (RobotId(r), idx))
            })
            .expect("every block is an unknown or a kinematics block");
        let full = lin.chains.iter().find(|(r, _)| *r == robot).map(|(_, m)| m);
        DMatrix::from_fn(lin.residual.len(), indices.len(), |i, j| {
            full.map_or(0.0, |m| m[(i, indices[j])]) / sigma
        })
    }
}
