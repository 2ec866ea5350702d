//! The simulation state as a structure of arrays. Positions are not here: they live in
//! the [`ParticleSet`](crate::particles::ParticleSet) the simulation owns (with its
//! Verlet list). Fluid and wall particles share every array; `fluid[a]` tells them apart.

/// Per-particle arrays of a simulation (all of length `n`).
#[derive(Debug, Clone, PartialEq)]
pub struct State<const D: usize> {
    /// `true` for fluid particles, `false` for fixed wall particles.
    pub fluid: Vec<bool>,
    /// Masses (constant).
    pub m: Vec<f64>,
    /// Velocities (walls: their own velocity, zero for fixed walls).
    pub v: Vec<[f64; D]>,
    /// Accelerations at the current positions (walls: zero).
    pub acc: Vec<[f64; D]>,
    /// Densities `ρ_a = m_a / V_a` (walls: from the extrapolated wall pressure).
    pub rho: Vec<f64>,
    /// Pressures (walls: extrapolated, Adami et al. 2012).
    pub p: Vec<f64>,
    /// Volumes `V_a` (fluid: the scheme's; walls: `m_w / ρ_w`).
    pub vol: Vec<f64>,
    /// The velocity each particle shows the viscous terms: its own for fluid, the
    /// extrapolated no-slip velocity `2 v_w − v̂_w` for walls.
    pub v_visc: Vec<[f64; D]>,
    /// `dρ/dt` of the fluid (schemes that evolve the density; zero otherwise).
    pub drho: Vec<f64>,
    /// Transport (advection) velocity `ṽ` the particles move with, for schemes with a
    /// transport-velocity correction (equal to `v` otherwise; walls: zero).
    pub v_adv: Vec<[f64; D]>,
    /// The background-pressure acceleration `ã` that makes `ṽ = v + ½Δt ã` (zero
    /// without a transport-velocity correction).
    pub acc_shift: Vec<[f64; D]>,
}

impl<const D: usize> State<D> {
    /// A state with the given masses, velocities and kinds; derived arrays zeroed.
    #[must_use]
    pub fn new(fluid: Vec<bool>, m: Vec<f64>, v: Vec<[f64; D]>) -> Self {
        let n = m.len();
        Self {
            v_adv: v.clone(),
            acc_shift: vec![[0.0; D]; n],
            fluid,
            m,
            v,
            acc: vec![[0.0; D]; n],
            rho: vec![0.0; n],
            p: vec![0.0; n],
            vol: vec![0.0; n],
            v_visc: vec![[0.0; D]; n],
            drho: vec![0.0; n],
        }
    }

    /// Number of particles.
    #[must_use]
    pub fn len(&self) -> usize {
        self.m.len()
    }

    /// Whether there are no particles.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.m.is_empty()
    }

    /// Number of fluid particles.
    #[must_use]
    pub fn n_fluid(&self) -> usize {
        self.fluid.iter().filter(|&&f| f).count()
    }
}

/// Separations with the minimum-image convention, precomputed for the pair loops.
#[derive(Debug, Clone, Copy)]
pub struct Metric<const D: usize> {
    periodic: [bool; D],
    len: [f64; D],
    inv_len: [f64; D],
    any: bool,
}

impl<const D: usize> Metric<D> {
    /// The metric of `domain` (plain differences without one).
    #[must_use]
    pub fn new(domain: Option<&crate::particles::Domain<D>>) -> Self {
        let mut m = Self {
            periodic: [false; D],
            len: [1.0; D],
            inv_len: [1.0; D],
            any: false,
        };
        if let Some(d) = domain {
            for i in 0..D {
                if d.periodic[i] {
                    m.periodic[i] = true;
                    m.len[i] = d.size(i);
                    m.inv_len[i] = 1.0 / d.size(i);
                    m.any = true;
                }
            }
        }
        m
    }

    /// `x_a − x_b`, minimum image on periodic axes. Exactly antisymmetric:
    /// `sep(b, a) == −sep(a, b)` bit for bit (`round` is odd).
    #[inline]
    #[must_use]
    pub fn sep(&self, xa: &[f64; D], xb: &[f64; D]) -> [f64; D] {
        let mut dx = [0.0; D];
        for i in 0..D {
            dx[i] = xa[i] - xb[i];
        }
        if self.any {
            for i in 0..D {
                if self.periodic[i] {
                    dx[i] -= self.len[i] * (dx[i] * self.inv_len[i]).round();
                }
            }
        }
        dx
    }
}

/// `|x|²`.
#[inline]
#[must_use]
pub fn norm2<const D: usize>(x: &[f64; D]) -> f64 {
    let mut s = 0.0;
    for c in x {
        s += c * c;
    }
    s
}

/// `x · y`.
#[inline]
#[must_use]
pub fn dot<const D: usize>(x: &[f64; D], y: &[f64; D]) -> f64 {
    let mut s = 0.0;
    for i in 0..D {
        s += x[i] * y[i];
    }
    s
}

pub use crate::linalg::reduce::det_sum;
