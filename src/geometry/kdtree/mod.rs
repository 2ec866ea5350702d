//! kd-tree neighbour search in `D` dimensions (1, 2 and 3 are tested) and the local
//! spacing `h_a` used by every meshfree method (docs/definitions.md §2).
//!
//! # Structure
//!
//! A balanced kd-tree over `n` points with `L` levels of internal nodes, `L` the smallest
//! integer with `ceil(n / 2^L) <= leafsize`. Every internal node splits its index range
//! `[lo, hi)` at `mid = lo + (hi - lo) / 2` (a median split by `select_nth_unstable`), so
//! the leaves hold `floor` or `ceil` of `n / 2^L` points and the tree is *implicit*: ranges
//! are recomputed during the descent and only `(split value, split dimension)` is stored
//! per internal node, in pre-order (left child at `p + 1`, right child at
//! `p + 2^(L - level - 1)`). The split dimension is the longest side of the node's cell,
//! the cell being the root bounding box cut by the ancestors' splits.
//!
//! The points are stored **permuted into leaf order** (`pts`, with the original index of
//! each in `idx`), so a leaf is one contiguous bucket. Leaf order is the kd-tree's
//! space-filling order: consecutive buckets are spatial neighbours at every scale, which is
//! what a Morton or Hilbert sort would give. Batch queries are processed in the same order:
//! each query is first dropped to its leaf and the queries are counting-sorted by leaf
//! (`O(m + 2^L)`), so consecutive queries touch the same nodes and buckets while the
//! results are written back to the query's own row (for the tree's own points, the common
//! case, the leaf order is used directly). Each run of queries in one leaf then shares a
//! single list of candidate leaves, found once from tight per-node bounding boxes, instead
//! of descending the tree per query (`groups.rs`).
//!
//! # Queries and their exactness
//!
//! For a query `q` and point `p`, `d²(q, p) = Σ_i (q_i − p_i)²` summed in dimension order,
//! and the reported distance is `sqrt(d²)` (true, not squared, distances). The search keeps
//! for every visited cell the per-dimension offsets `o_i` from `q` to the cell (Arya &
//! Mount's incremental distance) and prunes a cell when `Σ o_i² > ` the current bound.
//! Because IEEE rounding is monotone, `|fl(q_i − s)| <= |fl(q_i − p_i)|` for every point on
//! the far side of a split `s`, hence the floating-point lower bound never exceeds the
//! floating-point `d²` of any point inside: pruning loses nothing and the results are
//! *identical* to a brute-force scan, including the tie rule.
//!
//! * `nearest_n`: the `min(k, n)` nearest points, ordered by `(d², index)` (ties by index);
//!   a bounded, insertion-sorted array of length `k`.
//! * `within`: every point with `sqrt(d²) <= r`, sorted by index.
//! * batch versions run the queries in parallel (rayon) with one scratch buffer per chunk.
//!
//! # Scale
//!
//! The points are stored in an exact power-of-two frame (`scan`), the identity for every
//! input whose nonzero coordinates lie in about `[3e-136, 3e135]`; queries, radii and
//! bounds are mapped into it and distances back, so the results above hold at any scale
//! (a cloud at 1e-300 or at 1e300 alike). Queries outside the frame's band are answered by
//! a linear scan with overflow-free distances; an input whose own coordinates span more
//! than `2^900` is rejected ([`KdTree::build`]).
//!
//! # Local spacing
//!
//! `local_h(points, k)[a]` is the distance from `a` to its `k`-th nearest *other* point.
//! The `k + 1` nearest points of `a` (itself included) have distances
//! `{0} ∪ {k nearest others}`, so `h_a` is the last of them, with duplicates handled
//! exactly (a duplicate of `a` counts as another point at distance 0).

mod batch;
mod build;
mod groups;
mod metric;
mod pairs;
mod periodic;
mod query;
mod scan;
mod search;

use std::borrow::Cow;

use crate::geometry::frame::Frame;
use crate::{Error, Result};
pub use batch::{NeighbourIndex, DEFAULT_LEAFSIZE};
pub use metric::{Metric, Minkowski};
pub use pairs::NodeWeights;
use rayon::prelude::*;

/// One neighbour of a query point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Neighbour {
    /// Index of the point in the array the tree was built from.
    pub index: usize,
    /// True Euclidean distance from the query.
    pub distance: f64,
}

/// An internal node: split value and split dimension.
#[derive(Debug, Clone, Copy)]
struct Node {
    split: f64,
    dim: usize,
}

/// A kd-tree over points in `D` dimensions. It owns a copy of the points.
///
/// ```
/// use _core::geometry::kdtree::KdTree;
/// let pts = [[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]];
/// let tree = KdTree::build(&pts, 16).unwrap();
/// let mut nb = Vec::new();
/// tree.nearest_n(&[0.9, 0.1], 2, &mut nb);
/// assert_eq!(nb[0].index, 1);
/// assert_eq!(nb[1].index, 0);
/// let mut ids = Vec::new();
/// tree.within(&[0.0, 0.0], 2.0, &mut ids);
/// assert_eq!(ids, vec![0, 1, 2]);
/// ```
#[derive(Debug, Clone)]
pub struct KdTree<const D: usize> {
    /// Points in leaf order.
    pts: Vec<[f64; D]>,
    /// `idx[j]`: original index of `pts[j]`.
    idx: Vec<usize>,
    /// Internal nodes in pre-order, `2^levels - 1` of them.
    nodes: Vec<Node>,
    /// Number of levels of internal nodes.
    levels: u32,
    /// Bounding box of all points.
    lo: [f64; D],
    hi: [f64; D],
    /// Tight bounding boxes `[lo, hi]` of the points of every node, leaves included, in
    /// level order (children of `b` at `2b + 1`, `2b + 2`; leaf `l` at `2^levels - 1 + l`).
    /// An empty leaf has the empty box `[+inf, -inf]`.
    boxes: Vec<[[f64; D]; 2]>,
    /// Leaf `l` holds the leaf-order positions `leaf_start[l]..leaf_start[l + 1]`.
    leaf_start: Vec<usize>,
    /// `pts` (and every box and split) are the input points times `2^frame.exp`.
    frame: Frame,
}

impl<const D: usize> KdTree<D> {
    /// Number of points.
    #[must_use]
    pub fn len(&self) -> usize {
        self.pts.len()
    }

    /// Always `false`: a tree holds at least one point.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.pts.is_empty()
    }

    /// The same tree with its points relabelled in leaf order (new label `j` is the `j`-th
    /// point in the leaves, a spatially coherent order in any dimension), and the old
    /// label of each new one. Queries by the tree's own points then run in memory order.
    #[must_use]
    pub fn into_leaf_labels(mut self) -> (Self, Vec<usize>) {
        let n = self.len();
        let order = std::mem::replace(&mut self.idx, (0..n).collect());
        (self, order)
    }

    /// The original index of each point in leaf order: the `j`-th point in the leaves is
    /// point `leaf_order()[j]` of the array the tree was built from (a spatially coherent
    /// visiting order).
    #[must_use]
    pub fn leaf_order(&self) -> &[usize] {
        &self.idx
    }

    /// The points in leaf order (their labels after [`KdTree::into_leaf_labels`]),
    /// borrowed unless the tree stores them rescaled.
    #[must_use]
    pub fn leaf_points(&self) -> Cow<'_, [[f64; D]]> {
        if self.frame.is_identity() {
            Cow::Borrowed(&self.pts)
        } else {
            Cow::Owned(self.pts.iter().map(|p| self.frame.vector(*p)).collect())
        }
    }

    /// An upper bound on every point's distance to its `k`-th nearest other point (its
    /// [`local_h`]), without a search: the largest diagonal of a leaf's bounding box over
    /// the leaves, each holding at least `k + 1` points (every one of them has `k` others
    /// inside its box), or the diagonal of all the points if a leaf holds fewer. The
    /// diagonal is computed as the distances are (squared differences summed in axis
    /// order, square root, the exact power-of-two frame), and rounding is monotone, so it
    /// bounds the computed distances too. `None` if there are not `k + 1` points.
    #[must_use]
    pub fn kth_distance_bound(&self, k: usize) -> Option<f64> {
        if k == 0 || self.len() < k + 1 {
            return None;
        }
        let diagonal = |b: &[[f64; D]; 2]| query::dist2(&b[1], &b[0]).sqrt();
        let first_leaf = (1usize << self.levels) - 1;
        let small = self.leaf_start.windows(2).any(|w| w[1] - w[0] < k + 1);
        let d = if small {
            diagonal(&[self.lo, self.hi])
        } else {
            self.boxes[first_leaf..]
                .iter()
                .map(diagonal)
                .fold(0.0, f64::max)
        };
        Some(self.frame.length(d))
    }

    /// The points in their original order (a copy).
    #[must_use]
    pub fn points(&self) -> Vec<[f64; D]> {
        let mut out = vec![[0.0; D]; self.len()];
        for (p, &i) in self.pts.iter().zip(&self.idx) {
            out[i] = self.frame.vector(*p);
        }
        out
    }
}

/// Distance from each point to its `k`-th nearest **other** point (docs/definitions.md §2; the document
/// uses `k = 6` in 2D, and `k = 2` is the 1D default of the Python API).
///
/// Duplicates count as other points at distance 0. Runs in parallel over the points.
///
/// # Errors
/// [`Error::InvalidInput`] if `k == 0`, [`Error::TooFewPoints`] if `points.len() < k + 1`,
/// [`Error::NonFinite`] for a NaN or infinite coordinate.
pub fn local_h<const D: usize>(points: &[[f64; D]], k: usize) -> Result<Vec<f64>> {
    check_local_h_args(points.len(), k)?;
    KdTree::build(points, DEFAULT_LEAFSIZE)?.local_h(k)
}

pub(crate) fn check_local_h_args(n: usize, k: usize) -> Result<()> {
    if k == 0 {
        return Err(Error::InvalidInput("local_h: k must be at least 1".into()));
    }
    if n < k + 1 {
        return Err(Error::TooFewPoints {
            what: "local_h (k-th nearest other point)",
            n,
            need: k + 1,
        });
    }
    Ok(())
}

impl<const D: usize> KdTree<D> {
    /// [`local_h`] of the tree's own points, in their original order.
    ///
    /// # Errors
    /// As [`local_h`].
    pub fn local_h(&self, k: usize) -> Result<Vec<f64>> {
        let n = self.len();
        check_local_h_args(n, k)?;
        // Query every point from its own bucket, in leaf order (perfect locality), one
        // run of queries per leaf.
        let mut h_leaf = vec![0.0; n];
        h_leaf
            .par_chunks_mut(batch::CHUNK)
            .enumerate()
            .for_each(|(c, out)| {
                let mut heap = query::Heap::new(k + 1, n);
                let mut scratch = groups::Scratch::default();
                let j0 = c * batch::CHUNK;
                let j1 = j0 + out.len();
                // first leaf holding position j0
                let mut l = self.leaf_start.partition_point(|&s| s <= j0) - 1;
                let mut j = j0;
                while j < j1 {
                    let end = self.leaf_start[l + 1].min(j1);
                    self.knn_run(
                        &self.pts,
                        j..end,
                        l,
                        f64::INFINITY,
                        &mut heap,
                        &mut scratch,
                        |t, heap| {
                            out[j - j0 + t] = self.frame.length(heap.items[k].distance.sqrt());
                        },
                    );
                    j = end;
                    l += 1;
                }
            });
        let mut h = vec![0.0; n];
        for (j, &i) in self.idx.iter().enumerate() {
            h[i] = h_leaf[j];
        }
        Ok(h)
    }
}

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_metric;
