//! The only place that knows about Python exceptions.

use crate::Error;
use numpy::IntoPyArray;
use pyo3::exceptions::{PyMemoryError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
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
    "Max-ent nodes without a solution; `.nodes` lists them and `.status` their status codes."
);

impl From<Error> for PyErr {
    fn from(e: Error) -> PyErr {
        let msg = e.to_string();
        match e {
            // exhaustive on purpose: a new variant forces a decision here
            Error::InvalidInput(_)
            | Error::NonFinite { .. }
            | Error::TooFewPoints { .. }
            | Error::AtPoint { .. } => PyValueError::new_err(msg),
            Error::Collinear { .. } | Error::Duplicate { .. } => GeometryError::new_err(msg),
            Error::Infeasible { nodes, status, .. } => {
                let err = ConvergenceError::new_err(msg);
                Python::attach(|py| {
                    let value = err.value(py);
                    let nodes: Vec<isize> = nodes.into_iter().map(|v| v as isize).collect();
                    // setting attributes on a fresh exception instance cannot fail short
                    // of memory exhaustion; the message is kept either way
                    let _ = value.setattr("nodes", nodes.into_pyarray(py));
                    let _ = value.setattr("status", status.into_pyarray(py));
                });
                err
            }
            Error::Singular(_) => PyRuntimeError::new_err(msg),
            Error::OutOfMemory { .. } => PyMemoryError::new_err(msg),
        }
    }
}
