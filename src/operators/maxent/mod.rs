//! # Maximum-entropy shape functions: LME and SME
//!
//! Local maximum-entropy (LME, Arroyo & Ortiz 2006; document §6.2) and second-order
//! maximum-entropy with a gap function (SME, Cyron, Arroyo & Ortiz 2009; document
//! §6.3, ch. 7, Appendix A) shape functions, their gradients and Hessians with
//! respect to the evaluation point, and the Laplacian operator built from them.
//!
//! ## The per-node problem (feature form)
//!
//! At an evaluation point `x` with neighbours `a` (positions `x_a`, normally those
//! within `c·h`, `c = 3`), write `y_a = x_a − x` and scale by the node's `h`:
//! `ŷ_a = y_a / h`. Each family has features `φ_a = φ(ŷ_a) ∈ R^M` and a prior `q_a`:
//!
//! | family | `φ_a` | `q_a` | `M` (1D, 2D) |
//! |---|---|---|---|
//! | SME | `(ŷ_a, sym(ŷ_a ŷ_aᵀ − ĝ))` (upper triangle) | `0` | 2, 5 |
//! | LME | `ŷ_a` | `−γ |ŷ_a|²` | 1, 2 |
//!
//! with the scaled gap `ĝ = g/h² = g*·I` (document eq. 7.5 with docs/definitions.md §9's correction
//! `β h²`; `g* = 0.25` by default, any symmetric tensor accepted) and `γ = β h²`
//! (LME, default `0.8`; docs/definitions.md §3.4 writes `β = γ/h²`). Writing
//! `θ = (λ, μ)` (document A.1 with `μ = −β`, here without the factor 2 on the
//! off-diagonal `μ_xy`, which only rescales that component of θ):
//!
//! ```text
//! f_a = θ·φ_a + q_a,   Z = Σ_a exp f_a   (A.5 as corrected in docs/definitions.md §9),   s_a = exp(f_a)/Z.
//! ```
//!
//! `θ` minimises the convex `log Z(θ)` (eqs. 6.4, 6.6, A.6). Its gradient and Hessian are
//!
//! ```text
//! F(θ) = ∂ log Z/∂θ = Σ s_a φ_a,        H = ∂²log Z/∂θ² = Σ s_a φ_a φ_aᵀ − F Fᵀ,
//! ```
//!
//! so at the minimum `F = 0`, i.e. `Σ s_a = 1` (by construction), `Σ s_a y_a = 0`
//! (A.8) and, for SME, `Σ s_a (y_a y_aᵀ − g) = 0` (A.9). A minimiser exists iff `0`
//! lies in the interior of the convex hull of the `φ_a` (the "outside the hull"
//! failure of docs/definitions.md §3.5). The solve is a damped Newton method with backtracking on
//! `log Z`, stopped when `‖F‖_∞ ≤ tol` (default `1e-13`, scaled features) and the
//! Newton step is negligible. A missing minimiser is detected by (i) the certificate
//! `log Z(θ) < min_a q_a` (at a minimiser `log Z* = Σ s_a q_a + entropy ≥ min q`),
//! (ii) a numerically rank-deficient `H` (Cholesky pivot ratio `< 1e-13`), (iii) `F`
//! at round-off while the Newton step stays `O(1)` for 20 iterations (infimum at
//! infinity: the point is on the hull boundary), (iv) `max_iter` (see `newton.rs`).
//!
//! ## Derivatives with respect to the evaluation point
//!
//! Differentiate in the scaled evaluation point `ξ = x/h` (so `∂ŷ_a/∂ξ_i = −e_i`),
//! with `h`, `g` and the neighbour set held fixed, and convert at the end:
//! `∂/∂x_i = h⁻¹ ∂/∂ξ_i`. (Appendix A differentiates with respect to
//! `x_a = r_a − r`, which flips the sign of every first derivative; docs/definitions.md §9.)
//! Write `⟨v⟩ = Σ_a s_a v_a`, `∂_i = ∂/∂ξ_i` at fixed θ, `θ_i = dθ/dξ_i`,
//! `θ_ij = d²θ/dξ_i dξ_j`. Because `s_a = exp(f_a − log Z)`,
//!
//! ```text
//! u_a^i  = d f_a/dξ_i = g_a^i + θ_i·φ_a,        g_a^i = ∂_i f_a = θ·∂_iφ_a + ∂_i q_a,
//! ds_a/dξ_i = s_a ũ_a^i,                        ũ_a^i = u_a^i − ⟨u^i⟩.                  (1)
//! ```
//!
//! **First derivatives** (document §7.2.1, A.12–A.18, in feature form). Differentiate
//! `F(θ(ξ), ξ) = 0` (implicit function theorem):
//!
//! ```text
//! dF/dξ_i = Σ_a s_a ũ_a^i φ_a + ⟨∂_iφ⟩ = H θ_i + Σ_a s_a (g_a^i − ⟨g^i⟩) φ_a + ⟨∂_iφ⟩ = 0
//!   ⇒  H θ_i = −[ Σ_a s_a (g_a^i − ⟨g^i⟩) φ_a + ⟨∂_iφ⟩ ].                              (2)
//! ```
//!
//! **Second derivatives** (document §7.2.2, A.28–A.43). Differentiating (1) again,
//!
//! ```text
//! d²s_a/dξ_i dξ_j = s_a [ ũ_a^i ũ_a^j − C_ij + w_a^{ij} − ⟨w^{ij}⟩ ],   C_ij = ⟨ũ^i ũ^j⟩,
//! w_a^{ij} = d u_a^i/dξ_j = ∂_ij f_a + θ_j·∂_iφ_a + θ_i·∂_jφ_a + θ_ij·φ_a.               (3)
//! ```
//!
//! Split `w = w̃ + θ_ij·φ` and put `t_a = ũ_a^i ũ_a^j − C_ij + w̃_a − ⟨w̃⟩` (the constant
//! part `θ·∂_ijφ + ∂_ij q` of `w̃` cancels). Differentiating `dF/dξ_i = 0` once more,
//!
//! ```text
//! d²F/dξ_i dξ_j = Σ_a (d²s_a) φ_a + Σ_a (ds_a/dξ_i) ∂_jφ_a + Σ_a (ds_a/dξ_j) ∂_iφ_a + ⟨∂_ijφ⟩ = 0
//!   ⇒  H θ_ij = −[ Σ_a s_a t_a φ_a + Σ_a s_a (ũ_a^i ∂_jφ_a + ũ_a^j ∂_iφ_a) + ∂_ijφ ],  (4)
//! ```
//!
//! the **same matrix H** as in (2) and in the last Newton step: it is factored once
//! (Cholesky, nalgebra fixed size) and reused for the `D` solves (2) and the
//! `D(D+1)/2` solves (4) — `D` only, `i = j`, for the Laplacian. Then
//! `∂²s_a/∂x_i∂x_j = h⁻² s_a (t_a + θ_ij·φ_a − θ_ij·F)` (`F ≈ 0`, kept for exactness).
//! The feature derivatives are: SME `∂_iŷ_k = −δ_ik`,
//! `∂_i(ŷ_kŷ_l) = −δ_ik ŷ_l − δ_il ŷ_k`, `∂_ij(ŷ_kŷ_l) = δ_ikδ_jl + δ_ilδ_jk`;
//! LME `∂_iŷ = −e_i`, `∂_i q = 2γ ŷ_i`, `∂_ij q = −2γ δ_ij`.
//!
//! Consequences checked by the tests (exact once `F = 0`): `Σ ∇s_a = 0`,
//! `Σ ∇s_a ⊗ x_a = I`, `Σ ∇²s_a = 0`, `Σ ∇²s_a x_a = 0`, and for SME
//! `Σ ∂_ij s_a x_{a,k} x_{a,l} = δ_ikδ_jl + δ_ilδ_jk` (Laplacian of x², xy, y² = 2, 0, 2).
//! LME is first-order consistent only.
//!
//! ## Appendix A, checked
//!
//! Appendix A (variables `x_a = r_a − r`, `f_a = λ·x_a + μ:(x_a x_aᵀ − g)`) was
//! checked against central differences of `log Z` at a converged 2D node
//! (`tests/test_maxent.py::test_appendix_a_second_derivatives`). Corrections:
//! A.10 `∂log Z/∂x_i = Σ s_a (λ_i + 2 μ_ik x_k) = λ_i` (factor 2; the end value is
//! right); A.13 `∂f_a/∂x_i = λ_i + 2 μ_ij x_j` (it is `f`, not `s`, and `λ_i` is
//! missing); A.26 `∂²log Z/∂μ_st∂μ_uv = (j4)_stuv − g_st g_uv` (printed
//! `− g_st − g_uv`); A.27 `∂²log Z/∂x_i∂x_j = 4 μ_il μ_jm g_lm + 2 μ_ij` (printed
//! `+ 2 g_ij`). None of them is used here: the feature form above needs only
//! `H`, `∂_iφ` and `∂_ijφ`.
//!
//! ## Failures and the adaptive gap
//!
//! A node gets a [`Status`] and an empty row, never NaN: too few neighbours
//! (`n < M + 1`), infeasible (certificate `log Z < min q`, or a numerically singular
//! `H`), or not converged within `max_iter`. With `g* = 0.25`, nodes within about
//! `0.1 h` of the cloud boundary are infeasible (docs/definitions.md §9), and so are a few interior
//! nodes next to empty regions of a random cloud.
//!
//! *Why shrinking g towards 0 is not enough.* The SME problem is feasible iff `ĝ`
//! lies in the interior of the convex set `K = {Σ s_a ŷ_a ŷ_aᵀ : s ≥ 0, Σ s_a = 1,
//! Σ s_a ŷ_a = 0}` of achievable second moments. Near `0`, `K` is a cone: `εG ∈ K`
//! for small ε iff `G` is in the cone generated by mean-free combinations of the
//! `ŷ_a ŷ_aᵀ`, independent of ε. Take a node at distance `δ` from a straight
//! boundary, midway between two boundary particles: every neighbour on the outer side
//! has `0 < ŷ_x ≤ δ/h` and `|ŷ_y| ≥ η`. Balancing the mean `Σ s ŷ_x = 0` against mass
//! `m` on the inner side costs outer mass `≳ m·|ŷ_x|·h/δ`, whose `yy` moment
//! `≳ m·|ŷ_x| η² h/δ` exceeds the inner `xx` moment `m ŷ_x²` once `δ/h < η²/3`; so
//! `ε I ∉ K` for *every* ε (tested: a node at `0.01 h` still fails with `g*/4096`).
//!
//! *Remedy: [`GapMode::Adaptive`]* (SME only). Solve the LME problem at the node
//! (always feasible if the point is inside the hull of its neighbours) and take its
//! second moment `C⁰ = Σ s⁰_a ŷ_a ŷ_aᵀ`. All `s⁰_a > 0`, so `C⁰` is interior to `K`,
//! and by convexity every `ĝ_t = C⁰ + t (ĝ − C⁰)` with `t` below the crossing point
//! is feasible. The node is retried with `t = 1/2, 1/4, …, 2^-max_gap_halvings`, and
//! finally `t = 0` (`ĝ = C⁰`, feasible by construction). The `t` used and the gap
//! `ĝ_t` are reported per node (`gap_scale`, `gap`). Second-order consistency holds
//! with that node's gap, a fixed constant for the derivatives.
//!
//! ## h in 1D
//!
//! [`h_1d_rule`]: the farther of the two immediate neighbours in sorted order (ends:
//! the only one), document §7.2.3. In 2D the document uses the distance to the 6th
//! nearest other particle (`kdtree::local_h(points, 6)`).

mod derivatives;
mod newton;

use rayon::prelude::*;

use crate::linalg::sparse::Csr;
use crate::{Error, Result};
use derivatives::Output;
use newton::{FeatureMap, LmeFeatures, Scratch, SmeFeatures};

/// Which maximum-entropy family.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// Second-order max-ent with gap tensor `g` (features `y`, `y yᵀ − g`).
    Sme,
    /// Local max-ent with fixed `β = γ/h²` (features `y`, prior `−β|y|²`).
    Lme,
}

/// What to do at an SME node whose problem has no solution with the requested gap.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GapMode {
    /// Keep the requested gap; the node is reported as failed.
    Fixed,
    /// Halve the gap and retry, up to `max_gap_halvings` times.
    Adaptive,
}

/// Parameters of the max-ent shape functions.
#[derive(Clone, Debug, PartialEq)]
pub struct MaxEntParams {
    /// SME or LME.
    pub method: Method,
    /// Dimensionless isotropic gap `g* = g/h²` (SME), default 0.25.
    pub g_star: f64,
    /// Optional dimensionless symmetric gap tensor `g/h²` (SME); its upper-left
    /// `D × D` block replaces `g*·I` when set.
    pub g_tensor: Option<[[f64; 3]; 3]>,
    /// `γ = β h²` (LME), default 0.8.
    pub gamma: f64,
    /// Neighbour radius in units of h (used by the callers that build the
    /// neighbour lists; the solve itself uses the lists it is given). Default 3.
    pub cutoff: f64,
    /// Newton tolerance on `‖F‖_∞` in scaled features, default 1e-13.
    pub tol: f64,
    /// Newton iteration limit, default 100.
    pub max_iter: usize,
    /// Gap handling at infeasible SME nodes, default [`GapMode::Fixed`].
    pub gap_mode: GapMode,
    /// Halvings allowed by [`GapMode::Adaptive`], default 6 (down to `g*/64`).
    pub max_gap_halvings: u32,
}

impl Default for MaxEntParams {
    fn default() -> Self {
        Self {
            method: Method::Sme,
            g_star: 0.25,
            g_tensor: None,
            gamma: 0.8,
            cutoff: 3.0,
            tol: 1e-13,
            max_iter: 100,
            gap_mode: GapMode::Fixed,
            max_gap_halvings: 6,
        }
    }
}

/// Outcome of one node's solve.
#[repr(u8)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Status {
    /// Converged; the row is filled.
    Solved = 0,
    /// Fewer than `M + 1` neighbours: the features cannot surround 0.
    TooFewNeighbours = 1,
    /// No minimiser: the point is outside the hull of its neighbours' features
    /// (g too large, a boundary node, degenerate neighbourhood).
    Infeasible = 2,
    /// Newton did not reach `tol` in `max_iter` iterations (or stalled at round-off).
    NotConverged = 3,
}

impl Status {
    /// A one-line reason for messages.
    #[must_use]
    pub fn reason(self) -> &'static str {
        match self {
            Status::Solved => "solved",
            Status::TooFewNeighbours => "too few neighbours for the constraints",
            Status::Infeasible => {
                "no minimiser: the point lies outside the hull of its neighbours' features (gap too large, or a boundary node)"
            }
            Status::NotConverged => "Newton did not converge",
        }
    }
}

/// Which derivatives [`shape_functions`] computes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Derivs {
    /// `s_a` only.
    Values,
    /// `s_a` and `∇s_a`.
    Gradient,
    /// `s_a`, `∇s_a` and `∇∇s_a`.
    Hessian,
}

/// Per-node diagnostics shared by every result.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeReport {
    /// Outcome per evaluation point.
    pub status: Vec<Status>,
    /// Newton iterations (of the last attempt).
    pub iterations: Vec<u32>,
    /// Final `‖F‖_∞` (scaled; NaN when no iteration ran).
    pub residual: Vec<f64>,
    /// Fraction `t` of the requested gap kept by [`GapMode::Adaptive`]:
    /// `ĝ = C⁰ + t (ĝ_requested − C⁰)`, `t ∈ {1, 1/2, …, 2^-k, 0}` (always 1 for LME
    /// and [`GapMode::Fixed`]).
    pub gap_scale: Vec<f64>,
    /// The scaled gap `ĝ = g/h²` actually used, `D × D` row-major per node (zeros for LME).
    pub gap: Vec<f64>,
}

impl NodeReport {
    /// Indices (rows) of the nodes that were not solved.
    #[must_use]
    pub fn failed(&self) -> Vec<usize> {
        (0..self.status.len())
            .filter(|&i| self.status[i] != Status::Solved)
            .collect()
    }
    /// `Ok` if every node was solved, else [`Error::Infeasible`] with the failed rows
    /// (the first 20), their number, and the first failure's reason — for callers that
    /// treat any failed node as an error.
    ///
    /// # Errors
    /// [`Error::Infeasible`] when some node is not [`Status::Solved`].
    pub fn check(&self) -> Result<()> {
        let failed = self.failed();
        match failed.first() {
            None => Ok(()),
            Some(&first) => Err(Error::Infeasible {
                count: failed.len(),
                reason: self.status[first].reason().to_string(),
                nodes: failed.into_iter().take(20).collect(),
            }),
        }
    }

    /// Number of solved nodes that needed a smaller gap.
    #[must_use]
    pub fn num_adapted(&self) -> usize {
        (0..self.status.len())
            .filter(|&i| self.status[i] == Status::Solved && self.gap_scale[i] < 1.0)
            .count()
    }
}

/// Shape functions at a set of evaluation points; rows follow the evaluation points,
/// columns are particle indices. Failed rows are empty.
#[derive(Clone, Debug, PartialEq)]
pub struct ShapeFunctions<const D: usize> {
    /// `s_a(x_b)`.
    pub values: Csr,
    /// `∂s_a/∂x_i (x_b)`, `i = 0..D` (when requested).
    pub gradient: Option<[Csr; D]>,
    /// `∂²s_a/∂x_i∂x_j (x_b)` at `[i*D + j]` (when requested).
    pub hessian: Option<Vec<Csr>>,
    /// `h` per evaluation point (as given).
    pub h: Vec<f64>,
    /// Per-node diagnostics.
    pub report: NodeReport,
}

/// The max-ent Laplacian operator: row b is `Σ_i ∂²s_a/∂x_i² (x_b)`.
#[derive(Clone, Debug, PartialEq)]
pub struct LaplacianOperator {
    /// The operator (rows: evaluation points, columns: particles).
    pub matrix: Csr,
    /// Per-node diagnostics.
    pub report: NodeReport,
}

/// Evaluation points per parallel work item.
const NODE_CHUNK: usize = 64;

fn validate<const D: usize>(
    points: &[[f64; D]],
    at: &[[f64; D]],
    nbr_indptr: &[usize],
    nbr_indices: &[usize],
    h: &[f64],
    params: &MaxEntParams,
) -> Result<()> {
    crate::error::check_finite(points)?;
    crate::error::check_finite(at)?;
    if !(1..=3).contains(&D) {
        return Err(Error::InvalidInput(format!(
            "max-ent supports 1 to 3 dimensions, got {D}"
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
    if let Some(b) = h.iter().position(|&v| !(v.is_finite() && v > 0.0)) {
        return Err(Error::InvalidInput(format!(
            "h must be finite and > 0; h[{b}] = {} (coincident particles?)",
            h[b]
        )));
    }
    let p = params;
    if !(p.tol.is_finite() && p.tol > 0.0) || p.max_iter == 0 {
        return Err(Error::InvalidInput(
            "tol must be > 0 and max_iter >= 1".into(),
        ));
    }
    match p.method {
        Method::Lme => {
            if !(p.gamma.is_finite() && p.gamma >= 0.0) {
                return Err(Error::InvalidInput(format!(
                    "gamma must be finite and >= 0, got {}",
                    p.gamma
                )));
            }
        }
        Method::Sme => {
            let g = gap_tensor::<D>(p);
            for k in 0..D {
                for l in 0..D {
                    if !g[k][l].is_finite() || g[k][l] != g[l][k] {
                        return Err(Error::InvalidInput(
                            "the gap tensor must be finite and symmetric".into(),
                        ));
                    }
                }
            }
            // positive definite: Cholesky of the D×D block
            let m = nalgebra::DMatrix::from_fn(D, D, |k, l| g[k][l]);
            if m.cholesky().is_none() {
                return Err(Error::InvalidInput(format!(
                    "the gap (g_star = {}, or g_tensor) must be symmetric positive definite",
                    p.g_star
                )));
            }
        }
    }
    Ok(())
}

fn gap_tensor<const D: usize>(p: &MaxEntParams) -> [[f64; D]; D] {
    let mut g = [[0.0; D]; D];
    for k in 0..D {
        for l in 0..D {
            g[k][l] = match p.g_tensor {
                Some(t) => t[k][l],
                None => f64::from(u8::from(k == l)) * p.g_star,
            };
        }
    }
    g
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

/// Per-chunk results before concatenation.
struct ChunkOut {
    status: Vec<Status>,
    iterations: Vec<u32>,
    residual: Vec<f64>,
    gap_scale: Vec<f64>,
    gap: Vec<f64>,
    lens: Vec<usize>,
    cols: Vec<usize>,
    streams: Vec<Vec<f64>>,
}

/// Solve every node and gather the requested streams (see [`Output`]).
fn run<const D: usize, const M: usize, F, Mk>(
    points: &[[f64; D]],
    at: &[[f64; D]],
    nbr_indptr: &[usize],
    nbr_indices: &[usize],
    h: &[f64],
    params: &MaxEntParams,
    what: Output,
    base_gap: [[f64; D]; D],
    make_fm: Mk,
) -> Result<(Vec<Csr>, NodeReport)>
where
    F: FeatureMap<D, M>,
    Mk: Fn(&[[f64; D]; D]) -> F + Sync,
{
    let nat = at.len();
    let nstreams = what.streams(D);
    let adaptive = params.method == Method::Sme && params.gap_mode == GapMode::Adaptive;
    let chunks: Vec<Result<ChunkOut>> = (0..nat.div_ceil(NODE_CHUNK))
        .into_par_iter()
        .map(|c| {
            let lo = c * NODE_CHUNK;
            let hi = (lo + NODE_CHUNK).min(nat);
            let mut sc = Scratch::<D, M>::new(nstreams);
            let mut sc_lme = Scratch::<D, D>::new(0);
            let mut sorted: Vec<usize> = Vec::new();
            let mut out = ChunkOut {
                status: Vec::with_capacity(hi - lo),
                iterations: Vec::with_capacity(hi - lo),
                residual: Vec::with_capacity(hi - lo),
                gap_scale: Vec::with_capacity(hi - lo),
                gap: Vec::with_capacity((hi - lo) * D * D),
                lens: Vec::with_capacity(hi - lo),
                cols: Vec::with_capacity(nbr_indptr[hi] - nbr_indptr[lo]),
                streams: vec![Vec::with_capacity(nbr_indptr[hi] - nbr_indptr[lo]); nstreams],
            };
            for b in lo..hi {
                sorted.clear();
                sorted.extend_from_slice(&nbr_indices[nbr_indptr[b]..nbr_indptr[b + 1]]);
                sorted.sort_unstable();
                if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
                    return Err(Error::InvalidInput(format!(
                        "neighbour list of evaluation point {b} contains particle {} twice",
                        w[0]
                    )));
                }
                let (xb, hb) = (at[b], h[b]);
                let inv_h = 1.0 / hb;
                let offset = |k: usize| -> [f64; D] {
                    let xa = points[sorted[k]];
                    std::array::from_fn(|i| (xa[i] - xb[i]) * inv_h)
                };
                let mut gap = base_gap;
                let mut scale = 1.0;
                let mut attempt = 0;
                let mut reference: Option<[[f64; D]; D]> = None;
                let (info, sol, fm) = loop {
                    let fm = make_fm(&gap);
                    sc.load(&fm, sorted.len(), offset);
                    let (info, sol) = newton::solve_node(&mut sc, params.tol, params.max_iter);
                    if !(adaptive
                        && matches!(info.status, Status::Infeasible | Status::NotConverged))
                        || attempt > params.max_gap_halvings
                    {
                        break (info, sol, fm);
                    }
                    // blend the gap towards the LME second moment C⁰ (module doc)
                    let c0 = match reference {
                        Some(c) => c,
                        None => {
                            let lme = LmeFeatures {
                                gamma: params.gamma,
                            };
                            sc_lme.load(&lme, sorted.len(), offset);
                            match newton::solve_node(&mut sc_lme, params.tol, params.max_iter) {
                                (_, Some(_)) => {
                                    let c = second_moment(&sc_lme.y, &sc_lme.e);
                                    reference = Some(c);
                                    c
                                }
                                _ => break (info, sol, fm),
                            }
                        }
                    };
                    attempt += 1;
                    scale = if attempt <= params.max_gap_halvings {
                        0.5f64.powi(attempt as i32)
                    } else {
                        0.0
                    };
                    for k in 0..D {
                        for l in 0..D {
                            gap[k][l] = c0[k][l] + scale * (base_gap[k][l] - c0[k][l]);
                        }
                    }
                };
                out.status.push(info.status);
                out.iterations.push(info.iterations);
                out.residual.push(info.residual);
                out.gap_scale.push(scale);
                out.gap.extend(gap.iter().flatten());
                match sol {
                    Some(sol) => {
                        derivatives::derivatives(&fm, &mut sc, &sol, hb, what);
                        out.lens.push(sorted.len());
                        out.cols.extend_from_slice(&sorted);
                        for (dst, src) in out.streams.iter_mut().zip(&sc.out) {
                            dst.extend_from_slice(src);
                        }
                    }
                    None => out.lens.push(0),
                }
            }
            Ok(out)
        })
        .collect();
    let mut report = NodeReport {
        status: Vec::with_capacity(nat),
        iterations: Vec::with_capacity(nat),
        residual: Vec::with_capacity(nat),
        gap_scale: Vec::with_capacity(nat),
        gap: Vec::with_capacity(nat * D * D),
    };
    let mut indptr = Vec::with_capacity(nat + 1);
    indptr.push(0);
    let mut indices = Vec::new();
    let mut data: Vec<Vec<f64>> = vec![Vec::new(); nstreams];
    for ch in chunks {
        let ch = ch?;
        report.status.extend_from_slice(&ch.status);
        report.iterations.extend_from_slice(&ch.iterations);
        report.residual.extend_from_slice(&ch.residual);
        report.gap_scale.extend_from_slice(&ch.gap_scale);
        report.gap.extend_from_slice(&ch.gap);
        for l in ch.lens {
            indptr.push(indptr.last().unwrap() + l);
        }
        indices.extend_from_slice(&ch.cols);
        for (d, s) in data.iter_mut().zip(&ch.streams) {
            d.extend_from_slice(s);
        }
    }
    let mats = data
        .into_iter()
        .map(|d| Csr {
            nrows: nat,
            ncols: points.len(),
            indptr: indptr.clone(),
            indices: indices.clone(),
            data: d,
        })
        .collect();
    Ok((mats, report))
}

/// Dispatch on the method and dimension.
fn dispatch<const D: usize>(
    points: &[[f64; D]],
    at: &[[f64; D]],
    nbr_indptr: &[usize],
    nbr_indices: &[usize],
    h: &[f64],
    params: &MaxEntParams,
    what: Output,
) -> Result<(Vec<Csr>, NodeReport)> {
    validate(points, at, nbr_indptr, nbr_indices, h, params)?;
    let (p, a, ip, ix) = (points, at, nbr_indptr, nbr_indices);
    match params.method {
        Method::Lme => {
            let gamma = params.gamma;
            run::<D, D, _, _>(p, a, ip, ix, h, params, what, [[0.0; D]; D], |_| {
                LmeFeatures { gamma }
            })
        }
        Method::Sme => {
            let g = gap_tensor::<D>(params);
            let mk = |gap: &[[f64; D]; D]| SmeFeatures::<D> { gap: *gap };
            match D {
                1 => run::<D, 2, _, _>(p, a, ip, ix, h, params, what, g, mk),
                2 => run::<D, 5, _, _>(p, a, ip, ix, h, params, what, g, mk),
                3 => run::<D, 9, _, _>(p, a, ip, ix, h, params, what, g, mk),
                _ => Err(Error::InvalidInput(format!(
                    "SME supports 1 to 3 dimensions, got {D}"
                ))),
            }
        }
    }
}

/// Max-ent shape functions (and derivatives) at the evaluation points `at`.
///
/// `nbr_indptr`/`nbr_indices` (CSR over evaluation points) list the particles
/// (indices into `points`) each shape-function set is built from, in any order and
/// without repetitions; `h[b]` is the length scale of evaluation point `b`
/// (2D: distance to the 6th nearest other particle, 1D: [`h_1d_rule`]).
///
/// # Errors
/// [`Error::InvalidInput`] / [`Error::NonFinite`] for malformed input. Nodes whose
/// problem has no solution are *not* errors: see `report.status`.
///
/// # Example
/// ```
/// use _core::operators::maxent::{shape_functions, Derivs, MaxEntParams, Status};
/// let x: Vec<[f64; 1]> = (0..7).map(|i| [f64::from(i)]).collect();
/// let nbr: Vec<usize> = (0..7).collect();
/// let sf = shape_functions(&x, &[[3.0]], &[0, 7], &nbr, &[1.0], &MaxEntParams::default(), Derivs::Hessian)
///     .unwrap();
/// assert_eq!(sf.report.status[0], Status::Solved);
/// let (cols, s) = sf.values.row(0);
/// let first: f64 = cols.iter().zip(s).map(|(&a, &v)| v * x[a][0]).sum();
/// assert!((first - 3.0).abs() < 1e-12);
/// ```
pub fn shape_functions<const D: usize>(
    points: &[[f64; D]],
    at: &[[f64; D]],
    nbr_indptr: &[usize],
    nbr_indices: &[usize],
    h: &[f64],
    params: &MaxEntParams,
    want: Derivs,
) -> Result<ShapeFunctions<D>> {
    let what = match want {
        Derivs::Values => Output::Values,
        Derivs::Gradient => Output::Gradient,
        Derivs::Hessian => Output::Hessian,
    };
    let (mats, report) = dispatch(points, at, nbr_indptr, nbr_indices, h, params, what)?;
    let mut it = mats.into_iter();
    let values = it.next().expect("values stream");
    let gradient = if want >= Derivs::Gradient {
        Some(std::array::from_fn(|_| it.next().expect("gradient stream")))
    } else {
        None
    };
    let hessian = if want >= Derivs::Hessian {
        Some(it.collect())
    } else {
        None
    };
    Ok(ShapeFunctions {
        values,
        gradient,
        hessian,
        h: h.to_vec(),
        report,
    })
}

/// The max-ent Laplacian operator: row b holds `Σ_i ∂²s_a/∂x_i² (x_b)` — only the
/// `D` diagonal second-derivative solves are done. Arguments as in [`shape_functions`].
///
/// # Errors
/// As [`shape_functions`].
pub fn laplacian<const D: usize>(
    points: &[[f64; D]],
    at: &[[f64; D]],
    nbr_indptr: &[usize],
    nbr_indices: &[usize],
    h: &[f64],
    params: &MaxEntParams,
) -> Result<LaplacianOperator> {
    let (mut mats, report) = dispatch(
        points,
        at,
        nbr_indptr,
        nbr_indices,
        h,
        params,
        Output::Laplacian,
    )?;
    Ok(LaplacianOperator {
        matrix: mats.remove(0),
        report,
    })
}

/// The document's 1D length scale (§7.2.3): for each particle, the distance to the
/// farther of its two immediate neighbours in sorted order; at an end, the distance
/// to the only neighbour.
///
/// # Errors
/// [`Error::TooFewPoints`] for fewer than 2 points, [`Error::NonFinite`].
pub fn h_1d_rule(x: &[f64]) -> Result<Vec<f64>> {
    if x.len() < 2 {
        return Err(Error::TooFewPoints {
            what: "the 1D h rule",
            n: x.len(),
            need: 2,
        });
    }
    if let Some(index) = x.iter().position(|v| !v.is_finite()) {
        return Err(Error::NonFinite { index });
    }
    let mut order: Vec<usize> = (0..x.len()).collect();
    order.sort_unstable_by(|&a, &b| x[a].total_cmp(&x[b]));
    let mut h = vec![0.0; x.len()];
    let n = order.len();
    for k in 0..n {
        let left = if k > 0 {
            x[order[k]] - x[order[k - 1]]
        } else {
            0.0
        };
        let right = if k + 1 < n {
            x[order[k + 1]] - x[order[k]]
        } else {
            0.0
        };
        h[order[k]] = left.max(right);
    }
    Ok(h)
}

#[cfg(test)]
mod tests;
