//! Fixed wall particles with the generalized wall boundary condition of Adami, Hu &
//! Adams (2012), "A generalized wall boundary condition for smoothed particle
//! hydrodynamics", J. Comput. Phys. 231, 7057–7075.
//!
//! Several layers of wall particles (enough to fill the kernel support of a fluid
//! particle touching the wall) enter every fluid sum as ordinary particles. Their
//! pressure is extrapolated from the fluid around them, including the hydrostatic
//! head across the gap,
//!
//! `p_w = [Σ_f p_f W_wf + (g − a_w) · Σ_f ρ_f (x_w − x_f) W_wf] / Σ_f W_wf`,
//!
//! (`g` the body acceleration, `a_w = 0` for fixed walls); their density follows from
//! the inverted equation of state, `ρ_w = ρ(p_w)`, and their volume is `V_w = m_w/ρ_w`.
//! No-slip enters the viscous terms only, through the extrapolated velocity
//! `ṽ_w = 2 v_w − Σ_f v_f W_wf / Σ_f W_wf` (zero shear velocity at the wall surface,
//! halfway between the last fluid and the first wall layer). A wall particle with no
//! fluid within the support keeps `p_w = p_b` (clamped like the fluid), `ṽ_w = v_w`.
//! The fluid cannot leak: the extrapolated pressure grows with the fluid pressure and
//! the hydrostatic head, so a fluid particle approaching a wall meets a wall pressure at
//! least as large as its own.

use rayon::prelude::*;

use super::state::{norm2, State};
use super::Ctx;

/// What a wall particle gets from its fluid neighbours.
#[derive(Debug, Clone, Copy)]
struct WallValue<const D: usize> {
    p: f64,
    rho: f64,
    vol: f64,
    v: [f64; D],
}

impl<const D: usize> Default for WallValue<D> {
    fn default() -> Self {
        Self {
            p: 0.0,
            rho: 0.0,
            vol: 0.0,
            v: [0.0; D],
        }
    }
}

/// The wall particles of a simulation and a scratch buffer for their values.
#[derive(Debug, Clone)]
pub struct Walls<const D: usize> {
    idx: Vec<u32>,
    out: Vec<WallValue<D>>,
}

impl<const D: usize> Walls<D> {
    /// The walls among the particles of `fluid` (the `false` entries).
    #[must_use]
    pub fn new(fluid: &[bool]) -> Self {
        #[allow(clippy::cast_possible_truncation)]
        let idx: Vec<u32> = (0..fluid.len())
            .filter(|&a| !fluid[a])
            .map(|a| a as u32)
            .collect();
        let out = vec![WallValue::default(); idx.len()];
        Self { idx, out }
    }

    /// Number of wall particles.
    #[must_use]
    pub fn len(&self) -> usize {
        self.idx.len()
    }

    /// Whether there are no wall particles.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.idx.is_empty()
    }

    /// Extrapolate pressure, density, volume and no-slip velocity to every wall particle
    /// (fluid `p`, `ρ` and `v` must be current), and copy the fluid velocities into
    /// `v_visc`.
    pub fn update(&mut self, ctx: &Ctx<'_, D>, st: &mut State<D>) {
        let (pts, lists, k, metric) = (ctx.points, ctx.lists, ctx.kernel, ctx.metric);
        let rc2 = k.radius2();
        let g = ctx.phys.body;
        let eos = &ctx.phys.eos;
        {
            let st: &State<D> = st;
            self.out
                .par_iter_mut()
                .zip(self.idx.par_iter())
                .with_min_len(128)
                .with_max_len(super::PAIR_CHUNK)
                .for_each(|(out, &w)| {
                    let w = w as usize;
                    let xw = pts[w];
                    let (mut sw, mut sp) = (0.0, 0.0);
                    let mut sr = [0.0; D];
                    let mut sv = [0.0; D];
                    for &f in lists.row(w) {
                        let f = f as usize;
                        if !st.fluid[f] {
                            continue;
                        }
                        let dx = metric.sep(&xw, &pts[f]);
                        let r2 = norm2(&dx);
                        if r2 >= rc2 {
                            continue;
                        }
                        let wk = k.w(r2.sqrt());
                        sw += wk;
                        sp += st.p[f] * wk;
                        let rw = st.rho[f] * wk;
                        for i in 0..D {
                            sr[i] += rw * dx[i];
                            sv[i] += st.v[f][i] * wk;
                        }
                    }
                    let vw = st.v[w];
                    let (p, v) = if sw > 0.0 {
                        let mut gr = 0.0;
                        let mut v = [0.0; D];
                        for i in 0..D {
                            gr += g[i] * sr[i];
                            v[i] = 2.0 * vw[i] - sv[i] / sw;
                        }
                        (eos.clamped((sp + gr) / sw), v)
                    } else {
                        (eos.clamped(eos.background), vw)
                    };
                    let rho = eos.density(p);
                    *out = WallValue {
                        p,
                        rho,
                        vol: st.m[w] / rho,
                        v,
                    };
                });
        }
        for (o, &w) in self.out.iter().zip(&self.idx) {
            let w = w as usize;
            st.p[w] = o.p;
            st.rho[w] = o.rho;
            st.vol[w] = o.vol;
            st.v_visc[w] = o.v;
        }
        let State {
            fluid, v, v_visc, ..
        } = st;
        v_visc
            .par_iter_mut()
            .zip(v.par_iter())
            .zip(fluid.par_iter())
            .with_min_len(1024)
            .for_each(|((o, v), &f)| {
                if f {
                    *o = *v;
                }
            });
    }
}
