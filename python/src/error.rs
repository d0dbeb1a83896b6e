//! The library's errors as Python exceptions: one base class, `armcal.ArmcalError`, and one
//! subclass per kind, each carrying the library's own message (file, line, key or column).

use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;

create_exception!(
    armcal,
    ArmcalError,
    PyException,
    "Base class of every error armcal raises; the message is the library's."
);
create_exception!(
    armcal,
    ScenarioError,
    ArmcalError,
    "A scenario file that cannot be read or built (the message names file, line and key)."
);
create_exception!(
    armcal,
    DataError,
    ArmcalError,
    "A data file or data arrays that cannot be read (the message names line and column)."
);
create_exception!(
    armcal,
    CalibrationError,
    ArmcalError,
    "A simulation or solve that failed (a solver refusing the data, an unknown solver)."
);
create_exception!(
    armcal,
    HandEyeError,
    ArmcalError,
    "Hand-eye calibration from pose pairs failed (bad poses, degenerate motions)."
);
create_exception!(
    armcal,
    StudyError,
    ArmcalError,
    "A comparison study that could not run or write its files."
);

/// Everything the binding can fail with.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Scenario(#[from] armcal::scenario::ScenarioError),
    #[error(transparent)]
    Data(#[from] armcal::scenario::DataFileError),
    #[error(transparent)]
    Pipeline(#[from] armcal::pipeline::PipelineError),
    #[error(transparent)]
    Registry(#[from] armcal::problem::RegistryError),
    #[error(transparent)]
    HandEye(#[from] armcal::handeye::HandEyeError),
    #[error(transparent)]
    Study(#[from] armcal_study::StudyError),
    /// The library's message for data given as arrays, with the rows named.
    #[error("{0}")]
    Arrays(String),
    /// A Python argument of the wrong shape or value (a `ValueError`).
    #[error("{0}")]
    Argument(String),
    /// Anything else the study runner or the thread pool reports.
    #[error("{0}")]
    Other(String),
}

impl From<Error> for PyErr {
    fn from(e: Error) -> PyErr {
        let message = e.to_string();
        match e {
            Error::Scenario(_) => ScenarioError::new_err(message),
            Error::Data(_) | Error::Arrays(_) => DataError::new_err(message),
            Error::Pipeline(_) | Error::Registry(_) => CalibrationError::new_err(message),
            Error::HandEye(_) => HandEyeError::new_err(message),
            Error::Study(_) | Error::Other(_) => StudyError::new_err(message),
            Error::Argument(_) => PyValueError::new_err(message),
        }
    }
}

/// A `ValueError` with this message.
pub fn argument(message: impl Into<String>) -> Error {
    Error::Argument(message.into())
}

/// Registers the exception classes on the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("ArmcalError", py.get_type::<ArmcalError>())?;
    m.add("ScenarioError", py.get_type::<ScenarioError>())?;
    m.add("DataError", py.get_type::<DataError>())?;
    m.add("CalibrationError", py.get_type::<CalibrationError>())?;
    m.add("HandEyeError", py.get_type::<HandEyeError>())?;
    m.add("StudyError", py.get_type::<StudyError>())?;
    Ok(())
}
