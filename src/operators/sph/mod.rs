//! SPH operators (document §4.3.2 and §5.3.3; docs/definitions.md §3 item 3) as sparse matrices.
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
//! * Brookshaw's Laplacian, eq. 5.5 with the factor 2 the document drops (docs/definitions.md §9):
//!   `(∇²f)_a = 2 Σ_b V_b (f_a − f_b) F_ab`. Since `F < 0` this is
//!   `2 Σ_b V_b |F_ab| (f_b − f_a)`: row sums are zero, off-diagonals positive.
//!
//! On an infinite lattice of spacing `Δx` (uniform `V`) the difference gradient of a
//! linear field, the divergence of `x` and Brookshaw's Laplacian of `|x|²` are all exact
//! up to the lattice-sum ratio `R = −Σ_b F(r_b) x_b² / Σ_b W(r_b)`, which by Poisson
//! summation differs from 1 by the kernel's Fourier transform at the reciprocal lattice
//! (`≈ 3.6e-2` for Wendland C2 in 2D at `h = 1.3 Δx`, `2e-3` at `h = 2 Δx`; far smaller
//! for the Gaussian). The tests compute `R` independently and check the operators against it.

//!
//! The kernels are in [`crate::kernels`]; this module holds the set-up every SPH
//! operator shares ([`Sph`]: smoothing lengths, symmetric neighbour lists, volumes) and
//! `ops` the operators themselves.

use rayon::prelude::*;

pub use crate::kernels::Kernel;
use crate::linalg::sparse::Csr;
use crate::particles::relabel::Relabel;
use crate::particles::ParticleSet;
use crate::{Error, Result};

mod ops;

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

impl GradientForm {
    /// Parse `"symmetric"` or `"difference"`.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] for any other name.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "symmetric" => Ok(Self::Symmetric),
            "difference" => Ok(Self::Difference),
            _ => Err(Error::InvalidInput(format!(
                "SPH gradient form must be \"symmetric\" or \"difference\", got {name:?}"
            ))),
        }
    }
}

/// Form of the SPH Laplacian.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LaplacianForm {
    /// Brookshaw: `2 Σ V_b (f_a − f_b) F_ab` (document eq. 5.5 with the factor 2).
    Brookshaw,
    /// Eq. 5.4: `Σ V_b f_b ∇²W_ab`.
    Direct,
}

impl LaplacianForm {
    /// Parse `"brookshaw"` or `"direct"`.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] for any other name.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "brookshaw" => Ok(Self::Brookshaw),
            "direct" => Ok(Self::Direct),
            _ => Err(Error::InvalidInput(format!(
                "SPH Laplacian form must be \"brookshaw\" or \"direct\", got {name:?}"
            ))),
        }
    }
}

/// Particles with their smoothing lengths, symmetric neighbour lists and SPH volumes: the
/// set-up every SPH operator shares.
///
/// ```
/// use _core::operators::sph::{Kernel, Smoothing, Sph, LaplacianForm};
/// let pts: Vec<[f64; 1]> = (0..40).map(|i| [f64::from(i) * 0.1]).collect();
/// let sph = Sph::new(&pts, Kernel::WendlandC2, Smoothing::Fixed(0.15)).unwrap();
/// let lap = sph.laplacian(LaplacianForm::Brookshaw, None).unwrap();
/// let f: Vec<f64> = pts.iter().map(|p| 3.0).collect();
/// assert!(lap.matvec(&f).iter().all(|v| v.abs() < 1e-9)); // constants are in the kernel
/// ```
///
/// Internally the particles are relabelled in the kd-tree's leaf order (see
/// [`crate::particles::relabel`]): every field below uses those labels, every public method takes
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
}

/// Why a smoothing length outside [`smoothing_range`] is refused.
const KERNEL_RANGE_WHY: &str = "the kernel values (∝ h^-d) and derivatives (∝ h^-(d+2)) \
     and the SPH volumes (∝ h^d) would overflow or underflow in double precision; rescale \
     the points (or choose h / eta accordingly)";

/// Largest `|log2 h|`: `h^±(D+2)` stays within `2^±1000`, so kernel values, derivatives,
/// volumes and their products in every operator are normal floating-point numbers.
fn max_log2_h<const D: usize>() -> i32 {
    #[allow(clippy::cast_possible_truncation, clippy::cast_possible_wrap)]
    let p = (D + 2) as i32;
    1000 / p
}

/// Whether the smoothing length `h` keeps every kernel quantity finite and normal.
fn smoothing_length_ok<const D: usize>(h: f64) -> bool {
    h.is_finite() && h > 0.0 && crate::geometry::frame::exponent(h).abs() <= max_log2_h::<D>()
}

/// The accepted smoothing lengths, for messages.
fn smoothing_range<const D: usize>() -> String {
    let e = max_log2_h::<D>();
    format!(
        "[2^-{e}, 2^{e}] ≈ [{:.1e}, {:.1e}] in {D}D",
        crate::geometry::frame::ldexp(1.0, -e),
        crate::geometry::frame::ldexp(1.0, e)
    )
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
        Self::from_particles(&ParticleSet::new(points.to_vec(), None)?, kernel, smoothing)
    }

    /// [`Sph::new`] on a particle set, reusing its kd-tree and local spacing. Periodic
    /// domains are not supported (the kernel sums would need the images).
    ///
    /// # Errors
    /// As [`Sph::new`]; [`Error::InvalidInput`] for a periodic domain.
    pub fn from_particles(
        set: &ParticleSet<D>,
        kernel: Kernel,
        smoothing: Smoothing,
    ) -> Result<Self> {
        if set.domain().is_some_and(|d| d.any_periodic()) {
            return Err(Error::InvalidInput(
                "SPH operators on a periodic domain are not implemented".into(),
            ));
        }
        // relabel in leaf order: the queries below then walk the tree in memory order, and
        // every row reads its neighbours from nearby memory
        let (tree, order) = set.tree()?.clone().into_leaf_labels();
        let relabel = Relabel::from_order(order);
        let owned = tree.leaf_points().to_vec();
        let points = owned.as_slice();
        let n = points.len();
        let h = match smoothing {
            Smoothing::Fixed(h) => {
                if !(h.is_finite() && h > 0.0) {
                    return Err(Error::InvalidInput(format!(
                        "h must be a finite positive number (the SPH smoothing length), got {h}"
                    )));
                }
                if !smoothing_length_ok::<D>(h) {
                    return Err(Error::InvalidInput(format!(
                        "SPH smoothing length h = {h:e} is outside {}: {}",
                        smoothing_range::<D>(),
                        KERNEL_RANGE_WHY
                    )));
                }
                vec![h; n]
            }
            Smoothing::Adaptive { eta, k } => {
                if !(eta.is_finite() && eta > 0.0) {
                    return Err(Error::InvalidInput(format!(
                        "eta must be a finite positive number (h = eta times the local spacing), got {eta}"
                    )));
                }
                // the set's spacing (shared with the other methods), in leaf labels;
                // k + 1 coincident points are reported by it with the caller's indices
                let spacing = set.spacing(k)?;
                let h: Vec<f64> = relabel
                    .gather(&spacing)
                    .into_iter()
                    .map(|v| eta * v)
                    .collect();
                if let Some(a) = h.iter().position(|&v| !smoothing_length_ok::<D>(v)) {
                    return Err(Error::InvalidInput(format!(
                        "SPH smoothing length h = eta · local_h = {:e} of particle {} (eta = \
                         {eta:e}) is outside {}: {}",
                        h[a],
                        relabel.user(a),
                        smoothing_range::<D>(),
                        KERNEL_RANGE_WHY
                    )));
                }
                h
            }
        };
        let s = kernel.support();
        let radii: Vec<f64> = h.iter().map(|&v| s * v).collect();
        let (mut nb_ptr, mut nb_idx) = tree.try_within_batch(points, &radii)?;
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

    /// Check a mask of rows to leave empty (boundary particles: they are neighbours, but
    /// nothing is evaluated on them): one entry per particle, in the caller's labels.
    fn check_empty(&self, empty: Option<&[bool]>) -> Result<()> {
        match empty {
            Some(rows) if rows.len() != self.points.len() => Err(Error::InvalidInput(format!(
                "boundary mask has length {}, expected one entry per particle ({})",
                rows.len(),
                self.points.len()
            ))),
            _ => Ok(()),
        }
    }

    /// An operator filled into the neighbour pattern (internal labels), in user labels,
    /// with the rows where `empty` is true left empty.
    fn to_user(&self, data: &[f64], empty: Option<&[bool]>) -> Csr {
        self.relabel
            .parts_to_user(&self.nb_ptr, &self.nb_idx, data, empty)
    }

    /// Neighbours of internal particle `a`, in internal labels.
    fn nb(&self, a: usize) -> &[usize] {
        &self.nb_idx[self.nb_ptr[a]..self.nb_ptr[a + 1]]
    }
}

#[cfg(test)]
mod tests;
