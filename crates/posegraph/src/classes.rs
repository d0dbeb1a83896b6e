//! The pose graph over a frame graph: frames contracted into rigid classes, related by the
//! blocks' composites.
//!
//! Frames joined by fixed links (and by unknown links held for the gauge) move together: they
//! form one class, represented by its top-most frame, each member at a known offset
//! `rep_from_frame`. A class whose representative starts a rigid component (no parent, or a
//! robot chain above it) is a root: its pose is the identity. Every other class hangs from
//! its parent class by one free unknown link, so the classes' poses `root_from_rep` and the
//! free unknowns determine each other. Each block's composite of a run `(parent → child)`
//! relates the classes of the run's ends: an edge of the pose graph.

use std::collections::{BTreeMap, BTreeSet, VecDeque};

use armcal_geometry::Iso3;
use armcal_graph::{FrameId, Link, UnknownId, Values};
use armcal_problem::System;
use nalgebra::Matrix3;

use crate::BlockEstimate;

/// Frames contracted into rigid classes.
#[derive(Debug, Clone)]
pub struct Classes {
    /// Each frame's class and its offset `rep_from_frame`.
    of: BTreeMap<FrameId, (usize, Iso3)>,
    /// Each class's representative frame.
    reps: Vec<FrameId>,
    /// Whether a class starts a rigid component (its pose is the identity).
    roots: Vec<bool>,
}

impl Classes {
    /// The classes of `system` with the unknowns in `held` fixed at their `values`.
    pub fn new(system: &System, values: &Values, held: &[UnknownId]) -> Classes {
        let graph = &system.graph;
        let mut of = BTreeMap::new();
        let mut reps: Vec<FrameId> = Vec::new();
        let mut roots = Vec::new();
        let frames: Vec<FrameId> = graph
            .frame_names()
            .filter_map(|n| graph.frame(n).ok())
            .collect();
        for f in frames {
            // Climb through rigid links that are not free unknowns.
            let (mut rep, mut offset) = (f, Iso3::identity());
            let mut root = true;
            while let Some((parent, link)) = graph.parent(rep) {
                let step = match link {
                    Link::Fixed(t) => *t,
                    Link::Unknown(u) if held.contains(u) => values.unknowns[u.0],
                    Link::Unknown(_) => {
                        root = false;
                        break;
                    }
                    Link::Chain(_) | Link::Measured(_) => break,
                };
                offset = step * offset;
                rep = parent;
            }
            let class = match reps.iter().position(|r| *r == rep) {
                Some(c) => c,
                None => {
                    reps.push(rep);
                    roots.push(root);
                    reps.len() - 1
                }
            };
            of.insert(f, (class, offset));
        }
        Classes { of, reps, roots }
    }

    /// The number of classes.
    pub fn len(&self) -> usize {
        self.reps.len()
    }

    /// A frame's class and offset `rep_from_frame`.
    pub fn of(&self, frame: FrameId) -> (usize, Iso3) {
        self.of[&frame]
    }

    /// Whether a class starts a rigid component.
    pub fn is_root(&self, class: usize) -> bool {
        self.roots[class]
    }

    /// A class's representative frame.
    pub fn rep(&self, class: usize) -> FrameId {
        self.reps[class]
    }
}

/// One edge of the pose graph: `i_from_j` between the representatives of classes `i`, `j`,
/// measured by block estimate `estimate` (run `run`).
#[derive(Debug, Clone, PartialEq)]
pub struct Edge {
    /// The class of the run's parent end.
    pub i: usize,
    /// The class of its child end.
    pub j: usize,
    /// `rep_i_from_rep_j`.
    pub i_from_j: Iso3,
    /// The information of the rotation (3 × 3, in `rep_j`'s axes).
    pub rotation_information: Matrix3<f64>,
    /// The information of the translation (3 × 3, in `rep_i`'s axes).
    pub translation_information: Matrix3<f64>,
    /// The index of the estimate in the list it came from.
    pub estimate: usize,
}

/// The pose graph's edges: one per run of every estimate whose ends lie in different classes.
pub fn edges(classes: &Classes, estimates: &[BlockEstimate]) -> Vec<Edge> {
    let mut out = Vec::new();
    for (e, est) in estimates.iter().enumerate() {
        for (r, &(parent, child)) in est.sub.links.iter().enumerate() {
            let (i, off_i) = classes.of(parent);
            let (j, off_j) = classes.of(child);
            if i == j {
                continue;
            }
            let z = est.values.unknowns[r];
            let i_from_j = off_i * z * off_j.inverse();
            let block = est.information.fixed_view::<6, 6>(6 * r, 6 * r);
            // z·Exp([θ; ρ]): θ in the child's axes; ρ moves the translation by R_z·ρ.
            let r_z = z.rotation.to_rotation_matrix().into_inner();
            let r_off_j = off_j.rotation.to_rotation_matrix().into_inner();
            let r_off_i = off_i.rotation.to_rotation_matrix().into_inner();
            let rot: Matrix3<f64> = block.fixed_view::<3, 3>(0, 0).into_owned();
            let trans: Matrix3<f64> = block.fixed_view::<3, 3>(3, 3).into_owned();
            out.push(Edge {
                i,
                j,
                i_from_j,
                rotation_information: r_off_j * rot * r_off_j.transpose(),
                translation_information: (r_off_i * r_z) * trans * (r_off_i * r_z).transpose(),
                estimate: e,
            });
        }
    }
    out
}

/// Class poses `root_from_rep` by chaining the edges along a breadth-first spanning tree from
/// the root classes, taking the edges in order (block order, then run order): the first
/// estimate reaching a class gives its pose. Returns each reached class's pose and the edge
/// it came through.
pub fn chain(classes: &Classes, edges: &[Edge]) -> Vec<Option<(Iso3, Option<usize>)>> {
    let mut pose: Vec<Option<(Iso3, Option<usize>)>> = vec![None; classes.len()];
    let mut queue = VecDeque::new();
    for (c, p) in pose.iter_mut().enumerate() {
        if classes.is_root(c) {
            *p = Some((Iso3::identity(), None));
            queue.push_back(c);
        }
    }
    while let Some(c) = queue.pop_front() {
        // Only classes with a pose are queued.
        let Some((at, _)) = pose[c] else { continue };
        for (k, e) in edges.iter().enumerate() {
            let (next, step) = if e.i == c {
                (e.j, e.i_from_j)
            } else if e.j == c {
                (e.i, e.i_from_j.inverse())
            } else {
                continue;
            };
            if pose[next].is_none() {
                pose[next] = Some((at * step, Some(k)));
                queue.push_back(next);
            }
        }
    }
    pose
}

/// The classes reachable from root class `root` through edges, `root` first.
pub fn component(root: usize, classes: &Classes, edges: &[Edge]) -> Vec<usize> {
    let mut seen = BTreeSet::from([root]);
    let mut order = vec![root];
    let mut queue = VecDeque::from([root]);
    while let Some(c) = queue.pop_front() {
        for e in edges {
            let next = if e.i == c {
                e.j
            } else if e.j == c {
                e.i
            } else {
                continue;
            };
            if !classes.is_root(next) && seen.insert(next) {
                order.push(next);
                queue.push_back(next);
            }
        }
    }
    order
}

/// The free unknowns' values from class poses: `U = (pose(class(p))·off_p)⁻¹·pose(class(c))`
/// for an unknown link `p → c` whose both classes have poses; the others keep `init`.
pub fn unknowns_from(
    system: &System,
    classes: &Classes,
    poses: &[Option<Iso3>],
    init: &Values,
) -> Values {
    let mut values = init.clone();
    for u in &system.unknowns {
        let (p, off_p) = classes.of(u.parent);
        let (c, off_c) = classes.of(u.frame);
        if let (Some(pp), Some(pc)) = (poses[p], poses[c]) {
            values.unknowns[u.id.0] = (pp * off_p).inverse() * pc * off_c;
        }
    }
    values
}
