//! The convex hull of a 2D point set: every point on its boundary, collinear ones
//! included, counter-clockwise.
//!
//! Andrew's monotone chain (Andrew 1979): sort the points lexicographically, build the
//! lower and the upper chain, popping the last point while it makes a right turn —
//! with the exact orientation predicate ([`crate::geometry::delaunay::predicates::orient2d`]),
//! and keeping collinear points (a point is popped only for a strict right turn, so
//! points on a hull edge stay; for that the chains are built from points sorted with
//! collinear runs in order along the chain, which the lexicographic sort gives). `O(n
//! log n)`; exact for any finite input. Duplicates appear once (the smallest index).
//!
//! Used to find the particles whose operator rows are one-sided (the default boundary
//! rows of the operators).

use crate::error::check_finite;
use crate::geometry::delaunay::predicates::{lex_cmp, orient2d};
use crate::Result;

/// Indices of the points on the boundary of the convex hull of `points`, collinear ones
/// included, counter-clockwise from the lexicographically smallest point. Fewer than
/// three distinct points, or all collinear: every distinct point, in lexicographic order.
///
/// # Errors
/// [`crate::Error::NonFinite`] for a bad coordinate.
pub fn convex_hull(points: &[[f64; 2]]) -> Result<Vec<usize>> {
    check_finite(points)?;
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_by(|&a, &b| lex_cmp(points[a], points[b]).then(a.cmp(&b)));
    order.dedup_by(|b, a| points[*a] == points[*b]);
    let n = order.len();
    if n < 3 {
        return Ok(order);
    }
    // strict right turn at b on the way a -> b -> c
    let right = |a: usize, b: usize, c: usize| orient2d(points[a], points[b], points[c]) < 0.0;
    let chain = |iter: &mut dyn Iterator<Item = usize>| {
        let mut out: Vec<usize> = Vec::with_capacity(n);
        for p in iter {
            while out.len() >= 2 && right(out[out.len() - 2], out[out.len() - 1], p) {
                out.pop();
            }
            out.push(p);
        }
        out
    };
    let lower = chain(&mut order.iter().copied());
    let upper = chain(&mut order.iter().rev().copied());
    if lower.len() == n && upper.len() == n {
        // every point on both chains: all collinear
        return Ok(order);
    }
    let mut hull = lower;
    hull.pop();
    hull.extend_from_slice(&upper[..upper.len() - 1]);
    Ok(hull)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{rngs::SmallRng, Rng, SeedableRng};

    /// Brute force: `p` is on the hull boundary iff some line through `p` has every point
    /// on one side — tested as: `p` lies on an edge `(a, b)` of the hull such that all
    /// points are left of or on `a -> b`.
    fn brute(points: &[[f64; 2]]) -> Vec<usize> {
        let n = points.len();
        let mut on = vec![false; n];
        for a in 0..n {
            for b in 0..n {
                if points[a] == points[b] {
                    continue;
                }
                if (0..n).all(|c| orient2d(points[a], points[b], points[c]) >= 0.0) {
                    for c in 0..n {
                        if orient2d(points[a], points[b], points[c]) == 0.0 {
                            on[c] = true;
                        }
                    }
                }
            }
        }
        (0..n).filter(|&i| on[i]).collect()
    }

    fn check(points: &[[f64; 2]]) {
        let h = convex_hull(points).unwrap();
        let mut got: Vec<[u64; 2]> = h.iter().map(|&i| points[i].map(f64::to_bits)).collect();
        let mut want: Vec<[u64; 2]> = brute(points)
            .iter()
            .map(|&i| points[i].map(f64::to_bits))
            .collect();
        got.sort_unstable();
        want.sort_unstable();
        want.dedup();
        assert_eq!(got, want);
        // counter-clockwise: no right turn along the closed chain
        for k in 0..h.len() {
            let (a, b, c) = (h[k], h[(k + 1) % h.len()], h[(k + 2) % h.len()]);
            assert!(orient2d(points[a], points[b], points[c]) >= 0.0);
        }
    }

    #[test]
    fn random_grid_collinear_and_duplicate_input_equal_brute_force() {
        let mut rng = SmallRng::seed_from_u64(0x5eed);
        for _ in 0..20 {
            let pts: Vec<[f64; 2]> = (0..60).map(|_| [rng.random(), rng.random()]).collect();
            check(&pts);
        }
        // a grid: many collinear hull points
        let grid: Vec<[f64; 2]> = (0..49)
            .map(|k| [f64::from(k % 7) / 6.0, f64::from(k / 7) / 6.0])
            .collect();
        check(&grid);
        assert_eq!(convex_hull(&grid).unwrap().len(), 24);
        // small integer lattices (exact ties) with duplicates
        for _ in 0..50 {
            let pts: Vec<[f64; 2]> = (0..30)
                .map(|_| {
                    [
                        f64::from(rng.random_range(0..5u8)),
                        f64::from(rng.random_range(0..5u8)),
                    ]
                })
                .collect();
            check(&pts);
        }
        let line: Vec<[f64; 2]> = (0..10)
            .map(|i| [f64::from(i), 2.0 * f64::from(i)])
            .collect();
        assert_eq!(convex_hull(&line).unwrap(), (0..10).collect::<Vec<_>>());
        assert_eq!(convex_hull(&[[1.0, 1.0], [1.0, 1.0]]).unwrap(), vec![0]);
        assert!(convex_hull(&[[f64::NAN, 0.0]]).is_err());
    }
}
