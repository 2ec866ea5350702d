//! Two-tree searches: all pairs within `r` of one tree (`query_pairs`), the sparse
//! distance matrix between two trees, and the (weighted) pair counts of
//! `count_neighbors`.
//!
//! # Dual-tree traversal
//!
//! Pairs of nodes `(A, B)` are visited with the reduced bounds `lo <= red(x, y) <= hi`
//! over `x ∈ A`, `y ∈ B` of their tight boxes (`metric.rs`). Each search decides per
//! pair: *skip* (no pair can qualify), *all* (every pair qualifies, or for the counts
//! every pair falls in the same radius bin), or *open* (split the node of lower level,
//! and test point pairs exactly once both are leaves). For one tree the pair `(A, B)` is
//! visited only with `A <= B` in level order, and within one node only positions
//! `i < j`, so each unordered pair is seen once.
//!
//! Parallelism and determinism: the traversal is first expanded breadth-first (skipping
//! pruned pairs) to a frontier of about [`TASKS`] node pairs, a number that does not
//! depend on the thread count; the frontier pairs run in parallel, each into its own
//! result, and the results are combined in frontier order. Counts and weighted sums are
//! therefore the same on any number of threads.
//!
//! # Radius conventions
//!
//! * pairs: `eps` as in `search.rs` (skip above `r/(1 + eps)`, take whole below
//!   `r(1 + eps)`, keep point pairs at distance `<= r(1 + eps)`);
//! * sparse distances: exact, pairs at distance `<= r` with their distance;
//! * counts: for sorted radii `r_0 < … < r_{m−1}` the bin of a pair is the first `u` with
//!   `d <= r_u`; `hist[u]` sums `w_x w_y` over the pairs of bin `u`; the cumulative
//!   count at `r_u` is `Σ_{v <= u} hist[v]`. A node pair is taken whole when the bins of
//!   `to_dist(lo)(1 − SLACK)` and `to_dist(hi)(1 + SLACK)` agree, adding the product of
//!   the two nodes' weight sums.

use rayon::prelude::*;

use super::metric::{Metric, SLACK};
use super::search::Ball;
use super::KdTree;

/// Approximate number of node pairs run in parallel.
const TASKS: usize = 1024;

/// A node of one tree: level-order index, level, leaf-order range.
#[derive(Debug, Clone, Copy)]
pub(crate) struct NodeRef {
    b: usize,
    level: u32,
    lo: usize,
    hi: usize,
}

/// What to do with a node pair.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Decide {
    Skip,
    /// Every point pair qualifies, with this tag (the radius bin of the counts).
    All(usize),
    Open,
}

/// A dual-tree search.
trait Visitor: Send {
    /// Decide from the reduced bounds of a node pair.
    fn decide(&self, lo: f64, hi: f64) -> Decide;
    /// Every pair of `a × b` (`same`: `a` is `b`, so only `i < j`).
    fn all(&mut self, a: NodeRef, b: NodeRef, same: bool, tag: usize);
    /// Test every pair of two leaves.
    fn leaves(&mut self, a: NodeRef, b: NodeRef, same: bool);
}

struct Join<'a, const D: usize> {
    t1: &'a KdTree<D>,
    t2: &'a KdTree<D>,
    metric: &'a Metric<D>,
    /// `t1` and `t2` are one tree and pairs are unordered.
    same: bool,
}

impl<const D: usize> KdTree<D> {
    fn root(&self) -> NodeRef {
        NodeRef {
            b: 0,
            level: 0,
            lo: 0,
            hi: self.len(),
        }
    }

    fn children(&self, a: NodeRef) -> [NodeRef; 2] {
        let mid = a.lo + (a.hi - a.lo) / 2;
        [
            NodeRef {
                b: 2 * a.b + 1,
                level: a.level + 1,
                lo: a.lo,
                hi: mid,
            },
            NodeRef {
                b: 2 * a.b + 2,
                level: a.level + 1,
                lo: mid,
                hi: a.hi,
            },
        ]
    }
}

impl<const D: usize> Join<'_, D> {
    fn bounds(&self, a: NodeRef, b: NodeRef) -> (f64, f64) {
        self.metric
            .box_bounds(&self.t1.boxes[a.b], &self.t2.boxes[b.b])
    }

    /// The node pairs below `(a, b)` (or `(a, b)` itself at the leaves).
    fn split(&self, a: NodeRef, b: NodeRef, out: &mut Vec<(NodeRef, NodeRef)>) {
        let a_leaf = a.level == self.t1.levels;
        let b_leaf = b.level == self.t2.levels;
        if self.same {
            let [a1, a2] = self.t1.children(a);
            if a.b == b.b {
                out.extend([(a1, a1), (a1, a2), (a2, a2)]);
            } else {
                let [b1, b2] = self.t2.children(b);
                out.extend([(a1, b1), (a1, b2), (a2, b1), (a2, b2)]);
            }
        } else if !a_leaf && (b_leaf || a.level <= b.level) {
            let [a1, a2] = self.t1.children(a);
            out.extend([(a1, b), (a2, b)]);
        } else {
            let [b1, b2] = self.t2.children(b);
            out.extend([(a, b1), (a, b2)]);
        }
    }

    fn is_leaf_pair(&self, a: NodeRef, b: NodeRef) -> bool {
        a.level == self.t1.levels && b.level == self.t2.levels
    }

    fn visit<V: Visitor>(&self, a: NodeRef, b: NodeRef, v: &mut V) {
        if a.lo == a.hi || b.lo == b.hi {
            return;
        }
        let (lo, hi) = self.bounds(a, b);
        match v.decide(lo, hi) {
            Decide::Skip => return,
            Decide::All(tag) => {
                v.all(a, b, self.same && a.b == b.b, tag);
                return;
            }
            Decide::Open => {}
        }
        if self.is_leaf_pair(a, b) {
            v.leaves(a, b, self.same && a.b == b.b);
            return;
        }
        let mut next = Vec::with_capacity(4);
        self.split(a, b, &mut next);
        for (x, y) in next {
            self.visit(x, y, v);
        }
    }

    /// Run `make()` visitors over a frontier of node pairs in parallel; the visitors
    /// come back in frontier order.
    fn run<V: Visitor>(&self, make: impl Fn() -> V + Sync) -> Vec<V> {
        let probe = make();
        let mut frontier = vec![(self.t1.root(), self.t2.root())];
        loop {
            if frontier.len() >= TASKS {
                break;
            }
            let mut next = Vec::with_capacity(frontier.len() * 4);
            let mut grew = false;
            for &(a, b) in &frontier {
                if a.lo == a.hi || b.lo == b.hi {
                    continue;
                }
                let (lo, hi) = self.bounds(a, b);
                let d = probe.decide(lo, hi);
                if d == Decide::Skip {
                    continue;
                }
                if matches!(d, Decide::All(_)) || self.is_leaf_pair(a, b) {
                    next.push((a, b));
                } else {
                    self.split(a, b, &mut next);
                    grew = true;
                }
            }
            frontier = next;
            if !grew {
                break;
            }
        }
        frontier
            .par_iter()
            .map(|&(a, b)| {
                let mut v = make();
                self.visit(a, b, &mut v);
                v
            })
            .collect()
    }
}

/// `query_pairs`: unordered pairs of original indices.
struct Pairs<'a, const D: usize> {
    t: &'a KdTree<D>,
    metric: &'a Metric<D>,
    ball: Ball,
    out: Vec<[usize; 2]>,
}

impl<const D: usize> Pairs<'_, D> {
    fn push(&mut self, i: usize, j: usize) {
        let (a, b) = (self.t.idx[i], self.t.idx[j]);
        self.out.push(if a < b { [a, b] } else { [b, a] });
    }
}

impl<const D: usize> Visitor for Pairs<'_, D> {
    fn decide(&self, lo: f64, hi: f64) -> Decide {
        if lo > self.ball.prune {
            Decide::Skip
        } else if hi < self.ball.bulk {
            Decide::All(0)
        } else {
            Decide::Open
        }
    }

    fn all(&mut self, a: NodeRef, b: NodeRef, same: bool, _tag: usize) {
        for i in a.lo..a.hi {
            let j0 = if same { i + 1 } else { b.lo };
            for j in j0..b.hi {
                self.push(i, j);
            }
        }
    }

    fn leaves(&mut self, a: NodeRef, b: NodeRef, same: bool) {
        let (t, m) = (self.t, self.metric);
        for i in a.lo..a.hi {
            let j0 = if same { i + 1 } else { b.lo };
            for j in j0..b.hi {
                if m.kind.to_dist(m.red(&t.pts[i], &t.pts[j])) <= self.ball.keep {
                    self.push(i, j);
                }
            }
        }
    }
}

/// `sparse_distance_matrix`: `(i, j, d)` with `d <= r`.
struct Sparse<'a, const D: usize> {
    t1: &'a KdTree<D>,
    t2: &'a KdTree<D>,
    metric: &'a Metric<D>,
    r: f64,
    prune: f64,
    out: Vec<(usize, usize, f64)>,
}

impl<const D: usize> Visitor for Sparse<'_, D> {
    fn decide(&self, lo: f64, _hi: f64) -> Decide {
        if lo > self.prune {
            Decide::Skip
        } else {
            Decide::Open
        }
    }

    fn all(&mut self, _a: NodeRef, _b: NodeRef, _same: bool, _tag: usize) {
        unreachable!("sparse distances never take a node pair whole")
    }

    fn leaves(&mut self, a: NodeRef, b: NodeRef, _same: bool) {
        let m = self.metric;
        for i in a.lo..a.hi {
            for j in b.lo..b.hi {
                let d = m.kind.to_dist(m.red(&self.t1.pts[i], &self.t2.pts[j]));
                if d <= self.r {
                    self.out.push((self.t1.idx[i], self.t2.idx[j], d));
                }
            }
        }
    }
}

/// Weights of one tree for the counts: per leaf-order position and per node.
#[derive(Debug, Clone)]
pub struct NodeWeights {
    /// Weight of the point at each leaf-order position.
    leaf: Vec<f64>,
    /// Sum of the weights of every node, level order.
    node: Vec<f64>,
}

/// `count_neighbors`: weighted histogram over the radius bins.
struct Count<'a, const D: usize> {
    t1: &'a KdTree<D>,
    t2: &'a KdTree<D>,
    metric: &'a Metric<D>,
    w1: &'a NodeWeights,
    w2: &'a NodeWeights,
    /// Sorted, distinct radii.
    radii: &'a [f64],
    hist: Vec<f64>,
}

impl<const D: usize> Count<'_, D> {
    #[inline]
    fn bin(&self, d: f64) -> usize {
        self.radii.partition_point(|&r| r < d)
    }
}

impl<const D: usize> Visitor for Count<'_, D> {
    fn decide(&self, lo: f64, hi: f64) -> Decide {
        let kind = self.metric.kind;
        let blo = self.bin(kind.to_dist(lo) * (1.0 - SLACK));
        if blo == self.radii.len() {
            return Decide::Skip;
        }
        if self.bin(kind.to_dist(hi) * (1.0 + SLACK)) == blo {
            Decide::All(blo)
        } else {
            Decide::Open
        }
    }

    fn all(&mut self, a: NodeRef, b: NodeRef, _same: bool, tag: usize) {
        self.hist[tag] += self.w1.node[a.b] * self.w2.node[b.b];
    }

    fn leaves(&mut self, a: NodeRef, b: NodeRef, _same: bool) {
        let m = self.metric;
        for i in a.lo..a.hi {
            let wi = self.w1.leaf[i];
            for j in b.lo..b.hi {
                let d = m.kind.to_dist(m.red(&self.t1.pts[i], &self.t2.pts[j]));
                let u = self.bin(d);
                if u < self.radii.len() {
                    self.hist[u] += wi * self.w2.leaf[j];
                }
            }
        }
    }
}

impl<const D: usize> KdTree<D> {
    /// Every unordered pair `[i, j]` (`i < j`, original indices) of the tree's points
    /// within distance `r` under `metric` (approximation `eps`, module doc), sorted.
    #[must_use]
    pub(crate) fn pairs_within_in_frame(
        &self,
        r: f64,
        metric: &Metric<D>,
        eps: f64,
    ) -> Vec<[usize; 2]> {
        if r.is_nan() || r < 0.0 {
            return Vec::new();
        }
        let ball = Ball::new(metric.kind, r, eps);
        let join = Join {
            t1: self,
            t2: self,
            metric,
            same: true,
        };
        let parts = join.run(|| Pairs {
            t: self,
            metric,
            ball,
            out: Vec::new(),
        });
        let mut out: Vec<[usize; 2]> = parts.into_iter().flat_map(|p| p.out).collect();
        out.par_sort_unstable();
        out
    }

    /// Every `(i, j, d)` with `i` a point of `self`, `j` one of `other` and
    /// `d = dist(i, j) <= r` under `metric`, sorted by `(i, j)`.
    #[must_use]
    pub(crate) fn sparse_distances_in_frame(
        &self,
        other: &KdTree<D>,
        r: f64,
        metric: &Metric<D>,
    ) -> Vec<(usize, usize, f64)> {
        if r.is_nan() || r < 0.0 {
            return Vec::new();
        }
        let join = Join {
            t1: self,
            t2: other,
            metric,
            same: false,
        };
        let prune = metric.kind.to_red(r) * (1.0 + SLACK);
        let parts = join.run(|| Sparse {
            t1: self,
            t2: other,
            metric,
            r,
            prune,
            out: Vec::new(),
        });
        let mut out: Vec<(usize, usize, f64)> = parts.into_iter().flat_map(|p| p.out).collect();
        out.par_sort_unstable_by(|a, b| (a.0, a.1).cmp(&(b.0, b.1)));
        out
    }

    /// Per-position and per-node weight sums for [`KdTree::count_pairs`], from one weight
    /// per point in the original order (`None`: every weight 1).
    ///
    /// # Panics
    /// If `weights` has a length other than the number of points.
    #[must_use]
    pub fn node_weights(&self, weights: Option<&[f64]>) -> NodeWeights {
        let leaf: Vec<f64> = match weights {
            Some(w) => {
                assert_eq!(w.len(), self.len(), "node_weights: one weight per point");
                self.idx.iter().map(|&i| w[i]).collect()
            }
            None => vec![1.0; self.len()],
        };
        let nleaf = 1usize << self.levels;
        let mut node = vec![0.0; 2 * nleaf - 1];
        for l in 0..nleaf {
            node[nleaf - 1 + l] = leaf[self.leaf_start[l]..self.leaf_start[l + 1]]
                .iter()
                .sum();
        }
        for b in (0..nleaf - 1).rev() {
            node[b] = node[2 * b + 1] + node[2 * b + 2];
        }
        NodeWeights { leaf, node }
    }

    /// The node weight sums of [`KdTree::node_weights`] in pre-order (root, left
    /// subtree, right subtree), the order scipy's `_build_weights` reports.
    #[must_use]
    pub fn node_weights_preorder(&self, w: &NodeWeights) -> Vec<f64> {
        let mut out = Vec::with_capacity(w.node.len());
        let mut stack = vec![(0usize, 0u32)];
        while let Some((b, level)) = stack.pop() {
            out.push(w.node[b]);
            if level < self.levels {
                stack.push((2 * b + 2, level + 1));
                stack.push((2 * b + 1, level + 1));
            }
        }
        out
    }

    /// Weighted pair counts between `self` and `other` (module doc): for sorted distinct
    /// `radii`, `hist[u]` is the sum of `w_x w_y` over ordered pairs `(x ∈ self,
    /// y ∈ other)` whose distance lies in `(r_{u−1}, r_u]` (`r_{−1} = −∞`). Parallel and
    /// deterministic.
    ///
    /// # Panics
    /// If a weight table does not belong to its tree.
    #[must_use]
    pub(crate) fn count_pairs_in_frame(
        &self,
        other: &KdTree<D>,
        radii: &[f64],
        metric: &Metric<D>,
        w_self: &NodeWeights,
        w_other: &NodeWeights,
    ) -> Vec<f64> {
        assert_eq!(
            w_self.leaf.len(),
            self.len(),
            "count_pairs: weights of self"
        );
        assert_eq!(
            w_other.leaf.len(),
            other.len(),
            "count_pairs: weights of other"
        );
        let mut hist = vec![0.0; radii.len()];
        if radii.is_empty() {
            return hist;
        }
        let join = Join {
            t1: self,
            t2: other,
            metric,
            same: false,
        };
        let parts = join.run(|| Count {
            t1: self,
            t2: other,
            metric,
            w1: w_self,
            w2: w_other,
            radii,
            hist: vec![0.0; radii.len()],
        });
        for p in parts {
            for (h, x) in hist.iter_mut().zip(&p.hist) {
                *h += x;
            }
        }
        hist
    }
}
