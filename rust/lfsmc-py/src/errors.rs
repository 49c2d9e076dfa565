//! The one place where the core's error enum becomes Python exceptions. The exception
//! classes live in `lfsmc/errors.py` (so pure-Python code raises the same ones).

use lfsmc_core::Error;
use pyo3::PyErr;
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError};

pyo3::import_exception!(lfsmc.errors, ScenarioError);
pyo3::import_exception!(lfsmc.errors, SimulationError);
pyo3::import_exception!(lfsmc.errors, CoincidentFrontPointsError);

/// The core's error as a Python exception (orphan rule: a function, not `From`).
pub fn to_py(err: Error) -> PyErr {
    let msg = err.to_string();
    match err {
        Error::InvalidParameter { .. } | Error::Parse(_) => ScenarioError::new_err(msg),
        Error::CoincidentFrontPoints { .. } => CoincidentFrontPointsError::new_err(msg),
        Error::NonFinite { .. } => SimulationError::new_err(msg),
        Error::Interrupted { .. } => PyKeyboardInterrupt::new_err(msg),
        _ => PyRuntimeError::new_err(msg),
    }
}

/// A short, stable name for how a run ended early (the `error_kind` of records and sweeps).
pub fn kind(err: &Error) -> &'static str {
    match err {
        Error::InvalidParameter { .. } | Error::Parse(_) => "invalid",
        Error::CoincidentFrontPoints { .. } => "coincident",
        Error::NonFinite { .. } => "non-finite",
        Error::Interrupted { .. } => "interrupted",
        _ => "error",
    }
}
