//! Convex-polygon clipping by half-planes: the cell of particle `a` is the starting
//! rectangle intersected with the half-planes `{x : x·d ≤ |d|²/2}` of the bisectors
//! with its Delaunay neighbours (coordinates relative to `r_a`, `d = r_b − r_a`).
//!
//! Every polygon edge carries a tag: the neighbour slot whose bisector made it, or
//! [`WALL`] for a piece of the starting rectangle. The face length `A_ab` and the face
//! midpoint are read off the tagged edges; wall edges are not faces.

/// Tag of a polygon edge that lies on the starting rectangle (a box wall).
pub(crate) const WALL: usize = usize::MAX;

/// A convex polygon, counter-clockwise, in coordinates relative to the cell's particle.
/// `tag[i]` belongs to the edge from `v[i]` to `v[i + 1]` (cyclically). Two buffers are
/// kept so that clipping never allocates once they have grown.
#[derive(Debug, Default)]
pub(crate) struct Polygon {
    pub(crate) v: Vec<[f64; 2]>,
    pub(crate) tag: Vec<usize>,
    nv: Vec<[f64; 2]>,
    ntag: Vec<usize>,
    s: Vec<f64>,
}

impl Polygon {
    /// Reset to the rectangle `[x0, x1] × [y0, y1]` (local coordinates), all edges walls.
    pub(crate) fn reset_rect(&mut self, x0: f64, y0: f64, x1: f64, y1: f64) {
        self.v.clear();
        self.tag.clear();
        self.v
            .extend_from_slice(&[[x0, y0], [x1, y0], [x1, y1], [x0, y1]]);
        self.tag.extend_from_slice(&[WALL; 4]);
    }

    /// Intersect with the half-plane `x·d ≤ |d|²/2` (the side of the bisector of the
    /// origin and `d` that holds the origin). The new edge, if any, is tagged `tag`.
    ///
    /// A vertex exactly on the line counts as inside and creates no zero-length edge.
    pub(crate) fn clip(&mut self, d: [f64; 2], tag: usize) {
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
        let m = self.v.len();
        for i in 0..m {
            let j = if i + 1 == m { 0 } else { i + 1 };
            let (p, q) = (self.v[i], self.v[j]);
            let (sp, sq) = (self.s[i], self.s[j]);
            let t = self.tag[i];
            if sp <= 0.0 {
                if sq <= 0.0 {
                    self.nv.push(p);
                    self.ntag.push(t);
                } else if sp < 0.0 {
                    // leaves the half-plane: keep p, then the cut edge starts at the crossing
                    self.nv.push(p);
                    self.ntag.push(t);
                    self.nv.push(cross_point(p, q, sp, sq));
                    self.ntag.push(tag);
                } else {
                    // p is on the line: the cut edge starts at p
                    self.nv.push(p);
                    self.ntag.push(tag);
                }
            } else if sq < 0.0 {
                // re-enters: the crossing starts what is left of edge t
                self.nv.push(cross_point(p, q, sp, sq));
                self.ntag.push(t);
            }
            // sp > 0 and sq >= 0: nothing (if sq == 0, q is pushed by the next edge)
        }
        std::mem::swap(&mut self.v, &mut self.nv);
        std::mem::swap(&mut self.tag, &mut self.ntag);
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

/// The point where segment `p → q` crosses the line `s = 0`, given `s(p)`, `s(q)` of
/// opposite signs.
#[inline]
fn cross_point(p: [f64; 2], q: [f64; 2], sp: f64, sq: f64) -> [f64; 2] {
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
