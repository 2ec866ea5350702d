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
//! Only the points that can be on the boundary are sorted (the Akl–Toussaint heuristic,
//! Akl & Toussaint 1978): the points extreme along ±x, ±y and the two diagonals span a
//! convex polygon `Q` (their own exact hull) inside the hull; a point strictly left of
//! every edge of `Q` (exact `orient2d > 0`) is interior to `Q`, so interior to the hull,
//! and is dropped in one parallel pass. The test depends on the coordinates only, so
//! copies of a point are kept or dropped together and the result is the same as
//! without the filter. Uniform points in a square leave `O(√n)` survivors.
//!
//! Used to find the particles whose operator rows are one-sided (the default boundary
//! rows of the operators).

use crate::error::check_finite;
use crate::geometry::delaunay::predicates::{lex_cmp, orient2d};
use crate::Result;
use rayon::prelude::*;

/// Indices of the points on the boundary of the convex hull of `points`, collinear ones
/// included, counter-clockwise from the lexicographically smallest point. Fewer than
/// three distinct points, or all collinear: every distinct point, in lexicographic order.
///
/// # Errors
/// [`crate::Error::NonFinite`] for a bad coordinate.
pub fn convex_hull(points: &[[f64; 2]]) -> Result<Vec<usize>> {
    check_finite(points)?;
    Ok(monotone_chain(points, candidates(points)))
}

/// The hull of the points `order` (the others are known not to be on it), as
/// [`convex_hull`].
fn monotone_chain(points: &[[f64; 2]], mut order: Vec<usize>) -> Vec<usize> {
    order.sort_by(|&a, &b| lex_cmp(points[a], points[b]).then(a.cmp(&b)));
    order.dedup_by(|b, a| points[*a] == points[*b]);
    let n = order.len();
    if n < 3 {
        return order;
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
        return order;
    }
    let mut hull = lower;
    hull.pop();
    hull.extend_from_slice(&upper[..upper.len() - 1]);
    hull
}

/// Below this many points every point is a candidate (the filter would not pay off).
const FILTER_MIN: usize = 64;

/// Indices, ascending, of the points not strictly inside the polygon of the extreme
/// points along the eight directions ±x, ±y, ±(x + y), ±(x − y).
fn candidates(points: &[[f64; 2]]) -> Vec<usize> {
    let n = points.len();
    if n < FILTER_MIN {
        return (0..n).collect();
    }
    // a rounded key may pick a point that is not exactly extreme: harmless, since `Q` is
    // the exact hull of whatever points are picked, and any `Q` spanned by input points
    // lies inside the hull
    let keys: [fn([f64; 2]) -> f64; 4] = [|p| p[0], |p| p[1], |p| p[0] + p[1], |p| p[0] - p[1]];
    let mut picked: Vec<[f64; 2]> = Vec::with_capacity(8);
    for key in keys {
        let (lo, hi) = points
            .par_iter()
            .map(|&p| (p, p))
            .reduce_with(|a, b| {
                (
                    if key(b.0) < key(a.0) { b.0 } else { a.0 },
                    if key(b.1) > key(a.1) { b.1 } else { a.1 },
                )
            })
            .unwrap_or(([0.0; 2], [0.0; 2]));
        picked.extend([lo, hi]);
    }
    let q: Vec<[f64; 2]> = monotone_chain(&picked, (0..picked.len()).collect())
        .iter()
        .map(|&i| picked[i])
        .collect();
    if q.len() < 3 {
        return (0..n).collect();
    }
    let inside = |p: [f64; 2]| (0..q.len()).all(|k| orient2d(q[k], q[(k + 1) % q.len()], p) > 0.0);
    (0..n)
        .into_par_iter()
        .filter(|&i| !inside(points[i]))
        .collect()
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

    #[test]
    fn the_interior_filter_changes_nothing_and_drops_most_points() {
        let mut rng = SmallRng::seed_from_u64(0xacc1);
        let all = |p: &[[f64; 2]]| monotone_chain(p, (0..p.len()).collect());
        // above the filter's size: brute force on a few hundred points, including small
        // lattices (exact ties on the octagon's edges) with duplicates
        for _ in 0..4 {
            let pts: Vec<[f64; 2]> = (0..200).map(|_| [rng.random(), rng.random()]).collect();
            check(&pts);
            let lat: Vec<[f64; 2]> = (0..200)
                .map(|_| {
                    [
                        f64::from(rng.random_range(0..6u8)),
                        f64::from(rng.random_range(0..6u8)),
                    ]
                })
                .collect();
            check(&lat);
        }
        // large clouds: square, disk, a grid (collinear sides), a thin sliver, points
        // on a circle (all on the hull) and a line (all collinear)
        let square: Vec<[f64; 2]> = (0..100_000).map(|_| [rng.random(), rng.random()]).collect();
        let disk: Vec<[f64; 2]> = (0..50_000)
            .map(|_| {
                let (r, t): (f64, f64) = (rng.random(), rng.random());
                let (s, c) = (std::f64::consts::TAU * t).sin_cos();
                [r.sqrt() * c, r.sqrt() * s]
            })
            .collect();
        let grid: Vec<[f64; 2]> = (0..10_000)
            .map(|k| [f64::from(k % 100) * 0.1, f64::from(k / 100) * 0.1])
            .collect();
        let sliver: Vec<[f64; 2]> = (0..5000)
            .map(|_| {
                let x: f64 = rng.random();
                [x, 1e-9 * rng.random::<f64>() + 2.0 * x]
            })
            .collect();
        let circle: Vec<[f64; 2]> = (0..1000)
            .map(|k| {
                let (s, c) = (std::f64::consts::TAU * f64::from(k) / 1000.0).sin_cos();
                [c, s]
            })
            .collect();
        let line: Vec<[f64; 2]> = (0..1000).map(|k| [f64::from(k), 0.5]).collect();
        let mut dup = square[..20_000].to_vec();
        dup.extend_from_slice(&square[..20_000]);
        for pts in [&square, &disk, &grid, &sliver, &circle, &line, &dup] {
            assert_eq!(convex_hull(pts).unwrap(), all(pts));
        }
        assert_eq!(convex_hull(&grid).unwrap().len(), 396);
        // the filter does its work: a uniform square keeps well under 1 % of its points
        let kept = candidates(&square).len();
        assert!(kept < 1000, "{kept} of 100 000 points kept");
        assert_eq!(candidates(&circle).len(), 1000);
    }
}
