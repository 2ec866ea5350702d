//! Bindings of [`crate::particles::ParticleSet`]: the one particle set behind every
//! operator. It validates the points and the closure once, keeps the kd-tree, the local
//! spacing, neighbour lists, the Delaunay triangulation and the Voronoi dual, and hands
//! out the operator set-ups built on them (FEM mesh, SPH set-up, Voronoi operators).

use std::sync::RwLock;

use numpy::prelude::*;
use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use super::convert::{as_mask, as_points, as_slice, csr_to_py, usize_to_numpy, CsrParts};
use super::delaunay::PyTriangulation;
use super::fem::PyFemMesh;
use super::sph::{AnySph, PySph};
use super::voronoi::PyDual;
use crate::kernels::Kernel;
use crate::operators::fem::Mesh;
use crate::operators::sph::{Smoothing, Sph};
use crate::operators::voronoi as vops;
use crate::particles::{Domain, NeighbourLists, ParticleSet};
use crate::Error;

/// A particle set in 1, 2 or 3 dimensions.
pub(super) enum AnySet {
    D1(ParticleSet<1>),
    D2(ParticleSet<2>),
    D3(ParticleSet<3>),
}

/// Run `$body` with `$s` bound to the `ParticleSet<D>` inside (any dimension).
macro_rules! with_set {
    ($any:expr, $s:ident => $body:expr) => {
        match $any {
            AnySet::D1($s) => $body,
            AnySet::D2($s) => $body,
            AnySet::D3($s) => $body,
        }
    };
}

fn domain<const D: usize>(
    closure: Option<&str>,
    bounds: Option<&[f64]>,
) -> PyResult<Option<Domain<D>>> {
    let periodic = match closure {
        None => {
            if bounds.is_some() {
                return Err(PyValueError::new_err(
                    "box is only used with closure='box' or 'periodic' (closure is None)",
                ));
            }
            return Ok(None);
        }
        Some("box") => false,
        Some("periodic") => true,
        Some(other) => {
            return Err(PyValueError::new_err(format!(
                "closure must be None, 'box' or 'periodic', got {other:?}"
            )))
        }
    };
    let Some(b) = bounds else {
        return Err(PyValueError::new_err(format!(
            "closure={:?} needs box=(lo..., hi...) with {} numbers",
            closure.unwrap_or_default(),
            2 * D
        )));
    };
    if b.len() != 2 * D {
        return Err(PyValueError::new_err(format!(
            "box must be (lo..., hi...): {} numbers for {D}D points, got {}",
            2 * D,
            b.len()
        )));
    }
    let lo: [f64; D] = std::array::from_fn(|i| b[i]);
    let hi: [f64; D] = std::array::from_fn(|i| b[D + i]);
    Ok(Some(Domain::new(lo, hi, [periodic; D])?))
}

fn new_set<const D: usize>(
    py: Python<'_>,
    points: &PyReadonlyArray2<'_, f64>,
    closure: Option<&str>,
    bounds: Option<&[f64]>,
) -> PyResult<ParticleSet<D>> {
    let pts = as_points::<D>(points)?.to_vec();
    let dom = domain::<D>(closure, bounds)?;
    Ok(py.detach(|| ParticleSet::new(pts, dom))?)
}

type Lists<'py> = (Bound<'py, PyArray1<isize>>, Bound<'py, PyArray1<i32>>);

fn lists_to_py<'py>(py: Python<'py>, l: &NeighbourLists) -> Lists<'py> {
    #[allow(clippy::cast_possible_wrap)]
    let ix: Vec<i32> = l.indices.iter().map(|&b| b as i32).collect();
    (usize_to_numpy(py, l.indptr.clone()), ix.into_pyarray(py))
}

fn points_to_py<'py, const D: usize>(
    py: Python<'py>,
    p: &[[f64; D]],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    PyArray1::from_slice(py, p.as_flattened()).reshape([p.len(), D])
}

fn dim_error(what: &str, d: usize) -> PyErr {
    PyValueError::new_err(format!(
        "{what} is only available for 2D particles, got {d}D"
    ))
}

fn poisoned() -> PyErr {
    PyRuntimeError::new_err("particle set lock poisoned by an earlier panic")
}

/// The particle set (see `partdiff.Particles`).
#[pyclass(name = "ParticleSet", module = "partdiff._core", frozen)]
pub struct PyParticleSet {
    inner: RwLock<AnySet>,
    closure: Option<String>,
    bounds: Option<Vec<f64>>,
}

impl PyParticleSet {
    fn read(&self) -> PyResult<std::sync::RwLockReadGuard<'_, AnySet>> {
        self.inner.read().map_err(|_| poisoned())
    }
}

#[pymethods]
impl PyParticleSet {
    /// A set from `(n, d)` C-contiguous float64 points, `d` in {1, 2, 3}; `closure` is
    /// None, "box" or "periodic" with `box = (lo..., hi...)`.
    #[new]
    #[pyo3(signature = (points, closure = None, r#box = None))]
    fn new(
        py: Python<'_>,
        points: PyReadonlyArray2<'_, f64>,
        closure: Option<&str>,
        r#box: Option<Vec<f64>>,
    ) -> PyResult<Self> {
        let b = r#box.as_deref();
        let set = match points.shape()[1] {
            1 => AnySet::D1(new_set::<1>(py, &points, closure, b)?),
            2 => AnySet::D2(new_set::<2>(py, &points, closure, b)?),
            3 => AnySet::D3(new_set::<3>(py, &points, closure, b)?),
            d => {
                return Err(PyValueError::new_err(format!(
                    "points must have 1, 2 or 3 columns, got {d}"
                )))
            }
        };
        Ok(Self {
            inner: RwLock::new(set),
            closure: closure.map(str::to_owned),
            bounds: r#box,
        })
    }

    /// Number of particles.
    #[getter]
    fn n(&self) -> PyResult<usize> {
        Ok(with_set!(&*self.read()?, s => s.len()))
    }

    /// Dimension.
    #[getter]
    fn dim(&self) -> PyResult<usize> {
        Ok(dim_of(&*self.read()?))
    }

    /// The closure name (None, "box" or "periodic").
    #[getter]
    fn closure(&self) -> Option<String> {
        self.closure.clone()
    }

    /// The domain box `(lo..., hi...)`, or None.
    #[getter]
    fn r#box(&self) -> Option<Vec<f64>> {
        self.bounds.clone()
    }

    /// The positions, `(n, d)` (a copy).
    #[getter]
    fn points<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let guard = self.read()?;
        with_set!(&*guard, s => points_to_py(py, s.points()))
    }

    /// Indices of the particles on the convex hull (1D: the two ends; periodic: none).
    fn hull<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<isize>>> {
        let guard = self.read()?;
        let h = py.detach(|| with_set!(&*guard, s => s.hull()))?;
        Ok(usize_to_numpy(py, h.to_vec()))
    }

    /// Indices of the boundary layer: the hull and the particles closer to it than their
    /// local spacing (1D: the two ends; periodic: none).
    fn boundary_layer<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<isize>>> {
        let guard = self.read()?;
        let b = py.detach(|| with_set!(&*guard, s => s.boundary_layer()))?;
        Ok(usize_to_numpy(py, b.to_vec()))
    }

    /// `(a, b, r_ab, h_a)`: the first particle closer to another than `fraction` times its
    /// local spacing, or None.
    fn near_duplicate(
        &self,
        py: Python<'_>,
        fraction: f64,
    ) -> PyResult<Option<(usize, usize, f64, f64)>> {
        let guard = self.read()?;
        Ok(py.detach(|| with_set!(&*guard, s => s.near_duplicate(fraction)))?)
    }

    /// Local spacing: distance to the `k`-th nearest other particle.
    fn spacing<'py>(&self, py: Python<'py>, k: usize) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let guard = self.read()?;
        let h = py.detach(|| with_set!(&*guard, s => s.spacing(k)))?;
        Ok(PyArray1::from_slice(py, &h))
    }

    /// `(indptr, indices)`: every particle within `radii[a]` of `a` (periodic images by the
    /// minimum image), `a` included, rows sorted.
    fn within<'py>(
        &self,
        py: Python<'py>,
        radii: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Lists<'py>> {
        let r = as_slice(&radii)?;
        let guard = self.read()?;
        let l = py.detach(|| with_set!(&*guard, s => s.within(r)))?;
        Ok(lists_to_py(py, &l))
    }

    /// Neighbour lists within `c · h_a` (`h` the default spacing); cached for the largest
    /// `c` asked.
    fn within_scaled<'py>(&self, py: Python<'py>, c: f64) -> PyResult<Lists<'py>> {
        let guard = self.read()?;
        let l = py.detach(|| with_set!(&*guard, s => s.within_scaled(c)))?;
        Ok(lists_to_py(py, &l))
    }

    /// Replace the positions (same number; periodic axes wrapped). Every cached structure
    /// is rebuilt on next use.
    fn set_positions(&self, py: Python<'_>, points: PyReadonlyArray2<'_, f64>) -> PyResult<()> {
        let mut guard = self.inner.write().map_err(|_| poisoned())?;
        macro_rules! set {
            ($s:ident, $d:literal) => {{
                let p = as_points::<$d>(&points)?;
                py.detach(|| $s.set_positions(p))?
            }};
        }
        match &mut *guard {
            AnySet::D1(s) => set!(s, 1),
            AnySet::D2(s) => set!(s, 2),
            AnySet::D3(s) => set!(s, 3),
        }
        Ok(())
    }

    /// The FEM mesh (1D elements between sorted nodes, 2D the tie-broken Delaunay
    /// triangulation, periodic when the set is).
    fn fem_mesh(&self, py: Python<'_>) -> PyResult<PyFemMesh> {
        let guard = self.read()?;
        let mesh = match &*guard {
            AnySet::D1(s) => py.detach(|| Mesh::from_particles_1d(s))?,
            AnySet::D2(s) => py.detach(|| Mesh::from_particles(s))?,
            AnySet::D3(_) => return Err(PyValueError::new_err("FEM meshes are 1D or 2D")),
        };
        Ok(PyFemMesh(mesh))
    }

    /// The Delaunay triangulation (2D).
    fn triangulation(&self, py: Python<'_>) -> PyResult<PyTriangulation> {
        match &*self.read()? {
            AnySet::D2(s) => Ok(PyTriangulation {
                inner: py.detach(|| s.triangulation())?,
            }),
            other => Err(dim_error("the Delaunay triangulation", dim_of(other))),
        }
    }

    /// The Voronoi dual of the set's closure (2D).
    fn voronoi_dual(&self, py: Python<'_>) -> PyResult<PyDual> {
        match &*self.read()? {
            AnySet::D2(s) => Ok(PyDual(py.detach(|| s.dual())?)),
            other => Err(dim_error("the Voronoi dual", dim_of(other))),
        }
    }

    /// Voronoi-particle operators (2D): `which` is "gradient" or "divergence" (two
    /// matrices), "divgrad" or "covolume" (one). Rows of `boundary` particles are empty.
    #[pyo3(signature = (which, boundary = None))]
    fn voronoi_operators<'py>(
        &self,
        py: Python<'py>,
        which: &str,
        boundary: Option<PyReadonlyArray1<'py, bool>>,
    ) -> PyResult<Vec<CsrParts<'py>>> {
        let which = vops::Which::from_name(which)?;
        let b = as_mask(&boundary)?;
        match &*self.read()? {
            AnySet::D2(s) => {
                let mats = py.detach(|| vops::from_particles(s, which, b))?;
                Ok(mats.into_iter().map(|m| csr_to_py(py, m)).collect())
            }
            other => Err(dim_error("Voronoi operators", dim_of(other))),
        }
    }

    /// The SPH set-up: `kernel` by name, a fixed `h` or `h_a = eta · spacing(k)`.
    #[pyo3(signature = (kernel, h, eta, k))]
    fn sph(
        &self,
        py: Python<'_>,
        kernel: &str,
        h: Option<f64>,
        eta: f64,
        k: usize,
    ) -> PyResult<PySph> {
        let kernel = Kernel::from_name(kernel)?;
        let sm = match h {
            Some(h) => Smoothing::Fixed(h),
            None => Smoothing::Adaptive { eta, k },
        };
        let guard = self.read()?;
        let any = py.detach(|| -> Result<AnySph, Error> {
            Ok(match &*guard {
                AnySet::D1(s) => AnySph::D1(Sph::from_particles(s, kernel, sm)?),
                AnySet::D2(s) => AnySph::D2(Sph::from_particles(s, kernel, sm)?),
                AnySet::D3(s) => AnySph::D3(Sph::from_particles(s, kernel, sm)?),
            })
        })?;
        Ok(PySph(any))
    }
}

fn dim_of(s: &AnySet) -> usize {
    match s {
        AnySet::D1(_) => 1,
        AnySet::D2(_) => 2,
        AnySet::D3(_) => 3,
    }
}

/// Register the class.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyParticleSet>()?;
    Ok(())
}
