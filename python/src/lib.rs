//! `armcal._armcal`: the Python binding of armcal (PyO3 + numpy), re-exported by the
//! `armcal` package. A thin shell, like the CLI: every computation is a library call
//! (`armcal-scenario`, `armcal-pipeline`, `armcal_handeye::judgement`, `armcal-study`), so
//! Python gets the same numbers, messages and JSON as the `armcal` program.

mod convert;
mod error;
mod handeye;
mod scenario;
mod study;

use pyo3::prelude::*;

#[pymodule]
fn _armcal(m: &Bound<'_, PyModule>) -> PyResult<()> {
    error::register(m)?;
    m.add_class::<scenario::PyScenario>()?;
    m.add_class::<scenario::PyData>()?;
    m.add_class::<scenario::PyCalibration>()?;
    m.add_class::<scenario::PyRun>()?;
    m.add_class::<handeye::HandEyeResult>()?;
    m.add_function(wrap_pyfunction!(scenario::load_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(handeye::handeye, m)?)?;
    m.add_function(wrap_pyfunction!(study::study, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
