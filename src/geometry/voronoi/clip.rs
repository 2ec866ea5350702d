//! Convex-polygon clipping by half-planes: the cell of particle `a` is the starting
//! rectangle intersected with the half-planes `{x : x·d ≤ |d|²/2}` of the bisectors
//! with its Delaunay neighbours (coordinates relative to `r_a`, `d = r_b − r_a`).
//!
//! Every polygon edge carries a tag: the neighbour slot whose bisector made it, or
//! [`WALL`] for a piece of the starting rectangle. The face length `A_ab` and the face
//! midpoint are read off the tagged edges; wall edges are not faces.
//!
//! Every edge also keeps its supporting line `n·x = c` (and, for a bisector, the
//! neighbour that made it), and a new vertex is computed from the two lines that meet
//! there, not interpolated along the edge it cuts: interpolating along a wall of the
//! (possibly huge) starting rectangle would put an absolute error of `ε · |wall|` on a
//! vertex next to the particle, fatal for a cell much smaller than the box (a dense
//! cluster in a large box). Where two bisectors meet, the vertex is the circumcentre of
//! the particle and the two neighbours, from their coordinates ([`circ_t`]): intersecting
//! the two lines instead is ill-conditioned when the neighbours are close to each other
//! and far from the particle (the lines are then nearly parallel, although their
//! intersection is well defined by the pair). A wall and a bisector meet at the
//! intersection of their lines; nearly parallel ones fall back to the interpolation.

use crate::geometry::delaunay::predicates::orient2d_value;

/// Tag of a polygon edge that lies on the starting rectangle (a box wall).
pub(crate) const WALL: usize = usize::MAX;

/// The supporting line `n·x = c` of a polygon edge (local coordinates) and, for a
/// bisector, the neighbour that made it (absolute coordinates; `None` for a wall).
#[derive(Debug, Clone, Copy)]
struct Line {
    n: [f64; 2],
    c: f64,
    site: Option<[f64; 2]>,
}

/// Relative cancellation of `d × e` below which [`circ_t`] asks for the accurate value.
const DET_FILTER: f64 = 1.0 / 4096.0;

/// `t` of the circumcentre of `(a, b, c)` on the bisector `d/2 + t J d` of `a–b`
/// (`d = b − a`, local coordinates relative to `a`, `J d = (−d_y, d_x)`):
/// `t = (c − a)·(c − b) / (2 (b − a) × (c − a))`.
///
/// Both factors of the numerator are differences of input points (not `e − d` of rounded
/// differences, which loses everything when `c` is a near-duplicate of `b`), and the
/// denominator is [`orient2d_value`] when the float formula cancels (nearly collinear
/// `a, b, c`: a wrong sign there would put the far circumcentre on the wrong side and
/// give a face between cells that do not touch).
#[inline]
pub(crate) fn circ_t(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> f64 {
    circ_t_err(a, b, c, d).0
}

/// [`circ_t`] and a bound on its absolute error.
///
/// With `u` the unit roundoff: the factors of the numerator are differences of inputs
/// (relative error `u` each), so `|δ num| ≤ 4u Σ|e_i f_i|` (products, sum, and the
/// inputs' rounding: a first-order bound, doubled below); the float determinant has
/// `|δ det| ≤ 4u (|l| + |r|)` (differences, products, subtraction), the accurate one
/// `|δ det| ≤ 2u |det|`; the division adds `u |t|`. The bound returned is twice
/// `(4u Σ|e_i f_i| + |t| (|δ det| + u |det|)) / |2 det|`, which also covers the
/// second-order terms while every relative error is below `2^-30`.
#[inline]
pub(crate) fn circ_t_err(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> (f64, f64) {
    const U: f64 = f64::EPSILON / 2.0;
    let e = [c[0] - a[0], c[1] - a[1]];
    let f = [c[0] - b[0], c[1] - b[1]];
    let num = e[0] * f[0] + e[1] * f[1];
    let num_abs = (e[0] * f[0]).abs() + (e[1] * f[1]).abs();
    let (l, r) = (d[0] * e[1], d[1] * e[0]);
    let mut det = l - r;
    let mut det_err = 4.0 * U * (l.abs() + r.abs());
    if det.abs() < DET_FILTER * (l.abs() + r.abs()) {
        det = orient2d_value(a, b, c);
        det_err = 2.0 * U * det.abs();
    }
    let t = num / (2.0 * det);
    let err = 2.0 * (4.0 * U * num_abs + t.abs() * (det_err + U * det.abs())) / (2.0 * det).abs();
    (t, err)
}

/// A convex polygon, counter-clockwise, in coordinates relative to the cell's particle.
/// `tag[i]` belongs to the edge from `v[i]` to `v[i + 1]` (cyclically). Two buffers are
/// kept so that clipping never allocates once they have grown.
#[derive(Debug, Default)]
pub(crate) struct Polygon {
    pub(crate) v: Vec<[f64; 2]>,
    pub(crate) tag: Vec<usize>,
    /// Supporting line of the edge from `v[i]` to `v[i + 1]`.
    line: Vec<Line>,
    nv: Vec<[f64; 2]>,
    ntag: Vec<usize>,
    nline: Vec<Line>,
    s: Vec<f64>,
}

impl Polygon {
    /// Reset to the rectangle `[x0, x1] × [y0, y1]` (local coordinates), all edges walls.
    pub(crate) fn reset_rect(&mut self, x0: f64, y0: f64, x1: f64, y1: f64) {
        self.v.clear();
        self.tag.clear();
        self.line.clear();
        self.v
            .extend_from_slice(&[[x0, y0], [x1, y0], [x1, y1], [x0, y1]]);
        self.tag.extend_from_slice(&[WALL; 4]);
        let wall = |n: [f64; 2], c: f64| Line { n, c, site: None };
        self.line.extend_from_slice(&[
            wall([0.0, -1.0], -y0),
            wall([1.0, 0.0], x1),
            wall([0.0, 1.0], y1),
            wall([-1.0, 0.0], -x0),
        ]);
    }

    /// Intersect with the half-plane `x·d ≤ |d|²/2` (the side of the bisector of the
    /// origin and `d` that holds the origin), for a particle at the origin and its
    /// neighbour at `d` ([`Polygon::clip_towards`] with the particle at `0`).
    #[cfg(test)]
    pub(crate) fn clip(&mut self, d: [f64; 2], tag: usize) {
        self.clip_towards([0.0; 2], d, tag);
    }

    /// Intersect with the half-plane of the bisector of the particle `pa` (the polygon's
    /// origin) and its neighbour `pb` that holds `pa` (absolute coordinates:
    /// `x·d ≤ |d|²/2`, `d = pb − pa`, in local ones). The new edge, if any, is tagged
    /// `tag`.
    ///
    /// A vertex exactly on the line counts as inside and creates no zero-length edge.
    pub(crate) fn clip_towards(&mut self, pa: [f64; 2], pb: [f64; 2], tag: usize) {
        let d = [pb[0] - pa[0], pb[1] - pa[1]];
        let h = 0.5 * (d[0] * d[0] + d[1] * d[1]);
        self.s.clear();
        let mut any_out = false;
        for p in &self.v {
            let s = p[0] * d[0] + p[1] * d[1] - h;
            any_out |= s > 0.0;
            self.s.push(s);
        }
        if !any_out {
            return; // redundant half-plane
        }
        self.nv.clear();
        self.ntag.clear();
        self.nline.clear();
        let cut = Line {
            n: d,
            c: h,
            site: Some(pb),
        };
        let m = self.v.len();
        for i in 0..m {
            let j = if i + 1 == m { 0 } else { i + 1 };
            let (p, q) = (self.v[i], self.v[j]);
            let (sp, sq) = (self.s[i], self.s[j]);
            let (t, l) = (self.tag[i], self.line[i]);
            if sp <= 0.0 {
                if sq <= 0.0 {
                    self.push(p, t, l);
                } else if sp < 0.0 {
                    // leaves the half-plane: keep p, then the cut edge starts at the crossing
                    self.push(p, t, l);
                    self.push(cross_point(pa, p, q, sp, sq, l, cut), tag, cut);
                } else {
                    // p is on the line: the cut edge starts at p
                    self.push(p, tag, cut);
                }
            } else if sq < 0.0 {
                // re-enters: the crossing starts what is left of edge t
                self.push(cross_point(pa, p, q, sp, sq, l, cut), t, l);
            }
            // sp > 0 and sq >= 0: nothing (if sq == 0, q is pushed by the next edge)
        }
        std::mem::swap(&mut self.v, &mut self.nv);
        std::mem::swap(&mut self.tag, &mut self.ntag);
        std::mem::swap(&mut self.line, &mut self.nline);
    }

    #[inline]
    fn push(&mut self, v: [f64; 2], tag: usize, line: Line) {
        self.nv.push(v);
        self.ntag.push(tag);
        self.nline.push(line);
    }

    /// Area by the shoelace formula (local coordinates, so no cancellation from large
    /// absolute positions).
    pub(crate) fn area(&self) -> f64 {
        let m = self.v.len();
        let mut a2 = 0.0;
        for i in 0..m {
            let p = self.v[i];
            let q = self.v[if i + 1 == m { 0 } else { i + 1 }];
            a2 += p[0] * q[1] - p[1] * q[0];
        }
        0.5 * a2
    }

    /// Edge `i` as `(start, end)`.
    pub(crate) fn edge(&self, i: usize) -> ([f64; 2], [f64; 2]) {
        let j = if i + 1 == self.v.len() { 0 } else { i + 1 };
        (self.v[i], self.v[j])
    }
}

/// The point where segment `p → q` (on the line `edge`) crosses the line `cut` (`s(p)`,
/// `s(q)` of opposite signs), in coordinates relative to the particle `pa`: the
/// circumcentre of the particle and the two neighbours when both lines are bisectors, the
/// intersection of the lines when one is a wall, and the interpolation
/// `p + t (q − p)`, `t = s_p/(s_p − s_q)`, when those are ill-conditioned or not finite.
/// The result is clamped to the segment's bounding box, so the polygon stays convex and
/// ordered under rounding.
#[inline]
fn cross_point(
    pa: [f64; 2],
    p: [f64; 2],
    q: [f64; 2],
    sp: f64,
    sq: f64,
    edge: Line,
    cut: Line,
) -> [f64; 2] {
    let lo = [p[0].min(q[0]), p[1].min(q[1])];
    let hi = [p[0].max(q[0]), p[1].max(q[1])];
    let clamp = |x: [f64; 2]| [x[0].clamp(lo[0], hi[0]), x[1].clamp(lo[1], hi[1])];
    let finite = |x: [f64; 2]| x[0].is_finite() && x[1].is_finite();
    match (edge.site, cut.site) {
        (Some(pe), Some(pd)) => {
            let d = cut.n;
            let t = circ_t(pa, pd, pe, d);
            let x = [0.5 * d[0] - t * d[1], 0.5 * d[1] + t * d[0]];
            if finite(x) {
                return clamp(x);
            }
        }
        _ => {
            let det = edge.n[0] * cut.n[1] - edge.n[1] * cut.n[0];
            let norms = edge.n[0].hypot(edge.n[1]) * cut.n[0].hypot(cut.n[1]);
            if det.abs() > 1e-8 * norms {
                let x = [
                    (edge.c * cut.n[1] - cut.c * edge.n[1]) / det,
                    (edge.n[0] * cut.c - cut.n[0] * edge.c) / det,
                ];
                if finite(x) {
                    return clamp(x);
                }
            }
        }
    }
    let t = sp / (sp - sq);
    [p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_square_halved_by_a_bisector() {
        let mut p = Polygon::default();
        p.reset_rect(-1.0, -1.0, 1.0, 1.0);
        // bisector of origin and (1, 0) is x = 1/2
        p.clip([1.0, 0.0], 7);
        assert_eq!(p.area(), 3.0);
        let tagged: Vec<_> = (0..p.v.len()).filter(|&i| p.tag[i] == 7).collect();
        assert_eq!(tagged.len(), 1);
        let (a, b) = p.edge(tagged[0]);
        assert_eq!((a, b), ([0.5, -1.0], [0.5, 1.0]));
    }

    #[test]
    fn line_through_a_vertex_makes_no_zero_length_edge() {
        let mut p = Polygon::default();
        p.reset_rect(-1.0, -1.0, 1.0, 1.0);
        // bisector of origin and (2, 2) is x + y = 2: touches the corner (1, 1) only
        p.clip([2.0, 2.0], 3);
        assert_eq!(p.v.len(), 4);
        assert!(p.tag.iter().all(|&t| t == WALL));
        // bisector of origin and (1, 1): x + y = 1, through (1, 0) and (0, 1)
        p.reset_rect(0.0, 0.0, 1.0, 1.0);
        p.clip([1.0, 1.0], 5);
        assert_eq!(p.v.len(), 3);
        assert_eq!(p.area(), 0.5);
        assert_eq!(p.tag.iter().filter(|&&t| t == 5).count(), 1);
    }

    /// Regression (fuzz find): a cell far smaller than the starting rectangle (a dense
    /// cluster in a large box) came out with a negative area, since its vertices were
    /// interpolated along the walls (absolute error `ε · |wall|`). Neighbours at `±2h`
    /// on the axes make the cell the square `[-h, h]²`; its corners are intersections of
    /// two bisectors, now accurate relative to `h`.
    #[test]
    fn tiny_cell_in_a_huge_rectangle_is_accurate() {
        for (size, h) in [(1.0, 1e-12), (1.0, 1e-50), (1e30, 1e-3), (3.0, 0.7)] {
            let mut p = Polygon::default();
            p.reset_rect(-size, -size, 0.7 * size, 1.3 * size);
            for (k, d) in [
                [2.0 * h, 0.0],
                [0.0, 2.0 * h],
                [-2.0 * h, 0.0],
                [0.0, -2.0 * h],
            ]
            .iter()
            .enumerate()
            {
                p.clip(*d, k);
            }
            assert_eq!(p.v.len(), 4);
            assert!(p.tag.iter().all(|&t| t != WALL));
            let a = p.area();
            assert!(
                (a - 4.0 * h * h).abs() <= 1e-14 * 4.0 * h * h,
                "{size} {h}: {a}"
            );
            for v in &p.v {
                assert!((v[0].abs() - h).abs() <= 1e-15 * h && (v[1].abs() - h).abs() <= 1e-15 * h);
            }
        }
    }

    #[test]
    fn redundant_half_plane_leaves_polygon_unchanged() {
        let mut p = Polygon::default();
        p.reset_rect(-1.0, -1.0, 1.0, 1.0);
        p.clip([5.0, 0.0], 1);
        assert_eq!(
            p.v,
            vec![[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]
        );
    }
}
