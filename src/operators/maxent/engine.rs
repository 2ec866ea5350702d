//! The driver: every evaluation node solved in parallel (rayon, chunks of
//! [`NODE_CHUNK`] nodes with one scratch each), with the retries of the module doc
//! ("Failures, retries and the adaptive gap"), then the rows gathered into the caller's
//! order in one pass.
//!
//! Neighbourhoods come either from given CSR lists ([`from_lists`]) or from a particle
//! set ([`from_set`]: one kd-tree for `h`, the lists and the widened neighbourhoods;
//! nodes visited in the tree's leaf order).

use std::sync::OnceLock;

use rayon::prelude::*;

use super::derivatives::{self, Output};
use super::hull::{strictly_inside, CloudHull};
use super::newton::{self, FeatureMap, LmeFeatures, Scratch, SmeFeatures, SolveInfo};
use super::{
    gap_tensor, h_1d_rule, GapMode, MaxEntParams, Method, NodeReport, Status, Surround,
    H_NEIGHBOUR, WIDEN,
};
use crate::geometry::kdtree::KdTree;
use crate::linalg::sparse::{split_at_bounds, Csr};
use crate::particles::{default_spacing_k, NeighbourLists, ParticleSet};
use crate::{Error, Result};

/// The Laplacian stream alone.
pub(crate) const LAPLACIAN_ONLY: Output = Output {
    values: false,
    gradient: false,
    hessian: false,
    laplacian: true,
};

/// Isotropic scalings `σ` of the requested gap tried by the retries of an SME node
/// (module doc).
const GAP_SCALES: [f64; 3] = [2.0, 0.5, 0.25];

/// Evaluation nodes per parallel work item.
const NODE_CHUNK: usize = 64;

/// Rows per parallel work item when the rows are put back in order.
const ROW_BLOCK: usize = 4096;

/// The evaluation rows: where they are, their `h`, their first neighbourhoods, and
/// where wider ones come from.
pub(crate) struct Rows<'a, const D: usize> {
    /// Particle positions (the columns).
    pub points: &'a [[f64; D]],
    /// Evaluation point of each row.
    pub centres: &'a [[f64; D]],
    /// `h` of each row.
    pub h: &'a [f64],
    /// Neighbours of each row (CSR, indices into `points`, sorted, no repetitions).
    pub indptr: &'a [usize],
    /// See `indptr`.
    pub indices: &'a [u32],
    /// The tree over `points` that finds wider neighbourhoods (none: no widening).
    pub tree: Option<&'a KdTree<D>>,
    /// `indices` hold the neighbours within `cutoff · h` (NaN for given lists).
    pub cutoff: f64,
    /// The order in which the rows are solved (none: `0..m`).
    pub order: Option<&'a [usize]>,
    /// The node each row stands for (reported, and named by errors).
    pub nodes: Vec<usize>,
    /// `points` are the rows' own neighbourhoods side by side ([`from_offsets`]), not
    /// one cloud: a node outside the hull of its neighbours is [`Surround::NotInside`]
    /// without a look at the hull of `points`, and gets no retries (with no other
    /// neighbourhood to try, no gap surrounds it).
    pub local: bool,
}

/// Outcome of one row, before the rows are put back in order.
#[derive(Clone, Copy)]
struct Record<const D: usize> {
    status: Status,
    iterations: u32,
    residual: f64,
    gap_scale: f64,
    gap_factor: f64,
    gap: [[f64; D]; D],
    cutoff: f64,
    kappa: f64,
    surround: Surround,
}

/// Rows solved by one work item, in the order they were solved.
struct ChunkOut<const D: usize> {
    rows: Vec<usize>,
    lens: Vec<usize>,
    cols: Vec<u32>,
    streams: Vec<Vec<f64>>,
    records: Vec<Record<D>>,
}

/// Per-thread scratch, reused for every node of a work item.
struct Thread<const D: usize, const M: usize> {
    sc: Scratch<D, M>,
    sc_lme: Scratch<D, D>,
    /// Neighbours within `WIDEN[k] · cutoff · h` (valid for the current node when
    /// `wide_ok[k]`).
    wide: [Vec<u32>; WIDEN.len()],
    wide_ok: [bool; WIDEN.len()],
    /// LME second moment per neighbourhood (`None`: not computed; `Some(None)`: LME
    /// has no solution there).
    c0: [Option<Option<[[f64; D]; D]>>; 1 + WIDEN.len()],
    found: Vec<usize>,
    plan: Vec<(usize, f64, f64)>,
    warm: Option<[f64; M]>,
}

/// Shared, read-only state of a run.
struct Ctx<'a, const D: usize, Mk> {
    rows: &'a Rows<'a, D>,
    params: &'a MaxEntParams,
    base_gap: [[f64; D]; D],
    make_fm: &'a Mk,
    /// What `derivatives` computes (the request, plus the Laplacian for `κ`).
    compute: Output,
    /// Streams stored in the result (a prefix of the computed ones).
    nstore: usize,
    sme: bool,
    adaptive: bool,
    /// Whether ill-conditioned SME nodes are re-solved.
    check: bool,
    hull: &'a OnceLock<CloudHull>,
}

/// `Σ_a s_a ŷ_a ŷ_aᵀ`.
fn second_moment<const D: usize>(y: &[[f64; D]], s: &[f64]) -> [[f64; D]; D] {
    let mut c = [[0.0; D]; D];
    for (ya, &sa) in y.iter().zip(s) {
        for k in 0..D {
            for l in 0..D {
                c[k][l] += sa * ya[k] * ya[l];
            }
        }
    }
    c
}

/// `κ = Σ_a |h² L_a| |ŷ_a|³` from the scaled Laplacian `h² L` (`Scratch::lap_xi`; module doc).
fn kappa<const D: usize>(y: &[[f64; D]], lap_xi: &[f64]) -> f64 {
    let mut k = 0.0;
    for (ya, &la) in y.iter().zip(lap_xi) {
        let r2: f64 = ya.iter().map(|v| v * v).sum();
        k += la.abs() * r2 * r2.sqrt();
    }
    k
}

impl<const D: usize, F, Mk> Ctx<'_, D, Mk>
where
    Mk: Fn(&[[f64; D]; D]) -> F + Sync,
{
    /// Solve at one neighbourhood and gap. On success the streams are in `sc.out` and
    /// `κ` (NaN unless the SME Laplacian is computed) is returned.
    fn attempt<const M: usize>(
        &self,
        sc: &mut Scratch<D, M>,
        nbrs: &[u32],
        xb: &[f64; D],
        hb: f64,
        gap: &[[f64; D]; D],
        warm: Option<&mut [f64; M]>,
    ) -> (SolveInfo, Option<f64>)
    where
        F: FeatureMap<D, M>,
    {
        let fm = (self.make_fm)(gap);
        let inv_h = 1.0 / hb;
        let pts = self.rows.points;
        sc.load(&fm, nbrs.len(), |k| {
            let xa = pts[nbrs[k] as usize];
            std::array::from_fn(|i| (xa[i] - xb[i]) * inv_h)
        });
        let (info, sol) =
            newton::solve_node(sc, self.params.tol, self.params.max_iter, warm.as_deref());
        let Some(sol) = sol else {
            return (info, None);
        };
        if let Some(w) = warm {
            *w = sol.theta.data.0[0];
        }
        derivatives::derivatives(&fm, sc, &sol, hb, self.compute);
        let k = if self.sme && self.compute.laplacian {
            kappa(&sc.y, &sc.lap_xi)
        } else {
            f64::NAN
        };
        (info, Some(k))
    }

    /// The LME second moment `C⁰` on `nbrs`, or `None` if LME has no solution there.
    fn reference(
        &self,
        sc: &mut Scratch<D, D>,
        nbrs: &[u32],
        xb: &[f64; D],
        hb: f64,
    ) -> Option<[[f64; D]; D]> {
        let lme = LmeFeatures {
            gamma: self.params.gamma,
        };
        let inv_h = 1.0 / hb;
        let pts = self.rows.points;
        sc.load(&lme, nbrs.len(), |k| {
            let xa = pts[nbrs[k] as usize];
            std::array::from_fn(|i| (xa[i] - xb[i]) * inv_h)
        });
        match newton::solve_node(sc, self.params.tol, self.params.max_iter, None) {
            (_, Some(_)) => Some(second_moment(&sc.y, &sc.e)),
            _ => None,
        }
    }

    /// Whether `xb` is strictly inside the hull of `nbrs`, and if not whether it is on
    /// (or outside) the hull of the cloud.
    fn surround(&self, nbrs: &[u32], xb: &[f64; D]) -> Surround {
        let pts = self.rows.points;
        match strictly_inside(xb, nbrs.iter().map(|&a| pts[a as usize])) {
            None => Surround::Unknown,
            Some(true) => Surround::Inside,
            Some(false) if self.rows.local => Surround::NotInside,
            Some(false) => {
                let hull = self.hull.get_or_init(|| CloudHull::new(pts));
                match hull.on_boundary(xb) {
                    Some(true) => Surround::OnHull,
                    Some(false) => Surround::NotInside,
                    None => Surround::Unknown,
                }
            }
        }
    }

    /// Make neighbourhood `nb` of the current node available in `th.wide`; `false` if
    /// it cannot be built (no tree) or equals the previous one (nothing new to try).
    fn widen<const M: usize>(
        &self,
        th: &mut Thread<D, M>,
        nb: usize,
        xb: &[f64; D],
        hb: f64,
    ) -> bool {
        let Some(tree) = self.rows.tree else {
            return false;
        };
        let k = nb - 1;
        if !th.wide_ok[k] {
            tree.within(xb, WIDEN[k] * self.rows.cutoff * hb, &mut th.found);
            th.wide[k].clear();
            // indices fit u32: the particle set holds fewer than 2^32 points
            th.wide[k].extend(th.found.iter().map(|&a| a as u32));
            th.wide_ok[k] = true;
        }
        true
    }

    /// Solve row `r` with the retries and append it to `out`.
    fn solve_row<const M: usize>(&self, th: &mut Thread<D, M>, r: usize, out: &mut ChunkOut<D>)
    where
        F: FeatureMap<D, M>,
    {
        let rows = self.rows;
        let (xb, hb) = (rows.centres[r], rows.h[r]);
        let nb0 = &rows.indices[rows.indptr[r]..rows.indptr[r + 1]];
        let base = self.base_gap;
        let record =
            |status, info: &SolveInfo, (sg, t): (f64, f64), gap, factor: f64, kappa| Record {
                status,
                iterations: info.iterations,
                residual: info.residual,
                gap_scale: t,
                gap_factor: sg,
                gap,
                cutoff: factor * rows.cutoff,
                kappa,
                surround: Surround::Unknown,
            };
        let (first, k0) = match th.warm.as_mut() {
            Some(w) => match self.attempt(&mut th.sc, nb0, &xb, hb, &base, Some(w)) {
                (_, None) => self.attempt(&mut th.sc, nb0, &xb, hb, &base, None),
                ok => ok,
            },
            None => self.attempt(&mut th.sc, nb0, &xb, hb, &base, None),
        };
        let ill = |k: f64| self.check && k > self.params.kappa_max;
        match k0 {
            Some(k) if !ill(k) || !self.adaptive => {
                let rec = record(Status::Solved, &first, (1.0, 1.0), base, 1.0, k);
                push_row(out, r, nb0, &th.sc.out[..self.nstore], rec);
                return;
            }
            None if !self.adaptive => {
                let mut rec = record(first.status, &first, (1.0, 1.0), base, 1.0, f64::NAN);
                rec.surround = self.surround(nb0, &xb);
                push_row(out, r, &[], &[], rec);
                return;
            }
            _ => {}
        }
        // ---- retries (adaptive)
        let failed_first = k0.is_none();
        if failed_first {
            let s = self.surround(nb0, &xb);
            if s == Surround::OnHull || (rows.local && s == Surround::NotInside) {
                // no neighbourhood surrounds a point on the hull of the cloud, and no gap
                // helps a point outside the hull of its only neighbourhood
                let mut rec = record(first.status, &first, (1.0, 1.0), base, 1.0, f64::NAN);
                rec.surround = s;
                push_row(out, r, &[], &[], rec);
                return;
            }
        }
        th.wide_ok = [false; WIDEN.len()];
        th.c0 = [None; 1 + WIDEN.len()];
        // the best (smallest κ) ill-conditioned attempt and its neighbourhood: its row is
        // kept if no attempt passes
        let mut best: Option<(Record<D>, usize)> = k0.map(|k| {
            (
                record(Status::IllConditioned, &first, (1.0, 1.0), base, 1.0, k),
                0,
            )
        });
        let n_nb = if rows.tree.is_some() {
            1 + WIDEN.len()
        } else {
            1
        };
        let halvings = if self.sme {
            self.params.max_gap_halvings as usize + 1
        } else {
            0
        };
        let blend_t = |k: usize| {
            if k + 1 < halvings {
                0.5f64.powi(k as i32 + 1)
            } else {
                0.0
            }
        };
        // attempts (neighbourhood, isotropic scale σ of the gap, blend t): the gap is
        // C⁰ + t (σ ĝ − C⁰); (nb, 1, 1) is the requested gap on neighbourhood nb
        th.plan.clear();
        let scales: &[f64] = if self.sme { &GAP_SCALES } else { &[] };
        if failed_first {
            for nb in 0..n_nb {
                if nb > 0 {
                    th.plan.push((nb, 1.0, 1.0));
                }
                th.plan.extend((0..halvings).map(|k| (nb, 1.0, blend_t(k))));
            }
            for nb in 0..n_nb {
                th.plan.extend(scales.iter().map(|&sg| (nb, sg, 1.0)));
            }
        } else {
            th.plan.extend((1..n_nb).map(|nb| (nb, 1.0, 1.0)));
            for nb in 0..n_nb {
                th.plan.extend(scales.iter().map(|&sg| (nb, sg, 1.0)));
            }
            for nb in 0..n_nb {
                th.plan.extend((0..halvings).map(|k| (nb, 1.0, blend_t(k))));
            }
        }
        let mut widest = 0;
        let mut skip = [false; 1 + WIDEN.len()];
        for p in 0..th.plan.len() {
            let (nb, sg, t) = th.plan[p];
            if skip[nb] {
                continue;
            }
            if nb > 0 {
                if !self.widen(th, nb, &xb, hb) {
                    skip[nb] = true;
                    continue;
                }
                let prev = if nb == 1 {
                    nb0.len()
                } else {
                    th.wide[nb - 2].len()
                };
                if th.wide[nb - 1].len() == prev {
                    // a superset of the same size: the same neighbourhood
                    skip[nb] = true;
                    continue;
                }
                widest = widest.max(nb);
            }
            let nbrs: &[u32] = if nb == 0 { nb0 } else { &th.wide[nb - 1] };
            let target: [[f64; D]; D] =
                std::array::from_fn(|k| std::array::from_fn(|l| sg * base[k][l]));
            let gap = if t == 1.0 {
                target
            } else {
                let c0 = match th.c0[nb] {
                    Some(c) => c,
                    None => {
                        let c = self.reference(&mut th.sc_lme, nbrs, &xb, hb);
                        th.c0[nb] = Some(c);
                        c
                    }
                };
                let Some(c0) = c0 else {
                    continue; // LME fails too: no blend on this neighbourhood
                };
                std::array::from_fn(|k| {
                    std::array::from_fn(|l| c0[k][l] + t * (target[k][l] - c0[k][l]))
                })
            };
            let (info, kr) = self.attempt(&mut th.sc, nbrs, &xb, hb, &gap, None);
            let Some(k) = kr else {
                continue;
            };
            let factor = if nb == 0 { 1.0 } else { WIDEN[nb - 1] };
            if !ill(k) {
                let status = if failed_first {
                    Status::Solved
                } else {
                    Status::Resolved
                };
                let rec = record(status, &info, (sg, t), gap, factor, k);
                push_row(out, r, nbrs, &th.sc.out[..self.nstore], rec);
                return;
            }
            if best.as_ref().is_none_or(|(b, _)| k < b.kappa) {
                best = Some((
                    record(Status::IllConditioned, &info, (sg, t), gap, factor, k),
                    nb,
                ));
            }
        }
        if let Some((mut rec, nb)) = best {
            // solutions exist, but none passes the bound: keep the row of the smallest κ
            // (that attempt solved again), flagged (module doc)
            let nbrs: &[u32] = if nb == 0 { nb0 } else { &th.wide[nb - 1] };
            let (info, kr) = self.attempt(&mut th.sc, nbrs, &xb, hb, &rec.gap, None);
            if let Some(k) = kr {
                rec.iterations = info.iterations;
                rec.residual = info.residual;
                rec.kappa = k;
                push_row(out, r, nbrs, &th.sc.out[..self.nstore], rec);
                return;
            }
        }
        let mut rec = record(first.status, &first, (1.0, 1.0), base, 1.0, f64::NAN);
        let nbrs: &[u32] = if widest == 0 {
            nb0
        } else {
            &th.wide[widest - 1]
        };
        rec.surround = self.surround(nbrs, &xb);
        push_row(out, r, &[], &[], rec);
    }
}

fn push_row<const D: usize>(
    out: &mut ChunkOut<D>,
    r: usize,
    cols: &[u32],
    streams: &[Vec<f64>],
    rec: Record<D>,
) {
    out.rows.push(r);
    out.records.push(rec);
    if streams.is_empty() && !cols.is_empty() {
        unreachable!("a row with columns has its streams");
    }
    let len = if streams.is_empty() { 0 } else { cols.len() };
    out.lens.push(len);
    if len > 0 {
        out.cols.extend_from_slice(cols);
        for (dst, src) in out.streams.iter_mut().zip(streams) {
            dst.extend_from_slice(src);
        }
    }
}

/// Solve every row of `rows` and return the stored streams as CSR and the report.
pub(crate) fn run<const D: usize>(
    rows: &Rows<'_, D>,
    params: &MaxEntParams,
    want: Output,
) -> Result<(Vec<Csr>, NodeReport)> {
    params.validate::<D>()?;
    match params.method {
        Method::Lme => {
            let gamma = params.gamma;
            Ok(run_family::<D, D, _, _>(
                rows,
                params,
                want,
                [[0.0; D]; D],
                &|_: &[[f64; D]; D]| LmeFeatures { gamma },
            ))
        }
        Method::Sme => {
            let g = gap_tensor::<D>(params);
            let mk = |gap: &[[f64; D]; D]| SmeFeatures::<D> { gap: *gap };
            match D {
                1 => Ok(run_family::<D, 2, _, _>(rows, params, want, g, &mk)),
                2 => Ok(run_family::<D, 5, _, _>(rows, params, want, g, &mk)),
                3 => Ok(run_family::<D, 9, _, _>(rows, params, want, g, &mk)),
                _ => Err(Error::InvalidInput(format!(
                    "SME supports 1 to 3 dimensions, got {D}"
                ))),
            }
        }
    }
}

fn run_family<const D: usize, const M: usize, F, Mk>(
    rows: &Rows<'_, D>,
    params: &MaxEntParams,
    want: Output,
    base_gap: [[f64; D]; D],
    make_fm: &Mk,
) -> (Vec<Csr>, NodeReport)
where
    F: FeatureMap<D, M>,
    Mk: Fn(&[[f64; D]; D]) -> F + Sync,
{
    let m = rows.h.len();
    let sme = params.method == Method::Sme;
    let adaptive = params.gap_mode == GapMode::Adaptive;
    let check = sme && adaptive && params.kappa_max.is_finite();
    let compute = Output {
        laplacian: want.laplacian || check,
        ..want
    };
    let nstore = want.streams(D);
    let hull = OnceLock::new();
    let ctx = Ctx {
        rows,
        params,
        base_gap,
        make_fm,
        compute,
        nstore,
        sme,
        adaptive,
        check,
        hull: &hull,
    };
    let chunks: Vec<ChunkOut<D>> = (0..m.div_ceil(NODE_CHUNK))
        .into_par_iter()
        .map(|c| {
            let (lo, hi) = (c * NODE_CHUNK, ((c + 1) * NODE_CHUNK).min(m));
            let mut th = Thread::<D, M> {
                sc: Scratch::new(compute.streams(D)),
                sc_lme: Scratch::new(0),
                wide: std::array::from_fn(|_| Vec::new()),
                wide_ok: [false; WIDEN.len()],
                c0: [None; 1 + WIDEN.len()],
                found: Vec::new(),
                plan: Vec::new(),
                warm: Some([0.0; M]),
            };
            let guess = (rows.indptr[hi.min(m)] - rows.indptr[lo]).max(hi - lo) + 64;
            let mut out = ChunkOut {
                rows: Vec::with_capacity(hi - lo),
                lens: Vec::with_capacity(hi - lo),
                cols: Vec::with_capacity(guess),
                streams: vec![Vec::with_capacity(guess); nstore],
                records: Vec::with_capacity(hi - lo),
            };
            for k in lo..hi {
                let r = rows.order.map_or(k, |o| o[k]);
                ctx.solve_row(&mut th, r, &mut out);
            }
            out
        })
        .collect();
    assemble(chunks, rows, nstore)
}

/// Put the rows back in row order: one parallel copy of the columns and of each stream.
fn assemble<const D: usize>(
    chunks: Vec<ChunkOut<D>>,
    rows: &Rows<'_, D>,
    nstore: usize,
) -> (Vec<Csr>, NodeReport) {
    let m = rows.h.len();
    let nan = f64::NAN;
    let mut report = NodeReport {
        nodes: rows.nodes.clone(),
        status: vec![Status::Solved; m],
        iterations: vec![0; m],
        residual: vec![nan; m],
        gap_scale: vec![1.0; m],
        gap_factor: vec![1.0; m],
        gap: vec![0.0; m * D * D],
        cutoff: vec![nan; m],
        kappa: vec![nan; m],
        surround: vec![Surround::Unknown; m],
    };
    // (chunk, offset, length) of every row
    let mut src = vec![(0usize, 0usize, 0usize); m];
    for (c, ch) in chunks.iter().enumerate() {
        let mut off = 0;
        for ((&r, &len), rec) in ch.rows.iter().zip(&ch.lens).zip(&ch.records) {
            src[r] = (c, off, len);
            off += len;
            report.status[r] = rec.status;
            report.iterations[r] = rec.iterations;
            report.residual[r] = rec.residual;
            report.gap_scale[r] = rec.gap_scale;
            report.gap_factor[r] = rec.gap_factor;
            for k in 0..D {
                for l in 0..D {
                    report.gap[r * D * D + k * D + l] = rec.gap[k][l];
                }
            }
            report.cutoff[r] = rec.cutoff;
            report.kappa[r] = rec.kappa;
            report.surround[r] = rec.surround;
        }
    }
    let mut indptr = Vec::with_capacity(m + 1);
    indptr.push(0usize);
    let mut acc = 0;
    for s in &src {
        acc += s.2;
        indptr.push(acc);
    }
    let bounds: Vec<usize> = (0..=m.div_ceil(ROW_BLOCK))
        .map(|b| indptr[(b * ROW_BLOCK).min(m)])
        .collect();
    let cols: Vec<&[u32]> = chunks.iter().map(|c| &c.cols[..]).collect();
    let mut indices = Some(gather_rows(&cols, &src, &indptr, &bounds, |a| a as usize));
    let mut indptr = Some(indptr);
    let mats = (0..nstore)
        .map(|s| {
            let parts: Vec<&[f64]> = chunks.iter().map(|c| &c.streams[s][..]).collect();
            let data = gather_rows(
                &parts,
                &src,
                indptr.as_deref().expect("kept"),
                &bounds,
                |v| v,
            );
            // the pattern is shared: copied for all but the last matrix, which takes it
            let last = s + 1 == nstore;
            let take = |x: &mut Option<Vec<usize>>| {
                if last {
                    x.take().expect("kept")
                } else {
                    x.clone().expect("kept")
                }
            };
            Csr {
                nrows: m,
                ncols: rows.points.len(),
                indptr: take(&mut indptr),
                indices: take(&mut indices),
                data,
            }
        })
        .collect();
    (mats, report)
}

/// Row `r` of the result is `parts[c][off..off + len]` for `src[r] = (c, off, len)`;
/// filled in parallel by blocks of [`ROW_BLOCK`] rows (`bounds` = their first entries).
fn gather_rows<S: Copy + Sync, T: Copy + Default + Send>(
    parts: &[&[S]],
    src: &[(usize, usize, usize)],
    indptr: &[usize],
    bounds: &[usize],
    convert: impl Fn(S) -> T + Sync,
) -> Vec<T> {
    let m = src.len();
    let mut out = vec![T::default(); indptr[m]];
    split_at_bounds(&mut out, bounds)
        .into_par_iter()
        .enumerate()
        .for_each(|(b, d)| {
            let base = bounds[b];
            for r in b * ROW_BLOCK..((b + 1) * ROW_BLOCK).min(m) {
                let (c, off, len) = src[r];
                let o = indptr[r] - base;
                for (x, &y) in d[o..o + len].iter_mut().zip(&parts[c][off..off + len]) {
                    *x = convert(y);
                }
            }
        });
    out
}

/// Shape functions from given neighbour lists (see [`super::shape_functions`]).
pub(crate) fn from_lists<const D: usize>(
    points: &[[f64; D]],
    at: &[[f64; D]],
    nbr_indptr: &[usize],
    nbr_indices: &[usize],
    h: &[f64],
    params: &MaxEntParams,
    want: Output,
) -> Result<(Vec<Csr>, NodeReport)> {
    crate::error::check_finite(points)?;
    crate::error::check_finite(at)?;
    params.validate::<D>()?;
    if points.len() > u32::MAX as usize {
        return Err(Error::InvalidInput(format!(
            "too many particles for max-ent: {}",
            points.len()
        )));
    }
    if nbr_indptr.len() != at.len() + 1 {
        return Err(Error::InvalidInput(format!(
            "nbr_indptr must have length len(at) + 1 = {}, got {}",
            at.len() + 1,
            nbr_indptr.len()
        )));
    }
    if nbr_indptr[0] != 0
        || nbr_indptr.windows(2).any(|w| w[0] > w[1])
        || nbr_indptr[at.len()] != nbr_indices.len()
    {
        return Err(Error::InvalidInput(
            "nbr_indptr must start at 0, be non-decreasing and end at len(nbr_indices)".into(),
        ));
    }
    if let Some(k) = nbr_indices.iter().position(|&j| j >= points.len()) {
        return Err(Error::InvalidInput(format!(
            "neighbour index {} at position {k} is out of range for {} points",
            nbr_indices[k],
            points.len()
        )));
    }
    if h.len() != at.len() {
        return Err(Error::InvalidInput(format!(
            "h must have one entry per evaluation point ({}), got {}",
            at.len(),
            h.len()
        )));
    }
    check_h(h, " (coincident particles?)", want)?;
    // rows sorted (the summation order), u32 like the particle-set lists
    let mut idx: Vec<u32> = nbr_indices.iter().map(|&j| j as u32).collect();
    for b in 0..at.len() {
        let row = &mut idx[nbr_indptr[b]..nbr_indptr[b + 1]];
        row.sort_unstable();
        if let Some(w) = row.windows(2).find(|w| w[0] == w[1]) {
            return Err(Error::InvalidInput(format!(
                "neighbour list of evaluation point {b} contains particle {} twice",
                w[0]
            )));
        }
    }
    let rows = Rows {
        points,
        centres: at,
        h,
        indptr: nbr_indptr,
        indices: &idx,
        tree: None,
        cutoff: f64::NAN,
        order: None,
        nodes: (0..at.len()).collect(),
        local: false,
    };
    run(&rows, params, want)
}

/// Given length scales: finite and positive (`hint` ends the message), within the range
/// of [`check_scales`].
fn check_h(h: &[f64], hint: &str, want: Output) -> Result<()> {
    if let Some(b) = h.iter().position(|&v| !(v.is_finite() && v > 0.0)) {
        return Err(Error::InvalidInput(format!(
            "h must be finite and > 0; h[{b}] = {}{hint}",
            h[b]
        )));
    }
    check_scales(h, None, want)
}

/// Max-ent rows at the origin from neighbourhoods given as offsets (see
/// [`super::laplacian_from_offsets`]): row `r` is built from the neighbours at
/// `offsets[indptr[r]..indptr[r + 1]]`, and the columns of the result index `offsets`.
pub(crate) fn from_offsets<const D: usize>(
    offsets: &[[f64; D]],
    indptr: &[usize],
    h: &[f64],
    params: &MaxEntParams,
    want: Output,
) -> Result<(Vec<Csr>, NodeReport)> {
    crate::error::check_finite(offsets)?;
    params.validate::<D>()?;
    let m = h.len();
    if offsets.len() > u32::MAX as usize {
        return Err(Error::InvalidInput(format!(
            "too many neighbour offsets for max-ent: {}",
            offsets.len()
        )));
    }
    if indptr.len() != m + 1
        || indptr[0] != 0
        || indptr.windows(2).any(|w| w[0] > w[1])
        || indptr[m] != offsets.len()
    {
        return Err(Error::InvalidInput(format!(
            "indptr must have length len(h) + 1 = {}, start at 0, be non-decreasing and end \
             at len(offsets) = {}",
            m + 1,
            offsets.len()
        )));
    }
    check_h(h, "", want)?;
    // offsets.len() < 2^32, checked above
    let idx: Vec<u32> = (0..offsets.len() as u32).collect();
    let centres = vec![[0.0; D]; m];
    let rows = Rows {
        points: offsets,
        centres: &centres,
        h,
        indptr,
        indices: &idx,
        tree: None,
        cutoff: f64::NAN,
        order: None,
        nodes: (0..m).collect(),
        local: true,
    };
    run(&rows, params, want)
}

/// `h` at the particles `at` (all if `None`): 1D [`h_1d_rule`], otherwise the distance
/// to the [`H_NEIGHBOUR`]-th nearest other particle.
///
/// # Errors
/// [`Error::TooFewPoints`], and [`Error::InvalidInput`] naming a particle with `h = 0`.
pub(crate) fn length_scales<const D: usize>(
    set: &ParticleSet<D>,
    at: Option<&[usize]>,
) -> Result<Vec<f64>> {
    let points = set.points();
    let h = if D == 1 {
        let x: Vec<f64> = points.iter().map(|p| p[0]).collect();
        let all = h_1d_rule(&x)?;
        match at {
            None => all,
            Some(at) => at.iter().map(|&b| all[b]).collect(),
        }
    } else {
        if points.len() < H_NEIGHBOUR + 1 {
            return Err(Error::TooFewPoints {
                what: "max-ent h (distance to the 6th nearest other particle)",
                n: points.len(),
                need: H_NEIGHBOUR + 1,
            });
        }
        let tree = set.tree()?;
        match at {
            // the set's cached spacing when it is the same k (shared with the boundary
            // layer and the near-duplicate check of the operators' dispatcher)
            None if H_NEIGHBOUR == default_spacing_k(D) => set
                .spacing(H_NEIGHBOUR)
                .map_err(|e| match e {
                    Error::Duplicate { first, .. } => zero_h(first),
                    e => e,
                })?
                .to_vec(),
            None => tree.local_h(H_NEIGHBOUR)?,
            Some(at) => {
                let q: Vec<[f64; D]> = at.iter().map(|&b| points[b]).collect();
                let (d, _) = tree.knn_batch(&q, H_NEIGHBOUR + 1);
                d.chunks_exact(H_NEIGHBOUR + 1)
                    .map(|row| row[H_NEIGHBOUR])
                    .collect()
            }
        }
    };
    if let Some(r) = h.iter().position(|&v| v.is_nan() || v <= 0.0) {
        return Err(zero_h(at.map_or(r, |a| a[r])));
    }
    Ok(h)
}

/// The derivatives of a shape function scale as `1/h` (gradient) and `1/h²` (Hessian,
/// Laplacian): an error naming the first node where the requested ones leave the range
/// of normal doubles (they would be inf, or subnormal and imprecise), instead of
/// operators with infinite or flushed entries.
pub(crate) fn check_scales(h: &[f64], at: Option<&[usize]>, want: Output) -> Result<()> {
    let second = want.hessian || want.laplacian;
    if !(second || want.gradient) {
        return Ok(());
    }
    let bad = |v: f64| {
        let s = if second { 1.0 / v / v } else { 1.0 / v };
        !(s.is_normal() && (s * v).is_normal())
    };
    match h.iter().position(|&v| bad(v)) {
        None => Ok(()),
        Some(r) => {
            let (b, v) = (at.map_or(r, |a| a[r]), h[r]);
            let what = if second { "1/h^2" } else { "1/h" };
            Err(Error::InvalidInput(format!(
                "particle {b} has h = {v:e}: its shape-function derivatives scale as {what}, \
                 outside the range of double-precision numbers; rescale the points (the \
                 operators of the rescaled points follow by the same power of the scale)"
            )))
        }
    }
}

/// The error for a particle `b` whose `h` is zero.
fn zero_h(b: usize) -> Error {
    Error::InvalidInput(format!(
        "particle {b} has h = 0: coincident particles (remove or merge duplicates)"
    ))
}

/// Shape functions at particles of a set (see [`super::from_particles`]); also
/// returns `h` per row.
pub(crate) fn from_set<const D: usize>(
    set: &ParticleSet<D>,
    at: Option<&[usize]>,
    params: &MaxEntParams,
    want: Output,
) -> Result<(Vec<Csr>, Vec<f64>, NodeReport)> {
    params.validate::<D>()?;
    if set.domain().is_some_and(|d| d.any_periodic()) {
        return Err(Error::InvalidInput(
            "max-ent on a periodic domain is not implemented".into(),
        ));
    }
    let n = set.len();
    if let Some(at) = at {
        if let Some(k) = at.iter().position(|&b| b >= n) {
            return Err(Error::InvalidInput(format!(
                "at[{k}] = {} is out of range for {n} particles",
                at[k]
            )));
        }
    }
    let points = set.points();
    let h = length_scales(set, at)?;
    check_scales(&h, at, want)?;
    let tree = set.tree()?;
    let radii: Vec<f64> = h.par_iter().map(|v| params.cutoff * v).collect();
    let gathered: Vec<[f64; D]>;
    let (centres, lists, order): (&[[f64; D]], NeighbourLists, Vec<usize>) = match at {
        None => (points, set.within(&radii)?, tree.leaf_order().to_vec()),
        Some(at) => {
            gathered = at.iter().map(|&b| points[b]).collect();
            let (indptr, indices) = tree.within_batch::<u32>(&gathered, &radii);
            // solve in leaf order of the evaluated particles (ties by row: deterministic)
            let mut rank = vec![0u32; n];
            for (j, &i) in tree.leaf_order().iter().enumerate() {
                rank[i] = j as u32;
            }
            let mut order: Vec<usize> = (0..at.len()).collect();
            order.par_sort_unstable_by_key(|&r| (rank[at[r]], r));
            (&gathered, NeighbourLists { indptr, indices }, order)
        }
    };
    let rows = Rows {
        points,
        centres,
        h: &h,
        indptr: &lists.indptr,
        indices: &lists.indices,
        tree: Some(tree),
        cutoff: params.cutoff,
        order: Some(&order),
        nodes: at.map_or_else(|| (0..n).collect(), <[usize]>::to_vec),
        local: false,
    };
    let (mats, report) = run(&rows, params, want)?;
    Ok((mats, h, report))
}

/// The message of [`NodeReport::check`]: how many nodes failed, which (the first 20),
/// and per group why and what to do.
pub(crate) fn failure_message(
    report: &NodeReport,
    failed: &[usize],
    params: &MaxEntParams,
) -> String {
    let shown: Vec<usize> = failed.iter().take(20).map(|&r| report.nodes[r]).collect();
    let more = if failed.len() > 20 {
        format!(" and {} more", failed.len() - 20)
    } else {
        String::new()
    };
    let adaptive = params.gap_mode == GapMode::Adaptive;
    let sme = params.method == Method::Sme;
    let widest = params.cutoff
        * if adaptive {
            WIDEN[WIDEN.len() - 1]
        } else {
            1.0
        };
    // the dimension from the gap blocks (D × D per node)
    let m = report.status.len().max(1);
    let d = (1..=3).find(|d| d * d * m == report.gap.len()).unwrap_or(2);
    let need = match params.method {
        Method::Lme => d + 1,
        Method::Sme => d + d * (d + 1) / 2 + 1,
    };
    // groups: (explanation, count, counts per status)
    let mut groups: Vec<(String, usize, [usize; Status::ALL.len()])> = Vec::new();
    for &r in failed {
        let st = report.status[r];
        let what = match (report.surround[r], st) {
            (Surround::OnHull, _) => {
                "on the convex hull of the cloud (no neighbourhood surrounds them, so no \
                 max-ent shape functions exist there: leave them out with boundary= or at=)"
                    .to_string()
            }
            (Surround::NotInside, _) => format!(
                "not surrounded by their neighbours within {widest}·h: points next to the \
                 convex hull of the cloud or to an empty region (pass a larger cutoff, which \
                 helps next to an empty region; leaving them out with boundary= or at= \
                 always does)"
            ),
            (_, Status::TooFewNeighbours) => format!(
                "with too few neighbours within {widest}·h (need {need}; pass a larger cutoff)"
            ),
            (_, Status::Infeasible) if sme && !adaptive => {
                "with no solution for the fixed gap (pass gap='adaptive')".to_string()
            }
            (_, Status::Infeasible) => {
                format!("with a degenerate neighbourhood within {widest}·h (pass a larger cutoff)")
            }
            (_, Status::NotConverged) => format!(
                "not converged in max_iter = {} Newton iterations (pass a larger max_iter)",
                params.max_iter
            ),
            (_, s) => s.name().to_string(),
        };
        let g = match groups.iter().position(|g| g.0 == what) {
            Some(k) => &mut groups[k],
            None => {
                groups.push((what, 0, [0; Status::ALL.len()]));
                groups.last_mut().expect("just pushed")
            }
        };
        g.1 += 1;
        g.2[st.code() as usize] += 1;
    }
    let reasons: Vec<String> = groups
        .iter()
        .map(|(w, c, by)| {
            let statuses: Vec<String> = Status::ALL
                .iter()
                .filter(|s| by[s.code() as usize] > 0)
                .map(|s| format!("{} {}", by[s.code() as usize], s.name()))
                .collect();
            format!("{c} {w} [{}]", statuses.join(", "))
        })
        .collect();
    format!(
        "max-ent ({}) has no solution at {} of {} node(s) {shown:?}{more}: {}; pass \
         on_failure='drop' to continue without them",
        params.method.name(),
        failed.len(),
        report.status.len(),
        reasons.join("; ")
    )
}
