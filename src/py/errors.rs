//! The only place that knows about Python exceptions.

use crate::Error;
use pyo3::exceptions::{PyMemoryError, PyRuntimeError, PyValueError};
use pyo3::PyErr;

pyo3::create_exception!(
    partdiff,
    GeometryError,
    PyValueError,
    "Input points admit no valid construction (collinear, duplicates)."
);
pyo3::create_exception!(
    partdiff,
    ConvergenceError,
    PyRuntimeError,
    "A max-ent node has no solution; `.nodes` lists the failed indices."
);

impl From<Error> for PyErr {
    fn from(e: Error) -> PyErr {
        let msg = e.to_string();
        match e {
            // exhaustive on purpose: a new variant forces a decision here
            Error::InvalidInput(_) | Error::NonFinite { .. } | Error::TooFewPoints { .. } => {
                PyValueError::new_err(msg)
            }
            Error::Collinear { .. } | Error::Duplicate { .. } => GeometryError::new_err(msg),
            Error::Infeasible { .. } | Error::NotConverged { .. } => ConvergenceError::new_err(msg),
            Error::Singular(_) => PyRuntimeError::new_err(msg),
            Error::OutOfMemory { .. } => PyMemoryError::new_err(msg),
        }
    }
}
