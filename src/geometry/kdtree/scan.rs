//! The tree's frame for queries, and the linear scan for the rare queries outside it.
//!
//! The points are stored in the exact power-of-two frame of [`Frame::centred`] (the
//! identity for every input whose nonzero coordinate magnitudes lie in
//! `[2^-450, 2^450]`, i.e. about `[3e-136, 3e135]`: nothing is scaled then). In that band
//! a squared distance neither overflows (`(2 · 2^450)² · 3 < 2^1023`) nor underflows (a
//! nonzero difference of band values is at least `ulp(2^-450) = 2^-502`, whose square is
//! normal), so the tree computes exact-rounded distances of the original points up to the
//! power of two, with the brute-force-identical tie rule. Queries, radii and distance
//! bounds are mapped into the frame (exactly), distances back.
//!
//! A query with a nonzero coordinate outside the band in the frame (far away from the
//! points, or with a coordinate far below their scale next to a zero one) cannot use the
//! tree's arithmetic: it is answered by a linear scan over the points, with each distance
//! computed hypot-style (differences scaled by a power of two before squaring), `O(n)`
//! per such query.

use std::borrow::Cow;

use super::{KdTree, Neighbour};
use crate::geometry::frame::{exponent, ldexp, DISTANCE_SPREAD};

/// Whether every nonzero finite coordinate of `q` (in the frame) lies in the band (a
/// non-finite query has no neighbours, which the tree path reports as before).
#[inline]
pub(crate) fn in_band<const D: usize>(q: &[f64; D]) -> bool {
    q.iter().all(|&c| {
        c == 0.0 || !c.is_finite() || {
            let e = exponent(c);
            e > -DISTANCE_SPREAD && e <= DISTANCE_SPREAD
        }
    })
}

/// Whether mapping `q` into the frame (`f`) overflowed a finite coordinate.
#[inline]
pub(crate) fn overflows<const D: usize>(q: &[f64; D], f: &[f64; D]) -> bool {
    q.iter()
        .zip(f)
        .any(|(a, b)| a.is_finite() && !b.is_finite())
}

/// `|q − p|` for finite `q` and `p`, without overflow or underflow: the differences are
/// scaled by the power of two of the largest before squaring.
#[inline]
pub(crate) fn hypot_distance<const D: usize>(q: &[f64; D], p: &[f64; D]) -> f64 {
    let mut diff = [0.0; D];
    let mut big = 0.0f64;
    for d in 0..D {
        diff[d] = q[d] - p[d];
        big = big.max(diff[d].abs());
    }
    if big == 0.0 {
        return 0.0;
    }
    if !big.is_finite() {
        return f64::INFINITY;
    }
    let e = exponent(big);
    let mut s = 0.0;
    for x in diff {
        let y = ldexp(x, -e);
        s += y * y;
    }
    ldexp(s.sqrt(), e)
}

impl<const D: usize> KdTree<D> {
    /// The queries in the tree's frame (borrowed when nothing needs mapping), with every
    /// out-of-band query replaced by the first point (its answer comes from the scan), and
    /// the indices of those queries.
    pub(crate) fn frame_queries<'q>(
        &self,
        queries: &'q [[f64; D]],
    ) -> (Cow<'q, [[f64; D]]>, Vec<usize>) {
        let mut far = Vec::new();
        if self.frame.is_identity() {
            for (i, q) in queries.iter().enumerate() {
                if !in_band(q) {
                    far.push(i);
                }
            }
            if far.is_empty() {
                return (Cow::Borrowed(queries), far);
            }
        }
        let stand_in = self.pts[0];
        let mapped = queries
            .iter()
            .enumerate()
            .map(|(i, q)| {
                let f = self.frame.point(*q);
                if in_band(&f) && !overflows(q, &f) {
                    f
                } else {
                    if !self.frame.is_identity() {
                        far.push(i);
                    }
                    stand_in
                }
            })
            .collect();
        (Cow::Owned(mapped), far)
    }

    /// A distance bound (radius, upper bound) into the frame: an overflow is `+∞` (above
    /// every distance in the band), a positive bound that underflows is the smallest normal
    /// number (below every nonzero distance in the band, above zero).
    pub(crate) fn frame_bound(&self, r: f64) -> f64 {
        let f = self.frame.to_frame(r);
        if r > 0.0 && f < f64::MIN_POSITIVE {
            f64::MIN_POSITIVE
        } else {
            f
        }
    }

    /// Point `j` (leaf order) in input coordinates.
    #[inline]
    fn original(&self, j: usize) -> [f64; D] {
        self.frame.vector(self.pts[j])
    }

    /// The `min(k, n)` nearest points of `q` (input coordinates) at distance strictly
    /// below `max_distance`, by a scan: nearest first, ties by index; the rest are
    /// `(inf, n)` (length `min(k, n)`).
    pub(crate) fn knn_scan(&self, q: &[f64; D], k: usize, max_distance: f64) -> Vec<Neighbour> {
        let n = self.len();
        let k = k.min(n);
        let mut best: Vec<Neighbour> = Vec::with_capacity(k + 1);
        for j in 0..n {
            let d = hypot_distance(q, &self.original(j));
            let i = self.idx[j];
            if d.partial_cmp(&max_distance) != Some(std::cmp::Ordering::Less) {
                continue;
            }
            // `x` comes before the candidate (nearer, or as near with a smaller index)
            let before = |x: &Neighbour| x.distance < d || (x.distance == d && x.index < i);
            if best.len() == k && best.last().is_some_and(before) {
                continue;
            }
            let at = best.partition_point(before);
            best.insert(
                at,
                Neighbour {
                    index: i,
                    distance: d,
                },
            );
            best.truncate(k);
        }
        best.resize(
            k,
            Neighbour {
                index: n,
                distance: f64::INFINITY,
            },
        );
        best
    }

    /// Indices of the points within distance `r` of `q` (input coordinates), by a scan,
    /// sorted.
    pub(crate) fn within_scan(&self, q: &[f64; D], r: f64) -> Vec<usize> {
        let mut out: Vec<usize> = (0..self.len())
            .filter(|&j| hypot_distance(q, &self.original(j)) <= r)
            .map(|j| self.idx[j])
            .collect();
        out.sort_unstable();
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hypot_distance_has_no_overflow_or_underflow() {
        let rel = |x: f64, y: f64| ((x - y) / y).abs();
        assert!(rel(hypot_distance(&[0.0, 0.0], &[3e300, 4e300]), 5e300) < 1e-15);
        assert!(rel(hypot_distance(&[0.0, 0.0], &[3e-300, 4e-300]), 5e-300) < 1e-15);
        assert_eq!(hypot_distance(&[1e-320], &[0.0]), 1e-320);
        assert_eq!(hypot_distance(&[1.0, 2.0], &[1.0, 2.0]), 0.0);
        assert!(in_band(&[0.0, 1e100, -1e-100]));
        assert!(in_band(&[f64::NAN]));
        assert!(!in_band(&[1e200]) && !in_band(&[1e-200]));
    }

    /// The scan keeps the `k` nearest by `(distance, index)` for far queries (where every
    /// distance rounds to the same value: ties by index) and tiny ones.
    #[test]
    fn scan_matches_sorted_brute_force() {
        let pts: Vec<[f64; 2]> = (0..200)
            .map(|i| {
                let t = f64::from(i) * 0.618_033_988_749_895;
                [t.fract(), (t * 7.3).fract()]
            })
            .collect();
        let tree = KdTree::build(&pts, 8).unwrap();
        for q in [
            [1e200, -3e199],
            [1e-300, 0.5],
            [0.0, 1e-320],
            [-1e180, 1e180],
        ] {
            for k in [1, 4, 17, 200, 250] {
                let mut got = Vec::new();
                tree.nearest_n(&q, k, &mut got);
                let mut all: Vec<(f64, usize)> = pts
                    .iter()
                    .enumerate()
                    .map(|(i, p)| (hypot_distance(&q, p), i))
                    .collect();
                all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                let want: Vec<usize> = all.iter().take(k).map(|x| x.1).collect();
                let have: Vec<usize> = got.iter().map(|n| n.index).collect();
                assert_eq!(have, want, "q = {q:?}, k = {k}");
                let mut ids = Vec::new();
                let r = all[all.len() / 3].0;
                tree.within(&q, r, &mut ids);
                let mut w: Vec<usize> = all.iter().filter(|x| x.0 <= r).map(|x| x.1).collect();
                w.sort_unstable();
                assert_eq!(ids, w);
            }
        }
    }
}
