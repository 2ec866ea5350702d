//! Bindings of the Voronoi dual (`crate::geometry::voronoi`) and the Voronoi-particle operators
//! (`crate::operators::voronoi`). The triangulation is an input: the Python layer triangulates.

use numpy::prelude::*;
use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use super::convert::{as_mask, as_points, as_triangles, csr_to_py, CsrParts};
use crate::geometry::delaunay::Triangulation;
use crate::geometry::voronoi::{
    periodic_extension, Dual, PeriodicExtension, PeriodicOutcome, Rect,
};
use crate::operators::voronoi as ops;

fn rect(b: (f64, f64, f64, f64)) -> Rect {
    Rect::new(b.0, b.1, b.2, b.3)
}

fn vec2_to_py<'py>(py: Python<'py>, v: &[[f64; 2]]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    PyArray1::from_slice(py, v.as_flattened()).reshape([v.len(), 2])
}

/// Ghost images of points in a periodic rectangle (see `crate::geometry::voronoi::periodic`).
#[pyclass(name = "PeriodicExtension", module = "partdiff._core", frozen)]
pub struct PyPeriodicExtension(PeriodicExtension);

#[pymethods]
impl PyPeriodicExtension {
    #[new]
    #[pyo3(signature = (points, period, margin))]
    fn new(
        py: Python<'_>,
        points: PyReadonlyArray2<'_, f64>,
        period: (f64, f64, f64, f64),
        margin: f64,
    ) -> PyResult<Self> {
        let pts = as_points::<2>(&points)?;
        Ok(Self(py.detach(|| {
            periodic_extension(pts, rect(period), margin)
        })?))
    }

    /// Originals then ghosts, `(M, 2)`.
    #[getter]
    fn points<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        vec2_to_py(py, &self.0.points)
    }

    /// Index of the original behind every point, `(M,)`.
    #[getter]
    fn origin<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<isize>> {
        super::convert::usize_to_numpy(py, self.0.origin.clone())
    }

    /// The margin covered by the ghosts on every side (the smaller of `margins`).
    #[getter]
    fn margin(&self) -> f64 {
        self.0.margin()
    }

    /// The margins covered by the ghosts along x and y.
    #[getter]
    fn margins(&self) -> (f64, f64) {
        (self.0.margins[0], self.0.margins[1])
    }

    /// Smallest margin for which `triangles` gives exact periodic cells (`inf` if an
    /// original lies on the hull of the extended set).
    fn margin_needed(
        &self,
        py: Python<'_>,
        triangles: PyReadonlyArray2<'_, isize>,
    ) -> PyResult<f64> {
        let tri = as_triangles(&triangles, "triangles")?;
        Ok(py.detach(|| self.0.margin_needed(&tri))?)
    }
}

/// The Voronoi dual and its operators (`crate::geometry::voronoi::Dual`).
#[pyclass(name = "VoronoiDual", module = "partdiff._core", frozen)]
pub struct PyDual(Dual);

#[pymethods]
impl PyDual {
    /// Dual with cells clipped to `box = (x0, y0, x1, y1)`.
    #[staticmethod]
    fn from_box(
        py: Python<'_>,
        points: PyReadonlyArray2<'_, f64>,
        triangles: PyReadonlyArray2<'_, isize>,
        r#box: (f64, f64, f64, f64),
    ) -> PyResult<Self> {
        let pts = as_points::<2>(&points)?;
        let tri = as_triangles(&triangles, "triangles")?;
        Ok(Self(py.detach(|| Dual::from_box(pts, &tri, rect(r#box)))?))
    }

    /// Dual with cells clipped to `box`, triangulating `points` with partdiff's Delaunay
    /// here (no triangle hand-over; duplicates raise `GeometryError`).
    #[staticmethod]
    fn from_points_box(
        py: Python<'_>,
        points: PyReadonlyArray2<'_, f64>,
        r#box: (f64, f64, f64, f64),
    ) -> PyResult<Self> {
        let pts = as_points::<2>(&points)?;
        Ok(Self(py.detach(|| {
            let tri = Triangulation::new(pts)?;
            Dual::from_triangulation(&tri, rect(r#box))
        })?))
    }

    /// Periodic dual of `points` in the period `box`: ghost images, partdiff's Delaunay
    /// and the margin loop all in Rust (`Dual::periodic`).
    #[staticmethod]
    fn from_points_periodic(
        py: Python<'_>,
        points: PyReadonlyArray2<'_, f64>,
        r#box: (f64, f64, f64, f64),
    ) -> PyResult<Self> {
        let pts = as_points::<2>(&points)?;
        Ok(Self(py.detach(|| Dual::periodic(pts, rect(r#box)))?))
    }

    /// Periodic dual of the originals of `ext` from the triangles of `ext.points`.
    #[staticmethod]
    fn from_periodic(
        py: Python<'_>,
        ext: &PyPeriodicExtension,
        triangles: PyReadonlyArray2<'_, isize>,
    ) -> PyResult<Self> {
        let tri = as_triangles(&triangles, "triangles")?;
        Ok(Self(py.detach(|| Dual::from_periodic(&ext.0, &tri))?))
    }

    /// `(dual, needed)`: the periodic dual, or `None` with the margin needed when the ghost
    /// margin of `ext` is too small for `triangles`.
    #[staticmethod]
    fn try_periodic(
        py: Python<'_>,
        ext: &PyPeriodicExtension,
        triangles: PyReadonlyArray2<'_, isize>,
    ) -> PyResult<(Option<Self>, f64)> {
        let tri = as_triangles(&triangles, "triangles")?;
        Ok(match py.detach(|| Dual::try_from_periodic(&ext.0, &tri))? {
            PeriodicOutcome::Dual(d) => (Some(Self(*d)), ext.0.margin()),
            PeriodicOutcome::MarginTooSmall { needed } => (None, needed[0].max(needed[1])),
        })
    }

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

/// Voronoi-particle operators of the box-closed dual of `points`, built on Hilbert
/// labels inside (`crate::operators::voronoi::BoxOperators`) and returned in the caller's:
/// `which` is `"gradient"` or `"divergence"` (two matrices), `"divgrad"` or
/// `"covolume"` (one). Rows of `boundary` particles are empty.
#[pyfunction]
#[pyo3(signature = (points, r#box, which, boundary = None))]
fn voronoi_box_operators<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'_, f64>,
    r#box: (f64, f64, f64, f64),
    which: &str,
    boundary: Option<PyReadonlyArray1<'_, bool>>,
) -> PyResult<Vec<CsrParts<'py>>> {
    let pts = as_points::<2>(&points)?;
    let mask = as_mask(&boundary)?;
    if !matches!(which, "gradient" | "divergence" | "divgrad" | "covolume") {
        return Err(PyValueError::new_err(format!(
            "unknown Voronoi operator {which:?}"
        )));
    }
    let mats = py.detach(|| -> crate::Result<Vec<crate::linalg::sparse::Csr>> {
        let mut box_ops = ops::BoxOperators::new(pts, rect(r#box))?;
        if let Some(m) = mask {
            box_ops.set_empty_rows(m)?;
        }
        Ok(match which {
            "gradient" => box_ops.gradient().into(),
            "divergence" => box_ops.divergence().into(),
            "divgrad" => vec![box_ops.divgrad()],
            _ => vec![box_ops.covolume_laplacian()],
        })
    })?;
    Ok(mats.into_iter().map(|m| csr_to_py(py, m)).collect())
}

/// Register the classes and functions.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(voronoi_box_operators, m)?)?;
    m.add_class::<PyDual>()?;
    m.add_class::<PyPeriodicExtension>()?;
    Ok(())
}
