//! `Scenario`, `Data`, `Result` and `Run`: a loaded scenario, its data (simulated, from a CSV
//! or from arrays), a calibration and a run, over `armcal-scenario` and `armcal-pipeline`
//! (the functions `armcal simulate`, `calibrate` and `run` call).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use armcal::pipeline::{self, Calibration, Simulated, SolverRef};
use armcal::problem::{Dataset, Registry, Values};
use armcal::scenario::{self as scn, Scenario as Inner};
use numpy::IntoPyArray;
use numpy::ndarray::{Array1, Array2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use serde_json::Value;

use crate::convert::{float_array, int_array, json_to_py, transforms, vector};
use crate::error::{Error, argument};

/// The pseudo file name of data given as arrays; its line `L` is row `L − 2` of the arrays
/// (line 1 is the header).
const ARRAYS: &str = "<arrays>";

/// A loaded, validated scenario and the registry it was built with.
#[pyclass(name = "Scenario", module = "armcal", frozen)]
pub struct PyScenario {
    pub inner: Arc<Inner>,
    pub registry: Arc<Registry>,
}

impl PyScenario {
    /// The scenario drawn from `seed` (`--seed`): rebuilt from its text, then reseeded, as
    /// `armcal simulate --seed` does.
    fn seeded(&self, seed: Option<u64>) -> Result<Arc<Inner>, Error> {
        let Some(seed) = seed else {
            return Ok(self.inner.clone());
        };
        let path = &self.inner.path;
        let mut s = scn::from_str(&self.inner.text, path, &self.registry)?;
        if s.data.is_some() {
            return Err(argument(format!(
                "{}: seed {seed}: the scenario reads logged data ([data]); a seed only changes simulated data",
                path.display()
            )));
        }
        if !s.reseed(seed) {
            return Err(argument(format!(
                "{}: seed {seed}: the scenario has no [simulation] table to draw from",
                path.display()
            )));
        }
        Ok(Arc::new(s))
    }

    fn solver<'a>(&'a self, name: Option<&str>) -> Result<SolverRef<'a>, Error> {
        Ok(pipeline::solver_for(&self.inner, &self.registry, name)?)
    }

    fn read(&self, path: &Path) -> Result<Dataset, Error> {
        Ok(scn::read_dataset(path, &self.inner.problem)?)
    }
}

/// A scenario file loaded through armcal's default registry (every plugin).
#[pyfunction]
pub fn load_scenario(path: PathBuf) -> PyResult<PyScenario> {
    let registry = armcal::default_registry().map_err(Error::from)?;
    let inner = scn::load(&path, &registry).map_err(Error::from)?;
    Ok(PyScenario {
        inner: Arc::new(inner),
        registry: Arc::new(registry),
    })
}

#[pymethods]
impl PyScenario {
    /// The scenario's `name`.
    #[getter]
    fn name(&self) -> &str {
        &self.inner.name
    }

    /// The scenario file.
    #[getter]
    fn path(&self) -> PathBuf {
        self.inner.path.clone()
    }

    /// The file's length unit (`"mm"` or `"m"`): the unit of every transform's translation.
    #[getter]
    fn length_unit(&self) -> &'static str {
        self.inner.units.length_name()
    }

    /// The robots' names, in scenario order.
    #[getter]
    fn robots(&self) -> Vec<String> {
        let system = &self.inner.problem.system;
        system.robots.iter().map(|r| r.name.clone()).collect()
    }

    /// Per robot, its number of joints (the columns `<robot>.q1` …).
    #[getter]
    fn dof<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let out = PyDict::new(py);
        let system = &self.inner.problem.system;
        for r in &system.robots {
            out.set_item(&r.name, robot_dof(&self.inner, r.id.0))?;
        }
        Ok(out)
    }

    /// The constraint blocks' names, in scenario order.
    #[getter]
    fn blocks(&self) -> Vec<String> {
        block_names(&self.inner)
    }

    /// The measurement columns of the blocks (SI units), besides the joint angles.
    #[getter]
    fn measurement_columns(&self) -> Vec<String> {
        scn::measurement_columns(&self.inner.problem)
            .into_iter()
            .map(|c| c.name)
            .collect()
    }

    /// The columns a measurement CSV of this scenario has (`docs/data-format.md`).
    #[getter]
    fn columns(&self) -> Vec<String> {
        scn::expected_columns(&self.inner.problem)
    }

    /// The unknown frames: name → parent frame.
    #[getter]
    fn unknowns<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let out = PyDict::new(py);
        for u in &self.inner.problem.system.unknowns {
            out.set_item(&u.name, &u.parent_name)?;
        }
        Ok(out)
    }

    /// The nominal value of every unknown: name → 4×4 `parent_from_child` (length unit).
    #[getter]
    fn nominal<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let json = values_json(&self.inner, &self.inner.problem.system.nominal);
        Ok(transforms(py, &json)?.0)
    }

    /// The labels of the scenario's `[[solvers]]`, the first being the default.
    #[getter]
    fn solvers(&self) -> Vec<String> {
        self.inner
            .solvers
            .iter()
            .map(|s| s.solver.label())
            .collect()
    }

    /// The `[simulation] seed`, or `None` without a `[simulation]` table.
    #[getter]
    fn seed(&self) -> Option<u64> {
        self.inner.simulation.as_ref().map(|s| s.seed)
    }

    /// The scenario's simulation (as `armcal simulate`): the measurements, the validation set
    /// when the scenario asks for one, and the truth, drawn from `seed` (default: the
    /// scenario's).
    #[pyo3(signature = (seed=None))]
    fn simulate(slf: Bound<'_, Self>, seed: Option<u64>) -> PyResult<PyData> {
        let py = slf.py();
        let this = slf.get();
        let scenario = this.seeded(seed)?;
        let sim = py
            .detach(|| pipeline::simulate(&scenario))
            .map_err(Error::from)?;
        Ok(PyData::simulated(slf.unbind(), sim))
    }

    /// Calibrates from `data` (a `Data`, or the path of a measurement CSV) with `solver` (a
    /// registered name or a `[[solvers]]` label; default the scenario's first), as
    /// `armcal calibrate`. `validation` (a `Data` or a CSV path) gives the mismatch before and
    /// after; by default the data's own validation set (a simulation's), if any.
    #[pyo3(signature = (data, solver=None, validation=None))]
    fn calibrate(
        slf: Bound<'_, Self>,
        data: &Bound<'_, PyAny>,
        solver: Option<&str>,
        validation: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyCalibration> {
        let py = slf.py();
        let this = slf.get();
        let (dataset, own_validation, simulated) = this.dataset_of(data)?;
        let validation = match validation {
            Some(v) => Some(this.dataset_of(v)?.0),
            None => own_validation,
        };
        let solver = this.solver(solver)?;
        let result = py
            .detach(|| {
                pipeline::calibrate(
                    &this.inner.problem,
                    solver.as_solver(),
                    &dataset,
                    validation.as_ref(),
                )
            })
            .map_err(Error::from)?;
        Ok(PyCalibration::new(py, &slf.unbind(), result, simulated))
    }

    /// Simulates (or reads the scenario's `[data]`), calibrates with every solver the scenario
    /// lists (or only `solver`) and validates, as `armcal run`.
    #[pyo3(signature = (seed=None, solver=None))]
    fn run(slf: Bound<'_, Self>, seed: Option<u64>, solver: Option<&str>) -> PyResult<PyRun> {
        let py = slf.py();
        let this = slf.get();
        let scenario = this.seeded(seed)?;
        let solvers: Vec<SolverRef<'_>> =
            pipeline::solvers_for(&this.inner, &this.registry, solver).map_err(Error::from)?;
        let data = match &scenario.data {
            Some(files) => {
                let measurements = this.read(&files.measurements)?;
                let validation = files
                    .validation
                    .as_deref()
                    .map(|v| this.read(v))
                    .transpose()?;
                PyData::logged(slf.clone().unbind(), measurements, validation)
            }
            None => {
                let sim = py
                    .detach(|| pipeline::simulate(&scenario))
                    .map_err(Error::from)?;
                PyData::simulated(slf.clone().unbind(), sim)
            }
        };
        let calibrations = py
            .detach(|| {
                solvers
                    .iter()
                    .map(|s| {
                        pipeline::calibrate(
                            &this.inner.problem,
                            s.as_solver(),
                            &data.dataset,
                            data.validation.as_ref(),
                        )
                    })
                    .collect::<Result<Vec<Calibration>, _>>()
            })
            .map_err(Error::from)?;
        let owner = slf.unbind();
        let results = calibrations
            .iter()
            .map(|c| {
                Py::new(
                    py,
                    PyCalibration::new(py, &owner, c.clone(), data.simulated.clone()),
                )
            })
            .collect::<PyResult<Vec<_>>>()?;
        Ok(PyRun {
            scenario: owner,
            simulated: data.simulated.clone(),
            data: Py::new(py, data)?,
            calibrations,
            results,
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario(name={}, path={}, robots={}, unknowns={})",
            py_str(&self.inner.name),
            py_str(&self.inner.path.display().to_string()),
            py_list(
                self.inner
                    .problem
                    .system
                    .robots
                    .iter()
                    .map(|r| r.name.as_str())
            ),
            py_list(
                self.inner
                    .problem
                    .system
                    .unknowns
                    .iter()
                    .map(|u| u.name.as_str())
            ),
        )
    }
}

impl PyScenario {
    /// A calibration's data argument: a `Data` (with its validation set and simulation) or a
    /// CSV path.
    #[allow(clippy::type_complexity)]
    fn dataset_of(
        &self,
        data: &Bound<'_, PyAny>,
    ) -> PyResult<(Dataset, Option<Dataset>, Option<Arc<Simulated>>)> {
        if let Ok(d) = data.cast::<PyData>() {
            let d = d.get();
            return Ok((d.dataset.clone(), d.validation.clone(), d.simulated.clone()));
        }
        let path: PathBuf = data.extract().map_err(|_| {
            argument("data: expected an armcal.Data or the path of a measurement CSV")
        })?;
        Ok((self.read(&path)?, None, None))
    }
}

/// The number of joints of robot `r` (its joint columns).
fn robot_dof(scenario: &Inner, r: usize) -> usize {
    scenario
        .problem
        .system
        .nominal
        .chains
        .get(r)
        .map_or(0, |c| c.links.iter().filter(|l| l.is_joint()).count())
}

fn block_names(scenario: &Inner) -> Vec<String> {
    scenario
        .problem
        .block_names()
        .into_iter()
        .map(str::to_string)
        .collect()
}

/// `values`' unknowns as a report's `transforms` (`{ name: { parent, matrix } }`).
fn values_json(scenario: &Inner, values: &Values) -> Value {
    scn::transforms_json(&scenario.problem.system, values, &scenario.units)
}

/// Measurement rows: the joint angles of every robot per stop, the block and the virtual
/// constraint of each, the blocks' measurement columns; simulated data also carry their
/// validation set and truth.
#[pyclass(name = "Data", module = "armcal", frozen)]
pub struct PyData {
    scenario: Py<PyScenario>,
    dataset: Dataset,
    validation: Option<Dataset>,
    simulated: Option<Arc<Simulated>>,
    /// `true` for a validation set (which has none of its own).
    is_validation: bool,
}

impl PyData {
    fn simulated(scenario: Py<PyScenario>, sim: Simulated) -> Self {
        PyData {
            scenario,
            dataset: sim.measurements.dataset.clone(),
            validation: sim.validation.as_ref().map(|v| v.dataset.clone()),
            simulated: Some(Arc::new(sim)),
            is_validation: false,
        }
    }

    fn logged(scenario: Py<PyScenario>, dataset: Dataset, validation: Option<Dataset>) -> Self {
        PyData {
            scenario,
            dataset,
            validation,
            simulated: None,
            is_validation: false,
        }
    }
}

#[pymethods]
impl PyData {
    /// Reads a measurement CSV of `scenario` (`docs/data-format.md`), with the same checks and
    /// messages as `armcal calibrate --data`.
    #[staticmethod]
    #[pyo3(signature = (scenario, path, validation=None))]
    fn from_csv(
        scenario: Bound<'_, PyScenario>,
        path: PathBuf,
        validation: Option<PathBuf>,
    ) -> PyResult<PyData> {
        let s = scenario.get();
        let dataset = s.read(&path)?;
        let validation = validation.map(|v| s.read(&v)).transpose()?;
        Ok(PyData::logged(scenario.unbind(), dataset, validation))
    }

    /// Data from arrays, read as the CSV with these columns would be (the library's reader,
    /// its checks and messages; in a message, line `L` is row `L − 2` of the arrays).
    ///
    /// - `joints`: robot name → array (n × dof) of joint values in radians (metres for a
    ///   prismatic joint); a robot left out, or a row of NaN, has empty cells (a robot off the
    ///   row's block's paths);
    /// - `line`: n integer ids of the virtual constraints (within their block);
    /// - `block`: a block name for every row, or one name for all (needed with several
    ///   blocks);
    /// - `measurements`: column name → n values (SI) of the blocks' measurement columns;
    /// - `validation`: a `Data` to use as the validation set.
    #[staticmethod]
    #[pyo3(signature = (scenario, joints, line, block=None, measurements=None, validation=None))]
    fn from_arrays(
        scenario: Bound<'_, PyScenario>,
        joints: &Bound<'_, PyDict>,
        line: &Bound<'_, PyAny>,
        block: Option<&Bound<'_, PyAny>>,
        measurements: Option<&Bound<'_, PyDict>>,
        validation: Option<Bound<'_, PyData>>,
    ) -> PyResult<PyData> {
        let py = scenario.py();
        let s = scenario.get();
        let inner = &s.inner;
        let system = &inner.problem.system;
        let ids = int_array(py, line, "line")?;
        let n = ids.len();
        if n == 0 {
            return Err(argument("line: no rows").into());
        }
        // Robot → its (n × dof) values, checked against the scenario.
        let mut per_robot: Vec<Option<Array2<f64>>> = vec![None; system.robots.len()];
        for (key, value) in joints.iter() {
            let name: String = key.extract()?;
            let robot = system.robot(&name).ok_or_else(|| {
                argument(format!(
                    "joints: no robot `{name}` in the scenario (robots: {})",
                    s.robots().join(", ")
                ))
            })?;
            let dof = robot_dof(inner, robot.id.0);
            let a = float_array(py, &value, &format!("joints[{name:?}]"))?;
            let a = a
                .into_dimensionality::<numpy::ndarray::Ix2>()
                .ok()
                .filter(|a| a.dim() == (n, dof))
                .ok_or_else(|| {
                    argument(format!(
                        "joints[{name:?}]: expected an array of shape ({n}, {dof}): {n} rows (as `line`) × the robot's {dof} joints"
                    ))
                })?;
            per_robot[robot.id.0] = Some(a);
        }
        let columns = scn::measurement_columns(&inner.problem);
        let mut measured: Vec<Option<Array1<f64>>> = vec![None; columns.len()];
        for (key, value) in measurements.into_iter().flat_map(|m| m.iter()) {
            let name: String = key.extract()?;
            let k = columns.iter().position(|c| c.name == name).ok_or_else(|| {
                argument(format!(
                    "measurements: no measurement column `{name}` in the scenario (columns: {})",
                    columns
                        .iter()
                        .map(|c| c.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ))
            })?;
            let a = float_array(py, &value, &format!("measurements[{name:?}]"))?;
            let a = a
                .into_dimensionality::<numpy::ndarray::Ix1>()
                .ok()
                .filter(|a| a.len() == n)
                .ok_or_else(|| {
                    argument(format!(
                        "measurements[{name:?}]: expected {n} values (as `line`)"
                    ))
                })?;
            measured[k] = Some(a);
        }
        let blocks: Option<Vec<String>> = match block {
            None => None,
            Some(b) => Some(match b.extract::<String>() {
                Ok(one) => vec![one; n],
                Err(_) => {
                    let many: Vec<String> = b.extract().map_err(|_| {
                        argument("block: expected a block name or a sequence of them")
                    })?;
                    if many.len() != n {
                        return Err(argument(format!(
                            "block: expected {n} names (as `line`), got {}",
                            many.len()
                        ))
                        .into());
                    }
                    many
                }
            }),
        };
        // The CSV the arrays stand for: header as the library writes it, values in their
        // shortest round-trip form, so that the reader gets exactly these numbers.
        let mut csv = String::new();
        // The library's columns (block when several blocks, constraint, the joints robot by
        // robot, the measurement columns), the values written below in the same order.
        let mut header = scn::expected_columns(&inner.problem);
        let has_block = header.first().is_some_and(|h| h == scn::BLOCK_COLUMN);
        match (&blocks, has_block) {
            (Some(_), false) => header.insert(0, scn::BLOCK_COLUMN.into()),
            (None, true) => {
                return Err(argument(format!(
                    "block: the scenario has several blocks ({}); give each row's block",
                    block_names(inner).join(", ")
                ))
                .into());
            }
            _ => {}
        }
        csv.push_str(
            &header
                .iter()
                .map(|h| quote(h))
                .collect::<Vec<_>>()
                .join(","),
        );
        csv.push('\n');
        // `write!` into a String cannot fail.
        let cell = |csv: &mut String, v: f64| {
            csv.push(',');
            if !v.is_nan() {
                let _ = write!(csv, "{v}");
            }
        };
        for (i, id) in ids.iter().enumerate() {
            if let Some(b) = &blocks {
                csv.push_str(&quote(&b[i]));
                csv.push(',');
            }
            let _ = write!(csv, "{id}");
            for r in &system.robots {
                let dof = robot_dof(inner, r.id.0);
                for j in 0..dof {
                    let v = per_robot[r.id.0].as_ref().map_or(f64::NAN, |a| a[(i, j)]);
                    cell(&mut csv, v);
                }
            }
            for m in &measured {
                cell(&mut csv, m.as_ref().map_or(f64::NAN, |a| a[i]));
            }
            csv.push('\n');
        }
        let dataset = scn::dataset_from_bytes(csv.as_bytes(), Path::new(ARRAYS), &inner.problem)
            .map_err(|e| Error::Arrays(rows_not_lines(&e.to_string())))?;
        let validation = validation.map(|v| v.get().dataset.clone());
        Ok(PyData::logged(scenario.unbind(), dataset, validation))
    }

    /// The number of rows.
    fn __len__(&self) -> usize {
        self.dataset.rows.len()
    }

    /// Robot name → array (n × dof) of joint values (radians; metres for prismatic joints),
    /// NaN in the rows where the robot has none (off the row's block's paths).
    #[getter]
    fn joints<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let scenario = &self.scenario.get().inner;
        let out = PyDict::new(py);
        let n = self.dataset.rows.len();
        for r in &scenario.problem.system.robots {
            let dof = robot_dof(scenario, r.id.0);
            let mut a = Array2::<f64>::from_elem((n, dof), f64::NAN);
            for (i, row) in self.dataset.rows.iter().enumerate() {
                if let Some(q) = row.sample.joints.get(r.id.0) {
                    for (j, v) in q.iter().take(dof).enumerate() {
                        a[(i, j)] = *v;
                    }
                }
            }
            out.set_item(&r.name, a.into_pyarray(py))?;
        }
        Ok(out)
    }

    /// The id of each row's virtual constraint (within its block).
    #[getter]
    fn line<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<u32>> {
        Array1::from_iter(self.dataset.rows.iter().map(|r| r.line)).into_pyarray(py)
    }

    /// Each row's block name.
    #[getter]
    fn block(&self) -> Vec<String> {
        let names = block_names(&self.scenario.get().inner);
        self.dataset
            .rows
            .iter()
            .map(|r| names.get(r.block).cloned().unwrap_or_default())
            .collect()
    }

    /// Measurement column → n values (SI units), NaN in the rows of blocks without it.
    #[getter]
    fn measurements<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let problem = &self.scenario.get().inner.problem;
        let columns = scn::measurement_columns(problem);
        let out = PyDict::new(py);
        let n = self.dataset.rows.len();
        for c in &columns {
            let mut a = Array1::<f64>::from_elem(n, f64::NAN);
            for (i, row) in self.dataset.rows.iter().enumerate() {
                let Some(block) = problem.constraints.get(row.block) else {
                    continue;
                };
                if let Some(k) = block.columns().iter().position(|b| b.name == c.name) {
                    a[i] = row.measurement.get(k).copied().unwrap_or(f64::NAN);
                }
            }
            out.set_item(&c.name, a.into_pyarray(py))?;
        }
        Ok(out)
    }

    /// The validation set, when the simulation drew one or one was given.
    #[getter]
    fn validation(&self, py: Python<'_>) -> PyResult<Option<PyData>> {
        if self.is_validation {
            return Ok(None);
        }
        Ok(self.validation.as_ref().map(|v| PyData {
            scenario: self.scenario.clone_ref(py),
            dataset: v.clone(),
            validation: None,
            simulated: None,
            is_validation: true,
        }))
    }

    /// The true value of every unknown of a simulation: name → 4×4 `parent_from_child` (the
    /// scenario's length unit, as `truth.json`); `None` for logged data.
    #[getter]
    fn truth<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(sim) = &self.simulated else {
            return Ok(None);
        };
        let json = values_json(&self.scenario.get().inner, &sim.truth);
        Ok(Some(transforms(py, &json)?.0))
    }

    /// `truth.json` of a simulation (transforms and kinematics), as `armcal simulate`
    /// writes it; `None` for logged data.
    fn truth_json(&self) -> PyResult<Option<String>> {
        let Some(sim) = &self.simulated else {
            return Ok(None);
        };
        let s = &self.scenario.get().inner;
        let json = scn::truth_json(&s.problem.system, &sim.truth, &s.units);
        Ok(Some(pretty(&json)?))
    }

    /// The simulation's seed (`None` for logged data).
    #[getter]
    fn seed(&self) -> Option<u64> {
        self.simulated.as_ref().map(|s| s.seed)
    }

    /// Candidate poses the simulation rejected (unreachable, out of limits).
    #[getter]
    fn rejected(&self) -> Option<usize> {
        self.simulated.as_ref().map(|s| s.measurements.rejected)
    }

    /// The file the rows came from (`"<arrays>"` for `from_arrays`), `None` when simulated.
    #[getter]
    fn source(&self) -> Option<PathBuf> {
        self.dataset.source.clone()
    }

    /// Writes the rows as a measurement CSV (the layout `armcal simulate` writes; values read
    /// back exactly).
    fn to_csv(&self, path: PathBuf) -> PyResult<()> {
        let problem = &self.scenario.get().inner.problem;
        scn::write_dataset(&path, problem, &self.dataset).map_err(Error::from)?;
        Ok(())
    }

    fn __repr__(&self) -> String {
        format!(
            "Data(rows={}, lines={}, validation_rows={}, simulated={})",
            self.dataset.rows.len(),
            self.dataset.line_count(),
            self.validation
                .as_ref()
                .filter(|_| !self.is_validation)
                .map_or(0, |v| v.rows.len()),
            if self.simulated.is_some() {
                "True"
            } else {
                "False"
            }
        )
    }
}

/// A string as Python's `repr` writes it (for the simple names of scenarios).
pub fn py_str(s: &str) -> String {
    format!("'{}'", s.replace('\\', "\\\\").replace('\'', "\\'"))
}

/// A list of strings as Python's `repr` writes it.
pub fn py_list<'a>(items: impl Iterator<Item = &'a str>) -> String {
    format!("[{}]", items.map(py_str).collect::<Vec<_>>().join(", "))
}

/// A CSV cell, quoted when it needs to be.
fn quote(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) || s.trim() != s {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// `<arrays>:7: column …` → `arrays, row 5: column …` (line 1 is the header of the CSV the
/// arrays stand for).
fn rows_not_lines(message: &str) -> String {
    let Some(rest) = message.strip_prefix(&format!("{ARRAYS}:")) else {
        return message.replacen(ARRAYS, "arrays", 1);
    };
    let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
    match digits.parse::<usize>() {
        Ok(line) if line >= 2 => format!("arrays, row {}{}", line - 2, &rest[digits.len()..]),
        _ => format!("arrays:{rest}"),
    }
}

/// A calibration: the solver's report, the verdict and the validation, as `armcal calibrate`
/// prints and writes them.
#[pyclass(name = "Result", module = "armcal", frozen)]
pub struct PyCalibration {
    scenario: Py<PyScenario>,
    calibration: Calibration,
    simulated: Option<Arc<Simulated>>,
    /// The JSON report, with timings: the properties read it, so they say what the JSON says.
    json: Value,
}

impl PyCalibration {
    fn new(
        py: Python<'_>,
        scenario: &Py<PyScenario>,
        calibration: Calibration,
        simulated: Option<Arc<Simulated>>,
    ) -> Self {
        let json = pipeline::calibrate_json(&scenario.get().inner, &calibration);
        PyCalibration {
            scenario: scenario.clone_ref(py),
            calibration,
            simulated,
            json,
        }
    }
}

#[pymethods]
impl PyCalibration {
    /// The solver's name.
    #[getter]
    fn solver(&self) -> &str {
        &self.calibration.report.solver
    }

    /// Unknown frame → 4×4 `parent_from_child` (translation in the scenario's length unit),
    /// as the JSON's `transforms`.
    #[getter]
    fn transforms<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        Ok(transforms(py, &self.json["transforms"])?.0)
    }

    /// Unknown frame → its parent frame.
    #[getter]
    fn parents<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        Ok(transforms(py, &self.json["transforms"])?.1)
    }

    /// Per unknown frame with estimated coordinates: `{"rot_deg": [3], "pos_mm": [3]}`, one
    /// standard deviation per coordinate of its right tangent (own frame; degrees and mm,
    /// whatever the scenario's units, as the verdict and `armcal handeye`'s JSON), NaN where
    /// not estimated. Empty for a solver without a covariance (`zhu2019`).
    #[getter]
    fn sigma<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let out = PyDict::new(py);
        let system = &self.scenario.get().inner.problem.system;
        for u in &system.unknowns {
            let mut rot = [f64::NAN; 3];
            let mut pos = [f64::NAN; 3];
            let mut any = false;
            for (name, s) in &self.calibration.report.standard_deviations {
                let Some(coord) = name
                    .strip_prefix(u.name.as_str())
                    .and_then(|c| c.strip_prefix('.'))
                else {
                    continue;
                };
                let axis = |c: &str| ["x", "y", "z"].iter().position(|a| *a == c);
                if let Some(i) = coord.strip_prefix("rot_").and_then(axis) {
                    rot[i] = s.to_degrees();
                    any = true;
                } else if let Some(i) = coord.strip_prefix("pos_").and_then(axis) {
                    pos[i] = s * 1e3;
                    any = true;
                }
            }
            if any {
                let d = PyDict::new(py);
                d.set_item("rot_deg", vector(py, rot.to_vec()))?;
                d.set_item("pos_mm", vector(py, pos.to_vec()))?;
                out.set_item(&u.name, d)?;
            }
        }
        Ok(out)
    }

    /// Every estimated coordinate's standard deviation by name (`active.base.rot_x`,
    /// `camera.pos_y`, `passive.link2.beta`), in SI units (rad, m).
    #[getter]
    fn standard_deviations(&self) -> Vec<(String, f64)> {
        self.calibration.report.standard_deviations.clone()
    }

    /// `converged`, `inconsistent`, `max_iterations`, `diverged` or `numerically_singular`.
    #[getter]
    fn status(&self) -> String {
        self.json["status"].as_str().unwrap_or_default().to_string()
    }

    /// `True` when the status is `converged`.
    #[getter]
    fn converged(&self) -> bool {
        self.json["converged"].as_bool().unwrap_or(false)
    }

    /// Whether the answer can be trusted: the JSON's `verdict` (`kind`, `summary`,
    /// `chi_square`, `condition_number`, `weak`, `worst_rows`, …).
    #[getter]
    fn verdict(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        json_to_py(py, &self.json["verdict"])
    }

    /// The directions the data cannot determine (held at their nominal values): dicts with
    /// `parameter`, `description` and (for a frame's direction) `direction`.
    #[getter]
    fn unobservable(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        json_to_py(py, &self.json["unobservable"])
    }

    /// The RMS of the whitened residuals (`None` for a solver that does not minimise them).
    #[getter]
    fn residual_rms(&self) -> Option<f64> {
        self.calibration.report.residuals.as_ref().map(|r| r.rms)
    }

    /// Iterations performed.
    #[getter]
    fn iterations(&self) -> usize {
        self.calibration.report.iterations
    }

    /// The validation mismatch `{before_mean, before_max, after_mean, after_max}` (length
    /// unit), when a validation set was given.
    #[getter]
    fn mismatch(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        json_to_py(py, self.json.get("mismatch").unwrap_or(&Value::Null))
    }

    /// The errors against the simulation's truth (the JSON's `truth_errors` of `armcal run`),
    /// for data from `simulate`; `None` otherwise.
    #[getter]
    fn truth_errors(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        match &self.simulated {
            Some(sim) => {
                let problem = &self.scenario.get().inner.problem;
                let errors = self.calibration.truth_errors(problem, &sim.truth);
                json_to_py(py, &pipeline::truth_errors_json(&errors))
            }
            None => Ok(py.None()),
        }
    }

    /// The JSON report as a dict (the object `to_json` writes).
    fn report(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        json_to_py(py, &self.json)
    }

    /// The JSON `armcal calibrate --json` writes (`pipeline::calibrate_json`); without the
    /// elapsed times when `timings` is false, so that runs compare byte for byte.
    #[pyo3(signature = (timings=true))]
    fn to_json(&self, timings: bool) -> PyResult<String> {
        let mut json = self.json.clone();
        if !timings {
            pipeline::without_timings(&mut json);
        }
        pretty(&json)
    }

    fn __repr__(&self) -> String {
        format!(
            "Result(solver={}, status={}, verdict={})",
            py_str(self.solver()),
            py_str(&self.status()),
            py_str(self.json["verdict"]["kind"].as_str().unwrap_or_default())
        )
    }
}

/// A run: the data (simulated or the scenario's `[data]`) and one result per solver, as
/// `armcal run`.
#[pyclass(name = "Run", module = "armcal", frozen)]
pub struct PyRun {
    scenario: Py<PyScenario>,
    simulated: Option<Arc<Simulated>>,
    data: Py<PyData>,
    calibrations: Vec<Calibration>,
    results: Vec<Py<PyCalibration>>,
}

#[pymethods]
impl PyRun {
    /// The data every solver ran on.
    #[getter]
    fn data(&self, py: Python<'_>) -> Py<PyData> {
        self.data.clone_ref(py)
    }

    /// One result per solver, in order.
    #[getter]
    fn results<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        PyList::new(py, self.results.iter().map(|r| r.clone_ref(py)))
    }

    /// The JSON `armcal run --json` writes (`pipeline::run_json`): the first solver's report
    /// with `truth_errors` and `simulation`, and `comparison` with several solvers.
    #[pyo3(signature = (timings=true))]
    fn to_json(&self, timings: bool) -> PyResult<String> {
        let mut json = self.json();
        if !timings {
            pipeline::without_timings(&mut json);
        }
        pretty(&json)
    }

    /// The same report as a dict.
    fn report(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        json_to_py(py, &self.json())
    }

    fn __repr__(&self) -> String {
        let solvers: Vec<&str> = self
            .calibrations
            .iter()
            .map(|c| c.report.solver.as_str())
            .collect();
        format!("Run(solvers={})", py_list(solvers.into_iter()))
    }
}

impl PyRun {
    fn json(&self) -> Value {
        pipeline::run_json(
            &self.scenario.get().inner,
            self.simulated.as_deref(),
            &self.calibrations,
        )
    }
}

/// Pretty JSON as the CLI writes it (without the trailing newline).
fn pretty(value: &Value) -> PyResult<String> {
    serde_json::to_string_pretty(value).map_err(|e| Error::Other(e.to_string()).into())
}
