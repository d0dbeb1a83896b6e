//! The blocks' estimates fused over the whole frame graph: a least-squares problem whose
//! "measurements" are each block's composites, weighted by their information.
//!
//! Block `b` measured the composites `z_i = parent_from_child` of its runs with information
//! `Λ_b` (jointly, 6 per run). With `T_i(U)` the same composites through the full graph (the
//! unknown links `U`), its residual is `W_b·[Log(z_i⁻¹·T_i(U))]_i` with `W_bᵀW_b = Λ_b`: the
//! first-order maximum likelihood of the unknowns given the blocks' estimates. It is solved by
//! `lm` like any other problem — a [`Composites`] constraint per block, one row each — so it
//! holds the gauge, freezes what no block sees and reports the rest as every `lm` solve does.

use std::any::Any;
use std::sync::Arc;

use armcal_geometry::{Iso3, Vector6, se3};
use armcal_graph::{FrameId, GraphError, Sample, Values};
use armcal_problem::{
    Block, Constraint, DataError, Dataset, Linearization, Problem, Row, SimError, SimOutput,
    SimPlan, System, Unobservable, Weighting,
};
use nalgebra::DMatrix;

use crate::BlockEstimate;

/// One block's composites as a measurement of the full system's unknowns.
#[derive(Debug, Clone)]
pub struct Composites {
    /// `(parent, child)` of each composite.
    links: Vec<(FrameId, FrameId)>,
    /// The measured `parent_from_child`.
    measured: Vec<Iso3>,
    /// `W` with `WᵀW = Λ` (rows with no information dropped).
    whiten: DMatrix<f64>,
    /// The original block, for its frames and the directions it can never see.
    block: Arc<dyn Constraint>,
}

impl Composites {
    /// The composites of one block estimate.
    pub fn new(estimate: &BlockEstimate, block: Arc<dyn Constraint>) -> Composites {
        let n = estimate.information.nrows();
        // Λ = V·S·Vᵀ ⇒ W = S^½·Vᵀ, keeping the directions with information.
        let eigen = estimate.information.clone().symmetric_eigen();
        let largest = eigen.eigenvalues.iter().copied().fold(0.0, f64::max);
        let kept: Vec<usize> = (0..n)
            .filter(|&k| eigen.eigenvalues[k] > 1e-12 * largest)
            .collect();
        let whiten = DMatrix::from_fn(kept.len(), n, |r, c| {
            let k = kept[r];
            eigen.eigenvalues[k].sqrt() * eigen.eigenvectors[(c, k)]
        });
        Composites {
            links: estimate.sub.links.clone(),
            measured: estimate.values.unknowns.clone(),
            whiten,
            block,
        }
    }

    /// The unwhitened residual `[Log(z_i⁻¹·T_i)]_i` with each `T_i`'s path Jacobian.
    fn raw(
        &self,
        system: &System,
        values: &Values,
        jacobians: bool,
    ) -> Result<(Vec<Vector6<f64>>, Vec<armcal_graph::PathJacobian>), GraphError> {
        let mut r = Vec::with_capacity(self.links.len());
        let mut paths = Vec::new();
        for (&(p, c), z) in self.links.iter().zip(&self.measured) {
            let t = if jacobians {
                let path =
                    system
                        .graph
                        .transform_jacobian(p, c, values, &Sample::default(), false)?;
                let t = path.transform;
                paths.push(path);
                t
            } else {
                system.graph.transform(p, c, values, &Sample::default())?
            };
            r.push(se3::log(&(z.inverse() * t)));
        }
        Ok((r, paths))
    }
}

impl Constraint for Composites {
    fn kind(&self) -> &'static str {
        "composites"
    }

    fn label(&self) -> String {
        format!("composites of {}", self.block.label())
    }

    fn residual_dim(&self) -> usize {
        self.whiten.nrows()
    }

    /// The original block's frames: its paths, runs and gauge are the same.
    fn frames(&self) -> Vec<(&'static str, FrameId)> {
        self.block.frames()
    }

    fn check(&self, _: &System, _: &Dataset) -> Result<(), DataError> {
        Ok(())
    }

    fn residual(
        &self,
        system: &System,
        values: &Values,
        _row: &Row,
        out: &mut [f64],
    ) -> Result<(), GraphError> {
        let (r, _) = self.raw(system, values, false)?;
        let stacked =
            nalgebra::DVector::from_iterator(6 * r.len(), r.iter().flat_map(|v| v.iter().copied()));
        out.copy_from_slice((&self.whiten * stacked).as_slice());
        Ok(())
    }

    /// Analytic: `∂Log(z⁻¹·T)/∂ε = J_r⁻¹(r)·∂T/∂ε` per composite, whitened.
    fn linearize(
        &self,
        system: &System,
        values: &Values,
        _row: &Row,
        _kinematics: bool,
    ) -> Result<Linearization, GraphError> {
        let (r, paths) = self.raw(system, values, true)?;
        let stacked =
            nalgebra::DVector::from_iterator(6 * r.len(), r.iter().flat_map(|v| v.iter().copied()));
        let residual = (&self.whiten * stacked).as_slice().to_vec();
        let mut unknowns: Vec<(armcal_graph::UnknownId, DMatrix<f64>)> = Vec::new();
        for (i, (ri, path)) in r.iter().zip(&paths).enumerate() {
            let d = se3::right_jacobian_inverse(ri);
            let w = self.whiten.columns(6 * i, 6);
            for (id, m) in &path.unknowns {
                let j = w * DMatrix::from_column_slice(6, 6, (d * m).as_slice());
                match unknowns.iter_mut().find(|(u, _)| u == id) {
                    Some((_, acc)) => *acc += j,
                    None => unknowns.push((*id, j)),
                }
            }
        }
        Ok(Linearization {
            residual,
            unknowns,
            chains: Vec::new(),
        })
    }

    fn weighting(&self) -> Weighting {
        Weighting {
            sigma: 1.0,
            loss: armcal_problem::Loss::Trivial,
        }
    }

    fn unobservable(&self, system: &System) -> Vec<Unobservable> {
        self.block.unobservable(system)
    }

    fn simulate(
        &self,
        _: &System,
        _: &Values,
        _: &SimPlan,
        _: &mut dyn rand::RngCore,
    ) -> Result<SimOutput, SimError> {
        Err(SimError::Structure(
            "composites are estimates, not a measurement to simulate".into(),
        ))
    }

    fn as_any(&self) -> &dyn Any {
        self
    }
}

/// The fusion problem of `estimates` over `problem`'s system: a [`Composites`] block per
/// estimate and one row each.
pub fn fusion_problem(problem: &Problem, estimates: &[BlockEstimate]) -> (Problem, Dataset) {
    let constraints = estimates
        .iter()
        .map(|e| {
            let original = &problem.constraints[e.sub.block];
            Block::new(
                original.name.clone(),
                Arc::new(Composites::new(e, Arc::clone(&original.constraint))),
            )
        })
        .collect();
    let rows = (0..estimates.len())
        .map(|b| Row {
            block: b,
            line: 0,
            sample: Sample::default(),
            measurement: Vec::new(),
            source_line: 0,
        })
        .collect();
    (
        Problem {
            system: problem.system.clone(),
            constraints,
        },
        Dataset { rows, source: None },
    )
}
