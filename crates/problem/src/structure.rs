//! What each constraint block reaches in the frame graph, and what all the blocks together
//! can determine — known before any data is read.
//!
//! A block relates its frames ([`Constraint::frames`]) through the paths between them. A path
//! alternates robot chains (which move from stop to stop) and rigid runs
//! ([`armcal_graph::Run`]: fixed and unknown links). Over many stops a block determines the
//! composite of each rigid run it crosses, not each unknown link of the run on its own: a
//! run `r1.base ← r0.base → r2.base` fixes `r1.base⁻¹·r2.base` only. So an unknown is
//! determined when the runs of all blocks together pin it down: in the linear model where an
//! unknown is a variable and a run measures the signed sum of the unknowns it crosses, when
//! its unit vector lies in the row space of the runs. The unknowns that are not are the
//! **gauge**: a combination that moves no run's composite. [`Coverage::gauges`] names each
//! such combination and the unknowns held at their initial values to remove it.
//!
//! The directions a block can never see within a run it does determine (a camera's roll
//! about its optical axis) are the constraint's own business ([`Constraint::unobservable`]);
//! numerical degeneracies of the data are found by the solvers.

use std::collections::BTreeSet;

use armcal_graph::{FrameId, GraphError, Link, RobotId, Run, UnknownId};

use crate::{Constraint, Problem, System};

/// What one block reaches.
#[derive(Debug, Clone, PartialEq)]
pub struct BlockReach {
    /// Whether the constraint declares its frames. A block that does not is taken to reach
    /// every robot and every unknown (nothing can be said about it).
    pub declared: bool,
    /// The robots whose chains lie on its paths, in id order.
    pub robots: Vec<RobotId>,
    /// The unknowns on its paths, in id order.
    pub unknowns: Vec<UnknownId>,
    /// The rigid runs of its paths that cross at least one unknown, each once.
    pub runs: Vec<Run>,
}

impl BlockReach {
    /// What `constraint` reaches in `system`: the paths from its first frame to each other one.
    pub fn of(system: &System, constraint: &dyn Constraint) -> Result<BlockReach, GraphError> {
        let frames = constraint.frames();
        let Some(((_, first), rest)) = frames.split_first() else {
            return Ok(BlockReach {
                declared: false,
                robots: system.robots.iter().map(|r| r.id).collect(),
                unknowns: system.unknowns.iter().map(|u| u.id).collect(),
                runs: Vec::new(),
            });
        };
        let graph = &system.graph;
        let (mut robots, mut unknowns) = (BTreeSet::new(), BTreeSet::new());
        let mut runs: Vec<Run> = Vec::new();
        for (_, to) in rest {
            let path = graph.path(*first, *to)?;
            for step in &path.steps {
                match graph.edge(step.edge).2 {
                    Link::Chain(r) => {
                        robots.insert(*r);
                    }
                    Link::Unknown(u) => {
                        unknowns.insert(*u);
                    }
                    Link::Fixed(_) | Link::Measured(_) => {}
                }
            }
            for run in graph.runs(&path) {
                if !run.unknowns.is_empty() && !runs.iter().any(|r| r.steps == run.steps) {
                    runs.push(run);
                }
            }
        }
        Ok(BlockReach {
            declared: true,
            robots: robots.into_iter().collect(),
            unknowns: unknowns.into_iter().collect(),
            runs,
        })
    }
}

/// Unknowns that the blocks determine only in combination.
#[derive(Debug, Clone, PartialEq)]
pub struct Gauge {
    /// The unknown held at its initial value to fix the combination.
    pub held: UnknownId,
    /// The unknowns it moves with: moving `held` and these together (each by the motion that
    /// keeps every run's composite) changes no residual.
    pub with: Vec<UnknownId>,
    /// The composites that are determined instead: `(from, to)` of each run crossing `held`.
    pub determined: Vec<(FrameId, FrameId)>,
}

/// What all the blocks of a problem reach and determine.
#[derive(Debug, Clone, PartialEq)]
pub struct Coverage {
    /// Per block, in order.
    pub blocks: Vec<BlockReach>,
    /// The gauge freedoms, one per held unknown, in unknown order.
    pub gauges: Vec<Gauge>,
    /// Unknowns on no block's path (none are reported when any block does not declare its
    /// frames).
    pub untouched: Vec<UnknownId>,
    /// Robots on no block's path (likewise).
    pub unreached: Vec<RobotId>,
}

/// A system part that no block can determine.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CoverageError {
    /// An unknown transform on no block's path.
    #[error(
        "unknown transform `{frame}` ({parent} → {frame}) lies on no constraint block's path, so no data can determine it \
         (frames around it: {}); give it a known pose (drop `unknown = true`) or add a block whose path crosses it",
        around.join(", ")
    )]
    UntouchedUnknown {
        /// Its child frame.
        frame: String,
        /// Its parent frame.
        parent: String,
        /// The frames linked to either end.
        around: Vec<String>,
    },
    /// A robot whose chain is on no block's path.
    #[error(
        "robot `{robot}` ({base} → {flange}) is reached by no constraint block: no block's frames are related through its chain \
         (frames on it: {}); add a block that uses a frame it carries, or remove the robot",
        around.join(", ")
    )]
    UnreachedRobot {
        /// The robot.
        robot: String,
        /// Its base frame.
        base: String,
        /// Its flange frame.
        flange: String,
        /// The frames carried by its flange and linked to its base.
        around: Vec<String>,
    },
    /// A block's frames are not connected.
    #[error(transparent)]
    Graph(#[from] GraphError),
}

impl Coverage {
    /// Analyses a problem. With no blocks, or with a block that does not declare its frames,
    /// nothing is reported as untouched or unreached and no gauge is found.
    pub fn of(problem: &Problem) -> Result<Coverage, GraphError> {
        let system = &problem.system;
        let blocks = problem
            .constraints
            .iter()
            .map(|b| BlockReach::of(system, b.as_ref()))
            .collect::<Result<Vec<_>, _>>()?;
        let judged = !blocks.is_empty() && blocks.iter().all(|b| b.declared);
        if !judged {
            return Ok(Coverage {
                blocks,
                gauges: Vec::new(),
                untouched: Vec::new(),
                unreached: Vec::new(),
            });
        }
        let touched: BTreeSet<UnknownId> = blocks
            .iter()
            .flat_map(|b| b.unknowns.iter().copied())
            .collect();
        let reached: BTreeSet<RobotId> = blocks
            .iter()
            .flat_map(|b| b.robots.iter().copied())
            .collect();
        Ok(Coverage {
            gauges: gauges(system, &blocks),
            untouched: system
                .unknowns
                .iter()
                .map(|u| u.id)
                .filter(|u| !touched.contains(u))
                .collect(),
            unreached: system
                .robots
                .iter()
                .map(|r| r.id)
                .filter(|r| !reached.contains(r))
                .collect(),
            blocks,
        })
    }

    /// The first unknown no block touches, or robot no block reaches, as an error naming it
    /// and the frames around it: what a scenario may not declare.
    pub fn check(&self, system: &System) -> Result<(), CoverageError> {
        if let Some(u) = self.untouched.first().map(|u| &system.unknowns[u.0]) {
            return Err(CoverageError::UntouchedUnknown {
                frame: u.name.clone(),
                parent: u.parent_name.clone(),
                around: around(system, &[u.parent, u.frame]),
            });
        }
        if let Some(r) = self.unreached.first().map(|r| &system.robots[r.0]) {
            return Err(CoverageError::UnreachedRobot {
                robot: r.name.clone(),
                base: system.graph.name(r.base).to_string(),
                flange: system.graph.name(r.flange).to_string(),
                around: around(system, &[r.base, r.flange]),
            });
        }
        Ok(())
    }

    /// The unknowns held to fix the gauge.
    pub fn held(&self) -> Vec<UnknownId> {
        self.gauges.iter().map(|g| g.held).collect()
    }
}

/// The frames linked to any of `frames`, excluding them, sorted.
fn around(system: &System, frames: &[FrameId]) -> Vec<String> {
    let graph = &system.graph;
    let mut out = BTreeSet::new();
    for (p, c, _) in graph.links() {
        if frames.contains(&p) && !frames.contains(&c) {
            out.insert(graph.name(c).to_string());
        }
        if frames.contains(&c) && !frames.contains(&p) {
            out.insert(graph.name(p).to_string());
        }
    }
    out.into_iter().collect()
}

/// The gauge freedoms of the runs: the unknowns (visited last to first, so that the earlier
/// declared one is held) whose run-incidence column depends on the columns kept so far.
fn gauges(system: &System, blocks: &[BlockReach]) -> Vec<Gauge> {
    let runs: Vec<&Run> = blocks.iter().flat_map(|b| b.runs.iter()).collect();
    let graph = &system.graph;
    // The signed incidence of each unknown in each run: +1 walked parent → child, −1 back.
    let column = |u: UnknownId| -> Vec<f64> {
        runs.iter()
            .map(|run| {
                run.steps
                    .iter()
                    .find(|s| *graph.edge(s.edge).2 == Link::Unknown(u))
                    .map_or(0.0, |s| if s.forward { 1.0 } else { -1.0 })
            })
            .collect()
    };
    // Modified Gram–Schmidt over the kept columns, with R to express a dependent column.
    let mut q: Vec<Vec<f64>> = Vec::new();
    let mut kept: Vec<UnknownId> = Vec::new();
    let mut r: Vec<Vec<f64>> = Vec::new(); // r[k] = coefficients of kept column k on q[..=k]
    let mut dependent: Vec<(UnknownId, Vec<f64>)> = Vec::new();
    for u in system.unknowns.iter().rev().map(|u| u.id) {
        let a = column(u);
        let mut v = a.clone();
        let mut coeffs = Vec::with_capacity(q.len());
        for qk in &q {
            let c: f64 = qk.iter().zip(&v).map(|(x, y)| x * y).sum();
            for (vi, qi) in v.iter_mut().zip(qk) {
                *vi -= c * qi;
            }
            coeffs.push(c);
        }
        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        // Entries are 0 and ±1: a dependent column leaves rounding, an independent one ≥ 1/√runs.
        if norm > 1e-9 {
            q.push(v.iter().map(|x| x / norm).collect());
            coeffs.push(norm);
            r.push(coeffs);
            kept.push(u);
        } else {
            dependent.push((u, coeffs));
        }
    }
    let mut out: Vec<Gauge> = dependent
        .into_iter()
        .map(|(held, coeffs)| {
            // a = Σ_k c_k q_k = Σ_j x_j kept_j with R·x = c (R upper triangular by columns).
            let n = kept.len();
            let mut x = vec![0.0; n];
            for j in (0..n).rev() {
                let mut s = coeffs.get(j).copied().unwrap_or(0.0);
                for (k, xk) in x.iter().enumerate().skip(j + 1) {
                    s -= r[k][j] * xk;
                }
                x[j] = s / r[j][j];
            }
            let mut with: Vec<UnknownId> = kept
                .iter()
                .zip(&x)
                .filter(|(_, c)| c.abs() > 1e-9)
                .map(|(u, _)| *u)
                .collect();
            with.sort();
            let determined = runs
                .iter()
                .filter(|run| run.unknowns.contains(&held))
                .map(|run| (run.from, run.to))
                .collect();
            Gauge {
                held,
                with,
                determined,
            }
        })
        .collect();
    out.sort_by_key(|g| g.held);
    out
}
