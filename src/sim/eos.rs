//! Equation of state of the weakly compressible fluid (docs/definitions.md §5): Tait /
//! Cole, `p = B[(ρ/ρ₀)^γ − 1] + p_b`, `B = ρ₀c₀²/γ`, with an optional background
//! pressure `p_b` (closed periodic flows) and an optional clamp `p ≥ 0` (free surfaces).
//!
//! # Internal energy
//!
//! For a barotropic fluid `de/dρ = p/ρ²` (first law at constant entropy, `dU = −p dV`
//! with `V = m/ρ`), so the specific internal energy vanishing at `ρ₀` is
//!
//! `e(ρ) = (B/ρ₀) [ (ρ/ρ₀)^{γ−1}/(γ−1) + ρ₀/ρ − γ/(γ−1) ] + p_b (1/ρ₀ − 1/ρ)`.
//!
//! With the clamp, `p = max(p, 0)`; the pressure vanishes below `ρ_c` (where the
//! unclamped `p` is zero) and `e(ρ) = e(max(ρ, ρ_c))`. The pressure force of the SPH
//! scheme is then exactly `−∂/∂r_a Σ_b m_b e(ρ_b)` (checked by finite differences in the
//! tests), which is what makes the scheme conserve energy (document eqs. 4.10–4.14).

use crate::{Error, Result};

/// Tait / Cole equation of state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tait {
    /// Reference density `ρ₀`.
    pub rho0: f64,
    /// Reference sound speed `c₀`.
    pub c0: f64,
    /// Exponent `γ` (7 for water).
    pub gamma: i32,
    /// Background pressure `p_b`.
    pub background: f64,
    /// Clamp negative pressures to zero.
    pub clamp: bool,
    b: f64,
    rho_c: f64,
}

impl Tait {
    /// The equation of state; `B = ρ₀c₀²/γ`.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] unless `ρ₀ > 0`, `c₀ > 0`, `γ ≥ 1` and `p_b` are finite.
    pub fn new(rho0: f64, c0: f64, gamma: i32, background: f64, clamp: bool) -> Result<Self> {
        if !(rho0.is_finite() && rho0 > 0.0 && c0.is_finite() && c0 > 0.0) {
            return Err(Error::InvalidInput(format!(
                "equation of state needs rho0 > 0 and c0 > 0, got rho0 = {rho0}, c0 = {c0}"
            )));
        }
        if gamma < 1 || !background.is_finite() {
            return Err(Error::InvalidInput(format!(
                "equation of state needs gamma >= 1 and a finite background pressure, got \
                 gamma = {gamma}, background = {background}"
            )));
        }
        let b = rho0 * c0 * c0 / f64::from(gamma);
        // unclamped p(ρ_c) = 0
        let arg = 1.0 - background / b;
        let rho_c = if arg > 0.0 {
            rho0 * arg.powf(1.0 / f64::from(gamma))
        } else {
            0.0
        };
        Ok(Self {
            rho0,
            c0,
            gamma,
            background,
            clamp,
            b,
            rho_c,
        })
    }

    /// `B = ρ₀c₀²/γ`.
    #[must_use]
    pub fn b(&self) -> f64 {
        self.b
    }

    #[inline]
    fn ratio_pow(&self, rho: f64) -> f64 {
        let r = rho / self.rho0;
        if self.gamma == 7 {
            let r2 = r * r;
            r2 * r2 * r2 * r
        } else {
            r.powi(self.gamma)
        }
    }

    /// Pressure at density `rho`.
    #[inline]
    #[must_use]
    pub fn pressure(&self, rho: f64) -> f64 {
        let p = self.b * (self.ratio_pow(rho) - 1.0) + self.background;
        if self.clamp {
            p.max(0.0)
        } else {
            p
        }
    }

    /// `p` with the clamp applied (if on).
    #[inline]
    #[must_use]
    pub fn clamped(&self, p: f64) -> f64 {
        if self.clamp {
            p.max(0.0)
        } else {
            p
        }
    }

    /// `dp/dρ` (zero where the clamp is active).
    #[must_use]
    pub fn dp_drho(&self, rho: f64) -> f64 {
        if self.clamp && rho < self.rho_c {
            return 0.0;
        }
        f64::from(self.gamma) * self.b * self.ratio_pow(rho) / rho
    }

    /// Density at pressure `p` (the inverse; used for wall particles). The density is
    /// floored at `ρ₀/2` (pressures below `p_b − B(1 − 2^{−γ})`), a guard that only a
    /// blowing-up run reaches.
    #[inline]
    #[must_use]
    pub fn density(&self, p: f64) -> f64 {
        let arg = (p - self.background) / self.b + 1.0;
        let floor = 0.5f64.powi(self.gamma);
        self.rho0 * arg.max(floor).powf(1.0 / f64::from(self.gamma))
    }

    /// Specific internal energy `e(ρ)` (zero at `ρ₀`; see the module docs).
    #[must_use]
    pub fn energy(&self, rho: f64) -> f64 {
        let rho = if self.clamp { rho.max(self.rho_c) } else { rho };
        let g = f64::from(self.gamma);
        let e_tait = if self.gamma == 1 {
            // p = B(ρ/ρ₀ − 1): e = (B/ρ₀) [ln(ρ/ρ₀) + ρ₀/ρ − 1]
            self.b / self.rho0 * ((rho / self.rho0).ln() + self.rho0 / rho - 1.0)
        } else {
            self.b / self.rho0
                * (self.ratio_pow(rho) * self.rho0 / rho / (g - 1.0) + self.rho0 / rho
                    - g / (g - 1.0))
        };
        e_tait + self.background * (1.0 / self.rho0 - 1.0 / rho)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn energy_derivative_is_p_over_rho_squared_and_density_inverts_pressure() {
        for (pb, clamp) in [(0.0, false), (0.0, true), (50.0, false), (30.0, true)] {
            let eos = Tait::new(1000.0, 20.0, 7, pb, clamp).unwrap();
            for rho in [950.0, 990.0, 999.9, 1000.0, 1003.0, 1030.0] {
                let d = 1e-3;
                if clamp && (eos.pressure(rho - d) == 0.0) != (eos.pressure(rho + d) == 0.0) {
                    continue; // the kink of the clamp
                }
                let fd = (eos.energy(rho + d) - eos.energy(rho - d)) / (2.0 * d);
                let want = eos.pressure(rho) / (rho * rho);
                assert!(
                    (fd - want).abs() <= 1e-6 * want.abs().max(1e-6),
                    "pb {pb} clamp {clamp} rho {rho}: {fd} vs {want}"
                );
                let p = eos.pressure(rho);
                if p > 0.0 || !clamp {
                    let back = eos.density(p);
                    assert!((back - rho).abs() < 1e-9 * rho, "{back} vs {rho}");
                }
            }
        }
        let eos = Tait::new(1.0, 10.0, 7, 0.0, false).unwrap();
        assert_eq!(eos.energy(1.0), 0.0);
        assert_eq!(eos.pressure(1.0), 0.0);
        assert!((eos.dp_drho(1.0) - 100.0).abs() < 1e-12, "c0² at rho0");
        assert!(Tait::new(0.0, 1.0, 7, 0.0, false).is_err());
        assert!(Tait::new(1.0, 1.0, 0, 0.0, false).is_err());
        let g1 = Tait::new(1.0, 2.0, 1, 0.0, false).unwrap();
        let fd = (g1.energy(1.1 + 1e-6) - g1.energy(1.1 - 1e-6)) / 2e-6;
        assert!((fd - g1.pressure(1.1) / 1.21).abs() < 1e-7);
    }
}
