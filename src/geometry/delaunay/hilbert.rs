//! Insertion order along a Hilbert curve.
//!
//! The bounding box of the points is mapped to a `2^16 × 2^16` grid (one common
//! scale for both axes), each point gets the index `d` of its cell along the
//! Hilbert curve of order 16 (Hilbert 1891; the iterative `xy → d` map of
//! Butz / Lam & Shapiro), and the points are sorted by `d`. Consecutive points are
//! then close in the plane, so the walk from the last created triangle is short and
//! the triangles touched by one insertion are hot in the cache.
//!
//! The order is only a heuristic for speed: correctness never depends on it. Ties
//! (points in the same cell) are ordered by `(x, y, index)`, which makes exact
//! duplicates adjacent in the result.

use super::predicates::lex_cmp;
use rayon::prelude::*;

/// Side of the quantisation grid, `2^ORDER`.
const ORDER: u32 = 16;

/// Index of the cell `(x, y)` (each `< 2^16`) along the Hilbert curve of order 16.
#[inline]
pub fn hilbert_index(mut x: u32, mut y: u32) -> u32 {
    let mask: u32 = (1 << ORDER) - 1;
    let mut d: u32 = 0;
    let mut s: u32 = 1 << (ORDER - 1);
    while s > 0 {
        let rx = u32::from(x & s != 0);
        let ry = u32::from(y & s != 0);
        d += s * s * ((3 * rx) ^ ry);
        // Rotate the quadrant, branch-free (the branches would be random):
        // if ry == 0 { if rx == 1 { x, y = mask - x, mask - y }; swap(x, y) }
        let flip = (rx & !ry & 1).wrapping_neg() & mask;
        x ^= flip;
        y ^= flip;
        let swap = ((ry ^ 1) & 1).wrapping_neg() & (x ^ y);
        x ^= swap;
        y ^= swap;
        s >>= 1;
    }
    d
}

/// Stable sort of `(cell << 32) | index` keys by their cell (the upper 32 bits):
/// LSD radix sort with 11-bit digits (3 passes) for large inputs. Stability keeps
/// equal cells in index order, which is exactly the order of the full keys.
fn sort_by_cell(keys: &mut Vec<u64>) {
    const BITS: u32 = 11;
    const BUCKETS: usize = 1 << BITS;
    if keys.len() < 4 * BUCKETS {
        keys.sort_unstable();
        return;
    }
    let mut tmp = vec![0u64; keys.len()];
    for shift in [32, 32 + BITS, 32 + 2 * BITS] {
        let digit = |k: u64| ((k >> shift) as usize) & (BUCKETS - 1);
        let mut start = [0usize; BUCKETS];
        for &k in keys.iter() {
            start[digit(k)] += 1;
        }
        let mut sum = 0;
        for c in &mut start {
            let count = *c;
            *c = sum;
            sum += count;
        }
        for &k in keys.iter() {
            let d = digit(k);
            tmp[start[d]] = k;
            start[d] += 1;
        }
        core::mem::swap(keys, &mut tmp);
    }
}

/// Runs of at most this many points sharing a cell are sorted by coordinates.
const SMALL_RUN: usize = 32;
/// Recursion depth of the cell refinement: 4 × 16 bits cover the 53-bit mantissa.
const MAX_DEPTH: u32 = 4;

/// Bounding-box origin and the scale mapping it onto the `2^16` grid (0 if the box
/// is a point or its side overflows).
fn grid_of(points: &[[f64; 2]], idx: impl Iterator<Item = usize>) -> ([f64; 2], f64) {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for i in idx {
        let p = points[i];
        lo = [lo[0].min(p[0]), lo[1].min(p[1])];
        hi = [hi[0].max(p[0]), hi[1].max(p[1])];
    }
    let side = (hi[0] - lo[0]).max(hi[1] - lo[1]);
    let cells = f64::from((1u32 << ORDER) - 1);
    let scale = if side > 0.0 && (cells / side).is_finite() {
        cells / side
    } else {
        0.0
    };
    (lo, scale)
}

/// `(cell << 32) | index` for point `i` on the grid `(lo, scale)`.
#[inline]
fn key(points: &[[f64; 2]], i: usize, lo: [f64; 2], scale: f64) -> u64 {
    let cells = f64::from((1u32 << ORDER) - 1);
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    // (v - origin) can overflow to +inf for huge ranges; clamp keeps it in the grid.
    let q = |v: f64, origin: f64| ((v - origin) * scale).clamp(0.0, cells) as u32;
    let p = points[i];
    (u64::from(hilbert_index(q(p[0], lo[0]), q(p[1], lo[1]))) << 32) | i as u64
}

/// Order a run of points that share a cell: along the Hilbert curve of the run's
/// own bounding box (recursively), small or unresolvable runs by `(x, y, index)`.
fn refine(points: &[[f64; 2]], run: &mut [u32], depth: u32) {
    if run.len() > SMALL_RUN && depth < MAX_DEPTH {
        let (lo, scale) = grid_of(points, run.iter().map(|&i| i as usize));
        if scale > 0.0 {
            let mut keys: Vec<u64> = run
                .iter()
                .map(|&i| key(points, i as usize, lo, scale))
                .collect();
            keys.sort_unstable();
            for (r, k) in run.iter_mut().zip(&keys) {
                #[allow(clippy::cast_possible_truncation)]
                {
                    *r = *k as u32;
                }
            }
            for_each_run(&keys, |a, b| refine(points, &mut run[a..b], depth + 1));
            return;
        }
    }
    run.sort_unstable_by(|&i, &j| lex_cmp(points[i as usize], points[j as usize]).then(i.cmp(&j)));
}

/// Call `f(start, end)` for every run of at least two keys with the same cell.
fn for_each_run(keys: &[u64], mut f: impl FnMut(usize, usize)) {
    let mut start = 0;
    while start < keys.len() {
        let cell = keys[start] >> 32;
        let mut end = start + 1;
        while end < keys.len() && keys[end] >> 32 == cell {
            end += 1;
        }
        if end - start > 1 {
            f(start, end);
        }
        start = end;
    }
}

/// Indices of `points` sorted along the Hilbert curve of their bounding box. Points
/// sharing a grid cell are ordered along the curve of their own bounding box
/// (recursively, so dense clusters stay coherent), and finally by `(x, y, index)`,
/// so equal points are adjacent and sorted by index. Requires finite coordinates
/// and fewer than `2^32` points.
pub fn hilbert_order(points: &[[f64; 2]]) -> Vec<u32> {
    let n = points.len();
    if n == 0 {
        return Vec::new();
    }
    let (lo, scale) = grid_of(points, 0..n);
    let mut keys: Vec<u64> = (0..n)
        .into_par_iter()
        .map(|i| key(points, i, lo, scale))
        .collect();
    sort_by_cell(&mut keys);
    #[allow(clippy::cast_possible_truncation)]
    let mut order: Vec<u32> = keys.iter().map(|&k| k as u32).collect();
    for_each_run(&keys, |a, b| refine(points, &mut order[a..b], 1));
    order
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On a 2^k grid the curve visits every cell once and consecutive cells are
    /// edge-neighbours (the defining property of the Hilbert curve).
    #[test]
    fn curve_is_a_bijection_with_unit_steps() {
        // Order-16 indices restricted to the low 4x4 corner block are the order-2
        // curve scaled; check the full 2^16 curve on a coarse sub-grid instead:
        // the cells (x << 12, y << 12) for x, y < 16 map to d >> 24 = order-4 index.
        let m = 16u32;
        let mut by_d = vec![None; (m * m) as usize];
        for x in 0..m {
            for y in 0..m {
                let d = hilbert_index(x << 12, y << 12) >> 24;
                assert!(by_d[d as usize].is_none(), "cell index {d} visited twice");
                by_d[d as usize] = Some((x, y));
            }
        }
        let cells: Vec<(u32, u32)> = by_d.into_iter().map(Option::unwrap).collect();
        for w in cells.windows(2) {
            let step = w[0].0.abs_diff(w[1].0) + w[0].1.abs_diff(w[1].1);
            assert_eq!(step, 1, "{:?} -> {:?}", w[0], w[1]);
        }
    }

    #[test]
    fn order_is_a_permutation_with_duplicates_adjacent() {
        let mut pts: Vec<[f64; 2]> = (0..500)
            .map(|i| {
                let t = f64::from(i) * 0.618_033_988_749_895;
                [t.fract(), (t * 7.3).fract()]
            })
            .collect();
        pts.push(pts[17]);
        pts.push(pts[3]);
        pts.push(pts[17]);
        let order = hilbert_order(&pts);
        let mut seen = vec![false; pts.len()];
        for &i in &order {
            assert!(!seen[i as usize]);
            seen[i as usize] = true;
        }
        assert!(seen.iter().all(|&s| s));
        let pos = |i: u32| order.iter().position(|&j| j == i).unwrap();
        let (a, b, c) = (pos(17), pos(500), pos(502));
        let mut g = [a, b, c];
        g.sort_unstable();
        assert_eq!(
            g[2] - g[0],
            2,
            "the three copies of point 17 are not adjacent"
        );
        assert_eq!(pos(3).abs_diff(pos(501)), 1);
    }

    /// A cluster far below the grid resolution is refined on its own bounding
    /// box: it stays contiguous, its order is spatially coherent (path length far
    /// below the lexicographic order's), and duplicates inside it stay adjacent.
    #[test]
    fn clusters_are_refined() {
        let cluster: Vec<[f64; 2]> = (0..300)
            .map(|i| {
                let t = f64::from(i) * 0.618_033_988_749_895;
                [t.fract(), (t * 7.3).fract()]
            })
            .collect();
        let mut pts: Vec<[f64; 2]> = cluster
            .iter()
            .map(|p| [5.0 + 1e-12 * p[0], 5.0 + 1e-12 * p[1]])
            .collect();
        pts.push(pts[10]); // 300
        pts.push([0.0, 0.0]); // 301
        pts.push([1e3, 1e3]); // 302
        let order = hilbert_order(&pts);
        let pos = |i: u32| order.iter().position(|&j| j == i).unwrap();
        let inside: Vec<u32> = order.iter().copied().filter(|&i| i <= 300).collect();
        let first = pos(inside[0]);
        assert_eq!(&order[first..first + 301], inside.as_slice());
        let path = |seq: &[u32]| -> f64 {
            seq.windows(2)
                .map(|w| {
                    let (a, b) = (pts[w[0] as usize], pts[w[1] as usize]);
                    (a[0] - b[0]).hypot(a[1] - b[1])
                })
                .sum()
        };
        let mut lex = inside.clone();
        lex.sort_by(|&i, &j| lex_cmp(pts[i as usize], pts[j as usize]));
        assert!(
            path(&inside) < 0.25 * path(&lex),
            "{} vs {}",
            path(&inside),
            path(&lex)
        );
        assert_eq!(pos(10) + 1, pos(300));
    }
}

#[cfg(test)]
mod radix_tests {
    use super::sort_by_cell;

    #[test]
    fn radix_sort_matches_std_sort() {
        let mut x: u64 = 0x1234_5678_9abc_def1;
        let mut keys: Vec<u64> = (0..50_000u64)
            .map(|i| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                // few distinct cells in the low range too, to exercise ties
                let cell = if i % 3 == 0 { x >> 60 } else { x >> 32 };
                (cell << 32) | i
            })
            .collect();
        let mut expect = keys.clone();
        expect.sort_unstable();
        sort_by_cell(&mut keys);
        assert_eq!(keys, expect);
    }
}
