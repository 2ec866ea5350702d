//! Python bindings (`partdiff._core`): every `#[pyfunction]` / `#[pyclass]` lives
//! below this module and nowhere else. Each function validates, borrows the numpy
//! buffers, releases the GIL around the computation, and hands results back
//! without copying.

mod convert;
mod delaunay;
mod errors;
mod fem;
mod kdtree;
mod maxent;
mod sim;
mod sph;
mod voronoi;

use pyo3::prelude::*;

/// Sparse round trip used by the Python tests of the CSR hand-over.
#[pyfunction]
fn _csr_identity(py: Python<'_>, n: usize) -> convert::CsrParts<'_> {
    convert::csr_to_py(py, crate::linalg::sparse::Csr::diagonal(&vec![1.0; n]))
}

/// The extension module.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("GeometryError", py.get_type::<errors::GeometryError>())?;
    m.add(
        "ConvergenceError",
        py.get_type::<errors::ConvergenceError>(),
    )?;
    m.add_function(wrap_pyfunction!(_csr_identity, m)?)?;
    fem::register(m)?;
    kdtree::register(m)?;
    delaunay::register(m)?;
    maxent::register(m)?;
    voronoi::register(m)?;
    sph::register(m)?;
    sim::register(m)?;
    Ok(())
}
