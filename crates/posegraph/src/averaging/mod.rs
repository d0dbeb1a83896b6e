//! Pose averaging: every node's absolute pose from relative poses measured on the edges of a
//! graph (robot bases related by pairwise calibrations, with loops), one node (the anchor, or
//! root) held fixed.
//!
//! Node `i` has the absolute pose `T_i = (R_i, t_i)` = `root_from_i` (`parent_from_child`,
//! `docs/conventions.md`). An edge `(i, j)` measures `T_ij ≈ T_i⁻¹·T_j`:
//! `R_ij ≈ R_iᵀ·R_j` and `t_ij ≈ R_iᵀ·(t_j − t_i)`.
//!
//! The rotations come first ([`average_rotations`]: chordal averaging, spectral start,
//! Newton refinement, a global-optimality [`Certificate`]), then the translations given
//! those rotations ([`average_translations`]: linear least squares). Both are dense in the
//! node count, O(n³): meant for tens of arms (a ring of 32 takes milliseconds), not thousands.

mod certificate;
mod rotations;
mod translations;

pub use certificate::{CERTIFICATE_RELATIVE_TOLERANCE, Certificate, certify_rotations};
pub use rotations::{RelativeRotation, RotationAveraging, average_rotations, refine_rotations};
pub use translations::{RANK_RELATIVE_TOLERANCE, RelativeTranslation, average_translations};

use faer::Mat;
use nalgebra::{Matrix3, Rotation3};

/// Why an averaging problem has no answer. Bad input is reported, never a panic.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AveragingError {
    #[error("the graph has no nodes")]
    NoNodes,
    #[error("the graph has {nodes} nodes but no edges")]
    NoEdges { nodes: usize },
    #[error("anchor {anchor} is out of range for {nodes} nodes")]
    AnchorOutOfRange { anchor: usize, nodes: usize },
    #[error("edge {edge} names node {node}, out of range for {nodes} nodes")]
    NodeOutOfRange {
        edge: usize,
        node: usize,
        nodes: usize,
    },
    #[error("edge {edge} joins node {node} to itself")]
    SelfLoop { edge: usize, node: usize },
    #[error("edge {edge} has weight {weight}; a weight must be finite and positive")]
    InvalidWeight { edge: usize, weight: f64 },
    #[error("edge {edge} has a non-finite rotation")]
    NonFiniteEdgeRotation { edge: usize },
    #[error("edge {edge} has a non-finite translation")]
    NonFiniteEdgeTranslation { edge: usize },
    #[error(
        "edge {edge}: the information matrix must be finite, symmetric and positive semidefinite"
    )]
    InvalidInformation { edge: usize },
    #[error("the rotation given for node {node} is not finite")]
    NonFiniteRotation { node: usize },
    #[error("the anchor translation is not finite")]
    NonFiniteAnchorTranslation,
    #[error("{found} rotations given for {nodes} nodes")]
    RotationCount { nodes: usize, found: usize },
    #[error("nodes {nodes:?} are not connected to the anchor through edges")]
    Disconnected { nodes: Vec<usize> },
    #[error("the positions of nodes {nodes:?} are not determined by the measurements")]
    Undetermined { nodes: Vec<usize> },
    #[error("numerical failure: {0}")]
    Numerical(&'static str),
}

/// Checks what both problems share: at least one node, the anchor and every edge's ends in
/// range, no self-loops, and edges unless the graph is the anchor alone.
fn check_graph(
    nodes: usize,
    anchor: usize,
    ends: impl ExactSizeIterator<Item = (usize, usize)>,
) -> Result<(), AveragingError> {
    if nodes == 0 {
        return Err(AveragingError::NoNodes);
    }
    if anchor >= nodes {
        return Err(AveragingError::AnchorOutOfRange { anchor, nodes });
    }
    if ends.len() == 0 && nodes > 1 {
        return Err(AveragingError::NoEdges { nodes });
    }
    check_ends(nodes, ends)
}

fn check_ends(
    nodes: usize,
    ends: impl Iterator<Item = (usize, usize)>,
) -> Result<(), AveragingError> {
    for (edge, (i, j)) in ends.enumerate() {
        if let Some(node) = [i, j].into_iter().find(|&k| k >= nodes) {
            return Err(AveragingError::NodeOutOfRange { edge, node, nodes });
        }
        if i == j {
            return Err(AveragingError::SelfLoop { edge, node: i });
        }
    }
    Ok(())
}

/// The nodes no path of edges joins to the anchor (breadth-first search), as an error.
fn check_connected(
    nodes: usize,
    anchor: usize,
    ends: impl Iterator<Item = (usize, usize)>,
) -> Result<(), AveragingError> {
    let mut neighbours = vec![Vec::new(); nodes];
    for (i, j) in ends {
        neighbours[i].push(j);
        neighbours[j].push(i);
    }
    let mut reached = vec![false; nodes];
    reached[anchor] = true;
    let mut queue = vec![anchor];
    while let Some(k) = queue.pop() {
        for &l in &neighbours[k] {
            if !reached[l] {
                reached[l] = true;
                queue.push(l);
            }
        }
    }
    let unreached: Vec<usize> = (0..nodes).filter(|&k| !reached[k]).collect();
    if unreached.is_empty() {
        Ok(())
    } else {
        Err(AveragingError::Disconnected { nodes: unreached })
    }
}

fn is_finite(m: &Matrix3<f64>) -> bool {
    m.iter().all(|v| v.is_finite())
}

fn check_rotations(rotations: &[Rotation3<f64>]) -> Result<(), AveragingError> {
    match rotations.iter().position(|r| !is_finite(r.matrix())) {
        Some(node) => Err(AveragingError::NonFiniteRotation { node }),
        None => Ok(()),
    }
}

/// The anchor is not an unknown: node `k` sits at slot `k` of the normal equations, or at
/// `k − 1` past the anchor.
fn slot(anchor: usize, k: usize) -> Option<usize> {
    match k.cmp(&anchor) {
        std::cmp::Ordering::Less => Some(k),
        std::cmp::Ordering::Equal => None,
        std::cmp::Ordering::Greater => Some(k - 1),
    }
}

/// Adds a 3×3 block at block row `row`, block column `col`.
fn add_block(m: &mut Mat<f64>, row: usize, col: usize, block: &Matrix3<f64>) {
    for (r, c) in (0..3).flat_map(|r| (0..3).map(move |c| (r, c))) {
        m[(3 * row + r, 3 * col + c)] += block[(r, c)];
    }
}
