//! A new constraint type needs no edit of the core: this one is written, registered and used
//! from outside it, with a data column of its own.

use std::any::Any;

use armcal::problem::{
    BuildContext, Column, Constraint, ConstraintKind, DataError, Dataset, FrameId, GraphError,
    Loss, Quantity, Row, SimError, SimOutput, SimPlan, SpecError, System, Values, Weighting,
};

/// The origin of `point` lies `probe.gap` above the plane z = 0 of frame `plane` (a feeler
/// gauge reads the gap).
#[derive(Debug)]
struct PointOnPlane {
    plane: FrameId,
    point: FrameId,
}

impl Constraint for PointOnPlane {
    fn kind(&self) -> &'static str {
        "point_on_plane"
    }
    fn residual_dim(&self) -> usize {
        1
    }
    fn frames(&self) -> Vec<(&'static str, FrameId)> {
        vec![("plane", self.plane), ("point", self.point)]
    }
    fn columns(&self) -> Vec<Column> {
        vec![Column::new("probe.gap", Quantity::Length)]
    }
    /// A feeler gauge reads to 10 µm.
    fn weighting(&self) -> Weighting {
        Weighting {
            sigma: 1e-5,
            loss: Loss::Trivial,
        }
    }
    fn check(&self, _: &System, data: &Dataset) -> Result<(), DataError> {
        if data.rows.len() < 3 {
            return Err(DataError::TooFew {
                what: "rows".into(),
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
        out[0] = system
            .graph
            .transform(self.plane, self.point, values, &row.sample)?
            .translation
            .vector
            .z
            - row.measurement[0];
        Ok(())
    }
    fn simulate(
        &self,
        _: &System,
        _: &Values,
        _: &SimPlan,
        _: &mut dyn rand::RngCore,
    ) -> Result<SimOutput, SimError> {
        Err(SimError::Structure(
            "point_on_plane has no simulation".into(),
        ))
    }
    fn as_any(&self) -> &dyn Any {
        self
    }
}

struct PointOnPlaneKind;

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Spec {
    plane: String,
    point: String,
}

impl ConstraintKind for PointOnPlaneKind {
    fn name(&self) -> &'static str {
        "point_on_plane"
    }
    fn summary(&self) -> &'static str {
        "a point touching a plane"
    }
    fn build(
        &self,
        spec: &toml::Table,
        ctx: &BuildContext<'_>,
    ) -> Result<Box<dyn Constraint>, SpecError> {
        let spec: Spec = armcal::problem::parse_spec(spec)?;
        let frame = |key: &str, name: &str| {
            ctx.system
                .graph
                .frame(name)
                .map_err(|e| SpecError::at(key, e.to_string()))
        };
        Ok(Box::new(PointOnPlane {
            plane: frame("plane", &spec.plane)?,
            point: frame("point", &spec.point)?,
        }))
    }
}

const SCENARIO: &str = r#"
schema_version = 1
name = "probe on a table"
[units]
length = "mm"
angle = "deg"
[[robots]]
name = "arm"
links = [{ model = "dh", alpha = 0, a = 300, d = 0, theta = 0 }]
[[frames]]
name = "table"
[[frames]]
name = "arm.base"
parent = "table"
pose = { xyz = [0, 0, 100] }
unknown = true
[[frames]]
name = "probe"
parent = "arm.flange"
pose = { xyz = [0, 0, -100] }
[[constraints]]
type = "point_on_plane"
plane = "table"
point = "probe"
[[solvers]]
name = "zhu2019"
[[solvers]]
name = "lm"
"#;

fn registry() -> armcal::problem::Registry {
    let mut registry = armcal::default_registry().unwrap();
    registry.add_constraint(Box::new(PointOnPlaneKind)).unwrap();
    registry
}

#[test]
fn a_constraint_from_outside_the_core_loads_and_evaluates() {
    let registry = registry();
    assert!(registry.constraint_names().any(|n| n == "point_on_plane"));
    let scenario = armcal::scenario::from_str(SCENARIO, "probe.toml".as_ref(), &registry).unwrap();
    let c = &scenario.problem.constraints[0];
    assert_eq!(c.kind(), "point_on_plane");
    let row = Row {
        block: 0,
        line: 1,
        sample: armcal::problem::Sample {
            joints: vec![vec![0.3]],
            measured: vec![],
        },
        measurement: vec![0.0],
        source_line: 0,
    };
    let mut r = [f64::NAN];
    c.residual(
        &scenario.problem.system,
        &scenario.problem.system.nominal,
        &row,
        &mut r,
    )
    .unwrap();
    assert!(r[0].abs() < 1e-12, "probe tip at z = {}", r[0]);
    // The specialised paper solver refuses it, and says why.
    let err = scenario.solvers[0]
        .solver
        .supports(&scenario.problem)
        .unwrap_err();
    assert!(err.to_string().contains("optical_axis"), "{err}");
}

#[test]
fn its_unknown_keys_are_reported_with_their_line() {
    let text = SCENARIO.replace("point = \"probe\"", "point = \"probe\"\nradius = 3");
    let err = armcal::scenario::from_str(&text, "probe.toml".as_ref(), &registry())
        .unwrap_err()
        .to_string();
    let line = text.lines().position(|l| l.starts_with("radius")).unwrap() + 1;
    assert!(
        err.contains("radius") && err.contains(&format!("probe.toml:{line}:")),
        "{err}"
    );
}

#[test]
fn an_unregistered_type_lists_the_registered_ones() {
    let err = armcal::scenario::from_str(
        SCENARIO,
        "probe.toml".as_ref(),
        &armcal::default_registry().unwrap(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("point_on_plane") && err.contains("optical_axis"),
        "{err}"
    );
}

/// Its column is read from the CSV by the core's reader (and a missing one is named), and `lm`
/// calibrates with it: the base's height comes out of the measured gaps.
#[test]
fn its_data_column_is_read_and_calibrated_from() {
    let registry = registry();
    let scenario = armcal::scenario::from_str(SCENARIO, "probe.toml".as_ref(), &registry).unwrap();
    let problem = &scenario.problem;
    assert_eq!(
        armcal::scenario::expected_columns(problem),
        ["constraint", "arm.q1", "probe.gap"]
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("gaps.csv");
    // The true base is 2 mm higher than nominal: every gap reads 2 mm.
    let rows: String = (0..6)
        .map(|i| format!("{i},{},0.002\n", 0.5 * i as f64))
        .collect();
    std::fs::write(&path, format!("constraint,arm.q1,probe.gap\n{rows}")).unwrap();
    let data = armcal::scenario::read_dataset(&path, problem).unwrap();
    assert!(data.rows.iter().all(|r| r.measurement == [0.002]));
    let lm = &scenario.solvers[1].solver;
    let report = lm.solve(problem, &data, &problem.system.nominal).unwrap();
    let z = report.values.unknowns[0].translation.vector.z;
    assert!((z - 0.102).abs() < 1e-9, "base height {z}");
    // The directions a plane contact cannot see are named, not guessed.
    assert!(
        report
            .unobservable
            .iter()
            .any(|u| u.parameter.contains("pos_x")),
        "{:?}",
        report.unobservable
    );

    std::fs::write(&path, "constraint,arm.q1\n0,0.1\n").unwrap();
    let err = armcal::scenario::read_dataset(&path, problem)
        .unwrap_err()
        .to_string();
    assert!(err.contains("missing column `probe.gap`"), "{err}");
    std::fs::write(&path, "constraint,arm.q1,probe.gap\n0,0.1,thick\n").unwrap();
    let err = armcal::scenario::read_dataset(&path, problem)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains(":2: column `probe.gap`") && err.contains("metres"),
        "{err}"
    );
}

/// Two measuring blocks in one scenario: each must be named, the CSV's `block` column says
/// whose a row is, the blocks share the column `probe.gap`, and each block's constraint sees
/// its own rows only (evaluated by both, the rows would contradict each other).
#[test]
fn two_measuring_blocks_share_a_column_and_see_their_own_rows() {
    let block =
        "[[constraints]]\ntype = \"point_on_plane\"\nplane = \"table\"\npoint = \"probe\"\n";
    let second = "[[frames]]\nname = \"probe2\"\nparent = \"arm.flange\"\npose = { xyz = [0, 0, -50] }\n\
                  [[constraints]]\ntype = \"point_on_plane\"\nplane = \"table\"\npoint = \"probe2\"\n";
    let text = SCENARIO.replacen(block, &format!("{block}{second}"), 1);
    let err = armcal::scenario::from_str(&text, "probe.toml".as_ref(), &registry())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("constraints[0].name") && err.contains("missing field `name`"),
        "{err}"
    );
    let named = text
        .replacen(
            "type = \"point_on_plane\"",
            "name = \"long\"\ntype = \"point_on_plane\"",
            1,
        )
        .replacen(
            "type = \"point_on_plane\"\nplane = \"table\"\npoint = \"probe2\"",
            "name = \"short\"\ntype = \"point_on_plane\"\nplane = \"table\"\npoint = \"probe2\"",
            1,
        );
    let registry = registry();
    let scenario = armcal::scenario::from_str(&named, "probe.toml".as_ref(), &registry).unwrap();
    let problem = &scenario.problem;
    assert_eq!(
        armcal::scenario::expected_columns(problem),
        ["block", "constraint", "arm.q1", "probe.gap"]
    );
    // The base is 2 mm higher than nominal: the long probe (100 mm) reads 2 mm, the short one
    // (50 mm) 52 mm.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("gaps.csv");
    let mut csv = String::from("constraint,block,arm.q1,probe.gap\n");
    for i in 0..4 {
        csv += &format!("{i},long,{},0.002\n", 0.5 * i as f64);
        csv += &format!("{i},short,{},0.052\n", 0.4 * i as f64);
    }
    std::fs::write(&path, &csv).unwrap();
    let data = armcal::scenario::read_dataset(&path, problem).unwrap();
    assert_eq!(data.rows_per_block(2), [4, 4]);
    assert_eq!(data.line_count(), 8, "ids repeat across blocks, not within");
    let lm = &scenario.solvers[1].solver;
    let report = lm.solve(problem, &data, &problem.system.nominal).unwrap();
    let z = report.values.unknowns[0].translation.vector.z;
    assert!((z - 0.102).abs() < 1e-9, "base height {z}");
    assert!(report.residuals.unwrap().final_cost < 1e-12);

    std::fs::write(&path, csv.replace("short", "shrt")).unwrap();
    let err = armcal::scenario::read_dataset(&path, problem)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("gaps.csv:3: column `block`") && err.contains("long, short"),
        "{err}"
    );
    std::fs::write(&path, csv.replace("constraint,block,", "constraint,blok,")).unwrap();
    let err = armcal::scenario::read_dataset(&path, problem)
        .unwrap_err()
        .to_string();
    assert!(err.contains("missing column `block`"), "{err}");
}
