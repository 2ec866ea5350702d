//! The document's own scheme (§4.3.1, §5.1, §8.1): Voronoi particles with the exact
//! volume derivatives and a finite-element viscosity, on the engine of [`super`].
//!
//! # Equations
//!
//! * **Volumes**: `V_a` = area of the closed Voronoi cell of `a` among all particles
//!   (fluid and wall), [`VoronoiGeometry`]: `C_a = Vor_a ∩ D(r_a, η Δx)` at a free surface
//!   (the disk moves rigidly with `r_a`; `η = ∞`, no disk, in a doubly periodic box).
//!   The triangulation is repaired by flips every step (a fresh build only when a vertex
//!   inverts a triangle, see [`crate::geometry::delaunay::kinetic`]).
//! * **Density**, two forms ([`DensityForm`]): **summation** `ρ_a = m_a/V_a`; or
//!   **continuity** `dρ_a/dt = −ρ_a (∇·v)_a` with the document's divergence
//!   `(∇·v)_a = (1/V_a) Σ_b ∂V_a/∂r_b · v_b` (eqs. 4.5–4.7), which integrates exactly to
//!   `ρ_a V_a = M_a = ρ_a(0) V_a(0)`: the density of a fluid at rest stays the initial one
//!   even in the surface cells, whose disk-closed area is larger than their share of the
//!   fluid (1.46 Δx² for `η = 1` on a lattice). Both are functions of the positions.
//! * **Pressure** (eq. 4.14): `m_a dv_a/dt = Σ_b p_b ∂V_b/∂r_a` (`b = a` included), with
//!   `∂V_b/∂r_a = A_ab(u_ab/2 − c_ab/r_ab)` for `b ≠ a` (§5.1, the face clipped by the
//!   disks) and `∂V_a/∂r_a = Σ_b A_ab(u_ab/2 + c_ab/r_ab) + ∫_arcs n dl`
//!   ([`crate::geometry::voronoi::free_surface`]). It is `−∂E/∂r_a` of
//!   `E = Σ_a M_a e(M_a/V_a)` (`de/dρ = p/ρ²`), so energy is conserved up to the time
//!   integration, and since `Σ_a ∂V_b/∂r_a = 0` (translation invariance of each closed
//!   cell) linear momentum is conserved to round-off in a periodic box.
//!   Tait/Cole pressure from [`super::eos`], clamped `p ≥ 0` at free surfaces as in SPH.
//! * **Walls**: the wall particles are Voronoi particles too (fixed), so a fluid cell next
//!   to a wall is bounded by the bisector with the first wall layer (the wall surface on a
//!   lattice); their pressure is the Adami, Hu & Adams (2012) extrapolation of
//!   [`super::walls`] (for a linear hydrostatic field it is the exact `p(r_w)`), and the
//!   wall's reaction on the fluid is `p_w ∂V_w/∂r_a`. The outer wall layer's cells are
//!   closed by their disks. No term is added: the wall enters eq. 4.14 as any `b`.
//! * **Viscosity** `ν∇²v` ([`VoronoiViscous`]), in the pairwise-antisymmetric form
//!   `m_a dv_a/dt = ν Σ_b ρ̄_ab w_ab (ṽ_b − v_a)`, `ρ̄_ab = (ρ_a + ρ_b)/2`, which conserves
//!   linear momentum (`w_ab = w_ba`): **fem** (default, document §5.3, §8.1)
//!   `w_ab = Λ_ab = ½(cot α + cot β)` (eq. 4.2), the P1 stiffness of the current
//!   triangulation (its triangles whose circumradius is within the disks), i.e. the FEM
//!   Laplacian `(1/V_a) Σ_b Λ_ab (f_b − f_a)` with the cell area as the lumped mass (the
//!   same as the barycentric lumped mass `Σ_T |T|/3` on a lattice); or **covolume**
//!   `w_ab = A_ab/r_ab`, `A_ab = 2 u_ab·∂V_a/∂r_b` the face length (§5.3.3). Walls show
//!   the no-slip velocity `ṽ_w` of [`super::walls`]. Both matrix-free. Or **sme**:
//!   `w_ab = V_a L_ab` with `L` the SME Laplacian rebuilt every step on the fluid
//!   neighbours and the first wall layer within the kernel support (not symmetric, so
//!   its forces do not cancel pairwise; FEM weights at nodes without an SME solution,
//!   e.g. the free surface; [`sme`]).
//! * **Artificial viscosity** `α` (inviscid runs): the shear viscosity of Monaghan's
//!   form, `ν_α = α h c₀/(2(d+2))`, added to `ν` in the same Laplacian.
//!
//! * **Transport velocity** (closed flows, option `transport = p_t`): a purely
//!   Lagrangian Voronoi mesh collapses where the flow strains it (the lattice at the
//!   Taylor–Green stagnation points reaches cells of aspect ratio > 10 and blows up at
//!   t ≈ 0.23), so, as in the SPH scheme's Adami, Hu & Adams (2013) correction,
//!   particles drift with `ṽ_a = v_a + ½Δt ã_a`. The shift descends the cells' moment of
//!   inertia `G = Σ_b ∫_{C_b} |x − r_b|² dx` (smallest for round cells), whose gradient is
//!   `∂G/∂r_a = −2 M_a`, `M_a = ∫_{C_a} (x − r_a) dx = V_a (x̄_a − r_a)`
//!   ([`VoronoiGeometry::moments`]): `ã⁰_a = 2 p_t M_a/(m_a Δx²)`, towards the centroid
//!   (a Lloyd step of `≈ 0.09 p_t/ρ₀c₀²` of the offset per step). Left alone it changes
//!   the cell areas, which the summation density turns into pressure (the kinetic
//!   energy of the vortex grew by half), so it is projected onto the motions that keep
//!   every area to first order: `ã = ã⁰ − Dᵀλ`, `D Dᵀ λ = D ã⁰`, `(D u)_b = Σ_a
//!   ∂V_b/∂r_a · u_a` over the fluid (matrix-free conjugate gradients on
//!   [`VoronoiGeometry::volume_rate`] and [`VoronoiGeometry::pressure_force`], sums in
//!   a fixed order). The momentum equation gets the flux of the shift,
//!   `−Σ_b A_b ∂V_b/∂r_a ≈ V_a ∇·A`, `A = ρ v ⊗ (ṽ − v)` (eq. 4.14's form: momentum
//!   is still conserved to round-off). Not for free surfaces (a surface cell's centroid
//!   lies outside the fluid: the shift would push it out).
//!
//! Every sum runs over a particle's own row of the geometry, in fan order: the result
//! does not depend on the number of threads.

use rayon::prelude::*;

use super::state::{norm2, State};
use super::{Ctx, DensityForm, Scheme};
use crate::geometry::moving::{Boundary, CellPolygons, VoronoiGeometry};
use crate::geometry::voronoi::Rect;
use crate::linalg::reduce::det_sum;
use crate::particles::Domain;
use crate::{Error, Result};

/// The viscous operator of the Voronoi scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VoronoiViscous {
    /// Lumped P1 FEM Laplacian on the current Delaunay triangulation (eq. 4.2).
    Fem,
    /// Covolume Laplacian `(1/V_a) Σ_b (A_ab/r_ab)(f_b − f_a)` (§5.3.3).
    Covolume,
    /// SME Laplacian (document ch. 7) rebuilt every step on the neighbours within the
    /// kernel support ([`sme`]); FEM weights where a node has no SME solution.
    Sme,
}

impl VoronoiViscous {
    /// Parse `"fem"`, `"covolume"` or `"sme"`.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] naming the accepted names.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "fem" => Ok(Self::Fem),
            "covolume" => Ok(Self::Covolume),
            "sme" => Ok(Self::Sme),
            _ => Err(Error::InvalidInput(format!(
                "unknown viscous_operator {name:?} for scheme \"voronoi\"; expected \"fem\", \
                 \"covolume\" or \"sme\""
            ))),
        }
    }
}

/// Per-particle rows above this go to one rayon task.
const CHUNK: usize = 1024;

/// The Voronoi scheme (see the module docs).
#[derive(Debug)]
pub struct Voronoi {
    viscous: VoronoiViscous,
    density: DensityForm,
    /// `p_t` of the centroidal shift (None: off).
    transport: Option<f64>,
    spacing: f64,
    /// Buffers of the shift: the unprojected `ã`, CG vectors, `Dᵀ` products.
    sh: Vec<[f64; 2]>,
    cg: [Vec<f64>; 4],
    cg_u: Vec<[f64; 2]>,
    geo: VoronoiGeometry,
    /// Positions as 2D points (wrapped into the period by the engine).
    pts: Vec<[f64; 2]>,
    /// `M_a`: `m_a` (summation) or `ρ_a(0) V_a(0)` (continuity), set on the first call.
    thermo: Vec<f64>,
    force: Vec<[f64; 2]>,
    lap: Vec<[f64; 2]>,
    vel: Vec<[f64; 2]>,
    /// The SME rows ([`VoronoiViscous::Sme`]).
    sme: sme::SmeRows,
}

impl Voronoi {
    /// The scheme for `n` particles of spacing `spacing` in `domain`: a free surface
    /// closed by disks of radius `eta·spacing` without periodic axes; the periodic closure
    /// (no disks, `eta` ignored) when both axes are periodic; with one periodic axis, the
    /// periodic closure over a period grown by a gap of `4 eta spacing` on the closed axis
    /// (the wall layers' outer cells closed by their disks, nothing reaching across the
    /// gap).
    ///
    /// # Errors
    /// [`Error::InvalidInput`] unless `D = 2`, `eta` is finite and positive, and there are
    /// at least 3 particles.
    pub fn new<const D: usize>(
        n: usize,
        spacing: f64,
        eta: f64,
        domain: Option<&Domain<D>>,
        viscous: VoronoiViscous,
        density: DensityForm,
        transport: Option<f64>,
    ) -> Result<Self> {
        if D != 2 {
            return Err(Error::InvalidInput(format!(
                "scheme \"voronoi\" is two-dimensional, got {D} dimensions"
            )));
        }
        if !(eta.is_finite() && eta > 0.0) {
            return Err(Error::InvalidInput(format!(
                "eta (the Voronoi disk radius in units of the spacing) must be finite and > 0, \
                 got {eta}"
            )));
        }
        let (boundary, eta_used) = closure(spacing, eta, domain);
        let geo = VoronoiGeometry::new(vec![spacing; n], eta_used, boundary)?;
        Ok(Self {
            viscous,
            density,
            transport,
            spacing,
            sh: Vec::new(),
            cg: Default::default(),
            cg_u: Vec::new(),
            geo,
            pts: Vec::with_capacity(n),
            thermo: Vec::new(),
            force: vec![[0.0; 2]; n],
            lap: vec![[0.0; 2]; n],
            vel: vec![[0.0; 2]; n],
            sme: sme::SmeRows::default(),
        })
    }

    /// The geometry of the last evaluation (cells, derivatives, FEM weights).
    #[must_use]
    pub fn geometry(&self) -> &VoronoiGeometry {
        &self.geo
    }

    /// The centroidal shift into `st.acc_shift`: `ã_a = 2 p_t M_a / (m_a Δx²)` (towards
    /// the cell's centroid), projected onto the motions that keep every cell area to first
    /// order, `ã ← ã − Dᵀλ` with `D Dᵀ λ = D ã` (`(D u)_b = Σ_a ∂V_b/∂r_a · u_a` over the
    /// fluid; conjugate gradients, matrix-free, to a residual of 1e-10 of `D ã` or 500
    /// iterations, whichever comes first). Zero for walls, and everywhere without
    /// transport.
    fn centroidal_shift<const D: usize>(&mut self, st: &mut State<D>) -> Result<()> {
        let Some(pt) = self.transport else {
            return Ok(());
        };
        let n = st.len();
        let k = 2.0 * pt / (self.spacing * self.spacing);
        let moments = self.geo.moments();
        let fluid = &st.fluid;
        let m = &st.m;
        let sh = &mut self.sh;
        sh.resize(n, [0.0; 2]);
        sh.par_iter_mut()
            .enumerate()
            .with_min_len(CHUNK)
            .for_each(|(a, out)| {
                *out = [0.0; 2];
                if fluid[a] {
                    let c = k / m[a];
                    *out = [c * moments[a].0[0], c * moments[a].0[1]];
                }
            });
        // CG on D Dᵀ λ = D ã (semi-definite in a periodic box: constant λ; the right side
        // is orthogonal to it, Σ_b (D ã)_b = 0)
        let geo = &self.geo;
        let mask = |u: &mut [[f64; 2]]| {
            u.par_iter_mut()
                .enumerate()
                .with_min_len(CHUNK)
                .for_each(|(a, x)| {
                    if !fluid[a] {
                        *x = [0.0; 2];
                    }
                });
        };
        let dot = |x: &[f64], y: &[f64]| det_sum::<1>(x.len(), |i| [x[i] * y[i]])[0];
        let [lam, r, p, q] = &mut self.cg;
        let u = &mut self.cg_u;
        for v in [&mut *lam, &mut *r, &mut *p, &mut *q] {
            v.clear();
            v.resize(n, 0.0);
        }
        u.resize(n, [0.0; 2]);
        geo.volume_rate(sh, r)?; // r = D ã − D Dᵀ 0
        let b2 = dot(r, r);
        if b2 > 0.0 {
            p.copy_from_slice(r);
            let mut rr = b2;
            for _ in 0..500 {
                geo.pressure_force(p, u)?;
                mask(u);
                geo.volume_rate(u, q)?;
                let pq = dot(p, q);
                if pq <= 0.0 {
                    break;
                }
                let alpha = rr / pq;
                lam.par_iter_mut()
                    .zip(p.par_iter())
                    .for_each(|(l, pi)| *l += alpha * pi);
                r.par_iter_mut()
                    .zip(q.par_iter())
                    .for_each(|(ri, qi)| *ri -= alpha * qi);
                let rn = dot(r, r);
                if rn <= 1e-20 * b2 {
                    break;
                }
                let beta = rn / rr;
                rr = rn;
                p.par_iter_mut()
                    .zip(r.par_iter())
                    .for_each(|(pi, ri)| *pi = ri + beta * *pi);
            }
            geo.pressure_force(lam, u)?;
            mask(u);
        }
        let u = &*u;
        let sh = &*sh;
        st.acc_shift
            .par_iter_mut()
            .enumerate()
            .with_min_len(CHUNK)
            .for_each(|(a, out)| {
                *out = [0.0; D];
                if fluid[a] && b2 > 0.0 {
                    out[0] = sh[a][0] - u[a][0];
                    out[1] = sh[a][1] - u[a][1];
                } else if fluid[a] {
                    out[0] = sh[a][0];
                    out[1] = sh[a][1];
                }
            });
        Ok(())
    }
}

/// How the scheme closes the cells of particles of spacing `spacing` in `domain` (see
/// [`Voronoi::new`]): the boundary of the geometry and the disk factor it uses
/// (`f64::INFINITY`, no disk, when both axes are periodic).
#[must_use]
pub fn closure<const D: usize>(
    spacing: f64,
    eta: f64,
    domain: Option<&Domain<D>>,
) -> (Boundary, f64) {
    match domain {
        Some(d) if D == 2 && d.periodic[0] && d.periodic[1] => (
            Boundary::Periodic(Rect::new(d.lo[0], d.lo[1], d.hi[0], d.hi[1])),
            f64::INFINITY,
        ),
        Some(d) if D == 2 && (d.periodic[0] || d.periodic[1]) => {
            let gap = 4.0 * eta * spacing;
            let (gx, gy) = if d.periodic[0] {
                (0.0, gap)
            } else {
                (gap, 0.0)
            };
            (
                Boundary::Periodic(Rect::new(d.lo[0], d.lo[1], d.hi[0] + gx, d.hi[1] + gy)),
                eta,
            )
        }
        _ => (Boundary::Free, eta),
    }
}

/// The closed cells the scheme uses for the particles at `points` (fluid and wall, spacing
/// `spacing`, disk factor `eta`, in `domain`) as polygons, the disk arcs as chords of at
/// most `max_angle` radians: the geometry of [`Voronoi::new`]'s [`closure`] built afresh
/// at these positions ([`VoronoiGeometry::cell_polygons`], whose docs bound the area the
/// chords miss). The polygon of particle `a` has the area `V_a` the scheme gives it at
/// these positions, less the circular segments under the chords.
///
/// # Errors
/// As [`Voronoi::new`], [`VoronoiGeometry::update`] (positions outside the period, which
/// the engine wraps into it) and [`VoronoiGeometry::cell_polygons`].
pub fn cell_polygons(
    points: &[[f64; 2]],
    spacing: f64,
    eta: f64,
    domain: Option<&Domain<2>>,
    max_angle: f64,
) -> Result<CellPolygons> {
    if !(eta.is_finite() && eta > 0.0) {
        return Err(Error::InvalidInput(format!(
            "eta (the Voronoi disk radius in units of the spacing) must be finite and > 0, \
             got {eta}"
        )));
    }
    let (boundary, eta_used) = closure(spacing, eta, domain);
    let mut geo = VoronoiGeometry::new(vec![spacing; points.len()], eta_used, boundary)?;
    geo.update(points)?;
    geo.cell_polygons(max_angle)
}

impl<const D: usize> Scheme<D> for Voronoi {
    fn name(&self) -> &'static str {
        "voronoi"
    }

    fn transports(&self) -> bool {
        self.transport.is_some()
    }

    /// With [`VoronoiViscous::Sme`], the fluid particles whose SME row had no usable
    /// solution and took the FEM weights ([`sme`]); 0 otherwise.
    fn viscous_fallbacks(&self) -> usize {
        self.sme.fallbacks()
    }

    fn shift(&mut self, ctx: &Ctx<'_, D>, st: &mut State<D>) -> Result<()> {
        if self.transport.is_some() {
            self.pts.clear();
            self.pts.extend(ctx.points.iter().map(|p| [p[0], p[1]]));
            self.geo.update(&self.pts)?;
            self.centroidal_shift(st)?;
        }
        Ok(())
    }

    fn volumes(&mut self, ctx: &Ctx<'_, D>, st: &mut State<D>) -> Result<()> {
        self.pts.clear();
        self.pts.extend(ctx.points.iter().map(|p| [p[0], p[1]]));
        self.geo.update(&self.pts)?;
        let areas = self.geo.areas();
        if self.thermo.is_empty() {
            self.thermo = match self.density {
                DensityForm::Summation => st.m.clone(),
                DensityForm::Continuity { .. } => {
                    st.rho.iter().zip(areas).map(|(r, v)| r * v).collect()
                }
            };
        }
        let thermo = &self.thermo;
        let eos = ctx.phys.eos;
        let State {
            fluid, rho, vol, p, ..
        } = st;
        vol.par_iter_mut()
            .zip(rho.par_iter_mut().zip(p.par_iter_mut()))
            .enumerate()
            .with_min_len(CHUNK)
            .for_each(|(a, (va, (ra, pa)))| {
                if fluid[a] {
                    *va = areas[a];
                    *ra = thermo[a] / areas[a];
                    *pa = eos.pressure(*ra);
                }
            });
        if let Some(a) =
            (0..st.len()).find(|&a| st.fluid[a] && (st.vol[a].is_nan() || st.vol[a] <= 0.0))
        {
            return Err(Error::InvalidInput(format!(
                "the Voronoi cell of fluid particle {a} has area {}",
                st.vol[a]
            )));
        }
        Ok(())
    }

    fn forces(&mut self, ctx: &Ctx<'_, D>, st: &mut State<D>) -> Result<()> {
        self.geo.pressure_force(&st.p, &mut self.force)?;
        self.centroidal_shift(st)?;
        #[allow(clippy::cast_precision_loss)]
        let nu = ctx.phys.nu
            + ctx.phys.alpha * ctx.kernel.h() * ctx.phys.eos.c0 / (2.0 * (D as f64 + 2.0));
        let viscous = nu > 0.0;
        if viscous {
            self.vel.clear();
            self.vel.extend(st.v_visc.iter().map(|v| [v[0], v[1]]));
            let d = self.geo.derivatives();
            let fem = self.geo.fem_weights();
            let op = self.viscous;
            if op == VoronoiViscous::Sme {
                self.sme.update(ctx, &st.fluid, (d.ptr, d.nbr))?;
            }
            let sme = &self.sme;
            let (vel, rho, vol, pts, metric) =
                (&self.vel, &st.rho, &st.vol, ctx.points, ctx.metric);
            let fluid = &st.fluid;
            self.lap
                .par_chunks_mut(CHUNK)
                .enumerate()
                .for_each(|(c, out)| {
                    for (x, o) in out.iter_mut().enumerate() {
                        let a = c * CHUNK + x;
                        *o = [0.0; 2];
                        if !fluid[a] {
                            continue;
                        }
                        let va = vel[a];
                        let mut s = [0.0; 2];
                        let mut add = |b: usize, w: f64| {
                            let coef = 0.5 * (rho[a] + rho[b]) * w;
                            let vb = vel[b];
                            s[0] += coef * (vb[0] - va[0]);
                            s[1] += coef * (vb[1] - va[1]);
                        };
                        match sme.row(a) {
                            // w_ab = V_a L_ab (module sme)
                            Some(row) => row.for_each(|(b, l)| add(b, vol[a] * l)),
                            None => {
                                for k in d.ptr[a]..d.ptr[a + 1] {
                                    let b = d.nbr[k] as usize;
                                    let w = match op {
                                        VoronoiViscous::Fem | VoronoiViscous::Sme => fem.weights[k],
                                        VoronoiViscous::Covolume => {
                                            // A_ab / r_ab = 2 (∂V_a/∂r_b · u_ab) / r_ab
                                            let sep = metric.sep(&pts[b], &pts[a]);
                                            let g = d.dva_drb[k];
                                            2.0 * (g[0] * sep[0] + g[1] * sep[1]) / norm2(&sep)
                                        }
                                    };
                                    add(b, w);
                                }
                            }
                        }
                        *o = s;
                    }
                });
        }
        if self.transport.is_some() {
            // the momentum flux of the shift, −Σ_b A_b ∂V_b/∂r_a ≈ V_a ∇·A,
            // A = ρ v ⊗ (ṽ − v) (Adami, Hu & Adams 2013), in the form of eq. 4.14
            let d = self.geo.derivatives();
            let (v, v_adv, rho) = (&st.v, &st.v_adv, &st.rho);
            let flux = |b: usize, g: [f64; 2]| {
                let s = (v_adv[b][0] - v[b][0]) * g[0] + (v_adv[b][1] - v[b][1]) * g[1];
                [rho[b] * v[b][0] * s, rho[b] * v[b][1] * s]
            };
            self.force
                .par_chunks_mut(CHUNK)
                .enumerate()
                .for_each(|(c, out)| {
                    for (x, f) in out.iter_mut().enumerate() {
                        let a = c * CHUNK + x;
                        let mut s = flux(a, d.diag[a]);
                        for k in d.ptr[a]..d.ptr[a + 1] {
                            let t = flux(d.nbr[k] as usize, d.dvb_dra[k]);
                            s[0] += t[0];
                            s[1] += t[1];
                        }
                        f[0] -= s[0];
                        f[1] -= s[1];
                    }
                });
        }
        let (force, lap) = (&self.force, &self.lap);
        let g = ctx.phys.body;
        let State { fluid, m, acc, .. } = st;
        acc.par_iter_mut()
            .enumerate()
            .with_min_len(CHUNK)
            .for_each(|(a, out)| {
                *out = [0.0; D];
                if !fluid[a] {
                    return;
                }
                let inv = 1.0 / m[a];
                for i in 0..2 {
                    out[i] = force[a][i] * inv;
                    if viscous {
                        out[i] += nu * lap[a][i] * inv;
                    }
                    out[i] += g[i];
                }
            });
        Ok(())
    }
}

pub mod sme;

#[cfg(test)]
mod tests;
