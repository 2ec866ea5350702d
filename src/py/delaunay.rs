//! Bindings for [`crate::geometry::delaunay`]: `_core.delaunay(points, merge_duplicates)`
//! returns a frozen `Triangulation` whose methods hand the flat arrays to numpy.
//! The triangulation, point location and edge extraction run with the GIL released.

use std::sync::Arc;

use numpy::ndarray::{Array2, ArrayView1, ArrayView2};
use numpy::prelude::*;
use numpy::{PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;

use super::convert::{as_points, frozen_view, usize_to_numpy};
use crate::geometry::delaunay::{DuplicatePolicy, Triangulation, NONE};

/// `usize` index to numpy `intp`, [`NONE`] to −1.
#[allow(clippy::cast_possible_wrap)]
#[inline]
fn to_intp(x: usize) -> isize {
    if x == NONE {
        -1
    } else {
        x as isize
    }
}

/// `(m, K)` intp array from rows of indices.
pub(super) fn rows_to_numpy<'py, const K: usize>(
    py: Python<'py>,
    rows: &[[usize; K]],
) -> Bound<'py, PyArray2<isize>> {
    let flat: Vec<isize> = rows.iter().flat_map(|r| r.map(to_intp)).collect();
    Array2::from_shape_vec((rows.len(), K), flat)
        .expect("length is rows * K")
        .into_pyarray(py)
}

/// A 2D Delaunay triangulation (see `partdiff.Delaunay`).
#[pyclass(name = "Triangulation", module = "partdiff._core", frozen)]
pub struct PyTriangulation {
    pub(super) inner: Arc<Triangulation>,
}

#[pymethods]
impl PyTriangulation {
    /// `(M, 3)` vertex indices, counter-clockwise.
    fn simplices<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<isize>> {
        rows_to_numpy(py, &self.inner.triangles)
    }

    /// `(M, 3)` neighbour triangles; `[t, j]` is opposite vertex `j`, −1 on the hull.
    fn neighbors<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<isize>> {
        rows_to_numpy(py, &self.inner.neighbors)
    }

    /// `(K,)` hull vertices, counter-clockwise.
    fn hull<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<isize>> {
        usize_to_numpy(py, self.inner.hull.clone())
    }

    /// `(N,)` representative of each point: a read-only view, no copy.
    fn merged<'py>(slf: &Bound<'py, Self>) -> Bound<'py, PyArray1<isize>> {
        frozen_view(slf, |t| {
            ArrayView1::from(bytemuck::cast_slice(&t.inner.merged))
        })
    }

    /// `(N, 2)` the input points (the triangulation's own copy): a read-only view.
    fn points<'py>(slf: &Bound<'py, Self>) -> Bound<'py, PyArray2<f64>> {
        frozen_view(slf, |t| {
            let p = &t.inner.points;
            ArrayView2::from_shape((p.len(), 2), p.as_flattened()).expect("length is 2 n")
        })
    }

    /// `(E, 2)` undirected edges, `i < j`, sorted.
    fn edges<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<isize>> {
        let e = py.detach(|| self.inner.edges());
        rows_to_numpy(py, &e)
    }

    /// `(indptr, indices)` CSR vertex adjacency.
    #[allow(clippy::type_complexity)]
    fn vertex_neighbor_vertices<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<isize>>, Bound<'py, PyArray1<isize>>) {
        let (indptr, indices) = py.detach(|| self.inner.vertex_neighbours());
        (usize_to_numpy(py, indptr), usize_to_numpy(py, indices))
    }

    /// `(Q,)` containing triangle of each `(Q, 2)` query point, −1 outside the hull.
    fn find_simplex<'py>(
        &self,
        py: Python<'py>,
        x: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<isize>>> {
        let q = as_points::<2>(&x)?;
        let tri = &self.inner;
        let out: Vec<isize> = py.detach(|| {
            let found = tri.find_simplices(q);
            found.into_iter().map(to_intp).collect()
        });
        Ok(out.into_pyarray(py))
    }

    /// `None` if every invariant holds, else the first violation.
    fn sanity_check(&self, py: Python<'_>) -> Option<String> {
        py.detach(|| self.inner.sanity_check().err())
    }
}

/// Delaunay triangulation of `(N, 2)` C-contiguous float64 points.
#[pyfunction]
#[pyo3(signature = (points, merge_duplicates = false))]
fn delaunay(
    py: Python<'_>,
    points: PyReadonlyArray2<'_, f64>,
    merge_duplicates: bool,
) -> PyResult<PyTriangulation> {
    let pts = as_points::<2>(&points)?;
    let policy = if merge_duplicates {
        DuplicatePolicy::Merge
    } else {
        DuplicatePolicy::Reject
    };
    let inner = py.detach(|| Triangulation::with_duplicates(pts, policy))?;
    Ok(PyTriangulation {
        inner: Arc::new(inner),
    })
}

/// Add the Delaunay bindings to the extension module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyTriangulation>()?;
    m.add_function(wrap_pyfunction!(delaunay, m)?)?;
    Ok(())
}
