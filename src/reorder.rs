//! Spatial relabelling of nodes, for cache locality.
//!
//! An operator row reads the data of its node's neighbours (triangles, coordinates,
//! masses). When the particles arrive in random order, neighbours in space are far apart
//! in memory and every row costs a handful of cache misses; at 1e6 particles that doubles
//! the assembly time and makes it grow faster than `N`. Builders therefore work on
//! *internal* labels along the Hilbert curve ([`crate::delaunay::hilbert::hilbert_order`]) and
//! translate to the caller's labels at the boundary: inputs indexed by node are gathered
//! ([`Relabel::gather`]), vectors and matrices are scattered back ([`Relabel::scatter`],
//! [`Relabel::csr_to_user`]). The translation is one pass over the output.
//!
//! Convention: internal node `i` is user node `order[i]`, and `rank[order[i]] = i`.

use rayon::prelude::*;

use crate::sparse::Csr;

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
        let order = crate::delaunay::hilbert::hilbert_order(points)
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
        let n = self.len();
        assert!(a.nrows == n && a.ncols == n, "csr_to_user: shape mismatch");
        // Source range of every user row: independent random reads, so many are in
        // flight at once; the copy below then reads each source row without a dependent
        // lookup first.
        let src: Vec<(usize, usize)> = self
            .rank
            .par_iter()
            .map(|&i| (a.indptr[i], a.indptr[i + 1]))
            .collect();
        let mut indptr = Vec::with_capacity(n + 1);
        indptr.push(0usize);
        let mut acc = 0;
        for &(s, e) in &src {
            acc += e - s;
            indptr.push(acc);
        }
        let nnz = acc;
        let mut indices = vec![0usize; nnz];
        let mut data = vec![0.0f64; nnz];
        // disjoint output slices of ROW_CHUNK rows each
        let mut parts = Vec::with_capacity(n.div_ceil(ROW_CHUNK));
        let (mut ri, mut rd) = (indices.as_mut_slice(), data.as_mut_slice());
        for u0 in (0..n).step_by(ROW_CHUNK) {
            let u1 = (u0 + ROW_CHUNK).min(n);
            let len = indptr[u1] - indptr[u0];
            let (ci, rest_i) = std::mem::take(&mut ri).split_at_mut(len);
            let (cd, rest_d) = std::mem::take(&mut rd).split_at_mut(len);
            ri = rest_i;
            rd = rest_d;
            parts.push((u0, u1, ci, cd));
        }
        parts.into_par_iter().for_each(|(u0, u1, ci, cd)| {
            let base = indptr[u0];
            for b0 in (u0..u1).step_by(TOUCH) {
                let b1 = (b0 + TOUCH).min(u1);
                // Load the first entry of the next rows first: the loads are independent,
                // so their cache misses overlap instead of queueing behind each row's work.
                let mut touch = 0usize;
                for &(s, e) in &src[b0..b1] {
                    if s < e {
                        touch ^= self.order[a.indices[s]] ^ a.data[s].to_bits() as usize;
                    }
                }
                std::hint::black_box(touch);
                for u in b0..b1 {
                    let (s, e) = src[u];
                    let o = indptr[u] - base;
                    let (cols, vals) = (&mut ci[o..o + e - s], &mut cd[o..o + e - s]);
                    for ((c, v), (&sc, &sv)) in cols
                        .iter_mut()
                        .zip(vals.iter_mut())
                        .zip(a.indices[s..e].iter().zip(&a.data[s..e]))
                    {
                        *c = self.order[sc];
                        *v = sv;
                    }
                    sort_pairs(cols, vals);
                }
            }
        });
        Csr {
            nrows: n,
            ncols: n,
            indptr,
            indices,
            data,
        }
    }
}

/// Sort a short row by column, moving the values along (insertion sort: rows hold a few
/// dozen entries, mostly in runs that the relabelling left ordered).
fn sort_pairs(cols: &mut [usize], vals: &mut [f64]) {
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
