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
//! ## Failures, retries and the adaptive gap
//!
//! A node gets a [`Status`] (the one table of codes, [`Status::ALL`]) and, when it has
//! no accepted solution, an empty row, never NaN: too few neighbours (`n < M + 1`),
//! infeasible (certificate `log Z < min q`, or a numerically singular `H`), or not
//! converged within `max_iter`. With `g* = 0.25`, nodes within about `0.1 h` of the
//! cloud boundary are infeasible (docs/definitions.md §9), and so are a few interior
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
//! *The adaptive gap* (SME, [`GapMode::Adaptive`]). Solve the LME problem at the node
//! (always feasible if the point is inside the hull of its neighbours) and take its
//! second moment `C⁰ = Σ s⁰_a ŷ_a ŷ_aᵀ`. All `s⁰_a > 0`, so `C⁰` is interior to `K`,
//! and by convexity every `ĝ_t = C⁰ + t (ĝ − C⁰)` with `t` below the crossing point
//! is feasible. The node is retried with `t = 1/2, 1/4, …, 2^-max_gap_halvings`, and
//! finally `t = 0` (`ĝ = C⁰`, feasible by construction). The `t` used and the gap
//! `ĝ_t` are reported per node (`gap_scale`, `gap`). Second-order consistency holds
//! with that node's gap, a fixed constant for the derivatives.
//!
//! *Wider neighbourhoods.* A node whose point is not strictly inside the hull of its
//! neighbours within `cutoff·h` (one-sided next to an empty region) has no solution
//! for any gap; with neighbourhoods from a particle set ([`from_particles`]) the node
//! is retried on the neighbours within `1.5` and `2.25 × cutoff·h` ([`WIDEN`]), each
//! with the requested gap first and then the blends. (Order for a failed node: the
//! blends on its own neighbourhood, then each wider neighbourhood with the requested gap
//! and the blends, then the scaled gaps below.)
//!
//! *Ill-conditioned nodes.* A barely feasible node (the requested gap, or `ĝ_t`, just
//! inside `K`) has a nearly singular `H` and derivatives of size up to `10⁶/h²`: such
//! rows carry the largest errors of the operator. Because the Laplacian row `L_b·`
//! reproduces quadratics exactly, Taylor's theorem with remainder bounds its error on a
//! smooth `f` by
//!
//! ```text
//! |Σ_a L_ba f(x_a) − ∇²f(x_b)| = |Σ_a L_ba (f − T₂f)(x_a)| ≤ (M₃/6) Σ_a |L_ba| |y_a|³ = (M₃ h/6) κ_b,
//! κ_b = h⁻¹ Σ_a |L_ba| |y_a|³ = Σ_a |h² L_ba| |ŷ_a|³,
//! ```
//!
//! `M₃` the largest third directional derivative of `f` near `x_b`. `κ_b` is
//! dimensionless and independent of `N`: on random clouds its median is ≈ 9 and its 99th
//! percentile ≈ 55, and the nodes above that percentile carry the errors of more than
//! 30 × the median. With the adaptive strategy an SME node with `κ_b > kappa_max`
//! (default 50) is *re-solved* ([`Status::Resolved`]): first on the wider
//! neighbourhoods with the requested gap, then with the isotropically scaled gaps
//! `σ ĝ`, `σ ∈ {2, 1/2, 1/4}` (a larger gap spreads the weights of a node next to an
//! empty region, a smaller one localises them), then with the blended gaps, keeping the
//! first attempt with `κ ≤ kappa_max`. The Laplacian row is computed for the test
//! whatever the request, so every request (values, gradient, Hessian, Laplacian) accepts
//! the same attempt and gets the same shape functions. A node for which no attempt
//! passes keeps the row of its smallest `κ`, flagged [`Status::IllConditioned`] (a
//! solution exists, so the node is not a failure; its `κ` is reported so callers who
//! need the bound can leave the row out). Most such nodes are points within about
//! `0.1 h` of the boundary of the cloud, where the gap must shrink like the distance `δ`
//! to the boundary and the derivatives grow like `h/δ` (measured: `κ ≈ 10 h/δ`, errors
//! up to `10⁸ ×` the median); a few are interior nodes just above the bound (measured
//! on 400-point clouds: best `κ` of 51–70 at 1–6 h from the hull). `kappa_max = ∞`
//! accepts the first solution (the gap blends and widenings alone).
//!
//! *Defaults.* [`GapMode::Adaptive`] with `kappa_max = 50` is the default: it gives
//! shape functions at every node that has a solution, re-solves the rows above the
//! bound and flags those it cannot bring under it (`κ` and the status are reported);
//! [`GapMode::Fixed`] is the document's method (one solve with `g* = 0.25` and `3h`).
//!
//! *Nodes without any solution* are explained exactly ([`Surround`], module `hull`):
//! a point on the convex hull of the cloud (no neighbourhood surrounds it: retries are
//! skipped), a point not strictly inside the hull of its widest neighbourhood (a larger
//! `cutoff` helps), or a point inside it (too few neighbours, or a numerical failure).
//!
//! ## Neighbourhoods from a particle set
//!
//! [`from_particles`] and [`laplacian_from_particles`] take a
//! [`ParticleSet`]: its one kd-tree gives `h` (2D: the
//! distance to the 6th nearest other particle, [`H_NEIGHBOUR`]; 1D: [`h_1d_rule`]), the
//! neighbour lists within `cutoff·h` (CSR with `u32` indices, used in place) and the
//! wider neighbourhoods of the retries. The evaluation nodes are solved in the
//! kd-tree's leaf order, so consecutive nodes read the same neighbours' coordinates
//! (cache locality), and the rows are put back in the caller's order in one pass.
//!
//! ## h in 1D
//!
//! [`h_1d_rule`]: the farther of the two immediate neighbours in sorted order (ends:
//! the only one), document §7.2.3. In 2D the document uses the distance to the 6th
//! nearest other particle (`kdtree::local_h(points, 6)`).

mod derivatives;
mod engine;
mod galerkin;
mod hull;
mod newton;

use crate::linalg::sparse::Csr;
use crate::particles::ParticleSet;
use crate::{Error, Result};

pub use galerkin::{galerkin_laplacian, hat_weights, GalerkinLaplacian};

/// Which maximum-entropy family.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// Second-order max-ent with gap tensor `g` (features `y`, `y yᵀ − g`).
    Sme,
    /// Local max-ent with fixed `β = γ/h²` (features `y`, prior `−β|y|²`).
    Lme,
}

impl Method {
    /// The name used by the Python API (`"sme"`, `"lme"`).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Method::Sme => "sme",
            Method::Lme => "lme",
        }
    }
}

/// What to do at a node whose first solve fails or is ill-conditioned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GapMode {
    /// Keep the requested gap and neighbourhood: one solve per node, failures reported.
    Fixed,
    /// Retry (module doc): the gap blended towards the LME second moment, wider
    /// neighbourhoods, and re-solves of ill-conditioned SME nodes.
    Adaptive,
}

impl GapMode {
    /// The name used by the Python API (`"fixed"`, `"adaptive"`).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            GapMode::Fixed => "fixed",
            GapMode::Adaptive => "adaptive",
        }
    }
}

/// Neighbourhood widenings (factors of `cutoff`) tried by [`GapMode::Adaptive`].
pub const WIDEN: [f64; 2] = [1.5, 2.25];

/// In 2D (and 3D), `h` is the distance to this nearest other particle (document §7.2.3).
pub const H_NEIGHBOUR: usize = 6;

/// Parameters of the max-ent shape functions. [`MaxEntParams::default`] is the one
/// definition of the defaults (the Python API reads them from it).
#[derive(Clone, Debug, PartialEq)]
pub struct MaxEntParams {
    /// SME or LME.
    pub method: Method,
    /// Dimensionless isotropic gap `g* = g/h²` (SME), default 0.25 (document §7.2.3).
    pub g_star: f64,
    /// Optional dimensionless symmetric positive definite gap tensor `g/h²` (SME); its
    /// upper-left `D × D` block replaces `g*·I` when set.
    pub g_tensor: Option<[[f64; 3]; 3]>,
    /// `γ = β h²` (LME, and the LME reference of the adaptive gap), default 0.8.
    pub gamma: f64,
    /// Neighbour radius in units of h for neighbourhoods built from a particle set
    /// ([`from_particles`]), default 3. (The functions taking neighbour lists use the
    /// lists they are given.)
    pub cutoff: f64,
    /// Newton tolerance on `‖F‖_∞` in scaled features, default 1e-13.
    pub tol: f64,
    /// Newton iteration limit, default 100.
    pub max_iter: usize,
    /// Retry strategy, default [`GapMode::Adaptive`].
    pub gap_mode: GapMode,
    /// Blend steps `t = 2^-1 … 2^-max_gap_halvings` (then `t = 0`) of the adaptive
    /// gap, default 6.
    pub max_gap_halvings: u32,
    /// Bound on the error indicator `κ_b` of an SME node (module doc) above which the
    /// adaptive strategy re-solves it; without a solution below it the row of the
    /// smallest `κ` is kept ([`Status::IllConditioned`]); `f64::INFINITY` disables the
    /// test. Default 50.
    pub kappa_max: f64,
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
            gap_mode: GapMode::Adaptive,
            max_gap_halvings: 6,
            kappa_max: 50.0,
        }
    }
}

impl MaxEntParams {
    /// Check the parameter ranges (the Python layer only coerces types).
    ///
    /// # Errors
    /// [`Error::InvalidInput`] naming the parameter.
    pub fn validate<const D: usize>(&self) -> Result<()> {
        if !(1..=3).contains(&D) {
            return Err(Error::InvalidInput(format!(
                "max-ent supports 1 to 3 dimensions, got {D}"
            )));
        }
        let bad = |what: String| Err(Error::InvalidInput(what));
        if !(self.tol.is_finite() && self.tol > 0.0) {
            return bad(format!(
                "tol must be a finite positive number, got {}",
                self.tol
            ));
        }
        if self.max_iter == 0 {
            return bad("max_iter must be >= 1".into());
        }
        if self.max_gap_halvings > 60 {
            return bad(format!(
                "max_gap_halvings must be at most 60, got {}",
                self.max_gap_halvings
            ));
        }
        if !(self.gamma.is_finite() && self.gamma >= 0.0) {
            return bad(format!("gamma must be finite and >= 0, got {}", self.gamma));
        }
        if !(self.cutoff.is_finite() && self.cutoff > 0.0) {
            return bad(format!(
                "cutoff must be a finite positive number, got {}",
                self.cutoff
            ));
        }
        if self.kappa_max.is_nan() || self.kappa_max <= 0.0 {
            return bad(format!(
                "kappa_max must be > 0 (inf disables the test), got {}",
                self.kappa_max
            ));
        }
        if self.method == Method::Sme {
            match self.g_tensor {
                None => {
                    if !(self.g_star.is_finite() && self.g_star > 0.0) {
                        return bad(format!(
                            "g_star must be a finite positive number, got {}",
                            self.g_star
                        ));
                    }
                }
                Some(_) => {
                    let g = gap_tensor::<D>(self);
                    for k in 0..D {
                        for l in 0..D {
                            if !g[k][l].is_finite() || g[k][l] != g[l][k] {
                                return bad("a g_star tensor must be finite and symmetric".into());
                            }
                        }
                    }
                    let m = nalgebra::DMatrix::from_fn(D, D, |k, l| g[k][l]);
                    if m.cholesky().is_none() {
                        return bad("a g_star tensor must be positive definite".into());
                    }
                }
            }
        }
        Ok(())
    }
}

/// Outcome of one node's solve. [`Status::ALL`] is the table of codes (the Python
/// API reads it from here).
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
    /// Solved; the first solve was ill-conditioned (`κ > kappa_max`) and a retry with a
    /// wider neighbourhood or an adapted gap passed.
    Resolved = 4,
    /// Solved, but no solution found has `κ ≤ kappa_max` (typically a point within
    /// ~0.1 h of the boundary of the cloud): the row of the smallest `κ` is kept, flagged.
    IllConditioned = 5,
}

impl Status {
    /// Every status, in code order.
    pub const ALL: [Status; 6] = [
        Status::Solved,
        Status::TooFewNeighbours,
        Status::Infeasible,
        Status::NotConverged,
        Status::Resolved,
        Status::IllConditioned,
    ];

    /// The code as stored in the reports (`0` = solved at the first attempt).
    #[must_use]
    pub fn code(self) -> u8 {
        self as u8
    }

    /// Whether the node has shape functions (its row is filled).
    #[must_use]
    pub fn is_solved(self) -> bool {
        matches!(
            self,
            Status::Solved | Status::Resolved | Status::IllConditioned
        )
    }

    /// A short name for tables and messages.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Status::Solved => "solved",
            Status::TooFewNeighbours => "too few neighbours",
            Status::Infeasible => "infeasible",
            Status::NotConverged => "not converged",
            Status::Resolved => "re-solved: ill-conditioned",
            Status::IllConditioned => "ill-conditioned",
        }
    }

    /// A one-line explanation.
    #[must_use]
    pub fn reason(self) -> &'static str {
        match self {
            Status::Solved => "solved",
            Status::TooFewNeighbours => "too few neighbours for the constraints",
            Status::Infeasible => {
                "no minimiser: the point lies outside the hull of its neighbours' features \
                 (gap too large, or a boundary node)"
            }
            Status::NotConverged => "Newton did not converge",
            Status::Resolved => {
                "solved after a retry: the first solve was ill-conditioned (kappa > kappa_max)"
            }
            Status::IllConditioned => {
                "solved, but every solution found is ill-conditioned (kappa > kappa_max); the \
                 row of the smallest kappa is kept"
            }
        }
    }
}

/// Why a node without a solution has none (exact tests, module `hull`; 1D and 2D).
#[repr(u8)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Surround {
    /// Not examined (solved nodes, or `D > 2`).
    Unknown = 0,
    /// The point is strictly inside the hull of its neighbours: a solution exists in
    /// principle (too few neighbours for SME, or a numerical failure).
    Inside = 1,
    /// The point is not strictly inside the hull of its widest neighbourhood, but is
    /// inside the cloud's hull: a larger cutoff surrounds it.
    NotInside = 2,
    /// The point is on the convex hull of the cloud: no neighbourhood surrounds it and
    /// no max-ent shape functions exist there.
    OnHull = 3,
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
    /// The node of each row: the particle index (neighbourhoods from a particle set) or
    /// the evaluation point's index (given neighbour lists). Errors name these.
    pub nodes: Vec<usize>,
    /// Outcome per evaluation point.
    pub status: Vec<Status>,
    /// Newton iterations (of the accepted attempt, or of the first one if none was).
    pub iterations: Vec<u32>,
    /// Final `‖F‖_∞` (scaled; NaN when no iteration ran).
    pub residual: Vec<f64>,
    /// Fraction `t` of the requested gap kept by [`GapMode::Adaptive`]:
    /// `ĝ = C⁰ + t (ĝ_requested − C⁰)`, `t ∈ {1, 1/2, …, 2^-k, 0}` (1 for LME and
    /// [`GapMode::Fixed`]).
    pub gap_scale: Vec<f64>,
    /// Isotropic factor `σ` of the requested gap used by a retry of an ill-conditioned or
    /// failed SME node (`ĝ = σ ĝ_requested`, `σ ∈ {2, 1/2, 1/4}`; 1 otherwise).
    pub gap_factor: Vec<f64>,
    /// The scaled gap `ĝ = g/h²` actually used, `D × D` row-major per node (zeros for LME).
    pub gap: Vec<f64>,
    /// Neighbour radius used, in units of h (NaN for given neighbour lists).
    pub cutoff: Vec<f64>,
    /// The error indicator `κ_b` of the accepted SME attempt (module doc; NaN for LME
    /// and for nodes without a solution).
    pub kappa: Vec<f64>,
    /// For nodes without a solution: why ([`Surround::Unknown`] otherwise).
    pub surround: Vec<Surround>,
}

impl NodeReport {
    /// Indices (rows) of the nodes that have no solution.
    #[must_use]
    pub fn failed(&self) -> Vec<usize> {
        (0..self.status.len())
            .filter(|&i| !self.status[i].is_solved())
            .collect()
    }

    /// `Ok` if every node has a solution, else [`Error::Infeasible`] naming every failed
    /// node, its status and, per group of failures, why and what to do about it.
    ///
    /// # Errors
    /// [`Error::Infeasible`] when some node has no solution.
    pub fn check(&self, params: &MaxEntParams) -> Result<()> {
        let failed = self.failed();
        if failed.is_empty() {
            return Ok(());
        }
        Err(Error::Infeasible {
            message: engine::failure_message(self, &failed, params),
            nodes: failed.iter().map(|&r| self.nodes[r]).collect(),
            status: failed.iter().map(|&r| self.status[r].code()).collect(),
        })
    }

    /// Number of solved nodes whose gap was changed by the adaptive strategy.
    #[must_use]
    pub fn num_adapted(&self) -> usize {
        (0..self.status.len())
            .filter(|&i| {
                self.status[i].is_solved() && (self.gap_scale[i] < 1.0 || self.gap_factor[i] != 1.0)
            })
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
    /// `h` per evaluation point.
    pub h: Vec<f64>,
    /// Per-node diagnostics.
    pub report: NodeReport,
}

/// The max-ent Laplacian operator: row b is `Σ_i ∂²s_a/∂x_i² (x_b)`.
#[derive(Clone, Debug, PartialEq)]
pub struct LaplacianOperator {
    /// The operator (rows: evaluation points, columns: particles).
    pub matrix: Csr,
    /// `h` per evaluation point.
    pub h: Vec<f64>,
    /// Per-node diagnostics.
    pub report: NodeReport,
}

pub(crate) fn gap_tensor<const D: usize>(p: &MaxEntParams) -> [[f64; D]; D] {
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

fn output_of(want: Derivs) -> derivatives::Output {
    derivatives::Output {
        values: true,
        gradient: want >= Derivs::Gradient,
        hessian: want >= Derivs::Hessian,
        laplacian: false,
    }
}

fn into_shape_functions<const D: usize>(
    mats: Vec<Csr>,
    want: Derivs,
    h: Vec<f64>,
    report: NodeReport,
) -> ShapeFunctions<D> {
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
    ShapeFunctions {
        values,
        gradient,
        hessian,
        h,
        report,
    }
}

/// Max-ent shape functions (and derivatives) at the evaluation points `at`, from given
/// neighbour lists.
///
/// `nbr_indptr`/`nbr_indices` (CSR over evaluation points) list the particles
/// (indices into `points`) each shape-function set is built from, in any order and
/// without repetitions; `h[b]` is the length scale of evaluation point `b`
/// (2D: distance to the 6th nearest other particle, 1D: [`h_1d_rule`]). The
/// neighbourhoods are not widened ([`from_particles`] does that); the adaptive gap and
/// the re-solves of ill-conditioned nodes are done on the given lists.
///
/// # Errors
/// [`Error::InvalidInput`] / [`Error::NonFinite`] for malformed input. Nodes whose
/// problem has no solution are *not* errors: see `report.status` and
/// [`NodeReport::check`].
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
    let (mats, report) = engine::from_lists(
        points,
        at,
        nbr_indptr,
        nbr_indices,
        h,
        params,
        output_of(want),
    )?;
    Ok(into_shape_functions(mats, want, h.to_vec(), report))
}

/// The max-ent Laplacian operator from given neighbour lists: row b holds
/// `Σ_i ∂²s_a/∂x_i² (x_b)` — only the `D` diagonal second-derivative solves are done.
/// Arguments as in [`shape_functions`].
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
    let (mut mats, report) = engine::from_lists(
        points,
        at,
        nbr_indptr,
        nbr_indices,
        h,
        params,
        engine::LAPLACIAN_ONLY,
    )?;
    Ok(LaplacianOperator {
        matrix: mats.remove(0),
        h: h.to_vec(),
        report,
    })
}

/// The max-ent Laplacian at the origin of each of `h.len()` neighbourhoods given as
/// offsets: row `r` is built from the particles at `offsets[indptr[r]..indptr[r + 1]]`
/// relative to its evaluation point (include the node itself as `[0; D]` if it is a
/// particle), with length scale `h[r]`; the columns of the matrix index `offsets`, and
/// row `r`'s entries follow its offsets in order. For neighbourhoods a caller already
/// has as separations, e.g. minimum-image ones in a periodic box, rebuilt every step of
/// a simulation. The adaptive gap and the re-solves of ill-conditioned nodes run on the
/// given neighbourhoods (no widening); a node outside the hull of its neighbours gets an
/// empty row and [`Surround::NotInside`] at once.
///
/// # Errors
/// [`Error::InvalidInput`] / [`Error::NonFinite`] for malformed input. Nodes without a
/// solution are *not* errors: see `report.status`.
///
/// # Example
/// ```
/// use _core::operators::maxent::{laplacian_from_offsets, MaxEntParams};
/// // a 5 × 5 lattice around the origin: the Laplacian of x² + y² is 4
/// let y: Vec<[f64; 2]> = (0..25).map(|k| [f64::from(k % 5) - 2.0, f64::from(k / 5) - 2.0]).collect();
/// let op = laplacian_from_offsets(&y, &[0, 25], &[1.5], &MaxEntParams::default()).unwrap();
/// let (cols, l) = op.matrix.row(0);
/// let lap: f64 = cols.iter().zip(l).map(|(&k, &w)| w * (y[k][0] * y[k][0] + y[k][1] * y[k][1])).sum();
/// assert!((lap - 4.0).abs() < 1e-10);
/// ```
pub fn laplacian_from_offsets<const D: usize>(
    offsets: &[[f64; D]],
    indptr: &[usize],
    h: &[f64],
    params: &MaxEntParams,
) -> Result<LaplacianOperator> {
    let (mut mats, report) =
        engine::from_offsets(offsets, indptr, h, params, engine::LAPLACIAN_ONLY)?;
    Ok(LaplacianOperator {
        matrix: mats.remove(0),
        h: h.to_vec(),
        report,
    })
}

/// Max-ent shape functions (and derivatives) at the particles `at` of `set` (all of
/// them if `None`; rows follow `at`), with `h`, the neighbourhoods within
/// `params.cutoff · h` and the retries of the adaptive strategy all from the set's one
/// kd-tree (module doc, "Neighbourhoods from a particle set").
///
/// # Errors
/// [`Error::InvalidInput`] for bad parameters, an index in `at` out of range, a
/// periodic domain (not implemented) or coincident particles (`h = 0`);
/// [`Error::TooFewPoints`] for fewer than `H_NEIGHBOUR + 1` particles (2D) or 2 (1D).
/// Nodes without a solution are *not* errors: see [`NodeReport::check`].
///
/// # Example
/// ```
/// use _core::operators::maxent::{from_particles, Derivs, MaxEntParams};
/// use _core::particles::ParticleSet;
/// let x: Vec<[f64; 1]> = (0..21).map(|i| [f64::from(i) / 20.0]).collect();
/// let set = ParticleSet::new(x.clone(), None).unwrap();
/// let sf = from_particles(&set, Some(&[10]), &MaxEntParams::default(), Derivs::Hessian).unwrap();
/// let (cols, d2) = sf.hessian.as_ref().unwrap()[0].row(0);
/// let lap_x2: f64 = cols.iter().zip(d2).map(|(&a, &v)| v * x[a][0] * x[a][0]).sum();
/// assert!((lap_x2 - 2.0).abs() < 1e-9);
/// ```
pub fn from_particles<const D: usize>(
    set: &ParticleSet<D>,
    at: Option<&[usize]>,
    params: &MaxEntParams,
    want: Derivs,
) -> Result<ShapeFunctions<D>> {
    let (mats, h, report) = engine::from_set(set, at, params, output_of(want))?;
    Ok(into_shape_functions(mats, want, h, report))
}

/// The max-ent Laplacian at the particles `at` of `set` (all if `None`), as
/// [`from_particles`] with only the Laplacian row computed.
///
/// # Errors
/// As [`from_particles`].
pub fn laplacian_from_particles<const D: usize>(
    set: &ParticleSet<D>,
    at: Option<&[usize]>,
    params: &MaxEntParams,
) -> Result<LaplacianOperator> {
    let (mut mats, h, report) = engine::from_set(set, at, params, engine::LAPLACIAN_ONLY)?;
    Ok(LaplacianOperator {
        matrix: mats.remove(0),
        h,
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
