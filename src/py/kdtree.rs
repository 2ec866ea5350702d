//! Bindings of the kd-tree: `KDTree` (dimension 1, 2 or 3) and `local_h`.

use numpy::prelude::*;
use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use super::convert::{as_points, as_slice, to_isize, usize_to_numpy};
use crate::geometry::kdtree::{self, KdTree, Metric};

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
    D4(KdTree<4>),
    D5(KdTree<5>),
    D6(KdTree<6>),
}

/// Largest dimension of a `KDTree`.
const MAX_DIM: usize = 6;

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
            Tree::D4($t) => {
                #[allow(dead_code)]
                const D: usize = 4;
                $body
            }
            Tree::D5($t) => {
                #[allow(dead_code)]
                const D: usize = 5;
                $body
            }
            Tree::D6($t) => {
                #[allow(dead_code)]
                const D: usize = 6;
                $body
            }
        }
    };
}

/// Dispatch on two trees of the same dimension (`$t`, `$u`), or fail.
macro_rules! dispatch2 {
    ($a:expr, $b:expr, $t:ident, $u:ident, $body:expr) => {
        match ($a, $b) {
            (Tree::D1($t), Tree::D1($u)) => {
                const D: usize = 1;
                $body
            }
            (Tree::D2($t), Tree::D2($u)) => {
                const D: usize = 2;
                $body
            }
            (Tree::D3($t), Tree::D3($u)) => {
                const D: usize = 3;
                $body
            }
            (Tree::D4($t), Tree::D4($u)) => {
                const D: usize = 4;
                $body
            }
            (Tree::D5($t), Tree::D5($u)) => {
                const D: usize = 5;
                $body
            }
            (Tree::D6($t), Tree::D6($u)) => {
                const D: usize = 6;
                $body
            }
            _ => Err(PyValueError::new_err(
                "the two trees must have the same dimension",
            )),
        }
    };
}

fn build<const D: usize>(
    py: Python<'_>,
    points: &PyReadonlyArray2<'_, f64>,
    leafsize: usize,
) -> PyResult<KdTree<D>> {
    let p = as_points::<D>(points)?;
    Ok(py.detach(|| KdTree::build(p, leafsize))?)
}

/// kd-tree over `(n, d)` points, `d` in {1, 2, 3}; see `partdiff.KDTree`.
#[pyclass(name = "KDTree", module = "partdiff._core", frozen)]
pub struct PyKdTree {
    tree: Tree,
    /// Per-axis period (scipy's `boxsize`), 0 for an open axis.
    period: Vec<f64>,
}

impl PyKdTree {
    /// The metric of exponent `p` with this tree's periods.
    fn metric<const D: usize>(&self, p: f64) -> PyResult<Metric<D>> {
        let mut period = [0.0; D];
        period.copy_from_slice(&self.period);
        Ok(Metric::new(p, period)?)
    }
}

/// Whether the fast Euclidean batch searches apply.
fn plain(metric_is_plain: bool, eps: f64) -> bool {
    metric_is_plain && eps == 0.0
}

type IdxArray1<'py> = Bound<'py, PyArray1<isize>>;
type IdxArray2<'py> = Bound<'py, PyArray2<isize>>;

#[pymethods]
impl PyKdTree {
    #[new]
    #[pyo3(signature = (points, leafsize = 16, boxsize = None))]
    fn new(
        py: Python<'_>,
        points: PyReadonlyArray2<'_, f64>,
        leafsize: usize,
        boxsize: Option<Vec<f64>>,
    ) -> PyResult<Self> {
        let d = points.shape()[1];
        let tree = match d {
            1 => Tree::D1(build(py, &points, leafsize)?),
            2 => Tree::D2(build(py, &points, leafsize)?),
            3 => Tree::D3(build(py, &points, leafsize)?),
            4 => Tree::D4(build(py, &points, leafsize)?),
            5 => Tree::D5(build(py, &points, leafsize)?),
            6 => Tree::D6(build(py, &points, leafsize)?),
            d => {
                return Err(PyValueError::new_err(format!(
                    "points must have 1 to {MAX_DIM} columns, got {d}"
                )))
            }
        };
        let period = boxsize.unwrap_or_else(|| vec![0.0; d]);
        if period.len() != d {
            return Err(PyValueError::new_err(format!(
                "boxsize must have one entry per dimension ({d}), got {}",
                period.len()
            )));
        }
        // finite and >= 0; the data range [0, L) is checked in Python
        if let Some(i) = period.iter().position(|l| !(l.is_finite() && *l >= 0.0)) {
            return Err(PyValueError::new_err(format!(
                "boxsize must be finite and >= 0, got {} on axis {i}",
                period[i]
            )));
        }
        Ok(Self { tree, period })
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

    /// Per-axis periods (0: open axis).
    #[getter]
    fn boxsize(&self) -> Vec<f64> {
        self.period.clone()
    }

    /// k nearest neighbours: `(d, i)` of shape `(len(x), min(k, n))`; missing are
    /// `(inf, n)` (the Python layer pads the columns beyond `n`). Minkowski exponent `p`,
    /// approximation `eps`.
    #[pyo3(signature = (x, k, distance_upper_bound, workers, p = 2.0, eps = 0.0))]
    fn query<'py>(
        &self,
        py: Python<'py>,
        x: PyReadonlyArray2<'py, f64>,
        k: usize,
        distance_upper_bound: f64,
        workers: isize,
        p: f64,
        eps: f64,
    ) -> PyResult<(Bound<'py, PyArray2<f64>>, IdxArray2<'py>)> {
        let m = x.shape()[0];
        let k = k.min(dispatch!(&self.tree, t, t.len()));
        if m.checked_mul(k).is_none_or(|s| s > isize::MAX as usize / 8) {
            return Err(pyo3::exceptions::PyMemoryError::new_err(format!(
                "output of {m} x {k} neighbours is too large"
            )));
        }
        check_eps(eps)?;
        let (d, i) = dispatch!(&self.tree, t, {
            let q = as_points::<D>(&x)?;
            let metric = self.metric::<D>(p)?;
            py.detach(|| {
                with_workers(workers, || {
                    if plain(metric.is_plain_euclidean(), eps) {
                        t.knn_batch_bounded(q, k, distance_upper_bound)
                    } else {
                        t.knn_with(q, k, distance_upper_bound, &metric, eps)
                    }
                })
            })?
        });
        Ok((
            d.into_pyarray(py).reshape([m, k])?,
            to_isize(i).into_pyarray(py).reshape([m, k])?,
        ))
    }

    /// Radius neighbour lists `(indptr, indices)`, one radius per query; Minkowski
    /// exponent `p`, approximation `eps`.
    #[pyo3(signature = (x, r, workers, p = 2.0, eps = 0.0))]
    fn query_radius<'py>(
        &self,
        py: Python<'py>,
        x: PyReadonlyArray2<'py, f64>,
        r: PyReadonlyArray1<'py, f64>,
        workers: isize,
        p: f64,
        eps: f64,
    ) -> PyResult<(IdxArray1<'py>, Bound<'py, PyAny>)> {
        let radii = check_radii(&x, &r)?;
        check_eps(eps)?;
        // int32 indices below 2^31 points (as scipy.sparse does): half the output memory
        let (indptr, indices) = dispatch!(&self.tree, t, {
            let q = as_points::<D>(&x)?;
            let metric = self.metric::<D>(p)?;
            let fast = plain(metric.is_plain_euclidean(), eps);
            if t.len() <= i32::MAX as usize {
                let (p, i) = py.detach(|| {
                    with_workers(workers, || {
                        if fast {
                            t.try_within_batch::<u32>(q, radii)
                        } else {
                            t.within_with::<u32>(q, radii, &metric, eps)
                        }
                    })
                })??;
                let i: Vec<i32> = bytemuck::allocation::cast_vec(i);
                (p, i.into_pyarray(py).into_any())
            } else {
                let (p, i) = py.detach(|| {
                    with_workers(workers, || {
                        if fast {
                            t.try_within_batch::<usize>(q, radii)
                        } else {
                            t.within_with::<usize>(q, radii, &metric, eps)
                        }
                    })
                })??;
                (p, usize_to_numpy(py, i).into_any())
            }
        });
        Ok((usize_to_numpy(py, indptr), indices))
    }

    /// Number of points within `r[a]` of each query (no lists are built).
    #[pyo3(signature = (x, r, workers, p = 2.0, eps = 0.0))]
    fn count_radius<'py>(
        &self,
        py: Python<'py>,
        x: PyReadonlyArray2<'py, f64>,
        r: PyReadonlyArray1<'py, f64>,
        workers: isize,
        p: f64,
        eps: f64,
    ) -> PyResult<IdxArray1<'py>> {
        let radii = check_radii(&x, &r)?;
        check_eps(eps)?;
        let c = dispatch!(&self.tree, t, {
            let q = as_points::<D>(&x)?;
            let metric = self.metric::<D>(p)?;
            py.detach(|| with_workers(workers, || t.count_within_with(q, radii, &metric, eps)))?
        });
        Ok(usize_to_numpy(py, c))
    }

    /// Every pair `i < j` within `r`, `(m, 2)` intp, sorted.
    #[pyo3(signature = (r, workers, p = 2.0, eps = 0.0))]
    fn query_pairs<'py>(
        &self,
        py: Python<'py>,
        r: f64,
        workers: isize,
        p: f64,
        eps: f64,
    ) -> PyResult<IdxArray2<'py>> {
        check_eps(eps)?;
        let pairs = dispatch!(&self.tree, t, {
            let metric = self.metric::<D>(p)?;
            py.detach(|| with_workers(workers, || t.pairs_within(r, &metric, eps)))?
        });
        let m = pairs.len();
        to_isize(pairs.into_flattened())
            .into_pyarray(py)
            .reshape([m, 2])
    }

    /// `(i, j, d)` for every point `i` of this tree and `j` of `other` with
    /// `d = dist(i, j) <= r`, sorted by `(i, j)`.
    #[allow(clippy::type_complexity)]
    #[pyo3(signature = (other, r, workers, p = 2.0))]
    fn sparse_distance_matrix<'py>(
        &self,
        py: Python<'py>,
        other: &PyKdTree,
        r: f64,
        workers: isize,
        p: f64,
    ) -> PyResult<(IdxArray1<'py>, IdxArray1<'py>, Bound<'py, PyArray1<f64>>)> {
        self.check_same_periods(other)?;
        let out = dispatch2!(&self.tree, &other.tree, t, u, {
            let metric = self.metric::<D>(p)?;
            py.detach(|| with_workers(workers, || t.sparse_distances(u, r, &metric)))
        })??;
        let mut i = Vec::with_capacity(out.len());
        let mut j = Vec::with_capacity(out.len());
        let mut v = Vec::with_capacity(out.len());
        for (a, b, d) in out {
            i.push(a);
            j.push(b);
            v.push(d);
        }
        Ok((
            usize_to_numpy(py, i),
            usize_to_numpy(py, j),
            v.into_pyarray(py),
        ))
    }

    /// Weighted pair counts per radius bin: for sorted distinct `radii`, entry `u` sums
    /// `w_x w_y` over pairs `(x in self, y in other)` with distance in
    /// `(radii[u - 1], radii[u]]`. `None` weights count 1 per point.
    #[pyo3(signature = (other, radii, workers, p = 2.0, w_self = None, w_other = None))]
    fn count_neighbors<'py>(
        &self,
        py: Python<'py>,
        other: &PyKdTree,
        radii: PyReadonlyArray1<'py, f64>,
        workers: isize,
        p: f64,
        w_self: Option<PyReadonlyArray1<'py, f64>>,
        w_other: Option<PyReadonlyArray1<'py, f64>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.check_same_periods(other)?;
        let rs = as_slice(&radii)?;
        if rs.iter().any(|r| r.is_nan()) || rs.windows(2).any(|w| w[0] >= w[1]) {
            return Err(PyValueError::new_err(
                "radii must be sorted, distinct and not NaN",
            ));
        }
        let ws = w_self.as_ref().map(as_slice).transpose()?;
        let wo = w_other.as_ref().map(as_slice).transpose()?;
        if ws.is_some_and(|w| w.len() != self.n()) || wo.is_some_and(|w| w.len() != other.n()) {
            return Err(PyValueError::new_err(
                "weights must have one entry per point of their tree",
            ));
        }
        let hist = dispatch2!(&self.tree, &other.tree, t, u, {
            let metric = self.metric::<D>(p)?;
            py.detach(|| {
                with_workers(workers, || {
                    let (a, b) = (t.node_weights(ws), u.node_weights(wo));
                    t.count_pairs(u, rs, &metric, &a, &b)
                })
            })
        })??;
        Ok(hist.into_pyarray(py))
    }

    /// Weight sums of every node in pre-order (scipy's `_build_weights`).
    fn build_weights<'py>(
        &self,
        py: Python<'py>,
        weights: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let w = as_slice(&weights)?;
        if w.len() != self.n() {
            return Err(PyValueError::new_err(format!(
                "weights must have one entry per point ({}), got {}",
                self.n(),
                w.len()
            )));
        }
        let out = dispatch!(&self.tree, t, {
            let nw = t.node_weights(Some(w));
            t.node_weights_preorder(&nw)
        });
        Ok(out.into_pyarray(py))
    }
}

impl PyKdTree {
    fn check_same_periods(&self, other: &PyKdTree) -> PyResult<()> {
        if self.period == other.period {
            Ok(())
        } else {
            Err(PyValueError::new_err(format!(
                "the two trees must have the same boxsize, got {:?} and {:?}",
                self.period, other.period
            )))
        }
    }
}

fn check_eps(eps: f64) -> PyResult<()> {
    if eps.is_finite() && eps >= 0.0 {
        Ok(())
    } else {
        Err(PyValueError::new_err(format!(
            "eps must be finite and >= 0, got {eps}"
        )))
    }
}

/// One finite, non-negative radius per query.
fn check_radii<'a>(
    x: &PyReadonlyArray2<'_, f64>,
    r: &'a PyReadonlyArray1<'_, f64>,
) -> PyResult<&'a [f64]> {
    let radii = as_slice(r)?;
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
    Ok(radii)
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
