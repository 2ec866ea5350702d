//! [`Triangulation::sanity_check`]: the invariants of a Delaunay triangulation,
//! checked with exact predicates (spade's `sanity_check`, delaunator's `validate`).
//!
//! 1. indices in range; every triangle strictly counter-clockwise (`orient2d > 0`);
//! 2. adjacency symmetric and consistent with shared edges: if `neighbors[t][j] = u`
//!    then `u` has the reversed edge `(v_{j+2}, v_{j+1})` at some slot `k` with
//!    `neighbors[u][k] = t`;
//! 3. local Delaunay: for every interior edge, the opposite vertex of the neighbour
//!    is *not* inside the circumcircle under the perturbed exact in-circle test of
//!    [`super::predicates`] (local Delaunay everywhere ⇔ globally Delaunay, Delaunay's
//!    lemma, on a valid triangulation);
//! 4. the hull: distinct vertices, every turn left or straight (`orient2d ≥ 0`, a
//!    straight turn keeping its direction), total turning exactly one revolution
//!    (counted exactly by quadrants of the edge directions), and the boundary edges
//!    of the triangles (`NONE` neighbours) are exactly the hull edges;
//! 5. Euler: `2n − 2 − h` triangles for `n` distinct points, `h` hull vertices;
//! 6. area of the hull polygon = Σ triangle areas, up to the rounding-error bound
//!    of the two float sums (`(terms) · ε · Σ|terms|`; every sign above is exact);
//! 7. every non-merged point is a vertex, no merged point is; `merged[i]` is a
//!    representative with the same coordinates.
//!
//! Together, 1, 2, 4 and 6 make the triangles a proper triangulation of the convex
//! hull polygon, and 3 makes it the (perturbed) Delaunay triangulation.
//!
//! The checks run on a copy of the points in the exact power-of-two frame of
//! [`crate::geometry::frame`], so no predicate underflows at any scale; points whose
//! nonzero coordinates span more than the predicates can resolve make the check fail
//! ("cannot be verified") instead of passing on signs that underflow decided.

use super::predicates::{in_circle_perturbed, orient2d};
use super::{Triangulation, NONE};
use crate::geometry::frame::Frame;
use rayon::prelude::*;

/// The outcome of one group of checks: `Err` names the first violation.
type Check = core::result::Result<(), String>;

/// Exact quadrant of a non-zero direction, half-open so that every direction has one.
fn quadrant(d: [f64; 2]) -> u32 {
    match (d[0], d[1]) {
        (x, y) if x > 0.0 && y >= 0.0 => 0,
        (x, y) if x <= 0.0 && y > 0.0 => 1,
        (x, y) if x < 0.0 && y <= 0.0 => 2,
        _ => 3,
    }
}

/// Signed area of a polygon (shoelace about its first vertex) and the sum of the
/// absolute values of its terms (the scale of its rounding error).
fn polygon_area(pts: &[[f64; 2]], poly: &[usize]) -> (f64, f64) {
    let o = pts[poly[0]];
    let (mut s, mut abs) = (0.0, 0.0);
    for i in 0..poly.len() {
        let a = pts[poly[i]];
        let b = pts[poly[(i + 1) % poly.len()]];
        let l = (a[0] - o[0]) * (b[1] - o[1]);
        let r = (a[1] - o[1]) * (b[0] - o[0]);
        s += l - r;
        abs += l.abs() + r.abs();
    }
    (0.5 * s, 0.5 * abs)
}

impl Triangulation {
    /// Check every invariant of a Delaunay triangulation (see the module docs of
    /// `delaunay::validate`); `Err` names the first violation found.
    ///
    /// # Errors
    /// A human-readable description of the first violated invariant.
    pub fn sanity_check(&self) -> Check {
        let n = self.points.len();
        if self.neighbors.len() != self.triangles.len() {
            return Err(format!(
                "{} triangles but {} neighbour rows",
                self.triangles.len(),
                self.neighbors.len()
            ));
        }
        if self.merged.len() != n {
            return Err(format!(
                "merged has length {}, expected {n}",
                self.merged.len()
            ));
        }
        if let Some(i) = self
            .points
            .iter()
            .position(|p| !(p[0].is_finite() && p[1].is_finite()))
        {
            return Err(format!("point {i} is not finite"));
        }
        let frame = Frame::for_predicates(&self.points, &[], "points")
            .map_err(|e| format!("the triangulation cannot be verified exactly: {e}"))?;
        let pts = frame.points(&self.points);
        check_orientation(&pts, &self.triangles)?;
        check_adjacency(&pts, &self.triangles, &self.neighbors)?;
        let distinct = check_vertex_usage(&pts, &self.triangles, &self.merged)?;
        check_hull(&pts, &self.hull)?;
        check_boundary_edges(n, &self.triangles, &self.neighbors, &self.hull)?;
        check_euler(self.triangles.len(), distinct, self.hull.len())?;
        check_area(&pts, &self.triangles, &self.hull)
    }
}

/// Check 1: vertex indices in range and every triangle strictly counter-clockwise.
fn check_orientation(pts: &[[f64; 2]], tris: &[[usize; 3]]) -> Check {
    let n = pts.len();
    if let Some(t) = tris.iter().position(|v| v.iter().any(|&x| x >= n)) {
        return Err(format!(
            "triangle {t} = {:?} has a vertex out of range",
            tris[t]
        ));
    }
    if let Some(t) = (0..tris.len()).into_par_iter().find_first(|&t| {
        let v = tris[t];
        orient2d(pts[v[0]], pts[v[1]], pts[v[2]]) <= 0.0
    }) {
        return Err(format!(
            "triangle {t} = {:?} is not strictly counter-clockwise",
            tris[t]
        ));
    }
    Ok(())
}

/// Checks 2 and 3: symmetric adjacency across shared edges, and the (perturbed) empty
/// circle across every interior edge.
fn check_adjacency(pts: &[[f64; 2]], tris: &[[usize; 3]], nbrs: &[[usize; 3]]) -> Check {
    let bad = (0..tris.len()).into_par_iter().find_map_first(|t| {
        let v = tris[t];
        for j in 0..3 {
            let u = nbrs[t][j];
            if u == NONE {
                continue;
            }
            if u >= tris.len() {
                return Some(format!("neighbors[{t}][{j}] = {u} is out of range"));
            }
            let (a, b) = (v[(j + 1) % 3], v[(j + 2) % 3]);
            let w = tris[u];
            let Some(k) = (0..3).find(|&k| w[(k + 1) % 3] == b && w[(k + 2) % 3] == a) else {
                return Some(format!(
                    "triangles {t} {v:?} and {u} {w:?} are neighbours but do not share the edge {a}-{b}"
                ));
            };
            if nbrs[u][k] != t {
                return Some(format!(
                    "neighbors[{t}][{j}] = {u} but neighbors[{u}][{k}] = {}",
                    nbrs[u][k]
                ));
            }
            if in_circle_perturbed(pts[v[0]], pts[v[1]], pts[v[2]], pts[w[k]]) {
                return Some(format!(
                    "edge {a}-{b} is not Delaunay: vertex {} of triangle {u} is inside the circumcircle of triangle {t} {v:?}",
                    w[k]
                ));
            }
        }
        None
    });
    bad.map_or(Ok(()), Err)
}

/// Check 7: every non-merged point is a vertex, no merged point is, and `merged` maps to
/// valid representatives; returns the number of distinct points.
fn check_vertex_usage(
    pts: &[[f64; 2]],
    tris: &[[usize; 3]],
    merged: &[usize],
) -> Result<usize, String> {
    let n = pts.len();
    let mut used = vec![false; n];
    for v in tris {
        for &x in v {
            used[x] = true;
        }
    }
    let mut distinct = 0usize;
    for i in 0..n {
        let r = merged[i];
        if r >= n || merged[r] != r || pts[r] != pts[i] || (r != i && r > i) {
            return Err(format!("merged[{i}] = {r} is not a valid representative"));
        }
        if r == i {
            distinct += 1;
            if !used[i] {
                return Err(format!("point {i} is in no triangle"));
            }
        } else if used[i] {
            return Err(format!(
                "merged point {i} (duplicate of {r}) is a triangle vertex"
            ));
        }
    }
    Ok(distinct)
}

/// Check 4: the hull has distinct vertices, is convex and counter-clockwise (straight
/// turns keep their direction) and winds exactly once.
fn check_hull(pts: &[[f64; 2]], hull: &[usize]) -> Check {
    let n = pts.len();
    let h = hull.len();
    if h < 3 {
        return Err(format!("hull has {h} vertices"));
    }
    let mut on_hull = vec![false; n];
    for &x in hull {
        if x >= n || on_hull[x] {
            return Err(format!("hull vertex {x} out of range or repeated"));
        }
        on_hull[x] = true;
    }
    let mut quarter_turns = 0u32;
    for i in 0..h {
        let (a, b, c) = (pts[hull[i]], pts[hull[(i + 1) % h]], pts[hull[(i + 2) % h]]);
        let o = orient2d(a, b, c);
        let d1 = [b[0] - a[0], b[1] - a[1]];
        let d2 = [c[0] - b[0], c[1] - b[1]];
        if o < 0.0 {
            return Err(format!("hull turns right at vertex {}", hull[(i + 1) % h]));
        }
        if o == 0.0 {
            // collinear: same direction, i.e. b strictly between a and c
            let same = |x: f64, y: f64| (x > 0.0) == (y > 0.0) && (x < 0.0) == (y < 0.0);
            if !(same(d1[0], d2[0]) && same(d1[1], d2[1])) {
                return Err(format!("hull folds back at vertex {}", hull[(i + 1) % h]));
            }
        }
        quarter_turns += (quadrant(d2) + 4 - quadrant(d1)) % 4;
    }
    if quarter_turns != 4 {
        return Err(format!(
            "hull winds {quarter_turns} quarter turns instead of 4 (not a simple convex polygon)"
        ));
    }
    Ok(())
}

/// Check 4 (continued): the boundary edges of the triangles (`NONE` neighbours) are
/// exactly the hull edges.
fn check_boundary_edges(
    n: usize,
    tris: &[[usize; 3]],
    nbrs: &[[usize; 3]],
    hull: &[usize],
) -> Check {
    let h = hull.len();
    let mut next = vec![NONE; n];
    for i in 0..h {
        next[hull[i]] = hull[(i + 1) % h];
    }
    let mut boundary = 0usize;
    for (t, v) in tris.iter().enumerate() {
        for j in 0..3 {
            if nbrs[t][j] == NONE {
                let (a, b) = (v[(j + 1) % 3], v[(j + 2) % 3]);
                if next[a] != b {
                    return Err(format!(
                        "boundary edge {a}-{b} of triangle {t} is not a hull edge"
                    ));
                }
                boundary += 1;
            }
        }
    }
    if boundary != h {
        return Err(format!("{boundary} boundary edges but {h} hull vertices"));
    }
    Ok(())
}

/// Check 5, Euler: `2n − 2 − h` triangles.
fn check_euler(triangles: usize, distinct: usize, h: usize) -> Check {
    if triangles + 2 + h != 2 * distinct {
        return Err(format!(
            "{triangles} triangles; Euler needs 2n - 2 - h = {} (n = {distinct}, h = {h})",
            (2 * distinct).saturating_sub(2 + h)
        ));
    }
    Ok(())
}

/// Check 6: hull area = Σ triangle areas, up to the rounding-error bound of the two sums
/// (the only floating comparison).
fn check_area(pts: &[[f64; 2]], tris: &[[usize; 3]], hull: &[usize]) -> Check {
    let o = pts[hull[0]];
    let (sum, abs_sum) = tris
        .par_iter()
        .map(|v| {
            let [a, b, c] = v.map(|x| [pts[x][0] - o[0], pts[x][1] - o[1]]);
            let ar = 0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]));
            (ar, ar.abs())
        })
        .reduce(|| (0.0, 0.0), |x, y| (x.0 + y.0, x.1 + y.1));
    let (hull_area, hull_abs) = polygon_area(pts, hull);
    // Rounding-error bound of the two sums (recursive summation, gamma_n with
    // n = number of terms, plus the per-term products and differences).
    #[allow(clippy::cast_precision_loss)]
    let terms = (tris.len() + hull.len() + 16) as f64;
    let tol = terms * f64::EPSILON * (abs_sum + hull_abs);
    if (sum - hull_area).abs() > tol {
        return Err(format!(
            "hull area {hull_area:e} != sum of triangle areas {sum:e}"
        ));
    }
    Ok(())
}
