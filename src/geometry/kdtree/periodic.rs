//! Periodic axes (a torus of period `L` along some axes, scipy's `boxsize`).
//!
//! Points of a periodic axis lie in `[0, L)`; a query is first wrapped into `[0, L)`.
//! The distance along the axis between `x` and `y` is the minimum image
//! `w(t) = min(|t|, L − |t|)` of `t = x − y`, which for two coordinates in `[0, L)` has
//! `t ∈ (−L, L)`.
//!
//! Bounds over a box: for `x ∈ [a₀, a₁]` and `y ∈ [b₀, b₁]` (a query is the degenerate
//! box `a₀ = a₁ = q`) the differences fill the interval `I = [a₀ − b₁, a₁ − b₀] ⊂ (−L, L)`.
//! `w` is a tent on each of `(−L, 0]` and `[0, L)`, zero at 0 and largest (`L/2`) at
//! `±L/2`, so
//!
//! * `min_I w = 0` if `0 ∈ I`, else `min(w(I₀), w(I₁))` (then `I` lies on one side of 0,
//!   where the minimum of a tent over an interval is at an end);
//! * `max_I w = L/2` if `±L/2 ∈ I`, else `max(w(I₀), w(I₁))` (then `w` is monotone or
//!   V-shaped on `I`, whose maximum is at an end).
//!
//! An axis with `L = 0` is open: `w(t) = |t|` and the bounds are the usual interval gap
//! and the largest end distance.

/// `w(t)` of the module doc for period `l` (`l = 0`: open axis).
#[inline]
pub(crate) fn wrap_diff(t: f64, l: f64) -> f64 {
    let a = t.abs();
    if l > 0.0 && a > 0.5 * l {
        l - a
    } else {
        a
    }
}

/// `(min, max)` of `w` over `t ∈ [tlo, thi]` (`tlo <= thi`, finite) for period `l`.
#[inline]
pub(crate) fn interval_bounds(tlo: f64, thi: f64, l: f64) -> (f64, f64) {
    let min = if tlo <= 0.0 && thi >= 0.0 {
        0.0
    } else {
        wrap_diff(tlo, l).min(wrap_diff(thi, l))
    };
    let h = 0.5 * l;
    let max = if l > 0.0 && ((tlo <= h && h <= thi) || (tlo <= -h && -h <= thi)) {
        h
    } else {
        wrap_diff(tlo, l).max(wrap_diff(thi, l))
    };
    (min, max)
}

/// Wrap `x` into `[0, l)` (`l > 0`). Finite input gives a result in `[0, l)` even when
/// `x − l·floor(x/l)` rounds to `l`.
#[inline]
pub(crate) fn wrap_into(x: f64, l: f64) -> f64 {
    if (0.0..l).contains(&x) {
        return x;
    }
    let y = x - l * (x / l).floor();
    if (0.0..l).contains(&y) {
        y
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute force over a fine sampling of the two intervals.
    fn sampled(a: (f64, f64), b: (f64, f64), l: f64) -> (f64, f64) {
        let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
        let m = 200;
        for i in 0..=m {
            let x = a.0 + (a.1 - a.0) * i as f64 / m as f64;
            for j in 0..=m {
                let y = b.0 + (b.1 - b.0) * j as f64 / m as f64;
                let w = wrap_diff(x - y, l);
                lo = lo.min(w);
                hi = hi.max(w);
            }
        }
        (lo, hi)
    }

    #[test]
    fn interval_bounds_match_sampling() {
        // intervals chosen so that the sampled grid hits the extremes exactly
        let cases = [
            ((0.0, 0.25), (0.5, 0.75)),
            ((0.0, 0.125), (0.75, 1.0)),
            ((0.25, 0.5), (0.25, 0.5)),
            ((0.0, 1.0), (0.5, 0.5)),
            ((0.125, 0.125), (0.875, 0.875)),
            ((0.5, 0.625), (0.0, 0.0)),
        ];
        for l in [1.0, 0.0] {
            for (a, b) in cases {
                let got = interval_bounds(a.0 - b.1, a.1 - b.0, l);
                assert_eq!(got, sampled(a, b, l), "a {a:?} b {b:?} l {l}");
            }
        }
    }

    #[test]
    fn wrap_into_half_open() {
        assert_eq!(wrap_into(1.25, 1.0), 0.25);
        assert_eq!(wrap_into(-0.25, 1.0), 0.75);
        assert_eq!(wrap_into(3.0, 1.0), 0.0);
        // -1e-300 - floor(-1e-300) = 1 - 1e-300 rounds to 1.0, which is outside
        assert_eq!(wrap_into(-1e-300, 1.0), 0.0);
        assert_eq!(wrap_into(0.5, 1.0), 0.5);
    }
}
