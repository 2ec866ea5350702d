//! The per-node dual problem: damped Newton on the convex function `log Z(θ)`.
//!
//! At one evaluation point, with scaled neighbour offsets `ŷ_a = (x_a − x)/h`, the
//! features `φ_a ∈ R^M` and the fixed prior `q_a` come from a [`FeatureMap`]:
//!
//! * SME (`M = D + D(D+1)/2`): `φ_a = (ŷ_a, ŷ_a ŷ_aᵀ − ĝ)` (upper triangle of the
//!   symmetric part, in the order (0,0), (0,1), …, (1,1), …), `q_a = 0`;
//! * LME (`M = D`): `φ_a = ŷ_a`, `q_a = −γ |ŷ_a|²`.
//!
//! `f_a = θ·φ_a + q_a`, `log Z = log Σ_a exp f_a` (evaluated as
//! `f_max + log Σ exp(f_a − f_max)`), `s_a = exp(f_a − log Z)`,
//! gradient `F = Σ s_a φ_a`, Hessian `H = Σ s_a φ_a φ_aᵀ − F Fᵀ` (the covariance of
//! φ under s, positive definite when the φ_a span R^M affinely).
//!
//! Iteration: Newton step `p = −H⁻¹ F` (Cholesky), backtracking (Armijo, halving)
//! on `log Z`, stop when `‖F‖_∞ ≤ tol` and the step is negligible (test 3). The exponentials of an accepted trial point
//! are kept and reused as the next iterate, so a plain Newton step costs one pass of
//! `n` exponentials.
//!
//! Infeasibility (no minimiser: `0` is not in the interior of the convex hull of the
//! `φ_a`) is detected by four tests, each a proof or a symptom:
//!
//! 1. **Certificate.** At a minimiser `F = 0`, so `log Z* = Σ s_a f_a − Σ s_a log s_a
//!    = Σ s_a q_a + S ≥ min_a q_a` (`S ≥ 0` is the entropy). Any iterate with
//!    `log Z < min_a q_a` proves that no minimiser exists (SME: `log Z < 0`).
//! 2. **Degenerate Hessian.** When the problem is infeasible, Newton drives `θ` to
//!    infinity along a direction where `s` concentrates on a face of the hull; `H`
//!    then loses rank. A Cholesky pivot ratio `min L_kk² / max L_kk² < 1e-13` stops
//!    the node.
//! 3. **Minimiser at infinity.** When `0` lies on the boundary of the hull (e.g. an
//!    LME node evaluated at a hull vertex, where `s → δ`), `‖F‖` and `H` both decay
//!    like `e^{−|θ|}` while the Newton step `H⁻¹F` stays of order one. A node is
//!    converged only when `‖F‖_∞ ≤ tol` **and** the step `‖H⁻¹F‖_∞ ≤ 1e-9
//!    max(1, ‖θ‖_∞)`; twenty iterations with the first but not the second mean
//!    infeasible. (A genuine but tiny `H`, as for LME with a large γ, converges
//!    quadratically and passes.)
//! 4. **Bounded work.** `|θ|_∞ > 1e8` or `max_iter` iterations (`NotConverged`).

use nalgebra::{Cholesky, Const, SMatrix, SVector};

use super::Status;

/// Features and prior of a max-ent family, as functions of the scaled offset
/// `ŷ = (x_a − x)/h`. Derivatives are with respect to the scaled evaluation point
/// `ξ = x/h`, so `∂ŷ/∂ξ_i = −e_i`.
pub(crate) trait FeatureMap<const D: usize, const M: usize>: Sync {
    /// `φ(ŷ)`.
    fn phi(&self, y: &[f64; D]) -> [f64; M];
    /// `∂φ/∂ξ_i`.
    fn dphi(&self, y: &[f64; D], i: usize) -> [f64; M];
    /// `∂²φ/∂ξ_i∂ξ_j` (constant for both families).
    fn d2phi(&self, i: usize, j: usize) -> [f64; M];
    /// Prior `q(ŷ)`.
    fn prior(&self, y: &[f64; D]) -> f64;
    /// `∂q/∂ξ_i`.
    fn dprior(&self, y: &[f64; D], i: usize) -> f64;
}

/// SME features with the scaled gap tensor `ĝ = g/h²` (symmetric, `D × D`).
pub(crate) struct SmeFeatures<const D: usize> {
    pub gap: [[f64; D]; D],
}

impl<const D: usize, const M: usize> FeatureMap<D, M> for SmeFeatures<D> {
    #[inline]
    fn phi(&self, y: &[f64; D]) -> [f64; M] {
        let mut p = [0.0; M];
        p[..D].copy_from_slice(y);
        let mut m = D;
        for k in 0..D {
            for l in k..D {
                p[m] = y[k] * y[l] - self.gap[k][l];
                m += 1;
            }
        }
        p
    }
    #[inline]
    fn dphi(&self, y: &[f64; D], i: usize) -> [f64; M] {
        let mut p = [0.0; M];
        p[i] = -1.0;
        let mut m = D;
        for k in 0..D {
            for l in k..D {
                // ∂(ŷ_k ŷ_l)/∂ξ_i = −δ_ik ŷ_l − δ_il ŷ_k
                let mut v = 0.0;
                if k == i {
                    v -= y[l];
                }
                if l == i {
                    v -= y[k];
                }
                p[m] = v;
                m += 1;
            }
        }
        p
    }
    #[inline]
    fn d2phi(&self, i: usize, j: usize) -> [f64; M] {
        let mut p = [0.0; M];
        let mut m = D;
        for k in 0..D {
            for l in k..D {
                // δ_ik δ_jl + δ_il δ_jk
                p[m] =
                    f64::from(u8::from(k == i && l == j)) + f64::from(u8::from(l == i && k == j));
                m += 1;
            }
        }
        p
    }
    #[inline]
    fn prior(&self, _y: &[f64; D]) -> f64 {
        0.0
    }
    #[inline]
    fn dprior(&self, _y: &[f64; D], _i: usize) -> f64 {
        0.0
    }
}

/// LME features `φ = ŷ` and prior `q = −γ|ŷ|²` (`γ = β h²`).
pub(crate) struct LmeFeatures {
    pub gamma: f64,
}

impl<const D: usize> FeatureMap<D, D> for LmeFeatures {
    #[inline]
    fn phi(&self, y: &[f64; D]) -> [f64; D] {
        *y
    }
    #[inline]
    fn dphi(&self, _y: &[f64; D], i: usize) -> [f64; D] {
        let mut p = [0.0; D];
        p[i] = -1.0;
        p
    }
    #[inline]
    fn d2phi(&self, _i: usize, _j: usize) -> [f64; D] {
        [0.0; D]
    }
    #[inline]
    fn prior(&self, y: &[f64; D]) -> f64 {
        -self.gamma * y.iter().map(|v| v * v).sum::<f64>()
    }
    #[inline]
    fn dprior(&self, y: &[f64; D], i: usize) -> f64 {
        2.0 * self.gamma * y[i]
    }
}

/// Per-thread scratch: one entry per neighbour, grown once and reused for every node.
pub(crate) struct Scratch<const D: usize, const M: usize> {
    /// Scaled offsets `ŷ_a`.
    pub y: Vec<[f64; D]>,
    /// Features `φ_a`.
    pub phi: Vec<[f64; M]>,
    /// Prior `q_a`.
    pub q: Vec<f64>,
    /// `exp(f_a − f_max)` at the current iterate, then (after the solve) `s_a`.
    pub e: Vec<f64>,
    /// The same for the line-search trial point.
    pub e_trial: Vec<f64>,
    /// Centred total first derivatives `ũ_a^i = u_a^i − ⟨u^i⟩` (see `derivatives`).
    pub u: Vec<[f64; D]>,
    /// Feature derivatives `∂_iφ_a` (filled by `derivatives`).
    pub dphi: Vec<[[f64; M]; D]>,
    /// Output streams, one value per neighbour each (values, gradient, hessian …).
    pub out: Vec<Vec<f64>>,
    /// The Laplacian in the scaled variable, `h² L_ba` (scale-free: the indicator `κ`
    /// is formed from it, so it stays finite where `1/h²` overflows).
    pub lap_xi: Vec<f64>,
}

impl<const D: usize, const M: usize> Scratch<D, M> {
    pub fn new(nout: usize) -> Self {
        Self {
            y: Vec::new(),
            phi: Vec::new(),
            q: Vec::new(),
            e: Vec::new(),
            e_trial: Vec::new(),
            u: Vec::new(),
            dphi: Vec::new(),
            out: vec![Vec::new(); nout],
            lap_xi: Vec::new(),
        }
    }

    /// Fill the per-neighbour data for offsets `y` (already scaled).
    pub fn load<F: FeatureMap<D, M>>(
        &mut self,
        fm: &F,
        n: usize,
        y_of: impl Fn(usize) -> [f64; D],
    ) {
        self.y.clear();
        self.phi.clear();
        self.q.clear();
        for a in 0..n {
            let y = y_of(a);
            self.y.push(y);
            self.phi.push(fm.phi(&y));
            self.q.push(fm.prior(&y));
        }
        self.e.resize(n, 0.0);
        self.e_trial.resize(n, 0.0);
        self.u.resize(n, [0.0; D]);
    }
}

/// A converged node: `θ`, the factorised Hessian at `θ`, and `s_a` in `Scratch::e`.
pub(crate) struct NodeSolution<const M: usize> {
    pub theta: SVector<f64, M>,
    pub chol: Cholesky<f64, Const<M>>,
    /// `F = Σ s_a φ_a` at the solution (≈ 0).
    pub grad: SVector<f64, M>,
}

/// Outcome of one solve: status, Newton iterations, final `‖F‖_∞`.
pub(crate) struct SolveInfo {
    pub status: Status,
    pub iterations: u32,
    pub residual: f64,
}

/// `f_a = θ·φ_a + q_a` → `out_a = exp(f_a − f_max)`; returns `log Z`.
#[inline]
fn eval_exp<const M: usize>(
    theta: &SVector<f64, M>,
    phi: &[[f64; M]],
    q: &[f64],
    out: &mut [f64],
) -> f64 {
    // plain arrays in the loops: constant bounds, no per-element index checks
    let th: [f64; M] = theta.data.0[0];
    let f_of = |p: &[f64; M], qa: f64| {
        let mut f = qa;
        for k in 0..M {
            f += th[k] * p[k];
        }
        f
    };
    // the maximum in four independent chains (a maximum is exact in any order, so the
    // result is that of one chain, without its latency on every neighbour)
    let n4 = out.len() / 4 * 4;
    let mut lane = [f64::NEG_INFINITY; 4];
    for ((o, p), qs) in out[..n4]
        .chunks_exact_mut(4)
        .zip(phi.chunks_exact(4))
        .zip(q.chunks_exact(4))
    {
        for j in 0..4 {
            o[j] = f_of(&p[j], qs[j]);
            lane[j] = lane[j].max(o[j]);
        }
    }
    for ((o, p), &qa) in out[n4..].iter_mut().zip(&phi[n4..]).zip(&q[n4..]) {
        *o = f_of(p, qa);
        lane[0] = lane[0].max(*o);
    }
    let fmax = lane[0].max(lane[1]).max(lane[2].max(lane[3]));
    let mut sum = 0.0;
    for o in out.iter_mut() {
        *o = (*o - fmax).exp();
        sum += *o;
    }
    fmax + sum.ln()
}

/// Moments at the current iterate: turns `e` into `s` in place; returns `(F, H)`.
#[inline]
fn moments<const M: usize>(
    phi: &[[f64; M]],
    e: &mut [f64],
) -> (SVector<f64, M>, SMatrix<f64, M, M>) {
    let sum: f64 = e.iter().sum();
    let inv = 1.0 / sum;
    let mut f = [0.0f64; M];
    let mut h = [[0.0f64; M]; M];
    for (s, p) in e.iter_mut().zip(phi) {
        *s *= inv;
        let sa = *s;
        for k in 0..M {
            let w = sa * p[k];
            f[k] += w;
            let hk = &mut h[k];
            for l in k..M {
                hk[l] += w * p[l];
            }
        }
    }
    let mut hm = SMatrix::<f64, M, M>::zeros();
    for k in 0..M {
        for l in k..M {
            let v = h[k][l] - f[k] * f[l];
            hm[(k, l)] = v;
            hm[(l, k)] = v;
        }
    }
    (SVector::from(f), hm)
}

/// Relative size of a Newton step below which a node with `‖F‖ ≤ tol` is converged.
const STEP_TOL: f64 = 1e-9;
/// Iterations with `‖F‖ ≤ tol` but a non-negligible step before a node is declared to
/// have its infimum at infinity.
const FLAT_LIMIT: usize = 20;

/// Cholesky of `H` with a rank test on the pivots (test 2 of the module doc).
#[inline]
pub(crate) fn factor<const M: usize>(h: SMatrix<f64, M, M>) -> Option<Cholesky<f64, Const<M>>> {
    let chol = h.cholesky()?;
    let l = chol.l_dirty();
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for k in 0..M {
        let d = l[(k, k)] * l[(k, k)];
        lo = lo.min(d);
        hi = hi.max(d);
    }
    if lo.is_finite() && lo > 1e-13 * hi {
        Some(chol)
    } else {
        None
    }
}

/// Solve the node whose data is loaded in `sc`. On success `sc.e` holds `s_a`.
pub(crate) fn solve_node<const D: usize, const M: usize>(
    sc: &mut Scratch<D, M>,
    tol: f64,
    max_iter: usize,
    start: Option<&[f64; M]>,
) -> (SolveInfo, Option<NodeSolution<M>>) {
    let n = sc.phi.len();
    if n < M + 1 {
        let info = SolveInfo {
            status: Status::TooFewNeighbours,
            iterations: 0,
            residual: f64::NAN,
        };
        return (info, None);
    }
    let qmin = sc.q.iter().copied().fold(f64::INFINITY, f64::min);
    // 1e-12 relative slack for round-off in log Z itself
    let certificate = |logz: f64| logz < qmin - 1e-12 * qmin.abs().max(1.0);
    let mut theta = start.map_or_else(SVector::<f64, M>::zeros, |t| SVector::from(*t));
    let mut logz = eval_exp(&theta, &sc.phi, &sc.q, &mut sc.e);
    let mut info = SolveInfo {
        status: Status::NotConverged,
        iterations: 0,
        residual: f64::NAN,
    };
    let mut flat = 0;
    for it in 0..=max_iter {
        let (f, h) = moments(&sc.phi, &mut sc.e);
        let resid = f.amax();
        info.iterations = it as u32;
        info.residual = resid;
        let Some(chol) = factor(h) else {
            info.status = Status::Infeasible;
            return (info, None);
        };
        let p = -chol.solve(&f);
        if resid <= tol {
            // converged only if the Newton step is negligible too (test 3 of the doc)
            if p.amax() <= STEP_TOL * theta.amax().max(1.0) {
                info.status = Status::Solved;
                return (
                    info,
                    Some(NodeSolution {
                        theta,
                        chol,
                        grad: f,
                    }),
                );
            }
            flat += 1;
            if flat >= FLAT_LIMIT {
                info.status = Status::Infeasible;
                return (info, None);
            }
        }
        if it == max_iter {
            break;
        }
        let slope = f.dot(&p); // = −Fᵀ H⁻¹ F < 0
        let slack = 1e-14 * logz.abs().max(1.0);
        let mut t = 1.0;
        let mut accepted = false;
        for _ in 0..60 {
            let trial = theta + p * t;
            let lz = eval_exp(&trial, &sc.phi, &sc.q, &mut sc.e_trial);
            if certificate(lz) {
                info.status = Status::Infeasible;
                return (info, None);
            }
            if lz <= logz + 1e-4 * t * slope + slack {
                theta = trial;
                logz = lz;
                accepted = true;
                break;
            }
            t *= 0.5;
        }
        if !accepted {
            // no decrease along a descent direction: round-off floor reached
            return (info, None);
        }
        std::mem::swap(&mut sc.e, &mut sc.e_trial);
        if theta.amax() > 1e8 {
            info.status = Status::Infeasible;
            return (info, None);
        }
    }
    (info, None)
}
