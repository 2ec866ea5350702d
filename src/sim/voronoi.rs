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
//!   the no-slip velocity `ṽ_w` of [`super::walls`]. Both matrix-free.
//! * **Artificial viscosity** `α` (inviscid runs): the shear viscosity of Monaghan's
//!   form, `ν_α = α h c₀/(2(d+2))`, added to `ν` in the same Laplacian.
//!
//! Every sum runs over a particle's own row of the geometry, in fan order: the result
//! does not depend on the number of threads.

use rayon::prelude::*;

use super::state::{norm2, State};
use super::{Ctx, DensityForm, Scheme};
use crate::geometry::moving::{Boundary, CellPolygons, VoronoiGeometry};
use crate::geometry::voronoi::Rect;
use crate::particles::Domain;
use crate::{Error, Result};

/// The viscous operator of the Voronoi scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VoronoiViscous {
    /// Lumped P1 FEM Laplacian on the current Delaunay triangulation (eq. 4.2).
    Fem,
    /// Covolume Laplacian `(1/V_a) Σ_b (A_ab/r_ab)(f_b − f_a)` (§5.3.3).
    Covolume,
}

impl VoronoiViscous {
    /// Parse `"fem"` or `"covolume"`.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] naming the accepted names.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "fem" => Ok(Self::Fem),
            "covolume" => Ok(Self::Covolume),
            _ => Err(Error::InvalidInput(format!(
                "unknown viscous_operator {name:?} for scheme \"voronoi\"; expected \"fem\" or \
                 \"covolume\""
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
    geo: VoronoiGeometry,
    /// Positions as 2D points (wrapped into the period by the engine).
    pts: Vec<[f64; 2]>,
    /// `M_a`: `m_a` (summation) or `ρ_a(0) V_a(0)` (continuity), set on the first call.
    thermo: Vec<f64>,
    force: Vec<[f64; 2]>,
    lap: Vec<[f64; 2]>,
    vel: Vec<[f64; 2]>,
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
            geo,
            pts: Vec::with_capacity(n),
            thermo: Vec::new(),
            force: vec![[0.0; 2]; n],
            lap: vec![[0.0; 2]; n],
            vel: vec![[0.0; 2]; n],
        })
    }

    /// The geometry of the last evaluation (cells, derivatives, FEM weights).
    #[must_use]
    pub fn geometry(&self) -> &VoronoiGeometry {
        &self.geo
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
        let State {
            fluid, rho, vol, ..
        } = st;
        vol.par_iter_mut()
            .zip(rho.par_iter_mut())
            .enumerate()
            .with_min_len(CHUNK)
            .for_each(|(a, (va, ra))| {
                if fluid[a] {
                    *va = areas[a];
                    *ra = thermo[a] / areas[a];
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
            let (vel, rho, pts, metric) = (&self.vel, &st.rho, ctx.points, ctx.metric);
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
                        for k in d.ptr[a]..d.ptr[a + 1] {
                            let b = d.nbr[k] as usize;
                            let w = match op {
                                VoronoiViscous::Fem => fem.weights[k],
                                VoronoiViscous::Covolume => {
                                    // A_ab / r_ab = 2 (∂V_a/∂r_b · u_ab) / r_ab
                                    let sep = metric.sep(&pts[b], &pts[a]);
                                    let g = d.dva_drb[k];
                                    2.0 * (g[0] * sep[0] + g[1] * sep[1]) / norm2(&sep)
                                }
                            };
                            let coef = 0.5 * (rho[a] + rho[b]) * w;
                            let vb = vel[b];
                            s[0] += coef * (vb[0] - va[0]);
                            s[1] += coef * (vb[1] - va[1]);
                        }
                        *o = s;
                    }
                });
        }
        let (force, lap) = (&self.force, &self.lap);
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
                }
            });
        Ok(())
    }
}

#[cfg(test)]
mod tests;
