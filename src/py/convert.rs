//! numpy <-> Rust conversions. Python coerces (dtype, contiguity) before calling;
//! here we only check, borrow without copying, and hand results back without copying.

use numpy::prelude::*;
use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::linalg::sparse::Csr;

/// Borrow an `(n, D)` C-contiguous float64 array as `&[[f64; D]]` without copying.
pub fn as_points<'a, const D: usize>(a: &'a PyReadonlyArray2<'_, f64>) -> PyResult<&'a [[f64; D]]> {
    if a.shape()[1] != D {
        return Err(PyValueError::new_err(format!(
            "expected points of shape (n, {D}), got {:?}",
            a.shape()
        )));
    }
    let flat = a
        .as_slice()
        .map_err(|_| PyValueError::new_err("points must be a C-contiguous float64 array"))?;
    Ok(flat.as_chunks::<D>().0)
}

/// Borrow a contiguous 1-D float64 array.
pub fn as_slice<'a>(a: &'a PyReadonlyArray1<'_, f64>) -> PyResult<&'a [f64]> {
    a.as_slice()
        .map_err(|_| PyValueError::new_err("array must be C-contiguous float64"))
}

/// Copy an `(m, 3)` C-contiguous intp array of triangle indices (`name` in messages),
/// rejecting negative entries; range and orientation are checked by the core.
pub fn as_triangles(a: &PyReadonlyArray2<'_, isize>, name: &str) -> PyResult<Vec<[usize; 3]>> {
    if a.shape()[1] != 3 {
        return Err(PyValueError::new_err(format!(
            "{name} must have shape (m, 3), got {:?}",
            a.shape()
        )));
    }
    let flat = a
        .as_slice()
        .map_err(|_| PyValueError::new_err(format!("{name} must be a C-contiguous intp array")))?;
    flat.as_chunks::<3>()
        .0
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let mut out = [0usize; 3];
            for k in 0..3 {
                out[k] = usize::try_from(t[k]).map_err(|_| {
                    PyValueError::new_err(format!("{name}: row {i} has a negative vertex index"))
                })?;
            }
            Ok(out)
        })
        .collect()
}

/// Borrow an optional contiguous bool mask (the `boundary` arguments).
pub fn as_mask<'a>(m: &'a Option<PyReadonlyArray1<'_, bool>>) -> PyResult<Option<&'a [bool]>> {
    m.as_ref()
        .map(|a| {
            a.as_slice()
                .map_err(|_| PyValueError::new_err("boundary mask must be a contiguous bool array"))
        })
        .transpose()
}

/// A read-only numpy view of data inside a frozen pyclass, without a copy: numpy's
/// base object is `owner`, which keeps the data alive, and the view cannot be made
/// writeable from Python (it does not own its data).
///
/// Sound because `owner` is frozen (`Bound::get` requires it: Python never obtains a
/// `&mut`, so nothing moves or reallocates what `project` returns while `owner`
/// lives) and the projected data has no interior mutability (`project` returns a view
/// of plain fields, such as a triangulation's `Vec`s behind an `Arc`).
#[allow(unsafe_code)] // the one unsafe call outside the allocator; see the note above
pub fn frozen_view<'py, O, T, D>(
    owner: &Bound<'py, O>,
    project: for<'a> fn(&'a O) -> numpy::ndarray::ArrayView<'a, T, D>,
) -> Bound<'py, numpy::PyArray<T, D>>
where
    O: pyo3::PyClass<Frozen = pyo3::pyclass::boolean_struct::True> + Sync,
    T: numpy::Element,
    D: numpy::ndarray::Dimension,
{
    let data = project(owner.get());
    // SAFETY: `data` borrows from `owner`, which is frozen and becomes the array's base
    // object (see the note above); the flag is cleared before Python sees the array.
    let a = unsafe { numpy::PyArray::borrow_from_array(&data, owner.clone().into_any()) };
    let _ = a.readwrite().make_nonwriteable();
    a
}

/// Move a `Vec<usize>` into a numpy intp array (the allocation is reused in place).
pub fn usize_to_numpy(py: Python<'_>, v: Vec<usize>) -> Bound<'_, PyArray1<isize>> {
    to_isize(v).into_pyarray(py)
}

/// `usize` indices as numpy's `intp`, reinterpreted in place: no pass over the data and
/// no second buffer (indices and the `n` sentinel are far below `isize::MAX`).
pub fn to_isize(v: Vec<usize>) -> Vec<isize> {
    bytemuck::allocation::cast_vec(v)
}

/// The CSR parts `(data, indices, indptr, (nrows, ncols))` that
/// `scipy.sparse.csr_array` takes, moved into numpy without copying.
pub type CsrParts<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<isize>>,
    Bound<'py, PyArray1<isize>>,
    (usize, usize),
);

/// Hand a [`Csr`] to Python as [`CsrParts`].
pub fn csr_to_py(py: Python<'_>, m: Csr) -> CsrParts<'_> {
    let shape = (m.nrows, m.ncols);
    (
        m.data.into_pyarray(py),
        usize_to_numpy(py, m.indices),
        usize_to_numpy(py, m.indptr),
        shape,
    )
}
