//! The `pairwise` and `posegraph` solvers: each block on its own, combined over the frame
//! graph — chained along a spanning tree, or fused over the loops with their information.

use std::collections::BTreeMap;
use std::time::Instant;

use armcal_graph::{UnknownId, Values};
use armcal_lm::{Lm, gauge_unobservable, structural_unobservables};
use armcal_problem::{
    BuildContext, Coverage, Dataset, Iteration, Problem, ResidualStatistics, SolveError,
    SolveReport, Solver, SolverKind, SpecError, Status, Termination, Unsupported,
    estimated_coordinates,
};
use serde::Deserialize;

use crate::averaging::CERTIFICATE_RELATIVE_TOLERANCE;
use crate::classes::{self, Classes};
use crate::estimate::{BlockEstimate, BlockSolvers, estimate_blocks};
use crate::{fusion, initial};

/// The registry name of the spanning-tree baseline.
pub const PAIRWISE: &str = "pairwise";
/// The registry name of the fused pose graph.
pub const POSEGRAPH: &str = "posegraph";

/// Settings of `pairwise` and `posegraph` (`[[solvers]] name = "pairwise"`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Settings {
    /// The solver that starts each block of a kind on its own, by kind
    /// (`block_solvers = { axyb = "li" }`); by default the first registered solver that
    /// accepts the kind (`zhu2019` for `optical_axis`, `tsai` for `axxb`, `shah` for `axyb`,
    /// `wu2016` for `axbycz`), none for the others (`laser_line`: `lm` from the initial values).
    pub block_solvers: BTreeMap<String, String>,
    /// Refine each block to its own maximum-likelihood estimate with `lm` (kinematics fixed)
    /// before combining: the blocks are then compared with the joint solve on equal terms.
    pub refine: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            block_solvers: BTreeMap::new(),
            refine: true,
        }
    }
}

/// Which combination.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Combine {
    /// Chain the block estimates along a breadth-first spanning tree.
    Chain,
    /// Average over the loops, then fuse with the information.
    Fuse,
}

/// The `pairwise` or `posegraph` solver.
#[derive(Debug)]
pub struct MultiArm {
    combine: Combine,
    blocks: BlockSolvers,
    /// The fusion's least squares (`posegraph` only).
    fuse: Option<Lm>,
}

impl MultiArm {
    fn name_of(combine: Combine) -> &'static str {
        match combine {
            Combine::Chain => PAIRWISE,
            Combine::Fuse => POSEGRAPH,
        }
    }
}

impl Solver for MultiArm {
    fn name(&self) -> &str {
        Self::name_of(self.combine)
    }

    fn supports(&self, problem: &Problem) -> Result<(), Unsupported> {
        if problem.constraints.is_empty() {
            return Err(Unsupported {
                solver: self.name().into(),
                reason: "the problem has no constraints".into(),
            });
        }
        Ok(())
    }

    fn solve(
        &self,
        problem: &Problem,
        data: &Dataset,
        init: &Values,
    ) -> Result<SolveReport, SolveError> {
        let started = Instant::now();
        self.supports(problem)?;
        problem.check(data)?;
        let system = &problem.system;
        let gauges = Coverage::of(problem)?.gauges;
        let held: Vec<UnknownId> = gauges.iter().map(|g| g.held).collect();
        let estimates = estimate_blocks(problem, data, init, &self.blocks)?;
        let classes = Classes::new(system, init, &held);
        let edges = classes::edges(&classes, &estimates);
        let mut unobservable = structural_unobservables(problem);
        unobservable.extend(gauges.iter().map(|g| gauge_unobservable(problem, g)));
        let mut history: Vec<Iteration> = estimates
            .iter()
            .enumerate()
            .map(|(k, e)| Iteration {
                iteration: k + 1,
                step: f64::NAN,
                cost: None,
                quantities: BTreeMap::from([(
                    format!(
                        "block {} ({})",
                        problem.constraints[e.sub.block].name, e.method
                    ),
                    vec![],
                )]),
            })
            .collect();
        let worst = estimates
            .iter()
            .map(|e| e.status)
            .find(|s| *s != Status::Converged)
            .unwrap_or(Status::Converged);
        let (values, status, termination, provenance, standard_deviations) = match self.combine {
            Combine::Chain => {
                let chained = classes::chain(&classes, &edges);
                let poses: Vec<_> = chained.iter().map(|p| p.map(|(t, _)| t)).collect();
                let values = classes::unknowns_from(system, &classes, &poses, init);
                let provenance =
                    chain_provenance(problem, &classes, &chained, &edges, &estimates, &held);
                (
                    values,
                    worst,
                    Termination {
                        reason: format!(
                            "{} block estimates chained along a spanning tree",
                            estimates.len()
                        ),
                        value: f64::NAN,
                        threshold: f64::NAN,
                    },
                    provenance,
                    Vec::new(),
                )
            }
            Combine::Fuse => {
                let (start, components) = initial::averaged(system, &classes, &edges, init);
                let (fused_problem, fused_data) = fusion::fusion_problem(problem, &estimates);
                let lm = self.fuse.as_ref().ok_or_else(|| Unsupported {
                    solver: self.name().to_string(),
                    reason: "built without its fusion solver".into(),
                })?;
                let report = lm.solve(&fused_problem, &fused_data, &start)?;
                unobservable = report.unobservable.clone();
                history.extend(report.history.iter().cloned().map(|mut h| {
                    h.iteration += estimates.len();
                    h
                }));
                let mut provenance = fused_provenance(problem, &estimates, &held);
                for c in &components {
                    let verdict = match (&c.certificate, &c.fallback) {
                        (_, Some(f)) => format!("averaging fell back to chaining ({f})"),
                        (Some(cert), None) if cert.optimal => format!(
                            "chordal averaging over {} edges, certified globally optimal (smallest eigenvalue {:.3e} ≥ −{:.1e}, {:.0e} of the data matrix's norm)",
                            c.edges,
                            cert.min_eigenvalue,
                            cert.tolerance,
                            CERTIFICATE_RELATIVE_TOLERANCE
                        ),
                        (Some(cert), None) => format!(
                            "chordal averaging over {} edges, NOT certified (smallest eigenvalue {:.3e} < −{:.1e}, {:.0e} of the data matrix's norm): possibly a local optimum",
                            c.edges,
                            cert.min_eigenvalue,
                            cert.tolerance,
                            CERTIFICATE_RELATIVE_TOLERANCE
                        ),
                        (None, None) => "chained".into(),
                    };
                    provenance.push((format!("rotations below {}", c.root), verdict));
                }
                // The fusion's own χ² is over the composites; the verdict below is on the data.
                let status = match report.status {
                    Status::Inconsistent => Status::Converged,
                    s => s,
                };
                let status = if status == Status::Converged {
                    worst
                } else {
                    status
                };
                (
                    report.values,
                    status,
                    report.termination,
                    provenance,
                    report.standard_deviations,
                )
            }
        };
        let residuals = ResidualStatistics::of_problem(problem, data, init, &values)?;
        let free: Vec<UnknownId> = system
            .unknowns
            .iter()
            .map(|u| u.id)
            .filter(|u| !held.contains(u))
            .collect();
        let parameters = estimated_coordinates(system, &free, &unobservable);
        let report = SolveReport {
            solver: self.name().into(),
            status,
            termination,
            iterations: history.len(),
            history,
            values,
            unobservable,
            residuals: Some(residuals),
            standard_deviations,
            elapsed_secs: started.elapsed().as_secs_f64(),
            consistency: None,
            provenance,
        };
        Ok(report.assessed_with(parameters))
    }
}

/// Per free unknown: the block whose estimate the spanning tree took its child's pose from.
fn chain_provenance(
    problem: &Problem,
    classes: &Classes,
    chained: &[Option<(armcal_geometry::Iso3, Option<usize>)>],
    edges: &[classes::Edge],
    estimates: &[BlockEstimate],
    held: &[UnknownId],
) -> Vec<(String, String)> {
    problem
        .system
        .unknowns
        .iter()
        .map(|u| {
            let source = if held.contains(&u.id) {
                "held at its initial value (gauge)".to_string()
            } else {
                match chained[classes.of(u.frame).0] {
                    Some((_, Some(k))) => {
                        let e = &estimates[edges[k].estimate];
                        format!(
                            "block {} ({})",
                            problem.constraints[e.sub.block].name, e.method
                        )
                    }
                    _ => "no block reaches it: its initial value".to_string(),
                }
            };
            (u.name.clone(), source)
        })
        .collect()
}

/// Per unknown: the blocks whose composites cross it.
fn fused_provenance(
    problem: &Problem,
    estimates: &[BlockEstimate],
    held: &[UnknownId],
) -> Vec<(String, String)> {
    problem
        .system
        .unknowns
        .iter()
        .map(|u| {
            if held.contains(&u.id) {
                return (u.name.clone(), "held at its initial value (gauge)".into());
            }
            let blocks: Vec<&str> = estimates
                .iter()
                .filter(|e| e.sub.runs.iter().any(|r| r.unknowns.contains(&u.id)))
                .map(|e| problem.constraints[e.sub.block].name.as_str())
                .collect();
            (
                u.name.clone(),
                format!("fused from blocks {}", blocks.join(", ")),
            )
        })
        .collect()
}

/// Builds `pairwise` or `posegraph`.
pub(crate) struct MultiArmKind(Combine);

impl MultiArmKind {
    pub(crate) fn pairwise() -> Self {
        MultiArmKind(Combine::Chain)
    }

    pub(crate) fn posegraph() -> Self {
        MultiArmKind(Combine::Fuse)
    }
}

impl SolverKind for MultiArmKind {
    fn name(&self) -> &'static str {
        MultiArm::name_of(self.0)
    }

    fn summary(&self) -> &'static str {
        match self.0 {
            Combine::Chain => {
                "each block on its own, chained along a spanning tree of the frame graph (baseline)"
            }
            Combine::Fuse => {
                "each block on its own, rotation averaging with a certificate, then the blocks fused with their information"
            }
        }
    }

    fn build(
        &self,
        settings: &toml::Table,
        ctx: &BuildContext<'_>,
    ) -> Result<Box<dyn Solver>, SpecError> {
        let settings: Settings = armcal_problem::parse_spec(settings)?;
        let blocks = BlockSolvers::build(ctx, &settings.block_solvers, settings.refine)?;
        let fuse = match self.0 {
            Combine::Chain => None,
            Combine::Fuse => Some(Lm::new(
                armcal_lm::Settings {
                    kinematics: false,
                    ..armcal_lm::Settings::default()
                },
                ctx,
            )?),
        };
        Ok(Box::new(MultiArm {
            combine: self.0,
            blocks,
            fuse,
        }))
    }
}
