//! First and second derivatives of `s_a` with respect to the evaluation point, by the
//! implicit function theorem on `F(θ(ξ), ξ) = 0`, reusing the Cholesky factor of `H`
//! from the last Newton iterate for all `D + D(D+1)/2` right-hand sides (document
//! §7.2.2). The formulas are derived in the module doc of [`super`] (§ "Derivatives").

use nalgebra::SVector;

use super::newton::{FeatureMap, NodeSolution, Scratch};

/// Which streams to write into `Scratch::out`, in this order: `s` (if `values`), `∂_i s`
/// (`D`, if `gradient`), `∂_i∂_j s` at `i*D + j` (`D²`, if `hessian`), `Σ_i ∂_i∂_i s`
/// (if `laplacian`). The Laplacian stream is summed over `i` in the same order whether
/// or not the Hessian is written too, so both give bit-identical traces.
#[derive(Clone, Copy, PartialEq, Eq, Debug, Default)]
pub(crate) struct Output {
    pub values: bool,
    pub gradient: bool,
    pub hessian: bool,
    pub laplacian: bool,
}

impl Output {
    /// Number of output streams for dimension `d`.
    pub fn streams(self, d: usize) -> usize {
        usize::from(self.values)
            + if self.gradient { d } else { 0 }
            + if self.hessian { d * d } else { 0 }
            + usize::from(self.laplacian)
    }
    /// Whether any derivative (hence the first-derivative solves) is needed.
    fn any_derivative(self) -> bool {
        self.gradient || self.hessian || self.laplacian
    }
    /// Whether second derivatives are needed.
    fn second(self) -> bool {
        self.hessian || self.laplacian
    }
    /// Index of the first gradient stream.
    fn grad0(self) -> usize {
        usize::from(self.values)
    }
    /// Index of the first Hessian stream.
    fn hess0(self, d: usize) -> usize {
        self.grad0() + if self.gradient { d } else { 0 }
    }
    /// Index of the Laplacian stream.
    pub fn lap(self, d: usize) -> usize {
        self.hess0(d) + if self.hessian { d * d } else { 0 }
    }
}

#[inline]
fn dot<const M: usize>(a: &[f64; M], b: &[f64; M]) -> f64 {
    let mut s = 0.0;
    for k in 0..M {
        s += a[k] * b[k];
    }
    s
}

/// An `SVector` as a plain array (the loops below index arrays, not matrices).
#[inline]
fn arr<const M: usize>(v: &SVector<f64, M>) -> [f64; M] {
    v.data.0[0]
}

/// Fill `sc.out` for a solved node (`sc.e` holds `s_a`), scale `h`.
pub(crate) fn derivatives<const D: usize, const M: usize, F: FeatureMap<D, M>>(
    fm: &F,
    sc: &mut Scratch<D, M>,
    sol: &NodeSolution<M>,
    h: f64,
    what: Output,
) {
    let n = sc.phi.len();
    let nstreams = what.streams(D);
    sc.out.resize_with(nstreams, Vec::new);
    for o in &mut sc.out {
        o.clear();
        o.resize(n, 0.0);
    }
    if what.values {
        sc.out[0].copy_from_slice(&sc.e);
    }
    if !what.any_derivative() {
        return;
    }
    sc.dphi.clear();
    for a in 0..n {
        let y = &sc.y[a];
        sc.dphi.push(std::array::from_fn(|i| fm.dphi(y, i)));
    }
    let s = &sc.e;
    let theta = arr(&sol.theta);
    // ---- first derivatives: H θ_i = −[Σ s_a φ_a (g_a^i − ḡ^i) + Σ s_a ∂_iφ_a]
    let mut theta_i = [[0.0f64; M]; D];
    for i in 0..D {
        // g_a^i = ∂_i f_a|_θ = θ·∂_iφ_a + ∂_i q_a
        let mut gbar = 0.0;
        for a in 0..n {
            let g = dot(&theta, &sc.dphi[a][i]) + fm.dprior(&sc.y[a], i);
            sc.u[a][i] = g;
            gbar += s[a] * g;
        }
        let mut rhs = [0.0f64; M];
        for a in 0..n {
            let w = s[a] * (sc.u[a][i] - gbar);
            let dp = &sc.dphi[a][i];
            let pa = &sc.phi[a];
            for k in 0..M {
                rhs[k] += w * pa[k] + s[a] * dp[k];
            }
        }
        theta_i[i] = arr(&-sol.chol.solve(&SVector::from(rhs)));
        // ũ_a^i = u_a^i − ⟨u^i⟩ with u_a^i = g_a^i + θ_i·φ_a
        let mut ubar = 0.0;
        for a in 0..n {
            let u = sc.u[a][i] + dot(&theta_i[i], &sc.phi[a]);
            sc.u[a][i] = u;
            ubar += s[a] * u;
        }
        for a in 0..n {
            sc.u[a][i] -= ubar;
        }
    }
    let inv_h = 1.0 / h;
    if what.gradient {
        let g0 = what.grad0();
        for i in 0..D {
            let out = &mut sc.out[g0 + i];
            for a in 0..n {
                out[a] = s[a] * sc.u[a][i] * inv_h;
            }
        }
    }
    if !what.second() {
        return;
    }
    let (h0, lap) = (what.hess0(D), what.lap(D));
    if what.laplacian {
        sc.lap_xi.clear();
        sc.lap_xi.resize(n, 0.0);
    }
    // ---- second derivatives, pair (i, j): same H, new right-hand side
    let inv_h2 = inv_h * inv_h;
    // the line-search buffer is free after the solve: it holds w̃_a, then t_a
    let mut tbuf = std::mem::take(&mut sc.e_trial);
    for i in 0..D {
        let j_range = if what.hessian { i..D } else { i..i + 1 };
        for j in j_range {
            // w̃_a = θ_j·∂_iφ_a + θ_i·∂_jφ_a (+ a constant that cancels in w̃_a − ⟨w̃⟩)
            let mut wbar = 0.0;
            let mut cij = 0.0;
            for a in 0..n {
                let w = dot(&theta_i[j], &sc.dphi[a][i]) + dot(&theta_i[i], &sc.dphi[a][j]);
                tbuf[a] = w;
                wbar += s[a] * w;
                cij += s[a] * sc.u[a][i] * sc.u[a][j];
            }
            // t_a = ũ^i ũ^j − C_ij + w̃_a − ⟨w̃⟩ ; rhs = −[Σ s φ t + Σ s (ũ^i ∂_jφ + ũ^j ∂_iφ) + ∂_ijφ]
            let mut rhs: [f64; M] = fm.d2phi(i, j);
            for a in 0..n {
                let ta = sc.u[a][i] * sc.u[a][j] - cij + tbuf[a] - wbar;
                tbuf[a] = ta;
                let dpi = &sc.dphi[a][i];
                let dpj = &sc.dphi[a][j];
                let pa = &sc.phi[a];
                let (wi, wj) = (s[a] * sc.u[a][i], s[a] * sc.u[a][j]);
                let wt = s[a] * ta;
                for k in 0..M {
                    rhs[k] += wt * pa[k] + wi * dpj[k] + wj * dpi[k];
                }
            }
            let theta_ij_v = -sol.chol.solve(&SVector::from(rhs));
            let vbar = theta_ij_v.dot(&sol.grad); // = Σ s_a θ_ij·φ_a
            let theta_ij = arr(&theta_ij_v);
            for a in 0..n {
                // ∂²s_a/∂ξ_i∂ξ_j, then in x (the same product as one expression)
                let d2_xi = s[a] * (tbuf[a] + dot(&theta_ij, &sc.phi[a]) - vbar);
                let d2 = d2_xi * inv_h2;
                if what.hessian {
                    sc.out[h0 + i * D + j][a] = d2;
                    sc.out[h0 + j * D + i][a] = d2;
                }
                if what.laplacian && i == j {
                    sc.out[lap][a] += d2;
                    sc.lap_xi[a] += d2_xi;
                }
            }
        }
    }
    sc.e_trial = tbuf;
}
