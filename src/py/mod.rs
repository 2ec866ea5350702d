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
mod particles;
mod sim;
mod sph;
mod voronoi;

use pyo3::prelude::*;

/// The extension module.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("GeometryError", py.get_type::<errors::GeometryError>())?;
    m.add(
        "ConvergenceError",
        py.get_type::<errors::ConvergenceError>(),
    )?;
    fem::register(m)?;
    kdtree::register(m)?;
    delaunay::register(m)?;
    maxent::register(m)?;
    voronoi::register(m)?;
    sph::register(m)?;
    particles::register(m)?;
    sim::register(m)?;
    Ok(())
}
