//! `truth.json` and the transform objects the CLI reuses in its JSON output
//! (`docs/data-format.md`).

use armcal_geometry::{Iso3, pose};
use armcal_kinematics::{Chain, JointKind};
use armcal_problem::{AngleUnit, System, Units, Values};
use serde_json::{Map, Value, json};

fn units_json(units: &Units) -> Value {
    let angle = match units.angle {
        AngleUnit::Deg => "deg",
        AngleUnit::Rad => "rad",
    };
    json!({ "length": units.length_name(), "angle": angle })
}

/// `{ "parent": "<parent frame>", "matrix": [[4×4 row-major parent_from_child]] }` with the
/// translation column in the scenario's length unit.
///
/// ```
/// use armcal_geometry::Iso3;
/// use armcal_problem::{AngleUnit, LengthUnit, Units};
/// let units = Units { length: LengthUnit::Mm, angle: AngleUnit::Deg };
/// let v = armcal_scenario::transform_json(&Iso3::translation(1.2, 0.0, 0.0), "passive.base", &units);
/// assert_eq!(v["parent"], "passive.base");
/// assert_eq!(v["matrix"][0][3], 1200.0);
/// assert_eq!(v["matrix"][3], serde_json::json!([0.0, 0.0, 0.0, 1.0]));
/// ```
pub fn transform_json(t: &Iso3, parent: &str, units: &Units) -> Value {
    let mut rows = pose::to_rows(t);
    for row in rows.iter_mut().take(3) {
        row[3] = units.length_from_si(row[3]);
    }
    json!({ "parent": parent, "matrix": rows })
}

/// A robot's kinematic table in the layout of a scenario's `links` array, in the file's
/// units: one object per link with `model`, `joint` (left out when revolute), `alpha`, `a`,
/// `d` (left out for Hayati links), `theta`, `beta` (Hayati links only) and `limits` (if
/// any; length unit for a prismatic joint). Written back as `links`, the rows give the same
/// chain (up to the rounding of the unit conversion).
///
/// ```
/// use armcal_kinematics::{Chain, Link};
/// use armcal_problem::{AngleUnit, LengthUnit, Units};
/// let units = Units { length: LengthUnit::Mm, angle: AngleUnit::Rad };
/// let chain = Chain::new(vec![Link::hayati(0.5, 0.3, 0.0, 0.01), Link::dh(0.0, 0.1, 0.2, 0.0).fixed()]);
/// let rows = armcal_scenario::chain_json(&chain, &units);
/// assert_eq!(rows[0], serde_json::json!({ "model": "hayati", "alpha": 0.5, "a": 300.0, "theta": 0.0, "beta": 0.01 }));
/// assert_eq!(rows[1]["joint"], "fixed");
/// assert_eq!(rows[1]["d"], 200.0);
/// ```
pub fn chain_json(chain: &Chain, units: &Units) -> Value {
    let rows = chain
        .links
        .iter()
        .map(|link| {
            let mut row = Map::new();
            row.insert("model".into(), link.model.name().into());
            if let Some(label) = link.model.label() {
                row.insert("name".into(), label.into());
            }
            match link.joint {
                JointKind::Revolute => {}
                JointKind::Prismatic => {
                    row.insert("joint".into(), "prismatic".into());
                }
                JointKind::Fixed => {
                    row.insert("joint".into(), "fixed".into());
                }
            }
            for (p, v) in link.parameters().iter().zip(&link.values) {
                let v = if p.is_length() {
                    units.length_from_si(*v)
                } else {
                    units.angle_from_si(*v)
                };
                row.insert(p.name().into(), v.into());
            }
            if let Some((parent, child)) = link.model.links() {
                row.insert("urdf_joint".into(), urdf_joint_json(link, parent, child));
            }
            if let Some(limits) = link.limits {
                let from_si = |v: f64| match link.joint {
                    JointKind::Prismatic => units.length_from_si(v),
                    JointKind::Revolute | JointKind::Fixed => units.angle_from_si(v),
                };
                row.insert("limits".into(), json!(limits.map(from_si)));
            }
            Value::Object(row)
        })
        .collect();
    Value::Array(rows)
}

/// What a URDF `<joint>` holds for a link read from one, in SI: `{ "type", "parent_link",
/// "child_link", "xyz_m", "rpy_rad", "axis", "limits" }`, the origin corrected (the link at
/// joint value 0: the offset folds in, since a turn about the axis leaves the axis in place).
fn urdf_joint_json(link: &armcal_kinematics::Link, parent: &str, child: &str) -> Value {
    let origin = link.transform(0.0);
    let (roll, pitch, yaw) = origin.rotation.euler_angles();
    let t = origin.translation.vector;
    let kind = match link.joint {
        JointKind::Revolute if link.limits.is_none() => "continuous",
        JointKind::Revolute => "revolute",
        JointKind::Prismatic => "prismatic",
        JointKind::Fixed => "fixed",
    };
    let axis = link
        .is_joint()
        .then(|| link.model.factors().last().map(|f| f.axis))
        .flatten();
    json!({
        "type": kind,
        "parent_link": parent,
        "child_link": child,
        "xyz_m": [t.x, t.y, t.z],
        "rpy_rad": [roll, pitch, yaw],
        "axis": axis,
        "limits": link.limits,
    })
}

/// `{ "<unknown frame>": transform_json(...) }` for every unknown of `system` that `values`
/// has a value for: the `transforms` of `truth.json` and of a calibration's JSON.
///
/// ```
/// use armcal_geometry::Iso3;
/// use armcal_graph::{FrameGraph, Link, UnknownId, Values};
/// use armcal_problem::{System, Unknown, Units};
///
/// let mut b = FrameGraph::builder();
/// b.frame("base").frame("camera");
/// b.link("base", "camera", Link::Unknown(UnknownId(0)));
/// let graph = b.build().unwrap();
/// let unknowns = vec![Unknown {
///     id: UnknownId(0),
///     frame: graph.frame("camera").unwrap(),
///     parent: graph.frame("base").unwrap(),
///     name: "camera".into(),
///     parent_name: "base".into(),
///     prior_sigma: None,
/// }];
/// let values = Values { unknowns: vec![Iso3::translation(0.5, 0.0, 0.0)], chains: vec![] };
/// let system = System { graph, robots: vec![], unknowns, nominal: values.clone(), kinematic_unknowns: vec![] };
/// let t = armcal_scenario::transforms_json(&system, &values, &Units::default());
/// assert_eq!(t["camera"]["parent"], "base");
/// assert_eq!(t["camera"]["matrix"][0][3], 500.0); // mm, the default length unit
/// ```
pub fn transforms_json(system: &System, values: &Values, units: &Units) -> Value {
    Value::Object(
        system
            .unknowns
            .iter()
            .filter_map(|u| {
                let t = values.unknowns.get(u.id.0)?;
                Some((u.name.clone(), transform_json(t, &u.parent_name, units)))
            })
            .collect(),
    )
}

/// The contents of `truth.json`: `{ "units": {...}, "transforms": { "<unknown frame>":
/// transform_json(...) }, "kinematics": { "<robot>": chain_json(...) } }` for every unknown
/// and every robot of `system` that `truth` has a value for.
pub fn truth_json(system: &System, truth: &Values, units: &Units) -> Value {
    let transforms = transforms_json(system, truth, units);
    let kinematics: Map<String, Value> = system
        .robots
        .iter()
        .filter_map(|r| {
            let chain = truth.chains.get(r.id.0)?;
            Some((r.name.clone(), chain_json(chain, units)))
        })
        .collect();
    json!({ "units": units_json(units), "transforms": transforms, "kinematics": kinematics })
}
