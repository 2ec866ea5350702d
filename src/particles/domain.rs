//! The region a particle set lives in: an axis-aligned box, each axis either closed
//! (walls, or a clipping box for the Voronoi cells) or periodic.
//!
//! On a periodic axis `i` of period `L_i = hi_i − lo_i` positions are kept in
//! `[lo_i, hi_i)` ([`Domain::wrap`]) and pair separations are taken as the minimum image
//! ([`Domain::min_image`]): `dx_i ← dx_i − L_i · round(dx_i / L_i)`, which is the true
//! separation of the nearest images as long as interaction ranges stay below `L_i / 2`
//! (checked by the neighbour search).

use crate::{Error, Result};

/// An axis-aligned box `[lo, hi]`, with the axes flagged `periodic` wrapping around.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Domain<const D: usize> {
    /// Lower corner.
    pub lo: [f64; D],
    /// Upper corner.
    pub hi: [f64; D],
    /// Which axes are periodic (period `hi − lo`).
    pub periodic: [bool; D],
}

impl<const D: usize> Domain<D> {
    /// A box closed on every axis.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] unless every corner coordinate is finite and `hi > lo`.
    pub fn closed(lo: [f64; D], hi: [f64; D]) -> Result<Self> {
        Self::new(lo, hi, [false; D])
    }

    /// A box periodic on every axis.
    ///
    /// # Errors
    /// As [`Domain::closed`].
    pub fn periodic(lo: [f64; D], hi: [f64; D]) -> Result<Self> {
        Self::new(lo, hi, [true; D])
    }

    /// A box with the given periodic axes.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] unless every corner coordinate is finite, `hi > lo` and the
    /// box size is finite on every axis.
    pub fn new(lo: [f64; D], hi: [f64; D], periodic: [bool; D]) -> Result<Self> {
        for i in 0..D {
            let ok = lo[i].is_finite() && hi[i].is_finite() && hi[i] > lo[i];
            if !ok || !(hi[i] - lo[i]).is_finite() {
                return Err(Error::InvalidInput(format!(
                    "box must be finite with hi > lo on every axis (x1 > x0, y1 > y0), got \
                     lo = {lo:?}, hi = {hi:?}"
                )));
            }
        }
        Ok(Self { lo, hi, periodic })
    }

    /// Size `hi_i − lo_i` of axis `i`.
    #[must_use]
    pub fn size(&self, i: usize) -> f64 {
        self.hi[i] - self.lo[i]
    }

    /// Whether any axis is periodic.
    #[must_use]
    pub fn any_periodic(&self) -> bool {
        self.periodic.iter().any(|&p| p)
    }

    /// Map `p` into `[lo, hi)` on the periodic axes (closed axes are left alone).
    #[inline]
    pub fn wrap(&self, p: &mut [f64; D]) {
        for i in 0..D {
            if self.periodic[i] {
                let l = self.size(i);
                let mut x = p[i];
                if !(x >= self.lo[i] && x < self.hi[i]) {
                    x -= l * ((x - self.lo[i]) / l).floor();
                    // rounding can land exactly on hi
                    if x >= self.hi[i] {
                        x -= l;
                    }
                    if x < self.lo[i] {
                        x = self.lo[i];
                    }
                    p[i] = x;
                }
            }
        }
    }

    /// Replace a separation by the separation of the nearest periodic images.
    #[inline]
    pub fn min_image(&self, dx: &mut [f64; D]) {
        for i in 0..D {
            if self.periodic[i] {
                let l = self.size(i);
                dx[i] -= l * (dx[i] / l).round();
            }
        }
    }

    /// `a − b` with the minimum-image convention on the periodic axes.
    #[inline]
    #[must_use]
    pub fn separation(&self, a: &[f64; D], b: &[f64; D]) -> [f64; D] {
        let mut dx = [0.0; D];
        for i in 0..D {
            dx[i] = a[i] - b[i];
        }
        self.min_image(&mut dx);
        dx
    }

    /// Whether `p` lies in the box: `[lo, hi]` on closed axes, `[lo, hi)` on periodic ones.
    #[must_use]
    pub fn contains(&self, p: &[f64; D]) -> bool {
        (0..D).all(|i| {
            p[i] >= self.lo[i]
                && if self.periodic[i] {
                    p[i] < self.hi[i]
                } else {
                    p[i] <= self.hi[i]
                }
        })
    }

    /// Check that every point lies in the box; name the first that does not.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] naming the point.
    pub fn check_inside(&self, points: &[[f64; D]]) -> Result<()> {
        let Some(i) = points.iter().position(|p| !self.contains(p)) else {
            return Ok(());
        };
        let p = &points[i];
        let axis = (0..D)
            .find(|&k| {
                !(p[k] >= self.lo[k]
                    && (p[k] < self.hi[k] || (!self.periodic[k] && p[k] <= self.hi[k])))
            })
            .unwrap_or(0);
        let (lo, hi) = (self.lo[axis], self.hi[axis]);
        Err(Error::InvalidInput(if self.periodic[axis] {
            format!(
                "point {i} = {p:?} lies outside the period: on periodic axis {axis} every \
                 coordinate must lie in [x0, x1) = [{lo}, {hi}) (wrap the points into it)"
            )
        } else {
            format!(
                "point {i} = {p:?} lies outside the box: on axis {axis} every coordinate must \
                 lie in [{lo}, {hi}]"
            )
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_and_min_image() {
        let d = Domain::new([0.0, -1.0], [2.0, 1.0], [true, false]).unwrap();
        let mut p = [2.5, 3.0];
        d.wrap(&mut p);
        assert_eq!(p, [0.5, 3.0]); // y is closed: left alone
        let mut p = [-0.5, 0.0];
        d.wrap(&mut p);
        assert_eq!(p, [1.5, 0.0]);
        let mut p = [2.0, 0.0];
        d.wrap(&mut p);
        assert_eq!(p, [0.0, 0.0]);
        // tiny negative rounds to exactly hi: must land in [lo, hi)
        let mut p = [-1e-17, 0.0];
        d.wrap(&mut p);
        assert!(p[0] >= 0.0 && p[0] < 2.0, "{p:?}");
        assert_eq!(
            d.separation(&[1.9, 0.5], &[0.1, -0.5]),
            [1.9 - 0.1 - 2.0, 1.0]
        );
        assert!(d.contains(&[0.0, 1.0]) && !d.contains(&[2.0, 0.0]) && !d.contains(&[0.0, 1.1]));
        assert!(d
            .check_inside(&[[0.0, 0.0], [2.0, 0.0]])
            .unwrap_err()
            .to_string()
            .contains("point 1"));
    }

    #[test]
    fn bad_boxes() {
        assert!(Domain::closed([0.0], [0.0]).is_err());
        assert!(Domain::closed([0.0], [f64::NAN]).is_err());
        assert!(Domain::closed([-f64::MAX], [f64::MAX]).is_err()); // size overflows
    }
}
