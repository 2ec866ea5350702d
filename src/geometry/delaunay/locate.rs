//! Point location on a finished triangulation: visibility walks.
//!
//! From a start triangle, cross the first edge that has the query `q` strictly on
//! its outer side (`orient2d < 0`, exact), never straight back, until no edge does:
//! the closure of the current triangle then contains `q`. Crossing a hull edge
//! (neighbour [`NONE`]) means `q` is strictly outside a supporting line of the
//! convex hull, hence outside the hull. The edge order starts at a pseudo-random
//! edge (remembering stochastic walk, Devillers, Pion & Teillaud 2002) and a step
//! bound falls back to a scan, so the walk ends on any valid triangulation.
//! Batches are sorted along a Hilbert curve and walked in blocks, each query
//! starting from the previous answer, so a walk is a few steps long.

use super::hilbert::hilbert_order;
use super::predicates::orient2d;
use super::{Triangulation, NONE};
use rayon::prelude::*;

/// Queries per parallel block of [`Triangulation::find_simplices`].
const BLOCK: usize = 1024;

impl Triangulation {
    /// A triangle whose closure contains `q` (visibility walk), or `None` if `q` is
    /// outside the convex hull (or not finite).
    pub fn find_simplex(&self, q: [f64; 2]) -> Option<usize> {
        self.find_simplex_from(q, self.triangles.len() / 2)
    }

    /// As [`Triangulation::find_simplex`], walking from triangle `start` (a hint such
    /// as the answer for a nearby query; out-of-range hints are replaced by 0).
    pub fn find_simplex_from(&self, q: [f64; 2], start: usize) -> Option<usize> {
        if !(q[0].is_finite() && q[1].is_finite()) || self.triangles.is_empty() {
            return None;
        }
        let mut t = if start < self.triangles.len() {
            start
        } else {
            0
        };
        let mut came = NONE;
        let mut rng: u32 = 0x9e37_79b9;
        let mut steps = 0usize;
        'walk: loop {
            steps += 1;
            if steps > self.triangles.len() + 8 {
                return self.find_simplex_brute(q);
            }
            rng ^= rng << 13;
            rng ^= rng >> 17;
            rng ^= rng << 5;
            let r = (rng % 3) as usize;
            let v = self.triangles[t];
            for k in 0..3 {
                let j = (r + k) % 3;
                let u = self.neighbors[t][j];
                if u == came && u != NONE {
                    continue;
                }
                let (a, b) = (self.points[v[(j + 1) % 3]], self.points[v[(j + 2) % 3]]);
                if orient2d(a, b, q) < 0.0 {
                    if u == NONE {
                        // strictly outside a hull edge of a convex hull
                        return None;
                    }
                    came = t;
                    t = u;
                    continue 'walk;
                }
            }
            return Some(t);
        }
    }

    #[cold]
    fn find_simplex_brute(&self, q: [f64; 2]) -> Option<usize> {
        self.triangles.iter().position(|v| {
            (0..3).all(|j| orient2d(self.points[v[j]], self.points[v[(j + 1) % 3]], q) >= 0.0)
        })
    }

    /// [`Triangulation::find_simplex`] for many queries: `out[i]` is a triangle
    /// containing `queries[i]`, [`NONE`] outside the hull. Queries are walked in
    /// Hilbert order, in parallel blocks.
    pub fn find_simplices(&self, queries: &[[f64; 2]]) -> Vec<usize> {
        let order = hilbert_order(queries);
        let found: Vec<(u32, usize)> = order
            .par_chunks(BLOCK)
            .flat_map_iter(|block| {
                let mut hint = self.triangles.len() / 2;
                block.iter().map(move |&i| {
                    let t = self.find_simplex_from(queries[i as usize], hint);
                    if let Some(t) = t {
                        hint = t;
                    }
                    (i, t.unwrap_or(NONE))
                })
            })
            .collect();
        let mut out = vec![NONE; queries.len()];
        for (i, t) in found {
            out[i as usize] = t;
        }
        out
    }
}
