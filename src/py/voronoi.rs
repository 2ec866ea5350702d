//! Bindings of the Voronoi dual (`crate::geometry::voronoi`) and the Voronoi-particle operators
//! (`crate::operators::voronoi`). A `VoronoiDual` is handed out by a `ParticleSet`
//! (`src/py/particles.rs`), which builds and keeps it.

use std::sync::Arc;

use numpy::prelude::*;
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

use super::convert::{csr_to_py, CsrParts};
use crate::geometry::voronoi::Dual;
use crate::operators::voronoi as ops;

fn vec2_to_py<'py>(py: Python<'py>, v: &[[f64; 2]]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    PyArray1::from_slice(py, v.as_flattened()).reshape([v.len(), 2])
}

/// The Voronoi dual and its operators in the caller's labels (`crate::geometry::voronoi::Dual`).
#[pyclass(name = "VoronoiDual", module = "partdiff._core", frozen)]
pub struct PyDual(pub(super) Arc<Dual>);

#[pymethods]
impl PyDual {
    /// Number of cells.
    #[getter]
    fn n(&self) -> usize {
        self.0.n
    }

    /// Cell areas `(N,)`.
    #[getter]
    fn areas<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.0.areas)
    }

    /// Edges `(E, 2)`.
    #[getter]
    fn edges<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<isize>>> {
        // one pass straight to intp (no intermediate usize copy)
        #[allow(clippy::cast_possible_wrap)]
        let flat: Vec<isize> = self
            .0
            .edges
            .as_flattened()
            .iter()
            .map(|&x| x as isize)
            .collect();
        flat.into_pyarray(py).reshape([self.0.edges.len(), 2])
    }

    /// Face lengths `(E,)`.
    #[getter]
    fn face_lengths<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.0.face_lengths)
    }

    /// Face midpoints `(E, 2)`.
    #[getter]
    fn face_midpoints<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        vec2_to_py(py, &self.0.face_midpoints)
    }

    /// Unit vectors `(E, 2)`.
    #[getter]
    fn unit_vectors<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        vec2_to_py(py, &self.0.unit_vectors)
    }

    /// Distances `(E,)`.
    #[getter]
    fn distances<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.0.distances)
    }

    /// `c_ab` `(E, 2)`.
    #[getter]
    fn c<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        vec2_to_py(py, &self.0.c)
    }

    /// Per cell Σ length × outward normal of its box-wall pieces `(N, 2)`.
    #[getter]
    fn wall_vectors<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        vec2_to_py(py, &self.0.wall_vectors)
    }

    /// `(dV/dr_x, dV/dr_y)` as CSR parts.
    fn volume_gradient<'py>(&self, py: Python<'py>) -> (CsrParts<'py>, CsrParts<'py>) {
        let [x, y] = py.detach(|| self.0.volume_gradient());
        (csr_to_py(py, x), csr_to_py(py, y))
    }

    /// Gradient `(Gx, Gy)`, eq. 5.2 (difference form).
    fn gradient<'py>(&self, py: Python<'py>) -> (CsrParts<'py>, CsrParts<'py>) {
        let [x, y] = py.detach(|| ops::gradient(&self.0));
        (csr_to_py(py, x), csr_to_py(py, y))
    }

    /// Divergence `(Dx, Dy)`, eq. 5.1.
    fn divergence<'py>(&self, py: Python<'py>) -> (CsrParts<'py>, CsrParts<'py>) {
        let [x, y] = py.detach(|| ops::divergence(&self.0));
        (csr_to_py(py, x), csr_to_py(py, y))
    }

    /// `Dx Gx + Dy Gy`.
    fn divgrad<'py>(&self, py: Python<'py>) -> CsrParts<'py> {
        csr_to_py(py, py.detach(|| ops::divgrad(&self.0)))
    }

    /// Covolume Laplacian.
    fn covolume_laplacian<'py>(&self, py: Python<'py>) -> CsrParts<'py> {
        csr_to_py(py, py.detach(|| ops::covolume_laplacian(&self.0)))
    }
}

/// Register the classes.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyDual>()?;
    Ok(())
}
