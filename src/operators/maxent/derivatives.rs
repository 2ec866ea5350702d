//! First and second derivatives of `s_a` with respect to the evaluation point, by the
//! implicit function theorem on `F(θ(ξ), ξ) = 0`, reusing the Cholesky factor of `H`
//! from the last Newton iterate for all `D + D(D+1)/2` right-hand sides (document
//! §7.2.2). The formulas are derived in the module doc of [`super`] (§ "Derivatives").

use nalgebra::SVector;

use super::newton::{FeatureMap, NodeSolution, Scratch};

/// What to write into `Scratch::out`.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub(crate) enum Output {
    /// `out[0] = s`.
    Values,
    /// `out[0] = s`, `out[1 + i] = ∂_i s`.
    Gradient,
    /// as `Gradient`, plus `out[1 + D + i*D + j] = ∂_i∂_j s`.
    Hessian,
    /// `out[0] = Σ_i ∂_i∂_i s` only.
    Laplacian,
}

impl Output {
    /// Number of output streams for dimension `d`.
    pub fn streams(self, d: usize) -> usize {
        match self {
            Output::Values | Output::Laplacian => 1,
            Output::Gradient => 1 + d,
            Output::Hessian => 1 + d + d * d,
        }
    }
}

#[inline]
fn dot<const M: usize>(a: &SVector<f64, M>, b: &[f64; M]) -> f64 {
    let mut s = 0.0;
    for k in 0..M {
        s += a[k] * b[k];
    }
    s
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
    for o in &mut sc.out {
        o.clear();
        o.resize(n, 0.0);
    }
    if what != Output::Laplacian {
        sc.out[0].copy_from_slice(&sc.e);
    }
    if what == Output::Values {
        return;
    }
    sc.dphi.clear();
    for a in 0..n {
        let y = &sc.y[a];
        sc.dphi.push(std::array::from_fn(|i| fm.dphi(y, i)));
    }
    let s = &sc.e;
    let theta = &sol.theta;
    // ---- first derivatives: H θ_i = −[Σ s_a φ_a (g_a^i − ḡ^i) + Σ s_a ∂_iφ_a]
    let mut theta_i = [SVector::<f64, M>::zeros(); D];
    for i in 0..D {
        // g_a^i = ∂_i f_a|_θ = θ·∂_iφ_a + ∂_i q_a
        let mut gbar = 0.0;
        for a in 0..n {
            let g = dot(theta, &sc.dphi[a][i]) + fm.dprior(&sc.y[a], i);
            sc.u[a][i] = g;
            gbar += s[a] * g;
        }
        let mut rhs = SVector::<f64, M>::zeros();
        for a in 0..n {
            let w = s[a] * (sc.u[a][i] - gbar);
            let dp = &sc.dphi[a][i];
            for k in 0..M {
                rhs[k] += w * sc.phi[a][k] + s[a] * dp[k];
            }
        }
        theta_i[i] = -sol.chol.solve(&rhs);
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
    if what != Output::Laplacian {
        for i in 0..D {
            for a in 0..n {
                sc.out[1 + i][a] = s[a] * sc.u[a][i] * inv_h;
            }
        }
    }
    if what == Output::Gradient {
        return;
    }
    // ---- second derivatives, pair (i, j): same H, new right-hand side
    let inv_h2 = inv_h * inv_h;
    // the line-search buffer is free after the solve: it holds w̃_a, then t_a
    let mut tbuf = std::mem::take(&mut sc.e_trial);
    for i in 0..D {
        let j_range = if what == Output::Laplacian {
            i..i + 1
        } else {
            i..D
        };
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
            let mut rhs = SVector::<f64, M>::from(fm.d2phi(i, j));
            for a in 0..n {
                let ta = sc.u[a][i] * sc.u[a][j] - cij + tbuf[a] - wbar;
                tbuf[a] = ta;
                let dpi = &sc.dphi[a][i];
                let dpj = &sc.dphi[a][j];
                let (wi, wj) = (s[a] * sc.u[a][i], s[a] * sc.u[a][j]);
                let wt = s[a] * ta;
                for k in 0..M {
                    rhs[k] += wt * sc.phi[a][k] + wi * dpj[k] + wj * dpi[k];
                }
            }
            let theta_ij = -sol.chol.solve(&rhs);
            let vbar = theta_ij.dot(&sol.grad); // = Σ s_a θ_ij·φ_a
            for a in 0..n {
                let d2 = s[a] * (tbuf[a] + dot(&theta_ij, &sc.phi[a]) - vbar) * inv_h2;
                if what == Output::Laplacian {
                    sc.out[0][a] += d2;
                } else {
                    sc.out[1 + D + i * D + j][a] = d2;
                    sc.out[1 + D + j * D + i][a] = d2;
                }
            }
        }
    }
    sc.e_trial = tbuf;
}
