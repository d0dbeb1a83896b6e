//! A constraint type of one's own, registered next to armcal's and used from a scenario,
//! with no edit of armcal: a probe tip touched to a plate, its height above the plate's plane
//! read by a feeler gauge (column `probe.gap`, in the scenario's length unit).
//!
//! `docs/plugins.md` explains the contracts; `tests/custom_constraint.rs` tests the same idea
//! with simulation and a solver comparison.
//!
//! Run with `cargo run --example custom_constraint`.

use std::any::Any;
use std::path::Path;

use armcal::geometry::Iso3;
use armcal::problem::{
    BuildContext, Column, Constraint, ConstraintKind, DataError, Dataset, FrameId, GraphError,
    Loss, Quantity, Row, Sample, SimError, SimOutput, SimPlan, SpecError, System, Values,
    Weighting,
};
use nalgebra::{Translation3, UnitQuaternion, Vector3};

/// The origin of `tip` is `probe.gap` above the plane z = 0 of frame `plate`.
#[derive(Debug)]
struct TipOnPlate {
    plate: FrameId,
    tip: FrameId,
}

impl Constraint for TipOnPlate {
    fn kind(&self) -> &'static str {
        "tip_on_plate"
    }
    fn residual_dim(&self) -> usize {
        1
    }
    fn frames(&self) -> Vec<(&'static str, FrameId)> {
        vec![("plate", self.plate), ("tip", self.tip)]
    }
    fn columns(&self) -> Vec<Column> {
        vec![Column::new("probe.gap", Quantity::Length)]
    }
    fn weighting(&self) -> Weighting {
        // A feeler gauge reads to 20 µm.
        Weighting {
            sigma: 2e-5,
            loss: Loss::Trivial,
        }
    }
    fn check(&self, _: &System, data: &Dataset) -> Result<(), DataError> {
        if data.rows.len() < 3 {
            return Err(DataError::TooFew {
                what: "touches (rows)".into(),
                needed: 3,
                got: data.rows.len(),
            });
        }
        Ok(())
    }
    fn residual(
        &self,
        system: &System,
        values: &Values,
        row: &Row,
        out: &mut [f64],
    ) -> Result<(), GraphError> {
        let height = system
            .graph
            .transform(self.plate, self.tip, values, &row.sample)?
            .translation
            .vector
            .z;
        out[0] = height - row.measurement[0];
        Ok(())
    }
    fn simulate(
        &self,
        _: &System,
        _: &Values,
        _: &SimPlan,
        _: &mut dyn rand::RngCore,
    ) -> Result<SimOutput, SimError> {
        Err(SimError::no_simulation_block(self))
    }
    fn as_any(&self) -> &dyn Any {
        self
    }
}

/// How a scenario's `[[constraints]] type = "tip_on_plate"` block becomes the constraint.
#[derive(Debug)]
struct TipOnPlateKind;

impl ConstraintKind for TipOnPlateKind {
    fn name(&self) -> &'static str {
        "tip_on_plate"
    }
    fn summary(&self) -> &'static str {
        "a probe tip touched to a plate; a feeler gauge reads the gap"
    }
    fn build(
        &self,
        block: &toml::Table,
        ctx: &BuildContext<'_>,
    ) -> Result<Box<dyn Constraint>, SpecError> {
        let frame = |key: &str| -> Result<FrameId, SpecError> {
            let name = block
                .get(key)
                .and_then(|v| v.as_str())
                .ok_or_else(|| SpecError::at(key, "expected a frame name"))?;
            ctx.system
                .graph
                .frame(name)
                .map_err(|e| SpecError::at(key, e.to_string()))
        };
        Ok(Box::new(TipOnPlate {
            plate: frame("plate")?,
            tip: frame("tip")?,
        }))
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut registry = armcal::default_registry()?;
    registry.add_constraint(Box::new(TipOnPlateKind))?;
    // One arm touches a plate whose pose in the arm's base is unknown (nominally the base's
    // own xy plane).
    let text = r#"
schema_version = 1
name = "touch the plate"
[units]
length = "mm"
angle = "deg"
[[robots]]
name = "arm"
links = [{ model = "dh", alpha = 90, a = 0, d = 300, theta = 0, limits = [-170, 170] },
         { model = "dh", alpha = 0, a = 400, d = 0, theta = 0, limits = [-170, 170] }]
[[frames]]
name = "plate"
parent = "arm.base"
unknown = true
[[frames]]
name = "tip"
parent = "arm.flange"
[[constraints]]
type = "tip_on_plate"
plate = "plate"
tip = "tip"
[[solvers]]
name = "lm"
"#;
    let scenario = armcal::scenario::from_str(text, Path::new("touch.toml"), &registry)?;
    let problem = &scenario.problem;
    let nominal = &problem.system.nominal;

    // The truth: the plate 120 mm below the base, tilted 2° about x and 1° about y. Each
    // touch logs the two joints and the gauge's reading of the tip's height above the plate.
    let mut truth = nominal.clone();
    truth.unknowns[0] = Iso3::from_parts(
        Translation3::new(0.0, 0.0, -0.12),
        UnitQuaternion::from_euler_angles(2f64.to_radians(), 1f64.to_radians(), 0.0),
    );
    let block = &problem.constraints[0];
    let rows = (0..12)
        .map(|i| {
            let t = f64::from(i);
            let joints = vec![vec![0.5 * t, -0.4 - 0.08 * t]];
            let mut row = Row {
                block: 0,
                line: i + 1,
                sample: Sample {
                    joints,
                    measured: vec![],
                },
                measurement: vec![0.0],
                source_line: 0,
            };
            // With a zero reading the residual is the true gap itself.
            let mut gap = [0.0];
            block.residual(&problem.system, &truth, &row, &mut gap)?;
            row.measurement[0] = gap[0];
            Ok(row)
        })
        .collect::<Result<Vec<Row>, GraphError>>()?;
    let data = Dataset { rows, source: None };

    let report = scenario.solvers[0].solver.solve(problem, &data, nominal)?;
    // What a plane is: its normal and its distance from the base's origin.
    let plane = |t: &Iso3| {
        let normal = t.rotation * Vector3::z();
        (normal, -t.translation.vector.dot(&normal))
    };
    let ((normal, distance), (true_normal, true_distance)) =
        (plane(&report.values.unknowns[0]), plane(&truth.unknowns[0]));
    println!("status: {:?}", report.status);
    println!(
        "plate: {:.4} mm from the base's origin along its normal (truth {:.4} mm), normal {:.2e}° from the truth",
        distance * 1e3,
        true_distance * 1e3,
        normal.angle(&true_normal).to_degrees()
    );
    // A plane fixes its height and tilt only: the slide within it and the turn about its
    // normal are held at their nominal values, and the report lists what it finds free.
    for u in &report.unobservable {
        println!("not determined: {} ({})", u.parameter, u.description);
    }
    // Exact readings: the plane is recovered to rounding.
    if report.status != armcal::problem::Status::Converged
        || (distance - true_distance).abs() > 1e-9
        || normal.angle(&true_normal) > 1e-9
    {
        return Err(format!("unexpected answer: {:?}", report.status).into());
    }
    Ok(())
}

#[test]
fn runs_and_checks_its_answer() {
    main().unwrap();
}
