//! The sparse operator type shared by every discretisation.
//!
//! An operator `L` acts on nodal values: `(L f)_a = Σ_b L_ab f_b`. It is stored in
//! compressed sparse row form (`indptr`, `indices`, `data`), exactly the layout of
//! `scipy.sparse.csr_array`, so the bindings hand the three vectors to numpy without
//! copying them. Rows are built in parallel ([`Csr::from_row_fn`]) or assembled from
//! element contributions ([`Csr::from_triplets`]); within a row, columns are sorted
//! and unique.

use rayon::prelude::*;

/// A sparse matrix in compressed sparse row form with sorted, unique column indices.
#[derive(Debug, Clone, PartialEq)]
pub struct Csr {
    /// Number of rows.
    pub nrows: usize,
    /// Number of columns.
    pub ncols: usize,
    /// Row `i` holds entries `indptr[i]..indptr[i + 1]`; length `nrows + 1`.
    pub indptr: Vec<usize>,
    /// Column of each stored entry.
    pub indices: Vec<usize>,
    /// Value of each stored entry.
    pub data: Vec<f64>,
}

/// Scratch space for one row under construction: push `(column, value)` pairs in any
/// order, duplicates are summed when the row is finished.
#[derive(Debug, Default)]
pub struct RowBuilder {
    entries: Vec<(usize, f64)>,
}

impl RowBuilder {
    /// Add `value` at `col` (summed with earlier entries of the same column).
    #[inline]
    pub fn push(&mut self, col: usize, value: f64) {
        self.entries.push((col, value));
    }

    /// Sort, merge duplicate columns and append the row to `indices` / `data`.
    fn finish_into(&mut self, indices: &mut Vec<usize>, data: &mut Vec<f64>) -> usize {
        self.entries.sort_unstable_by_key(|e| e.0);
        let start = indices.len();
        for &(c, v) in &self.entries {
            if indices.len() > start && *indices.last().unwrap() == c {
                *data.last_mut().unwrap() += v;
            } else {
                indices.push(c);
                data.push(v);
            }
        }
        self.entries.clear();
        indices.len() - start
    }
}

/// The distinct columns of a row under construction merged in a stack buffer of `N`
/// entries by linear search (operator rows have a few dozen columns); entries beyond
/// `N` distinct columns go straight to the [`RowBuilder`], which merges them on finish.
#[derive(Debug)]
pub struct StackRow<const N: usize> {
    buf: [(usize, f64); N],
    len: usize,
}

impl<const N: usize> Default for StackRow<N> {
    fn default() -> Self {
        Self {
            buf: [(0, 0.0); N],
            len: 0,
        }
    }
}

impl<const N: usize> StackRow<N> {
    /// Add `v` at `col`.
    #[inline]
    pub fn add(&mut self, col: usize, v: f64, row: &mut RowBuilder) {
        if let Some(entry) = self.buf[..self.len].iter_mut().find(|e| e.0 == col) {
            entry.1 += v;
        } else if self.len < N {
            self.buf[self.len] = (col, v);
            self.len += 1;
        } else {
            row.push(col, v);
        }
    }

    /// Hand the merged entries to `row`.
    pub fn flush(&self, row: &mut RowBuilder) {
        for &(c, v) in &self.buf[..self.len] {
            row.push(c, v);
        }
    }

    /// Append the row's entries to `cols` / `vals`, each column once: the buffer as it
    /// is (unsorted) when nothing spilled into `spill`, else everything merged through
    /// `spill` (sorted). `spill` is left empty.
    pub fn finish_into(&self, spill: &mut RowBuilder, cols: &mut Vec<u32>, vals: &mut Vec<f64>) {
        if spill.entries.is_empty() {
            for &(c, v) in &self.buf[..self.len] {
                cols.push(c as u32);
                vals.push(v);
            }
            return;
        }
        self.flush(spill);
        spill.entries.sort_unstable_by_key(|e| e.0);
        let start = cols.len();
        for &(c, v) in &spill.entries {
            if cols.len() > start && *cols.last().expect("non-empty") as usize == c {
                *vals.last_mut().expect("non-empty") += v;
            } else {
                cols.push(c as u32);
                vals.push(v);
            }
        }
        spill.entries.clear();
    }
}

/// Rows per parallel work item when building row by row.
const ROW_CHUNK: usize = 1024;

/// Split `x` into consecutive pieces `bounds[k]..bounds[k + 1]` (relative to `bounds[0]`),
/// for parallel writes to disjoint ranges.
pub(crate) fn split_at_bounds<'a, T>(mut x: &'a mut [T], bounds: &[usize]) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(bounds.len().saturating_sub(1));
    for w in bounds.windows(2) {
        let (a, b) = std::mem::take(&mut x).split_at_mut(w[1] - w[0]);
        out.push(a);
        x = b;
    }
    out
}

/// The values of a known sparsity pattern `(indptr, indices)`, filled in parallel:
/// `row(i, cols, vals)` writes row `i` (its columns `cols`) into `vals` (zeroed). No
/// per-row sort and no concatenation, unlike [`Csr::from_row_fn`].
pub fn fill_rows<F>(indptr: &[usize], indices: &[usize], row: F) -> Vec<f64>
where
    F: Fn(usize, &[usize], &mut [f64]) + Sync,
{
    let nrows = indptr.len() - 1;
    let mut data = vec![0.0; indices.len()];
    let bounds: Vec<usize> = (0..=nrows.div_ceil(ROW_CHUNK))
        .map(|c| indptr[(c * ROW_CHUNK).min(nrows)])
        .collect();
    split_at_bounds(&mut data, &bounds)
        .into_par_iter()
        .enumerate()
        .for_each(|(c, d)| {
            let base = bounds[c];
            for i in c * ROW_CHUNK..((c + 1) * ROW_CHUNK).min(nrows) {
                let (s, e) = (indptr[i], indptr[i + 1]);
                row(i, &indices[s..e], &mut d[s - base..e - base]);
            }
        });
    data
}

/// The rows of a square or rectangular matrix kept in the pieces they were computed in:
/// per piece of `ROW_CHUNK` (1024) consecutive rows, the row offsets, the columns (`u32`) and
/// the values; each row's columns unique but in no particular order. A builder whose
/// rows are relabelled next (`Relabel::rows_to_user`, which sorts every row it
/// writes) reads them from here without a flat copy in between and
/// without sorting them twice; [`RowPieces::into_csr`] gives the sorted matrix.
#[derive(Debug)]
pub struct RowPieces {
    nrows: usize,
    parts: Vec<(Vec<usize>, Vec<u32>, Vec<f64>)>,
}

impl RowPieces {
    /// Build in parallel: `row(i, spill, cols, vals)` appends row `i`'s entries (unique
    /// columns) to `cols` / `vals`, with `spill` a scratch builder reused across a piece
    /// (see [`StackRow::finish_into`]). `reserve(lo, hi)` is the expected entry count of
    /// rows `lo..hi` (a capacity hint: more is fine, it only costs a reallocation).
    ///
    /// # Panics
    /// If `ncols` does not fit in `u32`.
    pub fn build<R, F>(nrows: usize, ncols: usize, reserve: R, row: F) -> Self
    where
        R: Fn(usize, usize) -> usize + Sync,
        F: Fn(usize, &mut RowBuilder, &mut Vec<u32>, &mut Vec<f64>) + Sync,
    {
        Self::build_with(
            nrows,
            ncols,
            || (),
            reserve,
            |(), i, spill, cols, vals| {
                row(i, spill, cols, vals);
            },
        )
    }

    /// [`RowPieces::build`] with per-thread state: `init()` makes it (e.g. a dense
    /// accumulator), `row(state, i, spill, cols, vals)` uses it.
    ///
    /// # Panics
    /// As [`RowPieces::build`].
    pub fn build_with<T, I, R, F>(nrows: usize, ncols: usize, init: I, reserve: R, row: F) -> Self
    where
        I: Fn() -> T + Sync + Send,
        R: Fn(usize, usize) -> usize + Sync,
        F: Fn(&mut T, usize, &mut RowBuilder, &mut Vec<u32>, &mut Vec<f64>) + Sync,
    {
        assert!(
            u32::try_from(ncols).is_ok(),
            "RowPieces: {ncols} columns do not fit in u32"
        );
        let parts = (0..nrows.div_ceil(ROW_CHUNK))
            .into_par_iter()
            .map_init(init, |state, c| {
                let (lo, hi) = (c * ROW_CHUNK, ((c + 1) * ROW_CHUNK).min(nrows));
                let cap = reserve(lo, hi);
                let mut ptr = Vec::with_capacity(hi - lo + 1);
                let (mut cols, mut vals) = (Vec::with_capacity(cap), Vec::with_capacity(cap));
                let mut spill = RowBuilder::default();
                ptr.push(0);
                for i in lo..hi {
                    row(state, i, &mut spill, &mut cols, &mut vals);
                    ptr.push(cols.len());
                }
                (ptr, cols, vals)
            })
            .collect();
        Self { nrows, parts }
    }

    /// Row `i`: its columns and values.
    #[inline]
    #[must_use]
    pub fn row(&self, i: usize) -> (&[u32], &[f64]) {
        let (ptr, cols, vals) = &self.parts[i / ROW_CHUNK];
        let (s, e) = (ptr[i % ROW_CHUNK], ptr[i % ROW_CHUNK + 1]);
        (&cols[s..e], &vals[s..e])
    }

    /// The `nrows × ncols` [`Csr`], each row sorted by column.
    #[must_use]
    pub fn into_csr(self, ncols: usize) -> Csr {
        let mut indptr = Vec::with_capacity(self.nrows + 1);
        indptr.push(0usize);
        for (ptr, _, _) in &self.parts {
            let base = *indptr.last().expect("starts with 0");
            indptr.extend(ptr[1..].iter().map(|&p| base + p));
        }
        let nnz = *indptr.last().expect("starts with 0");
        let mut indices = vec![0usize; nnz];
        let mut data = vec![0.0f64; nnz];
        let bounds: Vec<usize> = (0..=self.parts.len())
            .map(|c| indptr[(c * ROW_CHUNK).min(self.nrows)])
            .collect();
        split_at_bounds(&mut indices, &bounds)
            .into_par_iter()
            .zip(split_at_bounds(&mut data, &bounds))
            .zip(self.parts.par_iter())
            .for_each(|((ci, cd), (ptr, cols, vals))| {
                let mut scratch = Vec::new();
                for (c, &s) in ci.iter_mut().zip(cols) {
                    *c = s as usize;
                }
                cd.copy_from_slice(vals);
                for w in ptr.windows(2) {
                    sort_pairs(&mut ci[w[0]..w[1]], &mut cd[w[0]..w[1]], &mut scratch);
                }
            });
        Csr {
            nrows: self.nrows,
            ncols,
            indptr,
            indices,
            data,
        }
    }
}

/// Sort a row by column, moving the values along: insertion sort for short rows (mostly
/// in runs the relabelling left ordered), a pair sort through `scratch` for long ones.
pub(crate) fn sort_pairs(cols: &mut [usize], vals: &mut [f64], scratch: &mut Vec<(usize, f64)>) {
    if cols.len() > 16 {
        scratch.clear();
        scratch.extend(cols.iter().copied().zip(vals.iter().copied()));
        scratch.sort_unstable_by_key(|e| e.0);
        for ((c, v), &(sc, sv)) in cols.iter_mut().zip(vals.iter_mut()).zip(scratch.iter()) {
            *c = sc;
            *v = sv;
        }
        return;
    }
    for k in 1..cols.len() {
        let (c, v) = (cols[k], vals[k]);
        let mut j = k;
        while j > 0 && cols[j - 1] > c {
            cols[j] = cols[j - 1];
            vals[j] = vals[j - 1];
            j -= 1;
        }
        cols[j] = c;
        vals[j] = v;
    }
}

impl Csr {
    /// The empty `nrows × ncols` matrix.
    #[must_use]
    pub fn zeros(nrows: usize, ncols: usize) -> Self {
        Self {
            nrows,
            ncols,
            indptr: vec![0; nrows + 1],
            indices: Vec::new(),
            data: Vec::new(),
        }
    }

    /// The `n × n` diagonal matrix with `diag` on its diagonal.
    #[must_use]
    pub fn diagonal(diag: &[f64]) -> Self {
        let n = diag.len();
        Self {
            nrows: n,
            ncols: n,
            indptr: (0..=n).collect(),
            indices: (0..n).collect(),
            data: diag.to_vec(),
        }
    }

    /// Build row by row in parallel: `row(i, &mut builder)` pushes the entries of row `i`.
    /// The builder is reused across the rows of one chunk, so no allocation happens per row
    /// once it has grown.
    pub fn from_row_fn<F>(nrows: usize, ncols: usize, row: F) -> Self
    where
        F: Fn(usize, &mut RowBuilder) + Sync,
    {
        let chunks: Vec<(Vec<usize>, Vec<usize>, Vec<f64>)> = (0..nrows.div_ceil(ROW_CHUNK))
            .into_par_iter()
            .map(|c| {
                let lo = c * ROW_CHUNK;
                let hi = (lo + ROW_CHUNK).min(nrows);
                let mut b = RowBuilder::default();
                let mut lens = Vec::with_capacity(hi - lo);
                let mut idx = Vec::new();
                let mut dat = Vec::new();
                for i in lo..hi {
                    row(i, &mut b);
                    lens.push(b.finish_into(&mut idx, &mut dat));
                }
                (lens, idx, dat)
            })
            .collect();
        let nnz: usize = chunks.iter().map(|c| c.1.len()).sum();
        let mut indptr = Vec::with_capacity(nrows + 1);
        let mut indices = Vec::with_capacity(nnz);
        let mut data = Vec::with_capacity(nnz);
        indptr.push(0);
        for (lens, idx, dat) in chunks {
            for l in lens {
                indptr.push(indptr.last().unwrap() + l);
            }
            indices.extend_from_slice(&idx);
            data.extend_from_slice(&dat);
        }
        let m = Self {
            nrows,
            ncols,
            indptr,
            indices,
            data,
        };
        debug_assert!(m.indices.iter().all(|&c| c < ncols));
        m
    }

    /// Assemble from `(row, col, value)` triplets, summing duplicates (element assembly).
    #[must_use]
    pub fn from_triplets(nrows: usize, ncols: usize, triplets: &[(usize, usize, f64)]) -> Self {
        // Counting sort by row, then sort each row by column and merge.
        let mut counts = vec![0usize; nrows + 1];
        for &(r, _, _) in triplets {
            counts[r + 1] += 1;
        }
        for i in 0..nrows {
            counts[i + 1] += counts[i];
        }
        let mut next = counts.clone();
        let mut cols = vec![0usize; triplets.len()];
        let mut vals = vec![0f64; triplets.len()];
        for &(r, c, v) in triplets {
            let k = next[r];
            cols[k] = c;
            vals[k] = v;
            next[r] += 1;
        }
        Self::from_row_fn(nrows, ncols, |i, b| {
            for k in counts[i]..counts[i + 1] {
                b.push(cols[k], vals[k]);
            }
        })
    }

    /// Number of stored entries.
    #[must_use]
    pub fn nnz(&self) -> usize {
        self.data.len()
    }

    /// Row `i` as `(columns, values)`.
    #[must_use]
    pub fn row(&self, i: usize) -> (&[usize], &[f64]) {
        let r = self.indptr[i]..self.indptr[i + 1];
        (&self.indices[r.clone()], &self.data[r])
    }

    /// `y = A x`.
    #[must_use]
    pub fn matvec(&self, x: &[f64]) -> Vec<f64> {
        assert_eq!(x.len(), self.ncols, "matvec: x has the wrong length");
        (0..self.nrows)
            .into_par_iter()
            .map(|i| {
                let (c, v) = self.row(i);
                c.iter().zip(v).map(|(&j, &a)| a * x[j]).sum()
            })
            .collect()
    }

    /// The transpose, in CSR form.
    #[must_use]
    pub fn transpose(&self) -> Self {
        let mut counts = vec![0usize; self.ncols + 1];
        for &c in &self.indices {
            counts[c + 1] += 1;
        }
        for j in 0..self.ncols {
            counts[j + 1] += counts[j];
        }
        let mut next = counts.clone();
        let mut indices = vec![0usize; self.nnz()];
        let mut data = vec![0f64; self.nnz()];
        for i in 0..self.nrows {
            let (c, v) = self.row(i);
            for (&j, &a) in c.iter().zip(v) {
                indices[next[j]] = i;
                data[next[j]] = a;
                next[j] += 1;
            }
        }
        Self {
            nrows: self.ncols,
            ncols: self.nrows,
            indptr: counts,
            indices,
            data,
        }
    }

    /// Multiply row `i` by `s[i]` in place (`diag(s) A`).
    pub fn scale_rows(&mut self, s: &[f64]) {
        assert_eq!(s.len(), self.nrows, "scale_rows: wrong length");
        for i in 0..self.nrows {
            for v in &mut self.data[self.indptr[i]..self.indptr[i + 1]] {
                *v *= s[i];
            }
        }
    }

    /// The sparse product `self · other` (Gustavson's row-by-row algorithm, parallel over rows).
    #[must_use]
    pub fn matmul(&self, other: &Csr) -> Csr {
        assert_eq!(self.ncols, other.nrows, "matmul: inner dimensions differ");
        Csr::from_row_fn(self.nrows, other.ncols, |i, b| {
            let (ca, va) = self.row(i);
            for (&k, &a) in ca.iter().zip(va) {
                let (cb, vb) = other.row(k);
                for (&j, &v) in cb.iter().zip(vb) {
                    b.push(j, a * v);
                }
            }
        })
    }

    /// `Σ_k A_k B_k` for pairs of matrices of compatible shapes, row by row (Gustavson),
    /// without the intermediate products. The distinct columns of a row (for the
    /// discrete operators here the two-ring of a node, ~20) are merged in a small stack
    /// buffer by linear search; only a row that outgrows it goes through the general
    /// sort-and-merge path.
    ///
    /// # Panics
    /// If `pairs` is empty or the shapes do not match.
    #[must_use]
    pub fn sum_of_products(pairs: &[(&Csr, &Csr)]) -> Csr {
        const BUF: usize = 64;
        assert!(!pairs.is_empty(), "sum_of_products: no pairs");
        let (nrows, ncols) = (pairs[0].0.nrows, pairs[0].1.ncols);
        for (a, b) in pairs {
            assert!(
                a.nrows == nrows && b.ncols == ncols && a.ncols == b.nrows,
                "sum_of_products: shapes differ"
            );
        }
        Csr::from_row_fn(nrows, ncols, |i, row| {
            let mut acc = StackRow::<BUF>::default();
            for (a, b) in pairs {
                let (ca, va) = a.row(i);
                for (&k, &x) in ca.iter().zip(va) {
                    let (cb, vb) = b.row(k);
                    for (&j, &y) in cb.iter().zip(vb) {
                        acc.add(j, x * y, row);
                    }
                }
            }
            acc.flush(row);
        })
    }

    /// `alpha A + beta B` for matrices of the same shape.
    #[must_use]
    pub fn add(&self, alpha: f64, other: &Csr, beta: f64) -> Csr {
        assert_eq!(
            (self.nrows, self.ncols),
            (other.nrows, other.ncols),
            "add: shapes differ"
        );
        Csr::from_row_fn(self.nrows, self.ncols, |i, b| {
            let (c, v) = self.row(i);
            for (&j, &a) in c.iter().zip(v) {
                b.push(j, alpha * a);
            }
            let (c, v) = other.row(i);
            for (&j, &a) in c.iter().zip(v) {
                b.push(j, beta * a);
            }
        })
    }

    /// Dense copy, row-major (tests and tiny problems only).
    #[must_use]
    pub fn to_dense(&self) -> Vec<f64> {
        let mut d = vec![0.0; self.nrows * self.ncols];
        for i in 0..self.nrows {
            let (c, v) = self.row(i);
            for (&j, &a) in c.iter().zip(v) {
                d[i * self.ncols + j] += a;
            }
        }
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sum_of_products_equals_matmul_plus_add() {
        // two products of 30 x 30 matrices with ~60 % fill, so rows outgrow the stack
        // buffer as well as fit in it
        let mut s: u64 = 7;
        let mut rnd = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        };
        let mut random = |fill: u64| {
            let mut t = Vec::new();
            for i in 0..30 {
                for j in 0..30 {
                    if rnd() % 100 < fill {
                        t.push((i, j, (rnd() % 1000) as f64 / 100.0 - 5.0));
                    }
                }
            }
            Csr::from_triplets(30, 30, &t)
        };
        let (a, b, c, d) = (random(60), random(60), random(10), random(10));
        for pairs in [vec![(&a, &b), (&c, &d)], vec![(&c, &d)]] {
            let want = pairs
                .iter()
                .map(|(x, y)| x.matmul(y))
                .reduce(|p, q| p.add(1.0, &q, 1.0))
                .unwrap();
            let got = Csr::sum_of_products(&pairs);
            let (w, g) = (want.to_dense(), got.to_dense());
            let err = w
                .iter()
                .zip(&g)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max);
            assert!(err < 1e-12, "{err}");
            assert!((0..30).all(|i| got.row(i).0.windows(2).all(|p| p[0] < p[1])));
        }
    }

    fn example() -> Csr {
        // [[1, 0, 2], [0, 0, 0], [3, 4, 0]]
        Csr::from_triplets(
            3,
            3,
            &[
                (0, 2, 2.0),
                (2, 1, 4.0),
                (0, 0, 1.0),
                (2, 0, 1.0),
                (2, 0, 2.0),
            ],
        )
    }

    #[test]
    fn triplets_sum_duplicates_and_sort() {
        let a = example();
        assert_eq!(a.indptr, vec![0, 2, 2, 4]);
        assert_eq!(a.indices, vec![0, 2, 0, 1]);
        assert_eq!(a.data, vec![1.0, 2.0, 3.0, 4.0]);
    }

    #[test]
    fn matvec_transpose_matmul_agree_with_dense() {
        let a = example();
        let d = a.to_dense();
        let x = [1.0, -2.0, 0.5];
        let y = a.matvec(&x);
        for i in 0..3 {
            let e: f64 = (0..3).map(|j| d[i * 3 + j] * x[j]).sum();
            assert_eq!(y[i], e);
        }
        let t = a.transpose().to_dense();
        for i in 0..3 {
            for j in 0..3 {
                assert_eq!(t[i * 3 + j], d[j * 3 + i]);
            }
        }
        let p = a.matmul(&a.transpose()).to_dense();
        for i in 0..3 {
            for j in 0..3 {
                let e: f64 = (0..3).map(|k| d[i * 3 + k] * d[j * 3 + k]).sum();
                assert_eq!(p[i * 3 + j], e);
            }
        }
        let s = a
            .add(2.0, &Csr::diagonal(&[1.0, 1.0, 1.0]), -1.0)
            .to_dense();
        for i in 0..3 {
            for j in 0..3 {
                assert_eq!(
                    s[i * 3 + j],
                    2.0 * d[i * 3 + j] - f64::from(u8::from(i == j))
                );
            }
        }
    }

    #[test]
    fn row_pieces_equal_the_triplet_assembly_with_and_without_spill() {
        // rows of 1..60 distinct columns in scrambled order, every entry pushed twice
        // through a StackRow of 8 (rows beyond 8 spill), across several pieces
        let n = 2 * ROW_CHUNK + 5;
        let cols_of =
            |i: usize| -> Vec<usize> { (0..1 + i % 60).map(|k| (i * 7 + k * 31) % n).collect() };
        let val = |i: usize, c: usize| ((i * 13 + c * 5) % 17) as f64 - 8.0;
        let pieces = RowPieces::build(
            n,
            n,
            |lo, hi| hi - lo,
            |i, spill, cols, vals| {
                let mut acc = StackRow::<8>::default();
                for pass in 0..2 {
                    for &c in cols_of(i).iter().rev().skip(pass) {
                        acc.add(c, val(i, c), spill);
                    }
                }
                acc.finish_into(spill, cols, vals);
            },
        );
        let mut trip = Vec::new();
        for i in 0..n {
            for pass in 0..2 {
                for &c in cols_of(i).iter().rev().skip(pass) {
                    trip.push((i, c, val(i, c)));
                }
            }
        }
        let want = Csr::from_triplets(n, n, &trip);
        for i in [0, 7, 8, 9, 59, ROW_CHUNK - 1, ROW_CHUNK, n - 1] {
            let (c, v) = pieces.row(i);
            let mut got: Vec<(usize, f64)> = c
                .iter()
                .map(|&c| c as usize)
                .zip(v.iter().copied())
                .collect();
            got.sort_by_key(|e| e.0);
            let (wc, wv) = want.row(i);
            assert_eq!(got.iter().map(|e| e.0).collect::<Vec<_>>(), wc, "row {i}");
            assert_eq!(got.iter().map(|e| e.1).collect::<Vec<_>>(), wv, "row {i}");
        }
        assert_eq!(pieces.into_csr(n), want);
    }

    #[test]
    fn many_rows_cross_chunk_boundaries() {
        let n = 3 * ROW_CHUNK + 7;
        let a = Csr::from_row_fn(n, n, |i, b| {
            b.push((i + 1) % n, 1.0);
            b.push(i, 2.0);
            b.push((i + 1) % n, 1.0);
        });
        assert_eq!(a.nnz(), 2 * n);
        let y = a.matvec(&vec![1.0; n]);
        assert!(y.iter().all(|&v| v == 4.0));
    }
}
