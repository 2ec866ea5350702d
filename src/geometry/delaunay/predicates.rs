//! Exact geometric predicates and the symbolic perturbation that breaks
//! cocircular ties.
//!
//! `orient2d` and `incircle` are Shewchuk's adaptive exact predicates (crate
//! `robust`): a floating-point filter answers almost every call, and the exact
//! expansion arithmetic answers the rest, so the sign is always that of the
//! real-number determinant of the (exactly representable) input coordinates.
//!
//! ## Lifting and the perturbed in-circle test
//!
//! Lift every point `p_i = (x_i, y_i)` to the paraboloid `z_i = x_i² + y_i²`. For
//! four points `a, b, c, d` (rows 0..3) let
//!
//! ```text
//!        | a_x  a_y  z_a  1 |
//!   D4 = | b_x  b_y  z_b  1 |  =  incircle(a, b, c, d)
//!        | c_x  c_y  z_c  1 |
//!        | d_x  d_y  z_d  1 |
//! ```
//!
//! (subtract row `d` from the others and expand along the last column; the
//! shift `|p|² - |d|² = |p - d|² + 2 d·(p - d)` is a column operation). With
//! `a, b, c` counter-clockwise, `D4 > 0` iff `d` lies strictly inside their
//! circumcircle.
//!
//! Cocircular quadruples (`D4 = 0`, every square of a regular grid) are decided
//! by the perturbed lifting `z_i + ε_i` with `ε_i = ε^{r_i}`, `0 < ε ≪ 1`, where
//! `r_i` is the rank of `p_i` in *decreasing* lexicographic `(x, y)` order: the
//! lexicographically largest point moves most. Expanding `D4(ε)` along the lift
//! column, the cofactor of row `i` is `(-1)^{i+2}` times the orientation of the
//! other three rows:
//!
//! ```text
//!   D4(ε) = D4 + ε_a·O(b,c,d) − ε_b·O(a,c,d) + ε_c·O(a,b,d) − ε_d·O(a,b,c),
//! ```
//!
//! `O(p,q,r) = orient2d(p,q,r)`. When `D4 = 0`, the sign of `D4(ε)` is the sign
//! of the first non-zero coefficient, taken from the lexicographically largest of
//! the four points down. The coefficient of `d` is `−O(a,b,c) < 0`, so the loop
//! always stops (at `d` at the latest), and no four perturbed lifted points are
//! coplanar: the perturbed Delaunay triangulation is unique. This is the rule of
//! CGAL's perturbed `side_of_oriented_circle` (Devillers & Teillaud, *Perturbations
//! for Delaunay and weighted Delaunay 3D triangulations*, 2011), derived here
//! independently.
//!
//! Because the ranks depend only on the relative lexicographic order of the
//! points, the rule is invariant under translation (and under positive scaling):
//! every square of a regular grid is cut along the *same* diagonal. For an
//! axis-aligned unit square the largest point is `(1, 1)`; lifting it most makes
//! the lower hull use the diagonal `(1, 0)–(0, 1)`.
//!
//! The perturbed triangulation is a regular triangulation with infinitesimal
//! weights, a refinement of the Delaunay subdivision: every triangle is a
//! Delaunay triangle of the unperturbed points (its circumcircle has no point
//! strictly inside).

use core::cmp::Ordering;
use robust::Coord;

/// `orient2d(a, b, c)`: positive if `a, b, c` turn counter-clockwise, negative if
/// clockwise, zero if collinear (exact sign).
#[inline]
pub fn orient2d(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    robust::orient2d(
        Coord { x: a[0], y: a[1] },
        Coord { x: b[0], y: b[1] },
        Coord { x: c[0], y: c[1] },
    )
}

/// `incircle(a, b, c, d)`: positive if `d` is strictly inside the circle through
/// the counter-clockwise `a, b, c`, negative outside, zero if cocircular (exact sign).
#[inline]
pub fn incircle(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> f64 {
    robust::incircle(
        Coord { x: a[0], y: a[1] },
        Coord { x: b[0], y: b[1] },
        Coord { x: c[0], y: c[1] },
        Coord { x: d[0], y: d[1] },
    )
}

/// Relative cancellation below which [`orient2d_value`] leaves the float formula for the
/// exact expansion: the float determinant is then within `3.3 · 2^-53 · 2^12 ≈ 1.5e-12`
/// of the exact one, relatively.
const ACCURATE_FILTER: f64 = 1.0 / 4096.0;

/// The value of `orient2d(a, b, c) = (b − a) × (c − a)` (twice the signed area), with the
/// correct sign and a relative error below `1.5e-12`: the float formula when it cancels
/// less than 12 bits, else the exact expansion rounded (about 1 ulp). Exact for inputs
/// whose expansions do not underflow (see [`crate::geometry::frame`]).
#[inline]
#[must_use]
pub fn orient2d_value(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    let l = (b[0] - a[0]) * (c[1] - a[1]);
    let r = (b[1] - a[1]) * (c[0] - a[0]);
    let det = l - r;
    if det.abs() >= ACCURATE_FILTER * (l.abs() + r.abs()) {
        det
    } else {
        orient2d_exact_value(a, b, c)
    }
}

/// `(s, e)` with `s = fl(x + y)` and `s + e = x + y` exactly (Knuth's two-sum).
#[inline]
fn two_sum(x: f64, y: f64) -> (f64, f64) {
    let s = x + y;
    let bv = s - x;
    let av = s - bv;
    (s, (x - av) + (y - bv))
}

/// `(p, e)` with `p = fl(x y)` and `p + e = x y` exactly (fused multiply-add).
#[inline]
fn two_product(x: f64, y: f64) -> (f64, f64) {
    let p = x * y;
    (p, x.mul_add(y, -p))
}

/// [`orient2d_value`] by exact expansion arithmetic (Shewchuk 1997, §2): every
/// coordinate difference is split into head and tail exactly, the 16 partial products are
/// exact pairs, they are summed into a nonoverlapping expansion, and the expansion is
/// rounded by summing it from its smallest component up.
#[cold]
#[must_use]
pub fn orient2d_exact_value(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    let diff = |x: f64, y: f64| {
        let (s, e) = two_sum(x, -y);
        [s, e]
    };
    let (bx, by, cx, cy) = (
        diff(b[0], a[0]),
        diff(b[1], a[1]),
        diff(c[0], a[0]),
        diff(c[1], a[1]),
    );
    // expansion components, increasing magnitude, nonoverlapping
    let mut h = [0.0f64; 40];
    let mut len = 0usize;
    let grow = |x: f64, h: &mut [f64; 40], len: &mut usize| {
        let mut q = x;
        let mut k = 0;
        for i in 0..*len {
            let (s, e) = two_sum(q, h[i]);
            q = s;
            if e != 0.0 {
                h[k] = e;
                k += 1;
            }
        }
        if q != 0.0 {
            h[k] = q;
            k += 1;
        }
        *len = k;
    };
    for (u, v, sign) in [(bx, cy, 1.0), (by, cx, -1.0)] {
        for &p in &u {
            for &q in &v {
                let (hi, lo) = two_product(p, q);
                grow(sign * lo, &mut h, &mut len);
                grow(sign * hi, &mut h, &mut len);
            }
        }
    }
    h[..len].iter().fold(0.0, |s, &x| s + x)
}

/// Lexicographic `(x, y)` order of two points (coordinates are finite).
#[inline]
pub fn lex_cmp(p: [f64; 2], q: [f64; 2]) -> Ordering {
    match p[0].partial_cmp(&q[0]) {
        Some(Ordering::Equal) | None => p[1].partial_cmp(&q[1]).unwrap_or(Ordering::Equal),
        Some(o) => o,
    }
}

/// The perturbed in-circle test: `true` iff `d` lies inside the circle through the
/// counter-clockwise (non-collinear) `a, b, c` under the lexicographic symbolic
/// perturbation of the module docs. The four points must be pairwise distinct.
/// Never returns "cocircular".
#[inline]
pub fn in_circle_perturbed(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> bool {
    let s = incircle(a, b, c, d);
    if s > 0.0 {
        true
    } else if s < 0.0 {
        false
    } else {
        perturbed_sign(a, b, c, d) > 0
    }
}

/// Sign (+1 / -1) of `D4(ε)` when `D4 = 0`, for counter-clockwise `a, b, c`.
#[cold]
pub fn perturbed_sign(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> i32 {
    // Rows 0..3 = a, b, c, d, examined from the lexicographically largest down.
    let pts = [a, b, c, d];
    let mut rows = [0usize, 1, 2, 3];
    rows.sort_unstable_by(|&i, &j| lex_cmp(pts[j], pts[i]));
    for &r in &rows {
        let coeff = match r {
            0 => orient2d(b, c, d),
            1 => -orient2d(a, c, d),
            2 => orient2d(a, b, d),
            _ => -orient2d(a, b, c),
        };
        if coeff > 0.0 {
            return 1;
        }
        if coeff < 0.0 {
            return -1;
        }
    }
    // Only reachable if a, b, c are collinear, which callers exclude.
    -1
}

/// For `p` collinear with the distinct `a` and `b`: is `p` strictly between them?
/// Decided by coordinate comparisons only (exact).
#[inline]
pub fn strictly_between(a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> bool {
    let k = usize::from(a[0] == b[0]);
    let (lo, hi) = if a[k] < b[k] {
        (a[k], b[k])
    } else {
        (b[k], a[k])
    };
    lo < p[k] && p[k] < hi
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Parity (+1 / -1) of a permutation of 0..4.
    fn parity(p: [usize; 4]) -> i32 {
        let mut s = 1;
        for i in 0..4 {
            for j in i + 1..4 {
                if p[i] > p[j] {
                    s = -s;
                }
            }
        }
        s
    }

    /// The perturbed sign is an alternating function of the four points: an odd
    /// permutation flips it (this is what makes the local Delaunay test agree from
    /// both sides of an edge). Checked on all 24 orderings of every cocircular,
    /// not-all-collinear quadruple of a translated 3 x 3 grid.
    #[test]
    fn perturbation_is_alternating() {
        let grid: Vec<[f64; 2]> = (0..9)
            .map(|i| [f64::from(i % 3) * 0.5 + 3.0, f64::from(i / 3) * 0.5 - 7.0])
            .collect();
        let mut checked = 0;
        for i in 0..9 {
            for j in i + 1..9 {
                for k in j + 1..9 {
                    for l in k + 1..9 {
                        let q = [grid[i], grid[j], grid[k], grid[l]];
                        let (a, b, c, d) = (q[0], q[1], q[2], q[3]);
                        let collinear = [
                            orient2d(b, c, d),
                            orient2d(a, c, d),
                            orient2d(a, b, d),
                            orient2d(a, b, c),
                        ]
                        .iter()
                        .all(|&o| o == 0.0);
                        if collinear || incircle(a, b, c, d) != 0.0 {
                            continue;
                        }
                        let s = perturbed_sign(a, b, c, d);
                        for p0 in 0..4 {
                            for p1 in 0..4 {
                                for p2 in 0..4 {
                                    for p3 in 0..4 {
                                        let p = [p0, p1, p2, p3];
                                        let mut seen = [false; 4];
                                        p.iter().for_each(|&x| seen[x] = true);
                                        if !seen.iter().all(|&x| x) {
                                            continue;
                                        }
                                        assert_eq!(
                                            perturbed_sign(q[p0], q[p1], q[p2], q[p3]),
                                            parity(p) * s,
                                            "quadruple {q:?}, permutation {p:?}"
                                        );
                                    }
                                }
                            }
                        }
                        checked += 1;
                    }
                }
            }
        }
        // at least: 4 small squares, the big square, 4 rectangles 1x2 / 2x1 and
        // the tilted square (1,0),(2,1),(1,2),(0,1)
        assert!(checked >= 10, "{checked}");
    }

    /// Brute force: for a unit square with a tiny numeric ε, the sign of the
    /// lifted determinant with z_i + ε^(r_i) equals the symbolic sign.
    #[test]
    fn perturbation_matches_numeric_lifting() {
        // Square corners, each ordering with a CCW first triple.
        let sq = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        // descending lexicographic rank: (1,1)=0, (1,0)=1, (0,1)=2, (0,0)=3
        let rank = |p: [f64; 2]| -> i32 {
            let mut r = 0;
            for q in sq {
                if lex_cmp(q, p) == Ordering::Greater {
                    r += 1;
                }
            }
            r
        };
        let eps: f64 = 1e-3;
        let det4 = |p: [[f64; 2]; 4]| -> f64 {
            let m: Vec<[f64; 4]> = p
                .iter()
                .map(|q| {
                    [
                        q[0],
                        q[1],
                        q[0] * q[0] + q[1] * q[1] + eps.powi(rank(*q)),
                        1.0,
                    ]
                })
                .collect();
            // Laplace expansion of the 4x4 determinant.
            let det3 = |r: [usize; 3], c: [usize; 3]| -> f64 {
                let g = |i: usize, j: usize| m[r[i]][c[j]];
                g(0, 0) * (g(1, 1) * g(2, 2) - g(1, 2) * g(2, 1))
                    - g(0, 1) * (g(1, 0) * g(2, 2) - g(1, 2) * g(2, 0))
                    + g(0, 2) * (g(1, 0) * g(2, 1) - g(1, 1) * g(2, 0))
            };
            let mut s = 0.0;
            for col in 0..4 {
                let cols: Vec<usize> = (0..4).filter(|&c| c != col).collect();
                let sign = if col % 2 == 0 { 1.0 } else { -1.0 };
                s += sign * m[0][col] * det3([1, 2, 3], [cols[0], cols[1], cols[2]]);
            }
            s
        };
        let mut n = 0;
        for i in 0..4 {
            for j in 0..4 {
                for k in 0..4 {
                    for l in 0..4 {
                        let idx = [i, j, k, l];
                        let mut seen = [false; 4];
                        idx.iter().for_each(|&x| seen[x] = true);
                        if !seen.iter().all(|&s| s) {
                            continue;
                        }
                        let p = [sq[i], sq[j], sq[k], sq[l]];
                        if orient2d(p[0], p[1], p[2]) <= 0.0 {
                            continue;
                        }
                        let numeric = det4(p);
                        assert!(numeric.abs() > 1e-12);
                        assert_eq!(
                            perturbed_sign(p[0], p[1], p[2], p[3]),
                            if numeric > 0.0 { 1 } else { -1 },
                            "order {idx:?}"
                        );
                        n += 1;
                    }
                }
            }
        }
        assert_eq!(n, 12);
    }

    /// The unit square is cut along (1,0)-(0,1): each triangle of that diagonal has
    /// the fourth corner outside its perturbed circle, each triangle of the other
    /// diagonal has it inside.
    #[test]
    fn unit_square_diagonal() {
        let (p00, p10, p11, p01) = ([0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]);
        assert!(!in_circle_perturbed(p00, p10, p01, p11));
        assert!(!in_circle_perturbed(p10, p11, p01, p00));
        // the other diagonal is not Delaunay
        assert!(in_circle_perturbed(p00, p10, p11, p01));
        assert!(in_circle_perturbed(p00, p11, p01, p10));
    }

    /// The accurate orientation value keeps the exact sign and ~1 ulp of relative
    /// accuracy where the float formula cancels completely (points 1 ulp off a line).
    #[test]
    fn orient2d_value_is_accurate_under_cancellation() {
        let (a, b) = ([0.1, 0.1], [0.7, 0.7]);
        let c = [0.4, f64::from_bits(0.4f64.to_bits() + 1)];
        let v = orient2d_value(a, b, c);
        assert!(v > 0.0 && orient2d(a, b, c) > 0.0);
        // exact: (0.6 (c_y - c_x) + ...) evaluated in rationals below
        let exact = {
            use core::ops::Sub;
            // (b - a) x (c - a) with every input exactly representable: compute with
            // integers in units of 2^-60 (all inputs are multiples of 2^-56 here)
            let q = |x: f64| -> i128 {
                let s = x * 2f64.powi(60);
                assert_eq!(s.fract(), 0.0);
                s as i128
            };
            let (ax, ay, bx, by, cx, cy) = (q(a[0]), q(a[1]), q(b[0]), q(b[1]), q(c[0]), q(c[1]));
            let d = (bx.sub(ax)) * (cy.sub(ay)) - (by.sub(ay)) * (cx.sub(ax));
            d as f64 / 2f64.powi(120)
        };
        assert!(((v - exact) / exact).abs() < 1e-15, "{v} vs {exact}");
        // the plain float formula is wrong here (cancels to 0 or the wrong magnitude)
        let float = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        assert!(((float - exact) / exact).abs() > 1e-3, "{float} vs {exact}");
        assert_eq!(orient2d_value(a, b, [0.4, 0.4]), 0.0);
        assert_eq!(orient2d_value([0.0, 0.0], [1.0, 0.0], [0.0, 1.0]), 1.0);
    }

    #[test]
    fn between_is_exact() {
        assert!(strictly_between([0.0, 0.0], [2.0, 0.0], [1.0, 0.0]));
        assert!(!strictly_between([0.0, 0.0], [2.0, 0.0], [2.0, 0.0]));
        assert!(!strictly_between([0.0, 0.0], [2.0, 0.0], [3.0, 0.0]));
        assert!(strictly_between([5.0, 3.0], [5.0, -1.0], [5.0, 0.0]));
        assert!(!strictly_between([5.0, 3.0], [5.0, -1.0], [5.0, -2.0]));
    }
}
