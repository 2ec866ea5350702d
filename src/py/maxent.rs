//! Bindings of the max-ent shape functions (`crate::operators::maxent`). Python
//! (`partdiff/operators/maxent.py`) coerces types and shapes; the parameter ranges, the
//! neighbourhoods, the retries and the failure messages are decided in Rust. The
//! defaults and the status table are read from Rust ([`_maxent_defaults`],
//! [`_maxent_status_table`]).
//!
//! The computations take a [`ParticleSet`]: [`shape_dict`], [`laplacian_dict`] and
//! [`galerkin_dict`] are what a particle-set class calls; the functions below build a
//! set from a points array and call them.

use numpy::prelude::*;
use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use super::convert::{as_points, as_slice, csr_to_py, usize_to_numpy};
use super::particles::{AnySet, PyParticleSet};
use crate::operators::maxent::{
    self, Derivs, GapMode, MaxEntParams, Method, NodeReport, Status, WIDEN,
};
use crate::particles::ParticleSet;

/// Max-ent parameters from the keyword arguments of the bindings (`d` = dimension).
#[allow(clippy::too_many_arguments)]
pub(crate) fn parse_params(
    d: usize,
    method: &str,
    g_star: f64,
    g_tensor: Option<PyReadonlyArray2<'_, f64>>,
    gamma: f64,
    cutoff: f64,
    tol: f64,
    max_iter: usize,
    gap: &str,
    max_gap_halvings: u32,
    kappa_max: f64,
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
                    "a g_star tensor must have shape ({d}, {d}), got {:?}",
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
        cutoff,
        tol,
        max_iter,
        gap_mode,
        max_gap_halvings,
        kappa_max,
    })
}

/// `on_failure`: whether failed nodes raise.
pub(crate) fn parse_on_failure(on_failure: &str) -> PyResult<bool> {
    match on_failure {
        "raise" => Ok(true),
        "drop" => Ok(false),
        other => Err(PyValueError::new_err(format!(
            "on_failure must be 'raise' or 'drop', got {other:?}"
        ))),
    }
}

fn report_into(py: Python<'_>, dict: &Bound<'_, PyDict>, r: NodeReport) -> PyResult<()> {
    let status: Vec<u8> = r.status.iter().map(|s| s.code()).collect();
    let surround: Vec<u8> = r.surround.iter().map(|&s| s as u8).collect();
    dict.set_item("at", usize_to_numpy(py, r.nodes))?;
    dict.set_item("status", status.into_pyarray(py))?;
    dict.set_item("iterations", r.iterations.into_pyarray(py))?;
    dict.set_item("residual", r.residual.into_pyarray(py))?;
    dict.set_item("gap_scale", r.gap_scale.into_pyarray(py))?;
    dict.set_item("gap_factor", r.gap_factor.into_pyarray(py))?;
    dict.set_item("gap", r.gap.into_pyarray(py))?;
    dict.set_item("cutoff", r.cutoff.into_pyarray(py))?;
    dict.set_item("kappa", r.kappa.into_pyarray(py))?;
    dict.set_item("surround", surround.into_pyarray(py))?;
    Ok(())
}

/// Shape functions (`values`, `gradient`, `hessian` CSR parts) and the report of
/// [`maxent::from_particles`], as a dict; raises `ConvergenceError` if `raise` and a
/// node has no solution.
pub(crate) fn shape_dict<'py, const D: usize>(
    py: Python<'py>,
    set: &ParticleSet<D>,
    at: Option<&[usize]>,
    params: &MaxEntParams,
    want: Derivs,
    raise: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let sf = py.detach(|| maxent::from_particles(set, at, params, want))?;
    if raise {
        sf.report.check(params)?;
    }
    let dict = PyDict::new(py);
    dict.set_item("values", csr_to_py(py, sf.values))?;
    if let Some(g) = sf.gradient {
        let parts: Vec<_> = g.into_iter().map(|m| csr_to_py(py, m)).collect();
        dict.set_item("gradient", parts)?;
    }
    if let Some(hs) = sf.hessian {
        let parts: Vec<_> = hs.into_iter().map(|m| csr_to_py(py, m)).collect();
        dict.set_item("hessian", parts)?;
    }
    dict.set_item("h", sf.h.into_pyarray(py))?;
    report_into(py, &dict, sf.report)?;
    Ok(dict)
}

/// The Laplacian (`matrix` CSR parts) and report of
/// [`maxent::laplacian_from_particles`], as a dict (see [`shape_dict`]).
pub(crate) fn laplacian_dict<'py, const D: usize>(
    py: Python<'py>,
    set: &ParticleSet<D>,
    at: Option<&[usize]>,
    params: &MaxEntParams,
    raise: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let op = py.detach(|| maxent::laplacian_from_particles(set, at, params))?;
    if raise {
        op.report.check(params)?;
    }
    let dict = PyDict::new(py);
    dict.set_item("matrix", csr_to_py(py, op.matrix))?;
    dict.set_item("h", op.h.into_pyarray(py))?;
    report_into(py, &dict, op.report)?;
    Ok(dict)
}

/// The SME-Galerkin Laplacian of [`maxent::galerkin_laplacian`] as a dict: `matrix`
/// (rows `at`), `stiffness`, `mass`, `at`, `failed`, `status` and `gap_scale` per row,
/// `quadrature_failed`.
pub(crate) fn galerkin_dict<'py, const D: usize>(
    py: Python<'py>,
    set: &ParticleSet<D>,
    at: Option<&[usize]>,
    weights: Option<&[f64]>,
    params: &MaxEntParams,
    raise: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let g = py.detach(|| maxent::galerkin_laplacian(set, at, weights, params))?;
    if raise {
        g.check()?;
    }
    let status: Vec<u8> = g
        .rows
        .iter()
        .map(|&a| {
            if g.mass[a] > 0.0 {
                Status::Solved.code()
            } else {
                Status::Infeasible.code()
            }
        })
        .collect();
    let gap_scale: Vec<f64> = g.rows.iter().map(|&a| g.quadrature.gap_scale[a]).collect();
    let quadrature_failed = g.quadrature.failed();
    let dict = PyDict::new(py);
    dict.set_item("matrix", csr_to_py(py, g.matrix))?;
    dict.set_item("stiffness", csr_to_py(py, g.stiffness))?;
    dict.set_item("mass", g.mass.into_pyarray(py))?;
    dict.set_item("at", usize_to_numpy(py, g.rows))?;
    dict.set_item("failed", usize_to_numpy(py, g.failed))?;
    dict.set_item("status", status.into_pyarray(py))?;
    dict.set_item("gap_scale", gap_scale.into_pyarray(py))?;
    dict.set_item("quadrature_failed", usize_to_numpy(py, quadrature_failed))?;
    Ok(dict)
}

/// Borrow an optional contiguous intp index array as `usize` (a copy).
fn as_at(at: Option<&PyReadonlyArray1<'_, isize>>) -> PyResult<Option<Vec<usize>>> {
    let Some(a) = at else {
        return Ok(None);
    };
    let s = a
        .as_slice()
        .map_err(|_| PyValueError::new_err("at must be a C-contiguous intp array"))?;
    s.iter()
        .map(|&v| {
            usize::try_from(v)
                .map_err(|_| PyValueError::new_err(format!("at has a negative index {v}")))
        })
        .collect::<PyResult<Vec<usize>>>()
        .map(Some)
}

/// What a binding computes.
enum Job {
    Shape(Derivs),
    Laplacian,
    Galerkin(Option<Vec<f64>>),
}

fn on_set<'py, const D: usize>(
    py: Python<'py>,
    set: &ParticleSet<D>,
    at: Option<&[usize]>,
    params: &MaxEntParams,
    job: Job,
    raise: bool,
) -> PyResult<Bound<'py, PyDict>> {
    match job {
        Job::Shape(want) => shape_dict(py, set, at, params, want, raise),
        Job::Laplacian => laplacian_dict(py, set, at, params, raise),
        Job::Galerkin(w) => galerkin_dict(py, set, at, w.as_deref(), params, raise),
    }
}

fn on_points<'py, const D: usize>(
    py: Python<'py>,
    points: &PyReadonlyArray2<'py, f64>,
    at: Option<&[usize]>,
    params: &MaxEntParams,
    job: Job,
    raise: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let pts = as_points::<D>(points)?.to_vec();
    let set = py.detach(|| ParticleSet::new(pts, None))?;
    on_set(py, &set, at, params, job, raise)
}

/// The positions: a `ParticleSet` (its kd-tree, spacing and lists are reused) or an
/// `(n, d)` float64 array.
enum Source<'py> {
    Set(PyRef<'py, PyParticleSet>),
    Array(PyReadonlyArray2<'py, f64>),
}

/// Max-ent shape functions, Laplacian or SME-Galerkin Laplacian of the particles
/// `points` at the particles `at` (all if None); see `partdiff.operators.maxent`.
/// `output` is `"values"`, `"gradient"`, `"hessian"`, `"laplacian"` or `"galerkin"`
/// (with `weights`).
#[pyfunction]
#[pyo3(signature = (points, at, *, output, method, g_star, g_tensor, gamma, cutoff, tol,
                    max_iter, gap, max_gap_halvings, kappa_max, on_failure, weights=None))]
#[allow(clippy::too_many_arguments)]
fn _maxent<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    at: Option<PyReadonlyArray1<'py, isize>>,
    output: &str,
    method: &str,
    g_star: f64,
    g_tensor: Option<PyReadonlyArray2<'py, f64>>,
    gamma: f64,
    cutoff: f64,
    tol: f64,
    max_iter: usize,
    gap: &str,
    max_gap_halvings: u32,
    kappa_max: f64,
    on_failure: &str,
    weights: Option<PyReadonlyArray1<'py, f64>>,
) -> PyResult<Bound<'py, PyDict>> {
    let source = match points.cast::<PyParticleSet>() {
        Ok(set) => Source::Set(set.borrow()),
        Err(_) => Source::Array(points.extract().map_err(|_| {
            PyValueError::new_err("points must be a ParticleSet or an (n, d) float64 array")
        })?),
    };
    let d = match &source {
        Source::Set(s) => s.dim_of_set()?,
        Source::Array(a) => a.shape()[1],
    };
    let params = parse_params(
        d,
        method,
        g_star,
        g_tensor,
        gamma,
        cutoff,
        tol,
        max_iter,
        gap,
        max_gap_halvings,
        kappa_max,
    )?;
    let raise = parse_on_failure(on_failure)?;
    let job = match output {
        "values" => Job::Shape(Derivs::Values),
        "gradient" => Job::Shape(Derivs::Gradient),
        "hessian" => Job::Shape(Derivs::Hessian),
        "laplacian" => Job::Laplacian,
        "galerkin" => Job::Galerkin(match &weights {
            Some(w) => Some(as_slice(w)?.to_vec()),
            None => None,
        }),
        other => {
            return Err(PyValueError::new_err(format!(
                "output must be 'values', 'gradient', 'hessian', 'laplacian' or 'galerkin', \
                 got {other:?}"
            )))
        }
    };
    if weights.is_some() && !matches!(job, Job::Galerkin(_)) {
        return Err(PyValueError::new_err(
            "weights is only used by the SME-Galerkin Laplacian",
        ));
    }
    let at = as_at(at.as_ref())?;
    let at = at.as_deref();
    let bad_dim =
        |d: usize| PyValueError::new_err(format!("max-ent supports d in (1, 2), got d = {d}"));
    match source {
        Source::Array(points) => match d {
            1 => on_points::<1>(py, &points, at, &params, job, raise),
            2 => on_points::<2>(py, &points, at, &params, job, raise),
            d => Err(bad_dim(d)),
        },
        Source::Set(set) => {
            if set.closure_name().is_some() {
                return Err(PyValueError::new_err(
                    "max-ent operators need no cell closure: the particle set's closure \
                     must be None (periodic max-ent is not implemented)",
                ));
            }
            let guard = set.read()?;
            match &*guard {
                AnySet::D1(s) => on_set(py, s, at, &params, job, raise),
                AnySet::D2(s) => on_set(py, s, at, &params, job, raise),
                AnySet::D3(_) => Err(bad_dim(3)),
            }
        }
    }
}

/// The max-ent defaults (`MaxEntParams::default()`), as a dict of the keyword
/// arguments of the Python API, plus the neighbourhood widenings `widen`.
#[pyfunction]
fn _maxent_defaults(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let p = MaxEntParams::default();
    let d = PyDict::new(py);
    d.set_item("method", p.method.name())?;
    d.set_item("g_star", p.g_star)?;
    d.set_item("gamma", p.gamma)?;
    d.set_item("cutoff", p.cutoff)?;
    d.set_item("tol", p.tol)?;
    d.set_item("max_iter", p.max_iter)?;
    d.set_item("gap", p.gap_mode.name())?;
    d.set_item("max_gap_halvings", p.max_gap_halvings)?;
    d.set_item("kappa_max", p.kappa_max)?;
    d.set_item("widen", WIDEN.to_vec())?;
    Ok(d)
}

/// The status table: a list of `(code, name, reason, solved)`, in code order.
#[pyfunction]
fn _maxent_status_table(py: Python<'_>) -> PyResult<Bound<'_, PyList>> {
    let rows: Vec<(u8, &str, &str, bool)> = Status::ALL
        .iter()
        .map(|s| (s.code(), s.name(), s.reason(), s.is_solved()))
        .collect();
    PyList::new(py, rows)
}

/// The document's 1D h: distance to the farther immediate neighbour.
#[pyfunction]
fn _h_1d_rule<'py>(
    py: Python<'py>,
    x: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let x = as_slice(&x)?;
    let h = py.detach(|| maxent::h_1d_rule(x))?;
    Ok(h.into_pyarray(py))
}

/// Add the max-ent functions to the extension module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(_maxent, m)?)?;
    m.add_function(wrap_pyfunction!(_maxent_defaults, m)?)?;
    m.add_function(wrap_pyfunction!(_maxent_status_table, m)?)?;
    m.add_function(wrap_pyfunction!(_h_1d_rule, m)?)?;
    Ok(())
}
