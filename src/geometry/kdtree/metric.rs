//! Minkowski distances `‖x − y‖_p = (Σ_i |x_i − y_i|^p)^(1/p)` for `1 <= p <= ∞`, with
//! optional periodic axes (the minimum image along each, `periodic.rs`).
//!
//! Searches compare *reduced* distances, a monotone function of the distance that needs
//! no root: `Σ|t_i|` (p = 1), `Σ t_i²` (p = 2), `max |t_i|` (p = ∞), `Σ|t_i / u|^p`
//! otherwise; they are summed in dimension order. The unit `u` of a general `p` is 1
//! where every power the search forms stays normal (`p (|E| + 53) <= 1000`, `2^E` the
//! largest coordinate it meets: the tree's box, the queries and the periods, in the
//! tree's frame), so the sums are those of a plain scan; otherwise it is `2^(E + 1)`, so
//! each term is at most 1 and the sum never overflows, whatever `p` and the scale of the
//! data; a term then underflows only for `|t_i| < u · 2^(-1074/p)`, which for `p <= 20`
//! is below the spacing of doubles near `u` (distances that small compare as equal, as
//! the coordinates cannot resolve them either). A reported distance is the root of
//! the reduced one, and a radius test is `dist <= r` on that root, so the decisions are
//! those of a brute-force scan computing the same sums.
//!
//! Box bounds: for a query box `Q` and a node box `B` the per-axis bounds `g_i`, `G_i`
//! (`periodic::interval_bounds`) give `Σ g_i^p <= red(q, x) <= Σ G_i^p` for every
//! `q ∈ Q`, `x ∈ B` (the same for p = 1, ∞ with sum / max). Floating-point rounding can
//! move a bound by a few ulps past a point's reduced distance, so pruning compares with
//! a relative slack [`SLACK`] that only ever visits more nodes, and bulk acceptance
//! (every point of a node) requires the upper bound to be [`SLACK`] below the radius.

use super::periodic::{interval_bounds, wrap_diff, wrap_into};
use crate::{Error, Result};

/// Relative slack on box bounds (far above the rounding of a few dozen operations).
pub(crate) const SLACK: f64 = 1e-12;

/// The exponent `p` of a Minkowski distance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Minkowski {
    /// `p = 1`: Manhattan.
    L1,
    /// `p = 2`: Euclidean.
    L2,
    /// `p = ∞`: Chebyshev.
    LInf,
    /// Any other finite `p > 1`, and the reciprocal `inv` (a power of two, `1` from
    /// [`Minkowski::new`]) of the unit of its reduced distances `Σ (|t_i| · inv)^p`:
    /// the searches set the unit from the extent of the data (see the module doc), so
    /// that the powers neither overflow nor, for distances the coordinates resolve,
    /// underflow.
    P(f64, f64),
}

impl Minkowski {
    /// The distance for exponent `p` (`f64::INFINITY` for Chebyshev).
    ///
    /// # Errors
    /// [`Error::InvalidInput`] unless `1 <= p <= ∞`.
    pub fn new(p: f64) -> Result<Self> {
        if p.is_nan() || p < 1.0 {
            return Err(Error::InvalidInput(format!(
                "p must satisfy 1 <= p <= inf, got {p}"
            )));
        }
        Ok(if p == 1.0 {
            Self::L1
        } else if p == 2.0 {
            Self::L2
        } else if p == f64::INFINITY {
            Self::LInf
        } else {
            Self::P(p, 1.0)
        })
    }

    /// Add the axis distance `a >= 0` to the reduced sum `s`.
    #[inline]
    pub(crate) fn acc(self, s: f64, a: f64) -> f64 {
        match self {
            Self::L1 => s + a,
            Self::L2 => s + a * a,
            Self::LInf => s.max(a),
            Self::P(p, inv) => s + (a * inv).powf(p),
        }
    }

    /// Distance from a reduced distance.
    #[inline]
    pub(crate) fn to_dist(self, red: f64) -> f64 {
        match self {
            Self::L1 | Self::LInf => red,
            Self::L2 => red.sqrt(),
            Self::P(p, inv) => red.powf(1.0 / p) / inv,
        }
    }

    /// Reduced distance of a distance `d >= 0`.
    #[inline]
    pub(crate) fn to_red(self, d: f64) -> f64 {
        match self {
            Self::L1 | Self::LInf => d,
            Self::L2 => d * d,
            Self::P(p, inv) => (d * inv).powf(p),
        }
    }

    /// A ratio `x` of distances as the ratio of their reduced distances (no unit).
    #[inline]
    pub(crate) fn ratio_to_red(self, x: f64) -> f64 {
        match self {
            Self::L1 | Self::LInf => x,
            Self::L2 => x * x,
            Self::P(p, _) => x.powf(p),
        }
    }

    /// This exponent with the unit of reduced distances `2^e` (general `p` only; the
    /// others need none: the tree's frame keeps their sums in range).
    #[must_use]
    pub(crate) fn with_unit_exponent(self, e: i32) -> Self {
        match self {
            Self::P(p, _) => Self::P(p, crate::geometry::frame::ldexp(1.0, -e)),
            other => other,
        }
    }
}

/// A Minkowski distance with per-axis periods (`0` for an open axis).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Metric<const D: usize> {
    /// The exponent.
    pub kind: Minkowski,
    /// `period[i] > 0`: axis `i` is periodic with that period; `0`: open.
    pub period: [f64; D],
}

impl<const D: usize> Metric<D> {
    /// Euclidean distance, no periodic axis.
    #[must_use]
    pub fn euclidean() -> Self {
        Self {
            kind: Minkowski::L2,
            period: [0.0; D],
        }
    }

    /// Exponent `p`, periods `period` (0 = open axis).
    ///
    /// # Errors
    /// [`Error::InvalidInput`] for `p` outside `[1, ∞]` or a negative or non-finite period.
    pub fn new(p: f64, period: [f64; D]) -> Result<Self> {
        if let Some(i) = period.iter().position(|l| !(l.is_finite() && *l >= 0.0)) {
            return Err(Error::InvalidInput(format!(
                "boxsize must be finite and >= 0, got {} on axis {i}",
                period[i]
            )));
        }
        Ok(Self {
            kind: Minkowski::new(p)?,
            period,
        })
    }

    /// Whether some axis is periodic.
    #[must_use]
    pub fn is_periodic(&self) -> bool {
        self.period.iter().any(|&l| l > 0.0)
    }

    /// Euclidean with no periodic axis (the case of the fast batch searches).
    #[must_use]
    pub fn is_plain_euclidean(&self) -> bool {
        self.kind == Minkowski::L2 && !self.is_periodic()
    }

    /// `q` wrapped into `[0, L)` along the periodic axes.
    #[inline]
    #[must_use]
    pub fn wrap(&self, q: &[f64; D]) -> [f64; D] {
        let mut w = *q;
        for d in 0..D {
            if self.period[d] > 0.0 {
                w[d] = wrap_into(q[d], self.period[d]);
            }
        }
        w
    }

    /// Reduced distance between `a` and `b` (both inside the periods).
    #[inline]
    pub(crate) fn red(&self, a: &[f64; D], b: &[f64; D]) -> f64 {
        let mut s = 0.0;
        for d in 0..D {
            s = self.kind.acc(s, wrap_diff(a[d] - b[d], self.period[d]));
        }
        s
    }

    /// Distance between `a` and `b` (both inside the periods).
    #[inline]
    #[must_use]
    pub fn dist(&self, a: &[f64; D], b: &[f64; D]) -> f64 {
        self.kind.to_dist(self.red(a, b))
    }

    /// Reduced `(min, max)` distance between boxes `a` and `b` (`[lo, hi]` each; an
    /// empty box `lo > hi` gives `(inf, inf)`).
    #[inline]
    pub(crate) fn box_bounds(&self, a: &[[f64; D]; 2], b: &[[f64; D]; 2]) -> (f64, f64) {
        if a[0][0] > a[1][0] || b[0][0] > b[1][0] {
            return (f64::INFINITY, f64::INFINITY);
        }
        let (mut lo, mut hi) = (0.0, 0.0);
        for d in 0..D {
            let (g, h) = interval_bounds(a[0][d] - b[1][d], a[1][d] - b[0][d], self.period[d]);
            lo = self.kind.acc(lo, g);
            hi = self.kind.acc(hi, h);
        }
        (lo, hi)
    }

    /// Reduced lower bound of the distance from point `q` to box `b`.
    #[inline]
    pub(crate) fn point_box_min(&self, q: &[f64; D], b: &[[f64; D]; 2]) -> f64 {
        if b[0][0] > b[1][0] {
            return f64::INFINITY;
        }
        let mut lo = 0.0;
        for d in 0..D {
            let (tlo, thi) = (q[d] - b[1][d], q[d] - b[0][d]);
            let g = if self.period[d] > 0.0 {
                interval_bounds(tlo, thi, self.period[d]).0
            } else if tlo > 0.0 {
                tlo
            } else if thi < 0.0 {
                -thi
            } else {
                0.0
            };
            lo = self.kind.acc(lo, g);
        }
        lo
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reduced_and_true_distances() {
        let a = [0.0, 0.0];
        let b = [3.0, -4.0];
        let m = |p| Metric::new(p, [0.0; 2]).unwrap();
        assert_eq!(m(1.0).dist(&a, &b), 7.0);
        assert_eq!(m(2.0).dist(&a, &b), 5.0);
        assert_eq!(m(f64::INFINITY).dist(&a, &b), 4.0);
        let d3 = m(3.0).dist(&a, &b);
        assert!((d3 - 91f64.powf(1.0 / 3.0)).abs() < 1e-14);
        assert!(Minkowski::new(0.5).is_err());
        assert!(Minkowski::new(f64::NAN).is_err());
    }

    #[test]
    fn periodic_minimum_image() {
        let m = Metric::new(2.0, [1.0, 0.0]).unwrap();
        // x: 0.05 vs 0.95 is 0.1 apart on the circle; y is open
        let d = m.dist(&[0.05, 0.0], &[0.95, 0.5]);
        assert!((d - (0.01f64 + 0.25).sqrt()).abs() < 1e-15);
        assert_eq!(m.wrap(&[1.25, 7.0]), [0.25, 7.0]);
        assert!(Metric::new(2.0, [-1.0, 0.0]).is_err());
    }

    #[test]
    fn box_bounds_bracket_point_distances() {
        use rand::{rngs::SmallRng, Rng, SeedableRng};
        let mut rng = SmallRng::seed_from_u64(7);
        for p in [1.0, 2.0, 3.0, f64::INFINITY] {
            for period in [[0.0, 0.0, 0.0], [1.0, 1.0, 0.0]] {
                let m = Metric::new(p, period).unwrap();
                for _ in 0..200 {
                    let bx = |rng: &mut SmallRng| {
                        let mut b = [[0.0; 3]; 2];
                        for d in 0..3 {
                            let (x, y) = (rng.random::<f64>(), rng.random::<f64>());
                            b[0][d] = x.min(y);
                            b[1][d] = x.max(y);
                        }
                        b
                    };
                    let (a, b) = (bx(&mut rng), bx(&mut rng));
                    let (lo, hi) = m.box_bounds(&a, &b);
                    for _ in 0..20 {
                        let pick = |rng: &mut SmallRng, b: &[[f64; 3]; 2]| {
                            std::array::from_fn(|d| {
                                b[0][d] + rng.random::<f64>() * (b[1][d] - b[0][d])
                            })
                        };
                        let (x, y) = (pick(&mut rng, &a), pick(&mut rng, &b));
                        let r = m.red(&x, &y);
                        assert!(lo <= r * (1.0 + SLACK) && r <= hi * (1.0 + SLACK));
                        assert!(m.point_box_min(&x, &b) <= r * (1.0 + SLACK));
                    }
                }
            }
        }
    }
}
