//! Exact tests of whether a point is surrounded: strictly inside the convex hull of a
//! neighbourhood, or on the convex hull of the whole cloud (1D and 2D).
//!
//! A max-ent problem (LME, or SME with the adaptive gap) has a solution at `x` iff `x`
//! lies in the interior of the convex hull of its neighbours (module doc of
//! [`super`]). In 2D, `x` is *not* interior iff the directions `y_a = x_a − x` lie in a
//! closed half-plane; rotating that half-plane until its boundary meets the set shows
//! that then some `y_a ≠ 0` has every `y_b` on one closed side of the line through `x`
//! and `x_a`: `orient2d(x, x_a, x_b) ≥ 0` for all `b` (or `≤ 0` for all `b`), and
//! conversely. With Shewchuk's exact `orient2d` the test is exact, `O(n²)` (it runs only
//! at nodes whose solve failed). In 1D, `x` is interior iff some neighbour lies on
//! each side.
//!
//! The cloud's hull is Andrew's monotone chain with exact orientation (collinear points
//! dropped); a point is on the hull boundary iff it is not strictly inside every edge.

use crate::geometry::delaunay::predicates::orient2d;

/// Whether `x` lies strictly inside the convex hull of `pts` (exact); `None` for
/// `D > 2`, where no exact test is implemented.
pub(crate) fn strictly_inside<const D: usize>(
    x: &[f64; D],
    pts: impl Iterator<Item = [f64; D]> + Clone,
) -> Option<bool> {
    match D {
        1 => {
            let (mut below, mut above) = (false, false);
            for p in pts {
                below |= p[0] < x[0];
                above |= p[0] > x[0];
            }
            Some(below && above)
        }
        2 => {
            let x2 = [x[0], x[1]];
            for a in pts.clone() {
                let a2 = [a[0], a[1]];
                if a2 == x2 {
                    continue;
                }
                let (mut pos, mut neg) = (false, false);
                for b in pts.clone() {
                    let o = orient2d(x2, a2, [b[0], b[1]]);
                    pos |= o > 0.0;
                    neg |= o < 0.0;
                    if pos && neg {
                        break;
                    }
                }
                if !(pos && neg) {
                    return Some(false);
                }
            }
            // every direction has points strictly on both sides: but if all points
            // coincide with x there was no direction at all
            Some(pts.clone().any(|p| [p[0], p[1]] != x2))
        }
        _ => None,
    }
}

/// The convex hull of a cloud, for the test "is this particle on the hull".
#[derive(Debug, Clone)]
pub(crate) enum CloudHull {
    /// 1D: the extreme coordinates.
    Interval(f64, f64),
    /// 2D: the strict hull vertices, counter-clockwise (fewer than 3: a degenerate,
    /// collinear cloud, on whose hull every point lies).
    Polygon(Vec<[f64; 2]>),
    /// No exact test in this dimension.
    Unknown,
}

impl CloudHull {
    /// The hull of `points`.
    pub(crate) fn new<const D: usize>(points: &[[f64; D]]) -> Self {
        match D {
            1 => {
                let (lo, hi) = points
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
                        (l.min(p[0]), h.max(p[0]))
                    });
                CloudHull::Interval(lo, hi)
            }
            2 => {
                let mut p: Vec<[f64; 2]> = points.iter().map(|q| [q[0], q[1]]).collect();
                p.sort_unstable_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
                p.dedup();
                if p.len() < 3 {
                    return CloudHull::Polygon(p);
                }
                let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len().min(1 << 16));
                // lower chain, then upper chain (Andrew 1979), strict turns only
                for pass in 0..2 {
                    let start = hull.len();
                    let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
                        Box::new(p.iter())
                    } else {
                        Box::new(p.iter().rev())
                    };
                    for q in iter {
                        while hull.len() >= start + 2
                            && orient2d(hull[hull.len() - 2], hull[hull.len() - 1], *q) <= 0.0
                        {
                            hull.pop();
                        }
                        hull.push(*q);
                    }
                    hull.pop(); // the last point starts the other chain
                }
                CloudHull::Polygon(hull)
            }
            _ => CloudHull::Unknown,
        }
    }

    /// Whether `x` (a point of the cloud) lies on the boundary of the hull; `None` if
    /// unknown (`D > 2`).
    pub(crate) fn on_boundary<const D: usize>(&self, x: &[f64; D]) -> Option<bool> {
        match self {
            CloudHull::Interval(lo, hi) => Some(x[0] <= *lo || x[0] >= *hi),
            CloudHull::Polygon(v) => {
                if v.len() < 3 {
                    return Some(true);
                }
                let q = [x[0], x[1]];
                let inside = (0..v.len()).all(|k| orient2d(v[k], v[(k + 1) % v.len()], q) > 0.0);
                Some(!inside)
            }
            CloudHull::Unknown => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn neighbourhood_test_is_exact_on_degenerate_configurations() {
        let x = [0.0, 0.0];
        let sq = [[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]];
        assert_eq!(strictly_inside(&x, sq.iter().copied()), Some(true));
        // on an edge: (1,0), (-1,0) and points above only
        let edge = [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.3, 2.0]];
        assert_eq!(strictly_inside(&x, edge.iter().copied()), Some(false));
        // a vertex
        let vertex = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]];
        assert_eq!(strictly_inside(&x, vertex.iter().copied()), Some(false));
        // collinear through x
        let line = [[1.0, 1.0], [-2.0, -2.0]];
        assert_eq!(strictly_inside(&x, line.iter().copied()), Some(false));
        // all coincident
        assert_eq!(strictly_inside(&x, [x, x].iter().copied()), Some(false));
        // just inside by 1e-300 relative: exact arithmetic sees it
        let tiny = [[1.0, -1e-300], [-1.0, -1e-300], [0.0, 1.0]];
        assert_eq!(strictly_inside(&x, tiny.iter().copied()), Some(true));
        assert_eq!(
            strictly_inside(&[0.5], [[0.0], [1.0]].iter().copied()),
            Some(true)
        );
        assert_eq!(
            strictly_inside(&[1.0], [[0.0], [1.0]].iter().copied()),
            Some(false)
        );
    }

    #[test]
    fn cloud_hull_marks_vertices_and_edge_points() {
        let mut pts: Vec<[f64; 2]> = Vec::new();
        for i in 0..5 {
            for j in 0..5 {
                pts.push([f64::from(i) * 0.25, f64::from(j) * 0.25]);
            }
        }
        let hull = CloudHull::new(&pts);
        for p in &pts {
            let boundary = p[0] == 0.0 || p[0] == 1.0 || p[1] == 0.0 || p[1] == 1.0;
            assert_eq!(hull.on_boundary(p), Some(boundary), "{p:?}");
        }
        let line: Vec<[f64; 2]> = (0..4).map(|i| [f64::from(i), 2.0 * f64::from(i)]).collect();
        assert_eq!(CloudHull::new(&line).on_boundary(&line[1]), Some(true));
        let h1 = CloudHull::new(&[[0.3], [0.1], [0.9]]);
        assert_eq!(h1.on_boundary(&[0.3]), Some(false));
        assert_eq!(h1.on_boundary(&[0.9]), Some(true));
    }
}
