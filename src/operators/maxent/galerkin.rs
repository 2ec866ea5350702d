//! The SME-Galerkin Laplacian, assembled in one pass (beyond the document, its §8.2).
//!
//! With the SME shape functions `s_a` and their gradients at the quadrature points `q`
//! (every particle whose SME problem is solvable) and weights `w_q`,
//!
//! ```text
//! K_ab = −Σ_q w_q ∇s_a(x_q)·∇s_b(x_q),    m_a = Σ_q w_q s_a(x_q),    L = diag(1/m) K,
//! ```
//!
//! i.e. `K = −Σ_i G_iᵀ W G_i` and `m = Vᵀ w` for the gradient and value matrices
//! `G_i[q, a] = ∂_i s_a(x_q)`, `V[q, a] = s_a(x_q)`. Row `a` of `K` is accumulated by
//! Gustavson's method: for every `q` in column `a` of `G` (the transpose, built once by
//! a counting sort) and every `b` in row `q`, `w_q (Σ_i G_i[q,a] G_i[q,b])` is added to a
//! dense accumulator at `b`. Work and memory are `O(Σ_q n_q²)`, linear in `N`.
//!
//! Locality: rows, columns and the accumulator use the kd-tree's leaf labels, so the
//! entries a row touches lie close together in memory; `K` is relabelled to the caller's
//! labels (rows sorted) in one pass at the end.
//!
//! Memory: `K` has ~280 entries per row against ~54 for `G`, so its copies dominate, and
//! every fresh 4 KB page costs a fault (several µs each on a virtual machine: at 3·10⁵
//! particles they took a third of the run). The rows stay in the chunks they are
//! computed in (`u32` columns) and go straight to the caller's labels
//! ([`Relabel::rows_to_user`]), with no flat copy in between; the shape functions are
//! freed once copied into `G`, and `G` and its transpose before that last pass.
//!
//! Exact symmetry: the term for `(a, b)` is `w_q · Σ_i x_i y_i` with `x = G[q,a]`,
//! `y = G[q,b]`; products commute exactly, so it equals the term for `(b, a)`, and both
//! entries sum the same `q` in the same (increasing) order. `K = Kᵀ` bit for bit, with no
//! symmetrisation pass.
//!
//! Default weights: the lumped masses of the Delaunay P1 mesh (the integrals of the hat
//! functions, a partition of unity on the hull; `fem::Mesh::lumped_mass`).

use rayon::prelude::*;

use super::{from_particles, Derivs, MaxEntParams, Method, NodeReport, ShapeFunctions, Status};
use crate::linalg::sparse::{split_at_bounds, Csr, RowPieces};
use crate::operators::fem::Mesh;
use crate::particles::relabel::Relabel;
use crate::particles::ParticleSet;
use crate::{Error, Result};

/// Rows of `K` per parallel work item.
const ROW_CHUNK: usize = 512;

/// The SME-Galerkin Laplacian and its parts.
#[derive(Clone, Debug, PartialEq)]
pub struct GalerkinLaplacian {
    /// `L = diag(1/m) K` at the rows `rows` (`len(rows) × N`); rows of nodes with zero
    /// lumped mass are empty.
    pub matrix: Csr,
    /// `K`, `N × N`, symmetric bit for bit, negative semi-definite.
    pub stiffness: Csr,
    /// Lumped masses `m`, `(N,)`.
    pub mass: Vec<f64>,
    /// The particle of each row of `matrix`.
    pub rows: Vec<usize>,
    /// Particles of `rows` with zero lumped mass (no quadrature support): empty rows.
    pub failed: Vec<usize>,
    /// The shape functions' report at every particle (the quadrature points).
    pub quadrature: NodeReport,
}

impl GalerkinLaplacian {
    /// `Ok` if every row has quadrature support, else [`Error::Infeasible`].
    ///
    /// # Errors
    /// [`Error::Infeasible`] naming the rows with zero lumped mass.
    pub fn check(&self) -> Result<()> {
        if self.failed.is_empty() {
            return Ok(());
        }
        let more = if self.failed.len() > 20 {
            format!(" and {} more", self.failed.len() - 20)
        } else {
            String::new()
        };
        Err(Error::Infeasible {
            message: format!(
                "max-ent (sme-galerkin): {} node(s) {:?}{more} have no quadrature support \
                 (zero lumped mass: no solvable particle has them as a neighbour); pass \
                 on_failure='drop' to continue without them",
                self.failed.len(),
                &self.failed[..self.failed.len().min(20)]
            ),
            status: vec![Status::Infeasible.code(); self.failed.len()],
            nodes: self.failed.clone(),
        })
    }
}

/// The default quadrature weights: lumped P1 masses on the Delaunay mesh (1D: half the
/// distance between the two neighbours).
///
/// # Errors
/// As [`Mesh::delaunay`] / [`Mesh::from_nodes_1d`]; [`Error::InvalidInput`] for `D > 2`.
pub fn hat_weights<const D: usize>(points: &[[f64; D]]) -> Result<Vec<f64>> {
    match D {
        1 => {
            let x: Vec<f64> = points.iter().map(|p| p[0]).collect();
            Ok(Mesh::from_nodes_1d(&x)?.lumped_mass())
        }
        2 => {
            let p: Vec<[f64; 2]> = points.iter().map(|p| [p[0], p[1]]).collect();
            Ok(Mesh::delaunay(&p)?.lumped_mass())
        }
        _ => Err(Error::InvalidInput(format!(
            "default SME-Galerkin weights need d <= 2 (got {D}): pass weights"
        ))),
    }
}

/// The SME-Galerkin Laplacian of the particle set at the rows `at` (all particles if
/// `None`), quadrature at every particle with weights `weights` (default
/// [`hat_weights`]); the shape functions are those of [`from_particles`] with
/// `params` (method forced to SME).
///
/// # Errors
/// As [`from_particles`]; [`Error::InvalidInput`] for weights that are not finite,
/// non-negative and one per particle.
pub fn galerkin_laplacian<const D: usize>(
    set: &ParticleSet<D>,
    at: Option<&[usize]>,
    weights: Option<&[f64]>,
    params: &MaxEntParams,
) -> Result<GalerkinLaplacian> {
    let n = set.len();
    if let Some(w) = weights {
        if w.len() != n || w.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err(Error::InvalidInput(format!(
                "weights must be a finite non-negative array of shape ({n},)"
            )));
        }
    }
    if let Some(at) = at {
        if let Some(k) = at.iter().position(|&b| b >= n) {
            return Err(Error::InvalidInput(format!(
                "at[{k}] = {} is out of range for {n} particles",
                at[k]
            )));
        }
    }
    let params = MaxEntParams {
        method: Method::Sme,
        ..params.clone()
    };
    let sf = from_particles(set, None, &params, Derivs::Gradient)?;
    // K_ab / m_a = Σ_q w_q ∇s_a·∇s_b / m_a scales as 1/h², as a Laplacian does
    super::engine::check_scales(&sf.h, None, super::engine::LAPLACIAN_ONLY)?;
    let ShapeFunctions {
        values,
        gradient,
        report,
        ..
    } = sf;
    let owned;
    let w: &[f64] = match weights {
        Some(w) => w,
        None => {
            owned = hat_weights(set.points())?;
            &owned
        }
    };
    let tree = set.tree()?;
    let relabel = Relabel::from_order(tree.leaf_order().to_vec());
    let grads = gradient.expect("gradient requested");
    let (stiffness, mass) = assemble::<D>(values, grads, &report, w, &relabel);
    let rows: Vec<usize> = at.map_or_else(|| (0..n).collect(), <[usize]>::to_vec);
    let failed: Vec<usize> = rows
        .iter()
        .copied()
        .filter(|&a| mass[a] <= 0.0 || mass[a].is_nan())
        .collect();
    // L = diag(1/m) K at the rows, empty where m = 0
    let mut indptr = Vec::with_capacity(rows.len() + 1);
    indptr.push(0);
    for &a in &rows {
        let len = if mass[a] > 0.0 {
            stiffness.indptr[a + 1] - stiffness.indptr[a]
        } else {
            0
        };
        indptr.push(indptr.last().copied().unwrap_or(0) + len);
    }
    let nnz = *indptr.last().unwrap_or(&0);
    let mut indices = vec![0usize; nnz];
    let mut data = vec![0.0f64; nnz];
    let bounds: Vec<usize> = (0..=rows.len().div_ceil(ROW_CHUNK))
        .map(|c| indptr[(c * ROW_CHUNK).min(rows.len())])
        .collect();
    split_at_bounds(&mut indices, &bounds)
        .into_par_iter()
        .zip(split_at_bounds(&mut data, &bounds))
        .enumerate()
        .for_each(|(c, (ci, cd))| {
            let base = bounds[c];
            for r in c * ROW_CHUNK..((c + 1) * ROW_CHUNK).min(rows.len()) {
                let a = rows[r];
                let (o, len) = (indptr[r] - base, indptr[r + 1] - indptr[r]);
                if len == 0 {
                    continue;
                }
                let (cols, vals) = stiffness.row(a);
                let inv = 1.0 / mass[a];
                ci[o..o + len].copy_from_slice(cols);
                for (d, &v) in cd[o..o + len].iter_mut().zip(vals) {
                    *d = inv * v;
                }
            }
        });
    let matrix = Csr {
        nrows: rows.len(),
        ncols: n,
        indptr,
        indices,
        data,
    };
    Ok(GalerkinLaplacian {
        matrix,
        stiffness,
        mass,
        rows,
        failed,
        quadrature: report,
    })
}

/// One quadrature row in leaf labels: columns, values, gradients.
struct Rows<const D: usize> {
    indptr: Vec<usize>,
    cols: Vec<u32>,
    vals: Vec<f64>,
    grads: Vec<[f64; D]>,
}

/// `K` (caller labels, rows sorted) and `m` from the shape functions at every particle.
fn assemble<const D: usize>(
    values: Csr,
    grads: [Csr; D],
    report: &NodeReport,
    w: &[f64],
    relabel: &Relabel,
) -> (Csr, Vec<f64>) {
    let n = values.nrows;
    // effective weights: zero where the shape functions are missing (hull nodes)
    let wq: Vec<f64> = (0..n)
        .map(|q| {
            if report.status[q].is_solved() {
                w[q]
            } else {
                0.0
            }
        })
        .collect();
    // G and V with rows and columns in leaf labels (row i is particle relabel.user(i))
    let mut indptr = Vec::with_capacity(n + 1);
    indptr.push(0usize);
    for i in 0..n {
        let q = relabel.user(i);
        let len = if wq[q] > 0.0 {
            values.indptr[q + 1] - values.indptr[q]
        } else {
            0
        };
        indptr.push(indptr[i] + len);
    }
    let nnz = indptr[n];
    let mut g = Rows::<D> {
        cols: vec![0u32; nnz],
        vals: vec![0.0; nnz],
        grads: vec![[0.0; D]; nnz],
        indptr,
    };
    {
        let bounds: Vec<usize> = (0..=n.div_ceil(ROW_CHUNK))
            .map(|c| g.indptr[(c * ROW_CHUNK).min(n)])
            .collect();
        let ip = &g.indptr;
        split_at_bounds(&mut g.cols, &bounds)
            .into_par_iter()
            .zip(split_at_bounds(&mut g.vals, &bounds))
            .zip(split_at_bounds(&mut g.grads, &bounds))
            .enumerate()
            .for_each(|(c, ((cc, cv), cg))| {
                let base = bounds[c];
                for i in c * ROW_CHUNK..((c + 1) * ROW_CHUNK).min(n) {
                    let (o, len) = (ip[i] - base, ip[i + 1] - ip[i]);
                    if len == 0 {
                        continue;
                    }
                    let q = relabel.user(i);
                    let s = values.indptr[q];
                    for k in 0..len {
                        // internal labels fit u32: a particle set has < 2^32 points
                        cc[o + k] = relabel.internal(values.indices[s + k]) as u32;
                        cv[o + k] = values.data[s + k];
                        cg[o + k] = std::array::from_fn(|d| grads[d].data[s + k]);
                    }
                }
            });
    }
    // the shape functions are in g now: free them before the product's memory is touched
    drop((values, grads));
    // the transpose: for every column a, the rows q (increasing) and the entries
    let mut t_ptr = vec![0usize; n + 1];
    for &a in &g.cols {
        t_ptr[a as usize + 1] += 1;
    }
    for a in 0..n {
        t_ptr[a + 1] += t_ptr[a];
    }
    let mut t_row = vec![0u32; nnz];
    let mut t_ent = vec![0usize; nnz]; // position of the entry in g
    {
        let mut next = t_ptr.clone();
        for i in 0..n {
            for e in g.indptr[i]..g.indptr[i + 1] {
                let a = g.cols[e] as usize;
                t_row[next[a]] = i as u32;
                t_ent[next[a]] = e;
                next[a] += 1;
            }
        }
    }
    let wi: Vec<f64> = (0..n).map(|i| wq[relabel.user(i)]).collect();
    // mass in leaf labels: m_a = Σ_q w_q s_a(x_q), q increasing
    let mass_in: Vec<f64> = (0..n)
        .into_par_iter()
        .map(|a| {
            (t_ptr[a]..t_ptr[a + 1])
                .map(|k| wi[t_row[k] as usize] * g.vals[t_ent[k]])
                .sum()
        })
        .collect();
    // K rows by Gustavson with a dense accumulator (leaf labels), kept in the pieces they
    // are computed in (columns in first-touch order: the relabelling sorts them)
    let parts = RowPieces::build_with(
        n,
        n,
        || (vec![0.0f64; n], vec![u32::MAX; n], Vec::<u32>::new()),
        |_, _| 0,
        |(acc, mark, touched), a, _spill, cols, vals| {
            touched.clear();
            for k in t_ptr[a]..t_ptr[a + 1] {
                let q = t_row[k] as usize;
                let ga = g.grads[t_ent[k]];
                let wqa = wi[q];
                for e in g.indptr[q]..g.indptr[q + 1] {
                    let b = g.cols[e] as usize;
                    let gb = &g.grads[e];
                    let mut dot = 0.0;
                    for d in 0..D {
                        dot += ga[d] * gb[d];
                    }
                    if mark[b] != a as u32 {
                        mark[b] = a as u32;
                        acc[b] = 0.0;
                        touched.push(b as u32);
                    }
                    acc[b] += wqa * dot;
                }
            }
            cols.extend_from_slice(touched);
            vals.extend(touched.iter().map(|&b| -acc[b as usize]));
        },
    );
    drop((g, t_row, t_ent, wi));
    let k = relabel.rows_to_user(|i| parts.row(i), None);
    drop(parts);
    (k, relabel.scatter(&mass_in))
}
