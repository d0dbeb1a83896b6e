//! `truth.json` and the transform objects the CLI reuses in its JSON output
//! (`docs/data-format.md`).

use armcal_geometry::{Iso3, pose};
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

/// The contents of `truth.json`: `{ "units": {...}, "transforms": { "<unknown frame>":
/// transform_json(...) } }` for every unknown of `system` that `truth` has a value for.
pub fn truth_json(system: &System, truth: &Values, units: &Units) -> Value {
    let transforms: Map<String, Value> = system
        .unknowns
        .iter()
        .filter_map(|u| {
            let t = truth.unknowns.get(u.id.0)?;
            Some((u.name.clone(), transform_json(t, &u.parent_name, units)))
        })
        .collect();
    json!({ "units": units_json(units), "transforms": transforms })
}
