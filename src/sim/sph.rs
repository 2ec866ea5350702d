//! The SPH scheme of the document (§4.3.2): kernel-sum volumes and the pressure force of
//! the generic formulation (eq. 4.14) with them, plus the viscous operators.
//!
//! * Volumes: `1/V_a = Σ_b W_ab` over every particle (fluid and wall, `b = a` included),
//!   `ρ_a = m_a / V_a`.
//! * Pressure (eq. 4.17 = eq. 4.14 for these volumes, since
//!   `∂V_b/∂r_a = −V_b² ∂(Σ_c W_bc)/∂r_a`):
//!   `m_a dv_a/dt = −Σ_{b≠a} (V_a² p_a + V_b² p_b) ∇_a W_ab`, `∇_a W_ab = F(r_ab) x_ab`.
//!   The pair term is antisymmetric and central: linear and angular momentum are
//!   conserved to round-off.
//! * Viscosity `ν∇²v`, two pairwise-antisymmetric operators (`x_ab = x_a − x_b`,
//!   `v_ab = v_a − v_b`, `ρ̄ = (ρ_a + ρ_b)/2`):
//!   - [`ViscousOperator::Morris`] (Morris, Fox & Zhu 1997, J. Comput. Phys. 136; the document's eq. 5.5
//!     with Brookshaw's factor 2): `m_a dv_a/dt = Σ_b 2ν ρ̄ V_a V_b F_ab v_ab`, from
//!     `2 Σ_b V_b F_ab v_ab → ∇²v` (Taylor expansion, `∫ F r² = −d`). Morris writes
//!     `F r²/(r² + η²)` with `η² = 0.01 h²` to avoid `r = 0`; `F = W'/r` is finite at
//!     `r = 0` in closed form, so no regularisation is needed — and it would bias the
//!     Laplacian by −1.5 % (nearest neighbours at `h = 2Δx` lose 4 %).
//!   - [`ViscousOperator::Monaghan`] (Monaghan 2005, Rep. Prog. Phys. 68; Cleary 1998):
//!     `m_a dv_a/dt = Σ_b 2(d+2) ν ρ̄ V_a V_b (v_ab·x_ab)/(r² + η²) ∇_a W_ab`,
//!     `η² = 10⁻³ h²` (a 0.4 % bias on nearest neighbours at `h = 2Δx`), which tends to
//!     `ν[∇²v + 2∇(∇·v)]` and is central (conserves angular momentum too).
//! * Artificial viscosity (Monaghan 1992), optional: for approaching pairs
//!   (`v_ab·x_ab < 0`), `Π_ab = −α c₀ h (v_ab·x_ab) / (ρ̄ (r² + 0.01 h²))`,
//!   `m_a dv_a/dt = −Σ_b m_a m_b Π_ab ∇_a W_ab`; its shear viscosity is `α h c₀/(2(d+2))`.
//!
//! * Density, two forms ([`DensityForm`]). **Summation** (the document's): the kernel
//!   sum above, a function of the positions only; the pressure force is then exactly
//!   `−∂E/∂r_a`. **Continuity** (a second, switchable formulation for free surfaces):
//!   `V_a = m_a/ρ_a` with `ρ_a` integrated in time,
//!   `dρ_a/dt = ρ_a Σ_b V_b v_ab·∇_a W_ab + δ h c₀ Σ_b 2 V_b F_ab (ρ_ab − ρ^H_ab)`,
//!   the δ-SPH diffusion of Molteni & Colagrossi (2009) (`2 Σ_b V_b F_ab f_ab → ∇²f`)
//!   with the hydrostatic correction of Fourtakas et al. (2019, Comput. Fluids 190):
//!   only the departure from the hydrostatic density difference
//!   `ρ^H_ab = ρ^H_a − ρ^H_b ≈ ρ₀ g·x_ab / c₀²` is diffused, so a fluid at rest keeps its
//!   hydrostatic density exactly and the free surface (where the summation volumes
//!   lose their neighbours) needs no treatment. Walls take part with their actual
//!   velocity (zero) and their extrapolated density.
//!
//! * Transport-velocity correction (Adami, Hu & Adams 2013, J. Comput. Phys. 241,
//!   eqs. 7–8, 13), optional ([`Sph::transport`]), for flows without a free surface:
//!   particles move with `ṽ_a = v_a + ½Δt ã_a`, where
//!   `ã_a = −(p_t/m_a) Σ_b (V_a² + V_b²) ∇_a W_ab` is the acceleration a uniform
//!   background pressure `p_t` would give them. On an ordered (isotropic) arrangement
//!   `ã = 0`; wherever particles bunch or open gaps it pushes them back towards
//!   uniform spacing, which is what plain weakly compressible SPH lacks (disorder along
//!   the stagnation lines of a Taylor–Green vortex dissipates energy). The momentum
//!   equation, written along the transport velocity, gains the stress of the
//!   difference, `A = ρ v ⊗ (ṽ − v)`:
//!   `m_a dv_a/dt += Σ_b ½ (V_a² + V_b²) (A_a + A_b)·∇_a W_ab`, i.e. with
//!   `∇_a W_ab = F_ab x_ab`, component `i` of the pair term is
//!   `½ (V_a² + V_b²) F_ab (ρ_a v_a,i (ṽ_a − v_a)·x_ab + ρ_b v_b,i (ṽ_b − v_b)·x_ab)`
//!   (walls: `ṽ = v = 0`, no stress). The pressure term stays eq. 4.17.
//!
//! Walls enter every sum as particles `b` with the pressure, volume and (for the viscous
//! terms) velocity that [`super::walls`] extrapolates.

use rayon::prelude::*;

use super::state::{dot, norm2, State};
use super::{Ctx, Scheme, PAIR_CHUNK};
use crate::{Error, Result};

/// The viscous operator of the SPH scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ViscousOperator {
    /// Morris, Fox & Zhu (1997) / the document's eq. 5.5 (Brookshaw, factor 2).
    Morris,
    /// Monaghan (2005) / Cleary (1998): `2(d+2) ν (v_ab·x_ab)/r² ∇W`.
    Monaghan,
}

impl ViscousOperator {
    /// Parse `"morris"` or `"monaghan"`.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] naming the accepted names.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "morris" => Ok(Self::Morris),
            "monaghan" => Ok(Self::Monaghan),
            _ => Err(Error::InvalidInput(format!(
                "unknown viscous_operator {name:?}; expected \"morris\" or \"monaghan\""
            ))),
        }
    }
}

/// How the SPH density is obtained.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DensityForm {
    /// `ρ_a = m_a Σ_b W_ab` (document §4.3.2).
    Summation,
    /// Continuity equation with δ-SPH diffusion of coefficient `delta` (0.1 is usual).
    Continuity {
        /// The δ-SPH coefficient.
        delta: f64,
    },
}

impl DensityForm {
    /// Parse `"summation"` or `"continuity"` (with the δ coefficient).
    ///
    /// # Errors
    /// [`Error::InvalidInput`] for another name or a negative / non-finite `delta`.
    pub fn from_name(name: &str, delta: f64) -> Result<Self> {
        if !(delta.is_finite() && delta >= 0.0) {
            return Err(Error::InvalidInput(format!(
                "delta must be finite and >= 0, got {delta}"
            )));
        }
        match name {
            "summation" => Ok(Self::Summation),
            "continuity" => Ok(Self::Continuity { delta }),
            _ => Err(Error::InvalidInput(format!(
                "unknown density {name:?}; expected \"summation\" or \"continuity\""
            ))),
        }
    }
}

/// The SPH scheme (kernel-sum volumes, eq. 4.17 pressure force, viscous operator).
#[derive(Debug, Clone)]
pub struct Sph {
    /// The viscous operator used when `ν > 0`.
    pub viscous: ViscousOperator,
    /// Summation or continuity density.
    pub density: DensityForm,
    /// The background pressure `p_t` of the transport-velocity correction (None: off;
    /// particles move with `v`).
    pub transport: Option<f64>,
}

impl Sph {
    /// `Σ_b (V_a² + V_b²) ∇_a W_ab` over the neighbours of `a` (the shift direction,
    /// before the factor `−p_t/m_a`); the one sum both [`Scheme::forces`] and
    /// [`Scheme::shift`] use, so a restart recomputes it bit for bit.
    #[inline]
    fn shift_sum<const D: usize>(ctx: &Ctx<'_, D>, vol: &[f64], a: usize) -> [f64; D] {
        let k = ctx.kernel;
        let va2 = vol[a] * vol[a];
        let mut s = [0.0; D];
        for (b, dx, r2) in ctx.pairs(a) {
            let w = (va2 + vol[b] * vol[b]) * k.f(r2.sqrt());
            for i in 0..D {
                s[i] += w * dx[i];
            }
        }
        s
    }
}

impl<const D: usize> Scheme<D> for Sph {
    fn name(&self) -> &'static str {
        "sph"
    }

    fn evolves_density(&self) -> bool {
        matches!(self.density, DensityForm::Continuity { .. })
    }

    fn transports(&self) -> bool {
        self.transport.is_some()
    }

    fn shift(&mut self, ctx: &Ctx<'_, D>, st: &mut State<D>) -> Result<()> {
        let Some(pt) = self.transport else {
            return Ok(());
        };
        let State {
            fluid,
            m,
            vol,
            acc_shift,
            ..
        } = st;
        acc_shift
            .par_iter_mut()
            .enumerate()
            .with_min_len(128)
            .with_max_len(PAIR_CHUNK)
            .for_each(|(a, out)| {
                *out = [0.0; D];
                if fluid[a] {
                    let s = Self::shift_sum(ctx, vol, a);
                    let c = -pt * (1.0 / m[a]);
                    for i in 0..D {
                        out[i] = c * s[i];
                    }
                }
            });
        Ok(())
    }

    fn volumes(&mut self, ctx: &Ctx<'_, D>, st: &mut State<D>) -> Result<()> {
        let eos = ctx.phys.eos;
        if let DensityForm::Continuity { .. } = self.density {
            let State {
                fluid,
                m,
                rho,
                vol,
                p,
                ..
            } = st;
            vol.par_iter_mut()
                .zip(rho.par_iter().zip(p.par_iter_mut()))
                .enumerate()
                .with_min_len(1024)
                .for_each(|(a, (va, (&r, pa)))| {
                    if fluid[a] {
                        *va = m[a] / r;
                        *pa = eos.pressure(r);
                    }
                });
            return Ok(());
        }
        let (pts, lists, k, metric) = (ctx.points, ctx.lists, ctx.kernel, ctx.metric);
        let rc2 = k.radius2();
        let State {
            fluid,
            m,
            rho,
            vol,
            p,
            ..
        } = st;
        vol.par_iter_mut()
            .zip(rho.par_iter_mut().zip(p.par_iter_mut()))
            .enumerate()
            .with_min_len(128)
            .with_max_len(PAIR_CHUNK)
            .for_each(|(a, (va, (ra, pa)))| {
                if !fluid[a] {
                    return;
                }
                let xa = pts[a];
                let mut s = 0.0;
                for &b in lists.row(a) {
                    let dx = metric.sep(&xa, &pts[b as usize]);
                    let r2 = norm2(&dx);
                    if r2 < rc2 {
                        s += k.w(r2.sqrt());
                    }
                }
                *va = 1.0 / s;
                *ra = m[a] * s;
                *pa = eos.pressure(*ra);
            });
        Ok(())
    }

    fn forces(&mut self, ctx: &Ctx<'_, D>, st: &mut State<D>) -> Result<()> {
        let k = ctx.kernel;
        let h = k.h();
        let eta2 = 0.01 * h * h;
        let eta2_visc = 1e-3 * h * h;
        let nu = ctx.phys.nu;
        #[allow(clippy::cast_precision_loss)]
        let xi = 2.0 * (D as f64 + 2.0) * nu;
        let av = ctx.phys.alpha * ctx.phys.eos.c0 * h;
        let op = if nu > 0.0 { Some(self.viscous) } else { None };
        let (cont, delta) = match self.density {
            DensityForm::Continuity { delta } => (true, delta),
            DensityForm::Summation => (false, 0.0),
        };
        let dcoef = 2.0 * delta * h * ctx.phys.eos.c0;
        let c0 = ctx.phys.eos.c0;
        let gh = ctx.phys.body.map(|g| ctx.phys.eos.rho0 * g / (c0 * c0));
        let transport = self.transport;
        let g = ctx.phys.body;
        let State {
            fluid,
            m,
            v,
            acc,
            rho,
            p,
            vol,
            v_visc,
            drho,
            v_adv,
            acc_shift,
            ..
        } = st;
        acc.par_iter_mut()
            .zip(drho.par_iter_mut())
            .zip(acc_shift.par_iter_mut())
            .enumerate()
            .with_min_len(128)
            .with_max_len(PAIR_CHUNK)
            .for_each(|(a, ((out, dr), shift))| {
                if !fluid[a] {
                    *out = [0.0; D];
                    *dr = 0.0;
                    *shift = [0.0; D];
                    return;
                }
                let mut div = 0.0;
                let mut diff = 0.0;
                let mut sh = [0.0; D];
                let va = v_visc[a];
                let (vola, rhoa) = (vol[a], rho[a]);
                let pa = vola * vola * p[a];
                let mut f = [0.0; D];
                for (b, dx, r2) in ctx.pairs(a) {
                    let fk = k.f(r2.sqrt());
                    let volb = vol[b];
                    // pressure, eq. 4.17: coefficient of x_ab in m_a dv_a/dt
                    let mut c = -(pa + volb * volb * p[b]) * fk;
                    let mut vab = [0.0; D];
                    for i in 0..D {
                        vab[i] = va[i] - v_visc[b][i];
                    }
                    let rhobar = 0.5 * (rhoa + rho[b]);
                    match op {
                        Some(ViscousOperator::Morris) => {
                            let cv = 2.0 * nu * rhobar * vola * volb * fk;
                            for i in 0..D {
                                f[i] += cv * vab[i];
                            }
                        }
                        Some(ViscousOperator::Monaghan) => {
                            c += xi * rhobar * vola * volb * dot(&vab, &dx) / (r2 + eta2_visc) * fk;
                        }
                        None => {}
                    }
                    if av > 0.0 {
                        let vr = dot(&vab, &dx);
                        if vr < 0.0 {
                            let pi = -av * vr / (rhobar * (r2 + eta2));
                            c -= m[a] * m[b] * pi * fk;
                        }
                    }
                    for i in 0..D {
                        f[i] += c * dx[i];
                    }
                    if transport.is_some() {
                        // the shift sum, term for term as in `shift_sum`
                        let w = (vola * vola + volb * volb) * fk;
                        for i in 0..D {
                            sh[i] += w * dx[i];
                        }
                        // ½ (V_a² + V_b²) (A_a + A_b)·∇_a W_ab, A = ρ v ⊗ (ṽ − v)
                        let mut da = 0.0;
                        let mut db = 0.0;
                        for i in 0..D {
                            da += (v_adv[a][i] - v[a][i]) * dx[i];
                            db += (v_adv[b][i] - v[b][i]) * dx[i];
                        }
                        let (ca, cb) = (0.5 * w * rhoa * da, 0.5 * w * rho[b] * db);
                        for i in 0..D {
                            f[i] += ca * v[a][i] + cb * v[b][i];
                        }
                    }
                    if cont {
                        let mut vr = 0.0;
                        for i in 0..D {
                            vr += (v[a][i] - v[b][i]) * dx[i];
                        }
                        div += volb * vr * fk;
                        diff += volb * fk * (rhoa - rho[b] - dot(&gh, &dx));
                    }
                }
                *dr = if cont { rhoa * div + dcoef * diff } else { 0.0 };
                let inv = 1.0 / m[a];
                for i in 0..D {
                    out[i] = f[i] * inv + g[i];
                }
                *shift = [0.0; D];
                if let Some(pt) = transport {
                    let c = -pt * inv;
                    for i in 0..D {
                        shift[i] = c * sh[i];
                    }
                }
            });
        Ok(())
    }
}
