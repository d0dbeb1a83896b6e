//! Test-only plugins: a constraint kind and two solvers, registered to exercise the plugin
//! blocks of a scenario (their keys are parsed with `armcal_problem::parse_spec`).

#![allow(dead_code)] // each test binary uses a different part

use std::any::Any;
use std::path::{Path, PathBuf};

use armcal_problem::{
    BuildContext, Constraint, ConstraintKind, DataError, Dataset, FrameId, GraphError, Problem,
    Registry, Row, SimError, SimOutput, SimPlan, SolveError, SolveReport, Solver, SolverKind,
    SpecError, System, Unsupported, Values, parse_spec,
};
use serde::Deserialize;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct LineSpec {
    camera: String,
    point: String,
    #[serde(default)]
    simulation: Option<LineSimulation>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct LineSimulation {
    /// [min, max] in the scenario's length unit.
    distance: [f64; 2],
}

/// The distance of `point` from the z axis of `camera`.
#[derive(Debug)]
pub struct TestLine {
    pub camera: FrameId,
    pub point: FrameId,
    /// In metres.
    pub distance: Option<[f64; 2]>,
}

impl Constraint for TestLine {
    fn kind(&self) -> &'static str {
        "test_line"
    }
    fn residual_dim(&self) -> usize {
        2
    }
    fn check(&self, _: &System, _: &Dataset) -> Result<(), DataError> {
        Ok(())
    }
    fn residual(
        &self,
        s: &System,
        v: &Values,
        row: &Row,
        out: &mut [f64],
    ) -> Result<(), GraphError> {
        let t = s.graph.transform(self.camera, self.point, v, &row.sample)?;
        out[0] = t.translation.vector.x;
        out[1] = t.translation.vector.y;
        Ok(())
    }
    fn simulate(
        &self,
        _: &System,
        _: &Values,
        _: &SimPlan,
        _: &mut dyn rand::RngCore,
    ) -> Result<SimOutput, SimError> {
        Err(SimError::Structure("test_line does not simulate".into()))
    }
    fn as_any(&self) -> &dyn Any {
        self
    }
}

struct TestLineKind;

impl ConstraintKind for TestLineKind {
    fn name(&self) -> &'static str {
        "test_line"
    }
    fn summary(&self) -> &'static str {
        "test only"
    }
    fn build(
        &self,
        spec: &toml::Table,
        ctx: &BuildContext<'_>,
    ) -> Result<Box<dyn Constraint>, SpecError> {
        let spec: LineSpec = parse_spec(spec)?;
        let frame = |key: &str, name: &str| {
            ctx.system
                .graph
                .frame(name)
                .map_err(|e| SpecError::at(key, e.to_string()))
        };
        Ok(Box::new(TestLine {
            camera: frame("camera", &spec.camera)?,
            point: frame("point", &spec.point)?,
            distance: spec
                .simulation
                .map(|s| s.distance.map(|d| ctx.units.length_to_si(d))),
        }))
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SolverSettings {
    max_iterations: Option<usize>,
}

#[derive(Debug)]
pub struct TestSolver {
    pub name: &'static str,
    pub max_iterations: usize,
}

impl Solver for TestSolver {
    fn name(&self) -> &str {
        self.name
    }
    fn supports(&self, _: &Problem) -> Result<(), Unsupported> {
        Ok(())
    }
    fn solve(&self, _: &Problem, _: &Dataset, _: &Values) -> Result<SolveReport, SolveError> {
        Err(Unsupported {
            solver: self.name.into(),
            reason: "test only".into(),
        }
        .into())
    }
}

struct TestSolverKind(&'static str);

impl SolverKind for TestSolverKind {
    fn name(&self) -> &'static str {
        self.0
    }
    fn summary(&self) -> &'static str {
        "test only"
    }
    fn build(
        &self,
        settings: &toml::Table,
        _: &BuildContext<'_>,
    ) -> Result<Box<dyn Solver>, SpecError> {
        let s: SolverSettings = parse_spec(settings)?;
        Ok(Box::new(TestSolver {
            name: self.0,
            max_iterations: s.max_iterations.unwrap_or(10),
        }))
    }
}

/// A registry with `test_line`, `test_solver` and `other_solver`.
pub fn registry() -> Registry {
    let mut r = Registry::new();
    r.add_constraint(Box::new(TestLineKind)).unwrap();
    r.add_solver(Box::new(TestSolverKind("test_solver")))
        .unwrap();
    r.add_solver(Box::new(TestSolverKind("other_solver")))
        .unwrap();
    r
}

pub fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}
