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
//!   the distance bound. Each query scans its candidate leaves nearest first (by
//!   `gap²(q, B)`, a branch-free arg-min per leaf scanned) until the gap exceeds its
//!   current `k`-th `d²`.
//! * radius: `R²` is the largest `r²(1 + ε)` of the run. The candidate points are copied
//!   once per run into a structure-of-arrays buffer (leaf after leaf); every query keeps
//!   the candidate leaves with `gap²(q, B) <= r²(1 + ε)`, merged into contiguous buffer
//!   ranges, computes their `d²` in vectorisable loops, and counts and marks the accepted
//!   ones in a per-query bitmask over the buffer (the fill pass only expands the bits);
//!   the exact `sqrt(d²) <= r` test runs only for the rare `d²` inside the rounding band
//!   `r²(1 ± ε)`.
//!
//! Why the gap tests are exact: for `p` in `B` and `q` in `Q`, `p_d >= B.lo_d` and
//! `q_d <= Q.hi_d` give `fl(p_d − q_d) >= fl(B.lo_d − Q.hi_d)` (rounding is monotone), and
//! likewise on the other side, so `gap²(Q, B) <= fl(d²(q, p))` with the same summation
//! order as `dist2`; symmetrically `fl(d²(q, p)) <= far²(q, A)` for `p` in `A`.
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
    /// kNN runs: `gap²` from the current query to each candidate leaf (`inf` once
    /// scanned).
    gaps: Vec<f64>,
    /// Radius runs: coordinate `d` of candidate point `t` at `cs[d * len + t]`.
    cs: Vec<f64>,
    /// Radius runs: original index of candidate point `t` (`n <= u32::MAX` for runs).
    ci: Vec<u32>,
    /// Radius runs: `d²` from the current query to candidate point `t` (only inside
    /// `ranges`).
    d2: Vec<f64>,
    /// Radius runs: candidate leaf `c` holds the buffer positions `seg[c]..seg[c + 1]`.
    seg: Vec<usize>,
    /// Radius runs: merged buffer ranges of the candidate leaves near the current query.
    ranges: Vec<(usize, usize)>,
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

impl Scratch {
    /// Candidate leaves of the last run prepared by [`KdTree::within_run`], in buffer
    /// order.
    pub(crate) fn candidates(&self) -> &[u32] {
        &self.cand
    }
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
            let gaps = &mut s.gaps;
            gaps.clear();
            gaps.extend(s.cand.iter().map(|&l| box_gap2(q, q, self.leaf_box(l))));
            heap.reset(bound2);
            // nearest remaining leaf first (branch-free arg-min, a few rounds), until its
            // gap exceeds the current k-th d² or the run bound
            loop {
                let mut best = f64::INFINITY;
                let mut at = 0;
                for (c, &g) in gaps.iter().enumerate() {
                    let lt = g < best;
                    best = if lt { g } else { best };
                    at = if lt { c } else { at };
                }
                if best == f64::INFINITY || best > r2 || best > heap.worst() {
                    break;
                }
                gaps[at] = f64::INFINITY;
                let l = s.cand[at] as usize;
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
        if u32::try_from(self.len()).is_err() {
            return false; // candidate indices are stored as u32
        }
        let mut r2 = f64::NEG_INFINITY;
        let mut qlo = [f64::INFINITY; D];
        let mut qhi = [f64::NEG_INFINITY; D];
        for &qi in qs {
            let q = &queries[qi];
            if !all_finite(q) {
                return false;
            }
            if let Some(b) = Radius::new(radii[qi]) {
                r2 = r2.max(b.r2_out);
                for d in 0..D {
                    qlo[d] = qlo[d].min(q[d]);
                    qhi[d] = qhi[d].max(q[d]);
                }
            }
        }
        s.cand.clear();
        if r2 >= 0.0 && !self.gather(&qlo, &qhi, r2, &mut s.cand) {
            return false;
        }
        let len: usize = s
            .cand
            .iter()
            .map(|&l| self.leaf_start[l as usize + 1] - self.leaf_start[l as usize])
            .sum();
        s.ci.clear();
        s.cs.clear();
        s.cs.resize(D * len, 0.0);
        s.seg.clear();
        s.d2.clear();
        s.d2.resize(len, 0.0);
        for &l in &s.cand {
            let t0 = s.ci.len();
            s.seg.push(t0);
            let (lo, hi) = (self.leaf_start[l as usize], self.leaf_start[l as usize + 1]);
            for d in 0..D {
                let out = &mut s.cs[d * len + t0..d * len + t0 + (hi - lo)];
                for (o, p) in out.iter_mut().zip(&self.pts[lo..hi]) {
                    *o = p[d];
                }
            }
            // n <= u32::MAX was checked above
            s.ci.extend(
                self.idx[lo..hi]
                    .iter()
                    .map(|&i| u32::try_from(i).unwrap_or(u32::MAX)),
            );
        }
        s.seg.push(len);
        true
    }

    /// The merged buffer ranges of the candidate leaves with `gap²(q, B) <= r²(1 + ε)`
    /// into `s.ranges`, and the `d²` from `q` to their points into `s.d2`.
    #[inline]
    fn cand_d2(&self, q: &[f64; D], b: Radius, s: &mut Scratch) {
        let len = s.ci.len();
        s.ranges.clear();
        let nc = s.cand.len();
        let mut c = 0;
        while c < nc {
            if box_gap2(q, q, self.leaf_box(s.cand[c])) <= b.r2_out {
                let mut c1 = c + 1;
                while c1 < nc && box_gap2(q, q, self.leaf_box(s.cand[c1])) <= b.r2_out {
                    c1 += 1;
                }
                s.ranges.push((s.seg[c], s.seg[c1]));
                c = c1 + 1;
            } else {
                c += 1;
            }
        }
        // same sum, in the same order, as `dist2`
        for &(t0, t1) in &s.ranges {
            let d2 = &mut s.d2[t0..t1];
            d2.fill(0.0);
            for d in 0..D {
                let xs = &s.cs[d * len + t0..d * len + t1];
                for (a, &x) in d2.iter_mut().zip(xs) {
                    let u = q[d] - x;
                    *a += u * u;
                }
            }
        }
    }

    /// Number of candidate points of the run (prepared by a successful
    /// [`Self::within_run`] whose run holds `q`) with `sqrt(d²) <= r`; their buffer
    /// positions are appended to `bits` as a bitmask of `ceil(len / 64)` words (nothing
    /// for a negative or NaN `r`).
    pub(crate) fn mark_cand(
        &self,
        q: &[f64; D],
        r: f64,
        s: &mut Scratch,
        bits: &mut Vec<u64>,
    ) -> usize {
        let Some(b) = Radius::new(r) else {
            return 0;
        };
        self.cand_d2(q, b, s);
        let w0 = bits.len();
        bits.resize(w0 + s.ci.len().div_ceil(64), 0);
        let words = &mut bits[w0..];
        let (mut cin, mut cout) = (0usize, 0usize);
        for &(t0, t1) in &s.ranges {
            for (t, &a) in (t0..t1).zip(&s.d2[t0..t1]) {
                let out = a <= b.r2_out;
                cin += usize::from(a <= b.r2_in);
                cout += usize::from(out);
                words[t >> 6] |= u64::from(out) << (t & 63);
            }
        }
        if cin == cout {
            return cin;
        }
        // some d² fall inside the rounding band r²(1 ± ε): decide every one exactly
        words.fill(0);
        let mut c = 0;
        for &(t0, t1) in &s.ranges {
            for (t, &a) in (t0..t1).zip(&s.d2[t0..t1]) {
                if b.accept(a) {
                    words[t >> 6] |= 1 << (t & 63);
                    c += 1;
                }
            }
        }
        c
    }
}
