//! The frame graph: frames are nodes, links are edges that store `parent_from_child`.
//!
//! A link is one of four kinds ([`Link`]): fixed and known, fixed and unknown (to be
//! calibrated), a robot's joint-driven chain (base → flange, evaluated per sample from the
//! logged joint angles), or measured per sample. Every frame has at most one parent, so the
//! transform between any two frames is the unique path through their common ancestor.
//!
//! ```
//! use armcal_graph::{FrameGraph, Link, Sample, Values};
//! use armcal_geometry::Iso3;
//!
//! let mut b = FrameGraph::builder();
//! b.frame("world").frame("camera").frame("target");
//! b.link("world", "camera", Link::Fixed(Iso3::translation(1.0, 0.0, 0.0)));
//! b.link("world", "target", Link::Unknown(armcal_graph::UnknownId(0)));
//! let graph = b.build().unwrap();
//!
//! let values = Values { unknowns: vec![Iso3::translation(0.0, 2.0, 0.0)], chains: vec![] };
//! let camera_from_target = graph
//!     .transform(graph.frame("camera").unwrap(), graph.frame("target").unwrap(), &values, &Sample::default())
//!     .unwrap();
//! assert!((camera_from_target.translation.vector - nalgebra::Vector3::new(-1.0, 2.0, 0.0)).norm() < 1e-15);
//! ```

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

use std::collections::BTreeMap;

use armcal_geometry::{Iso3, se3};
use armcal_kinematics::{Chain, KinematicsError};
use nalgebra::{Matrix6, Matrix6xX};
use petgraph::Direction;
use petgraph::stable_graph::{EdgeIndex, NodeIndex, StableDiGraph};
use petgraph::visit::{EdgeRef, IntoEdgeReferences};

/// Index of an unknown (calibrated) transform in [`Values::unknowns`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct UnknownId(pub usize);

/// Index of a robot (its kinematic chain) in [`Values::chains`] and [`Sample::joints`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct RobotId(pub usize);

/// Index of a per-sample measured transform in [`Sample::measured`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SeriesId(pub usize);

/// A frame in the graph.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct FrameId(NodeIndex);

/// What a graph edge `parent → child` holds: how to get `parent_from_child`.
#[derive(Debug, Clone, PartialEq)]
pub enum Link {
    /// Fixed and known.
    Fixed(Iso3),
    /// Fixed and unknown: its current value is `Values::unknowns[id]`.
    Unknown(UnknownId),
    /// A robot's joint-driven chain `base_from_flange`, from `Values::chains[robot]` and the
    /// sample's joint angles.
    Chain(RobotId),
    /// Measured per sample: `Sample::measured[series]`.
    Measured(SeriesId),
}

/// The state a graph is evaluated with: unknown transforms and robot kinematics.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Values {
    /// `parent_from_child` of each unknown link.
    pub unknowns: Vec<Iso3>,
    /// The kinematic chain of each robot.
    pub chains: Vec<Chain>,
}

/// One configuration of the system: what was logged at one stop.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Sample {
    /// Joint values per robot (rad, or m for prismatic joints).
    pub joints: Vec<Vec<f64>>,
    /// Measured transforms per series.
    pub measured: Vec<Iso3>,
}

/// Errors from building or evaluating a frame graph. Each names the frames involved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GraphError {
    /// A link or query names a frame that was never declared.
    #[error("unknown frame `{name}`; known frames: {}", known.join(", "))]
    UnknownFrame { name: String, known: Vec<String> },
    /// The same frame name was declared twice.
    #[error("frame `{0}` is declared twice")]
    DuplicateFrame(String),
    /// A frame is the child of two links.
    #[error(
        "frame `{child}` has two parents, `{first}` and `{second}`; a frame has at most one parent"
    )]
    TwoParents {
        child: String,
        first: String,
        second: String,
    },
    /// A link from a frame to itself, or a loop of parent links.
    #[error("frames {} form a loop of parent links", frames.join(" → "))]
    Cycle { frames: Vec<String> },
    /// Frames that are not connected to the rest of the graph.
    #[error("frames {} are not connected to frame `{root}` (every frame must be reachable through links)", frames.join(", "))]
    Disconnected { root: String, frames: Vec<String> },
    /// Two frames with no path between them.
    #[error("no path between frames `{from}` and `{to}`")]
    NoPath { from: String, to: String },
    /// A link refers to a robot, unknown or series the values or sample do not have.
    #[error("link `{parent}` → `{child}` needs {what}, which the values/sample do not provide")]
    MissingValue {
        parent: String,
        child: String,
        what: String,
    },
    /// Two runs to collapse share a link.
    #[error("the link `{parent}` → `{child}` lies on two of the runs to collapse")]
    SharedLink { parent: String, child: String },
    /// Kinematic evaluation failed (e.g. wrong number of joint values).
    #[error("robot chain `{parent}` → `{child}`: {source}")]
    Kinematics {
        parent: String,
        child: String,
        #[source]
        source: KinematicsError,
    },
}

/// A composed transform with its derivatives with respect to the values on its path.
///
/// With right perturbations (`docs/conventions.md`), a change `ε` of an unknown link
/// (`E ⊞ ε = E·Exp(ε)`) or `dκ` of a chain's kinematic parameters moves the composed
/// transform by `T·Exp(M·ε)` (resp. `T·Exp(M·dκ)`); the matrices `M` are stored here.
#[derive(Debug, Clone, PartialEq)]
pub struct PathJacobian {
    /// `from_from_to`.
    pub transform: Iso3,
    /// `∂T/∂ε` (6 × 6, body frame of `T`) per unknown on the path.
    pub unknowns: Vec<(UnknownId, Matrix6<f64>)>,
    /// `∂T/∂κ` (6 × parameters, body frame of `T`) per robot chain on the path, columns ordered
    /// as `Chain::parameters`.
    pub chains: Vec<(RobotId, Matrix6xX<f64>)>,
}

/// Declares frames and links; [`GraphBuilder::build`] validates them all at once.
#[derive(Debug, Default, Clone)]
pub struct GraphBuilder {
    frames: Vec<String>,
    links: Vec<(String, String, Link)>,
}

impl GraphBuilder {
    /// Declares a frame.
    pub fn frame(&mut self, name: impl Into<String>) -> &mut Self {
        self.frames.push(name.into());
        self
    }

    /// Declares a link `parent → child` storing `parent_from_child`.
    pub fn link(
        &mut self,
        parent: impl Into<String>,
        child: impl Into<String>,
        link: Link,
    ) -> &mut Self {
        self.links.push((parent.into(), child.into(), link));
        self
    }

    /// Validates and builds the graph: unknown or duplicate frame names, frames with two
    /// parents, loops and disconnected frames are errors.
    pub fn build(&self) -> Result<FrameGraph, GraphError> {
        let mut graph = StableDiGraph::new();
        let mut by_name = BTreeMap::new();
        for name in &self.frames {
            if by_name.contains_key(name) {
                return Err(GraphError::DuplicateFrame(name.clone()));
            }
            by_name.insert(name.clone(), graph.add_node(name.clone()));
        }
        let lookup = |name: &str| {
            by_name
                .get(name)
                .copied()
                .ok_or_else(|| GraphError::UnknownFrame {
                    name: name.to_string(),
                    known: self.frames.clone(),
                })
        };
        for (parent, child, link) in &self.links {
            let (p, c) = (lookup(parent)?, lookup(child)?);
            if p == c {
                return Err(GraphError::Cycle {
                    frames: vec![parent.clone(), child.clone()],
                });
            }
            if let Some(existing) = graph.edges_directed(c, Direction::Incoming).next() {
                return Err(GraphError::TwoParents {
                    child: child.clone(),
                    first: graph[existing.source()].clone(),
                    second: parent.clone(),
                });
            }
            graph.add_edge(p, c, link.clone());
        }
        let g = FrameGraph { graph, by_name };
        g.check_tree()?;
        Ok(g)
    }
}

/// A validated tree of frames.
#[derive(Debug, Clone)]
pub struct FrameGraph {
    graph: StableDiGraph<String, Link>,
    by_name: BTreeMap<String, NodeIndex>,
}

/// One step of a path: an edge walked forwards (parent → child) or backwards.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Step {
    /// The edge.
    pub edge: EdgeIndex,
    /// Whether the step goes from the edge's parent to its child.
    pub forward: bool,
}

/// The path `from → to`; composing its steps gives `from_from_to`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FramePath {
    /// The frame the path starts at.
    pub from: FrameId,
    /// The frame the path ends at.
    pub to: FrameId,
    /// The steps in order.
    pub steps: Vec<Step>,
}

/// A maximal stretch of a path that crosses no robot chain and no per-sample measured link:
/// the frames at its ends are rigidly connected, through fixed and unknown links only, so
/// their relative pose is the same at every stop.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Run {
    /// The frame the run starts at (in the path's direction).
    pub from: FrameId,
    /// The frame it ends at.
    pub to: FrameId,
    /// Its steps, in the path's order.
    pub steps: Vec<Step>,
    /// The unknown links it crosses, in order.
    pub unknowns: Vec<UnknownId>,
}

impl FrameGraph {
    /// A new builder.
    pub fn builder() -> GraphBuilder {
        GraphBuilder::default()
    }

    /// The frame with this name.
    pub fn frame(&self, name: &str) -> Result<FrameId, GraphError> {
        self.by_name
            .get(name)
            .map(|n| FrameId(*n))
            .ok_or_else(|| GraphError::UnknownFrame {
                name: name.to_string(),
                known: self.by_name.keys().cloned().collect(),
            })
    }

    /// The name of a frame.
    pub fn name(&self, frame: FrameId) -> &str {
        &self.graph[frame.0]
    }

    /// All frame names, sorted.
    pub fn frame_names(&self) -> impl Iterator<Item = &str> {
        self.by_name.keys().map(String::as_str)
    }

    /// The parent of a frame and the link to it, if the frame is not a root.
    pub fn parent(&self, frame: FrameId) -> Option<(FrameId, &Link)> {
        self.graph
            .edges_directed(frame.0, Direction::Incoming)
            .next()
            .map(|e| (FrameId(e.source()), e.weight()))
    }

    /// The link stored on an edge, with its parent and child frames.
    ///
    /// # Panics
    /// For an edge of another graph: edges come from this graph's [`FramePath`]s, and a
    /// `FrameGraph` never removes one.
    #[allow(
        clippy::expect_used,
        reason = "edge indices come from this graph, which never removes one"
    )]
    pub fn edge(&self, edge: EdgeIndex) -> (FrameId, FrameId, &Link) {
        let (p, c) = self
            .graph
            .edge_endpoints(edge)
            .expect("edges of a FrameGraph are never removed");
        (FrameId(p), FrameId(c), &self.graph[edge])
    }

    /// All links as `(parent, child, link)`.
    pub fn links(&self) -> impl Iterator<Item = (FrameId, FrameId, &Link)> {
        self.graph
            .edge_references()
            .map(|e| (FrameId(e.source()), FrameId(e.target()), e.weight()))
    }

    /// The link whose value is unknown `id`, as `(parent, child)`.
    pub fn unknown_link(&self, id: UnknownId) -> Option<(FrameId, FrameId)> {
        self.links()
            .find(|(_, _, l)| **l == Link::Unknown(id))
            .map(|(p, c, _)| (p, c))
    }

    /// The frame whose parent link is the chain of `robot`: its flange.
    pub fn chain_link(&self, robot: RobotId) -> Option<(FrameId, FrameId)> {
        self.links()
            .find(|(_, _, l)| **l == Link::Chain(robot))
            .map(|(p, c, _)| (p, c))
    }

    /// The ancestors of a frame, starting with the frame itself and ending at its root.
    pub fn ancestors(&self, frame: FrameId) -> Vec<FrameId> {
        let mut out = vec![frame];
        let mut current = frame;
        while let Some((p, _)) = self.parent(current) {
            out.push(p);
            current = p;
        }
        out
    }

    /// The path `from → to` through the frames' lowest common ancestor.
    pub fn path(&self, from: FrameId, to: FrameId) -> Result<FramePath, GraphError> {
        let up_from = self.ancestors(from);
        let up_to = self.ancestors(to);
        let common = up_from
            .iter()
            .position(|f| up_to.contains(f))
            .ok_or_else(|| GraphError::NoPath {
                from: self.name(from).to_string(),
                to: self.name(to).to_string(),
            })?;
        let lca = up_from[common];
        let mut steps = Vec::new();
        // Climb from `from` to the common ancestor: each edge walked child → parent.
        for f in &up_from[..common] {
            steps.push(Step {
                edge: self.parent_edge(*f),
                forward: false,
            });
        }
        // Descend from the common ancestor to `to`.
        // The common ancestor is on `to`'s chain by construction.
        let down = up_to.iter().position(|f| *f == lca).unwrap_or(up_to.len());
        for f in up_to[..down].iter().rev() {
            steps.push(Step {
                edge: self.parent_edge(*f),
                forward: true,
            });
        }
        Ok(FramePath { from, to, steps })
    }

    #[allow(
        clippy::expect_used,
        reason = "called only for frames below a common ancestor"
    )]
    fn parent_edge(&self, frame: FrameId) -> EdgeIndex {
        self.graph
            .edges_directed(frame.0, Direction::Incoming)
            .next()
            .expect("a frame below the common ancestor has a parent")
            .id()
    }

    /// `parent_from_child` of one edge, for given values and sample.
    pub fn evaluate_edge(
        &self,
        edge: EdgeIndex,
        values: &Values,
        sample: &Sample,
    ) -> Result<Iso3, GraphError> {
        let (p, c, link) = self.edge(edge);
        let missing = |what: String| GraphError::MissingValue {
            parent: self.name(p).to_string(),
            child: self.name(c).to_string(),
            what,
        };
        match link {
            Link::Fixed(t) => Ok(*t),
            Link::Unknown(id) => values
                .unknowns
                .get(id.0)
                .copied()
                .ok_or_else(|| missing(format!("unknown #{}", id.0))),
            Link::Measured(s) => sample
                .measured
                .get(s.0)
                .copied()
                .ok_or_else(|| missing(format!("measured series #{}", s.0))),
            Link::Chain(r) => {
                let chain = values
                    .chains
                    .get(r.0)
                    .ok_or_else(|| missing(format!("the chain of robot #{}", r.0)))?;
                let q = sample
                    .joints
                    .get(r.0)
                    .ok_or_else(|| missing(format!("joint values of robot #{}", r.0)))?;
                chain.forward(q).map_err(|source| GraphError::Kinematics {
                    parent: self.name(p).to_string(),
                    child: self.name(c).to_string(),
                    source,
                })
            }
        }
    }

    /// Composes a path into `from_from_to`.
    pub fn compose(
        &self,
        path: &FramePath,
        values: &Values,
        sample: &Sample,
    ) -> Result<Iso3, GraphError> {
        path.steps.iter().try_fold(Iso3::identity(), |acc, step| {
            let t = self.evaluate_edge(step.edge, values, sample)?;
            Ok(if step.forward {
                acc * t
            } else {
                acc * t.inverse()
            })
        })
    }

    /// `from_from_to` for one sample.
    pub fn transform(
        &self,
        from: FrameId,
        to: FrameId,
        values: &Values,
        sample: &Sample,
    ) -> Result<Iso3, GraphError> {
        self.compose(&self.path(from, to)?, values, sample)
    }

    /// The rigid runs of a path ([`Run`]), in path order; a path without chains or measured
    /// links is one run. Runs may be empty of unknowns.
    ///
    /// ```
    /// use armcal_graph::{FrameGraph, Link, RobotId, UnknownId};
    /// let mut b = FrameGraph::builder();
    /// b.frame("p").frame("a").frame("a.flange").frame("camera");
    /// b.link("p", "a", Link::Unknown(UnknownId(0)))
    ///     .link("a", "a.flange", Link::Chain(RobotId(0)))
    ///     .link("a.flange", "camera", Link::Unknown(UnknownId(1)));
    /// let g = b.build().unwrap();
    /// let path = g.path(g.frame("camera").unwrap(), g.frame("p").unwrap()).unwrap();
    /// let runs = g.runs(&path);
    /// assert_eq!(runs.len(), 2);
    /// assert_eq!((runs[0].from, runs[0].to), (g.frame("camera").unwrap(), g.frame("a.flange").unwrap()));
    /// assert_eq!(runs[1].unknowns, vec![UnknownId(0)]);
    /// ```
    pub fn runs(&self, path: &FramePath) -> Vec<Run> {
        let mut out = Vec::new();
        let mut at = path.from;
        let mut current: Option<Run> = None;
        for step in &path.steps {
            let (parent, child, link) = self.edge(step.edge);
            let next = if step.forward { child } else { parent };
            match link {
                Link::Chain(_) | Link::Measured(_) => {
                    out.extend(current.take());
                }
                Link::Fixed(_) | Link::Unknown(_) => {
                    let run = current.get_or_insert_with(|| Run {
                        from: at,
                        to: at,
                        steps: Vec::new(),
                        unknowns: Vec::new(),
                    });
                    run.steps.push(*step);
                    run.to = next;
                    if let Link::Unknown(id) = link {
                        run.unknowns.push(*id);
                    }
                }
            }
            at = next;
        }
        out.extend(current);
        out
    }

    /// A copy of the graph in which each run of `runs` is one link, `Link::Unknown(UnknownId(i))`
    /// for `runs[i]`, and every other unknown link is fixed at its value in `values`: the
    /// graph of one constraint block seen on its own, whose unknowns are the composites the
    /// block determines. Frames keep their ids; frames that only the runs connected may end
    /// up disconnected (path queries between the block's frames still work).
    ///
    /// Each collapsed link is oriented `from → to` unless the run only climbs (walks every
    /// edge child → parent), then `to → from`, so that every frame keeps at most one parent.
    /// Returns the graph and, per run, `(parent, child)` of its link. Runs must not share an
    /// edge.
    ///
    /// ```
    /// use armcal_geometry::Iso3;
    /// use armcal_graph::{FrameGraph, Link, RobotId, Sample, UnknownId, Values};
    /// let mut b = FrameGraph::builder();
    /// b.frame("r0").frame("r1").frame("r2").frame("r2.flange");
    /// b.link("r0", "r1", Link::Unknown(UnknownId(0)))
    ///     .link("r0", "r2", Link::Unknown(UnknownId(1)))
    ///     .link("r2", "r2.flange", Link::Chain(RobotId(0)));
    /// let g = b.build().unwrap();
    /// let (r1, r2) = (g.frame("r1").unwrap(), g.frame("r2").unwrap());
    /// let runs = g.runs(&g.path(r1, r2).unwrap());
    /// let values = Values {
    ///     unknowns: vec![Iso3::translation(1.0, 0.0, 0.0), Iso3::translation(0.0, 2.0, 0.0)],
    ///     chains: vec![],
    /// };
    /// let (one, links) = g.collapse_runs(&runs, &values).unwrap();
    /// assert_eq!(links, vec![(r1, r2)]);
    /// // The collapsed link's value is the composite r1_from_r2 = (r0_from_r1)⁻¹·r0_from_r2.
    /// let composite = Values { unknowns: vec![Iso3::translation(-1.0, 2.0, 0.0)], chains: vec![] };
    /// let t = one.transform(r1, r2, &composite, &Sample::default()).unwrap();
    /// assert_eq!(t, g.transform(r1, r2, &values, &Sample::default()).unwrap());
    /// ```
    pub fn collapse_runs(
        &self,
        runs: &[Run],
        values: &Values,
    ) -> Result<(FrameGraph, Vec<(FrameId, FrameId)>), GraphError> {
        let mut graph = self.graph.clone();
        let mut removed: Vec<EdgeIndex> = Vec::new();
        for run in runs {
            for step in &run.steps {
                if removed.contains(&step.edge) {
                    let (p, c, _) = self.edge(step.edge);
                    return Err(GraphError::SharedLink {
                        parent: self.name(p).to_string(),
                        child: self.name(c).to_string(),
                    });
                }
                removed.push(step.edge);
            }
        }
        // Unknown links outside the runs are known here: fix them at their values.
        let fixed: Vec<(EdgeIndex, Iso3)> = self
            .graph
            .edge_references()
            .filter(|e| !removed.contains(&e.id()))
            .filter_map(|e| {
                match e.weight() {
                    Link::Unknown(_) => {
                        Some(self.evaluate_edge(e.id(), values, &Sample::default()))
                    }
                    _ => None,
                }
                .map(|t| t.map(|t| (e.id(), t)))
            })
            .collect::<Result<_, _>>()?;
        for (edge, t) in fixed {
            graph[edge] = Link::Fixed(t);
        }
        for edge in &removed {
            graph.remove_edge(*edge);
        }
        let mut links = Vec::with_capacity(runs.len());
        for (i, run) in runs.iter().enumerate() {
            let climbs = run.steps.iter().all(|s| !s.forward);
            let (parent, child) = if climbs {
                (run.to, run.from)
            } else {
                (run.from, run.to)
            };
            graph.add_edge(parent.0, child.0, Link::Unknown(UnknownId(i)));
            links.push((parent, child));
        }
        Ok((
            FrameGraph {
                graph,
                by_name: self.by_name.clone(),
            },
            links,
        ))
    }

    /// The unknowns on the path `from → to`, in path order.
    pub fn unknowns_on_path(
        &self,
        from: FrameId,
        to: FrameId,
    ) -> Result<Vec<UnknownId>, GraphError> {
        Ok(self
            .path(from, to)?
            .steps
            .iter()
            .filter_map(|s| match self.edge(s.edge).2 {
                Link::Unknown(id) => Some(*id),
                _ => None,
            })
            .collect())
    }

    /// The value of the single unknown on the path `from → to` that makes the composed
    /// transform equal `from_from_to`, every other link evaluated at `values` and `sample`:
    /// how a closed-form solver that estimates a composite (a hand-eye `X`, a robot-world `Y`)
    /// stores it on the link the scenario declares unknown.
    ///
    /// `Ok(None)` if the path holds no unknown or more than one (the composite does not fix
    /// any single link; see [`FrameGraph::unknowns_on_path`]).
    pub fn solve_unknown(
        &self,
        from: FrameId,
        to: FrameId,
        values: &Values,
        sample: &Sample,
        from_from_to: &Iso3,
    ) -> Result<Option<(UnknownId, Iso3)>, GraphError> {
        let path = self.path(from, to)?;
        let mut unknown = None;
        for (i, s) in path.steps.iter().enumerate() {
            if let Link::Unknown(id) = self.edge(s.edge).2 {
                if unknown.is_some() {
                    return Ok(None);
                }
                unknown = Some((i, *id, s.forward));
            }
        }
        let Some((k, id, forward)) = unknown else {
            return Ok(None);
        };
        let factor = |s: &Step| -> Result<Iso3, GraphError> {
            let t = self.evaluate_edge(s.edge, values, sample)?;
            Ok(if s.forward { t } else { t.inverse() })
        };
        // from_from_to = P·F·S with F the unknown's step: F = P⁻¹·T·S⁻¹.
        let mut prefix = Iso3::identity();
        for s in &path.steps[..k] {
            prefix *= factor(s)?;
        }
        let mut suffix = Iso3::identity();
        for s in &path.steps[k + 1..] {
            suffix *= factor(s)?;
        }
        let f = prefix.inverse() * from_from_to * suffix.inverse();
        Ok(Some((id, if forward { f } else { f.inverse() })))
    }

    /// `from_from_to` with its derivatives with respect to every unknown and every robot
    /// chain's kinematic parameters on the path (see [`PathJacobian`]).
    ///
    /// For `T = F₁·…·F_k`, a step `F_i = E` perturbed as `E·Exp(ε)` gives
    /// `∂T = Ad(B_i⁻¹)·ε` with `B_i = F_{i+1}·…·F_k`; a backward step `F_i = E⁻¹` gives
    /// `∂T = −Ad((F_i·B_i)⁻¹)·ε`.
    /// With `with_chains` false, the (costlier) kinematic derivatives are skipped and
    /// `chains` is empty.
    pub fn transform_jacobian(
        &self,
        from: FrameId,
        to: FrameId,
        values: &Values,
        sample: &Sample,
        with_chains: bool,
    ) -> Result<PathJacobian, GraphError> {
        let path = self.path(from, to)?;
        let factors: Vec<Iso3> = path
            .steps
            .iter()
            .map(|s| {
                let t = self.evaluate_edge(s.edge, values, sample)?;
                Ok(if s.forward { t } else { t.inverse() })
            })
            .collect::<Result<_, GraphError>>()?;
        let mut out = PathJacobian {
            transform: factors.iter().fold(Iso3::identity(), |a, f| a * f),
            unknowns: Vec::new(),
            chains: Vec::new(),
        };
        // Walk backwards so that the suffix product B_i is at hand.
        let mut suffix = Iso3::identity();
        for (step, factor) in path.steps.iter().zip(&factors).rev() {
            let d_step = if step.forward {
                se3::adjoint(&suffix.inverse())
            } else {
                -se3::adjoint(&(factor * suffix).inverse())
            };
            match self.edge(step.edge).2 {
                Link::Unknown(id) => out.unknowns.push((*id, d_step)),
                Link::Chain(r) if with_chains => {
                    let chain = &values.chains[r.0];
                    let q = &sample.joints[r.0];
                    out.chains.push((*r, d_step * chain.parameter_jacobian(q)));
                }
                Link::Chain(_) | Link::Fixed(_) | Link::Measured(_) => {}
            }
            suffix = factor * suffix;
        }
        Ok(out)
    }

    fn check_tree(&self) -> Result<(), GraphError> {
        if petgraph::algo::is_cyclic_directed(&self.graph) {
            for start in self.graph.node_indices() {
                let mut seen: Vec<NodeIndex> = Vec::new();
                let mut current = start;
                loop {
                    if let Some(pos) = seen.iter().position(|n| *n == current) {
                        let mut frames: Vec<String> =
                            seen[pos..].iter().map(|n| self.graph[*n].clone()).collect();
                        frames.reverse();
                        frames.push(frames[0].clone());
                        return Err(GraphError::Cycle { frames });
                    }
                    seen.push(current);
                    match self.parent(FrameId(current)) {
                        Some((p, _)) => current = p.0,
                        None => break,
                    }
                }
            }
        }
        // A forest: each root spans one tree. The largest tree is the system; the rest are
        // frames the user forgot to link.
        let mut trees: Vec<(NodeIndex, Vec<NodeIndex>)> = self
            .graph
            .node_indices()
            .filter(|n| self.parent(FrameId(*n)).is_none())
            .map(|root| {
                let mut dfs = petgraph::visit::Dfs::new(&self.graph, root);
                (root, std::iter::from_fn(|| dfs.next(&self.graph)).collect())
            })
            .collect();
        if trees.len() <= 1 {
            return Ok(());
        }
        trees.sort_by_key(|(root, members)| {
            (std::cmp::Reverse(members.len()), self.graph[*root].clone())
        });
        let mut frames: Vec<String> = trees[1..]
            .iter()
            .flat_map(|(_, m)| m.iter().map(|n| self.graph[*n].clone()))
            .collect();
        frames.sort();
        Err(GraphError::Disconnected {
            root: self.graph[trees[0].0].clone(),
            frames,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn sample_graph() -> FrameGraph {
        let mut b = FrameGraph::builder();
        b.frame("p.base")
            .frame("a.base")
            .frame("a.flange")
            .frame("camera")
            .frame("p.flange")
            .frame("target");
        b.link("p.base", "a.base", Link::Unknown(UnknownId(0)))
            .link(
                "a.base",
                "a.flange",
                Link::Fixed(Iso3::translation(0.0, 0.0, 1.0)),
            )
            .link("a.flange", "camera", Link::Unknown(UnknownId(1)))
            .link("p.base", "p.flange", Link::Measured(SeriesId(0)))
            .link(
                "p.flange",
                "target",
                Link::Fixed(Iso3::translation(0.0, 0.0, 0.05)),
            );
        b.build().unwrap()
    }

    #[test]
    fn transform_composes_through_the_common_ancestor() {
        let g = sample_graph();
        let rot = nalgebra::UnitQuaternion::from_scaled_axis(Vector3::new(
            0.0,
            0.0,
            std::f64::consts::PI,
        ));
        let values = Values {
            unknowns: vec![
                Iso3::from_parts(Vector3::new(1.2, 0.0, 0.0).into(), rot),
                Iso3::translation(0.1, 0.0, 0.0),
            ],
            chains: vec![],
        };
        let sample = Sample {
            joints: vec![],
            measured: vec![Iso3::translation(0.5, 0.0, 0.3)],
        };
        let (cam, tgt) = (g.frame("camera").unwrap(), g.frame("target").unwrap());
        let camera_from_target = g.transform(cam, tgt, &values, &sample).unwrap();
        let expected = (values.unknowns[0] * Iso3::translation(0.0, 0.0, 1.0) * values.unknowns[1])
            .inverse()
            * sample.measured[0]
            * Iso3::translation(0.0, 0.0, 0.05);
        assert!((camera_from_target.to_homogeneous() - expected.to_homogeneous()).norm() < 1e-12);
        let back = g.transform(tgt, cam, &values, &sample).unwrap();
        assert!((back * camera_from_target).translation.vector.norm() < 1e-12);
        assert_eq!(
            g.transform(cam, cam, &values, &sample).unwrap(),
            Iso3::identity()
        );
    }

    #[test]
    fn solve_unknown_inverts_the_composition() {
        let g = sample_graph();
        let values = Values {
            unknowns: vec![
                se3::exp(&nalgebra::Vector6::new(0.1, 0.2, -0.3, 1.0, 0.5, 0.0)),
                se3::exp(&nalgebra::Vector6::new(-0.4, 0.1, 0.2, 0.05, 0.0, 0.1)),
            ],
            chains: vec![],
        };
        let sample = Sample {
            joints: vec![],
            measured: vec![se3::exp(&nalgebra::Vector6::new(
                0.3, 0.0, 0.1, 0.5, 0.0, 0.3,
            ))],
        };
        let (cam, tgt, abase, pbase) = (
            g.frame("camera").unwrap(),
            g.frame("target").unwrap(),
            g.frame("a.base").unwrap(),
            g.frame("p.base").unwrap(),
        );
        // Backward step (a.base → p.base crosses p.base → a.base against its direction).
        let wanted = g.transform(abase, tgt, &values, &sample).unwrap();
        let mut start = values.clone();
        start.unknowns[0] = Iso3::identity();
        let (id, value) = g
            .solve_unknown(abase, tgt, &start, &sample, &wanted)
            .unwrap()
            .unwrap();
        assert_eq!(id, UnknownId(0));
        assert!((value.to_homogeneous() - values.unknowns[0].to_homogeneous()).norm() < 1e-12);
        // Two unknowns on the path: no single link is fixed by the composite.
        assert_eq!(g.unknowns_on_path(cam, pbase).unwrap().len(), 2);
        assert!(
            g.solve_unknown(cam, pbase, &start, &sample, &wanted)
                .unwrap()
                .is_none()
        );
        // Forward step.
        let wanted = g.transform(abase, cam, &values, &sample).unwrap();
        let (id, value) = g
            .solve_unknown(abase, cam, &start, &sample, &wanted)
            .unwrap()
            .unwrap();
        assert_eq!(id, UnknownId(1));
        assert!((value.to_homogeneous() - values.unknowns[1].to_homogeneous()).norm() < 1e-12);
    }

    #[test]
    fn validation_names_the_frames() {
        let mut b = FrameGraph::builder();
        b.frame("a")
            .frame("b")
            .link("a", "c", Link::Fixed(Iso3::identity()));
        assert!(matches!(b.build(), Err(GraphError::UnknownFrame { name, .. }) if name == "c"));

        let mut b = FrameGraph::builder();
        b.frame("a").frame("a");
        assert_eq!(
            b.build().unwrap_err(),
            GraphError::DuplicateFrame("a".into())
        );

        let mut b = FrameGraph::builder();
        b.frame("a").frame("b").frame("c");
        b.link("a", "c", Link::Fixed(Iso3::identity())).link(
            "b",
            "c",
            Link::Fixed(Iso3::identity()),
        );
        let err = b.build().unwrap_err();
        assert_eq!(
            err,
            GraphError::TwoParents {
                child: "c".into(),
                first: "a".into(),
                second: "b".into()
            }
        );
        assert!(err.to_string().contains("two parents"));

        let mut b = FrameGraph::builder();
        b.frame("a").frame("b").frame("c").frame("d").frame("e");
        b.link("a", "b", Link::Fixed(Iso3::identity())).link(
            "a",
            "c",
            Link::Fixed(Iso3::identity()),
        );
        b.link("d", "e", Link::Fixed(Iso3::identity()));
        assert_eq!(
            b.build().unwrap_err(),
            GraphError::Disconnected {
                root: "a".into(),
                frames: vec!["d".into(), "e".into()]
            }
        );

        let mut b = FrameGraph::builder();
        b.frame("root").frame("x").frame("y");
        b.link("x", "y", Link::Fixed(Iso3::identity())).link(
            "y",
            "x",
            Link::Fixed(Iso3::identity()),
        );
        assert!(matches!(b.build(), Err(GraphError::Cycle { .. })));
    }

    #[test]
    fn missing_values_are_errors_not_panics() {
        let g = sample_graph();
        let err = g
            .transform(
                g.frame("camera").unwrap(),
                g.frame("target").unwrap(),
                &Values::default(),
                &Sample::default(),
            )
            .unwrap_err();
        assert!(matches!(err, GraphError::MissingValue { .. }), "{err}");
    }

    #[test]
    fn transform_jacobian_matches_finite_differences() {
        use armcal_kinematics::testing::reinovo_table1;
        let mut b = FrameGraph::builder();
        b.frame("p")
            .frame("a")
            .frame("a.flange")
            .frame("camera")
            .frame("point");
        b.link("p", "a", Link::Unknown(UnknownId(0)))
            .link("a", "a.flange", Link::Chain(RobotId(0)))
            .link("a.flange", "camera", Link::Unknown(UnknownId(1)))
            .link("p", "point", Link::Unknown(UnknownId(2)));
        let g = b.build().unwrap();
        let t = |xi: [f64; 6]| se3::exp(&nalgebra::Vector6::from_row_slice(&xi));
        let values = Values {
            unknowns: vec![
                t([0.1, -0.2, 3.0, 1.2, 0.1, 0.0]),
                t([0.3, 0.1, -0.2, -0.06, 0.06, 0.03]),
                t([1.0, 2.0, 0.5, 0.4, 0.2, 0.1]),
            ],
            chains: vec![reinovo_table1()],
        };
        let sample = Sample {
            joints: vec![vec![0.3, -0.5, 0.8, 0.1, 1.0, -0.4]],
            measured: vec![],
        };
        let (cam, pt) = (g.frame("camera").unwrap(), g.frame("point").unwrap());
        let jac = g
            .transform_jacobian(cam, pt, &values, &sample, true)
            .unwrap();
        let base = g.transform(cam, pt, &values, &sample).unwrap();
        assert!((jac.transform.to_homogeneous() - base.to_homogeneous()).norm() < 1e-12);
        let h = 1e-6;
        let body =
            |v: &Values| se3::log(&(base.inverse() * g.transform(cam, pt, v, &sample).unwrap()));
        assert_eq!(jac.unknowns.len(), 3);
        for (id, m) in &jac.unknowns {
            for k in 0..6 {
                let mut e = nalgebra::Vector6::zeros();
                e[k] = h;
                let (mut plus, mut minus) = (values.clone(), values.clone());
                plus.unknowns[id.0] = se3::plus(&values.unknowns[id.0], &e);
                minus.unknowns[id.0] = se3::plus(&values.unknowns[id.0], &(-e));
                let fd = (body(&plus) - body(&minus)) / (2.0 * h);
                let err = (fd - m.column(k)).norm();
                assert!(
                    err < 1e-6 * (1.0 + fd.norm()),
                    "unknown {id:?} column {k}: {err:e}"
                );
            }
        }
        let (robot, m) = &jac.chains[0];
        let kappa = values.chains[robot.0].parameter_values();
        for k in 0..kappa.len() {
            let (mut plus, mut minus) = (values.clone(), values.clone());
            let mut kp = kappa.clone();
            kp[k] += h;
            plus.chains[0].set_parameter_values(&kp).unwrap();
            kp[k] -= 2.0 * h;
            minus.chains[0].set_parameter_values(&kp).unwrap();
            let fd = (body(&plus) - body(&minus)) / (2.0 * h);
            let err = (fd - m.column(k)).norm();
            assert!(
                err < 1e-6 * (1.0 + fd.norm()),
                "kinematic parameter {k}: {err:e}"
            );
        }
    }
}
