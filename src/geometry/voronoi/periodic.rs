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
//! The margin is set per axis (`[m_x, m_y]`): in an elongated period rectangle the cells
//! are elongated too, and an isotropic margin would need images across thousands of periods
//! of the short side. [`Dual::periodic_with`] runs the loop (grow each axis's margin until
//! it suffices) with any triangulator, and refuses (with a clear error, before building
//! them) more than [`MAX_GHOSTS_PER_POINT`]` · n + `[`MAX_GHOSTS_EXTRA`] ghost images, so
//! that every input finishes in time proportional to its size. [`Dual::periodic`] runs it
//! with partdiff's own triangulation in an exact power-of-two frame
//! ([`crate::geometry::frame`]), so the result does not depend on the scale.

use rayon::prelude::*;

use super::{
    compute_cells, face_data, validate_triangles, Adjacency, CellFace, Closure, Dual, Rect, NONE,
};
use crate::error::{check_finite, Error, Result};
use crate::geometry::delaunay::Triangulation;
use crate::geometry::frame::Frame;

/// Initial ghost margin of [`Dual::periodic_with`] in mean spacings `sqrt(area / n)`.
/// Random clouds of 1e4–1e6 points need about 3: four avoids a second triangulation.
pub const INITIAL_MARGIN: f64 = 4.0;

/// Largest ghost margin accepted, in periods of the longer side.
pub const MAX_MARGIN_PERIODS: f64 = 64.0;

/// Ghost images allowed per original point (plus [`MAX_GHOSTS_EXTRA`]): random clouds
/// need a few percent of `n`, a single point about a hundred.
pub const MAX_GHOSTS_PER_POINT: usize = 64;

/// Ghost images allowed on top of [`MAX_GHOSTS_PER_POINT`]` · n`.
pub const MAX_GHOSTS_EXTRA: usize = 4096;

/// Result of [`Dual::try_from_periodic`].
#[derive(Debug, Clone, PartialEq)]
pub enum PeriodicOutcome {
    /// The dual.
    Dual(Box<Dual>),
    /// The ghost margin is smaller than the triangulation needs.
    MarginTooSmall {
        /// The margins needed along x and y ([`PeriodicExtension::margins_needed`]).
        needed: [f64; 2],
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
    /// The margins the ghosts cover along x and y.
    pub margins: [f64; 2],
}

/// Ghost images of `points` (in `[x0, x1) × [y0, y1)`) within `margin > 0` of `rect` on
/// every side ([`periodic_extension_xy`] with equal margins).
///
/// # Errors
/// As [`periodic_extension_xy`].
pub fn periodic_extension(
    points: &[[f64; 2]],
    rect: Rect,
    margin: f64,
) -> Result<PeriodicExtension> {
    periodic_extension_xy(points, rect, [margin, margin])
}

/// The number of ghosts [`periodic_extension_xy`] allows for `n` points.
#[must_use]
pub fn max_ghosts(n: usize) -> usize {
    MAX_GHOSTS_PER_POINT
        .saturating_mul(n)
        .saturating_add(MAX_GHOSTS_EXTRA)
}

/// Ghost images of `points` (in `[x0, x1) × [y0, y1)`) within `margins = [m_x, m_y]` of
/// `rect` (`m_x` beyond the left and right sides, `m_y` below and above).
///
/// # Errors
/// [`Error::InvalidInput`] for a bad rectangle or margin, a point outside the period, or
/// more than [`max_ghosts`] images (checked before any is made); [`Error::NonFinite`];
/// [`Error::TooFewPoints`] for an empty set.
pub fn periodic_extension_xy(
    points: &[[f64; 2]],
    rect: Rect,
    margins: [f64; 2],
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
    if let Some(&margin) = margins
        .iter()
        .find(|&&m| !(m.is_finite() && m > 0.0 && m <= cap))
    {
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
    let [mx, my] = margins;
    let (fx, fy) = ((mx / lx).ceil(), (my / ly).ceil());
    // images visited (an upper bound of the ghosts made), before any is made
    #[allow(clippy::cast_precision_loss)]
    let visited = (2.0 * fx + 1.0) * (2.0 * fy + 1.0) * points.len() as f64;
    let limit = max_ghosts(points.len());
    #[allow(clippy::cast_precision_loss)]
    if visited.is_nan() || visited > 4.0 * limit as f64 {
        return Err(too_many_ghosts(points.len(), rect, margins, visited, limit));
    }
    #[allow(clippy::cast_possible_truncation)]
    let (kx, ky) = (fx as i64, fy as i64);
    let (gx0, gx1, gy0, gy1) = (rect.x0 - mx, rect.x1 + mx, rect.y0 - my, rect.y1 + my);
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
    if ext.len() - points.len() > limit {
        #[allow(clippy::cast_precision_loss)]
        let made = (ext.len() - points.len()) as f64;
        return Err(too_many_ghosts(points.len(), rect, margins, made, limit));
    }
    Ok(PeriodicExtension {
        points: ext,
        origin,
        n: points.len(),
        rect,
        margins,
    })
}

/// The ghost images needed exceed [`max_ghosts`].
fn too_many_ghosts(n: usize, rect: Rect, margins: [f64; 2], ghosts: f64, limit: usize) -> Error {
    Error::InvalidInput(format!(
        "periodic Voronoi: closing the cells of {n} point(s) in the period box {rect} \
         ({} x {}) needs ghost images out to margins ({:e}, {:e}), about {ghosts:.3e} of \
         them (limit {limit}); the box is too elongated (or the points too few) for the \
         periodic closure",
        rect.width(),
        rect.height(),
        margins[0],
        margins[1]
    ))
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

    /// The margin covered on every side, `min(m_x, m_y)`.
    #[must_use]
    pub fn margin(&self) -> f64 {
        self.margins[0].min(self.margins[1])
    }

    /// The smallest margins `[m_x, m_y]` for which the triangles touching an original are
    /// Delaunay triangles of the periodic tiling (see the module docs); `+∞` if an
    /// original lies on the hull of the extended set.
    ///
    /// # Errors
    /// Bad triangle indices or orientation ([`Error::InvalidInput`]).
    pub fn margins_needed(&self, triangles: &[[usize; 3]]) -> Result<[f64; 2]> {
        validate_triangles(&self.points, triangles)?;
        let adj = Adjacency::build(self.n, triangles)?;
        Ok(self.needed_with(&adj, triangles))
    }

    /// The larger of [`PeriodicExtension::margins_needed`].
    ///
    /// # Errors
    /// As [`PeriodicExtension::margins_needed`].
    pub fn margin_needed(&self, triangles: &[[usize; 3]]) -> Result<f64> {
        let [x, y] = self.margins_needed(triangles)?;
        Ok(x.max(y))
    }

    fn needed_with(&self, adj: &Adjacency, triangles: &[[usize; 3]]) -> [f64; 2] {
        if (0..self.n).any(|a| adj.ptr[a] == adj.ptr[a + 1])
            || adj.left.par_iter().chain(&adj.right).any(|&v| v == NONE)
        {
            return [f64::INFINITY; 2];
        }
        let r = self.rect;
        triangles
            .par_iter()
            .filter(|t| t.iter().any(|&v| v < self.n))
            .map(|t| {
                let (c, rad) =
                    circumcircle(self.points[t[0]], self.points[t[1]], self.points[t[2]]);
                [
                    (r.x0 - (c[0] - rad)).max(c[0] + rad - r.x1),
                    (r.y0 - (c[1] - rad)).max(c[1] + rad - r.y1),
                ]
            })
            .reduce(|| [0.0; 2], |a, b| [a[0].max(b[0]), a[1].max(b[1])])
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
                "periodic ghost margins {:?} are too small: the triangulation needs {needed:?}",
                ext.margins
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
        if !(needed[0] <= ext.margins[0] && needed[1] <= ext.margins[1]) {
            return Ok(PeriodicOutcome::MarginTooSmall { needed });
        }
        let ([mx, my], r) = (ext.margins, ext.rect);
        let start = Rect::new(
            r.x0 - 2.0 * mx,
            r.y0 - 2.0 * my,
            r.x1 + 2.0 * mx,
            r.y1 + 2.0 * my,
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
                    // both cells measure the face: they must agree (rounded ghost
                    // coordinates can make them differ when points are far closer
                    // together than the period; the dual would not close)
                    let (la, lb) = (cells.len[k], cells.len[kb]);
                    let d = [pts[j][0] - pts[a][0], pts[j][1] - pts[a][1]];
                    let tol = ORPHAN_FACE_TOL * (d[0].hypot(d[1]) + la.max(lb));
                    if (la - lb).abs() > tol {
                        return Err(Error::InvalidInput(format!(
                            "periodic Voronoi: the cells of points {} and {} measure their \
                             shared face as {la:e} and {lb:e}: the points are too close \
                             together relative to the period for double precision (the \
                             rounding of the periodic images decides the faces)",
                            a.min(b),
                            a.max(b)
                        )));
                    }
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
    /// the points it is given). The ghost margins start at [`INITIAL_MARGIN`] mean spacings
    /// and each axis grows until [`PeriodicExtension::margins_needed`] is met.
    ///
    /// # Errors
    /// Those of [`periodic_extension_xy`] (among them: more than [`max_ghosts`] images
    /// needed), of `triangulate` (duplicate indices of ghosts are mapped to the originals),
    /// and [`Error::InvalidInput`] if ten rounds of growing the margins do not suffice.
    pub fn periodic_with<F>(points: &[[f64; 2]], rect: Rect, mut triangulate: F) -> Result<Dual>
    where
        F: FnMut(&[[f64; 2]]) -> Result<Vec<[usize; 3]>>,
    {
        rect.validate()?;
        #[allow(clippy::cast_precision_loss)]
        let m0 = INITIAL_MARGIN * (rect.area() / points.len().max(1) as f64).sqrt();
        // in an elongated box, start with a few periods of the short side (the first
        // triangulation then tells how far the cells really reach)
        let mut m = [m0.min(4.0 * rect.width()), m0.min(4.0 * rect.height())];
        for _ in 0..10 {
            let ext = periodic_extension_xy(points, rect, m)?;
            let tri = triangulate(&ext.points).map_err(|e| ghost_error(e, &ext))?;
            match Dual::try_from_periodic(&ext, &tri)? {
                PeriodicOutcome::Dual(d) => return Ok(*d),
                PeriodicOutcome::MarginTooSmall { needed } => {
                    let cap = MAX_MARGIN_PERIODS * rect.width().max(rect.height());
                    for k in 0..2 {
                        if needed[k].is_nan() || needed[k] > m[k] {
                            m[k] = if needed[k].is_finite() {
                                (2.0 * m[k]).max(1.05 * needed[k])
                            } else {
                                2.0 * m[k]
                            }
                            .min(cap);
                        }
                    }
                }
            }
        }
        Err(Error::InvalidInput(format!(
            "periodic dual: no ghost margins up to {m:?} give a closed triangulation"
        )))
    }

    /// The periodic dual of `points` in the period `rect` with partdiff's Delaunay
    /// triangulation ([`Dual::periodic_with`]), computed in an exact power-of-two frame so
    /// that any scale works alike.
    ///
    /// # Errors
    /// As [`Dual::periodic_with`]; [`Error::InvalidInput`] also for coordinates that the
    /// exact predicates cannot resolve ([`crate::geometry::frame`]) and for cell areas or
    /// lengths outside the range of normal floating-point numbers.
    pub fn periodic(points: &[[f64; 2]], rect: Rect) -> Result<Dual> {
        rect.validate()?;
        check_finite(points)?;
        let frame = Frame::for_predicates(points, &[rect.x0, rect.y0, rect.x1, rect.y1], "points")?;
        let f = |x: f64| frame.to_frame(x);
        // positions relative to the period's corner: the ghost images `q + k L` are then
        // formed from numbers of the size of the period, and the cells tile it to
        // round-off of the period (a period of 1e-6 at x ≈ 1 would otherwise be resolved
        // only to ulp(1) / 1e-6 ≈ 1e-10). `x − x0` is exact for the points of a period
        // that does not straddle far across the origin (Sterbenz), and as accurate as
        // `x` itself otherwise; a point that rounds onto the far side is its own image
        // on the near side.
        let (o, size) = (
            [f(rect.x0), f(rect.y0)],
            [f(rect.x1) - f(rect.x0), f(rect.y1) - f(rect.y0)],
        );
        let local: Vec<[f64; 2]> = points
            .iter()
            .map(|&p| {
                let q = frame.point(p);
                std::array::from_fn(|k| {
                    let t = q[k] - o[k];
                    if t >= size[k] {
                        t - size[k]
                    } else {
                        t
                    }
                })
            })
            .collect();
        let r = Rect::new(0.0, 0.0, size[0], size[1]);
        let mut dual = Dual::periodic_with(&local, r, |p| Ok(Triangulation::new(p)?.triangles))?;
        for m in &mut dual.face_midpoints {
            *m = [m[0] + o[0], m[1] + o[1]];
        }
        dual.closure = Closure::Periodic(rect);
        dual.unscale(frame)?;
        Ok(dual)
    }
}

/// A triangulation error on an extended point set, with ghost indices replaced by their
/// originals.
fn ghost_error(e: Error, ext: &PeriodicExtension) -> Error {
    match e {
        Error::Duplicate { first, second } => {
            let (a, b) = (ext.origin[first], ext.origin[second]);
            Error::InvalidInput(format!(
                "points {} and {} coincide modulo the period {} (an image of one falls on \
                 the other)",
                a.min(b),
                a.max(b),
                ext.rect
            ))
        }
        other => other,
    }
}
