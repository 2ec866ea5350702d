//! Bindings of the kd-tree: `KDTree` (dimension 1, 2 or 3) and `local_h`.

use numpy::prelude::*;
use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use super::convert::{as_points, as_slice, to_isize, usize_to_numpy};
use crate::geometry::kdtree::{self, KdTree};

/// Run `f` on the global rayon pool (`workers == -1`) or on a local pool of `workers`
/// threads (scipy's `workers` semantics).
pub(crate) fn with_workers<T: Send>(workers: isize, f: impl FnOnce() -> T + Send) -> PyResult<T> {
    match workers {
        -1 => Ok(f()),
        w if w >= 1 => {
            #[allow(clippy::cast_sign_loss)]
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(w as usize)
                .build()
                .map_err(|e| {
                    PyValueError::new_err(format!("cannot start {w} worker threads: {e}"))
                })?;
            Ok(pool.install(f))
        }
        w => Err(PyValueError::new_err(format!(
            "workers must be -1 (all cores) or >= 1, got {w}"
        ))),
    }
}

enum Tree {
    D1(KdTree<1>),
    D2(KdTree<2>),
    D3(KdTree<3>),
}

/// Dispatch on the tree's dimension with `$t: &KdTree<D>` and `D` in scope.
macro_rules! dispatch {
    ($tree:expr, $t:ident, $body:expr) => {
        match $tree {
            Tree::D1($t) => {
                #[allow(dead_code)]
                const D: usize = 1;
                $body
            }
            Tree::D2($t) => {
                #[allow(dead_code)]
                const D: usize = 2;
                $body
            }
            Tree::D3($t) => {
                #[allow(dead_code)]
                const D: usize = 3;
                $body
            }
        }
    };
}

/// kd-tree over `(n, d)` points, `d` in {1, 2, 3}; see `partdiff.KDTree`.
#[pyclass(name = "KDTree", module = "partdiff._core", frozen)]
pub struct PyKdTree {
    tree: Tree,
}

type IdxArray1<'py> = Bound<'py, PyArray1<isize>>;
type IdxArray2<'py> = Bound<'py, PyArray2<isize>>;

#[pymethods]
impl PyKdTree {
    #[new]
    #[pyo3(signature = (points, leafsize = 16))]
    fn new(py: Python<'_>, points: PyReadonlyArray2<'_, f64>, leafsize: usize) -> PyResult<Self> {
        let tree = match points.shape()[1] {
            1 => {
                let p = as_points::<1>(&points)?;
                Tree::D1(py.detach(|| KdTree::build(p, leafsize))?)
            }
            2 => {
                let p = as_points::<2>(&points)?;
                Tree::D2(py.detach(|| KdTree::build(p, leafsize))?)
            }
            3 => {
                let p = as_points::<3>(&points)?;
                Tree::D3(py.detach(|| KdTree::build(p, leafsize))?)
            }
            d => {
                return Err(PyValueError::new_err(format!(
                    "points must have 1, 2 or 3 columns, got {d}"
                )))
            }
        };
        Ok(Self { tree })
    }

    /// Number of points.
    #[getter]
    fn n(&self) -> usize {
        dispatch!(&self.tree, t, t.len())
    }

    /// Dimension.
    #[getter]
    fn m(&self) -> usize {
        dispatch!(&self.tree, _t, D)
    }

    /// A copy of the points, `(n, m)`, in their original order.
    fn data<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        dispatch!(&self.tree, t, {
            let n = t.len();
            t.points().into_flattened().into_pyarray(py).reshape([n, D])
        })
    }

    /// k nearest neighbours: `(d, i)` of shape `(len(x), min(k, n))`; missing are
    /// `(inf, n)` (the Python layer pads the columns beyond `n`).
    #[pyo3(signature = (x, k, distance_upper_bound, workers))]
    fn query<'py>(
        &self,
        py: Python<'py>,
        x: PyReadonlyArray2<'py, f64>,
        k: usize,
        distance_upper_bound: f64,
        workers: isize,
    ) -> PyResult<(Bound<'py, PyArray2<f64>>, IdxArray2<'py>)> {
        let m = x.shape()[0];
        let k = k.min(dispatch!(&self.tree, t, t.len()));
        if m.checked_mul(k).is_none_or(|s| s > isize::MAX as usize / 8) {
            return Err(pyo3::exceptions::PyMemoryError::new_err(format!(
                "output of {m} x {k} neighbours is too large"
            )));
        }
        let (d, i) = dispatch!(&self.tree, t, {
            let q = as_points::<D>(&x)?;
            py.detach(|| with_workers(workers, || t.knn_batch_bounded(q, k, distance_upper_bound)))?
        });
        Ok((
            d.into_pyarray(py).reshape([m, k])?,
            to_isize(i).into_pyarray(py).reshape([m, k])?,
        ))
    }

    /// Radius neighbour lists `(indptr, indices)`, one radius per query.
    #[pyo3(signature = (x, r, workers))]
    fn query_radius<'py>(
        &self,
        py: Python<'py>,
        x: PyReadonlyArray2<'py, f64>,
        r: PyReadonlyArray1<'py, f64>,
        workers: isize,
    ) -> PyResult<(IdxArray1<'py>, Bound<'py, PyAny>)> {
        let radii = as_slice(&r)?;
        if radii.len() != x.shape()[0] {
            return Err(PyValueError::new_err(format!(
                "r must be a scalar or have one radius per query ({}), got {}",
                x.shape()[0],
                radii.len()
            )));
        }
        if let Some(a) = radii.iter().position(|r| !(r.is_finite() && *r >= 0.0)) {
            return Err(PyValueError::new_err(format!(
                "r must be finite and >= 0, got r[{a}] = {}",
                radii[a]
            )));
        }
        // int32 indices below 2^31 points (as scipy.sparse does): half the output memory
        let (indptr, indices) = dispatch!(&self.tree, t, {
            let q = as_points::<D>(&x)?;
            if t.len() <= i32::MAX as usize {
                let (p, i) =
                    py.detach(|| with_workers(workers, || t.try_within_batch::<u32>(q, radii)))??;
                let i: Vec<i32> = bytemuck::allocation::cast_vec(i);
                (p, i.into_pyarray(py).into_any())
            } else {
                let (p, i) =
                    py.detach(|| with_workers(workers, || t.try_within_batch::<usize>(q, radii)))??;
                (p, usize_to_numpy(py, i).into_any())
            }
        });
        Ok((usize_to_numpy(py, indptr), indices))
    }
}

/// Distance from each point to its k-th nearest other point; see `partdiff.local_h`.
#[pyfunction]
#[pyo3(signature = (points, k, workers = -1))]
fn local_h<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    k: usize,
    workers: isize,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let h = match points.shape()[1] {
        1 => {
            let p = as_points::<1>(&points)?;
            py.detach(|| with_workers(workers, || kdtree::local_h(p, k)))??
        }
        2 => {
            let p = as_points::<2>(&points)?;
            py.detach(|| with_workers(workers, || kdtree::local_h(p, k)))??
        }
        3 => {
            let p = as_points::<3>(&points)?;
            py.detach(|| with_workers(workers, || kdtree::local_h(p, k)))??
        }
        d => {
            return Err(PyValueError::new_err(format!(
                "points must have 1, 2 or 3 columns, got {d}"
            )))
        }
    };
    Ok(h.into_pyarray(py))
}

/// Register `KDTree` and `local_h`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyKdTree>()?;
    m.add_function(wrap_pyfunction!(local_h, m)?)?;
    Ok(())
}
