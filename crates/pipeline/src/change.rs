//! The change of each unknown from its nominal value, in the paper's parameterisation
//! (Tables 3 and 4).

use armcal_geometry::{Iso3, Vector3};
use armcal_problem::{DirectionKind, SolveReport, System, Unobservable, Values};

/// The change of one unknown from its nominal value: `ω` with
/// `R_cp(estimate) = R_cp(nominal)·Exp(ω)` (eq. 33; Table 3's ω for `T_A^P`), the z-axis
/// change `Δz` (gnomonic: `z/(z·z̄) − z̄`, Table 3's `Δ^H z`), and the translation change `Δp`
/// in the parent frame (Table 4). SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Change {
    /// `ω` (rad).
    pub omega: Vector3<f64>,
    /// `Δz` of the child's z axis in the parent frame.
    pub delta_z: Vector3<f64>,
    /// `Δp` (m), in the parent frame.
    pub delta_p: Vector3<f64>,
}

impl Change {
    /// From `nominal` to `value`.
    ///
    /// ```
    /// use armcal_geometry::Iso3;
    /// let c = armcal_pipeline::Change::between(&Iso3::identity(), &Iso3::translation(0.0, 0.1, 0.0));
    /// assert_eq!(c.delta_p.y, 0.1);
    /// assert_eq!(c.omega.norm(), 0.0);
    /// ```
    pub fn between(nominal: &Iso3, value: &Iso3) -> Change {
        let omega = (nominal.rotation * value.rotation.inverse()).scaled_axis();
        let (z0, z) = (
            nominal.rotation * Vector3::z(),
            value.rotation * Vector3::z(),
        );
        Change {
            omega,
            delta_z: z / z.dot(&z0) - z0,
            delta_p: value.translation.vector - nominal.translation.vector,
        }
    }
}

/// One unknown's line of the Tables 3–4 comparison.
#[derive(Debug, Clone, PartialEq)]
pub struct UnknownChange {
    /// The unknown's child frame.
    pub frame: String,
    /// Whether its roll about its own z axis is undetermined: then its rotation is shown as
    /// `Δz` rather than `ω`.
    pub axis_only: bool,
    /// The estimate's change.
    pub estimate: Change,
    /// The truth's change, when known.
    pub truth: Option<Change>,
}

/// Every unknown's change in `report`, beside the truth's when given.
pub fn changes(
    system: &System,
    report: &SolveReport,
    truth: Option<&Values>,
) -> Vec<UnknownChange> {
    system
        .unknowns
        .iter()
        .map(|u| {
            let nominal = &system.nominal.unknowns[u.id.0];
            UnknownChange {
                frame: u.name.clone(),
                axis_only: unobservable_along(
                    &report.unobservable,
                    &u.name,
                    DirectionKind::Rotation,
                ),
                estimate: Change::between(nominal, &report.values.unknowns[u.id.0]),
                truth: truth.map(|t| Change::between(nominal, &t.unknowns[u.id.0])),
            }
        })
        .collect()
}

fn unobservable_along(unobservable: &[Unobservable], frame: &str, kind: DirectionKind) -> bool {
    unobservable
        .iter()
        .filter_map(|x| x.direction.as_ref())
        .any(|d| d.frame == frame && d.kind == kind)
}
