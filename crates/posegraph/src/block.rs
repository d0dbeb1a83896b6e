//! One constraint block seen on its own: a problem whose unknowns are the composites of the
//! rigid runs the block crosses (`armcal_problem::structure`).
//!
//! In a ring of arms, the block `r1 → r2` crosses the run `r1.base ← r0.base → r2.base`: its
//! data determine `r1.base⁻¹·r2.base`, not either base. On the graph with that run collapsed
//! into one unknown link the block is an ordinary two-arm problem, which the block's own
//! solver (the paper's method for an optical axis, a closed form for a pose block) handles.

use std::sync::Arc;

use armcal_geometry::Iso3;
use armcal_graph::{FrameId, Link, Run, Sample, UnknownId, Values};
use armcal_problem::{
    Block, BlockReach, Dataset, GraphError, Problem, SolveError, System, Unknown, Unsupported,
};

/// One block alone, its runs collapsed (see the module documentation).
#[derive(Debug, Clone)]
pub struct BlockProblem {
    /// The block's index in the full problem.
    pub block: usize,
    /// The block alone on the collapsed graph: unknown `i` is the composite of `runs[i]`,
    /// stored `links[i].0 → links[i].1`; no kinematic unknowns.
    pub problem: Problem,
    /// The block's rigid runs that cross unknowns, in the full system.
    pub runs: Vec<Run>,
    /// `(parent, child)` of each collapsed link.
    pub links: Vec<(FrameId, FrameId)>,
}

impl BlockProblem {
    /// Block `block` of `full` on its own, with its composites at `values`.
    pub fn new(full: &Problem, block: usize, values: &Values) -> Result<BlockProblem, SolveError> {
        let system = &full.system;
        let b = &full.constraints[block];
        let reach = BlockReach::of(system, b.as_ref())?;
        if !reach.declared {
            return Err(Unsupported {
                solver: "pairwise".into(),
                reason: format!(
                    "block `{}` ({}) does not declare its frames, so its paths through the frame graph are unknown",
                    b.name,
                    b.kind()
                ),
            }
            .into());
        }
        let (graph, links) = system.graph.collapse_runs(&reach.runs, values)?;
        let unknowns = reach
            .runs
            .iter()
            .zip(&links)
            .enumerate()
            .map(|(i, (run, &(parent, child)))| {
                // A run that is exactly one unknown link, walked its own way, keeps its name.
                let same = match run.steps.as_slice() {
                    [step] => match system.graph.edge(step.edge) {
                        (p, c, Link::Unknown(u)) if (p, c) == (parent, child) => {
                            system.unknowns.get(u.0).cloned()
                        }
                        _ => None,
                    },
                    _ => None,
                };
                let (parent_name, child_name) = (
                    system.graph.name(parent).to_string(),
                    system.graph.name(child).to_string(),
                );
                Unknown {
                    id: UnknownId(i),
                    frame: child,
                    parent,
                    name: same
                        .as_ref()
                        .map_or_else(|| format!("{parent_name}~{child_name}"), |u| u.name.clone()),
                    parent_name,
                    prior_sigma: None,
                }
            })
            .collect();
        let mut nominal = Values {
            unknowns: Vec::new(),
            chains: values.chains.clone(),
        };
        nominal.unknowns = links
            .iter()
            .map(|&(p, c)| system.graph.transform(p, c, values, &Sample::default()))
            .collect::<Result<_, GraphError>>()?;
        let problem = Problem {
            system: System {
                graph,
                robots: system.robots.clone(),
                unknowns,
                nominal,
                kinematic_unknowns: Vec::new(),
            },
            constraints: vec![Block {
                name: b.name.clone(),
                constraint: Arc::clone(&b.constraint),
            }],
        };
        Ok(BlockProblem {
            block,
            problem,
            runs: reach.runs,
            links,
        })
    }

    /// The block's rows of `data`, as the sub-problem's data (its only block, index 0).
    pub fn data(&self, data: &Dataset) -> Dataset {
        let mut own = data.of_block(self.block).into_owned();
        for row in &mut own.rows {
            row.block = 0;
        }
        own
    }

    /// The sub-problem's values for `full` values of the whole system: each collapsed link's
    /// composite.
    pub fn values(&self, full: &Problem, values: &Values) -> Result<Values, GraphError> {
        Ok(Values {
            unknowns: self
                .links
                .iter()
                .map(|&(p, c)| {
                    full.system
                        .graph
                        .transform(p, c, values, &Sample::default())
                })
                .collect::<Result<_, _>>()?,
            chains: values.chains.clone(),
        })
    }

    /// The composite of run `i` in sub-values: `parent_from_child` of its collapsed link.
    pub fn composite(&self, sub: &Values, i: usize) -> Iso3 {
        sub.unknowns[i]
    }
}
