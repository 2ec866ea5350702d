//! The Voronoi dual of a 2D Delaunay triangulation (docs/definitions.md §2, document §5.1).
//!
//! For every particle `a` the cell area `V_a`, and for every Delaunay edge `a–b`:
//!
//! * `A_ab`: the length of the Voronoi face shared by the cells of `a` and `b`;
//! * the face midpoint `x̄_ab` (in 2D the face is a segment, so its midpoint is its centre of
//!   mass, which is what the document's `c_ab` needs);
//! * `u_ab = (r_b − r_a)/r_ab`, the unit vector from `a` to `b`, and the distance `r_ab`;
//! * `c_ab = x̄_ab − (r_a + r_b)/2`, from the midpoint of `a–b` to the face midpoint.
//!
//! # Construction
//!
//! **Box closure** (module `faces`): every face is read off its Delaunay edge `a → b` (`a < b`).
//! The face lies on the bisector `x(t) = (r_a + r_b)/2 + t J(r_b − r_a)` between the
//! circumcentres of the two triangles of the edge, at `t(c) = e·(e − d) / (2 d × e)`
//! (`d = r_b − r_a`, `e = r_c − r_a`, `c` the third vertex; `±∞` on the hull). The box face
//! is that segment clipped to the box, so `A_ab = (t₁ − t₀) r_ab` and the face midpoint is
//! at `t̄ = (t₀ + t₁)/2`. A cell with no clipped face lies inside the box and
//! `V_a = Σ_b A_ab r_ab / 4`; the few cells along the box are clipped as polygons for their
//! area and wall vector. [`Dual::from_triangulation`] takes the edges and both third
//! vertices straight from the triangle/neighbour arrays; [`Dual::from_box`] (triangles
//! only) builds a vertex adjacency first.
//!
//! **Periodic closure** and the reference construction of the tests: the cell of `a` is
//! computed by clipping a starting rectangle with the half-planes
//! `{x : (x − r_a)·(r_b − r_a) ≤ r_ab²/2}` of the bisectors with its Delaunay neighbours
//! (module `clip`). The Voronoi cell is exactly this intersection because every Voronoi neighbour
//! is a Delaunay neighbour. Each polygon edge is tagged by the neighbour whose bisector made
//! it, so `A_ab` and `x̄_ab` are read off the clipped polygon of the lower-indexed end of the
//! edge (one side only, so `A_ab = A_ba` exactly). The work is in local coordinates
//! `x − r_a` and runs in parallel over cells.
//!
//! Exactly cocircular quadrilaterals (every square of a regular grid) have a Delaunay
//! diagonal whose Voronoi face is a single point. This is decided with the exact `incircle`
//! predicate on the two triangles of the edge. Such an edge gets `A_ab = 0` exactly, and its
//! half-plane is skipped: in exact arithmetic it passes through a vertex of the cell and cuts
//! nothing.
//!
//! # Closures
//!
//! * **Box** ([`Dual::from_box`]): cells are clipped to a rectangle holding every point. Box
//!   walls are not faces. A face that the box clips away entirely keeps its Delaunay edge,
//!   with `A_ab = 0`. For each cell, `wall_vectors[a] = Σ_walls ℓ n` (length × outward unit
//!   normal of the wall pieces of the cell) closes the polygon:
//!   `Σ_b A_ab u_ab + wall_vectors[a] = 0` for every cell (it is zero for interior cells).
//! * **Periodic** ([`Dual::from_periodic`], module [`periodic`]): ghost images of the points
//!   within a margin around the period rectangle are triangulated together with the
//!   originals. Cells of the originals are read off, and each face between `a` and an
//!   image of `b` becomes one edge `(a, b)` with `u_ab`, `r_ab` taken to that image. That is
//!   the minimum image whenever cells are smaller than half the period. For very few points
//!   the same pair can appear as several edges (different images), or as a self-edge `(a, a)`.
//!
//! Faces of zero length report `c_ab = 0` and the midpoint of `a–b` as their midpoint.
//!
//! # Volume derivatives (document §5.1)
//!
//! The face between `a` and `b` is `{x : |x − r_a| = |x − r_b|}`. Moving `r_b` by `δ` moves
//! its points along the outward normal `u_ab` of cell `a` by `(r_b − x)·δ / r_ab`.
//! Integrating over the face:
//!
//! ```text
//!   ∂V_a/∂r_b = (1/r_ab) ∫_face (r_b − x) dS = A_ab (u_ab/2 − c_ab/r_ab)        (b ≠ a)
//!   ∂V_a/∂r_a = Σ_b A_ab (u_ab/2 + c_ab/r_ab) = −Σ_{b≠a} ∂V_b/∂r_a
//! ```
//!
//! This is the document's sign (its `R_ij` is `r_ab`, docs/definitions.md §9). Box walls do not move, so the
//! same formulas hold for clipped cells, with `A_ab` and `c_ab` of the clipped face. The
//! derivatives are checked against central finite differences of the cell areas in the
//! tests. [`Dual::volume_gradient`] returns them as two CSR matrices (x and y components,
//! row `a` = volume, column `b` = moved particle). Each column sums to zero, because the
//! total area is fixed.

pub(crate) mod clip;
pub mod diagram;
mod faces;
pub mod free_surface;
pub mod periodic;
pub(crate) mod stencil;

use crate::linalg::sparse::split_at_bounds;
use rayon::prelude::*;
use robust::{incircle, orient2d, Coord};

use crate::error::{check_finite, Error, Result};
use crate::geometry::delaunay::Triangulation;
use crate::geometry::frame::Frame;
use crate::linalg::sparse::Csr;
use clip::{Polygon, WALL};

pub use periodic::{
    max_ghosts, periodic_extension, periodic_extension_xy, PeriodicExtension, PeriodicOutcome,
};

/// An axis-aligned rectangle `[x0, x1] × [y0, y1]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    /// Lower x.
    pub x0: f64,
    /// Lower y.
    pub y0: f64,
    /// Upper x.
    pub x1: f64,
    /// Upper y.
    pub y1: f64,
}

impl Rect {
    /// `[x0, x1] × [y0, y1]`.
    #[must_use]
    pub fn new(x0: f64, y0: f64, x1: f64, y1: f64) -> Self {
        Self { x0, y0, x1, y1 }
    }

    /// Width `x1 − x0`.
    #[must_use]
    pub fn width(&self) -> f64 {
        self.x1 - self.x0
    }

    /// Height `y1 − y0`.
    #[must_use]
    pub fn height(&self) -> f64 {
        self.y1 - self.y0
    }

    /// Area.
    #[must_use]
    pub fn area(&self) -> f64 {
        self.width() * self.height()
    }

    /// Finite corners with `x1 > x0` and `y1 > y0`.
    pub fn validate(&self) -> Result<()> {
        let ok = [self.x0, self.y0, self.x1, self.y1]
            .iter()
            .all(|c| c.is_finite())
            && self.x1 > self.x0
            && self.y1 > self.y0;
        if ok {
            Ok(())
        } else {
            Err(Error::InvalidInput(format!(
                "box must be (x0, y0, x1, y1) with finite x1 > x0 and y1 > y0, got {self}"
            )))
        }
    }
}

impl std::fmt::Display for Rect {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "({}, {}, {}, {})", self.x0, self.y0, self.x1, self.y1)
    }
}

/// How the unbounded hull cells are closed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Closure {
    /// Cells clipped to this rectangle.
    Box(Rect),
    /// Periodic with this period rectangle (points in `[x0, x1) × [y0, y1)`).
    Periodic(Rect),
}

/// One face of a cell, as seen from the cell: the edge index and whether the cell is the
/// edge's second end (then `u` points the other way).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CellFace {
    /// Index into the edge arrays.
    pub edge: usize,
    /// `true` if the cell is `edges[edge][1]`.
    pub reversed: bool,
}

/// A face seen from cell `a`: the other particle `b`, `A_ab`, `u_ab` (pointing from `a` to
/// `b`), `r_ab` and `c_ab`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaceView {
    /// The neighbour.
    pub b: usize,
    /// Face length `A_ab`.
    pub length: f64,
    /// Unit vector from `a` to (the image of) `b`.
    pub u: [f64; 2],
    /// Distance `r_ab`.
    pub r: f64,
    /// Face midpoint minus the midpoint of `a–b`.
    pub c: [f64; 2],
}

/// The Voronoi dual: cells, faces and the data of docs/definitions.md §2 (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Dual {
    /// Number of particles (cells).
    pub n: usize,
    /// The closure used.
    pub closure: Closure,
    /// Cell areas `V_a`, `(n,)`.
    pub areas: Vec<f64>,
    /// Delaunay edges `[a, b]`, `a ≤ b`, grouped by `a` (each face once).
    pub edges: Vec<[usize; 2]>,
    /// Face lengths `A_ab` (0 for cocircular diagonals and faces clipped away).
    pub face_lengths: Vec<f64>,
    /// Face midpoints (periodic: wrapped into the period rectangle).
    pub face_midpoints: Vec<[f64; 2]>,
    /// `u_ab`, unit vector from `a` to `b` (periodic: to the image of `b`).
    pub unit_vectors: Vec<[f64; 2]>,
    /// `r_ab`.
    pub distances: Vec<f64>,
    /// `c_ab` = face midpoint − midpoint of `a–b`.
    pub c: Vec<[f64; 2]>,
    /// Per cell, Σ over its box-wall pieces of length × outward normal (zero off the walls
    /// and in the periodic closure).
    pub wall_vectors: Vec<[f64; 2]>,
    /// Faces of cell `a` are `cell_faces[cell_ptr[a]..cell_ptr[a + 1]]`.
    pub cell_ptr: Vec<usize>,
    /// See [`CellFace`].
    pub cell_faces: Vec<CellFace>,
}

/// Every point lies in `rect`, boundary included (a NaN coordinate does not).
/// The faces of every cell as the transpose of the edge list: each edge `[a, b]` is a
/// face of cell `a` and (reversed) of cell `b`; `cell_ptr` counts them per cell. Filled
/// in edge order, so each cell's faces come sorted by `(edge, reversed)`.
pub(crate) fn cells_of_edges(cell_ptr: &[usize], edges: &[[usize; 2]]) -> Vec<CellFace> {
    let mut next = cell_ptr[..cell_ptr.len() - 1].to_vec();
    let mut cell_faces = vec![
        CellFace {
            edge: 0,
            reversed: false
        };
        cell_ptr[cell_ptr.len() - 1]
    ];
    for (e, &[a, b]) in edges.iter().enumerate() {
        cell_faces[next[a]] = CellFace {
            edge: e,
            reversed: false,
        };
        next[a] += 1;
        cell_faces[next[b]] = CellFace {
            edge: e,
            reversed: true,
        };
        next[b] += 1;
    }
    cell_faces
}

pub(crate) fn check_inside(points: &[[f64; 2]], rect: Rect) -> Result<()> {
    match points
        .iter()
        .position(|p| !(p[0] >= rect.x0 && p[0] <= rect.x1 && p[1] >= rect.y0 && p[1] <= rect.y1))
    {
        Some(i) => Err(Error::InvalidInput(format!(
            "point {i} = {:?} lies outside the box {rect}",
            points[i]
        ))),
        None => Ok(()),
    }
}

/// A cell area or face length that is not a normal floating-point number in input units.
/// Error for a clipped cell whose computed area is negative: the box dual clips each
/// cell along the box out of the box's rectangle, so a vertex carries an error of about
/// `ε` times the box's size; a sliver cell thinner than that (a cluster of points
/// `1e-26` wide in a unit box) has no correct digit, and a negative area is the one case
/// that proves it.
fn check_clipped_areas(dual: &Dual) -> Result<()> {
    match dual.areas.iter().position(|&v| v < 0.0) {
        None => Ok(()),
        Some(a) => Err(Error::AtPoint {
            index: a,
            template: format!(
                "the clipped Voronoi cell of point {{}} has a computed area {:e} < 0: it is \
                 thinner than the round-off of clipping it out of the box (about 1e-16 \
                 times the box's size), so the points are clustered far below the scale of \
                 the box; use a box of the size of the cloud, or rescale the cluster",
                dual.areas[a]
            ),
        }),
    }
}

fn unrepresentable(what: &str, value: f64) -> Error {
    Error::InvalidInput(format!(
        "{what} would be {value:e}, outside the range of normal double-precision \
         numbers: the points (or the box) are too small or too large to represent their \
         Voronoi cells; rescale them"
    ))
}

/// [`Frame::for_box`]: the frame, the points in it (`None` for the identity) and the
/// rectangle in it.
type BoxFrame = (Frame, Option<Vec<[f64; 2]>>, Rect);

impl Frame {
    /// The predicate frame of `points` and the corners of `rect`, with the points and the
    /// rectangle in it (`None`: the identity, nothing copied).
    fn for_box(points: &[[f64; 2]], rect: Rect) -> Result<BoxFrame> {
        let frame = Frame::for_predicates(points, &[rect.x0, rect.y0, rect.x1, rect.y1], "points")?;
        if frame.is_identity() {
            return Ok((frame, None, rect));
        }
        let f = |x: f64| frame.to_frame(x);
        Ok((
            frame,
            Some(frame.points(points)),
            Rect::new(f(rect.x0), f(rect.y0), f(rect.x1), f(rect.y1)),
        ))
    }
}

/// "No vertex" in [`Adjacency`].
pub(crate) const NONE: usize = usize::MAX;

/// Vertex adjacency of a triangulation for the vertices `0..nv`: sorted neighbours, and for
/// each directed edge `a → b` the third vertex of the triangle on its left and on its right.
#[derive(Debug, Default)]
pub(crate) struct Adjacency {
    pub(crate) ptr: Vec<usize>,
    pub(crate) nbr: Vec<usize>,
    pub(crate) left: Vec<usize>,
    pub(crate) right: Vec<usize>,
}

/// Vertices per parallel work item.
const CHUNK: usize = 512;

impl Adjacency {
    /// Slot of neighbour `b` in the list of `a`.
    #[cfg(test)]
    pub(crate) fn slot(&self, a: usize, b: usize) -> Option<usize> {
        let lo = self.ptr[a];
        self.nbr[lo..self.ptr[a + 1]]
            .binary_search(&b)
            .ok()
            .map(|k| lo + k)
    }

    /// Build for vertices `0..nv` from counter-clockwise triangles.
    ///
    /// Each triangle `(a, j, k)` around `a` (rotated so `a` comes first) gives the
    /// directed edge `a → j` with `k` on its left and `a → k` with `j` on its right. Slot
    /// counts are computed first, so the arrays are written in place, in parallel, without
    /// sorting more than each vertex's own few slots.
    pub(crate) fn build(nv: usize, triangles: &[[usize; 3]]) -> Result<Self> {
        // vertex -> incident triangles (only vertices < nv)
        let mut count = vec![0usize; nv + 1];
        for t in triangles {
            for &v in t {
                if v < nv {
                    count[v + 1] += 1;
                }
            }
        }
        for v in 0..nv {
            count[v + 1] += count[v];
        }
        // fan[count[a]..count[a + 1]]: (next, prev) of `a` in each incident triangle
        let mut next = count.clone();
        let mut fan = vec![(0usize, 0usize); count[nv]];
        for t in triangles {
            for i in 0..3 {
                let v = t[i];
                if v < nv {
                    fan[next[v]] = (t[(i + 1) % 3], t[(i + 2) % 3]);
                    next[v] += 1;
                }
            }
        }
        drop(next);
        // pass 1: number of distinct neighbours (next ends, plus prev ends that are no next end)
        let deg: Vec<usize> = (0..nv)
            .into_par_iter()
            .map(|a| {
                let f = &fan[count[a]..count[a + 1]];
                let mut extra = 0;
                for (x, &(j, k)) in f.iter().enumerate() {
                    if f[..x].iter().any(|&(jj, kk)| jj == j || kk == k) {
                        return Err(Error::InvalidInput(format!(
                            "triangles are not a valid triangulation: two triangles share a \
                             side of an edge at vertex {a} (towards {j} or {k})"
                        )));
                    }
                    if !f.iter().any(|&(jj, _)| jj == k) {
                        extra += 1;
                    }
                }
                Ok(f.len() + extra)
            })
            .collect::<Result<_>>()?;
        let mut ptr = Vec::with_capacity(nv + 1);
        ptr.push(0);
        for d in &deg {
            ptr.push(ptr.last().unwrap() + d);
        }
        let total = ptr[nv];
        let (mut nbr, mut left, mut right) =
            (vec![NONE; total], vec![NONE; total], vec![NONE; total]);
        // pass 2: fill each chunk of vertices in its own slice
        let bounds: Vec<usize> = (0..=nv.div_ceil(CHUNK))
            .map(|c| ptr[(c * CHUNK).min(nv)])
            .collect();
        let parts = split3(&mut nbr, &mut left, &mut right, &bounds);
        parts
            .into_par_iter()
            .enumerate()
            .for_each(|(c, (nb, le, ri))| {
                let base = bounds[c];
                for a in c * CHUNK..((c + 1) * CHUNK).min(nv) {
                    let (s0, s1) = (ptr[a] - base, ptr[a + 1] - base);
                    let f = &fan[count[a]..count[a + 1]];
                    for (x, &(j, k)) in f.iter().enumerate() {
                        nb[s0 + x] = j;
                        le[s0 + x] = k;
                    }
                    let mut end = s0 + f.len();
                    for &(j, k) in f {
                        match nb[s0..end].iter().position(|&b| b == k) {
                            Some(y) => ri[s0 + y] = j,
                            None => {
                                nb[end] = k;
                                ri[end] = j;
                                end += 1;
                            }
                        }
                    }
                    debug_assert_eq!(end, s1);
                    // insertion sort of the vertex's slots by neighbour
                    for y in s0 + 1..s1 {
                        let mut z = y;
                        while z > s0 && nb[z - 1] > nb[z] {
                            nb.swap(z - 1, z);
                            le.swap(z - 1, z);
                            ri.swap(z - 1, z);
                            z -= 1;
                        }
                    }
                }
            });
        Ok(Adjacency {
            ptr,
            nbr,
            left,
            right,
        })
    }
}

/// Three mutable slices of the same layout, split at `bounds` (`bounds[0] = 0`, last = len).
type Parts3<'a> = Vec<(&'a mut [usize], &'a mut [usize], &'a mut [usize])>;

fn split3<'a>(
    mut x: &'a mut [usize],
    mut y: &'a mut [usize],
    mut z: &'a mut [usize],
    bounds: &[usize],
) -> Parts3<'a> {
    let mut out = Vec::with_capacity(bounds.len().saturating_sub(1));
    for w in bounds.windows(2) {
        let l = w[1] - w[0];
        let (xa, xb) = std::mem::take(&mut x).split_at_mut(l);
        let (ya, yb) = std::mem::take(&mut y).split_at_mut(l);
        let (za, zb) = std::mem::take(&mut z).split_at_mut(l);
        out.push((xa, ya, za));
        (x, y, z) = (xb, yb, zb);
    }
    out
}

/// Check triangle indices (`< npoints`) and strict counter-clockwise orientation.
pub(crate) fn validate_triangles(points: &[[f64; 2]], triangles: &[[usize; 3]]) -> Result<()> {
    if triangles.is_empty() {
        return Err(Error::InvalidInput(
            "the triangulation has no triangles".into(),
        ));
    }
    let bad = triangles.par_iter().enumerate().find_first(|(_, t)| {
        t.iter().any(|&v| v >= points.len())
            || orient2d(
                coord(points[t[0]]),
                coord(points[t[1]]),
                coord(points[t[2]]),
            ) <= 0.0
    });
    match bad {
        None => Ok(()),
        Some((i, t)) if t.iter().any(|&v| v >= points.len()) => Err(Error::InvalidInput(format!(
            "triangle {i} = {t:?} has a vertex index out of range (there are {} points)",
            points.len()
        ))),
        Some((i, t)) => Err(Error::InvalidInput(format!(
            "triangle {i} = {t:?} is not counter-clockwise (or is degenerate)"
        ))),
    }
}

#[inline]
pub(crate) fn coord(p: [f64; 2]) -> Coord<f64> {
    Coord { x: p[0], y: p[1] }
}

/// Per-cell output of [`compute_cells`], concatenated over cells; slot arrays follow the
/// adjacency slots.
#[derive(Debug, Default)]
pub(crate) struct Cells {
    pub(crate) areas: Vec<f64>,
    pub(crate) walls: Vec<[f64; 2]>,
    /// Face length per adjacency slot.
    pub(crate) len: Vec<f64>,
    /// Face midpoint per slot, relative to the cell's particle (so `c_ab` keeps its
    /// precision for clouds far from the origin).
    pub(crate) mid: Vec<[f64; 2]>,
}

/// Clip the cells of vertices `0..adj.ptr.len() - 1` out of `start` (absolute coordinates).
pub(crate) fn compute_cells(points: &[[f64; 2]], adj: &Adjacency, start: Rect) -> Cells {
    let nc = adj.ptr.len() - 1;
    let ns = adj.nbr.len();
    let mut out = Cells {
        areas: vec![0.0; nc],
        walls: vec![[0.0; 2]; nc],
        len: vec![0.0; ns],
        mid: vec![[0.0; 2]; ns],
    };
    let bounds: Vec<usize> = (0..=nc.div_ceil(CHUNK))
        .map(|c| adj.ptr[(c * CHUNK).min(nc)])
        .collect();
    let lens = split_at_bounds(&mut out.len, &bounds);
    let mids = split_at_bounds(&mut out.mid, &bounds);
    out.areas
        .par_chunks_mut(CHUNK)
        .zip(out.walls.par_chunks_mut(CHUNK))
        .zip(lens.into_par_iter().zip(mids))
        .enumerate()
        .for_each(|(c, ((areas, walls), (lens, mids)))| {
            let mut poly = Polygon::default();
            let base = bounds[c];
            for (x, a) in (c * CHUNK..((c + 1) * CHUNK).min(nc)).enumerate() {
                let pa = points[a];
                let (s0, s1) = (adj.ptr[a], adj.ptr[a + 1]);
                poly.reset_rect(
                    start.x0 - pa[0],
                    start.y0 - pa[1],
                    start.x1 - pa[0],
                    start.y1 - pa[1],
                );
                for k in s0..s1 {
                    let b = adj.nbr[k];
                    let (l, r) = (adj.left[k], adj.right[k]);
                    if l != NONE
                        && r != NONE
                        && incircle(
                            coord(pa),
                            coord(points[b]),
                            coord(points[l]),
                            coord(points[r]),
                        ) == 0.0
                    {
                        continue; // cocircular diagonal: its face is a point
                    }
                    let pb = points[b];
                    poly.clip_towards(pa, pb, k - s0);
                }
                let (len, mid) = (
                    &mut lens[s0 - base..s1 - base],
                    &mut mids[s0 - base..s1 - base],
                );
                let mut wall = [0.0; 2];
                for i in 0..poly.v.len() {
                    let (p, q) = poly.edge(i);
                    let e = [q[0] - p[0], q[1] - p[1]];
                    if poly.tag[i] == WALL {
                        wall[0] += e[1];
                        wall[1] -= e[0];
                    } else {
                        let l = (e[0] * e[0] + e[1] * e[1]).sqrt();
                        let k = poly.tag[i];
                        len[k] += l;
                        mid[k][0] += 0.5 * l * (p[0] + q[0]);
                        mid[k][1] += 0.5 * l * (p[1] + q[1]);
                    }
                }
                for (l, m) in len.iter().zip(mid.iter_mut()) {
                    if *l > 0.0 {
                        *m = [m[0] / l, m[1] / l];
                    }
                }
                areas[x] = poly.area();
                walls[x] = wall;
            }
        });
    out
}

/// `(u, r, mid, c)` of a face between `pa` and `pb` with length `len` and midpoint
/// `pa + mid_local` (ignored when `len == 0`). `c` is formed in local coordinates.
pub(crate) fn face_data(
    pa: [f64; 2],
    pb: [f64; 2],
    len: f64,
    mid_local: [f64; 2],
) -> ([f64; 2], f64, [f64; 2], [f64; 2]) {
    let d = [pb[0] - pa[0], pb[1] - pa[1]];
    let r = (d[0] * d[0] + d[1] * d[1]).sqrt();
    let u = [d[0] / r, d[1] / r];
    if len > 0.0 {
        let mid = [pa[0] + mid_local[0], pa[1] + mid_local[1]];
        (
            u,
            r,
            mid,
            [mid_local[0] - 0.5 * d[0], mid_local[1] - 0.5 * d[1]],
        )
    } else {
        (u, r, [pa[0] + 0.5 * d[0], pa[1] + 0.5 * d[1]], [0.0, 0.0])
    }
}

impl Dual {
    /// The dual with cells clipped to `rect` (docs/definitions.md §2, "box" closure).
    ///
    /// `triangles` must be the counter-clockwise Delaunay triangles of `points` (every point
    /// in at least one of them), and every point must lie in `rect` (boundary included).
    ///
    /// # Errors
    /// [`Error::InvalidInput`] for a bad rectangle, a point outside it, a bad triangle index
    /// or orientation, or a point in no triangle; [`Error::NonFinite`],
    /// [`Error::TooFewPoints`].
    pub fn from_box(points: &[[f64; 2]], triangles: &[[usize; 3]], rect: Rect) -> Result<Dual> {
        rect.validate()?;
        if points.len() < 3 {
            return Err(Error::TooFewPoints {
                what: "Voronoi dual",
                n: points.len(),
                need: 3,
            });
        }
        check_finite(points)?;
        if let Some(i) = points
            .iter()
            .position(|p| p[0] < rect.x0 || p[0] > rect.x1 || p[1] < rect.y0 || p[1] > rect.y1)
        {
            return Err(Error::InvalidInput(format!(
                "point {i} = {:?} lies outside the box {rect}",
                points[i]
            )));
        }
        let (frame, scaled, r) = Frame::for_box(points, rect)?;
        let pts = scaled.as_deref().unwrap_or(points);
        validate_triangles(pts, triangles)?;
        let n = points.len();
        if u32::try_from(n).is_err() {
            return Err(Error::InvalidInput(format!(
                "the box dual supports up to 2^32 - 1 points, got {n}"
            )));
        }
        let adj = Adjacency::build(n, triangles)?;
        if let Some(a) = (0..n).find(|&a| adj.ptr[a] == adj.ptr[a + 1]) {
            return Err(Error::InvalidInput(format!(
                "point {a} belongs to no triangle"
            )));
        }
        let mut dual = faces::box_dual(pts, faces::EdgeList::from_adjacency(pts, &adj), r);
        check_clipped_areas(&dual)?;
        dual.closure = Closure::Box(rect);
        dual.unscale(frame)?;
        Ok(dual)
    }

    /// [`Dual::from_box`] straight from a [`Triangulation`] of points inside `rect`: the
    /// edges come from its neighbour arrays, so no adjacency is built.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] for a bad rectangle, a point outside it, or merged
    /// duplicate points (they belong to no triangle).
    pub fn from_triangulation(tri: &Triangulation, rect: Rect) -> Result<Dual> {
        rect.validate()?;
        let points = &tri.points[..];
        check_inside(points, rect)?;
        if let Some(i) = tri.merged.iter().enumerate().position(|(i, &m)| m != i) {
            return Err(Error::InvalidInput(format!(
                "point {i} duplicates point {} and belongs to no triangle",
                tri.merged[i]
            )));
        }
        let (frame, scaled, r) = Frame::for_box(points, rect)?;
        let pts = scaled.as_deref().unwrap_or(points);
        let el = faces::EdgeList::from_neighbors(pts, &tri.triangles, &tri.neighbors);
        let mut dual = faces::box_dual(pts, el, r);
        check_clipped_areas(&dual)?;
        dual.closure = Closure::Box(rect);
        dual.unscale(frame)?;
        Ok(dual)
    }

    /// Map a dual computed in `frame` back to input units: areas by `2^-2k`, lengths,
    /// positions and vectors by `2^-k` (exact), unit vectors unchanged.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] naming the cell or face whose area or length leaves the
    /// range of normal floating-point numbers (it would be 0, subnormal or infinite).
    pub(crate) fn unscale(&mut self, frame: Frame) -> Result<()> {
        if frame.is_identity() {
            return Ok(());
        }
        let ok = |f: f64, x: f64| f == 0.0 || (x.is_finite() && x.abs() >= f64::MIN_POSITIVE);
        for (a, v) in self.areas.iter_mut().enumerate() {
            let x = frame.area(*v);
            if !ok(*v, x) {
                return Err(Error::AtPoint {
                    index: a,
                    template: unrepresentable("the area of cell {}", x).to_string(),
                });
            }
            *v = x;
        }
        for (e, (l, r)) in self
            .face_lengths
            .iter_mut()
            .zip(self.distances.iter_mut())
            .enumerate()
        {
            let (xl, xr) = (frame.length(*l), frame.length(*r));
            if !ok(*l, xl) || !ok(*r, xr) {
                let [a, b] = self.edges[e];
                return Err(unrepresentable(
                    &format!("the face length or distance of edge {e} ({a}-{b})"),
                    if ok(*l, xl) { xr } else { xl },
                ));
            }
            (*l, *r) = (xl, xr);
        }
        for v in self
            .face_midpoints
            .iter_mut()
            .chain(self.c.iter_mut())
            .chain(self.wall_vectors.iter_mut())
        {
            *v = frame.vector(*v);
        }
        Ok(())
    }

    /// The reference construction of [`Dual::from_box`]: every cell clipped as a polygon.
    #[cfg(test)]
    pub(crate) fn from_box_by_clipping(
        points: &[[f64; 2]],
        triangles: &[[usize; 3]],
        rect: Rect,
    ) -> Result<Dual> {
        let n = points.len();
        let adj = Adjacency::build(n, triangles)?;
        let cells = compute_cells(points, &adj, rect);

        // edges from the lower end (b > a), then the reverse slots by lookup
        let mut slot_edge = vec![NONE; adj.nbr.len()];
        let mut edges = Vec::with_capacity(adj.nbr.len() / 2);
        for a in 0..n {
            for k in adj.ptr[a]..adj.ptr[a + 1] {
                if adj.nbr[k] > a {
                    slot_edge[k] = edges.len();
                    edges.push([a, adj.nbr[k]]);
                }
            }
        }
        let mut cell_faces = Vec::with_capacity(adj.nbr.len());
        for a in 0..n {
            for k in adj.ptr[a]..adj.ptr[a + 1] {
                let b = adj.nbr[k];
                if b > a {
                    cell_faces.push(CellFace {
                        edge: slot_edge[k],
                        reversed: false,
                    });
                } else {
                    let kb = adj.slot(b, a).ok_or_else(|| {
                        Error::InvalidInput(format!(
                            "edge {b}-{a} is not symmetric in the triangles"
                        ))
                    })?;
                    cell_faces.push(CellFace {
                        edge: slot_edge[kb],
                        reversed: true,
                    });
                }
            }
        }
        let mut slot_of_edge = vec![0usize; edges.len()];
        for (k, &e) in slot_edge.iter().enumerate() {
            if e != NONE {
                slot_of_edge[e] = k;
            }
        }
        let ne = edges.len();
        let mut dual = Dual {
            n,
            closure: Closure::Box(rect),
            areas: cells.areas,
            edges,
            face_lengths: vec![0.0; ne],
            face_midpoints: vec![[0.0; 2]; ne],
            unit_vectors: vec![[0.0; 2]; ne],
            distances: vec![0.0; ne],
            c: vec![[0.0; 2]; ne],
            wall_vectors: cells.walls,
            cell_ptr: adj.ptr,
            cell_faces,
        };
        for e in 0..ne {
            let [a, b] = dual.edges[e];
            let k = slot_of_edge[e];
            let (u, r, m, c) = face_data(points[a], points[b], cells.len[k], cells.mid[k]);
            dual.face_lengths[e] = cells.len[k];
            dual.unit_vectors[e] = u;
            dual.distances[e] = r;
            dual.face_midpoints[e] = m;
            dual.c[e] = c;
        }
        Ok(dual)
    }

    /// Number of edges.
    #[must_use]
    pub fn num_edges(&self) -> usize {
        self.edges.len()
    }

    /// The faces of cell `a`, each seen from `a` (`u` pointing away from `a`).
    pub fn faces_of(&self, a: usize) -> impl Iterator<Item = FaceView> + '_ {
        self.cell_faces[self.cell_ptr[a]..self.cell_ptr[a + 1]]
            .iter()
            .map(move |f| {
                let e = f.edge;
                let [p, q] = self.edges[e];
                let (b, s) = if f.reversed { (p, -1.0) } else { (q, 1.0) };
                let u = self.unit_vectors[e];
                FaceView {
                    b,
                    length: self.face_lengths[e],
                    u: [s * u[0], s * u[1]],
                    r: self.distances[e],
                    c: self.c[e],
                }
            })
    }

    /// `Σ_b A_ab u_ab` over the faces of cell `a` (zero for a closed interior cell; equals
    /// `−wall_vectors[a]` for a box-clipped one).
    #[must_use]
    pub fn face_vector_sum(&self, a: usize) -> [f64; 2] {
        self.faces_of(a).fold([0.0; 2], |s, f| {
            [s[0] + f.length * f.u[0], s[1] + f.length * f.u[1]]
        })
    }

    /// The volume derivatives `∂V_a/∂r_b` (document §5.1) as `[x, y]` components, each an
    /// `n × n` CSR matrix with rows `a` (the cell) and columns `b` (the particle moved).
    #[must_use]
    pub fn volume_gradient(&self) -> [Csr; 2] {
        let st = stencil::Stencil::new(self);
        // off-diagonal: A (u/2 − c/r); diagonal: A (u/2 + c/r)
        let build = |k: usize| {
            st.fill(self, |_, f, data, p, dg| {
                data[p] += f.length * (0.5 * f.u[k] - f.c[k] / f.r);
                data[dg] += f.length * (0.5 * f.u[k] + f.c[k] / f.r);
            })
        };
        [build(0), build(1)]
    }
}

#[cfg(test)]
pub(crate) mod tests;
