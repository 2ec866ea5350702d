//! SPH operators (document §4.3.2 and §5.3.3; SPEC §3 item 3) as sparse matrices.
//!
//! # Kernels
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
//! # Smoothing length and neighbours
//!
//! Either a fixed `h`, or `h_a = η · s_a` with the local spacing
//! `s_a = local_h(points, k)[a]`, the distance to the `k`-th nearest other particle
//! (constant neighbour number; on a square grid with `k = 6` this is `√2 Δx`, in 1D with
//! `k = 2` it is `Δx`). Pairs use the mean `h_ab = (h_a + h_b) / 2`, which keeps
//! `W_ab = W_ba` and the operators' action–reaction structure. Derivatives with respect
//! to positions ignore the dependence of `h` on the positions (no "grad-h" terms).
//! Neighbours of `a` are all `b` (with `a` itself) with `r_ab < support · h_ab`; they
//! are found with the kd-tree within `support · h_a` of each particle and made symmetric
//! (`b ∈ N(a) ⇔ a ∈ N(b)`), which is complete since `h_ab <= max(h_a, h_b)`.
//!
//! # Operators (row `a`, sums over neighbours `b`)
//!
//! * Volume: `1/V_a = Σ_b W_ab`, `b = a` included (document §4.3.2).
//! * Gradient, eq. 4.17 (symmetric, from the generic eq. 4.15):
//!   `(∇p)_a = (1/V_a) Σ_{b≠a} (V_a² p_a + V_b² p_b) ∇_a W_ab`. It is exact for linear
//!   fields only where the kernel sums are symmetric, and not zero for a constant near
//!   boundaries. The *difference* form `(∇f)_a = Σ_b V_b (f_b − f_a) ∇_a W_ab` is zero
//!   for a constant by construction.
//! * Divergence, from the generic eq. 4.7 with `∂V_a/∂r_b = −V_a² Σ_c ∂W_ac/∂r_b`:
//!   `(∇·v)_a = −V_a Σ_{b≠a} ∇_a W_ab · (v_a − v_b)`. The document's eq. 4.16 prints a `+`:
//!   that is the same formula only if `∇W_ab` means `∇_b W_ab`; with `∇_a W_ab` (the
//!   meaning eq. 4.17 needs) the sign above is the one that gives `∇·x = d`.
//! * Direct Laplacian, eq. 5.4 (`sph-direct`): `(∇²f)_a = Σ_b V_b f_b ∇²W_ab`, `b = a`
//!   included.
//! * Brookshaw's Laplacian, eq. 5.5 with the factor 2 the document drops (SPEC §9):
//!   `(∇²f)_a = 2 Σ_b V_b (f_a − f_b) F_ab`. Since `F < 0` this is
//!   `2 Σ_b V_b |F_ab| (f_b − f_a)`: row sums are zero, off-diagonals positive.
//!
//! On an infinite lattice of spacing `Δx` (uniform `V`) the difference gradient of a
//! linear field, the divergence of `x` and Brookshaw's Laplacian of `|x|²` are all exact
//! up to the lattice-sum ratio `R = −Σ_b F(r_b) x_b² / Σ_b W(r_b)`, which by Poisson
//! summation differs from 1 by the kernel's Fourier transform at the reciprocal lattice
//! (`≈ 3.6e-2` for Wendland C2 in 2D at `h = 1.3 Δx`, `2e-3` at `h = 2 Δx`; far smaller
//! for the Gaussian). The tests compute `R` independently and check the operators against it.

use rayon::prelude::*;

use crate::kdtree::{KdTree, DEFAULT_LEAFSIZE};
use crate::reorder::Relabel;
use crate::sparse::{fill_rows, Csr};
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
                "unknown SPH kernel {name:?}; expected \"wendland\", \"cubic\" or \"gaussian\""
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

/// How the smoothing length is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Smoothing {
    /// The same `h` for every particle.
    Fixed(f64),
    /// `h_a = eta · local_h(points, k)[a]` (constant neighbour number).
    Adaptive {
        /// Factor on the local spacing.
        eta: f64,
        /// Which neighbour defines the local spacing.
        k: usize,
    },
}

/// Form of the SPH gradient.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GradientForm {
    /// Eq. 4.17: `(1/V_a) Σ (V_a² p_a + V_b² p_b) ∇_a W_ab` (energy-consistent with eq. 4.14).
    Symmetric,
    /// `Σ V_b (f_b − f_a) ∇_a W_ab`: zero for constants.
    Difference,
}

/// Form of the SPH Laplacian.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LaplacianForm {
    /// Brookshaw: `2 Σ V_b (f_a − f_b) F_ab` (document eq. 5.5 with the factor 2).
    Brookshaw,
    /// Eq. 5.4: `Σ V_b f_b ∇²W_ab`.
    Direct,
}

/// Particles with their smoothing lengths, symmetric neighbour lists and SPH volumes: the
/// set-up every SPH operator shares.
///
/// ```
/// use _core::sph::{Kernel, Smoothing, Sph, LaplacianForm};
/// let pts: Vec<[f64; 1]> = (0..40).map(|i| [f64::from(i) * 0.1]).collect();
/// let sph = Sph::new(&pts, Kernel::WendlandC2, Smoothing::Fixed(0.15)).unwrap();
/// let lap = sph.laplacian(LaplacianForm::Brookshaw);
/// let f: Vec<f64> = pts.iter().map(|p| 3.0).collect();
/// assert!(lap.matvec(&f).iter().all(|v| v.abs() < 1e-9)); // constants are in the kernel
/// ```
///
/// Internally the particles are relabelled in the kd-tree's leaf order (see
/// [`crate::reorder`]): every field below uses those labels, every public method takes
/// and returns the caller's.
#[derive(Debug, Clone)]
pub struct Sph<const D: usize> {
    points: Vec<[f64; D]>,
    kernel: Kernel,
    h: Vec<f64>,
    /// Neighbour lists (CSR pattern), `a` included, sorted.
    nb_ptr: Vec<usize>,
    nb_idx: Vec<usize>,
    volume: Vec<f64>,
    relabel: Relabel,
    /// User rows that every operator leaves empty ([`Sph::set_empty_rows`]).
    empty: Option<Vec<bool>>,
}

/// Pair geometry: `x_a − x_b`, `r_ab`, `h_ab`.
#[inline]
fn pair<const D: usize>(pa: &[f64; D], pb: &[f64; D], ha: f64, hb: f64) -> ([f64; D], f64, f64) {
    let mut dx = [0.0; D];
    let mut r2 = 0.0;
    for i in 0..D {
        dx[i] = pa[i] - pb[i];
        r2 += dx[i] * dx[i];
    }
    (dx, r2.sqrt(), 0.5 * (ha + hb))
}

impl<const D: usize> Sph<D> {
    /// Smoothing lengths, neighbour lists and volumes for `points`.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] for a non-positive `h` or `eta`, or `k == 0`;
    /// [`Error::TooFewPoints`] if there are not `k + 1` points for the adaptive `h` (or none);
    /// [`Error::NonFinite`] for a bad coordinate; [`Error::Duplicate`] if duplicate points
    /// make a local spacing zero.
    pub fn new(points: &[[f64; D]], kernel: Kernel, smoothing: Smoothing) -> Result<Self> {
        // relabel in leaf order: the queries below then walk the tree in memory order, and
        // every row reads its neighbours from nearby memory
        let (tree, order) = KdTree::build(points, DEFAULT_LEAFSIZE)?.into_leaf_labels();
        let relabel = Relabel::from_order(order);
        let owned = tree.leaf_points().to_vec();
        let points = owned.as_slice();
        let n = points.len();
        let h = match smoothing {
            Smoothing::Fixed(h) => {
                if !(h.is_finite() && h > 0.0) {
                    return Err(Error::InvalidInput(format!(
                        "SPH smoothing length h must be finite and > 0, got {h}"
                    )));
                }
                vec![h; n]
            }
            Smoothing::Adaptive { eta, k } => {
                if !(eta.is_finite() && eta > 0.0) {
                    return Err(Error::InvalidInput(format!(
                        "SPH eta must be finite and > 0, got {eta}"
                    )));
                }
                let mut h = tree.local_h(k)?;
                if let Some(a) = h.iter().position(|&v| v <= 0.0) {
                    // k + 1 coincident points: name the two smallest (user) labels of
                    // the point
                    let mut same: Vec<usize> = (0..n)
                        .filter(|&b| points[b] == points[a])
                        .map(|b| relabel.user(b))
                        .collect();
                    same.sort_unstable();
                    return Err(Error::Duplicate {
                        first: same[0],
                        second: *same.get(1).unwrap_or(&same[0]),
                    });
                }
                h.iter_mut().for_each(|v| *v *= eta);
                h
            }
        };
        let s = kernel.support();
        let radii: Vec<f64> = h.iter().map(|&v| s * v).collect();
        let (mut nb_ptr, mut nb_idx) = tree.within_batch(points, &radii);
        if matches!(smoothing, Smoothing::Adaptive { .. }) {
            // symmetrise: union of N(a) and {b : a ∈ N(b)}, keeping pairs with r < s h_ab
            let pattern = Csr {
                nrows: n,
                ncols: n,
                data: vec![0.0; nb_idx.len()],
                indptr: nb_ptr,
                indices: nb_idx,
            };
            let t = pattern.transpose();
            // both rows are sorted: merge them (each column once), keeping the pairs
            // inside the support of h_ab
            let sym = Csr::from_row_fn(n, n, |a, row| {
                let (p, q) = (pattern.row(a).0, t.row(a).0);
                let (mut i, mut j) = (0, 0);
                while i < p.len() || j < q.len() {
                    let b = match (p.get(i), q.get(j)) {
                        (Some(&x), Some(&y)) if x == y => {
                            i += 1;
                            j += 1;
                            x
                        }
                        (Some(&x), Some(&y)) if x < y => {
                            i += 1;
                            x
                        }
                        (Some(&x), None) => {
                            i += 1;
                            x
                        }
                        (_, Some(&y)) => {
                            j += 1;
                            y
                        }
                        (None, None) => break,
                    };
                    let (_, r, hab) = pair(&points[a], &points[b], h[a], h[b]);
                    if b == a || r < s * hab {
                        row.push(b, 0.0);
                    }
                }
            });
            nb_ptr = sym.indptr;
            nb_idx = sym.indices;
        }
        drop(tree);
        let mut sph = Self {
            points: owned,
            kernel,
            h,
            nb_ptr,
            nb_idx,
            volume: Vec::new(),
            relabel,
            empty: None,
        };
        sph.volume = (0..n)
            .into_par_iter()
            .with_min_len(256)
            .map(|a| {
                let mut sum = 0.0;
                for &b in sph.nb(a) {
                    let p = &sph.points;
                    let (_, r, hab) = pair(&p[a], &p[b], sph.h[a], sph.h[b]);
                    sum += kernel.w(r, hab, D);
                }
                1.0 / sum
            })
            .collect();
        Ok(sph)
    }

    /// Smoothing lengths `h_a`.
    #[must_use]
    pub fn h(&self) -> Vec<f64> {
        self.relabel.scatter(&self.h)
    }

    /// SPH volumes `V_a = 1 / Σ_b W_ab`.
    #[must_use]
    pub fn volumes(&self) -> Vec<f64> {
        self.relabel.scatter(&self.volume)
    }

    /// Neighbours of `a` (itself included), sorted.
    #[must_use]
    pub fn neighbours(&self, a: usize) -> Vec<usize> {
        let mut nb: Vec<usize> = self
            .nb(self.relabel.internal(a))
            .iter()
            .map(|&b| self.relabel.user(b))
            .collect();
        nb.sort_unstable();
        nb
    }

    /// Leave the rows where `rows[a]` is true empty in every operator built from now on
    /// (boundary particles: they are neighbours, but nothing is evaluated on them).
    ///
    /// # Errors
    /// [`Error::InvalidInput`] if `rows` does not have one entry per particle.
    pub fn set_empty_rows(&mut self, rows: &[bool]) -> Result<()> {
        if rows.len() != self.points.len() {
            return Err(Error::InvalidInput(format!(
                "boundary mask has length {}, expected one entry per particle ({})",
                rows.len(),
                self.points.len()
            )));
        }
        self.empty = Some(rows.to_vec());
        Ok(())
    }

    /// An operator filled into the neighbour pattern (internal labels), in user labels.
    fn to_user(&self, data: &[f64]) -> Csr {
        self.relabel
            .parts_to_user(&self.nb_ptr, &self.nb_idx, data, self.empty.as_deref())
    }

    /// Neighbours of internal particle `a`, in internal labels.
    fn nb(&self, a: usize) -> &[usize] {
        &self.nb_idx[self.nb_ptr[a]..self.nb_ptr[a + 1]]
    }

    /// Build one operator row by row; `term(a, b, dx, r, h_ab)` is called for each
    /// neighbour `b != a` and returns `(off-diagonal entry, diagonal contribution)`.
    fn assemble(
        &self,
        term: impl Fn(usize, usize, &[f64; D], f64, f64) -> (f64, f64) + Sync,
    ) -> Csr {
        // the neighbour pattern (with `a` itself) is the operator's pattern
        let data = fill_rows(&self.nb_ptr, &self.nb_idx, |a, cols, vals| {
            let (mut diag, mut at) = (0.0, 0);
            for (k, &b) in cols.iter().enumerate() {
                if b == a {
                    at = k;
                    continue;
                }
                let (dx, r, hab) = pair(&self.points[a], &self.points[b], self.h[a], self.h[b]);
                let (off, d) = term(a, b, &dx, r, hab);
                vals[k] = off;
                diag += d;
            }
            vals[at] = diag;
        });
        self.to_user(&data)
    }

    /// Gradient operators `[G_x, G_y, …]`: `(∇f)_i ≈ G_i f`.
    #[must_use]
    pub fn gradient(&self, form: GradientForm) -> [Csr; D] {
        let (k, v) = (self.kernel, &self.volume);
        std::array::from_fn(|i| match form {
            // eq. 4.17: off-diagonal V_b²/V_a F (x_a−x_b)_i, diagonal V_a Σ F (x_a−x_b)_i
            GradientForm::Symmetric => self.assemble(|a, b, dx, r, hab| {
                let g = k.f(r, hab, D) * dx[i];
                (v[b] * v[b] / v[a] * g, v[a] * g)
            }),
            // Σ V_b (f_b − f_a) F (x_a−x_b)_i
            GradientForm::Difference => self.assemble(|_, b, dx, r, hab| {
                let g = v[b] * k.f(r, hab, D) * dx[i];
                (g, -g)
            }),
        })
    }

    /// Divergence operators `[D_x, D_y, …]`: `∇·v ≈ Σ_i D_i v_i`, with
    /// `(∇·v)_a = −V_a Σ_b ∇_a W_ab · (v_a − v_b)` (eq. 4.7; see the module docs on eq. 4.16).
    #[must_use]
    pub fn divergence(&self) -> [Csr; D] {
        let (k, v) = (self.kernel, &self.volume);
        std::array::from_fn(|i| {
            self.assemble(|a, _, dx, r, hab| {
                let g = v[a] * k.f(r, hab, D) * dx[i];
                (g, -g)
            })
        })
    }

    /// Laplacian operator.
    #[must_use]
    pub fn laplacian(&self, form: LaplacianForm) -> Csr {
        let (k, v) = (self.kernel, &self.volume);
        match form {
            // 2 Σ V_b (f_a − f_b) F_ab
            LaplacianForm::Brookshaw => self.assemble(|_, b, _, r, hab| {
                let c = 2.0 * v[b] * k.f(r, hab, D);
                (-c, c)
            }),
            // Σ_b V_b f_b ∇²W_ab, b = a included
            LaplacianForm::Direct => {
                let data = fill_rows(&self.nb_ptr, &self.nb_idx, |a, cols, vals| {
                    for (val, &b) in vals.iter_mut().zip(cols) {
                        let (_, r, hab) =
                            pair(&self.points[a], &self.points[b], self.h[a], self.h[b]);
                        *val = v[b] * k.laplacian(r, hab, D);
                    }
                });
                self.to_user(&data)
            }
        }
    }
}

#[cfg(test)]
mod tests;
