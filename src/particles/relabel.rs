//! Spatial relabelling of nodes, for cache locality.
//!
//! An operator row reads the data of its node's neighbours (triangles, coordinates,
//! masses). When the particles arrive in random order, neighbours in space are far apart
//! in memory and every row costs a handful of cache misses; at 1e6 particles that doubles
//! the assembly time and makes it grow faster than `N`. Builders therefore work on
//! *internal* labels along the Hilbert curve ([`crate::geometry::delaunay::hilbert::hilbert_order`]) and
//! translate to the caller's labels at the boundary: inputs indexed by node are gathered
//! ([`Relabel::gather`]), vectors and matrices are scattered back ([`Relabel::scatter`],
//! [`Relabel::csr_to_user`]). The translation is one pass over the output.
//!
//! Convention: internal node `i` is user node `order[i]`, and `rank[order[i]] = i`.

use rayon::prelude::*;

use crate::geometry::kdtree::NeighbourIndex;
use crate::linalg::sparse::{sort_pairs, split_at_bounds, Csr};

/// Rows per parallel work item of [`Relabel::csr_to_user`].
const ROW_CHUNK: usize = 4096;

/// Rows whose first loads are issued together in [`Relabel::csr_to_user`].
const TOUCH: usize = 16;

/// A permutation between internal (spatially ordered) and user node labels.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Relabel {
    /// Internal node `i` is user node `order[i]`.
    order: Vec<usize>,
    /// User node `u` is internal node `rank[u]`.
    rank: Vec<usize>,
}

impl Relabel {
    /// The relabelling given by `order` (internal `i` is user `order[i]`).
    ///
    /// # Panics
    /// If `order` is not a permutation of `0..order.len()`.
    #[must_use]
    pub fn from_order(order: Vec<usize>) -> Self {
        let n = order.len();
        let mut rank = vec![usize::MAX; n];
        for (i, &u) in order.iter().enumerate() {
            assert!(u < n && rank[u] == usize::MAX, "not a permutation");
            rank[u] = i;
        }
        Self { order, rank }
    }

    /// Internal labels along the Hilbert curve of the (finite) `points`.
    #[must_use]
    pub fn hilbert(points: &[[f64; 2]]) -> Self {
        let order = crate::geometry::delaunay::hilbert::hilbert_order(points)
            .into_iter()
            .map(|i| i as usize)
            .collect();
        Self::from_order(order)
    }

    /// Number of nodes.
    #[must_use]
    pub fn len(&self) -> usize {
        self.order.len()
    }

    /// Whether there are no nodes.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.order.is_empty()
    }

    /// User label of internal node `i`.
    #[inline]
    #[must_use]
    pub fn user(&self, i: usize) -> usize {
        self.order[i]
    }

    /// Internal label of user node `u`.
    #[inline]
    #[must_use]
    pub fn internal(&self, u: usize) -> usize {
        self.rank[u]
    }

    /// Per-node data from user to internal order: `out[i] = user[order[i]]`.
    #[must_use]
    pub fn gather<T: Copy + Send + Sync>(&self, user: &[T]) -> Vec<T> {
        self.order.par_iter().map(|&u| user[u]).collect()
    }

    /// Per-node data from internal to user order: `out[u] = internal[rank[u]]`.
    #[must_use]
    pub fn scatter<T: Copy + Send + Sync>(&self, internal: &[T]) -> Vec<T> {
        self.rank.par_iter().map(|&i| internal[i]).collect()
    }

    /// A square matrix on internal labels, relabelled to user labels on both sides:
    /// `out[order[i], order[j]] = a[i, j]`, columns sorted within each row.
    ///
    /// # Panics
    /// If `a` is not `n × n` for the `n` nodes of the relabelling.
    #[must_use]
    pub fn csr_to_user(&self, a: &Csr) -> Csr {
        assert!(a.ncols == self.len(), "csr_to_user: shape mismatch");
        self.parts_to_user(&a.indptr, &a.indices, &a.data, None)
    }

    /// [`Relabel::csr_to_user`] of the square matrix `(indptr, indices, data)`, with the
    /// user rows where `empty[u]` is true left empty.
    ///
    /// # Panics
    /// If the matrix or the mask does not have one row per node.
    #[must_use]
    pub fn parts_to_user(
        &self,
        indptr: &[usize],
        indices: &[usize],
        data: &[f64],
        empty: Option<&[bool]>,
    ) -> Csr {
        let n = self.len();
        assert_eq!(indptr.len(), n + 1, "parts_to_user: shape mismatch");
        self.rows_to_user(
            |i| {
                let (s, e) = (indptr[i], indptr[i + 1]);
                (&indices[s..e], &data[s..e])
            },
            empty,
        )
    }

    /// [`Relabel::parts_to_user`] of the square matrix whose internal row `i` is
    /// `row(i)` (columns of any [`NeighbourIndex`] type, values), e.g. rows kept in the pieces
    /// they were computed in: no flat copy of the matrix is needed first.
    ///
    /// # Panics
    /// If the mask does not have one entry per node.
    #[must_use]
    pub(crate) fn rows_to_user<'a, T, F>(&self, row: F, empty: Option<&[bool]>) -> Csr
    where
        T: NeighbourIndex + 'a,
        F: Fn(usize) -> (&'a [T], &'a [f64]) + Sync,
    {
        let n = self.len();
        assert!(
            empty.is_none_or(|e| e.len() == n),
            "rows_to_user: mask length"
        );
        // The source row of every user row: independent random reads, so many are in
        // flight at once; the copy below then reads each source row without a dependent
        // lookup first.
        let src: Vec<(&[T], &[f64])> = self
            .rank
            .par_iter()
            .enumerate()
            .map(|(u, &i)| {
                if empty.is_some_and(|e| e[u]) {
                    (&[][..], &[][..])
                } else {
                    row(i)
                }
            })
            .collect();
        let mut out_ptr = Vec::with_capacity(n + 1);
        out_ptr.push(0usize);
        let mut acc = 0;
        for (cols, _) in &src {
            acc += cols.len();
            out_ptr.push(acc);
        }
        let mut out_idx = vec![0usize; acc];
        let mut out_val = vec![0.0f64; acc];
        let bounds: Vec<usize> = (0..=n.div_ceil(ROW_CHUNK))
            .map(|c| out_ptr[(c * ROW_CHUNK).min(n)])
            .collect();
        split_at_bounds(&mut out_idx, &bounds)
            .into_par_iter()
            .zip(split_at_bounds(&mut out_val, &bounds))
            .enumerate()
            .for_each(|(c, (ci, cd))| {
                let (u0, u1) = (c * ROW_CHUNK, ((c + 1) * ROW_CHUNK).min(n));
                let base = bounds[c];
                let mut scratch: Vec<(usize, f64)> = Vec::new();
                for b0 in (u0..u1).step_by(TOUCH) {
                    let b1 = (b0 + TOUCH).min(u1);
                    // Load the first entry of the next rows first: the loads are
                    // independent, so their cache misses overlap instead of queueing
                    // behind each row's work.
                    let mut touch = 0usize;
                    for &(cols, vals) in &src[b0..b1] {
                        if let (Some(c), Some(v)) = (cols.first(), vals.first()) {
                            touch ^= self.order[c.to_index()] ^ v.to_bits() as usize;
                        }
                    }
                    std::hint::black_box(touch);
                    for u in b0..b1 {
                        let (sc, sv) = src[u];
                        let len = sc.len();
                        if len == 0 {
                            continue;
                        }
                        let o = out_ptr[u] - base;
                        let (cols, vals) = (&mut ci[o..o + len], &mut cd[o..o + len]);
                        for ((c, v), (&sc, &sv)) in
                            cols.iter_mut().zip(vals.iter_mut()).zip(sc.iter().zip(sv))
                        {
                            *c = self.order[sc.to_index()];
                            *v = sv;
                        }
                        sort_pairs(cols, vals, &mut scratch);
                    }
                }
            });
        Csr {
            nrows: n,
            ncols: n,
            indptr: out_ptr,
            indices: out_idx,
            data: out_val,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csr_to_user_is_the_symmetric_permutation() {
        // a 4 × 4 matrix on internal labels, entry value 10 i + j
        let trip: Vec<(usize, usize, f64)> = [(0, 1), (0, 3), (1, 1), (2, 0), (2, 2), (3, 1)]
            .iter()
            .map(|&(i, j)| (i, j, (10 * i + j) as f64))
            .collect();
        let a = Csr::from_triplets(4, 4, &trip);
        let r = Relabel::from_order(vec![2, 0, 3, 1]);
        let b = r.csr_to_user(&a);
        let (da, db) = (a.to_dense(), b.to_dense());
        for i in 0..4 {
            for j in 0..4 {
                assert_eq!(db[r.user(i) * 4 + r.user(j)], da[i * 4 + j]);
            }
        }
        for u in 0..4 {
            let (cols, _) = b.row(u);
            assert!(cols.windows(2).all(|w| w[0] < w[1]));
        }
    }

    #[test]
    fn rows_in_pieces_with_u32_columns_equal_the_flat_matrix() {
        // a 50 x 50 matrix with rows of 0..=30 entries, kept in pieces of 7 rows with u32
        // columns (as the SME-Galerkin assembly keeps them), against the flat CSR
        let n = 50;
        let trip: Vec<(usize, usize, f64)> = (0..n)
            .flat_map(|i| (0..(i * 7) % 31).map(move |k| (i, (k * 13 + i) % n, (i * n + k) as f64)))
            .collect();
        let a = Csr::from_triplets(n, n, &trip);
        let pieces: Vec<(Vec<usize>, Vec<u32>, Vec<f64>)> = (0..n.div_ceil(7))
            .map(|c| {
                let (lo, hi) = (c * 7, ((c + 1) * 7).min(n));
                let mut ptr = vec![0];
                let (mut cols, mut vals) = (Vec::new(), Vec::new());
                for i in lo..hi {
                    let (ci, vi) = a.row(i);
                    cols.extend(ci.iter().map(|&j| j as u32));
                    vals.extend_from_slice(vi);
                    ptr.push(cols.len());
                }
                (ptr, cols, vals)
            })
            .collect();
        let r = Relabel::from_order((0..n).map(|i| (i * 17 + 3) % n).collect());
        let mut empty = vec![false; n];
        empty[4] = true;
        empty[31] = true;
        let got = r.rows_to_user(
            |i| {
                let (ptr, cols, vals) = &pieces[i / 7];
                let (s, e) = (ptr[i % 7], ptr[i % 7 + 1]);
                (&cols[s..e], &vals[s..e])
            },
            Some(&empty),
        );
        // the definition: out[order[i], order[j]] = a[i, j], rows masked empty, sorted
        let (da, db) = (a.to_dense(), got.to_dense());
        for i in 0..n {
            for j in 0..n {
                let (u, v) = (r.user(i), r.user(j));
                let want = if empty[u] { 0.0 } else { da[i * n + j] };
                assert_eq!(db[u * n + v], want, "({i}, {j})");
            }
        }
        for u in 0..n {
            assert!(got.row(u).0.windows(2).all(|w| w[0] < w[1]));
        }
        assert!(got.nnz() > 400);
    }

    #[test]
    fn csr_to_user_sorts_long_rows() {
        // a dense 40 x 40 matrix under a scrambling permutation: rows longer than the
        // insertion-sort limit
        let n = 40;
        let trip: Vec<(usize, usize, f64)> = (0..n * n)
            .map(|k| (k / n, k % n, (k as f64).sin()))
            .collect();
        let a = Csr::from_triplets(n, n, &trip);
        let r = Relabel::from_order((0..n).map(|i| (i * 17 + 5) % n).collect());
        let b = r.csr_to_user(&a);
        let (da, db) = (a.to_dense(), b.to_dense());
        for i in 0..n {
            for j in 0..n {
                assert_eq!(db[r.user(i) * n + r.user(j)], da[i * n + j]);
            }
            assert!(b.row(i).0.windows(2).all(|w| w[0] < w[1]));
        }
    }

    #[test]
    fn gather_and_scatter_are_inverse() {
        let r = Relabel::from_order(vec![3, 1, 4, 0, 2]);
        let user = [10, 11, 12, 13, 14];
        let internal = r.gather(&user);
        assert_eq!(internal, vec![13, 11, 14, 10, 12]);
        assert_eq!(r.scatter(&internal), user.to_vec());
        for u in 0..5 {
            assert_eq!(r.user(r.internal(u)), u);
        }
    }

    #[test]
    fn hilbert_labels_are_a_permutation() {
        let pts: Vec<[f64; 2]> = (0..100)
            .map(|i| [f64::from(i % 10), f64::from(i / 10)])
            .collect();
        let r = Relabel::hilbert(&pts);
        let mut seen = [false; 100];
        for i in 0..100 {
            seen[r.user(i)] = true;
        }
        assert!(seen.iter().all(|&s| s));
    }
}
