//! The SME viscous Laplacian of the Voronoi scheme, rebuilt at every evaluation.
//!
//! Row `a` (a fluid particle) is the second-order max-ent Laplacian at `r_a`
//! (`Σ_b ∇²s_b(r_a) f_b`, [`crate::operators::maxent`], library defaults: `g* = 0.25`,
//! adaptive gap, re-solves of ill-conditioned nodes) built from `a` itself and every
//! fluid particle `b` within the kernel support of the run, at the minimum-image offset
//! `r_b − r_a`, plus the wall particles of the support that are Delaunay neighbours of a
//! fluid particle (the first wall layer); `h_a` is the distance to the 6th nearest of
//! them (the document's rule, §7.2.3). On a lattice at the Voronoi scheme's
//! `h = 1.3 Δx` the support `2.6 Δx` holds 20 neighbours, a cutoff of `1.84 h_a`: enough
//! for SME, whose Laplacian reproduces quadratics exactly on any neighbourhood that
//! surrounds the node.
//!
//! Why only the first wall layer: a wall shows the no-slip velocity
//! `ṽ_w = 2v_w − Σ_f v_f W_wf / Σ_f W_wf` ([`super::super::walls`]), the mirror image of
//! the fluid next to it only for the layer at the wall; a deeper layer averages the
//! same fluid and shows about the same `ṽ_w`, where a mirror of a shear flow
//! `v = γ y` would need `−γ d` at depth `d`. The FEM weights only ever reach the first
//! layer (its Delaunay neighbours); SME rows over every wall particle of the support
//! made the wall friction wrong (Poiseuille, 20 across: 2.2 % against FEM's 0.062 %;
//! hydrostatic tank 1.6 % against 0.69 %), and rows over the fluid alone put a node next
//! to a wall outside the hull of its neighbours, so it keeps the FEM weights (exact for
//! Poiseuille), but the dam break at 40 across broke down (its front jumped to
//! Z/a = 3.29 at T = 2, FEM's 2.32; presumably barely surrounded rows in the thin sheet
//! along the floor). With the first layer: 0.062 %, 0.43 %, and at 40 across a
//! dam-break front within 0.07 a of FEM's (docs/simulation.md).
//!
//! The viscous term takes the FEM form of the scheme with `w_ab = V_a L_ab`:
//! `m_a dv_a/dt = ν Σ_b ρ̄_ab V_a L_ab (ṽ_b − v_a)`, i.e. `ν (ρ̄_ab/ρ_a) L_ab` for the
//! summation density. The rows are not symmetric (`V_a L_ab ≠ V_b L_ba` off a lattice),
//! so unlike the FEM and covolume weights these forces do not cancel pairwise: linear
//! momentum is conserved only up to the consistency error of the operator.
//!
//! A node with no SME solution — a free-surface particle lies outside the hull of its
//! neighbours, as does a splash with fewer than 6 neighbours (then `h_a` is the support
//! radius and the solve fails at once) — keeps the FEM weights of the current
//! triangulation. So do two kinds of solved rows that an explicit time step cannot
//! carry: a node whose every solution is ill-conditioned ([`Status::IllConditioned`]: a
//! particle just inside the hull of its neighbours, whose weights reach far beyond
//! `1/h²`), and a row with `L_aa ≥ 0`, which would anti-diffuse the node's own velocity
//! (`dv_a/dt ∋ ν L_aa v_a` grows at any time step). Such rows appear near a free
//! surface: in the dam break at 40 across a, the first has `h² L_aa = +1.5` at t = 0,
//! and with it the run blew up (a particle shot out of the tank at T ≈ 1.3, measured
//! when the rows took every wall particle of the support; the first wall layer keeps
//! that row, as the lattice-column test shows); without it the run reaches T = 2.5.
//! [`crate::sim::Simulation::viscous_fallbacks`] counts the rows that fall back.

use rayon::prelude::*;

use super::super::Ctx;
use crate::linalg::sparse::split_at_bounds;
use crate::operators::maxent::{laplacian_from_offsets, LaplacianOperator, MaxEntParams, Status};
use crate::Result;

/// Rows per parallel block when the neighbourhoods are gathered.
const BLOCK: usize = 256;

/// `h_a` is the distance to this nearest other particle of the neighbourhood.
const H_NEIGHBOUR: usize = crate::operators::maxent::H_NEIGHBOUR;

/// The SME rows of the fluid particles at the current positions (see the module docs).
#[derive(Debug, Default)]
pub(super) struct SmeRows {
    params: MaxEntParams,
    /// Row of each particle (`usize::MAX` for walls).
    row: Vec<usize>,
    /// The particle of each row.
    node: Vec<usize>,
    ptr: Vec<usize>,
    off: Vec<[f64; 2]>,
    col: Vec<u32>,
    h: Vec<f64>,
    op: Option<LaplacianOperator>,
    /// Whether row `r` is used: solved, not [`Status::IllConditioned`], and `L_aa < 0`.
    ok: Vec<bool>,
    /// Whether a particle may enter the rows: fluid, or a wall of the first layer.
    member: Vec<bool>,
    fallbacks: usize,
}

impl SmeRows {
    /// Rebuild every fluid row at the positions of `ctx`; `(ptr, nbr)` are the rows of
    /// the current triangulation (`nbr[ptr[a]..ptr[a + 1]]` the Delaunay neighbours of
    /// `a`), which tell the first wall layer.
    ///
    /// # Errors
    /// From [`laplacian_from_offsets`] (non-finite positions).
    pub(super) fn update<const D: usize>(
        &mut self,
        ctx: &Ctx<'_, D>,
        fluid: &[bool],
        (ptr, nbr): (&[usize], &[u32]),
    ) -> Result<()> {
        let n = fluid.len();
        self.row.clear();
        self.row.resize(n, usize::MAX);
        self.node.clear();
        self.member.clear();
        self.member.extend_from_slice(fluid);
        for a in (0..n).filter(|&a| fluid[a]) {
            self.row[a] = self.node.len();
            self.node.push(a);
            for &b in &nbr[ptr[a]..ptr[a + 1]] {
                self.member[b as usize] = true;
            }
        }
        let m = self.node.len();
        let (node, member) = (&self.node, &self.member);
        let pairs = |a: usize| ctx.pairs(a).filter(|&(b, _, _)| member[b]);
        let counts: Vec<usize> = node
            .par_iter()
            .with_min_len(BLOCK)
            .map(|&a| 1 + pairs(a).count())
            .collect();
        self.ptr.clear();
        self.ptr.push(0);
        let mut acc = 0;
        for c in &counts {
            acc += c;
            self.ptr.push(acc);
        }
        self.off.resize(acc, [0.0; 2]);
        self.col.resize(acc, 0);
        self.h.resize(m, 0.0);
        let bounds: Vec<usize> = (0..=m.div_ceil(BLOCK))
            .map(|b| self.ptr[(b * BLOCK).min(m)])
            .collect();
        let ptr = &self.ptr;
        let support = ctx.kernel.radius2().sqrt();
        split_at_bounds(&mut self.off, &bounds)
            .into_par_iter()
            .zip(split_at_bounds(&mut self.col, &bounds))
            .zip(self.h.par_chunks_mut(BLOCK))
            .enumerate()
            .for_each_init(Vec::new, |r2s, (blk, ((off, col), h))| {
                let base = bounds[blk];
                for (i, hr) in h.iter_mut().enumerate() {
                    let r = blk * BLOCK + i;
                    let a = node[r];
                    let (lo, hi) = (ptr[r] - base, ptr[r + 1] - base);
                    off[lo] = [0.0; 2];
                    // particle indices fit u32 (the Verlet lists store them so)
                    col[lo] = a as u32;
                    r2s.clear();
                    for (k, (b, dx, r2)) in (lo + 1..hi).zip(pairs(a)) {
                        off[k] = [-dx[0], -dx[1]];
                        col[k] = b as u32;
                        r2s.push(r2);
                    }
                    *hr = if r2s.len() >= H_NEIGHBOUR {
                        let (_, &mut r2, _) =
                            r2s.select_nth_unstable_by(H_NEIGHBOUR - 1, f64::total_cmp);
                        r2.sqrt()
                    } else {
                        support
                    };
                }
            });
        let op = laplacian_from_offsets(&self.off, &self.ptr, &self.h, &self.params)?;
        self.ok.clear();
        let ptr = &self.ptr;
        self.ok
            .extend(op.report.status.iter().enumerate().map(|(r, s)| {
                // the self weight L_aa: the entry of the row's first offset, a itself
                let (cols, l) = op.matrix.row(r);
                let diag = cols.iter().position(|&k| k == ptr[r]).map(|k| l[k]);
                matches!(s, Status::Solved | Status::Resolved) && diag.is_some_and(|d| d < 0.0)
            }));
        self.fallbacks = self.ok.iter().filter(|&&ok| !ok).count();
        self.op = Some(op);
        Ok(())
    }

    /// Row of fluid particle `a` of the last [`SmeRows::update`] as (particle `b`,
    /// `L_ab`) pairs, `a` itself included; `None` if the node has no usable SME row.
    pub(super) fn row(&self, a: usize) -> Option<impl Iterator<Item = (usize, f64)> + '_> {
        let op = self.op.as_ref()?;
        let r = self.row[a];
        let (cols, l) = op.matrix.row(r);
        self.ok[r].then(|| cols.iter().zip(l).map(|(&k, &w)| (self.col[k] as usize, w)))
    }

    /// Fluid rows of the last update without a usable SME row (they keep the FEM weights).
    pub(super) fn fallbacks(&self) -> usize {
        self.fallbacks
    }
}
