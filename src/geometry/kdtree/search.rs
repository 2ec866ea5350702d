//! k-nearest and radius searches under any [`Metric`] (Minkowski `p`, periodic axes) with
//! scipy's approximate search `eps`.
//!
//! The descent visits the node boxes of the tree (tight boxes, level order) nearest
//! first and prunes with the reduced bounds of `metric.rs`.
//!
//! * kNN: a node is skipped when `(1 + eps)^p · lower bound > k-th best so far` (reduced;
//!   `(1 + eps)` for p = 1, ∞). Hence the `j`-th reported neighbour is at most `(1 + eps)`
//!   times farther than the true `j`-th nearest (Arya et al., J. ACM 45 (1998), §2);
//!   `eps = 0` gives the exact answer, ties by index, identical to a brute-force scan.
//! * radius `r`: with `r₋ = r/(1 + eps)` and `r₊ = r(1 + eps)` a node is skipped when
//!   its lower bound exceeds `r₋`, taken whole when its upper bound is below `r₊`, and
//!   a leaf point is kept when its distance is `<= r₊`. The result therefore holds every
//!   point within `r₋` and none beyond `r₊` (scipy's guarantee); `eps = 0` is exact.
//!
//! Queries are wrapped into the periods first. Batches run in parallel over chunks of
//! queries (rayon), one scratch heap per chunk; rows are sorted by index.

use rayon::prelude::*;

use super::batch::{try_filled, NeighbourIndex, CHUNK};
use super::metric::{Metric, Minkowski, SLACK};
use super::query::Heap;
use super::KdTree;
use crate::Result;

/// Radius thresholds of a search (see the module doc).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Ball {
    /// Skip a node whose reduced lower bound exceeds this.
    pub(crate) prune: f64,
    /// Take a node whole when its reduced upper bound is below this.
    pub(crate) bulk: f64,
    /// Keep a leaf point at distance `<= keep`.
    pub(crate) keep: f64,
}

impl Ball {
    /// Thresholds for radius `r >= 0` and `eps >= 0`.
    pub(crate) fn new(kind: Minkowski, r: f64, eps: f64) -> Self {
        let (lo, hi) = (r / (1.0 + eps), r * (1.0 + eps));
        Self {
            prune: kind.to_red(lo) * (1.0 + SLACK),
            bulk: kind.to_red(hi) * (1.0 - SLACK),
            keep: hi,
        }
    }
}

/// `(1 + eps)` in reduced units: the factor on a lower bound in the kNN pruning test.
fn eps_factor(kind: Minkowski, eps: f64) -> f64 {
    kind.ratio_to_red(1.0 + eps)
}

impl<const D: usize> KdTree<D> {
    /// Leaf-order positions `[lo, hi)` of node `b` (level order) at `level`.
    #[inline]
    pub(crate) fn node_range(&self, b: usize, level: u32) -> (usize, usize) {
        let first_at_level = (1usize << level) - 1;
        let span = 1usize << (self.levels - level);
        let first_leaf = (b - first_at_level) * span;
        (
            self.leaf_start[first_leaf],
            self.leaf_start[first_leaf + span],
        )
    }

    /// k nearest neighbours of every query under `metric` with approximation `eps`:
    /// row-major `(m * k)` distances and indices, nearest first, ties by index, keeping
    /// only distances `< max_distance`; missing ones are `(inf, n)`. Parallel over
    /// queries. With the Euclidean metric and `eps = 0` this equals
    /// [`KdTree::knn_batch_bounded`].
    #[must_use]
    pub(crate) fn knn_with_in_frame(
        &self,
        queries: &[[f64; D]],
        k: usize,
        max_distance: f64,
        metric: &Metric<D>,
        eps: f64,
    ) -> (Vec<f64>, Vec<usize>) {
        let m = queries.len();
        let n = self.len();
        if k == 0 || m == 0 {
            return (Vec::new(), Vec::new());
        }
        let mut dist = vec![f64::INFINITY; m * k];
        let mut ind = vec![n; m * k];
        if max_distance.is_nan() || max_distance <= 0.0 {
            return (dist, ind);
        }
        let bound = if max_distance.is_finite() {
            metric.kind.to_red(max_distance) * (1.0 + SLACK)
        } else {
            f64::INFINITY
        };
        let epsfac = eps_factor(metric.kind, eps);
        dist.par_chunks_mut(CHUNK * k)
            .zip(ind.par_chunks_mut(CHUNK * k))
            .zip(queries.par_chunks(CHUNK))
            .for_each(|((d, i), qs)| {
                let mut heap = Heap::new(k, n);
                for (t, q) in qs.iter().enumerate() {
                    let q = metric.wrap(q);
                    heap.reset(bound);
                    if self.lower(&q, 0, metric) * epsfac <= heap.worst() * (1.0 + SLACK) {
                        self.knn_node(0, 0, &q, metric, epsfac, &mut heap);
                    }
                    for (s, nb) in heap.items.iter().enumerate() {
                        let r = metric.kind.to_dist(nb.distance);
                        if nb.index < n && r < max_distance {
                            d[t * k + s] = r;
                            i[t * k + s] = nb.index;
                        }
                    }
                }
            });
        (dist, ind)
    }

    #[inline]
    fn lower(&self, q: &[f64; D], b: usize, metric: &Metric<D>) -> f64 {
        metric.point_box_min(q, &self.boxes[b])
    }

    fn knn_node(
        &self,
        b: usize,
        level: u32,
        q: &[f64; D],
        metric: &Metric<D>,
        epsfac: f64,
        heap: &mut Heap,
    ) {
        if level == self.levels {
            let (lo, hi) = self.node_range(b, level);
            for j in lo..hi {
                heap.offer(metric.red(q, &self.pts[j]), self.idx[j]);
            }
            return;
        }
        let (c1, c2) = (2 * b + 1, 2 * b + 2);
        let (g1, g2) = (self.lower(q, c1, metric), self.lower(q, c2, metric));
        let ((near, gn), (far, gf)) = if g1 <= g2 {
            ((c1, g1), (c2, g2))
        } else {
            ((c2, g2), (c1, g1))
        };
        if gn < f64::INFINITY && gn * epsfac <= heap.worst() * (1.0 + SLACK) {
            self.knn_node(near, level + 1, q, metric, epsfac, heap);
        }
        if gf < f64::INFINITY && gf * epsfac <= heap.worst() * (1.0 + SLACK) {
            self.knn_node(far, level + 1, q, metric, epsfac, heap);
        }
    }

    /// Call `emit(lo, hi)` for runs of leaf-order positions within the ball of `q`
    /// (already wrapped), see the module doc.
    pub(crate) fn ball_visit(
        &self,
        q: &[f64; D],
        ball: Ball,
        metric: &Metric<D>,
        emit: &mut impl FnMut(usize, usize),
    ) {
        self.ball_node(0, 0, q, ball, metric, emit);
    }

    fn ball_node(
        &self,
        b: usize,
        level: u32,
        q: &[f64; D],
        ball: Ball,
        metric: &Metric<D>,
        emit: &mut impl FnMut(usize, usize),
    ) {
        let (lo_b, hi_b) = metric.box_bounds(&[*q, *q], &self.boxes[b]);
        if lo_b > ball.prune {
            return;
        }
        if hi_b < ball.bulk {
            let (lo, hi) = self.node_range(b, level);
            emit(lo, hi);
            return;
        }
        if level == self.levels {
            let (lo, hi) = self.node_range(b, level);
            for j in lo..hi {
                if metric.kind.to_dist(metric.red(q, &self.pts[j])) <= ball.keep {
                    emit(j, j + 1);
                }
            }
            return;
        }
        self.ball_node(2 * b + 1, level + 1, q, ball, metric, emit);
        self.ball_node(2 * b + 2, level + 1, q, ball, metric, emit);
    }

    /// Radius neighbour lists under `metric` with approximation `eps`, CSR
    /// `(indptr, indices)`: row `a` holds the points within `radii[a]` of `queries[a]`
    /// (see the module doc for `eps > 0`), sorted by index. Parallel over queries.
    ///
    /// # Errors
    /// [`crate::Error::OutOfMemory`] if the output cannot be allocated.
    ///
    /// # Panics
    /// If `radii.len() != queries.len()` or `I` cannot hold the tree's indices (the
    /// Python layer checks both).
    pub(crate) fn within_with_in_frame<I: NeighbourIndex>(
        &self,
        queries: &[[f64; D]],
        radii: &[f64],
        metric: &Metric<D>,
        eps: f64,
    ) -> Result<(Vec<usize>, Vec<I>)> {
        assert_eq!(
            radii.len(),
            queries.len(),
            "within_with: one radius per query"
        );
        assert!(
            self.len() <= I::MAX_LEN,
            "within_with: index type too small"
        );
        let m = queries.len();
        let chunks: Vec<(Vec<usize>, Vec<I>)> = queries
            .par_chunks(CHUNK)
            .zip(radii.par_chunks(CHUNK))
            .map(|(qs, rs)| {
                let mut counts = Vec::with_capacity(qs.len());
                let mut flat: Vec<I> = Vec::new();
                for (q, &r) in qs.iter().zip(rs) {
                    let start = flat.len();
                    if r >= 0.0 {
                        let q = metric.wrap(q);
                        let ball = Ball::new(metric.kind, r, eps);
                        self.ball_visit(&q, ball, metric, &mut |lo, hi| {
                            flat.extend(self.idx[lo..hi].iter().map(|&i| I::from_index(i)));
                        });
                        flat[start..].sort_unstable();
                    }
                    counts.push(flat.len() - start);
                }
                (counts, flat)
            })
            .collect();
        let mut indptr = Vec::with_capacity(m + 1);
        indptr.push(0usize);
        for (counts, _) in &chunks {
            for &c in counts {
                indptr.push(indptr[indptr.len() - 1] + c);
            }
        }
        let mut indices = try_filled(indptr[m], I::default(), "radius neighbour lists")?;
        let mut rest: &mut [I] = &mut indices;
        let mut parts = Vec::with_capacity(chunks.len());
        for (_, flat) in &chunks {
            let (head, tail) = std::mem::take(&mut rest).split_at_mut(flat.len());
            parts.push((head, flat));
            rest = tail;
        }
        parts
            .into_par_iter()
            .for_each(|(dst, src)| dst.copy_from_slice(src));
        Ok((indptr, indices))
    }

    /// The number of points [`KdTree::within_with`] would list for each query, without
    /// listing them (whole nodes are counted at once).
    ///
    /// # Panics
    /// If `radii.len() != queries.len()`.
    #[must_use]
    pub(crate) fn count_within_in_frame(
        &self,
        queries: &[[f64; D]],
        radii: &[f64],
        metric: &Metric<D>,
        eps: f64,
    ) -> Vec<usize> {
        assert_eq!(
            radii.len(),
            queries.len(),
            "count_within_with: one radius per query"
        );
        queries
            .par_iter()
            .with_min_len(CHUNK)
            .zip(radii.par_iter())
            .map(|(q, &r)| {
                let mut c = 0;
                if r >= 0.0 {
                    let q = metric.wrap(q);
                    let ball = Ball::new(metric.kind, r, eps);
                    self.ball_visit(&q, ball, metric, &mut |lo, hi| c += hi - lo);
                }
                c
            })
            .collect()
    }
}
