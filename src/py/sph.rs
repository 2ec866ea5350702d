//! Bindings of the SPH operators (`partdiff.sph`).

use numpy::prelude::*;
use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use super::convert::{as_mask, as_points, csr_to_py, CsrParts};
use crate::linalg::sparse::Csr;
use crate::operators::sph::{GradientForm, Kernel, LaplacianForm, Smoothing, Sph};

type F64Array<'py> = Bound<'py, PyArray1<f64>>;

fn smoothing(h: Option<f64>, eta: f64, k: usize) -> Smoothing {
    match h {
        Some(h) => Smoothing::Fixed(h),
        None => Smoothing::Adaptive { eta, k },
    }
}

/// What to build; every variant shares the set-up (`h`, neighbours, volumes).
#[derive(Clone, Copy)]
enum Want {
    Volumes,
    Gradient(GradientForm),
    Divergence,
    Laplacian(LaplacianForm),
}

enum Built {
    Volumes(Vec<f64>, Vec<f64>),
    Ops(Vec<Csr>),
}

fn build<const D: usize>(
    pts: &[[f64; D]],
    kernel: Kernel,
    sm: Smoothing,
    want: Want,
    boundary: Option<&[bool]>,
) -> crate::Result<Built> {
    let mut sph = Sph::new(pts, kernel, sm)?;
    if let Some(b) = boundary {
        sph.set_empty_rows(b)?;
    }
    Ok(match want {
        Want::Volumes => Built::Volumes(sph.volumes(), sph.h()),
        Want::Gradient(form) => Built::Ops(sph.gradient(form).into()),
        Want::Divergence => Built::Ops(sph.divergence().into()),
        Want::Laplacian(form) => Built::Ops(vec![sph.laplacian(form)]),
    })
}

fn run(
    py: Python<'_>,
    points: &PyReadonlyArray2<'_, f64>,
    kernel: &str,
    h: Option<f64>,
    eta: f64,
    k: usize,
    want: Want,
    boundary: &Option<PyReadonlyArray1<'_, bool>>,
) -> PyResult<Built> {
    let kernel = Kernel::from_name(kernel)?;
    let b = as_mask(boundary)?;
    let sm = smoothing(h, eta, k);
    let built = match points.shape()[1] {
        1 => {
            let p = as_points::<1>(points)?;
            py.detach(|| build(p, kernel, sm, want, b))?
        }
        2 => {
            let p = as_points::<2>(points)?;
            py.detach(|| build(p, kernel, sm, want, b))?
        }
        3 => {
            let p = as_points::<3>(points)?;
            py.detach(|| build(p, kernel, sm, want, b))?
        }
        d => {
            return Err(PyValueError::new_err(format!(
                "points must have 1, 2 or 3 columns, got {d}"
            )))
        }
    };
    Ok(built)
}

fn ops(py: Python<'_>, b: Built) -> Vec<CsrParts<'_>> {
    match b {
        Built::Ops(v) => v.into_iter().map(|m| csr_to_py(py, m)).collect(),
        Built::Volumes(..) => Vec::new(),
    }
}

fn internal(what: &str) -> PyErr {
    pyo3::exceptions::PyRuntimeError::new_err(format!("internal error: no {what} built"))
}

/// `(V, h)`: SPH volumes and smoothing lengths.
#[pyfunction]
#[pyo3(signature = (points, kernel, h, eta, k))]
fn sph_volumes<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    kernel: &str,
    h: Option<f64>,
    eta: f64,
    k: usize,
) -> PyResult<(F64Array<'py>, F64Array<'py>)> {
    match run(py, &points, kernel, h, eta, k, Want::Volumes, &None)? {
        Built::Volumes(v, h) => Ok((v.into_pyarray(py), h.into_pyarray(py))),
        Built::Ops(_) => Err(internal("volumes")),
    }
}

/// Gradient operators, one CSR per dimension; `form` is "symmetric" or "difference".
/// Rows of `boundary` particles are empty.
#[pyfunction]
#[pyo3(signature = (points, kernel, h, eta, k, form, boundary = None))]
#[allow(clippy::too_many_arguments)]
fn sph_gradient<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    kernel: &str,
    h: Option<f64>,
    eta: f64,
    k: usize,
    form: &str,
    boundary: Option<PyReadonlyArray1<'py, bool>>,
) -> PyResult<Vec<CsrParts<'py>>> {
    let form = match form {
        "symmetric" => GradientForm::Symmetric,
        "difference" => GradientForm::Difference,
        f => {
            return Err(PyValueError::new_err(format!(
                "SPH gradient form must be \"symmetric\" or \"difference\", got {f:?}"
            )))
        }
    };
    let b = run(
        py,
        &points,
        kernel,
        h,
        eta,
        k,
        Want::Gradient(form),
        &boundary,
    )?;
    Ok(ops(py, b))
}

/// Divergence operators, one CSR per dimension. Rows of `boundary` particles are empty.
#[pyfunction]
#[pyo3(signature = (points, kernel, h, eta, k, boundary = None))]
fn sph_divergence<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    kernel: &str,
    h: Option<f64>,
    eta: f64,
    k: usize,
    boundary: Option<PyReadonlyArray1<'py, bool>>,
) -> PyResult<Vec<CsrParts<'py>>> {
    let b = run(py, &points, kernel, h, eta, k, Want::Divergence, &boundary)?;
    Ok(ops(py, b))
}

/// Laplacian operator; `form` is "brookshaw" or "direct". Rows of `boundary` particles
/// are empty.
#[pyfunction]
#[pyo3(signature = (points, kernel, h, eta, k, form, boundary = None))]
#[allow(clippy::too_many_arguments)]
fn sph_laplacian<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    kernel: &str,
    h: Option<f64>,
    eta: f64,
    k: usize,
    form: &str,
    boundary: Option<PyReadonlyArray1<'py, bool>>,
) -> PyResult<CsrParts<'py>> {
    let form = match form {
        "brookshaw" => LaplacianForm::Brookshaw,
        "direct" => LaplacianForm::Direct,
        f => {
            return Err(PyValueError::new_err(format!(
                "SPH Laplacian form must be \"brookshaw\" or \"direct\", got {f:?}"
            )))
        }
    };
    let b = run(
        py,
        &points,
        kernel,
        h,
        eta,
        k,
        Want::Laplacian(form),
        &boundary,
    )?;
    ops(py, b).pop().ok_or_else(|| internal("Laplacian"))
}

/// Register the SPH functions.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(sph_volumes, m)?)?;
    m.add_function(wrap_pyfunction!(sph_gradient, m)?)?;
    m.add_function(wrap_pyfunction!(sph_divergence, m)?)?;
    m.add_function(wrap_pyfunction!(sph_laplacian, m)?)?;
    Ok(())
}
