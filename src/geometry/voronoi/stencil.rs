//! The sparsity pattern shared by every operator built on one dual: row `a` holds `a` and
//! the particles it shares a face of positive length with (sorted, unique). Operators fill
//! their values straight into the pattern, in parallel over rows. There is no per-row sort
//! and no concatenation, unlike a generic row builder.

use rayon::prelude::*;

use super::{Dual, NONE};
use crate::linalg::sparse::split_at_bounds;
use crate::linalg::sparse::Csr;

/// Rows per parallel work item.
const CHUNK: usize = 1024;

/// CSR pattern plus, for every cell face (in `cell_faces` order), the position of its
/// neighbour's column, and for every row the position of the diagonal.
#[derive(Debug)]
pub(crate) struct Stencil {
    indptr: Vec<usize>,
    indices: Vec<usize>,
    /// Position in `indices` of the face's neighbour (`NONE` for faces of zero length).
    pos: Vec<usize>,
    /// Position in `indices` of the diagonal entry of each row.
    diag: Vec<usize>,
    bounds: Vec<usize>,
}

impl Stencil {
    pub(crate) fn new(d: &Dual) -> Self {
        let n = d.n;
        let nb = |f: usize| {
            let cf = d.cell_faces[f];
            let [p, q] = d.edges[cf.edge];
            if d.face_lengths[cf.edge] > 0.0 {
                Some(if cf.reversed { p } else { q })
            } else {
                None
            }
        };
        // row lengths: the diagonal and the distinct neighbours (a self-edge adds nothing)
        let len: Vec<usize> = (0..n)
            .into_par_iter()
            .map_init(Vec::new, |cols: &mut Vec<usize>, a| {
                cols.clear();
                cols.push(a);
                for f in d.cell_ptr[a]..d.cell_ptr[a + 1] {
                    if let Some(b) = nb(f) {
                        if !cols.contains(&b) {
                            cols.push(b);
                        }
                    }
                }
                cols.len()
            })
            .collect();
        let mut indptr = Vec::with_capacity(n + 1);
        indptr.push(0);
        for l in &len {
            indptr.push(indptr.last().unwrap() + l);
        }
        let mut indices = vec![0usize; indptr[n]];
        let mut pos = vec![NONE; d.cell_faces.len()];
        let mut diag = vec![0usize; n];
        let bounds: Vec<usize> = (0..=n.div_ceil(CHUNK))
            .map(|c| indptr[(c * CHUNK).min(n)])
            .collect();
        let fbounds: Vec<usize> = (0..=n.div_ceil(CHUNK))
            .map(|c| d.cell_ptr[(c * CHUNK).min(n)])
            .collect();
        let idx = split_at_bounds(&mut indices, &bounds);
        let ps = split_at_bounds(&mut pos, &fbounds);
        idx.into_par_iter()
            .zip(ps)
            .zip(diag.par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(|(c, ((idx, ps), dg))| {
                let (base, fbase) = (bounds[c], fbounds[c]);
                for (x, a) in (c * CHUNK..((c + 1) * CHUNK).min(n)).enumerate() {
                    let row = &mut idx[indptr[a] - base..indptr[a + 1] - base];
                    let mut m = 0;
                    let mut push = |v: usize, row: &mut [usize]| {
                        if !row[..m].contains(&v) {
                            row[m] = v;
                            m += 1;
                        }
                    };
                    push(a, row);
                    for f in d.cell_ptr[a]..d.cell_ptr[a + 1] {
                        if let Some(b) = nb(f) {
                            push(b, row);
                        }
                    }
                    debug_assert_eq!(m, row.len());
                    row.sort_unstable();
                    dg[x] = indptr[a] + row.binary_search(&a).unwrap_or(0);
                    for f in d.cell_ptr[a]..d.cell_ptr[a + 1] {
                        if let Some(b) = nb(f) {
                            ps[f - fbase] = indptr[a] + row.binary_search(&b).unwrap_or(0);
                        }
                    }
                }
            });
        Stencil {
            indptr,
            indices,
            pos,
            diag,
            bounds,
        }
    }

    /// The operator whose row `a` is `Σ_faces w (e_b − e_a)` with `w = weight(a, face)`,
    /// i.e. `(L f)_a = Σ_b w_ab (f_b − f_a)`.
    pub(crate) fn difference<W>(&self, d: &Dual, weight: W) -> Csr
    where
        W: Fn(usize, &super::FaceView) -> f64 + Sync,
    {
        self.fill(d, |a, f, data, pos, diag| {
            let w = weight(a, f);
            data[pos] += w;
            data[diag] -= w;
        })
    }

    /// Generic fill: `visit(a, face, data_of_row_chunk, neighbour_pos, diag_pos)` for every
    /// face of positive length; positions are relative to the chunk's data slice.
    pub(crate) fn fill<V>(&self, d: &Dual, visit: V) -> Csr
    where
        V: Fn(usize, &super::FaceView, &mut [f64], usize, usize) + Sync,
    {
        let n = d.n;
        let mut data = vec![0.0; self.indices.len()];
        let parts = split_at_bounds(&mut data, &self.bounds);
        parts.into_par_iter().enumerate().for_each(|(c, data)| {
            let base = self.bounds[c];
            for a in c * CHUNK..((c + 1) * CHUNK).min(n) {
                let dg = self.diag[a] - base;
                for (k, f) in d.faces_of(a).enumerate() {
                    let p = self.pos[d.cell_ptr[a] + k];
                    if p != NONE {
                        visit(a, &f, data, p - base, dg);
                    }
                }
            }
        });
        Csr {
            nrows: n,
            ncols: n,
            indptr: self.indptr.clone(),
            indices: self.indices.clone(),
            data,
        }
    }
}
