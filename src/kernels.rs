//! SPH smoothing kernels, shared by the SPH operators and the particle simulation.
//!
//!
//! `W(r, h) = σ_d / h^d · w(q)`, `q = r / h`, zero for `q >= support` (in units of `h`):
//!
//! | kernel | `w(q)` | support | `σ_1`, `σ_2`, `σ_3` |
//! | --- | --- | --- | --- |
//! | cubic spline (Monaghan 1992) | `1 − 3q²/2 + 3q³/4` (q<1), `(2−q)³/4` (1≤q<2) | 2 | `2/3`, `10/(7π)`, `1/π` |
//! | Wendland C2, d = 2, 3 | `(1 − q/2)⁴ (2q + 1)` | 2 | —, `7/(4π)`, `21/(16π)` |
//! | Wendland C2, d = 1 | `(1 − q/2)³ (3q/2 + 1)` | 2 | `5/8` |
//! | Gaussian, truncated | `exp(−q²)` (q<3) | 3 | `1/(√π erf 3)`, `1/(π(1 − e⁻⁹))`, `1/(π^{3/2} erf 3 − 6π e⁻⁹)` |
//!
//! The Gaussian is **renormalised for its truncation**, so every kernel integrates to 1
//! over `R^d` exactly (the tests check 1e-10 by quadrature). The truncated Gaussian has a
//! jump of relative size `e⁻⁹ ≈ 1.2e-4` at `r = 3h`; its derivatives ignore that jump.
//! `dW/dr = σ/h^{d+1} w'(q)`, `d²W/dr² = σ/h^{d+2} w''(q)`, and `F(r) = W'(r)/r =
//! σ/h^{d+2} w'(q)/q` is evaluated in closed form, so it is finite at `r = 0`
//! (`F(0) = W''(0)`). The kernel gradient is `∇_a W_ab = F(r_ab) (x_a − x_b)`, and the
//! kernel Laplacian in `d` dimensions is `∇²W = W'' + (d − 1) F`.
//!

use crate::{Error, Result};

/// erf(3), for the normalisation of the truncated Gaussian.
const ERF_3: f64 = 0.999_977_909_503_001_4;

/// An SPH smoothing kernel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    /// `exp(−q²)`, truncated at `q = 3` and renormalised.
    Gaussian,
    /// Monaghan's cubic B-spline, support `2h`.
    CubicSpline,
    /// Wendland C2, support `2h`.
    WendlandC2,
}

impl Kernel {
    /// Parse `"gaussian"`, `"cubic"` (or `"cubic_spline"`), `"wendland"` (or `"wendland_c2"`).
    ///
    /// # Errors
    /// [`Error::InvalidInput`] for any other name.
    pub fn from_name(name: &str) -> Result<Self> {
        match name.to_ascii_lowercase().replace('-', "_").as_str() {
            "gaussian" => Ok(Self::Gaussian),
            "cubic" | "cubic_spline" => Ok(Self::CubicSpline),
            "wendland" | "wendland_c2" => Ok(Self::WendlandC2),
            _ => Err(Error::InvalidInput(format!(
                "kernel must be one of \"wendland\", \"cubic\", \"gaussian\" (aliases \
                 \"wendland_c2\", \"cubic_spline\"), got {name:?}"
            ))),
        }
    }

    /// Support radius in units of `h`.
    #[must_use]
    pub fn support(self) -> f64 {
        match self {
            Self::Gaussian => 3.0,
            Self::CubicSpline | Self::WendlandC2 => 2.0,
        }
    }

    /// Normalisation `σ_d`.
    fn sigma(self, dim: usize) -> f64 {
        use std::f64::consts::PI;
        let e9 = (-9.0f64).exp();
        match (self, dim) {
            (Self::CubicSpline, 1) => 2.0 / 3.0,
            (Self::CubicSpline, 2) => 10.0 / (7.0 * PI),
            (Self::CubicSpline, _) => 1.0 / PI,
            (Self::WendlandC2, 1) => 5.0 / 8.0,
            (Self::WendlandC2, 2) => 7.0 / (4.0 * PI),
            (Self::WendlandC2, _) => 21.0 / (16.0 * PI),
            (Self::Gaussian, 1) => 1.0 / (PI.sqrt() * ERF_3),
            (Self::Gaussian, 2) => 1.0 / (PI * (1.0 - e9)),
            (Self::Gaussian, _) => 1.0 / (PI.powf(1.5) * ERF_3 - 6.0 * PI * e9),
        }
    }

    /// `(w, w', w'', w'/q)` of the dimensionless profile at `q >= 0`; zero outside the support.
    #[inline]
    fn profile(self, q: f64, dim: usize) -> (f64, f64, f64, f64) {
        if q >= self.support() {
            return (0.0, 0.0, 0.0, 0.0);
        }
        match self {
            Self::CubicSpline => {
                if q < 1.0 {
                    (
                        1.0 - 1.5 * q * q + 0.75 * q * q * q,
                        -3.0 * q + 2.25 * q * q,
                        -3.0 + 4.5 * q,
                        -3.0 + 2.25 * q,
                    )
                } else {
                    let t = 2.0 - q;
                    (0.25 * t * t * t, -0.75 * t * t, 1.5 * t, -0.75 * t * t / q)
                }
            }
            Self::WendlandC2 => {
                let t = 1.0 - 0.5 * q;
                if dim == 1 {
                    (
                        t * t * t * (1.5 * q + 1.0),
                        -3.0 * q * t * t,
                        t * (4.5 * q - 3.0),
                        -3.0 * t * t,
                    )
                } else {
                    let t3 = t * t * t;
                    (
                        t3 * t * (2.0 * q + 1.0),
                        -5.0 * q * t3,
                        t * t * (10.0 * q - 5.0),
                        -5.0 * t3,
                    )
                }
            }
            Self::Gaussian => {
                let e = (-q * q).exp();
                (e, -2.0 * q * e, (4.0 * q * q - 2.0) * e, -2.0 * e)
            }
        }
    }

    #[inline]
    #[allow(clippy::cast_possible_wrap, clippy::cast_possible_truncation)]
    fn scale(self, h: f64, dim: usize, extra: i32) -> f64 {
        self.sigma(dim) / h.powi(dim as i32 + extra)
    }

    /// `W(r, h)` in `dim` dimensions.
    #[must_use]
    pub fn w(self, r: f64, h: f64, dim: usize) -> f64 {
        self.scale(h, dim, 0) * self.profile(r / h, dim).0
    }

    /// `dW/dr`.
    #[must_use]
    pub fn dw_dr(self, r: f64, h: f64, dim: usize) -> f64 {
        self.scale(h, dim, 1) * self.profile(r / h, dim).1
    }

    /// `d²W/dr²`.
    #[must_use]
    pub fn d2w_dr2(self, r: f64, h: f64, dim: usize) -> f64 {
        self.scale(h, dim, 2) * self.profile(r / h, dim).2
    }

    /// `F(r) = W'(r) / r`, so that `∇W = F · r_vec`; finite at `r = 0`.
    #[must_use]
    pub fn f(self, r: f64, h: f64, dim: usize) -> f64 {
        self.scale(h, dim, 2) * self.profile(r / h, dim).3
    }

    /// `∇²W = W'' + (d − 1) W'/r`.
    #[must_use]
    pub fn laplacian(self, r: f64, h: f64, dim: usize) -> f64 {
        #[allow(clippy::cast_precision_loss)]
        let dm1 = (dim - 1) as f64;
        let (_, _, wpp, wpq) = self.profile(r / h, dim);
        self.scale(h, dim, 2) * (wpp + dm1 * wpq)
    }
}

/// A kernel with its smoothing length and dimension fixed: `σ_d / h^d` and
/// `σ_d / h^{d+2}` computed once, for the hot loops of the particle simulation
/// (`Kernel::w` and friends recompute them with `powi` on every call).
///
/// ```
/// use _core::kernels::Kernel;
/// let k = Kernel::WendlandC2.fixed(0.13, 2).unwrap();
/// let r = 0.1;
/// assert!((k.w(r) - Kernel::WendlandC2.w(r, 0.13, 2)).abs() < 1e-12);
/// assert!((k.f(r) - Kernel::WendlandC2.f(r, 0.13, 2)).abs() < 1e-9);
/// assert_eq!(k.radius(), 0.26);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedKernel {
    kernel: Kernel,
    dim: usize,
    h: f64,
    inv_h: f64,
    radius: f64,
    radius2: f64,
    cw: f64,
    cf: f64,
}

impl Kernel {
    /// The evaluator of this kernel for a fixed `h` in `dim` dimensions.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] unless `h > 0` is finite and `dim` is 1, 2 or 3.
    pub fn fixed(self, h: f64, dim: usize) -> Result<FixedKernel> {
        if !(h.is_finite() && h > 0.0 && (1..=3).contains(&dim)) {
            return Err(Error::InvalidInput(format!(
                "kernel needs a finite h > 0 and dimension 1, 2 or 3, got h = {h}, dim = {dim}"
            )));
        }
        let radius = self.support() * h;
        Ok(FixedKernel {
            kernel: self,
            dim,
            h,
            inv_h: 1.0 / h,
            radius,
            radius2: radius * radius,
            cw: self.scale(h, dim, 0),
            cf: self.scale(h, dim, 2),
        })
    }
}

impl FixedKernel {
    /// The kernel.
    #[must_use]
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// The smoothing length.
    #[must_use]
    pub fn h(&self) -> f64 {
        self.h
    }

    /// The dimension.
    #[must_use]
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Support radius `support · h`: `W = 0` for `r >= radius`.
    #[must_use]
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// `radius²`.
    #[must_use]
    pub fn radius2(&self) -> f64 {
        self.radius2
    }

    /// `W(r)`.
    #[inline]
    #[must_use]
    pub fn w(&self, r: f64) -> f64 {
        self.cw * self.kernel.profile(r * self.inv_h, self.dim).0
    }

    /// `F(r) = W'(r) / r` (so `∇_a W_ab = F(r_ab) (x_a − x_b)`), finite at `r = 0`.
    #[inline]
    #[must_use]
    pub fn f(&self, r: f64) -> f64 {
        self.cf * self.kernel.profile(r * self.inv_h, self.dim).3
    }

    /// `(W(r), F(r))` in one evaluation.
    #[inline]
    #[must_use]
    pub fn w_f(&self, r: f64) -> (f64, f64) {
        let (w, _, _, f) = self.kernel.profile(r * self.inv_h, self.dim);
        (self.cw * w, self.cf * f)
    }
}
