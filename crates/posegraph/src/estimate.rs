//! Each block's own estimate of the composites it determines, with their information.

use std::collections::BTreeMap;

use armcal_graph::Values;
use armcal_lm::Lm;
use armcal_problem::{
    BuildContext, DataError, Dataset, DirectionKind, GraphError, Problem, SolveError, Solver,
    SpecError, Status,
};
use nalgebra::DMatrix;
use rayon::prelude::*;

use crate::BlockProblem;

/// The solvers that estimate one block on its own.
#[derive(Debug)]
pub struct BlockSolvers {
    /// Per constraint kind: its specialised method (the first registered solver that accepts
    /// the kind, or the one the settings name), with default settings.
    start: BTreeMap<String, Box<dyn Solver>>,
    /// The block's maximum-likelihood estimate: `lm` over the block's composites alone
    /// (kinematics fixed), from the specialised method's estimate. `None`: the specialised
    /// estimate is used as it is.
    refine: Option<Lm>,
}

impl BlockSolvers {
    /// The specialised solver of every registered constraint kind (`overrides`: kind → solver
    /// name), and the refinement if `refine`.
    pub fn build(
        ctx: &BuildContext<'_>,
        overrides: &BTreeMap<String, String>,
        refine: bool,
    ) -> Result<Self, SpecError> {
        let registry = ctx.registry;
        let mut start = BTreeMap::new();
        for (kind, name) in overrides {
            registry
                .constraint(kind)
                .map_err(|e| SpecError::at(format!("block_solvers.{kind}"), e.to_string()))?;
            let key = format!("block_solvers.{kind}");
            let solver = registry
                .solver(name)
                .map_err(|e| SpecError::at(key.clone(), e.to_string()))?
                .build(&toml::Table::new(), ctx)
                .map_err(|e| SpecError::at(key, e.to_string()))?;
            start.insert(kind.clone(), solver);
        }
        for kind in registry.constraint_names() {
            if start.contains_key(kind) {
                continue;
            }
            if let Some(s) = registry.specialised_solver(kind) {
                let solver = s.build(&toml::Table::new(), ctx).map_err(|e| {
                    SpecError::at(
                        "block_solvers",
                        format!("the default solver `{}` of `{kind}`: {e}", s.name()),
                    )
                })?;
                start.insert(kind.to_string(), solver);
            }
        }
        let refine = refine
            .then(|| {
                Lm::new(
                    armcal_lm::Settings {
                        kinematics: false,
                        ..armcal_lm::Settings::default()
                    },
                    ctx,
                )
            })
            .transpose()?;
        Ok(BlockSolvers { start, refine })
    }
}

/// One block's estimate.
#[derive(Debug, Clone)]
pub struct BlockEstimate {
    /// The block on its own.
    pub sub: BlockProblem,
    /// Its composites (the sub-problem's values).
    pub values: Values,
    /// The information of the composites: `JᵀJ` of the block's whitened residuals with
    /// respect to the right tangents `[θ; ρ]` of every collapsed link, in run order (6 per
    /// run), zero in the directions the block can never observe.
    pub information: DMatrix<f64>,
    /// The methods that gave it, e.g. `zhu2019 → lm`.
    pub method: String,
    /// How the last of them ended.
    pub status: Status,
}

/// Every block's estimate, in block order, from `init`; blocks whose paths cross no unknown
/// are left out (they determine nothing a pose graph holds).
pub fn estimate_blocks(
    problem: &Problem,
    data: &Dataset,
    init: &Values,
    solvers: &BlockSolvers,
) -> Result<Vec<BlockEstimate>, SolveError> {
    let several = problem.constraints.len() > 1;
    let in_block = |b: usize, e: SolveError| match e {
        SolveError::Data(error) if several => SolveError::Data(DataError::InBlock {
            block: problem.constraints[b].name.clone(),
            error: Box::new(error),
        }),
        other => other,
    };
    // Blocks are independent: estimated in parallel, collected in block order (the first
    // failing block in order is reported, whatever the thread count).
    let estimates: Vec<Result<Option<BlockEstimate>, SolveError>> = (0..problem.constraints.len())
        .into_par_iter()
        .map(|b| estimate_block(problem, data, init, solvers, b).map_err(|e| in_block(b, e)))
        .collect();
    estimates
        .into_iter()
        .filter_map(Result::transpose)
        .collect()
}

/// Block `b`'s estimate, or `None` when its paths cross no unknown.
fn estimate_block(
    problem: &Problem,
    data: &Dataset,
    init: &Values,
    solvers: &BlockSolvers,
    b: usize,
) -> Result<Option<BlockEstimate>, SolveError> {
    let sub = BlockProblem::new(problem, b, init)?;
    if sub.runs.is_empty() {
        return Ok(None);
    }
    let own = sub.data(data);
    let kind = sub.problem.constraints[0].kind();
    let nominal = sub.problem.system.nominal.clone();
    let mut method = Vec::new();
    let mut values = nominal.clone();
    let mut status = Status::Converged;
    if let Some(s) = solvers.start.get(kind) {
        if s.supports(&sub.problem).is_ok() {
            let report = s.solve(&sub.problem, &own, &nominal)?;
            values = report.values;
            status = report.status;
            method.push(s.name().to_string());
        }
    }
    let refine = solvers
        .refine
        .as_ref()
        .filter(|_| status != Status::Diverged);
    match refine {
        Some(lm) => {
            let report = lm.solve(&sub.problem, &own, &values)?;
            values = report.values;
            status = report.status;
            method.push(lm.name().to_string());
        }
        None if method.is_empty() => {
            return Err(SolveError::Unsupported(armcal_problem::Unsupported {
                solver: "pairwise".into(),
                reason: format!(
                    "no solver estimates block `{}` ({kind}) on its own: register one that accepts `{kind}`, or refine with lm",
                    problem.constraints[b].name
                ),
            }));
        }
        None => {}
    }
    let information = information(&sub, &own, &values)?;
    Ok(Some(BlockEstimate {
        sub,
        values,
        information,
        method: method.join(" → "),
        status,
    }))
}

/// `JᵀJ` of the block's whitened (and robustly reweighted) residuals at `values`, with the
/// directions the constraint declares unobservable projected out.
fn information(
    sub: &BlockProblem,
    data: &Dataset,
    values: &Values,
) -> Result<DMatrix<f64>, GraphError> {
    let n = 6 * sub.runs.len();
    let system = &sub.problem.system;
    let block = &sub.problem.constraints[0];
    let w = block.weighting();
    let mut a = DMatrix::zeros(n, n);
    for row in &data.rows {
        let lin = block.linearize(system, values, row, false)?;
        let s: f64 = lin.residual.iter().map(|r| (r / w.sigma).powi(2)).sum();
        let weight = w.loss.evaluate(s).1.max(0.0) / (w.sigma * w.sigma);
        let mut j = DMatrix::zeros(lin.residual.len(), n);
        for (id, m) in &lin.unknowns {
            j.columns_mut(6 * id.0, 6).copy_from(m);
        }
        a += (j.transpose() * &j) * weight;
    }
    for u in block.unobservable(system) {
        let Some(d) = &u.direction else { continue };
        let Some(x) = system.unknowns.iter().find(|x| x.name == d.frame) else {
            continue;
        };
        let offset = 6 * x.id.0
            + if d.kind == DirectionKind::Rotation {
                0
            } else {
                3
            };
        let mut e = nalgebra::DVector::zeros(n);
        for k in 0..3 {
            e[offset + k] = d.axis[k];
        }
        let norm = e.norm();
        if norm > 0.0 {
            e /= norm;
            // Λ ← P·Λ·P with P = I − e·eᵀ: no information along e.
            let p = DMatrix::identity(n, n) - &e * e.transpose();
            a = &p * a * &p;
        }
    }
    Ok(a)
}
