//! Exact power-of-two rescaling of coordinates ("frames"), so that every computation of
//! the geometry modules runs at unit scale, whatever the scale of the input.
//!
//! Multiplying every coordinate by `2^k` changes only exponents: as long as no result
//! leaves the normal floating-point range, every sum, difference, product and quotient is
//! the same rounded value times the matching power of two (IEEE 754 rounding commutes with
//! scaling by powers of two in the normal range). So the signs of the exact predicates,
//! the lexicographic order, ties and every rounded intermediate are the same in the frame
//! as for an input with an unbounded exponent range, and results are mapped back by the
//! inverse power (lengths by `2^-k`, areas by `2^-2k`), exactly. A translation would not
//! have this property (`x − c` rounds), so none is used.
//!
//! What the frame cannot fix is a *spread* of magnitudes within one input: a nonzero
//! coordinate far below the largest one. [`Frame::of`] rejects it with the index of the
//! offending point. The bounds come from the degree of the polynomials evaluated:
//!
//! * **exact predicates** ([`PREDICATE_SPREAD`]): in a frame where every coordinate has
//!   `|x| ≤ 1`, a nonzero coordinate `|x| ≥ 2^-s` is an integer multiple of `u = 2^(-s-52)`,
//!   so every coordinate is one, and so is every exact difference of coordinates (and every
//!   component of Shewchuk's expansions). A nonzero degree-4 term (the in-circle
//!   determinant) is then a multiple of `u^4`, and `u^4 ≥ 2^-1022 · 2^60` (normal, with the
//!   error-bound constants of the adaptive filters still normal) holds for `s ≤ 188`: no
//!   intermediate of `orient2d` or `incircle` underflows, so their signs are exact
//!   (Shewchuk 1997, §1: exact "provided that exponent overflow and underflow do not
//!   occur"). The largest degree-4 term is below `(2 · 2)^4`, far from overflow. We use
//!   `s = 180`;
//! * **distances** ([`DISTANCE_SPREAD`]): a squared distance is of degree 2, so
//!   `u^2 ≥ 2^-1022` gives `s ≤ 459`; the kd-tree uses `s = 450` (and a frame centred on
//!   the band rather than at its top, see [`Frame::centred`]).
//!
//! References: J. R. Shewchuk, "Adaptive precision floating-point arithmetic and fast
//! robust geometric predicates", Discrete Comput. Geom. 18 (1997); IEEE 754-2008 §4.3
//! (rounding), §7.5 (underflow).

use crate::error::{Error, Result};

/// Largest ratio `2^s` between the largest coordinate magnitude and a nonzero one that the
/// exact predicates resolve (see the module docs).
pub const PREDICATE_SPREAD: i32 = 180;

/// Largest ratio `2^s` for overflow- and underflow-free squared distances.
pub const DISTANCE_SPREAD: i32 = 450;

/// `x · 2^e`, exact whenever the result is a normal number (computed in steps of at most
/// `2^±1000` so that no intermediate leaves the range the result is in).
#[inline]
#[must_use]
pub fn ldexp(mut x: f64, mut e: i32) -> f64 {
    while e != 0 {
        let s = e.clamp(-1000, 1000);
        x *= pow2(s);
        e -= s;
    }
    x
}

/// `2^e` for `-1022 ≤ e ≤ 1023` (a normal number).
#[inline]
fn pow2(e: i32) -> f64 {
    debug_assert!((-1022..=1023).contains(&e));
    #[allow(clippy::cast_sign_loss)]
    f64::from_bits(((e + 1023) as u64) << 52)
}

/// The binary exponent `E` of a finite nonzero `x`: `|x| = m · 2^E`, `m ∈ [1/2, 1)`.
#[must_use]
pub fn exponent(x: f64) -> i32 {
    let x = x.abs();
    debug_assert!(x.is_finite() && x > 0.0);
    let bits = x.to_bits();
    #[allow(clippy::cast_possible_truncation, clippy::cast_possible_wrap)]
    let biased = ((bits >> 52) & 0x7ff) as i32;
    if biased == 0 {
        // subnormal: scale into the normal range first
        exponent(x * pow2(64)) - 64
    } else {
        biased - 1022
    }
}

/// A power-of-two scale: frame coordinates are input coordinates times `2^exp`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Frame {
    /// The exponent `k` of the scale `2^k`.
    pub exp: i32,
}

/// Largest magnitude and the index of the smallest nonzero magnitude over `coords`.
fn extremes(coords: impl Iterator<Item = f64>) -> (f64, Option<(usize, f64)>) {
    let mut big = 0.0f64;
    let mut small: Option<(usize, f64)> = None;
    for (i, c) in coords.enumerate() {
        let a = c.abs();
        big = big.max(a);
        if a > 0.0 && small.is_none_or(|(_, s)| a < s) {
            small = Some((i, a));
        }
    }
    (big, small)
}

impl Frame {
    /// The identity frame.
    pub const IDENTITY: Frame = Frame { exp: 0 };

    /// The frame that maps the largest magnitude of `points` and `extra` (e.g. box
    /// corners) into `[1/2, 1)`, checking that no nonzero coordinate lies more than
    /// `2^spread` below it. `what` names the points in the error ("points").
    ///
    /// # Errors
    /// [`Error::InvalidInput`] naming the first point (or `extra` value) whose nonzero
    /// coordinate is too small; the coordinates must be finite (checked before).
    pub fn of<const D: usize>(
        points: &[[f64; D]],
        extra: &[f64],
        spread: i32,
        what: &str,
    ) -> Result<Frame> {
        let (big, small) = extremes(
            points
                .iter()
                .flatten()
                .copied()
                .chain(extra.iter().copied()),
        );
        if big == 0.0 {
            return Ok(Frame::IDENTITY);
        }
        let frame = Frame {
            exp: -exponent(big),
        };
        if let Some((i, s)) = small {
            if exponent(s) + frame.exp <= -spread {
                return Err(spread_error(points, i, s, big, spread, what));
            }
        }
        Ok(frame)
    }

    /// The frame for the exact predicates (and the float geometry built on them, whose
    /// intermediates are of degree at most 4): the identity when the largest magnitude
    /// `2^E` already has `-8 ≤ E ≤ 250` (then, with the [`PREDICATE_SPREAD`] check, no
    /// intermediate over- or underflows, and nothing needs copying), else [`Frame::of`].
    ///
    /// # Errors
    /// As [`Frame::of`] with [`PREDICATE_SPREAD`].
    pub fn for_predicates(points: &[[f64; 2]], extra: &[f64], what: &str) -> Result<Frame> {
        let f = Frame::of(points, extra, PREDICATE_SPREAD, what)?;
        if (-250..=8).contains(&f.exp) {
            Ok(Frame::IDENTITY)
        } else {
            Ok(f)
        }
    }

    /// The frame that centres the magnitudes of `points` in `[2^-spread, 2^spread]`, or
    /// the identity if they already lie there (then nothing needs scaling at all).
    ///
    /// # Errors
    /// As [`Frame::of`], when the magnitudes span more than `2^(2 spread)`.
    pub fn centred<const D: usize>(points: &[[f64; D]], spread: i32, what: &str) -> Result<Frame> {
        let (big, small) = extremes(points.iter().flatten().copied());
        let Some((i, s)) = small else {
            return Ok(Frame::IDENTITY);
        };
        let (hi, lo) = (exponent(big), exponent(s));
        if hi <= spread && lo > -spread {
            return Ok(Frame::IDENTITY);
        }
        if hi - lo >= 2 * spread {
            return Err(spread_error(points, i, s, big, 2 * spread, what));
        }
        Ok(Frame {
            exp: -(hi + lo).div_euclid(2),
        })
    }

    /// Whether this is the identity.
    #[must_use]
    pub fn is_identity(self) -> bool {
        self.exp == 0
    }

    /// A coordinate (or length) into the frame.
    #[inline]
    #[must_use]
    pub fn to_frame(self, x: f64) -> f64 {
        ldexp(x, self.exp)
    }

    /// A point into the frame.
    #[inline]
    #[must_use]
    pub fn point<const D: usize>(self, p: [f64; D]) -> [f64; D] {
        p.map(|x| ldexp(x, self.exp))
    }

    /// Points into the frame (a copy; the identity frame copies unchanged).
    #[must_use]
    pub fn points<const D: usize>(self, p: &[[f64; D]]) -> Vec<[f64; D]> {
        if self.is_identity() {
            p.to_vec()
        } else {
            p.iter().map(|&q| self.point(q)).collect()
        }
    }

    /// A length (or coordinate) back from the frame.
    #[inline]
    #[must_use]
    pub fn length(self, x: f64) -> f64 {
        ldexp(x, -self.exp)
    }

    /// A vector of lengths back from the frame.
    #[inline]
    #[must_use]
    pub fn vector<const D: usize>(self, v: [f64; D]) -> [f64; D] {
        v.map(|x| ldexp(x, -self.exp))
    }

    /// An area back from the frame.
    #[inline]
    #[must_use]
    pub fn area(self, x: f64) -> f64 {
        ldexp(x, -2 * self.exp)
    }
}

/// The error of [`Frame::of`]: `index` counts the flattened coordinates of `points`
/// followed by `extra`.
fn spread_error<const D: usize>(
    points: &[[f64; D]],
    index: usize,
    small: f64,
    big: f64,
    spread: i32,
    what: &str,
) -> Error {
    let n = points.len() * D;
    let place = if index < n {
        format!("{what}[{}] = {:?}", index / D, points[index / D])
    } else {
        format!("box value {} = {small:e}", index - n)
    };
    Error::InvalidInput(format!(
        "{place}: the coordinate {small:e} is nonzero but more than 2^{spread} ≈ {:.1e} times \
         smaller than the largest coordinate magnitude {big:e}; double precision cannot \
         resolve both (set it to 0 or rescale/shift the input)",
        ldexp(1.0, spread)
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ldexp_and_exponent() {
        assert_eq!(ldexp(1.0, -1100), 0.0);
        assert_eq!(ldexp(3.0, -2), 0.75);
        assert_eq!(
            ldexp(1e-300, 1994),
            1e-300 * 2f64.powi(997) * 2f64.powi(997)
        );
        assert_eq!(ldexp(ldexp(0.1, 1000), -1000), 0.1);
        assert_eq!(ldexp(0.1, 1500), f64::INFINITY);
        assert_eq!(exponent(1.0), 1);
        assert_eq!(exponent(0.75), 0);
        assert_eq!(exponent(-0.5), 0);
        assert_eq!(exponent(5e-324), -1073);
        assert_eq!(exponent(f64::MAX), 1024);
        assert_eq!(exponent(f64::MIN_POSITIVE), -1021);
    }

    #[test]
    fn frame_normalises_and_rejects_spread() {
        let p = [[1e-300, 3e-301], [0.0, -2e-300]];
        let f = Frame::of(&p, &[], PREDICATE_SPREAD, "points").unwrap();
        let q = f.points(&p);
        let m = q.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!((0.5..1.0).contains(&m), "{m}");
        for (a, b) in p.iter().zip(&q) {
            assert_eq!(f.vector(*b), *a);
        }
        let e = Frame::of(&[[1.0, 1e-60]], &[], PREDICATE_SPREAD, "points").unwrap_err();
        assert!(e.to_string().contains("points[0]"), "{e}");
        assert!(Frame::of(&[[1.0, 1e-50]], &[], PREDICATE_SPREAD, "points").is_ok());
        let e = Frame::of(&[[1.0, 0.5]], &[5e-324], PREDICATE_SPREAD, "points").unwrap_err();
        assert!(e.to_string().contains("box value 0"), "{e}");
    }

    #[test]
    fn centred_frame_is_identity_in_band() {
        let f = Frame::centred(&[[1e-100, 1e100]], DISTANCE_SPREAD, "points").unwrap();
        assert!(f.is_identity());
        let f = Frame::centred(&[[1e300, 2e300]], DISTANCE_SPREAD, "points").unwrap();
        assert!(f.to_frame(2e300) < 4.0 && f.to_frame(1e300) > 0.25);
        assert!(Frame::centred(&[[1e300, 1e-300]], DISTANCE_SPREAD, "points").is_err());
    }
}
