//! Monitored quantities, computed in Rust from the state in a fixed summation order
//! (chunked sums added in order: the same bits on any number of threads).
//!
//! Over the fluid particles: kinetic energy `Σ ½ m |v|²`; potential energy
//! `−Σ m g·x` over the closed axes (a body force along a periodic axis drives the flow
//! and has no potential); internal energy `Σ m e(ρ)` with the `e` of
//! [`super::eos::Tait::energy`]; linear momentum `Σ m v`; largest speed. For the dam
//! break (docs/definitions.md §5): the surge front `front_x` = the largest `x` of the
//! fluid measured from the wall the column leans on, and the residual column height
//! `column_h` = the largest height above the floor of the fluid within `band` (`a/10`)
//! of that wall.

use rayon::prelude::*;

use super::eos::Tait;
use super::state::{det_sum, dot, norm2, State};

/// Where the dam-break front and column are measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrontProbe {
    /// `x` of the wall the column leans on (the front is measured along `+x`).
    pub wall_x: f64,
    /// `y` of the floor.
    pub floor_y: f64,
    /// Width of the band next to the wall where `column_h` is taken (`a/10`).
    pub band: f64,
}

/// One row of monitors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Monitors<const D: usize> {
    /// Time.
    pub t: f64,
    /// Steps taken.
    pub step: u64,
    /// The last step size (before the first step: the first step's).
    pub dt: f64,
    /// `Σ ½ m |v|²` over the fluid.
    pub kinetic: f64,
    /// `−Σ m g·x` over the fluid (closed axes).
    pub potential: f64,
    /// `Σ m e(ρ)` over the fluid.
    pub internal: f64,
    /// `Σ m v` over the fluid.
    pub momentum: [f64; D],
    /// Largest fluid speed.
    pub max_speed: f64,
    /// Surge front (dam break), if a probe is set.
    pub front_x: Option<f64>,
    /// Residual column height (dam break), if a probe is set.
    pub column_h: Option<f64>,
}

/// Compute the monitors of the fluid in `st` at `points`.
#[allow(clippy::too_many_arguments)]
#[must_use]
pub fn measure<const D: usize>(
    points: &[[f64; D]],
    periodic: [bool; D],
    st: &State<D>,
    eos: &Tait,
    body: [f64; D],
    probe: Option<&FrontProbe>,
    (t, step, dt): (f64, u64, f64),
) -> Monitors<D> {
    let mut gc = body;
    for i in 0..D {
        if periodic[i] {
            gc[i] = 0.0;
        }
    }
    // [kinetic, potential, internal, momentum...] (momentum padded to 3 components)
    let s = det_sum::<6>(st.len(), |a| {
        if !st.fluid[a] {
            return [0.0; 6];
        }
        let m = st.m[a];
        let mut out = [
            0.5 * m * norm2(&st.v[a]),
            -m * dot(&gc, &points[a]),
            m * eos.energy(st.rho[a]),
            0.0,
            0.0,
            0.0,
        ];
        for i in 0..D.min(3) {
            out[3 + i] = m * st.v[a][i];
        }
        out
    });
    let mut momentum = [0.0; D];
    let k = D.min(3);
    momentum[..k].copy_from_slice(&s[3..3 + k]);
    let max_speed = (0..st.len())
        .into_par_iter()
        .filter(|&a| st.fluid[a])
        .map(|a| norm2(&st.v[a]))
        .reduce(|| 0.0, f64::max)
        .sqrt();
    let (front_x, column_h) = match probe {
        Some(pr) if D >= 2 => {
            let front = (0..st.len())
                .into_par_iter()
                .filter(|&a| st.fluid[a])
                .map(|a| points[a][0] - pr.wall_x)
                .reduce(|| f64::NEG_INFINITY, f64::max);
            let col = (0..st.len())
                .into_par_iter()
                .filter(|&a| st.fluid[a] && points[a][0] - pr.wall_x <= pr.band)
                .map(|a| points[a][1] - pr.floor_y)
                .reduce(|| 0.0, f64::max);
            (Some(front), Some(col))
        }
        _ => (None, None),
    };
    Monitors {
        t,
        step,
        dt,
        kinetic: s[0],
        potential: s[1],
        internal: s[2],
        momentum,
        max_speed,
        front_x,
        column_h,
    }
}
