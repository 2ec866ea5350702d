//! Bindings of [`crate::operators::fem`]: a mesh object (`FemMesh`) that builds every FEM matrix
//! and operator, and the factorised full-mass Laplacian (`FemFullLaplacian`). The Python
//! layer `partdiff.fem` coerces and validates the arrays before calling these.

use numpy::prelude::*;
use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use super::convert::{as_mask, as_points, as_slice, as_triangles, csr_to_py, CsrParts};
use super::delaunay::rows_to_numpy;
use crate::operators::fem::{FullLaplacian, MassBoundaryRule, MassKind, Mesh};

/// A 1D or 2D mesh of linear elements (see `crate::operators::fem::Mesh`).
#[pyclass(name = "FemMesh", module = "partdiff._core", frozen)]
pub struct PyFemMesh(pub(super) Mesh);

/// The factorised full-mass Laplacian `g = m⁻¹ Λ f`.
#[pyclass(name = "FemFullLaplacian", module = "partdiff._core", frozen)]
pub struct PyFemFullLaplacian(FullLaplacian);

fn csr_list<'py>(py: Python<'py>, v: Vec<crate::linalg::sparse::Csr>) -> Vec<CsrParts<'py>> {
    v.into_iter().map(|m| csr_to_py(py, m)).collect()
}

#[pymethods]
impl PyFemMesh {
    /// Periodic 2D mesh: `(m, 3)` triangles with `(m, 3, 2)` int32 image offsets, vertex
    /// `k` of triangle `t` at `points[tri[k]] + offsets[t, k] * period`.
    #[staticmethod]
    fn from_periodic_triangles(
        py: Python<'_>,
        points: PyReadonlyArray2<'_, f64>,
        triangles: PyReadonlyArray2<'_, isize>,
        offsets: numpy::PyReadonlyArray3<'_, i32>,
        period: (f64, f64),
    ) -> PyResult<Self> {
        let pts = as_points::<2>(&points)?;
        let tris = as_triangles(&triangles, "simplices")?;
        let sh = offsets.shape();
        if sh[0] != tris.len() || sh[1] != 3 || sh[2] != 2 {
            return Err(PyValueError::new_err(format!(
                "offsets must have shape ({}, 3, 2), got {sh:?}",
                tris.len()
            )));
        }
        let flat = offsets
            .as_slice()
            .map_err(|_| PyValueError::new_err("offsets must be a C-contiguous int32 array"))?;
        let offs: Vec<[[i32; 2]; 3]> = flat
            .chunks_exact(6)
            .map(|o| [[o[0], o[1]], [o[2], o[3]], [o[4], o[5]]])
            .collect();
        let per = [period.0, period.1];
        Ok(Self(py.detach(|| {
            Mesh::from_periodic_triangles(pts, &tris, &offs, per)
        })?))
    }

    /// 2D mesh from `(n, 2)` points and `(m, 3)` counter-clockwise triangles (intp).
    #[staticmethod]
    fn from_triangles(
        py: Python<'_>,
        points: PyReadonlyArray2<'_, f64>,
        triangles: PyReadonlyArray2<'_, isize>,
    ) -> PyResult<Self> {
        let pts = as_points::<2>(&points)?;
        let tris = as_triangles(&triangles, "simplices")?;
        Ok(Self(py.detach(|| Mesh::from_triangles(pts, &tris))?))
    }

    /// Number of nodes.
    #[getter]
    fn num_nodes(&self) -> usize {
        self.0.num_nodes()
    }

    /// Spatial dimension.
    #[getter]
    fn dim(&self) -> usize {
        self.0.dim()
    }

    /// Number of elements.
    #[getter]
    fn num_elements(&self) -> usize {
        self.0.num_elements()
    }

    /// Stiffness matrix as CSR parts.
    fn stiffness<'py>(&self, py: Python<'py>) -> CsrParts<'py> {
        csr_to_py(py, py.detach(|| self.0.stiffness()))
    }

    /// Consistent mass matrix as CSR parts.
    fn mass<'py>(&self, py: Python<'py>) -> CsrParts<'py> {
        csr_to_py(py, py.detach(|| self.0.mass()))
    }

    /// Lumped mass, `(n,)`.
    fn lumped_mass<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        py.detach(|| self.0.lumped_mass()).into_pyarray(py)
    }

    /// `G_ab = ∫ s_a ∂_i s_b`, one CSR per component.
    fn gradient_matrices<'py>(&self, py: Python<'py>) -> Vec<CsrParts<'py>> {
        csr_list(py, py.detach(|| self.0.gradient_matrices()))
    }

    /// Lumped Laplacian `m₀⁻¹ Λ`.
    #[pyo3(signature = (boundary = None))]
    fn laplacian_lumped<'py>(
        &self,
        py: Python<'py>,
        boundary: Option<PyReadonlyArray1<'py, bool>>,
    ) -> PyResult<CsrParts<'py>> {
        let b = as_mask(&boundary)?;
        Ok(csr_to_py(py, py.detach(|| self.0.laplacian_lumped(b))?))
    }

    /// Gradient operators `m₀⁻¹ G_i`.
    #[pyo3(signature = (boundary = None))]
    fn gradient<'py>(
        &self,
        py: Python<'py>,
        boundary: Option<PyReadonlyArray1<'py, bool>>,
    ) -> PyResult<Vec<CsrParts<'py>>> {
        let b = as_mask(&boundary)?;
        Ok(csr_list(py, py.detach(|| self.0.gradient(b))?))
    }

    /// Divergence operators `−m₀⁻¹ G_iᵀ`.
    #[pyo3(signature = (boundary = None))]
    fn divergence<'py>(
        &self,
        py: Python<'py>,
        boundary: Option<PyReadonlyArray1<'py, bool>>,
    ) -> PyResult<Vec<CsrParts<'py>>> {
        let b = as_mask(&boundary)?;
        Ok(csr_list(py, py.detach(|| self.0.divergence(b))?))
    }

    /// div∘grad Laplacian.
    #[pyo3(signature = (boundary = None))]
    fn divgrad<'py>(
        &self,
        py: Python<'py>,
        boundary: Option<PyReadonlyArray1<'py, bool>>,
    ) -> PyResult<CsrParts<'py>> {
        let b = as_mask(&boundary)?;
        Ok(csr_to_py(py, py.detach(|| self.0.divgrad(b))?))
    }

    /// Factorise the full-mass Laplacian.
    #[pyo3(signature = (boundary = None, rule = "extrapolate"))]
    fn full_laplacian(
        &self,
        py: Python<'_>,
        boundary: Option<PyReadonlyArray1<'_, bool>>,
        rule: &str,
    ) -> PyResult<PyFemFullLaplacian> {
        let rule = MassBoundaryRule::from_name(rule)?;
        let b = as_mask(&boundary)?;
        Ok(PyFemFullLaplacian(
            py.detach(|| self.0.full_laplacian(b, rule))?,
        ))
    }

    /// Poisson problem `Λ f = M g` with Dirichlet values `f_boundary` (full length).
    #[pyo3(signature = (g, boundary, f_boundary, mass = "lumped"))]
    fn poisson<'py>(
        &self,
        py: Python<'py>,
        g: PyReadonlyArray1<'py, f64>,
        boundary: PyReadonlyArray1<'py, bool>,
        f_boundary: PyReadonlyArray1<'py, f64>,
        mass: &str,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let kind = MassKind::from_name(mass)?;
        let (g, fb) = (as_slice(&g)?, as_slice(&f_boundary)?);
        let b = boundary
            .as_slice()
            .map_err(|_| PyValueError::new_err("boundary mask must be a contiguous bool array"))?;
        Ok(py
            .detach(|| self.0.poisson(g, b, fb, kind))?
            .into_pyarray(py))
    }
}

#[pymethods]
impl PyFemFullLaplacian {
    /// Number of nodes.
    #[getter]
    fn num_nodes(&self) -> usize {
        self.0.num_nodes()
    }

    /// `"extrapolate"`, `"lump"` or `"exclude"`.
    #[getter]
    fn rule(&self) -> &'static str {
        self.0.rule().name()
    }

    /// `Lᵀ y` (the boundary entries of `y` are ignored).
    fn apply_transpose<'py>(
        &self,
        py: Python<'py>,
        y: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let y = as_slice(&y)?;
        Ok(py.detach(|| self.0.apply_transpose(y))?.into_pyarray(py))
    }

    /// `g = m⁻¹ Λ f` (0 at boundary nodes).
    fn apply<'py>(
        &self,
        py: Python<'py>,
        f: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let f = as_slice(&f)?;
        Ok(py.detach(|| self.0.apply(f))?.into_pyarray(py))
    }

    /// As `apply`, with the Laplacian known at the boundary nodes (Exclude rule).
    fn apply_with_boundary<'py>(
        &self,
        py: Python<'py>,
        f: PyReadonlyArray1<'py, f64>,
        g_boundary: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (f, gb) = (as_slice(&f)?, as_slice(&g_boundary)?);
        Ok(py
            .detach(|| self.0.apply_with_boundary(f, gb))?
            .into_pyarray(py))
    }

    /// Stiffness matrix as CSR parts (a copy).
    fn stiffness<'py>(&self, py: Python<'py>) -> CsrParts<'py> {
        csr_to_py(py, self.0.stiffness().clone())
    }

    /// Mass matrix as CSR parts (a copy).
    fn mass<'py>(&self, py: Python<'py>) -> CsrParts<'py> {
        csr_to_py(py, self.0.mass().clone())
    }
}

/// Counter-clockwise FEM Delaunay triangles `(m, 3)` intp of `(n, 2)` points
/// (`crate::operators::fem::delaunay_triangles`).
#[pyfunction]
fn fem_delaunay_triangles<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'_, f64>,
) -> PyResult<Bound<'py, PyArray2<isize>>> {
    let pts = as_points::<2>(&points)?;
    let tris = py.detach(|| crate::operators::fem::delaunay_triangles(pts))?;
    Ok(rows_to_numpy(py, &tris))
}

/// `(simplices, offsets)`: the periodic FEM triangulation of points filling the period
/// `box = (x0, y0, x1, y1)` (`crate::operators::fem::periodic_triangles`).
#[pyfunction]
#[allow(clippy::type_complexity)]
fn fem_periodic_triangles<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'_, f64>,
    r#box: (f64, f64, f64, f64),
) -> PyResult<(
    Bound<'py, PyArray2<isize>>,
    Bound<'py, numpy::PyArray3<i32>>,
)> {
    let pts = as_points::<2>(&points)?;
    let rect = crate::geometry::voronoi::Rect::new(r#box.0, r#box.1, r#box.2, r#box.3);
    rect.validate()?;
    let pt = py.detach(|| crate::operators::fem::periodic_triangles(pts, rect))?;
    let m = pt.triangles.len();
    let flat: Vec<i32> = pt.offsets.iter().flatten().flatten().copied().collect();
    Ok((
        rows_to_numpy(py, &pt.triangles),
        flat.into_pyarray(py).reshape([m, 3, 2])?,
    ))
}

/// Register the FEM classes and functions.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(fem_delaunay_triangles, m)?)?;
    m.add_function(wrap_pyfunction!(fem_periodic_triangles, m)?)?;
    m.add_class::<PyFemMesh>()?;
    m.add_class::<PyFemFullLaplacian>()?;
    Ok(())
}
