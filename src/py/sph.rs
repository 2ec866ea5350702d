//! Bindings of the SPH operators (`partdiff.operators.sph`): an `SphSetup` handed out by
//! a `ParticleSet` (smoothing lengths, symmetric neighbour lists and volumes, built
//! once) builds every SPH operator.

use numpy::prelude::*;
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;

use super::convert::{as_mask, csr_to_py, CsrParts};
use crate::operators::sph::{GradientForm, LaplacianForm, Sph};

/// An SPH set-up in 1, 2 or 3 dimensions.
pub(super) enum AnySph {
    D1(Sph<1>),
    D2(Sph<2>),
    D3(Sph<3>),
}

/// Run `$body` with `$s` bound to the `Sph<D>` inside.
macro_rules! with_sph {
    ($any:expr, $s:ident => $body:expr) => {
        match $any {
            AnySph::D1($s) => $body,
            AnySph::D2($s) => $body,
            AnySph::D3($s) => $body,
        }
    };
}

/// SPH smoothing lengths, neighbour lists and volumes of a particle set
/// (`crate::operators::sph::Sph`).
#[pyclass(name = "SphSetup", module = "partdiff._core", frozen)]
pub struct PySph(pub(super) AnySph);

fn parts<const D: usize>(py: Python<'_>, m: [crate::linalg::sparse::Csr; D]) -> Vec<CsrParts<'_>> {
    m.into_iter().map(|a| csr_to_py(py, a)).collect()
}

#[pymethods]
impl PySph {
    /// SPH volumes `V_a = 1 / Σ_b W_ab`.
    fn volumes<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        with_sph!(&self.0, s => s.volumes()).into_pyarray(py)
    }

    /// Smoothing lengths `h_a`.
    fn h<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        with_sph!(&self.0, s => s.h()).into_pyarray(py)
    }

    /// Gradient operators, one CSR per dimension; `form` is "symmetric" or "difference".
    /// Rows of `boundary` particles are empty.
    #[pyo3(signature = (form, boundary = None))]
    fn gradient<'py>(
        &self,
        py: Python<'py>,
        form: &str,
        boundary: Option<PyReadonlyArray1<'py, bool>>,
    ) -> PyResult<Vec<CsrParts<'py>>> {
        let form = GradientForm::from_name(form)?;
        let b = as_mask(&boundary)?;
        Ok(with_sph!(&self.0, s => parts(py, py.detach(|| s.gradient(form, b))?)))
    }

    /// Divergence operators, one CSR per dimension. Rows of `boundary` particles are empty.
    #[pyo3(signature = (boundary = None))]
    fn divergence<'py>(
        &self,
        py: Python<'py>,
        boundary: Option<PyReadonlyArray1<'py, bool>>,
    ) -> PyResult<Vec<CsrParts<'py>>> {
        let b = as_mask(&boundary)?;
        Ok(with_sph!(&self.0, s => parts(py, py.detach(|| s.divergence(b))?)))
    }

    /// Laplacian operator; `form` is "brookshaw" or "direct". Rows of `boundary` particles
    /// are empty.
    #[pyo3(signature = (form, boundary = None))]
    fn laplacian<'py>(
        &self,
        py: Python<'py>,
        form: &str,
        boundary: Option<PyReadonlyArray1<'py, bool>>,
    ) -> PyResult<CsrParts<'py>> {
        let form = LaplacianForm::from_name(form)?;
        let b = as_mask(&boundary)?;
        let m = with_sph!(&self.0, s => py.detach(|| s.laplacian(form, b))?);
        Ok(csr_to_py(py, m))
    }
}

/// Register the class.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PySph>()?;
    Ok(())
}
