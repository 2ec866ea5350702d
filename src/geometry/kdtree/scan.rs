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

use rayon::prelude::*;

use super::batch::{try_filled, NeighbourIndex};
use super::metric::{Metric, Minkowski};
use super::pairs::NodeWeights;
use super::periodic::wrap_diff;
use super::{KdTree, Neighbour};
use crate::geometry::frame::{exponent, ldexp, DISTANCE_SPREAD};
use crate::{Error, Result};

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
        self.knn_scan_by(q, k, max_distance, hypot_distance)
    }

    /// [`KdTree::knn_scan`] with the distance `dist(q, p)`.
    fn knn_scan_by(
        &self,
        q: &[f64; D],
        k: usize,
        max_distance: f64,
        dist: impl Fn(&[f64; D], &[f64; D]) -> f64,
    ) -> Vec<Neighbour> {
        let n = self.len();
        let k = k.min(n);
        let mut best: Vec<Neighbour> = Vec::with_capacity(k + 1);
        for j in 0..n {
            let d = dist(q, &self.original(j));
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
        self.within_scan_by(q, r, hypot_distance)
    }

    /// [`KdTree::within_scan`] with the distance `dist(q, p)`.
    fn within_scan_by(
        &self,
        q: &[f64; D],
        r: f64,
        dist: impl Fn(&[f64; D], &[f64; D]) -> f64,
    ) -> Vec<usize> {
        let mut out: Vec<usize> = (0..self.len())
            .filter(|&j| dist(q, &self.original(j)) <= r)
            .map(|j| self.idx[j])
            .collect();
        out.sort_unstable();
        out
    }
}

/// `metric(q, p)` for finite `q` and `p` (inside the periods), without overflow or
/// underflow: the axis distances are scaled by the power of two of the largest before
/// they are raised to `p`.
#[inline]
pub(crate) fn metric_distance<const D: usize>(m: &Metric<D>, q: &[f64; D], p: &[f64; D]) -> f64 {
    let mut diff = [0.0; D];
    let mut big = 0.0f64;
    for d in 0..D {
        diff[d] = wrap_diff(q[d] - p[d], m.period[d]);
        big = big.max(diff[d]);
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
        s = m.kind.acc(s, ldexp(x, -e));
    }
    ldexp(m.kind.to_dist(s), e)
}

/// The CSR rows `(indptr, indices)` with the rows `rows[..].0` (ascending) replaced by
/// `rows[..].1`.
///
/// # Errors
/// [`Error::OutOfMemory`] if the output cannot be allocated.
pub(crate) fn splice_rows<I: NeighbourIndex>(
    indptr: &[usize],
    indices: &[I],
    rows: &[(usize, Vec<usize>)],
) -> Result<(Vec<usize>, Vec<I>)> {
    let extra: usize = rows.iter().map(|(_, r)| r.len()).sum();
    let m = indptr.len() - 1;
    let mut ptr = Vec::with_capacity(m + 1);
    ptr.push(0usize);
    let mut out = try_filled(
        indices.len() + extra,
        I::default(),
        "radius neighbour lists",
    )?;
    let mut next_far = rows.iter().peekable();
    let mut o = 0;
    for a in 0..m {
        if let Some((_, row)) = next_far.next_if(|(qi, _)| *qi == a) {
            for &i in row {
                out[o] = I::from_index(i);
                o += 1;
            }
        } else {
            let src = &indices[indptr[a]..indptr[a + 1]];
            out[o..o + src.len()].copy_from_slice(src);
            o += src.len();
        }
        ptr.push(o);
    }
    out.truncate(o);
    Ok((ptr, out))
}

/// The searches under any [`Metric`], run in the tree's frame: queries wrapped into the
/// periods and mapped into the frame, radii and bounds mapped, distances mapped back;
/// queries outside the frame's band are answered by a scan with
/// `metric_distance` (exact search, which meets every `eps` guarantee).
impl<const D: usize> KdTree<D> {
    /// `metric` in the tree's frame: its periods mapped, and for a general exponent the
    /// unit of reduced distances set above every coordinate of the search (this tree's
    /// box, `other`'s, the frame `queries` and the periods; see the `metric` module doc).
    fn frame_metric(
        &self,
        metric: &Metric<D>,
        queries: &[[f64; D]],
        other: Option<&KdTree<D>>,
    ) -> Metric<D> {
        let mut m = *metric;
        for l in &mut m.period {
            *l = self.frame.to_frame(*l);
        }
        if let Minkowski::P(..) = m.kind {
            let finite = |x: &f64| x.is_finite();
            let boxes = std::iter::once(self)
                .chain(other)
                .filter_map(|t| t.boxes.first());
            let big = boxes
                .flatten()
                .flatten()
                .chain(queries.iter().flatten())
                .chain(m.period.iter())
                .copied()
                .filter(finite)
                .fold(0.0f64, |a, x| a.max(x.abs()));
            // unit 1 where every power the search forms stays normal (coordinates up to
            // 2^E, distances they resolve down to 2^(E - 53)): the sums are then those
            // of a plain scan; else 2^(E + 1) > |t_i|, every term at most 1
            let e = if big > 0.0 { exponent(big) } else { 0 };
            let Minkowski::P(p, _) = m.kind else {
                unreachable!("matched above")
            };
            let plain = f64::from(e.abs() + 53) * p <= 1000.0;
            m.kind = m.kind.with_unit_exponent(if plain { 0 } else { e + 1 });
        }
        m
    }

    /// The queries wrapped into the periods of `metric` (borrowed without periodic axes).
    fn wrapped<'q>(queries: &'q [[f64; D]], metric: &Metric<D>) -> Cow<'q, [[f64; D]]> {
        if metric.is_periodic() {
            Cow::Owned(queries.par_iter().map(|q| metric.wrap(q)).collect())
        } else {
            Cow::Borrowed(queries)
        }
    }

    /// Error unless `other` stores its points in the same frame (two-tree searches
    /// compare coordinates of both trees directly).
    fn same_frame(&self, other: &KdTree<D>) -> Result<()> {
        if self.frame == other.frame {
            Ok(())
        } else {
            Err(Error::InvalidInput(format!(
                "the two trees' points lie at scales 2^{} apart, too far for one exact frame; \
                 rescale the data of both trees by the same factor first",
                (self.frame.exp - other.frame.exp).abs()
            )))
        }
    }

    /// k nearest neighbours of every query under `metric` with approximation `eps`:
    /// row-major `(m * k)` distances and indices, nearest first, ties by index, keeping
    /// only distances `< max_distance`; missing ones are `(inf, n)`. Parallel over
    /// queries. With the Euclidean metric and `eps = 0` this equals
    /// [`KdTree::knn_batch_bounded`].
    #[must_use]
    pub fn knn_with(
        &self,
        queries: &[[f64; D]],
        k: usize,
        max_distance: f64,
        metric: &Metric<D>,
        eps: f64,
    ) -> (Vec<f64>, Vec<usize>) {
        let w = Self::wrapped(queries, metric);
        let (q, far) = self.frame_queries(&w);
        let fm = self.frame_metric(metric, &q, None);
        let (mut dist, mut ind) =
            self.knn_with_in_frame(&q, k, self.frame_bound(max_distance), &fm, eps);
        drop(q);
        if !self.frame.is_identity() {
            dist.par_iter_mut()
                .with_min_len(4096)
                .for_each(|d| *d = self.frame.length(*d));
        }
        if k > 0 && !(max_distance.is_nan() || max_distance <= 0.0) {
            for &qi in &far {
                let row = self.knn_scan_by(&w[qi], k, max_distance, |a, b| {
                    metric_distance(metric, a, b)
                });
                for (s, nb) in row.into_iter().enumerate() {
                    dist[qi * k + s] = nb.distance;
                    ind[qi * k + s] = nb.index;
                }
            }
        }
        (dist, ind)
    }

    /// Radius neighbour lists under `metric` with approximation `eps`, CSR
    /// `(indptr, indices)`: row `a` holds the points within `radii[a]` of `queries[a]`
    /// (see the `search` module doc for `eps > 0`), sorted by index. Parallel over queries.
    ///
    /// # Errors
    /// [`Error::OutOfMemory`] if the output cannot be allocated.
    ///
    /// # Panics
    /// If `radii.len() != queries.len()` or `I` cannot hold the tree's indices (the
    /// Python layer checks both).
    pub fn within_with<I: NeighbourIndex>(
        &self,
        queries: &[[f64; D]],
        radii: &[f64],
        metric: &Metric<D>,
        eps: f64,
    ) -> Result<(Vec<usize>, Vec<I>)> {
        let w = Self::wrapped(queries, metric);
        let (q, far) = self.frame_queries(&w);
        let mut r: Vec<f64> = radii.par_iter().map(|&x| self.frame_bound(x)).collect();
        for &qi in &far {
            r[qi] = f64::NAN; // no tree candidates; the scan fills the row
        }
        let (indptr, indices) =
            self.within_with_in_frame::<I>(&q, &r, &self.frame_metric(metric, &q, None), eps)?;
        drop(q);
        if far.is_empty() {
            return Ok((indptr, indices));
        }
        let rows: Vec<(usize, Vec<usize>)> = far
            .iter()
            .map(|&qi| {
                let row = if radii[qi] >= 0.0 {
                    self.within_scan_by(&w[qi], radii[qi], |a, b| metric_distance(metric, a, b))
                } else {
                    Vec::new()
                };
                (qi, row)
            })
            .collect();
        splice_rows(&indptr, &indices, &rows)
    }

    /// The number of points [`KdTree::within_with`] would list for each query, without
    /// listing them (whole nodes are counted at once).
    ///
    /// # Panics
    /// If `radii.len() != queries.len()`.
    #[must_use]
    pub fn count_within_with(
        &self,
        queries: &[[f64; D]],
        radii: &[f64],
        metric: &Metric<D>,
        eps: f64,
    ) -> Vec<usize> {
        let w = Self::wrapped(queries, metric);
        let (q, far) = self.frame_queries(&w);
        let mut r: Vec<f64> = radii.par_iter().map(|&x| self.frame_bound(x)).collect();
        for &qi in &far {
            r[qi] = f64::NAN;
        }
        let fm = self.frame_metric(metric, &q, None);
        let mut c = self.count_within_in_frame(&q, &r, &fm, eps);
        for &qi in &far {
            c[qi] = if radii[qi] >= 0.0 {
                self.within_scan_by(&w[qi], radii[qi], |a, b| metric_distance(metric, a, b))
                    .len()
            } else {
                0
            };
        }
        c
    }

    /// Every unordered pair `[i, j]` (`i < j`, original indices) of the tree's points
    /// within distance `r` under `metric` (approximation `eps`, `pairs` module doc),
    /// sorted.
    #[must_use]
    pub fn pairs_within(&self, r: f64, metric: &Metric<D>, eps: f64) -> Vec<[usize; 2]> {
        self.pairs_within_in_frame(
            self.frame_bound(r),
            &self.frame_metric(metric, &[], None),
            eps,
        )
    }

    /// Every `(i, j, d)` with `i` a point of `self`, `j` one of `other` and
    /// `d = dist(i, j) <= r` under `metric`, sorted by `(i, j)`.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] if the two trees store their points in different frames
    /// (point sets more than `2^450` apart in scale).
    pub fn sparse_distances(
        &self,
        other: &KdTree<D>,
        r: f64,
        metric: &Metric<D>,
    ) -> Result<Vec<(usize, usize, f64)>> {
        self.same_frame(other)?;
        let fm = self.frame_metric(metric, &[], Some(other));
        let mut out = self.sparse_distances_in_frame(other, self.frame_bound(r), &fm);
        if !self.frame.is_identity() {
            for e in &mut out {
                e.2 = self.frame.length(e.2);
            }
        }
        Ok(out)
    }

    /// Weighted pair counts between `self` and `other` (`pairs` module doc): for sorted
    /// distinct `radii`, `hist[u]` is the sum of `w_x w_y` over ordered pairs `(x ∈ self,
    /// y ∈ other)` whose distance lies in `(r_{u−1}, r_u]` (`r_{−1} = −∞`). Parallel and
    /// deterministic.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] if the two trees store their points in different frames.
    ///
    /// # Panics
    /// If a weight table does not belong to its tree.
    pub fn count_pairs(
        &self,
        other: &KdTree<D>,
        radii: &[f64],
        metric: &Metric<D>,
        w_self: &NodeWeights,
        w_other: &NodeWeights,
    ) -> Result<Vec<f64>> {
        self.same_frame(other)?;
        let r: Vec<f64> = radii.iter().map(|&x| self.frame_bound(x)).collect();
        let fm = self.frame_metric(metric, &[], Some(other));
        Ok(self.count_pairs_in_frame(other, &r, &fm, w_self, w_other))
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
