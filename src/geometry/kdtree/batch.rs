//! All-queries-at-once versions, parallel over queries (rayon), run in tree order.

use super::groups::Scratch;
use super::query::{dist2, Heap, Radius};
use super::KdTree;
use crate::{Error, Result};
use rayon::prelude::*;

/// Queries per parallel work item; one scratch buffer per item.
pub(crate) const CHUNK: usize = 256;
/// Leaf size used by `local_h` and the SPH builders.
pub const DEFAULT_LEAFSIZE: usize = 16;
/// Below this many queries the input order is kept (sorting would not pay off).
const SORT_MIN: usize = 2048;

impl<const D: usize> KdTree<D> {
    /// A permutation of `0..queries.len()` that visits the queries leaf by leaf
    /// (counting sort by the leaf containing each query), and the leaf of each query in
    /// that order.
    fn tree_order(&self, queries: &[[f64; D]]) -> (Vec<usize>, Vec<u32>) {
        let m = queries.len();
        if m >= SORT_MIN && self.levels > 0 && self.are_own_points(queries) {
            // the common all-points query: leaf order is the tree order
            let mut leaves = vec![0u32; m];
            leaves
                .par_chunks_mut(CHUNK)
                .enumerate()
                .for_each(|(c, out)| {
                    let j0 = c * CHUNK;
                    // first leaf holding position j0
                    let mut l = self.leaf_start.partition_point(|&s| s <= j0) - 1;
                    for (j, o) in (j0..).zip(out.iter_mut()) {
                        while self.leaf_start[l + 1] <= j {
                            l += 1;
                        }
                        *o = u32::try_from(l).unwrap_or(u32::MAX);
                    }
                });
            return (self.idx.par_iter().copied().collect(), leaves);
        }
        let mut leaves = vec![0u32; m];
        leaves
            .par_chunks_mut(CHUNK)
            .zip(queries.par_chunks(CHUNK))
            .for_each(|(out, qs)| self.leaves_of(qs, out));
        if m < SORT_MIN || self.levels == 0 {
            return ((0..m).collect(), leaves);
        }
        let nleaf = 1usize << self.levels;
        let mut start = vec![0usize; nleaf + 1];
        for &l in &leaves {
            start[(l as usize).min(nleaf - 1) + 1] += 1;
        }
        for i in 0..nleaf {
            start[i + 1] += start[i];
        }
        let mut order = vec![0usize; m];
        let mut sorted = vec![0u32; m];
        for (qi, &l) in leaves.iter().enumerate() {
            let s = &mut start[(l as usize).min(nleaf - 1)];
            order[*s] = qi;
            sorted[*s] = l;
            *s += 1;
        }
        (order, sorted)
    }

    /// Whether `queries` are the tree's own points, in their original order.
    fn are_own_points(&self, queries: &[[f64; D]]) -> bool {
        queries.len() == self.len()
            && self
                .pts
                .par_iter()
                .zip(self.idx.par_iter())
                .with_min_len(CHUNK)
                .all(|(p, &i)| queries[i] == *p)
    }

    /// k nearest neighbours of every query, in parallel: row-major `(m * k)` distances
    /// and indices, nearest first, ties by index; missing neighbours (`k > n`) are
    /// `(inf, n)`.
    #[must_use]
    pub fn knn_batch(&self, queries: &[[f64; D]], k: usize) -> (Vec<f64>, Vec<usize>) {
        self.knn_batch_bounded(queries, k, f64::INFINITY)
    }

    /// As [`KdTree::knn_batch`], keeping only neighbours at distance `< max_distance`
    /// (strictly, as scipy's `distance_upper_bound`); the others are `(inf, n)`.
    ///
    /// The search runs with `min(k, n)` slots per query; the output has `k` per query
    /// (callers that cannot afford `m · k` entries for a huge `k` ask for `min(k, n)`).
    #[must_use]
    pub fn knn_batch_bounded(
        &self,
        queries: &[[f64; D]],
        k: usize,
        max_distance: f64,
    ) -> (Vec<f64>, Vec<usize>) {
        let (m, n) = (queries.len(), self.len());
        let kk = k.min(n);
        let (q, far) = self.frame_queries(queries);
        let (mut dist, mut ind) = self.knn_batch_in_frame(&q, kk, self.frame_bound(max_distance));
        drop(q);
        if !self.frame.is_identity() {
            dist.par_iter_mut()
                .with_min_len(4096)
                .for_each(|d| *d = self.frame.length(*d));
        }
        for &qi in &far {
            for (s, nb) in self
                .knn_scan(&queries[qi], kk, max_distance)
                .into_iter()
                .enumerate()
            {
                dist[qi * kk + s] = nb.distance;
                ind[qi * kk + s] = nb.index;
            }
        }
        if kk == k || m == 0 {
            return (dist, ind);
        }
        let (mut d, mut i) = (filled(m * k, f64::INFINITY), filled(m * k, n));
        d.par_chunks_mut(k)
            .zip(i.par_chunks_mut(k))
            .zip(dist.par_chunks(kk).zip(ind.par_chunks(kk)))
            .for_each(|((d, i), (ds, is))| {
                d[..kk].copy_from_slice(ds);
                i[..kk].copy_from_slice(is);
            });
        (d, i)
    }

    /// [`KdTree::knn_batch_bounded`] with `k <= n`, queries and bound in the frame.
    fn knn_batch_in_frame(
        &self,
        queries: &[[f64; D]],
        k: usize,
        max_distance: f64,
    ) -> (Vec<f64>, Vec<usize>) {
        let m = queries.len();
        let n = self.len();
        if k == 0 || m == 0 {
            return (Vec::new(), Vec::new());
        }
        let mut dist = filled(m * k, f64::INFINITY);
        let mut ind = filled(m * k, n);
        if max_distance.is_nan() || max_distance <= 0.0 {
            return (dist, ind);
        }
        let bound2 = if max_distance.is_finite() {
            max_distance * max_distance * (1.0 + 1e-14)
        } else {
            f64::INFINITY
        };
        let (order, leaves) = self.tree_order(queries);
        let identity = order.iter().enumerate().all(|(j, &qi)| j == qi);
        // Results are computed in tree order (sequential writes), then gathered back into
        // query order (random reads overlap, random writes would not).
        let (mut tmp_d, mut tmp_i) = if identity {
            (std::mem::take(&mut dist), std::mem::take(&mut ind))
        } else {
            (filled(m * k, f64::INFINITY), filled(m * k, n))
        };
        tmp_d
            .par_chunks_mut(CHUNK * k)
            .zip(tmp_i.par_chunks_mut(CHUNK * k))
            .zip(order.par_chunks(CHUNK).zip(leaves.par_chunks(CHUNK)))
            .for_each(|((d, i), (qs, ls))| {
                let mut heap = Heap::new(k, n);
                let mut scratch = Scratch::default();
                for (t0, t1) in runs(ls) {
                    let leaf = ls[t0] as usize;
                    self.knn_run(
                        queries,
                        qs[t0..t1].iter().copied(),
                        leaf,
                        bound2,
                        &mut heap,
                        &mut scratch,
                        |t, heap| {
                            let t = t0 + t;
                            for (s, nb) in heap.items.iter().enumerate() {
                                let r = nb.distance.sqrt();
                                if nb.index < n && r < max_distance {
                                    d[t * k + s] = r;
                                    i[t * k + s] = nb.index;
                                }
                            }
                        },
                    );
                }
            });
        drop(leaves);
        if identity {
            return (tmp_d, tmp_i);
        }
        let mut pos = vec![0usize; m];
        for (j, &qi) in order.iter().enumerate() {
            pos[qi] = j;
        }
        drop(order);
        dist.par_chunks_mut(CHUNK * k)
            .zip(ind.par_chunks_mut(CHUNK * k))
            .zip(pos.par_chunks(CHUNK))
            .for_each(|((d, i), ps)| {
                for (t, &j) in ps.iter().enumerate() {
                    d[t * k..(t + 1) * k].copy_from_slice(&tmp_d[j * k..(j + 1) * k]);
                    i[t * k..(t + 1) * k].copy_from_slice(&tmp_i[j * k..(j + 1) * k]);
                }
            });
        (dist, ind)
    }

    /// Neighbour lists of every query in CSR form `(indptr, indices)`: row `a` holds the
    /// points within distance `radii[a]` of `queries[a]`, sorted by index.
    ///
    /// Two passes so that the output is allocated exactly once: the count pass computes
    /// every distance once and keeps the accepted candidates of each query as a bitmask
    /// over its run's candidate buffer (`Accepted`, a few words per query); the fill
    /// pass rebuilds each run's candidate indices from the recorded leaf list and expands
    /// the bits, without computing distances again.
    ///
    /// The indices are `usize`, or `u32` ([`NeighbourIndex`]) for half the memory of
    /// the output (~50 neighbours per point at 1e6 points: 200 MB instead of 400 MB).
    ///
    /// # Panics
    /// If `radii.len() != queries.len()` (the Python layer checks this first), if `I`
    /// cannot hold the indices of the tree's points, or if the output cannot be allocated
    /// ([`KdTree::try_within_batch`] reports that as an error instead).
    #[must_use]
    pub fn within_batch<I: NeighbourIndex>(
        &self,
        queries: &[[f64; D]],
        radii: &[f64],
    ) -> (Vec<usize>, Vec<I>) {
        match self.try_within_batch(queries, radii) {
            Ok(x) => x,
            Err(e) => panic!("within_batch: {e}"),
        }
    }

    /// [`KdTree::within_batch`], with an output too large to allocate reported as
    /// [`Error::OutOfMemory`] (before anything is written).
    ///
    /// # Errors
    /// [`Error::OutOfMemory`].
    ///
    /// # Panics
    /// As [`KdTree::within_batch`], except for the allocation.
    pub fn try_within_batch<I: NeighbourIndex>(
        &self,
        queries: &[[f64; D]],
        radii: &[f64],
    ) -> Result<(Vec<usize>, Vec<I>)> {
        assert_eq!(
            radii.len(),
            queries.len(),
            "within_batch: one radius per query"
        );
        let (q, far) = self.frame_queries(queries);
        let mut r: Vec<f64> = radii.par_iter().map(|&x| self.frame_bound(x)).collect();
        for &qi in &far {
            r[qi] = f64::NAN; // no tree candidates; the scan fills the row
        }
        let (indptr, indices) = self.within_batch_in_frame::<I>(&q, &r)?;
        drop(q);
        if far.is_empty() {
            return Ok((indptr, indices));
        }
        let rows: Vec<(usize, Vec<usize>)> = far
            .iter()
            .map(|&qi| {
                let r = radii[qi];
                let row = if r >= 0.0 {
                    self.within_scan(&queries[qi], r)
                } else {
                    Vec::new()
                };
                (qi, row)
            })
            .collect();
        super::scan::splice_rows(&indptr, &indices, &rows)
    }

    /// [`KdTree::try_within_batch`] with queries and radii in the frame.
    fn within_batch_in_frame<I: NeighbourIndex>(
        &self,
        queries: &[[f64; D]],
        radii: &[f64],
    ) -> Result<(Vec<usize>, Vec<I>)> {
        assert_eq!(
            radii.len(),
            queries.len(),
            "within_batch: one radius per query"
        );
        assert!(
            self.len() <= I::MAX_LEN,
            "within_batch: {} points do not fit the index type",
            self.len()
        );
        let m = queries.len();
        let (order, leaves) = self.tree_order(queries);
        let mut counts = vec![0usize; m];
        let accepted: Vec<Accepted> = counts
            .par_chunks_mut(CHUNK)
            .zip(order.par_chunks(CHUNK).zip(leaves.par_chunks(CHUNK)))
            .map(|(cs, (qs, ls))| {
                let mut scratch = Scratch::default();
                let mut acc = Accepted::new();
                for (t0, t1) in runs(ls) {
                    let run = &qs[t0..t1];
                    let ok = self.within_run(queries, radii, run, &mut scratch);
                    acc.push_run(ok, scratch.candidates());
                    for (c, &qi) in cs[t0..t1].iter_mut().zip(run) {
                        let q = &queries[qi];
                        if ok {
                            *c = self.mark_cand(q, radii[qi], &mut scratch, &mut acc.bits);
                        } else {
                            self.within_leaves(q, radii[qi], &mut |lo, hi, b: Radius| {
                                for p in &self.pts[lo..hi] {
                                    *c += usize::from(b.accept(dist2(q, p)));
                                }
                            });
                        }
                        acc.bits_ptr.push(acc.bits.len());
                    }
                }
                acc
            })
            .collect();
        let mut indptr = vec![0usize; m + 1];
        for (&qi, &c) in order.iter().zip(&counts) {
            indptr[qi + 1] = c;
        }
        drop(counts);
        for a in 0..m {
            indptr[a + 1] += indptr[a];
        }
        let mut indices = try_filled(indptr[m], I::default(), "radius neighbour lists")?;
        {
            let mut rows = rows_in_order(
                &order,
                CsrRows {
                    rest: &mut indices,
                    indptr: &indptr,
                    a: 0,
                },
            );
            rows.par_chunks_mut(CHUNK)
                .zip(order.par_chunks(CHUNK).zip(leaves.par_chunks(CHUNK)))
                .zip(accepted.par_iter())
                .for_each(|((rows, (qs, ls)), acc)| {
                    // the run's candidates as `index << 32 | buffer position` (both below
                    // 2^32: `within_run` checked n), sorted once per run, so that every
                    // row comes out sorted
                    let mut sorted: Vec<u64> = Vec::new();
                    for (r, (t0, t1)) in runs(ls).enumerate() {
                        let run = &qs[t0..t1];
                        let ok = acc.ok[r];
                        if ok {
                            sorted.clear();
                            for &l in &acc.cand[acc.cand_ptr[r]..acc.cand_ptr[r + 1]] {
                                let l = l as usize;
                                let (lo, hi) = (self.leaf_start[l], self.leaf_start[l + 1]);
                                let at = sorted.len();
                                sorted.extend(
                                    self.idx[lo..hi]
                                        .iter()
                                        .enumerate()
                                        .map(|(j, &i)| ((i as u64) << 32) | (at + j) as u64),
                                );
                            }
                            sorted.sort_unstable();
                        }
                        for (t, (row, &qi)) in (t0..t1).zip(rows[t0..t1].iter_mut().zip(run)) {
                            if ok {
                                let bits = &acc.bits[acc.bits_ptr[t]..acc.bits_ptr[t + 1]];
                                if bits.is_empty() {
                                    continue; // a negative or NaN radius
                                }
                                // branch-free: every candidate is written, the length
                                // advances on an accepted one; the row holds exactly the
                                // accepted ones (count pass)
                                let (mut o, len) = (0, row.len());
                                for &key in &sorted {
                                    if o == len {
                                        break;
                                    }
                                    let at = (key & 0xffff_ffff) as usize;
                                    row[o] = I::from_index((key >> 32) as usize);
                                    o += ((bits[at >> 6] >> (at & 63)) & 1) as usize;
                                }
                            } else {
                                // same predicate as the count pass, so the lengths agree
                                let q = &queries[qi];
                                let mut o = 0;
                                self.within_leaves(q, radii[qi], &mut |lo, hi, b: Radius| {
                                    for (p, &i) in self.pts[lo..hi].iter().zip(&self.idx[lo..hi]) {
                                        if b.accept(dist2(q, p)) {
                                            row[o] = I::from_index(i);
                                            o += 1;
                                        }
                                    }
                                });
                                row.sort_unstable();
                            }
                        }
                    }
                });
        }
        Ok((indptr, indices))
    }
}

/// What the count pass of [`KdTree::within_batch`] found in one chunk of queries, for
/// the fill pass to replay.
#[derive(Debug)]
struct Accepted {
    /// Whether run `r` used the candidate buffer (else the single-query descent).
    ok: Vec<bool>,
    /// Candidate leaves of run `r`: `cand[cand_ptr[r]..cand_ptr[r + 1]]`, in buffer order.
    cand: Vec<u32>,
    cand_ptr: Vec<usize>,
    /// Query `t` of the chunk: bit `j` of `bits[bits_ptr[t]..bits_ptr[t + 1]]` is set when
    /// candidate `j` of its run's buffer is accepted (empty for descent runs).
    bits: Vec<u64>,
    bits_ptr: Vec<usize>,
}

impl Accepted {
    fn new() -> Self {
        Self {
            ok: Vec::new(),
            cand: Vec::new(),
            cand_ptr: vec![0],
            bits: Vec::new(),
            bits_ptr: vec![0],
        }
    }

    fn push_run(&mut self, ok: bool, cand: &[u32]) {
        self.ok.push(ok);
        if ok {
            self.cand.extend_from_slice(cand);
        }
        self.cand_ptr.push(self.cand.len());
    }
}

/// `vec![value; len]`, written in parallel (the first touch of large fresh buffers is
/// a good part of a batch query).
/// `vec![value; len]`, or [`Error::OutOfMemory`] if it cannot be allocated (instead of
/// aborting the process).
pub(crate) fn try_filled<T: Clone>(len: usize, value: T, what: &'static str) -> Result<Vec<T>> {
    let mut v = Vec::new();
    v.try_reserve_exact(len).map_err(|_| Error::OutOfMemory {
        what,
        bytes: len.saturating_mul(std::mem::size_of::<T>()),
    })?;
    v.resize(len, value);
    Ok(v)
}

fn filled<T: Copy + Send + Sync>(len: usize, value: T) -> Vec<T> {
    (0..len)
        .into_par_iter()
        .with_min_len(1 << 14)
        .map(|_| value)
        .collect()
}

/// The maximal runs `[t0, t1)` of equal values of `ls`.
fn runs(ls: &[u32]) -> impl Iterator<Item = (usize, usize)> + '_ {
    let mut t0 = 0;
    std::iter::from_fn(move || {
        if t0 >= ls.len() {
            return None;
        }
        let mut t1 = t0 + 1;
        while t1 < ls.len() && ls[t1] == ls[t0] {
            t1 += 1;
        }
        let r = (t0, t1);
        t0 = t1;
        Some(r)
    })
}

/// Reorder the per-query output rows (given in query order) into `order`, so that each
/// parallel chunk can write the rows of the queries it processes.
fn rows_in_order<R: Default>(order: &[usize], rows: impl Iterator<Item = R>) -> Vec<R> {
    let mut pos = vec![0usize; order.len()];
    for (j, &qi) in order.iter().enumerate() {
        pos[qi] = j;
    }
    let mut out: Vec<R> = Vec::with_capacity(order.len());
    out.resize_with(order.len(), R::default);
    for (qi, r) in rows.enumerate() {
        out[pos[qi]] = r;
    }
    out
}

/// Index type of the neighbour lists of [`KdTree::within_batch`].
pub trait NeighbourIndex: Copy + Default + Ord + Send + Sync {
    /// Largest number of points whose indices the type holds.
    const MAX_LEN: usize;
    /// `i < MAX_LEN` as this type.
    fn from_index(i: usize) -> Self;
    /// The index this value holds.
    fn to_index(self) -> usize;
}

impl NeighbourIndex for usize {
    const MAX_LEN: usize = usize::MAX;
    #[inline]
    fn from_index(i: usize) -> Self {
        i
    }
    #[inline]
    fn to_index(self) -> usize {
        self
    }
}

impl NeighbourIndex for u32 {
    const MAX_LEN: usize = u32::MAX as usize;
    #[inline]
    fn from_index(i: usize) -> Self {
        u32::try_from(i).unwrap_or(u32::MAX)
    }
    #[inline]
    fn to_index(self) -> usize {
        self as usize
    }
}

/// Splits the CSR `indices` buffer into its rows, in row order.
struct CsrRows<'a, I> {
    rest: &'a mut [I],
    indptr: &'a [usize],
    a: usize,
}

impl<'a, I> Iterator for CsrRows<'a, I> {
    type Item = &'a mut [I];
    fn next(&mut self) -> Option<Self::Item> {
        if self.a + 1 >= self.indptr.len() {
            return None;
        }
        let len = self.indptr[self.a + 1] - self.indptr[self.a];
        self.a += 1;
        let (row, rest) = std::mem::take(&mut self.rest).split_at_mut(len);
        self.rest = rest;
        Some(row)
    }
}
