//! Particle hydrodynamics: a weakly compressible fluid of particles with fixed wall
//! particles, advanced in time by kick–drift–kick (docs/definitions.md §5).
//!
//! # Equations (document §4.3.1–4.3.2)
//!
//! Each particle `a` carries a constant mass `m_a`, a volume `V_a` determined by all the
//! positions, a density `ρ_a = m_a/V_a`, and a pressure from the equation of state
//! ([`eos`]: Tait/Cole, `p = B[(ρ/ρ₀)^γ − 1] + p_b`, `B = ρ₀c₀²/γ`, `γ = 7`). The
//! pressure force is the generic one of eq. 4.14, `m_a dv_a/dt = Σ_b (∂V_b/∂r_a) p_b`,
//! which conserves energy `Σ_a (½ m_a v_a² + m_a e(ρ_a))` and linear momentum by
//! construction; viscosity and body forces are added:
//! `dv_a/dt = (1/m_a) Σ_b (∂V_b/∂r_a) p_b + (ν∇²v)_a + g`.
//!
//! # The seam between the engine and a scheme
//!
//! A [`Scheme`] says what a volume is and what the forces are; everything else is the
//! engine's and shared: the [`State`] (structure of arrays; positions in the
//! [`ParticleSet`] with its Verlet list), the equation of state, the walls ([`walls`]),
//! the time integration ([`integrator`]), the [`monitors`], checkpoints, and the blow-up
//! checks. Each evaluation of the accelerations runs
//!
//! 1. the Verlet list update (rebuilt only past half the skin),
//! 2. [`Scheme::volumes`]: fluid `V_a` and `ρ_a`,
//! 3. the equation of state for the fluid pressures,
//! 4. [`Walls::update`]: wall pressure, density, volume and no-slip velocity
//!    (Adami, Hu & Adams 2012),
//! 5. [`Scheme::forces`]: fluid accelerations from pressure and viscosity (walls
//!    included as particles), then the body force.
//!
//! [`sph::Sph`] is the SPH scheme (`1/V_a = Σ_b W_ab`, eq. 4.17); [`voronoi::Voronoi`]
//! the document's Voronoi scheme (`V_a` = closed Voronoi cell, `Σ_b p_b ∂V_b/∂r_a` with
//! the exact volume derivatives, lumped FEM viscosity), keeping its triangulation as
//! scheme state (repaired by flips every step); the kernel and Verlet list serve it only
//! for the wall extrapolation. Neither needs a change to the state, integrator, walls,
//! monitors, outputs or restart.
//!
//! # Free surface
//!
//! Kernel-sum volumes are too large where the support is cut by the free surface, so
//! `ρ < ρ₀` and the equation of state gives tension there, which clumps particles
//! (tensile instability). For free-surface flows the pressure is **clamped, `p ≥ 0`**
//! (and the internal energy made consistent with it, [`eos`]): the surface layer
//! carries no tension, the bulk is untouched, and the scheme stays exactly the
//! document's (the clamped `p(ρ)` is still a barotropic equation of state, so the force
//! is still `−∂E/∂r_a` of the discrete internal energy). For closed periodic flows
//! (Taylor–Green, periodic box) there is no surface and a **background pressure**
//! `p_b` keeps `p > 0` (the same mechanism, a uniform offset of the equation of state,
//! that the transport-velocity formulation of Adami, Hu & Adams 2013 relies on). The
//! second, switchable formulation integrates the density by the continuity equation
//! with δ-SPH diffusion ([`sph::DensityForm::Continuity`]): it needs no surface
//! treatment and keeps a tank at rest hydrostatic, at the price of leaving the
//! variational structure of eq. 4.14 (the energy is then conserved only to the time
//! and diffusion error).
//!
//! # Determinism
//!
//! Every pair sum runs in parallel over particles, each particle summing over its own
//! sorted neighbour row: no atomics, no reductions whose order varies. Monitors use
//! chunked sums added in order; maxima are exact. The same input gives the same bits
//! on any number of threads, and a run restarted from a [`Checkpoint`] (which stores the
//! Verlet list's reference positions, so the neighbours are rebuilt at the same steps)
//! continues bit for bit.

pub mod eos;
pub mod integrator;
pub mod monitors;
pub mod sph;
pub mod state;
pub mod voronoi;
pub mod walls;

#[cfg(test)]
mod tests;

use rayon::prelude::*;

pub use eos::Tait;
pub use integrator::TimeStep;
pub use monitors::{FrontProbe, Monitors};
pub use sph::{DensityForm, Sph, ViscousOperator};
pub use state::{Metric, State};
pub use voronoi::{Voronoi, VoronoiViscous};
pub use walls::Walls;

use crate::kernels::{FixedKernel, Kernel};
use crate::particles::{Domain, NeighbourLists, ParticleSet};
use crate::{Error, Result};

/// Physical parameters every scheme uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Physics<const D: usize> {
    /// Equation of state.
    pub eos: Tait,
    /// Kinematic viscosity `ν` (0 = inviscid).
    pub nu: f64,
    /// Artificial viscosity `α` (Monaghan 1992; 0 = off).
    pub alpha: f64,
    /// Body acceleration (gravity and any driving force).
    pub body: [f64; D],
}

/// What a scheme sees while evaluating volumes and forces.
#[derive(Debug, Clone, Copy)]
pub struct Ctx<'a, const D: usize> {
    /// Positions (fluid and wall).
    pub points: &'a [[f64; D]],
    /// Minimum-image separations.
    pub metric: &'a Metric<D>,
    /// Verlet neighbour lists (every pair within the kernel support is in them).
    pub lists: &'a NeighbourLists,
    /// The kernel at the run's fixed `h`.
    pub kernel: &'a FixedKernel,
    /// Physical parameters.
    pub phys: &'a Physics<D>,
}

impl<const D: usize> Ctx<'_, D> {
    /// The neighbours `b ≠ a` of `a` within the kernel support, in the Verlet row's
    /// (sorted) order, with `x_ab = x_a − x_b` (minimum image) and `|x_ab|²`.
    #[inline]
    pub fn pairs(&self, a: usize) -> impl Iterator<Item = (usize, [f64; D], f64)> + '_ {
        let xa = self.points[a];
        let rc2 = self.kernel.radius2();
        self.lists.row(a).iter().filter_map(move |&b| {
            let b = b as usize;
            if b == a {
                return None;
            }
            let dx = self.metric.sep(&xa, &self.points[b]);
            let r2 = state::norm2(&dx);
            (r2 < rc2).then_some((b, dx, r2))
        })
    }
}

/// The most particles in one task of a neighbour-sum pass. Without a bound rayon cuts a
/// pass into a few pieces per thread and splits further only when a piece is stolen;
/// the particles of one pass cost unequally (walls return at once, fluid particles at
/// the free surface have fewer neighbours), so the last piece left one thread idle for
/// up to a quarter of the pass (a dam-break step at 80 across ran 1.54x faster on two
/// threads than on one; 1.77x with this bound).
pub(crate) const PAIR_CHUNK: usize = 128;

/// A particle scheme: how volumes and forces follow from the positions.
pub trait Scheme<const D: usize>: Send + Sync + std::fmt::Debug {
    /// Name (`"sph"`, `"voronoi"`).
    fn name(&self) -> &'static str;
    /// Whether the scheme integrates the density in time (`st.drho`, set by `forces`).
    fn evolves_density(&self) -> bool {
        false
    }
    /// Fluid volumes `V_a`, densities `ρ_a` and pressures `p_a` from the equation of
    /// state `ctx.phys.eos` (wall entries are the walls'), in one pass.
    ///
    /// # Errors
    /// Scheme-specific (e.g. a geometry that admits no cells).
    fn volumes(&mut self, ctx: &Ctx<'_, D>, st: &mut State<D>) -> Result<()>;
    /// Fluid accelerations from pressure, viscosity and the body force `ctx.phys.body`
    /// into `st.acc` (walls: zero). Fluid `p`, `ρ`, `V` and the wall values are current.
    ///
    /// # Errors
    /// Scheme-specific.
    fn forces(&mut self, ctx: &Ctx<'_, D>, st: &mut State<D>) -> Result<()>;
    /// Whether particles move with a transport velocity `ṽ = v + ½Δt ã` rather than
    /// with `v` (`ã` in `st.acc_shift`, set by `forces`).
    fn transports(&self) -> bool {
        false
    }
    /// Recompute `st.acc_shift` alone at the current positions and volumes, bit for bit
    /// as `forces` does (a restart needs it; schemes without transport do nothing).
    ///
    /// # Errors
    /// Scheme-specific.
    fn shift(&mut self, _ctx: &Ctx<'_, D>, _st: &mut State<D>) -> Result<()> {
        Ok(())
    }
    /// Fluid particles whose viscous operator fell back to the scheme's default at the
    /// last force evaluation (the Voronoi scheme's SME rows without a usable solution).
    fn viscous_fallbacks(&self) -> usize {
        0
    }
}

/// Which scheme to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SchemeName {
    /// [`sph::Sph`].
    Sph,
    /// [`voronoi::Voronoi`] (2D).
    Voronoi,
}

impl SchemeName {
    /// Parse a scheme name.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] naming the accepted names.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "sph" => Ok(Self::Sph),
            "voronoi" => Ok(Self::Voronoi),
            _ => Err(Error::InvalidInput(format!(
                "unknown scheme {name:?}; expected \"sph\" or \"voronoi\""
            ))),
        }
    }
}

/// Everything that defines a run besides the particles.
#[derive(Debug, Clone, PartialEq)]
pub struct Params<const D: usize> {
    /// Initial particle spacing `Δx`.
    pub spacing: f64,
    /// Smoothing length `h` (a fixed multiple of `Δx`).
    pub h: f64,
    /// Smoothing kernel.
    pub kernel: Kernel,
    /// Verlet skin (added to the kernel support).
    pub skin: f64,
    /// Reference density.
    pub rho0: f64,
    /// Reference sound speed.
    pub c0: f64,
    /// Equation-of-state exponent.
    pub gamma: i32,
    /// Background pressure.
    pub background: f64,
    /// Clamp `p ≥ 0` (free surfaces).
    pub clamp: bool,
    /// Kinematic viscosity.
    pub nu: f64,
    /// Artificial viscosity coefficient.
    pub alpha: f64,
    /// Viscous operator.
    pub viscous: ViscousOperator,
    /// Body acceleration.
    pub body: [f64; D],
    /// Time-step rule.
    pub time_step: TimeStep,
    /// Two particles closer than this are rejected as overlapping.
    pub min_distance: f64,
    /// Dam-break probe.
    pub front: Option<FrontProbe>,
    /// Scheme.
    pub scheme: SchemeName,
    /// Density: summation (default) or continuity (SPH: with δ-SPH; Voronoi: exact,
    /// `ρ_a V_a` constant).
    pub density: DensityForm,
    /// Voronoi: disk radius closing the free-surface cells, in units of the spacing.
    pub eta: f64,
    /// Voronoi: viscous operator.
    pub voronoi_viscous: VoronoiViscous,
    /// Background pressure of the SPH transport-velocity correction (None: off).
    pub transport: Option<f64>,
}

impl<const D: usize> Params<D> {
    /// Defaults for spacing `dx`: Wendland C2, `h = 1.3 Δx`, skin `0.3 h`, `ρ₀ = 1`,
    /// `c₀ = 10`, `γ = 7`, no background pressure, no clamp, inviscid, Morris operator,
    /// no body force, overlap below `Δx/2`; Voronoi: `η = 1`, FEM viscosity.
    #[must_use]
    pub fn new(dx: f64) -> Self {
        Self {
            spacing: dx,
            h: 1.3 * dx,
            kernel: Kernel::WendlandC2,
            skin: 0.3 * 1.3 * dx,
            rho0: 1.0,
            c0: 10.0,
            gamma: 7,
            background: 0.0,
            clamp: false,
            nu: 0.0,
            alpha: 0.0,
            viscous: ViscousOperator::Morris,
            body: [0.0; D],
            time_step: TimeStep::default(),
            min_distance: 0.5 * dx,
            front: None,
            scheme: SchemeName::Sph,
            density: DensityForm::Summation,
            eta: 1.0,
            voronoi_viscous: VoronoiViscous::Fem,
            transport: None,
        }
    }

    fn check(&self) -> Result<()> {
        let pos = |x: f64| x.is_finite() && x > 0.0;
        let nonneg = |x: f64| x.is_finite() && x >= 0.0;
        let bad = |what: &str, x: f64| {
            Err(Error::InvalidInput(format!(
                "{what} must be finite and {}, got {x}",
                if what == "viscosity" || what == "alpha" || what == "skin" {
                    ">= 0"
                } else {
                    "> 0"
                }
            )))
        };
        if !pos(self.spacing) {
            return bad("spacing", self.spacing);
        }
        if !pos(self.h) {
            return bad("h", self.h);
        }
        if !nonneg(self.skin) {
            return bad("skin", self.skin);
        }
        if !nonneg(self.nu) {
            return bad("viscosity", self.nu);
        }
        if !nonneg(self.alpha) {
            return bad("alpha", self.alpha);
        }
        if !(self.min_distance.is_finite() && self.min_distance >= 0.0) {
            return bad("min_distance", self.min_distance);
        }
        if self.body.iter().any(|g| !g.is_finite()) {
            return Err(Error::InvalidInput(format!(
                "body acceleration must be finite, got {:?}",
                self.body
            )));
        }
        if let Some(pt) = self.transport {
            if !pos(pt) {
                return bad("transport background pressure", pt);
            }
            if self.clamp || !matches!(self.density, DensityForm::Summation) {
                return Err(Error::InvalidInput(
                    "the transport-velocity correction is for flows without a free surface \
                     with the summation density: it cannot be combined with the p >= 0 clamp \
                     or the continuity density"
                        .into(),
                ));
            }
        }
        self.time_step.check()
    }
}

/// An error that stops a run: bad input, or a blow-up naming the step and particle.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// Invalid input or parameters.
    #[error(transparent)]
    Input(#[from] Error),
    /// The run blew up at `step` (the step being taken), at `particle`.
    #[error("simulation blew up at step {step} (t = {t:.6e}), particle {particle}: {reason}")]
    BlowUp {
        /// The step being taken when it failed (1-based count of steps).
        step: u64,
        /// Time at the start of that step.
        t: f64,
        /// The offending particle.
        particle: usize,
        /// What went wrong.
        reason: String,
    },
}

/// Everything needed to continue a run bit for bit (with the same particles and
/// parameters).
#[derive(Debug, Clone, PartialEq)]
pub struct Checkpoint<const D: usize> {
    /// Time.
    pub t: f64,
    /// Steps taken.
    pub step: u64,
    /// The last step size.
    pub dt: f64,
    /// The first step size (the blow-up check compares with it).
    pub dt0: f64,
    /// Positions.
    pub x: Vec<[f64; D]>,
    /// Velocities.
    pub v: Vec<[f64; D]>,
    /// Accelerations.
    pub acc: Vec<[f64; D]>,
    /// Densities.
    pub rho: Vec<f64>,
    /// Pressures.
    pub p: Vec<f64>,
    /// Volumes.
    pub vol: Vec<f64>,
    /// Velocities shown to the viscous terms.
    pub v_visc: Vec<[f64; D]>,
    /// Density rates.
    pub drho: Vec<f64>,
    /// The Verlet list's reference positions.
    pub verlet_reference: Vec<[f64; D]>,
    /// The Verlet list's build count.
    pub verlet_builds: u64,
}

/// A running simulation.
#[derive(Debug)]
pub struct Simulation<const D: usize> {
    params: Params<D>,
    kernel: FixedKernel,
    phys: Physics<D>,
    metric: Metric<D>,
    particles: ParticleSet<D>,
    state: State<D>,
    scheme: Box<dyn Scheme<D>>,
    walls: Walls<D>,
    t: f64,
    step: u64,
    dt: f64,
    dt0: f64,
    failed: Option<String>,
    rho_half: Vec<f64>,
    /// Largest fluid `|v|²` and `|a|²` of the current state, from the pass that made it
    /// (`None`: not known, computed on demand).
    maxima: Option<(f64, f64)>,
    /// Largest displacement since the Verlet build, measured by the drift (`None`: not
    /// measured).
    moved: Option<f64>,
}

impl<const D: usize> Simulation<D> {
    /// A simulation of the particles at `x` (fluid where `fluid[a]`, fixed walls
    /// elsewhere) with velocities `v` and masses `m`, in `domain` (closed or periodic
    /// axes), at time 0. Evaluates the accelerations of the initial state.
    ///
    /// # Errors
    /// [`SimError::Input`] for inconsistent lengths, non-finite or non-positive values,
    /// walls that move, no fluid, particles outside the domain, two particles closer
    /// than `min_distance` (named), a neighbour range reaching half a period.
    pub fn new(
        x: Vec<[f64; D]>,
        v: Vec<[f64; D]>,
        m: Vec<f64>,
        fluid: Vec<bool>,
        domain: Option<Domain<D>>,
        params: Params<D>,
    ) -> std::result::Result<Self, SimError> {
        Self::with_density(x, v, m, fluid, domain, params, None)
    }

    /// As [`Simulation::new`], with initial fluid densities (needed by the continuity
    /// density, ignored by the summation density, which follows from the positions).
    ///
    /// # Errors
    /// As [`Simulation::new`], and for densities that are not finite and positive.
    pub fn with_density(
        x: Vec<[f64; D]>,
        v: Vec<[f64; D]>,
        m: Vec<f64>,
        fluid: Vec<bool>,
        domain: Option<Domain<D>>,
        params: Params<D>,
        initial_rho: Option<Vec<f64>>,
    ) -> std::result::Result<Self, SimError> {
        params.check()?;
        let n = x.len();
        if v.len() != n || m.len() != n || fluid.len() != n {
            return Err(Error::InvalidInput(format!(
                "x, v, m and fluid must have one entry per particle: {n}, {}, {}, {}",
                v.len(),
                m.len(),
                fluid.len()
            ))
            .into());
        }
        if !fluid.iter().any(|&f| f) {
            return Err(Error::InvalidInput("there are no fluid particles".into()).into());
        }
        if let Some(a) = m.iter().position(|&m| !(m.is_finite() && m > 0.0)) {
            return Err(Error::InvalidInput(format!(
                "mass of particle {a} must be finite and > 0, got {}",
                m[a]
            ))
            .into());
        }
        if let Some(a) = v.iter().position(|v| v.iter().any(|c| !c.is_finite())) {
            return Err(Error::InvalidInput(format!(
                "velocity of particle {a} is not finite: {:?}",
                v[a]
            ))
            .into());
        }
        if let Some(a) = (0..n).find(|&a| !fluid[a] && v[a].iter().any(|&c| c != 0.0)) {
            return Err(Error::InvalidInput(format!(
                "wall particle {a} has velocity {:?}: walls are fixed (zero velocity)",
                v[a]
            ))
            .into());
        }
        let kernel = params.kernel.fixed(params.h, D)?;
        let eos = Tait::new(
            params.rho0,
            params.c0,
            params.gamma,
            params.background,
            params.clamp,
        )?;
        let phys = Physics {
            eos,
            nu: params.nu,
            alpha: params.alpha,
            body: params.body,
        };
        let particles = ParticleSet::new(x, domain)?;
        let metric = Metric::new(particles.domain());
        let scheme: Box<dyn Scheme<D>> = match params.scheme {
            SchemeName::Sph => Box::new(Sph {
                viscous: params.viscous,
                density: params.density,
                transport: params.transport,
            }),
            SchemeName::Voronoi => Box::new(Voronoi::new(
                n,
                params.spacing,
                params.eta,
                particles.domain(),
                params.voronoi_viscous,
                params.density,
                params.transport,
            )?),
        };
        let walls = Walls::new(&fluid);
        let mut state = State::new(fluid, m, v);
        if let Some(rho) = initial_rho {
            if rho.len() != n {
                return Err(Error::InvalidInput(format!(
                    "initial density needs one entry per particle, got {} for {n}",
                    rho.len()
                ))
                .into());
            }
            if let Some(a) = rho.iter().position(|r| !(r.is_finite() && *r > 0.0)) {
                return Err(Error::InvalidInput(format!(
                    "initial density of particle {a} must be finite and > 0, got {}",
                    rho[a]
                ))
                .into());
            }
            state.rho = rho;
        } else if matches!(params.density, DensityForm::Continuity { .. }) {
            return Err(Error::InvalidInput(
                "the continuity density needs an initial density per particle".into(),
            )
            .into());
        }
        let mut sim = Self {
            params,
            kernel,
            phys,
            metric,
            particles,
            state,
            scheme,
            walls,
            t: 0.0,
            step: 0,
            dt: 0.0,
            dt0: 0.0,
            failed: None,
            rho_half: Vec::new(),
            maxima: None,
            moved: None,
        };
        sim.check_overlaps()?;
        sim.accelerations()?;
        sim.dt0 = sim.next_dt();
        sim.dt = sim.dt0;
        Ok(sim)
    }

    fn check_overlaps(&mut self) -> Result<()> {
        let dmin = self.params.min_distance;
        let (rc, skin) = (self.kernel.radius(), self.params.skin);
        self.particles.verlet(rc, skin)?;
        let Some(vl) = self.particles.verlet_list() else {
            unreachable!("made above")
        };
        let lists = vl.lists();
        let pts = self.particles.points();
        let d2 = dmin * dmin;
        let found = (0..pts.len()).into_par_iter().find_first(|&a| {
            lists.row(a).iter().any(|&b| {
                let b = b as usize;
                b > a && state::norm2(&self.metric.sep(&pts[a], &pts[b])) < d2
            })
        });
        if let Some(a) = found {
            let b = lists
                .row(a)
                .iter()
                .map(|&b| b as usize)
                .find(|&b| b > a && state::norm2(&self.metric.sep(&pts[a], &pts[b])) < d2)
                .unwrap_or(a);
            let kind = |i: usize| if self.state.fluid[i] { "fluid" } else { "wall" };
            let r = state::norm2(&self.metric.sep(&pts[a], &pts[b])).sqrt();
            return Err(Error::InvalidInput(format!(
                "{} particle {a} and {} particle {b} overlap: distance {r:.3e} < {dmin:.3e} \
                 (half the spacing)",
                kind(a),
                kind(b)
            )));
        }
        Ok(())
    }

    /// Evaluate volumes, pressures, wall values and accelerations at the current
    /// positions and velocities.
    fn accelerations(&mut self) -> Result<()> {
        let (rc, skin) = (self.kernel.radius(), self.params.skin);
        self.particles.verlet_after(rc, skin, self.moved.take())?;
        let Some(vl) = self.particles.verlet_list() else {
            unreachable!("made above")
        };
        let ctx = Ctx {
            points: self.particles.points(),
            metric: &self.metric,
            lists: vl.lists(),
            kernel: &self.kernel,
            phys: &self.phys,
        };
        self.scheme.volumes(&ctx, &mut self.state)?;
        self.walls.update(&ctx, &mut self.state);
        self.scheme.forces(&ctx, &mut self.state)
    }

    /// Effective kinematic viscosity for the time-step limit.
    fn nu_eff(&self) -> f64 {
        #[allow(clippy::cast_precision_loss)]
        let av = self.phys.alpha * self.kernel.h() * self.phys.eos.c0 / (2.0 * (D as f64 + 2.0));
        self.phys.nu + av
    }

    /// The largest fluid speed and acceleration (kept from the last half kick, else one
    /// pass).
    fn fluid_maxima(&self) -> (f64, f64) {
        let (v2, a2) = self.maxima.unwrap_or_else(|| {
            let State { fluid, v, acc, .. } = &self.state;
            (0..v.len())
                .into_par_iter()
                .with_min_len(1024)
                .filter(|&a| fluid[a])
                .map(|a| (state::norm2(&v[a]), state::norm2(&acc[a])))
                .reduce(|| (0.0, 0.0), |x, y| (x.0.max(y.0), x.1.max(y.1)))
        });
        (v2.sqrt(), a2.sqrt())
    }

    /// The step the next step will take.
    #[must_use]
    pub fn next_dt(&self) -> f64 {
        let (vmax, amax) = self.fluid_maxima();
        self.params
            .time_step
            .dt(self.kernel.h(), self.phys.eos.c0, self.nu_eff(), vmax, amax)
    }

    fn blow_up(&mut self, particle: usize, reason: String) -> SimError {
        let e = SimError::BlowUp {
            step: self.step + 1,
            t: self.t,
            particle,
            reason,
        };
        self.failed = Some(e.to_string());
        e
    }

    /// The first half of a step in one pass over the particles (each fluid particle's
    /// updates are independent of the others', so one pass gives the bits of the
    /// separate passes it replaces): the half kick `v_{n+½} = v_n + ½Δt a_n`; with a
    /// continuity density `ρ_{n+½} = ρ_n + ½Δt ρ̇_n` (kept for the second half) and
    /// `ρ ← ρ_n + Δt ρ̇_n` (what the forces at `x_{n+1}` see); with transport velocities
    /// `ṽ_{n+½} = v_{n+½} + ½Δt ã_n` (Adami, Hu & Adams 2013, eq. 13); the drift
    /// `x_{n+1} = x_n + Δt v_{n+½}` (or `ṽ_{n+½}`), wrapped into the periodic axes; and
    /// the check of the new positions: the first fluid particle with a non-finite
    /// position, else the first particle outside the domain (`None` if all are fine).
    fn first_half(&mut self, dt: f64) -> Option<(usize, String)> {
        let half = 0.5 * dt;
        let cont = self.scheme.evolves_density();
        let transport = self.scheme.transports();
        let n = self.state.len();
        self.rho_half.resize(n, 0.0);
        self.maxima = None;
        let State {
            fluid,
            v,
            acc,
            rho,
            drho,
            v_adv,
            acc_shift,
            ..
        } = &mut self.state;
        let (fluid, acc, drho, acc_shift) = (&*fluid, &*acc, &*drho, &*acc_shift);
        let rho_half = &mut self.rho_half;
        let (nan, out, dom, moved) = self.particles.positions_mut_wrapping(|x, dom, refx| {
            let (nan, out, moved) = x
                .par_iter_mut()
                .zip(v.par_iter_mut())
                .zip(v_adv.par_iter_mut())
                .zip(rho.par_iter_mut().zip(rho_half.par_iter_mut()))
                .enumerate()
                .with_min_len(1024)
                .map(|(a, (((x, v), w), (r, rh)))| {
                    if cont {
                        *rh = *r + half * drho[a];
                    }
                    if fluid[a] {
                        integrator::kick_one(v, &acc[a], half);
                        if cont {
                            *r += dt * drho[a];
                        }
                        let drift = if transport {
                            for i in 0..D {
                                w[i] = v[i] + half * acc_shift[a][i];
                            }
                            &*w
                        } else {
                            &*v
                        };
                        for i in 0..D {
                            x[i] += dt * drift[i];
                        }
                    }
                    let nan = fluid[a] && x.iter().any(|c| !c.is_finite());
                    if let Some(d) = dom {
                        d.wrap(x);
                    }
                    let out = dom.is_some_and(|d| !d.contains(x));
                    // displacement since the Verlet build (as `VerletList::max_displacement`)
                    let moved = refx.map_or(0.0, |q| {
                        let mut dx = [0.0; D];
                        for i in 0..D {
                            dx[i] = x[i] - q[a][i];
                        }
                        if let Some(d) = dom {
                            d.min_image(&mut dx);
                        }
                        dx.iter().map(|c| c * c).sum::<f64>()
                    });
                    (
                        if nan { a } else { usize::MAX },
                        if out { a } else { usize::MAX },
                        moved,
                    )
                })
                .reduce(
                    || (usize::MAX, usize::MAX, 0.0),
                    |x, y| (x.0.min(y.0), x.1.min(y.1), x.2.max(y.2)),
                );
            (nan, out, dom.copied(), refx.map(|_| moved.sqrt()))
        });
        self.moved = moved;
        let pts = self.particles.points();
        if nan != usize::MAX {
            return Some((nan, format!("non-finite position {:?}", pts[nan])));
        }
        let d = dom?;
        (out != usize::MAX).then(|| {
            let reason = format!(
                "it left the domain lo = {:?}, hi = {:?} at {:?}",
                d.lo, d.hi, pts[out]
            );
            (out, reason)
        })
    }

    /// The second half of a step in one pass: `v_{n+1} = v_{n+½} + ½Δt a_{n+1}` and,
    /// with a continuity density, `ρ_{n+1} = ρ_{n+½} + ½Δt ρ̇_{n+1}`, `p = p(ρ_{n+1})`.
    /// Returns the first fluid particle with a non-finite acceleration (its velocity is
    /// left as it was; the others are kicked, but the step fails and the simulation
    /// cannot continue) and the first whose new density is not positive. Keeps the largest
    /// fluid `|v|²` and `|a|²` for the next step's Δt (no separate pass).
    fn second_half(&mut self, half: f64) -> (Option<usize>, Option<usize>) {
        let cont = self.scheme.evolves_density();
        let eos = self.phys.eos;
        let State {
            fluid,
            v,
            acc,
            rho,
            drho,
            p,
            ..
        } = &mut self.state;
        let (fluid, acc, drho, rho_half) = (&*fluid, &*acc, &*drho, &self.rho_half);
        let (bad_acc, bad_rho, v2, a2) = v
            .par_iter_mut()
            .zip(rho.par_iter_mut().zip(p.par_iter_mut()))
            .enumerate()
            .with_min_len(1024)
            .map(|(a, (v, (r, pr)))| {
                const NONE: usize = usize::MAX;
                if !fluid[a] {
                    return (NONE, NONE, 0.0, 0.0);
                }
                if acc[a].iter().any(|c| !c.is_finite()) {
                    return (a, NONE, 0.0, 0.0);
                }
                integrator::kick_one(v, &acc[a], half);
                let (v2, a2) = (state::norm2(v), state::norm2(&acc[a]));
                if cont {
                    *r = rho_half[a] + half * drho[a];
                    *pr = eos.pressure(*r);
                    if r.is_nan() || *r <= 0.0 {
                        return (NONE, a, v2, a2);
                    }
                }
                (NONE, NONE, v2, a2)
            })
            .reduce(
                || (usize::MAX, usize::MAX, 0.0, 0.0),
                |x, y| (x.0.min(y.0), x.1.min(y.1), x.2.max(y.2), x.3.max(y.3)),
            );
        self.maxima = Some((v2, a2));
        let some = |a: usize| (a != usize::MAX).then_some(a);
        (some(bad_acc), some(bad_rho))
    }

    /// Take one kick–drift–kick step.
    ///
    /// # Errors
    /// [`SimError::BlowUp`] for a step below `1e-3` of the first, a non-finite
    /// position, velocity or acceleration, or a particle leaving the domain; the
    /// simulation cannot continue after that.
    pub fn step(&mut self) -> std::result::Result<(), SimError> {
        if let Some(msg) = &self.failed {
            return Err(Error::InvalidInput(format!(
                "the simulation failed earlier and cannot continue: {msg}"
            ))
            .into());
        }
        let dt = self.next_dt();
        if dt.is_nan() || dt < 1e-3 * self.dt0 {
            let amax = (0..self.state.len())
                .filter(|&a| self.state.fluid[a])
                .max_by(|&a, &b| {
                    state::norm2(&self.state.acc[a]).total_cmp(&state::norm2(&self.state.acc[b]))
                })
                .unwrap_or(0);
            let reason = format!(
                "time step {dt:.3e} fell below 1e-3 of the first step {:.3e} (largest \
                 acceleration {:.3e})",
                self.dt0,
                state::norm2(&self.state.acc[amax]).sqrt()
            );
            return Err(self.blow_up(amax, reason));
        }
        let half = 0.5 * dt;
        if let Some((a, reason)) = self.first_half(dt) {
            return Err(self.blow_up(a, reason));
        }
        if let Err(e) = self.accelerations() {
            return Err(self.blow_up(0, format!("force evaluation failed: {e}")));
        }
        let (bad_acc, bad_rho) = self.second_half(half);
        if let Some(a) = bad_acc {
            let reason = format!("non-finite acceleration {:?}", self.state.acc[a]);
            return Err(self.blow_up(a, reason));
        }
        if let Some(a) = bad_rho {
            let reason = format!("density {} is not positive", self.state.rho[a]);
            return Err(self.blow_up(a, reason));
        }
        self.t += dt;
        self.step += 1;
        self.dt = dt;
        Ok(())
    }

    /// Take steps until `max_steps` were taken or `t >= t_end`; returns the number taken.
    ///
    /// # Errors
    /// As [`Simulation::step`].
    pub fn advance(&mut self, max_steps: u64, t_end: f64) -> std::result::Result<u64, SimError> {
        let mut k = 0;
        while k < max_steps && self.t < t_end {
            self.step()?;
            k += 1;
        }
        Ok(k)
    }

    /// Time.
    #[must_use]
    pub fn t(&self) -> f64 {
        self.t
    }

    /// Steps taken.
    #[must_use]
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// The last step size (before the first step: the first step's).
    #[must_use]
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The first step size.
    #[must_use]
    pub fn dt0(&self) -> f64 {
        self.dt0
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> &Params<D> {
        &self.params
    }

    /// The state.
    #[must_use]
    pub fn state(&self) -> &State<D> {
        &self.state
    }

    /// Positions.
    #[must_use]
    pub fn positions(&self) -> &[[f64; D]] {
        self.particles.points()
    }

    /// The scheme's name.
    #[must_use]
    pub fn scheme_name(&self) -> &'static str {
        self.scheme.name()
    }

    /// Fluid particles whose viscous operator fell back to the scheme's default at the
    /// last force evaluation ([`Scheme::viscous_fallbacks`]).
    #[must_use]
    pub fn viscous_fallbacks(&self) -> usize {
        self.scheme.viscous_fallbacks()
    }

    /// How many times the neighbour lists were built.
    #[must_use]
    pub fn neighbour_builds(&self) -> usize {
        self.particles.verlet_list().map_or(0, |v| v.builds())
    }

    /// Number of wall particles.
    #[must_use]
    pub fn n_walls(&self) -> usize {
        self.walls.len()
    }

    /// The monitors of the current state.
    #[must_use]
    pub fn monitors(&self) -> Monitors<D> {
        let periodic = self.particles.domain().map_or([false; D], |d| d.periodic);
        monitors::measure(
            self.particles.points(),
            periodic,
            &self.state,
            &self.phys.eos,
            self.phys.body,
            self.params.front.as_ref(),
            (self.t, self.step, self.dt),
        )
    }

    /// Everything needed to continue this run bit for bit.
    #[must_use]
    pub fn checkpoint(&self) -> Checkpoint<D> {
        let vl = self.particles.verlet_list();
        Checkpoint {
            t: self.t,
            step: self.step,
            dt: self.dt,
            dt0: self.dt0,
            x: self.particles.points().to_vec(),
            v: self.state.v.clone(),
            acc: self.state.acc.clone(),
            rho: self.state.rho.clone(),
            p: self.state.p.clone(),
            vol: self.state.vol.clone(),
            v_visc: self.state.v_visc.clone(),
            drho: self.state.drho.clone(),
            verlet_reference: vl.map(|v| v.reference().to_vec()).unwrap_or_default(),
            verlet_builds: vl.map_or(0, |v| v.builds() as u64),
        }
    }

    /// Continue from `ck` (saved from a run with the same particles and parameters).
    ///
    /// # Errors
    /// [`SimError::Input`] if the arrays do not have one entry per particle or hold
    /// non-finite values, or a wall velocity is non-zero.
    pub fn restore(&mut self, ck: &Checkpoint<D>) -> std::result::Result<(), SimError> {
        let n = self.state.len();
        let lens = [
            ck.x.len(),
            ck.v.len(),
            ck.acc.len(),
            ck.rho.len(),
            ck.p.len(),
            ck.vol.len(),
            ck.v_visc.len(),
            ck.drho.len(),
            ck.verlet_reference.len(),
        ];
        if lens.iter().any(|&l| l != n) {
            return Err(Error::InvalidInput(format!(
                "checkpoint arrays {lens:?} do not match the {n} particles of this run"
            ))
            .into());
        }
        if !(ck.t.is_finite() && ck.dt.is_finite() && ck.dt0 > 0.0) {
            return Err(Error::InvalidInput(format!(
                "checkpoint has a bad time or step: t = {}, dt = {}, dt0 = {}",
                ck.t, ck.dt, ck.dt0
            ))
            .into());
        }
        if let Some(a) = (0..n).find(|&a| !self.state.fluid[a] && ck.v[a].iter().any(|&c| c != 0.0))
        {
            return Err(Error::InvalidInput(format!(
                "checkpoint gives wall particle {a} a velocity: wrong checkpoint for this run"
            ))
            .into());
        }
        self.particles.set_positions(&ck.x)?;
        let builds = usize::try_from(ck.verlet_builds).unwrap_or(usize::MAX);
        self.particles.restore_verlet(
            self.kernel.radius(),
            self.params.skin,
            &ck.verlet_reference,
            builds,
        )?;
        self.maxima = None;
        self.moved = None;
        self.state.v.clone_from(&ck.v);
        self.state.acc.clone_from(&ck.acc);
        self.state.rho.clone_from(&ck.rho);
        self.state.p.clone_from(&ck.p);
        self.state.vol.clone_from(&ck.vol);
        self.state.v_visc.clone_from(&ck.v_visc);
        self.state.drho.clone_from(&ck.drho);
        if self.scheme.transports() {
            // ã depends on positions and volumes only: recomputed, bit for bit
            let vl = self.particles.verlet_list().ok_or_else(|| {
                SimError::from(Error::InvalidInput("no Verlet list after restore".into()))
            })?;
            let ctx = Ctx {
                points: self.particles.points(),
                metric: &self.metric,
                lists: vl.lists(),
                kernel: &self.kernel,
                phys: &self.phys,
            };
            self.scheme.shift(&ctx, &mut self.state)?;
        }
        self.t = ck.t;
        self.step = ck.step;
        self.dt = ck.dt;
        self.dt0 = ck.dt0;
        self.failed = None;
        Ok(())
    }
}

/// Volume `1/Σ_b W(|x_b|)` of a particle in an infinite square (cubic) lattice of
/// spacing `dx` in `D` dimensions: particles of mass `ρ V_lattice` on a lattice have
/// density exactly `ρ` (the lattice sum differs from `1/Δx^d` by ~1 % at `h = 1.3 Δx`).
///
/// # Errors
/// [`Error::InvalidInput`] unless `h > 0` and `dx > 0` are finite and `D` is 1, 2 or 3.
pub fn lattice_volume<const D: usize>(kernel: Kernel, h: f64, dx: f64) -> Result<f64> {
    if !(dx.is_finite() && dx > 0.0) {
        return Err(Error::InvalidInput(format!(
            "spacing must be finite and > 0, got {dx}"
        )));
    }
    let k = kernel.fixed(h, D)?;
    #[allow(clippy::cast_possible_truncation)]
    let reach = (k.radius() / dx).ceil() as i64 + 1;
    let mut idx = [-reach; D];
    let mut s = 0.0;
    loop {
        let mut r2 = 0.0;
        for c in idx {
            #[allow(clippy::cast_precision_loss)]
            let x = c as f64 * dx;
            r2 += x * x;
        }
        s += k.w(r2.sqrt());
        let mut i = 0;
        while i < D {
            idx[i] += 1;
            if idx[i] <= reach {
                break;
            }
            idx[i] = -reach;
            i += 1;
        }
        if i == D {
            break;
        }
    }
    Ok(1.0 / s)
}
