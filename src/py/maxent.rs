//! Bindings of the max-ent shape functions (`crate::operators::maxent`). Python
//! (`partdiff/maxent.py`) coerces and validates; here we check, borrow, detach and
//! hand the CSR parts and per-node diagnostics back in a dict.

use numpy::prelude::*;
use numpy::{PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::convert::{as_points, as_slice, csr_to_py};
use crate::operators::maxent::{self, Derivs, GapMode, MaxEntParams, Method, NodeReport};

/// Borrow a contiguous intp array as non-negative indices.
fn as_indices(a: &PyReadonlyArray1<'_, isize>, name: &str) -> PyResult<Vec<usize>> {
    let s = a
        .as_slice()
        .map_err(|_| PyValueError::new_err(format!("{name} must be a C-contiguous intp array")))?;
    s.iter()
        .map(|&v| {
            usize::try_from(v)
                .map_err(|_| PyValueError::new_err(format!("{name} has a negative entry {v}")))
        })
        .collect()
}

#[allow(clippy::too_many_arguments)]
fn params(
    method: &str,
    g_star: f64,
    g_tensor: Option<PyReadonlyArray2<'_, f64>>,
    gamma: f64,
    tol: f64,
    max_iter: usize,
    gap: &str,
    max_gap_halvings: u32,
    d: usize,
) -> PyResult<MaxEntParams> {
    let method = match method {
        "sme" => Method::Sme,
        "lme" => Method::Lme,
        other => {
            return Err(PyValueError::new_err(format!(
                "method must be 'sme' or 'lme', got {other:?}"
            )))
        }
    };
    let gap_mode = match gap {
        "fixed" => GapMode::Fixed,
        "adaptive" => GapMode::Adaptive,
        other => {
            return Err(PyValueError::new_err(format!(
                "gap must be 'fixed' or 'adaptive', got {other:?}"
            )))
        }
    };
    let g_tensor = match g_tensor {
        None => None,
        Some(t) => {
            if t.shape() != [d, d] {
                return Err(PyValueError::new_err(format!(
                    "g_star tensor must have shape ({d}, {d}), got {:?}",
                    t.shape()
                )));
            }
            let v = t.as_array();
            let mut g = [[0.0; 3]; 3];
            for k in 0..d {
                for l in 0..d {
                    g[k][l] = v[[k, l]];
                }
            }
            Some(g)
        }
    };
    Ok(MaxEntParams {
        method,
        g_star,
        g_tensor,
        gamma,
        tol,
        max_iter,
        gap_mode,
        max_gap_halvings,
        ..MaxEntParams::default()
    })
}

fn report_into(py: Python<'_>, dict: &Bound<'_, PyDict>, r: NodeReport) -> PyResult<()> {
    let status: Vec<u8> = r.status.iter().map(|&s| s as u8).collect();
    dict.set_item("status", status.into_pyarray(py))?;
    dict.set_item("iterations", r.iterations.into_pyarray(py))?;
    dict.set_item("residual", r.residual.into_pyarray(py))?;
    dict.set_item("gap_scale", r.gap_scale.into_pyarray(py))?;
    dict.set_item("gap", r.gap.into_pyarray(py))?;
    Ok(())
}

/// Which computation a binding runs.
enum Job {
    Shape(Derivs),
    Laplacian,
}

#[allow(clippy::too_many_arguments)]
fn compute<'py, const D: usize>(
    py: Python<'py>,
    points: &PyReadonlyArray2<'py, f64>,
    at: &PyReadonlyArray2<'py, f64>,
    indptr: &[usize],
    indices: &[usize],
    h: &[f64],
    p: &MaxEntParams,
    job: Job,
) -> PyResult<Bound<'py, PyDict>> {
    let pts = as_points::<D>(points)?;
    let at = as_points::<D>(at)?;
    let dict = PyDict::new(py);
    match job {
        Job::Shape(want) => {
            let sf = py.detach(|| maxent::shape_functions(pts, at, indptr, indices, h, p, want))?;
            dict.set_item("values", csr_to_py(py, sf.values))?;
            if let Some(g) = sf.gradient {
                let parts: Vec<_> = g.into_iter().map(|m| csr_to_py(py, m)).collect();
                dict.set_item("gradient", parts)?;
            }
            if let Some(hs) = sf.hessian {
                let parts: Vec<_> = hs.into_iter().map(|m| csr_to_py(py, m)).collect();
                dict.set_item("hessian", parts)?;
            }
            report_into(py, &dict, sf.report)?;
        }
        Job::Laplacian => {
            let op = py.detach(|| maxent::laplacian(pts, at, indptr, indices, h, p))?;
            dict.set_item("matrix", csr_to_py(py, op.matrix))?;
            report_into(py, &dict, op.report)?;
        }
    }
    Ok(dict)
}

#[allow(clippy::too_many_arguments)]
fn dispatch<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    at: PyReadonlyArray2<'py, f64>,
    nbr_indptr: PyReadonlyArray1<'py, isize>,
    nbr_indices: PyReadonlyArray1<'py, isize>,
    h: PyReadonlyArray1<'py, f64>,
    p: &MaxEntParams,
    job: Job,
) -> PyResult<Bound<'py, PyDict>> {
    let indptr = as_indices(&nbr_indptr, "nbr_indptr")?;
    let indices = as_indices(&nbr_indices, "nbr_indices")?;
    let h = as_slice(&h)?;
    if at.shape()[1] != points.shape()[1] {
        return Err(PyValueError::new_err(
            "points and at must have the same dimension",
        ));
    }
    match points.shape()[1] {
        1 => compute::<1>(py, &points, &at, &indptr, &indices, h, p, job),
        2 => compute::<2>(py, &points, &at, &indptr, &indices, h, p, job),
        d => Err(PyValueError::new_err(format!(
            "max-ent supports d in (1, 2), got d = {d}"
        ))),
    }
}

/// Max-ent shape functions at `at` from given neighbour lists (see `partdiff.maxent`).
#[pyfunction]
#[pyo3(signature = (points, at, nbr_indptr, nbr_indices, h, *, method, g_star, g_tensor,
                    gamma, tol, max_iter, gap, max_gap_halvings, derivatives))]
#[allow(clippy::too_many_arguments)]
fn _maxent_shape_functions<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    at: PyReadonlyArray2<'py, f64>,
    nbr_indptr: PyReadonlyArray1<'py, isize>,
    nbr_indices: PyReadonlyArray1<'py, isize>,
    h: PyReadonlyArray1<'py, f64>,
    method: &str,
    g_star: f64,
    g_tensor: Option<PyReadonlyArray2<'py, f64>>,
    gamma: f64,
    tol: f64,
    max_iter: usize,
    gap: &str,
    max_gap_halvings: u32,
    derivatives: u8,
) -> PyResult<Bound<'py, PyDict>> {
    let d = points.shape()[1];
    let p = params(
        method,
        g_star,
        g_tensor,
        gamma,
        tol,
        max_iter,
        gap,
        max_gap_halvings,
        d,
    )?;
    let want = match derivatives {
        0 => Derivs::Values,
        1 => Derivs::Gradient,
        2 => Derivs::Hessian,
        other => {
            return Err(PyValueError::new_err(format!(
                "derivatives must be 0, 1 or 2, got {other}"
            )))
        }
    };
    dispatch(
        py,
        points,
        at,
        nbr_indptr,
        nbr_indices,
        h,
        &p,
        Job::Shape(want),
    )
}

/// Max-ent Laplacian operator rows at `at` (see `partdiff.maxent`).
#[pyfunction]
#[pyo3(signature = (points, at, nbr_indptr, nbr_indices, h, *, method, g_star, g_tensor,
                    gamma, tol, max_iter, gap, max_gap_halvings))]
#[allow(clippy::too_many_arguments)]
fn _maxent_laplacian<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    at: PyReadonlyArray2<'py, f64>,
    nbr_indptr: PyReadonlyArray1<'py, isize>,
    nbr_indices: PyReadonlyArray1<'py, isize>,
    h: PyReadonlyArray1<'py, f64>,
    method: &str,
    g_star: f64,
    g_tensor: Option<PyReadonlyArray2<'py, f64>>,
    gamma: f64,
    tol: f64,
    max_iter: usize,
    gap: &str,
    max_gap_halvings: u32,
) -> PyResult<Bound<'py, PyDict>> {
    let d = points.shape()[1];
    let p = params(
        method,
        g_star,
        g_tensor,
        gamma,
        tol,
        max_iter,
        gap,
        max_gap_halvings,
        d,
    )?;
    dispatch(
        py,
        points,
        at,
        nbr_indptr,
        nbr_indices,
        h,
        &p,
        Job::Laplacian,
    )
}

/// The document's 1D h: distance to the farther immediate neighbour.
#[pyfunction]
fn _h_1d_rule<'py>(
    py: Python<'py>,
    x: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
    let x = as_slice(&x)?;
    let h = py.detach(|| maxent::h_1d_rule(x))?;
    Ok(h.into_pyarray(py))
}

/// Add the max-ent functions to the extension module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(_maxent_shape_functions, m)?)?;
    m.add_function(wrap_pyfunction!(_maxent_laplacian, m)?)?;
    m.add_function(wrap_pyfunction!(_h_1d_rule, m)?)?;
    Ok(())
}
