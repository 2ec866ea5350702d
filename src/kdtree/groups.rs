//! Runs of queries that fall in the same leaf share one candidate-leaf list.
//!
//! For a run of queries with bounding box `Q` and a squared search bound `R²` valid for
//! all of them, the candidate leaves are the leaves whose tight box `B` has
//! `gap²(Q, B) <= R²`, found by one descent over the node boxes. Every query then scans
//! only candidate leaves, skipping those with `gap²(q, B) > ` its own bound, with no
//! per-query traversal. The gaps are lower bounds of the floating-point `d²` of every
//! point in `B` (IEEE subtraction and rounding are monotone, see the module doc), so the
//! results are identical to the single-query search.
//!
//! * kNN: `R²` is the largest over the run of `far²(q, A)`, the squared distance from `q`
//!   to the farthest corner of the box `A` of the smallest subtree above the run's leaf
//!   holding at least `k` points (an upper bound of every `k`-th nearest `d²`), capped by
//!   the distance bound. Each query ranks its candidate leaves by `gap²(q, B)` and scans
//!   them nearest first until the gap exceeds its current `k`-th `d²`.
//! * radius: `R²` is the largest `r²(1 + ε)` of the run.
//!
//! A run falls back to the single-query descent when a query is not finite or its
//! candidate list would exceed [`MAX_CAND`] leaves (large radii, far-away queries).

use super::query::{Heap, Radius};
use super::KdTree;

/// Longest candidate-leaf list of a run.
const MAX_CAND: usize = 256;

/// Per-chunk scratch of the run searches.
#[derive(Debug, Default)]
pub(crate) struct Scratch {
    /// Candidate leaves of the current run.
    cand: Vec<u32>,
    /// `(gap², leaf)` of the candidates of one query, ascending.
    ranked: Vec<(f64, u32)>,
}

/// `Σ g_d²`, `g_d` the gap between the intervals `[qlo_d, qhi_d]` and `[blo_d, bhi_d]`.
#[inline]
fn box_gap2<const D: usize>(qlo: &[f64; D], qhi: &[f64; D], bx: &[[f64; D]; 2]) -> f64 {
    let mut s = 0.0;
    for d in 0..D {
        // branch-free max(a, c, 0); a and c are never NaN (finite queries, boxes of
        // finite points or the empty box [+inf, -inf])
        let a = bx[0][d] - qhi[d];
        let c = qlo[d] - bx[1][d];
        let g = a.max(c).max(0.0);
        s += g * g;
    }
    s
}

/// Squared distance from `q` to the farthest corner of `bx`.
#[inline]
fn far2<const D: usize>(q: &[f64; D], bx: &[[f64; D]; 2]) -> f64 {
    let mut s = 0.0;
    for d in 0..D {
        let g = (q[d] - bx[0][d]).abs().max((q[d] - bx[1][d]).abs());
        s += g * g;
    }
    s
}

#[inline]
fn all_finite<const D: usize>(q: &[f64; D]) -> bool {
    q.iter().all(|x| x.is_finite())
}

impl<const D: usize> KdTree<D> {
    #[inline]
    fn first_leaf_box(&self) -> usize {
        (1usize << self.levels) - 1
    }

    #[inline]
    fn leaf_box(&self, l: u32) -> &[[f64; D]; 2] {
        &self.boxes[self.first_leaf_box() + l as usize]
    }

    /// Candidate leaves within `r2` of the box `[qlo, qhi]`, in leaf order, into `cand`;
    /// `false` if there are more than [`MAX_CAND`].
    fn gather(&self, qlo: &[f64; D], qhi: &[f64; D], r2: f64, cand: &mut Vec<u32>) -> bool {
        cand.clear();
        self.gather_rec(0, qlo, qhi, r2, cand)
    }

    fn gather_rec(
        &self,
        b: usize,
        qlo: &[f64; D],
        qhi: &[f64; D],
        r2: f64,
        cand: &mut Vec<u32>,
    ) -> bool {
        // `r2` is never NaN (finite queries and boxes, validated radii and bounds)
        if box_gap2(qlo, qhi, &self.boxes[b]) > r2 {
            return true;
        }
        let first = self.first_leaf_box();
        if b >= first {
            if cand.len() >= MAX_CAND {
                return false;
            }
            cand.push(u32::try_from(b - first).unwrap_or(u32::MAX));
            return true;
        }
        self.gather_rec(2 * b + 1, qlo, qhi, r2, cand)
            && self.gather_rec(2 * b + 2, qlo, qhi, r2, cand)
    }

    /// The `heap.items.len()` nearest points of every query `queries[qs[t]]`, all of
    /// which lie in leaf `leaf` (as given by `leaf_of`); `emit(t, heap)` is called for each
    /// `t` in order with the filled heap (`d²` in `distance`).
    pub(crate) fn knn_run(
        &self,
        queries: &[[f64; D]],
        qs: impl ExactSizeIterator<Item = usize> + Clone,
        leaf: usize,
        bound2: f64,
        heap: &mut Heap,
        s: &mut Scratch,
        mut emit: impl FnMut(usize, &Heap),
    ) {
        let k = heap.items.len();
        let levels = self.levels;
        // smallest subtree above `leaf` with at least k points (the root has n >= k)
        let mut a = 0;
        while a < levels {
            let first = (leaf >> a) << a;
            if self.leaf_start[first + (1usize << a)] - self.leaf_start[first] >= k {
                break;
            }
            a += 1;
        }
        let anc = &self.boxes[(1usize << (levels - a)) - 1 + (leaf >> a)];
        let mut r2 = 0.0f64;
        let mut qlo = [f64::INFINITY; D];
        let mut qhi = [f64::NEG_INFINITY; D];
        let mut ok = true;
        for qi in qs.clone() {
            let q = &queries[qi];
            if !all_finite(q) {
                ok = false;
                break;
            }
            r2 = r2.max(far2(q, anc));
            for d in 0..D {
                qlo[d] = qlo[d].min(q[d]);
                qhi[d] = qhi[d].max(q[d]);
            }
        }
        let r2 = r2.min(bound2);
        if !ok || !self.gather(&qlo, &qhi, r2, &mut s.cand) {
            for (t, qi) in qs.enumerate() {
                heap.reset(bound2);
                self.knn_into(&queries[qi], heap);
                emit(t, heap);
            }
            return;
        }
        for (t, qi) in qs.enumerate() {
            let q = &queries[qi];
            let ranked = &mut s.ranked;
            ranked.clear();
            for &l in &s.cand {
                let g = box_gap2(q, q, self.leaf_box(l));
                if g <= r2 {
                    // insertion into the ascending list
                    ranked.push((g, l));
                    let mut j = ranked.len() - 1;
                    while j > 0 && ranked[j - 1].0 > g {
                        ranked[j] = ranked[j - 1];
                        j -= 1;
                    }
                    ranked[j] = (g, l);
                }
            }
            heap.reset(bound2);
            for &(g, l) in ranked.iter() {
                if g > heap.worst() {
                    break;
                }
                let l = l as usize;
                let (lo, hi) = (self.leaf_start[l], self.leaf_start[l + 1]);
                for (p, &i) in self.pts[lo..hi].iter().zip(&self.idx[lo..hi]) {
                    heap.offer(super::query::dist2(q, p), i);
                }
            }
            emit(t, heap);
        }
    }

    /// Prepare the candidate leaves of a run of radius queries `queries[qs[t]]` with radii
    /// `radii[qs[t]]`; `false` if the run must use the single-query descent.
    pub(crate) fn within_run(
        &self,
        queries: &[[f64; D]],
        radii: &[f64],
        qs: &[usize],
        s: &mut Scratch,
    ) -> bool {
        let mut r2 = f64::NEG_INFINITY;
        let mut qlo = [f64::INFINITY; D];
        let mut qhi = [f64::NEG_INFINITY; D];
        for &qi in qs {
            let q = &queries[qi];
            if !all_finite(q) {
                return false;
            }
            if let Some(b) = Radius::new(radii[qi]) {
                r2 = r2.max(b.r2_out());
                for d in 0..D {
                    qlo[d] = qlo[d].min(q[d]);
                    qhi[d] = qhi[d].max(q[d]);
                }
            }
        }
        if r2 < 0.0 {
            s.cand.clear();
            return true;
        }
        self.gather(&qlo, &qhi, r2, &mut s.cand)
    }

    /// Call `leaf(lo, hi, bounds)` for every leaf of the run's candidates (prepared by a
    /// successful [`Self::within_run`] whose run holds `q`) that may hold points within
    /// `r` of `q`: the same points as [`Self::within_leaves`] would pass.
    #[inline]
    pub(crate) fn within_cand(
        &self,
        q: &[f64; D],
        r: f64,
        s: &Scratch,
        leaf: &mut impl FnMut(usize, usize, Radius),
    ) {
        let Some(b) = Radius::new(r) else {
            return;
        };
        for &l in &s.cand {
            if box_gap2(q, q, self.leaf_box(l)) <= b.r2_out() {
                let l = l as usize;
                leaf(self.leaf_start[l], self.leaf_start[l + 1], b);
            }
        }
    }
}
