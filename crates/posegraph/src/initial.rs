//! First estimates of every unknown from the blocks' composites: chained along a spanning
//! tree, or averaged over the loops.

use armcal_geometry::Iso3;
use armcal_graph::Values;
use armcal_problem::System;
use nalgebra::{Translation3, UnitQuaternion};

use crate::classes::{self, Classes, Edge};
use crate::{
    Certificate, RelativeRotation, RelativeTranslation, average_rotations, average_translations,
};

/// What the averaging found for one rigid component with loops or several estimates.
#[derive(Debug, Clone, PartialEq)]
pub struct ComponentAveraging {
    /// The component's root frame.
    pub root: String,
    /// Classes averaged (the root's included).
    pub classes: usize,
    /// Edges used.
    pub edges: usize,
    /// Whether the averaged rotations are provably the global optimum of the chordal cost.
    pub certificate: Option<Certificate>,
    /// Why the averaging fell back to chaining, if it did.
    pub fallback: Option<String>,
}

/// Class poses by rotation averaging and translation least squares per rigid component; the
/// classes the averaging cannot place (no rotation or translation information) keep their
/// chained pose. Returns the unknowns' values and a summary per averaged component.
pub fn averaged(
    system: &System,
    classes: &Classes,
    edges: &[Edge],
    init: &Values,
) -> (Values, Vec<ComponentAveraging>) {
    let chained = classes::chain(classes, edges);
    let mut poses: Vec<Option<Iso3>> = chained.iter().map(|p| p.map(|(t, _)| t)).collect();
    let mut summary = Vec::new();
    for root in (0..classes.len()).filter(|c| classes.is_root(*c)) {
        let members = classes::component(root, classes, edges);
        let within = edges
            .iter()
            .filter(|e| members.contains(&e.i) && members.contains(&e.j))
            .count();
        // A tree measured once per edge has nothing to average: chaining is its optimum.
        if members.len() < 2 || within < members.len() {
            continue;
        }
        let index = |c: usize| members.iter().position(|m| *m == c);
        let local: Vec<(usize, usize, &Edge)> = edges
            .iter()
            .filter_map(|e| Some((index(e.i)?, index(e.j)?, e)))
            .collect();
        let mut report = ComponentAveraging {
            root: system.graph.name(classes.rep(root)).to_string(),
            classes: members.len(),
            edges: local.len(),
            certificate: None,
            fallback: None,
        };
        // Rotations over the edges that carry rotation information.
        let rotation_edges: Vec<RelativeRotation> = local
            .iter()
            .filter_map(|&(i, j, e)| {
                let weight = e.rotation_information.trace() / 3.0;
                (weight > 0.0 && weight.is_finite()).then(|| RelativeRotation {
                    i,
                    j,
                    r_ij: e.i_from_j.rotation.to_rotation_matrix(),
                    weight,
                })
            })
            .collect();
        let chained_rotation = |k: usize| {
            poses[members[k]].map_or_else(nalgebra::Rotation3::identity, |p| {
                p.rotation.to_rotation_matrix()
            })
        };
        let mut rotations: Vec<nalgebra::Rotation3<f64>> =
            (0..members.len()).map(chained_rotation).collect();
        match average_rotations(
            members.len(),
            0,
            nalgebra::Rotation3::identity(),
            &rotation_edges,
        ) {
            Ok(a) => {
                report.certificate = Some(a.certificate);
                rotations = a.rotations;
            }
            Err(e) => {
                report.fallback = Some(format!("rotations chained: {e}"));
            }
        }
        let mut translation_edges: Vec<RelativeTranslation> = local
            .iter()
            .map(|&(i, j, e)| RelativeTranslation {
                i,
                j,
                t_ij: e.i_from_j.translation.vector,
                information: e.translation_information,
            })
            .collect();
        // A faint pull towards the chained positions keeps a direction no block measures (a
        // camera's depth) where chaining put it, instead of leaving the system singular.
        let faint = 1e-9
            * translation_edges
                .iter()
                .map(|e| e.information.trace())
                .fold(0.0, f64::max);
        for (k, c) in members.iter().enumerate().skip(1) {
            if let Some(p) = poses[*c] {
                translation_edges.push(RelativeTranslation {
                    i: 0,
                    j: k,
                    t_ij: p.translation.vector,
                    information: nalgebra::Matrix3::identity() * faint,
                });
            }
        }
        match average_translations(
            members.len(),
            0,
            nalgebra::Vector3::zeros(),
            &rotations,
            &translation_edges,
        ) {
            Ok(t) => {
                for (k, c) in members.iter().enumerate() {
                    poses[*c] = Some(Iso3::from_parts(
                        Translation3::from(t[k]),
                        UnitQuaternion::from_rotation_matrix(&rotations[k]),
                    ));
                }
            }
            Err(e) => {
                let note = format!("translations chained: {e}");
                report.fallback = Some(match report.fallback.take() {
                    Some(f) => format!("{f}; {note}"),
                    None => note,
                });
            }
        }
        summary.push(report);
    }
    (
        classes::unknowns_from(system, classes, &poses, init),
        summary,
    )
}
