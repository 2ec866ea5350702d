//! Periodic closure: ghost images, the margin they need, and the dual of the originals.
//!
//! The points lie in the period rectangle `P = [x0, x1) × [y0, y1)`. [`periodic_extension`]
//! appends every image `r_b + (i Lx, j Ly)` (with `(i, j) ≠ (0, 0)`) that falls in `P`
//! grown by a margin `m`. The originals keep indices `0..n`, and `origin[j]` names the
//! original behind index `j`. Within the grown rectangle the extended set coincides with the
//! infinite periodic tiling. So a triangle of the extended Delaunay triangulation is a
//! Delaunay triangle of the tiling if its circumdisk lies in the grown rectangle (the disk
//! is empty of extended points, and every other tiling point lies outside the grown
//! rectangle). [`PeriodicExtension::margin_needed`] returns the smallest margin for which
//! this holds for every triangle touching an original. It returns `+∞` if an original lies
//! on the hull of the extended set. [`Dual::from_periodic`] refuses a triangulation whose
//! extension margin is smaller than that, so the cells of the originals are exact.
//!
//! Each face between an original `a` and an image of `b` is one edge, taken from the
//! canonical side (`a < b`, or `a = b` with a positive image shift) and looked up from the
//! other side by the opposite shift. A triangulator breaks cocircular ties (regular grids)
//! by position, and rounding in the ghost coordinates breaks exact cocircularity. So the
//! ghost copy of a cocircular quad can be cut along the other diagonal. Its zero-length face
//! is then seen from one side only. Such a face is dropped if its length is exactly zero,
//! and kept as a one-sided edge if it is at most [`ORPHAN_FACE_TOL`] `· r_ab`. Anything
//! longer is an error (the triangulation is not Delaunay).
//!
//! [`Dual::periodic_with`] runs the loop (grow the margin until it suffices) with any
//! triangulator.

use rayon::prelude::*;

use super::{
    compute_cells, face_data, validate_triangles, Adjacency, CellFace, Closure, Dual, Rect, NONE,
};
use crate::error::{check_finite, Error, Result};

/// Initial ghost margin of [`Dual::periodic_with`] in mean spacings `sqrt(area / n)`.
/// Random clouds of 1e4–1e6 points need about 3: four avoids a second triangulation.
pub const INITIAL_MARGIN: f64 = 4.0;

/// Largest ghost margin accepted, in periods (the ghost count grows with its square).
pub const MAX_MARGIN_PERIODS: f64 = 64.0;

/// Result of [`Dual::try_from_periodic`].
#[derive(Debug, Clone, PartialEq)]
pub enum PeriodicOutcome {
    /// The dual.
    Dual(Box<Dual>),
    /// The ghost margin is smaller than the triangulation needs.
    MarginTooSmall {
        /// The margin needed ([`PeriodicExtension::margin_needed`]).
        needed: f64,
    },
}

/// A face seen from one cell only (its other side's triangulation cut a cocircular quad
/// the other way, because ghost coordinates are rounded) is kept as a one-sided edge if it is
/// no longer than this fraction of `r_ab`; a longer one means an invalid triangulation.
pub const ORPHAN_FACE_TOL: f64 = 1e-9;

/// The face of `a` towards an image of `b` has no counterpart.
fn inconsistent(a: usize, b: usize) -> Error {
    Error::InvalidInput(format!(
        "periodic triangulation is inconsistent: the face of {a} towards an image of {b} \
         has no counterpart in the cell of {b} (not a Delaunay triangulation?)"
    ))
}

/// The originals followed by their ghost images within `margin` of the period rectangle.
#[derive(Debug, Clone, PartialEq)]
pub struct PeriodicExtension {
    /// Originals `0..n`, then ghosts.
    pub points: Vec<[f64; 2]>,
    /// `origin[j]`: the original that point `j` is an image of (`origin[a] = a` for `a < n`).
    pub origin: Vec<usize>,
    /// Number of originals.
    pub n: usize,
    /// The period rectangle.
    pub rect: Rect,
    /// The margin the ghosts cover.
    pub margin: f64,
}

/// Ghost images of `points` (in `[x0, x1) × [y0, y1)`) within `margin > 0` of `rect`.
///
/// # Errors
/// [`Error::InvalidInput`] for a bad rectangle or margin, or a point outside the period;
/// [`Error::NonFinite`]; [`Error::TooFewPoints`] for an empty set.
pub fn periodic_extension(
    points: &[[f64; 2]],
    rect: Rect,
    margin: f64,
) -> Result<PeriodicExtension> {
    rect.validate()?;
    if points.is_empty() {
        return Err(Error::TooFewPoints {
            what: "periodic Voronoi dual",
            n: 0,
            need: 1,
        });
    }
    check_finite(points)?;
    let cap = MAX_MARGIN_PERIODS * rect.width().max(rect.height());
    if !(margin.is_finite() && margin > 0.0 && margin <= cap) {
        return Err(Error::InvalidInput(format!(
            "periodic margin must be finite, positive and at most {MAX_MARGIN_PERIODS} periods \
             ({cap}), got {margin}"
        )));
    }
    if let Some(i) = points
        .iter()
        .position(|p| p[0] < rect.x0 || p[0] >= rect.x1 || p[1] < rect.y0 || p[1] >= rect.y1)
    {
        return Err(Error::InvalidInput(format!(
            "point {i} = {:?} lies outside the period [{}, {}) x [{}, {}); wrap the points into it",
            points[i], rect.x0, rect.x1, rect.y0, rect.y1
        )));
    }
    let (lx, ly) = (rect.width(), rect.height());
    #[allow(clippy::cast_possible_truncation)]
    let (kx, ky) = ((margin / lx).ceil() as i64, (margin / ly).ceil() as i64);
    let (gx0, gx1, gy0, gy1) = (
        rect.x0 - margin,
        rect.x1 + margin,
        rect.y0 - margin,
        rect.y1 + margin,
    );
    let mut ext = points.to_vec();
    let mut origin: Vec<usize> = (0..points.len()).collect();
    for i in -kx..=kx {
        for j in -ky..=ky {
            if i == 0 && j == 0 {
                continue;
            }
            #[allow(clippy::cast_precision_loss)]
            let (sx, sy) = (i as f64 * lx, j as f64 * ly);
            for (b, p) in points.iter().enumerate() {
                let q = [p[0] + sx, p[1] + sy];
                if q[0] >= gx0 && q[0] <= gx1 && q[1] >= gy0 && q[1] <= gy1 {
                    ext.push(q);
                    origin.push(b);
                }
            }
        }
    }
    Ok(PeriodicExtension {
        points: ext,
        origin,
        n: points.len(),
        rect,
        margin,
    })
}

impl PeriodicExtension {
    /// Integer image shift of point `j` relative to its original.
    fn shift(&self, j: usize) -> [i64; 2] {
        let (p, q) = (self.points[j], self.points[self.origin[j]]);
        #[allow(clippy::cast_possible_truncation)]
        [
            ((p[0] - q[0]) / self.rect.width()).round() as i64,
            ((p[1] - q[1]) / self.rect.height()).round() as i64,
        ]
    }

    /// The smallest margin for which the triangles touching an original are Delaunay
    /// triangles of the periodic tiling (see the module docs); `+∞` if an original lies on
    /// the hull of the extended set.
    ///
    /// # Errors
    /// Bad triangle indices or orientation ([`Error::InvalidInput`]).
    pub fn margin_needed(&self, triangles: &[[usize; 3]]) -> Result<f64> {
        validate_triangles(&self.points, triangles)?;
        let adj = Adjacency::build(self.n, triangles)?;
        Ok(self.needed_with(&adj, triangles))
    }

    fn needed_with(&self, adj: &Adjacency, triangles: &[[usize; 3]]) -> f64 {
        if (0..self.n).any(|a| adj.ptr[a] == adj.ptr[a + 1])
            || adj.left.par_iter().chain(&adj.right).any(|&v| v == NONE)
        {
            return f64::INFINITY;
        }
        let r = self.rect;
        triangles
            .par_iter()
            .filter(|t| t.iter().any(|&v| v < self.n))
            .map(|t| {
                let (c, rad) =
                    circumcircle(self.points[t[0]], self.points[t[1]], self.points[t[2]]);
                (r.x0 - (c[0] - rad))
                    .max(c[0] + rad - r.x1)
                    .max(r.y0 - (c[1] - rad))
                    .max(c[1] + rad - r.y1)
            })
            .reduce(|| 0.0, f64::max)
    }
}

/// Circumcentre and circumradius of a non-degenerate triangle (relative to `a`, so large
/// offsets do not cost precision).
fn circumcircle(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> ([f64; 2], f64) {
    let (bx, by) = (b[0] - a[0], b[1] - a[1]);
    let (cx, cy) = (c[0] - a[0], c[1] - a[1]);
    let d = 2.0 * (bx * cy - by * cx);
    let (b2, c2) = (bx * bx + by * by, cx * cx + cy * cy);
    let ux = (cy * b2 - by * c2) / d;
    let uy = (bx * c2 - cx * b2) / d;
    ([a[0] + ux, a[1] + uy], ux.hypot(uy))
}

impl Dual {
    /// The periodic dual of the originals of `ext` from the counter-clockwise Delaunay
    /// triangles of `ext.points` (only triangles touching an original are used).
    ///
    /// # Errors
    /// [`Error::InvalidInput`] if the triangulation is invalid, or if `ext.margin` is smaller
    /// than [`PeriodicExtension::margin_needed`] (grow the margin and triangulate again).
    pub fn from_periodic(ext: &PeriodicExtension, triangles: &[[usize; 3]]) -> Result<Dual> {
        match Dual::try_from_periodic(ext, triangles)? {
            PeriodicOutcome::Dual(d) => Ok(*d),
            PeriodicOutcome::MarginTooSmall { needed } => Err(Error::InvalidInput(format!(
                "periodic ghost margin {} is too small: the triangulation needs {needed}",
                ext.margin
            ))),
        }
    }

    /// As [`Dual::from_periodic`], but a margin that is too small is an outcome, not an
    /// error (the margin is checked once, without building the adjacency twice).
    ///
    /// # Errors
    /// [`Error::InvalidInput`] if the triangulation is invalid.
    pub fn try_from_periodic(
        ext: &PeriodicExtension,
        triangles: &[[usize; 3]],
    ) -> Result<PeriodicOutcome> {
        validate_triangles(&ext.points, triangles)?;
        let n = ext.n;
        let pts = &ext.points;
        let adj = Adjacency::build(n, triangles)?;
        let needed = ext.needed_with(&adj, triangles);
        if needed > ext.margin {
            return Ok(PeriodicOutcome::MarginTooSmall { needed });
        }
        let (m, r) = (ext.margin, ext.rect);
        let start = Rect::new(
            r.x0 - 2.0 * m,
            r.y0 - 2.0 * m,
            r.x1 + 2.0 * m,
            r.y1 + 2.0 * m,
        );
        let cells = compute_cells(pts, &adj, start);
        if let Some(a) = cells.walls.iter().position(|w| w[0] != 0.0 || w[1] != 0.0) {
            return Err(Error::InvalidInput(format!(
                "periodic cell {a} is not closed by its neighbours (triangulation not Delaunay?)"
            )));
        }
        // canonical slot: (a, b, s) with b > a, or b == a and s > 0 lexicographically
        let canonical = |a: usize, j: usize| {
            let b = ext.origin[j];
            b > a || (b == a && ext.shift(j) > [0, 0])
        };
        let mut slot_edge = vec![NONE; adj.nbr.len()];
        let mut dual = Dual {
            n,
            closure: Closure::Periodic(r),
            areas: cells.areas,
            edges: Vec::new(),
            face_lengths: Vec::new(),
            face_midpoints: Vec::new(),
            unit_vectors: Vec::new(),
            distances: Vec::new(),
            c: Vec::new(),
            wall_vectors: cells.walls,
            cell_ptr: Vec::new(),
            cell_faces: Vec::with_capacity(adj.nbr.len()),
        };
        let wrap = |m: [f64; 2]| {
            [
                r.x0 + (m[0] - r.x0).rem_euclid(r.width()),
                r.y0 + (m[1] - r.y0).rem_euclid(r.height()),
            ]
        };
        let push_face = |dual: &mut Dual, a: usize, j: usize, k: usize, flip: bool| {
            let (u, dist, mid, c) = face_data(pts[a], pts[j], cells.len[k], cells.mid[k]);
            let b = ext.origin[j];
            dual.edges.push(if flip { [b, a] } else { [a, b] });
            dual.face_lengths.push(cells.len[k]);
            dual.unit_vectors
                .push(if flip { [-u[0], -u[1]] } else { u });
            dual.distances.push(dist);
            dual.face_midpoints.push(wrap(mid));
            dual.c.push(c);
            dual.edges.len() - 1
        };
        for a in 0..n {
            for k in adj.ptr[a]..adj.ptr[a + 1] {
                if canonical(a, adj.nbr[k]) {
                    slot_edge[k] = push_face(&mut dual, a, adj.nbr[k], k, false);
                }
            }
        }
        let ncanonical = dual.edges.len();
        let mut seen = vec![false; ncanonical];
        let tiny = |k: usize, j: usize, a: usize| {
            let d = [pts[j][0] - pts[a][0], pts[j][1] - pts[a][1]];
            cells.len[k] <= ORPHAN_FACE_TOL * d[0].hypot(d[1])
        };
        let mut cell_ptr = Vec::with_capacity(n + 1);
        cell_ptr.push(0);
        for a in 0..n {
            for k in adj.ptr[a]..adj.ptr[a + 1] {
                let j = adj.nbr[k];
                if canonical(a, j) {
                    dual.cell_faces.push(CellFace {
                        edge: slot_edge[k],
                        reversed: false,
                    });
                    continue;
                }
                // the same face seen from b: its neighbour is the image of a at shift −s
                let (b, s) = (ext.origin[j], ext.shift(j));
                let kb = (adj.ptr[b]..adj.ptr[b + 1]).find(|&kb| {
                    let jb = adj.nbr[kb];
                    ext.origin[jb] == a && ext.shift(jb) == [-s[0], -s[1]]
                });
                if let Some(kb) = kb.filter(|&kb| slot_edge[kb] != NONE) {
                    seen[slot_edge[kb]] = true;
                    dual.cell_faces.push(CellFace {
                        edge: slot_edge[kb],
                        reversed: true,
                    });
                } else if cells.len[k] == 0.0 {
                    // a cocircular diagonal that the other side's triangulation cut the
                    // other way: no face on either side
                } else if tiny(k, j, a) {
                    let e = push_face(&mut dual, a, j, k, true);
                    dual.cell_faces.push(CellFace {
                        edge: e,
                        reversed: true,
                    });
                } else {
                    return Err(inconsistent(a, b));
                }
            }
            cell_ptr.push(dual.cell_faces.len());
        }
        for a in 0..n {
            for k in adj.ptr[a]..adj.ptr[a + 1] {
                let e = slot_edge[k];
                if e != NONE && !seen[e] && !tiny(k, adj.nbr[k], a) {
                    return Err(inconsistent(a, ext.origin[adj.nbr[k]]));
                }
            }
        }
        dual.cell_ptr = cell_ptr;
        Ok(PeriodicOutcome::Dual(Box::new(dual)))
    }

    /// The periodic dual, triangulating with `triangulate` (counter-clockwise triangles of
    /// the points it is given). The ghost margin starts at [`INITIAL_MARGIN`] mean spacings and grows until
    /// [`PeriodicExtension::margin_needed`] is met.
    ///
    /// # Errors
    /// Those of [`periodic_extension`], of `triangulate`, and [`Error::InvalidInput`] if ten
    /// rounds of growing the margin do not suffice.
    pub fn periodic_with<F>(points: &[[f64; 2]], rect: Rect, mut triangulate: F) -> Result<Dual>
    where
        F: FnMut(&[[f64; 2]]) -> Result<Vec<[usize; 3]>>,
    {
        rect.validate()?;
        #[allow(clippy::cast_precision_loss)]
        let mut m = INITIAL_MARGIN * (rect.area() / points.len().max(1) as f64).sqrt();
        for _ in 0..10 {
            let ext = periodic_extension(points, rect, m)?;
            let tri = triangulate(&ext.points)?;
            match Dual::try_from_periodic(&ext, &tri)? {
                PeriodicOutcome::Dual(d) => return Ok(*d),
                PeriodicOutcome::MarginTooSmall { needed } => {
                    m = if needed.is_finite() {
                        (2.0 * m).max(1.05 * needed)
                    } else {
                        2.0 * m
                    };
                }
            }
        }
        Err(Error::InvalidInput(format!(
            "periodic dual: no ghost margin up to {m} gives a closed triangulation"
        )))
    }
}
