//! Bindings of the Voronoi dual (`crate::geometry::voronoi`) and the Voronoi-particle operators
//! (`crate::operators::voronoi`). A `VoronoiDual` is handed out by a `ParticleSet`
//! (`src/py/particles.rs`), which builds and keeps it.

use std::sync::Arc;

use numpy::prelude::*;
use numpy::{PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;

use super::convert::as_points;
use crate::geometry::delaunay::Triangulation;
use crate::geometry::voronoi::diagram::{box_cell_polygons, periodic_cell_polygons, Diagram};
use crate::geometry::voronoi::Rect;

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

/// `usize` index to intp, the "none" sentinel to −1.
#[allow(clippy::cast_possible_wrap)]
fn intp_or_minus_one(x: usize) -> isize {
    if x == usize::MAX {
        -1
    } else {
        x as isize
    }
}

fn rect(b: (f64, f64, f64, f64)) -> Rect {
    Rect::new(b.0, b.1, b.2, b.3)
}

pub(super) type CellsCsr<'py> = (Bound<'py, PyArray1<isize>>, Bound<'py, PyArray2<f64>>);

/// The unbounded Voronoi diagram of `points` in scipy's layout
/// (`crate::geometry::voronoi::diagram`): `(vertices (V, 2), ridge_points (R, 2),
/// ridge_vertices (R, 2), region_ptr (N + 1,), region_vertices)`, −1 at infinity.
#[allow(clippy::type_complexity)]
#[pyfunction]
fn voronoi_diagram<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'_, f64>,
) -> PyResult<(
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<isize>>,
    Bound<'py, PyArray2<isize>>,
    Bound<'py, PyArray1<isize>>,
    Bound<'py, PyArray1<isize>>,
)> {
    let pts = as_points::<2>(&points)?;
    let d =
        py.detach(|| -> crate::Result<Diagram> { Ok(Diagram::new(&Triangulation::new(pts)?)) })?;
    let nr = d.ridge_points.len();
    let flat = |v: &[[usize; 2]]| -> Vec<isize> {
        v.as_flattened()
            .iter()
            .map(|&x| intp_or_minus_one(x))
            .collect()
    };
    let reg: Vec<isize> = d
        .region_vertices
        .iter()
        .map(|&x| intp_or_minus_one(x))
        .collect();
    Ok((
        vec2_to_py(py, &d.vertices)?,
        flat(&d.ridge_points).into_pyarray(py).reshape([nr, 2])?,
        flat(&d.ridge_vertices).into_pyarray(py).reshape([nr, 2])?,
        super::convert::usize_to_numpy(py, d.region_ptr),
        reg.into_pyarray(py),
    ))
}

/// Cell polygons `(indptr, vertices (K, 2))` of `points` clipped to `box`.
#[pyfunction]
fn voronoi_box_cells<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'_, f64>,
    r#box: (f64, f64, f64, f64),
) -> PyResult<CellsCsr<'py>> {
    let pts = as_points::<2>(&points)?;
    let (ptr, verts) = py.detach(|| box_cell_polygons(pts, rect(r#box)))?;
    Ok((
        super::convert::usize_to_numpy(py, ptr),
        vec2_to_py(py, &verts)?,
    ))
}

/// Periodic cell polygons `(indptr, vertices (K, 2))` of `points` in `period`.
#[pyfunction]
fn voronoi_periodic_cells<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'_, f64>,
    period: (f64, f64, f64, f64),
) -> PyResult<CellsCsr<'py>> {
    let pts = as_points::<2>(&points)?;
    let (ptr, verts) = py.detach(|| periodic_cell_polygons(pts, rect(period)))?;
    Ok((
        super::convert::usize_to_numpy(py, ptr),
        vec2_to_py(py, &verts)?,
    ))
}

/// Register the classes and functions.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(voronoi_diagram, m)?)?;
    m.add_function(wrap_pyfunction!(voronoi_box_cells, m)?)?;
    m.add_function(wrap_pyfunction!(voronoi_periodic_cells, m)?)?;
    m.add_class::<PyDual>()?;
    Ok(())
}
