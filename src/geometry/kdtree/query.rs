//! Single-point queries: k nearest (`nearest_n`) and fixed radius (`within`).

use super::{KdTree, Neighbour};

/// Squared distance, summed in dimension order (the brute-force oracle uses the same sum).
#[inline]
pub(crate) fn dist2<const D: usize>(a: &[f64; D], b: &[f64; D]) -> f64 {
    let mut s = 0.0;
    for d in 0..D {
        let t = a[d] - b[d];
        s += t * t;
    }
    s
}

/// The radius test `sqrt(d²) <= r`, with a fast path away from the boundary.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Radius {
    pub(crate) r2_in: f64,
    pub(crate) r2_out: f64,
    r: f64,
}

impl Radius {
    /// The test for radius `r`; `None` for a negative or NaN `r` (no point qualifies).
    #[inline]
    pub(crate) fn new(r: f64) -> Option<Self> {
        if r.is_nan() || r < 0.0 {
            return None;
        }
        let r2 = r * r;
        Some(Self {
            r2_in: r2 * (1.0 - R2_SLACK),
            r2_out: r2 * (1.0 + R2_SLACK),
            r,
        })
    }

    #[inline]
    pub(crate) fn accept(self, d2: f64) -> bool {
        let mut acc = d2 <= self.r2_in;
        if !acc && d2 <= self.r2_out {
            acc = d2.sqrt() <= self.r;
        }
        acc
    }
}

/// Relative slack on `r²` that covers the rounding of `r * r`; candidates inside the
/// slack band are decided exactly by `sqrt(d²) <= r`.
const R2_SLACK: f64 = 1e-14;

/// The `k` best candidates so far, sorted by `(d², index)`; `distance` holds `d²` during
/// the search. Unfilled slots are sentinels `(bound², n)`.
#[derive(Debug)]
pub(crate) struct Heap {
    pub(crate) items: Vec<Neighbour>,
    sentinel: usize,
}

impl Heap {
    /// A heap for `k` neighbours in a tree of `n` points (`k` is capped at `n`).
    pub(crate) fn new(k: usize, n: usize) -> Self {
        let k = k.min(n).max(1);
        Self {
            items: vec![
                Neighbour {
                    index: n,
                    distance: f64::INFINITY
                };
                k
            ],
            sentinel: n,
        }
    }

    /// Empty the heap; only points with `d² < bound2` (or `=` with a smaller index than the
    /// sentinel, i.e. any index) will be accepted.
    #[inline]
    pub(crate) fn reset(&mut self, bound2: f64) {
        let s = Neighbour {
            index: self.sentinel,
            distance: bound2,
        };
        self.items.fill(s);
    }

    #[inline]
    pub(crate) fn worst(&self) -> f64 {
        self.items[self.items.len() - 1].distance
    }

    /// Offer a candidate; keep it if it beats the current k-th by `(d², index)`.
    #[inline]
    pub(crate) fn offer(&mut self, d2: f64, index: usize) {
        let last = self.items.len() - 1;
        let w = self.items[last];
        if d2 < w.distance || (d2 == w.distance && index < w.index) {
            let mut j = last;
            while j > 0 {
                let p = self.items[j - 1];
                if p.distance < d2 || (p.distance == d2 && p.index < index) {
                    break;
                }
                self.items[j] = p;
                j -= 1;
            }
            self.items[j] = Neighbour {
                index,
                distance: d2,
            };
        }
    }
}

impl<const D: usize> KdTree<D> {
    /// Offsets from `q` to the root bounding box and their squared sum.
    #[inline]
    fn root_offsets(&self, q: &[f64; D]) -> [f64; D] {
        let mut off = [0.0; D];
        for d in 0..D {
            if q[d] < self.lo[d] {
                off[d] = self.lo[d] - q[d];
            } else if q[d] > self.hi[d] {
                off[d] = q[d] - self.hi[d];
            }
        }
        off
    }

    /// Position of the right child of internal node `p` at `level`.
    #[inline]
    fn right_child(&self, p: usize, level: u32) -> usize {
        p + (1usize << (self.levels - level - 1))
    }

    /// Index of the leaf whose cell contains `q` (ties to the left), in `0..2^levels`.
    #[inline]
    pub(crate) fn leaf_of(&self, q: &[f64; D]) -> usize {
        // Branch-free descent: the direction is data-dependent and unpredictable.
        let mut p = 0;
        let mut leaf = 0;
        for level in 0..self.levels {
            let nd = self.nodes[p];
            let right = usize::from(q[nd.dim] > nd.split);
            leaf = 2 * leaf + right;
            p += 1 + right * ((1usize << (self.levels - level - 1)) - 1);
        }
        leaf
    }

    /// [`Self::leaf_of`] for a batch, descending `LANES` queries in lock-step so that their
    /// independent node loads overlap.
    pub(crate) fn leaves_of(&self, qs: &[[f64; D]], out: &mut [u32]) {
        const LANES: usize = 8;
        let mut qc = qs.chunks_exact(LANES);
        let mut oc = out.chunks_exact_mut(LANES);
        for (q, o) in (&mut qc).zip(&mut oc) {
            let mut p = [0usize; LANES];
            let mut leaf = [0usize; LANES];
            for level in 0..self.levels {
                let step = (1usize << (self.levels - level - 1)) - 1;
                for t in 0..LANES {
                    let nd = self.nodes[p[t]];
                    let right = usize::from(q[t][nd.dim] > nd.split);
                    leaf[t] = 2 * leaf[t] + right;
                    p[t] += 1 + right * step;
                }
            }
            for t in 0..LANES {
                o[t] = u32::try_from(leaf[t]).unwrap_or(u32::MAX);
            }
        }
        for (q, o) in qc.remainder().iter().zip(oc.into_remainder()) {
            *o = u32::try_from(self.leaf_of(q)).unwrap_or(u32::MAX);
        }
    }

    /// Fill `heap` (already `reset`) with the nearest points of `q`.
    pub(crate) fn knn_into(&self, q: &[f64; D], heap: &mut Heap) {
        let mut off = self.root_offsets(q);
        if sum_sq(&off) <= heap.worst() {
            self.knn_rec(0, 0, 0, self.len(), q, &mut off, heap);
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn knn_rec(
        &self,
        p: usize,
        level: u32,
        lo: usize,
        hi: usize,
        q: &[f64; D],
        off: &mut [f64; D],
        heap: &mut Heap,
    ) {
        if level == self.levels {
            for j in lo..hi {
                let d2 = dist2(q, &self.pts[j]);
                heap.offer(d2, self.idx[j]);
            }
            return;
        }
        let nd = self.nodes[p];
        let mid = lo + (hi - lo) / 2;
        let diff = q[nd.dim] - nd.split;
        let right = self.right_child(p, level);
        let (near, nlo, nhi, far, flo, fhi) = if diff <= 0.0 {
            (p + 1, lo, mid, right, mid, hi)
        } else {
            (right, mid, hi, p + 1, lo, mid)
        };
        self.knn_rec(near, level + 1, nlo, nhi, q, off, heap);
        let old = off[nd.dim];
        off[nd.dim] = diff.abs();
        if sum_sq(off) <= heap.worst() {
            self.knn_rec(far, level + 1, flo, fhi, q, off, heap);
        }
        off[nd.dim] = old;
    }

    /// Call `f(j)` for every leaf-order position `j` with `sqrt(d²(q, pts[j])) <= r`.
    #[inline]
    pub(crate) fn within_visit(&self, q: &[f64; D], r: f64, f: &mut impl FnMut(usize)) {
        self.within_leaves(q, r, &mut |lo, hi, b| {
            for j in lo..hi {
                if b.accept(dist2(q, &self.pts[j])) {
                    f(j);
                }
            }
        });
    }

    /// Call `leaf(lo, hi, bounds)` for every leaf whose cell may hold points within `r`.
    #[inline]
    pub(crate) fn within_leaves(
        &self,
        q: &[f64; D],
        r: f64,
        leaf: &mut impl FnMut(usize, usize, Radius),
    ) {
        let Some(b) = Radius::new(r) else {
            return;
        };
        let mut off = self.root_offsets(q);
        if sum_sq(&off) <= b.r2_out {
            self.within_rec(0, 0, 0, self.len(), q, &mut off, b, leaf);
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn within_rec(
        &self,
        p: usize,
        level: u32,
        lo: usize,
        hi: usize,
        q: &[f64; D],
        off: &mut [f64; D],
        b: Radius,
        leaf: &mut impl FnMut(usize, usize, Radius),
    ) {
        if level == self.levels {
            leaf(lo, hi, b);
            return;
        }
        let nd = self.nodes[p];
        let mid = lo + (hi - lo) / 2;
        let diff = q[nd.dim] - nd.split;
        let right = self.right_child(p, level);
        let (near, nlo, nhi, far, flo, fhi) = if diff <= 0.0 {
            (p + 1, lo, mid, right, mid, hi)
        } else {
            (right, mid, hi, p + 1, lo, mid)
        };
        self.within_rec(near, level + 1, nlo, nhi, q, off, b, leaf);
        let old = off[nd.dim];
        off[nd.dim] = diff.abs();
        if sum_sq(off) <= b.r2_out {
            self.within_rec(far, level + 1, flo, fhi, q, off, b, leaf);
        }
        off[nd.dim] = old;
    }

    /// The `min(k, n)` nearest points of `q`, nearest first, ties by index, with true
    /// distances. `out` is cleared first; its capacity is reused.
    pub fn nearest_n(&self, q: &[f64; D], k: usize, out: &mut Vec<Neighbour>) {
        out.clear();
        if k == 0 {
            return;
        }
        let n = self.len();
        let k = k.min(n);
        let qf = self.frame.point(*q);
        if !super::scan::in_band(&qf) || super::scan::overflows(q, &qf) {
            *out = self.knn_scan(q, k, f64::INFINITY);
            return;
        }
        let q = &qf;
        out.resize(
            k,
            Neighbour {
                index: n,
                distance: f64::INFINITY,
            },
        );
        let mut heap = Heap {
            items: std::mem::take(out),
            sentinel: n,
        };
        self.knn_into(q, &mut heap);
        *out = heap.items;
        for nb in out.iter_mut() {
            nb.distance = self.frame.length(nb.distance.sqrt());
        }
    }

    /// Indices of every point with distance `<= r` from `q`, sorted by index. `out` is
    /// cleared first. A negative or NaN `r` gives no points; `r = 0` gives the points equal
    /// to `q`.
    pub fn within(&self, q: &[f64; D], r: f64, out: &mut Vec<usize>) {
        out.clear();
        let qf = self.frame.point(*q);
        if !super::scan::in_band(&qf) || super::scan::overflows(q, &qf) {
            if r >= 0.0 {
                *out = self.within_scan(q, r);
            }
            return;
        }
        let r = self.frame_bound(r);
        self.within_visit(&qf, r, &mut |j| out.push(self.idx[j]));
        out.sort_unstable();
    }
}

#[inline]
fn sum_sq<const D: usize>(off: &[f64; D]) -> f64 {
    let mut s = 0.0;
    for d in 0..D {
        s += off[d] * off[d];
    }
    s
}
