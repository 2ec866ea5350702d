//! Time integration: kick–drift–kick (velocity Verlet, leapfrog in its synchronised
//! form), symplectic for the conservative part of the forces (Hairer, Lubich & Wanner,
//! *Geometric Numerical Integration*, §I.1.4):
//!
//! ```text
//! v_{n+½} = v_n + ½Δt a_n
//! x_{n+1} = x_n + Δt v_{n+½}
//! a_{n+1} = a(x_{n+1}, v_{n+½})        (viscous and wall terms use v_{n+½})
//! v_{n+1} = v_{n+½} + ½Δt a_{n+1}
//! ```
//!
//! Only fluid particles move. The step is recomputed before every step from the current
//! state (Monaghan 1992; Morris et al. 1997):
//! `Δt = min(C_a h/(c₀ + |v|max), C_ν h²/ν_eff, C_f √(h/|a|max))`,
//! `C_a = 0.25`, `C_ν = 0.125`, `C_f = 0.25`, with `ν_eff = ν + α h c₀/(2(d+2))`
//! (the shear viscosity of the artificial viscosity). A fixed `Δt` may be given instead
//! (energy-drift studies: a fixed step keeps the scheme symplectic).

use crate::{Error, Result};

/// The half kick `v += ½Δt a` of one fluid particle (walls stay at rest); `half` is
/// `½Δt`.
#[inline]
pub fn kick_one<const D: usize>(v: &mut [f64; D], acc: &[f64; D], half: f64) {
    for i in 0..D {
        v[i] += half * acc[i];
    }
}

/// The time-step rule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeStep {
    /// Acoustic (CFL) factor `C_a`.
    pub acoustic: f64,
    /// Viscous factor `C_ν`.
    pub viscous: f64,
    /// Force factor `C_f`.
    pub force: f64,
    /// A fixed step overriding the rule.
    pub fixed: Option<f64>,
}

impl Default for TimeStep {
    fn default() -> Self {
        Self {
            acoustic: 0.25,
            viscous: 0.125,
            force: 0.25,
            fixed: None,
        }
    }
}

impl TimeStep {
    /// Check the factors.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] for a non-positive or non-finite factor or fixed step.
    pub fn check(&self) -> Result<()> {
        let ok = |x: f64| x.is_finite() && x > 0.0;
        if !(ok(self.acoustic) && ok(self.viscous) && ok(self.force)) {
            return Err(Error::InvalidInput(format!(
                "time-step factors must be finite and > 0, got {self:?}"
            )));
        }
        if let Some(dt) = self.fixed {
            if !ok(dt) {
                return Err(Error::InvalidInput(format!(
                    "dt must be finite and > 0, got {dt}"
                )));
            }
        }
        Ok(())
    }

    /// The step for smoothing length `h`, sound speed `c0`, effective kinematic
    /// viscosity `nu_eff`, largest fluid speed `vmax` and acceleration `amax`.
    #[must_use]
    pub fn dt(&self, h: f64, c0: f64, nu_eff: f64, vmax: f64, amax: f64) -> f64 {
        if let Some(dt) = self.fixed {
            return dt;
        }
        let mut dt = self.acoustic * h / (c0 + vmax);
        if nu_eff > 0.0 {
            dt = dt.min(self.viscous * h * h / nu_eff);
        }
        if amax > 0.0 {
            dt = dt.min(self.force * (h / amax).sqrt());
        }
        dt
    }
}
