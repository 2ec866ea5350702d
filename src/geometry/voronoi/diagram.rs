//! The Voronoi diagram in scipy's form (`vertices`, `regions`, `ridge_points`,
//! `ridge_vertices`) and the closed cell polygons of the box and periodic closures.
//!
//! # Diagram (unbounded, as `scipy.spatial.Voronoi`)
//!
//! The Voronoi vertices are the circumcentres of the Delaunay triangles, with the
//! triangles of one exactly cocircular cluster (the two triangles of every square of a
//! grid) merged into one vertex: adjacent triangles `t`, `u` whose fourth point is on
//! the circumcircle (`incircle = 0`, exact predicate) are joined (union-find), and the
//! cluster's vertex is the circumcentre of its lowest-numbered triangle. Vertices are
//! numbered by their lowest triangle.
//!
//! A ridge is a Delaunay edge `a–b` (`a < b`) whose two triangles lie in different
//! clusters: `ridge_points = (a, b)`, `ridge_vertices = (v(t), v(u))`; a hull edge has
//! one triangle and the ridge goes to infinity: `(−1, v(t))`. Edges inside a cluster
//! have a Voronoi face of zero length and are no ridges (as Qhull reports them).
//!
//! `regions[a]` lists the vertices around point `a` counter-clockwise (consecutive
//! repeats of a merged vertex collapsed); the region of a hull point is unbounded and
//! holds `−1` where it opens, between the last and the first vertex of its fan.
//!
//! # Closed cells
//!
//! The cell of `a` clipped to a rectangle is the rectangle intersected with the
//! half-planes of the bisectors with its Delaunay neighbours (`clip.rs`). For the
//! periodic closure the same runs on the ghost-extended triangulation, whose original
//! cells are closed by their neighbours (the periodic module's margin test); the
//! polygons are then in the plane around each original (they may cross the period).

use rayon::prelude::*;
use robust::incircle;

use super::clip::Polygon;
use super::{coord, validate_triangles, Adjacency, Rect, NONE as ADJ_NONE};
use crate::error::Result;
use crate::geometry::delaunay::{Triangulation, NONE};
use crate::geometry::frame::Frame;

/// The unbounded Voronoi diagram in scipy's layout. Indices are `usize`; `−1` of scipy
/// is [`NONE`].
#[derive(Debug, Clone, Default)]
pub struct Diagram {
    /// Voronoi vertices.
    pub vertices: Vec<[f64; 2]>,
    /// `(a, b)` of every ridge, `a < b`, in the order of the sorted Delaunay edges.
    pub ridge_points: Vec<[usize; 2]>,
    /// The two vertices of every ridge; `[NONE, v]` for a ridge to infinity.
    pub ridge_vertices: Vec<[usize; 2]>,
    /// Region of point `a`: `region_vertices[region_ptr[a]..region_ptr[a + 1]]`.
    pub region_ptr: Vec<usize>,
    /// Vertices of the regions, counter-clockwise; [`NONE`] where a region is open.
    pub region_vertices: Vec<usize>,
}

fn find(parent: &mut [usize], mut x: usize) -> usize {
    while parent[x] != x {
        parent[x] = parent[parent[x]];
        x = parent[x];
    }
    x
}

fn circumcentre(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> [f64; 2] {
    let (bx, by) = (b[0] - a[0], b[1] - a[1]);
    let (cx, cy) = (c[0] - a[0], c[1] - a[1]);
    let d = 2.0 * (bx * cy - by * cx);
    let (b2, c2) = (bx * bx + by * by, cx * cx + cy * cy);
    [
        a[0] + (cy * b2 - by * c2) / d,
        a[1] + (bx * c2 - cx * b2) / d,
    ]
}

impl Diagram {
    /// The diagram of a Delaunay triangulation (merged duplicates get empty regions).
    #[must_use]
    pub fn new(tri: &Triangulation) -> Self {
        // the incircle tests and circumcentres in the exact power-of-two frame of the
        // points (degree-4 products underflow at 1e-80 and overflow at 1e75 on the raw
        // coordinates); the vertices are mapped back at the end. The triangulation was
        // built in the same frame, so it exists.
        let frame = Frame::for_predicates(&tri.points, &[], "points").unwrap_or(Frame::IDENTITY);
        let framed = frame.points(&tri.points);
        let pts = &framed;
        let (tris, nbrs) = (&tri.triangles, &tri.neighbors);
        let nt = tris.len();
        // clusters of exactly cocircular neighbouring triangles
        let mut parent: Vec<usize> = (0..nt).collect();
        for t in 0..nt {
            for j in 0..3 {
                let u = nbrs[t][j];
                if u == NONE || u < t {
                    continue;
                }
                let opp = tris[u]
                    .iter()
                    .copied()
                    .find(|v| !tris[t].contains(v))
                    .unwrap_or(tris[u][0]);
                let [a, b, c] = tris[t];
                if incircle(coord(pts[a]), coord(pts[b]), coord(pts[c]), coord(pts[opp])) == 0.0 {
                    let (ra, rb) = (find(&mut parent, t), find(&mut parent, u));
                    // the lower root wins, so a cluster's root is its lowest triangle
                    let (lo, hi) = (ra.min(rb), ra.max(rb));
                    parent[hi] = lo;
                }
            }
        }
        let mut vertex_of = vec![0usize; nt];
        let mut vertices = Vec::new();
        let mut id = vec![usize::MAX; nt];
        for t in 0..nt {
            let r = find(&mut parent, t);
            if id[r] == usize::MAX {
                id[r] = vertices.len();
                let [a, b, c] = tris[r];
                vertices.push(circumcentre(pts[a], pts[b], pts[c]));
            }
            vertex_of[t] = id[r];
        }
        // ridges, in the order of the sorted edges
        let mut ridge = Vec::new();
        for t in 0..nt {
            for j in 0..3 {
                let u = nbrs[t][j];
                if u != NONE && u < t {
                    continue;
                }
                let (a, b) = (tris[t][(j + 1) % 3], tris[t][(j + 2) % 3]);
                let vt = vertex_of[t];
                let vu = if u == NONE { NONE } else { vertex_of[u] };
                if vu == vt {
                    continue; // inside a cocircular cluster: a face of zero length
                }
                let rv = if vu == NONE {
                    [NONE, vt]
                } else {
                    [vt.min(vu), vt.max(vu)]
                };
                ridge.push(([a.min(b), a.max(b)], rv));
            }
        }
        ridge.sort_unstable_by_key(|r| r.0);
        let (ridge_points, ridge_vertices) = ridge.into_iter().unzip();
        let (region_ptr, region_vertices) = regions(tri, &vertex_of);
        Self {
            vertices: unscale_vertices(frame, vertices),
            ridge_points,
            ridge_vertices,
            region_ptr,
            region_vertices,
        }
    }
}

/// Counter-clockwise vertex fans of every point (module doc).
fn regions(tri: &Triangulation, vertex_of: &[usize]) -> (Vec<usize>, Vec<usize>) {
    let n = tri.points.len();
    let (tris, nbrs) = (&tri.triangles, &tri.neighbors);
    // one incident triangle per vertex; for hull vertices the one whose edge leaving the
    // vertex counter-clockwise (from it to the next hull vertex) is on the hull
    let mut start = vec![NONE; n];
    for (t, v) in tris.iter().enumerate() {
        for i in 0..3 {
            if start[v[i]] == NONE {
                start[v[i]] = t;
            }
        }
    }
    for (t, v) in tris.iter().enumerate() {
        for i in 0..3 {
            // edge v[i] -> v[i+1] is opposite v[i+2]; on the hull when that neighbour is NONE
            if nbrs[t][(i + 2) % 3] == NONE {
                start[v[i]] = t;
            }
        }
    }
    let rows: Vec<Vec<usize>> = (0..n)
        .into_par_iter()
        .map(|a| {
            let mut row = Vec::new();
            if tri.merged[a] != a || start[a] == NONE {
                return row;
            }
            // rotate counter-clockwise around a from `start`: across the edge from a to
            // the vertex before it in the counter-clockwise triangle
            let t0 = start[a];
            let mut t = t0;
            let mut open = false;
            loop {
                row.push(vertex_of[t]);
                let i = tris[t].iter().position(|&v| v == a).unwrap_or(0);
                // the edge from a to the previous vertex, opposite the next vertex
                let u = nbrs[t][(i + 1) % 3];
                if u == NONE {
                    open = true;
                    break;
                }
                t = u;
                if t == t0 {
                    break;
                }
            }
            row.dedup();
            if !open && row.len() > 1 && row[0] == row[row.len() - 1] {
                row.pop();
            }
            if open {
                row.push(NONE);
            }
            row
        })
        .collect();
    let mut ptr = Vec::with_capacity(n + 1);
    ptr.push(0);
    for r in &rows {
        ptr.push(ptr[ptr.len() - 1] + r.len());
    }
    (ptr, rows.into_iter().flatten().collect())
}

/// Closed cell polygons `(indptr, vertices)` of the points `0..ncells` of a
/// triangulation (counter-clockwise triangles of `points`), each the rectangle `start`
/// clipped by the bisectors with its Delaunay neighbours (module doc): cell `a` has the
/// vertices `vertices[indptr[a]..indptr[a + 1]]`, counter-clockwise, absolute
/// coordinates. Parallel over cells.
///
/// # Errors
/// [`crate::Error::InvalidInput`] if the triangles are not a valid triangulation of
/// `points` (indices, orientation) or `ncells > points.len()`.
pub fn cell_polygons(
    points: &[[f64; 2]],
    triangles: &[[usize; 3]],
    ncells: usize,
    start: Rect,
) -> Result<(Vec<usize>, Vec<[f64; 2]>)> {
    if ncells > points.len() {
        return Err(crate::Error::InvalidInput(format!(
            "ncells ({ncells}) exceeds the number of points ({})",
            points.len()
        )));
    }
    start.validate()?;
    validate_triangles(points, triangles)?;
    let adj = Adjacency::build(ncells, triangles)?;
    let rows: Vec<Vec<[f64; 2]>> = (0..ncells)
        .into_par_iter()
        .map_init(Polygon::default, |poly, a| {
            let pa = points[a];
            poly.reset_rect(
                start.x0 - pa[0],
                start.y0 - pa[1],
                start.x1 - pa[0],
                start.y1 - pa[1],
            );
            for k in adj.ptr[a]..adj.ptr[a + 1] {
                let b = adj.nbr[k];
                let (l, r) = (adj.left[k], adj.right[k]);
                if l != ADJ_NONE
                    && r != ADJ_NONE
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
                poly.clip_towards(pa, pb, k);
            }
            poly.v
                .iter()
                .map(|v| [v[0] + pa[0], v[1] + pa[1]])
                .collect()
        })
        .collect();
    let mut ptr = Vec::with_capacity(ncells + 1);
    ptr.push(0);
    for r in &rows {
        ptr.push(ptr[ptr.len() - 1] + r.len());
    }
    Ok((ptr, rows.into_iter().flatten().collect()))
}

/// Cell polygons of `points` clipped to `rect` (points inside it), triangulating here.
///
/// # Errors
/// As [`Triangulation::new`] and [`cell_polygons`]; points outside `rect`.
pub fn box_cell_polygons(points: &[[f64; 2]], rect: Rect) -> Result<(Vec<usize>, Vec<[f64; 2]>)> {
    rect.validate()?;
    super::check_inside(points, rect)?;
    let tri = Triangulation::new(points)?;
    // the clipping and the in-circle tests in the exact frame (any scale)
    let frame = Frame::for_predicates(points, &[rect.x0, rect.y0, rect.x1, rect.y1], "points")?;
    let (ptr, verts) = cell_polygons(
        &frame.points(points),
        &tri.triangles,
        points.len(),
        frame_rect(frame, rect),
    )?;
    Ok((ptr, unscale_vertices(frame, verts)))
}

/// `rect` in `frame`.
fn frame_rect(frame: Frame, rect: Rect) -> Rect {
    Rect::new(
        frame.to_frame(rect.x0),
        frame.to_frame(rect.y0),
        frame.to_frame(rect.x1),
        frame.to_frame(rect.y1),
    )
}

/// Polygon vertices from `frame` back to input coordinates.
fn unscale_vertices(frame: Frame, mut verts: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    if !frame.is_identity() {
        verts.iter_mut().for_each(|v| *v = frame.vector(*v));
    }
    verts
}

/// Periodic cell polygons of `points` in the period `rect`: ghost images within a
/// margin are triangulated with the originals, the margin growing until the periodic
/// module's test says every original's triangles are those of the periodic tiling
/// (`PeriodicExtension::margin_needed`), then the originals' cells are clipped out of
/// the rectangle grown by twice the margin (they are closed by their neighbours).
///
/// # Errors
/// As [`super::periodic_extension`] and [`Triangulation::new`]; no margin up to ten
/// doublings closes the cells.
pub fn periodic_cell_polygons(
    points: &[[f64; 2]],
    rect: Rect,
) -> Result<(Vec<usize>, Vec<[f64; 2]>)> {
    rect.validate()?;
    crate::error::check_finite(points)?;
    // everything in the exact frame (any scale); margins per axis
    let frame = Frame::for_predicates(points, &[rect.x0, rect.y0, rect.x1, rect.y1], "points")?;
    let scaled = frame.points(points);
    let fr = frame_rect(frame, rect);
    #[allow(clippy::cast_precision_loss)]
    let m0 = 4.0 * (fr.area() / points.len().max(1) as f64).sqrt();
    let mut m = [m0.min(4.0 * fr.width()), m0.min(4.0 * fr.height())];
    for _ in 0..10 {
        let ext = super::periodic_extension_xy(&scaled, fr, m)?;
        let tri = Triangulation::new(&ext.points)?;
        let needed = ext.margins_needed(&tri.triangles)?;
        if needed[0] <= ext.margins[0] && needed[1] <= ext.margins[1] {
            let (gx, gy) = (2.0 * ext.margins[0], 2.0 * ext.margins[1]);
            let start = Rect::new(fr.x0 - gx, fr.y0 - gy, fr.x1 + gx, fr.y1 + gy);
            let (ptr, verts) = cell_polygons(&ext.points, &tri.triangles, points.len(), start)?;
            return Ok((ptr, unscale_vertices(frame, verts)));
        }
        for k in 0..2 {
            if needed[k].is_nan() || needed[k] > m[k] {
                m[k] = if needed[k].is_finite() {
                    (2.0 * m[k]).max(1.05 * needed[k])
                } else {
                    2.0 * m[k]
                };
            }
        }
    }
    let m = [frame.length(m[0]), frame.length(m[1])];
    Err(crate::Error::InvalidInput(format!(
        "periodic cells: no ghost margins up to {m:?} give a closed triangulation"
    )))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_of_nine_has_four_vertices_and_twelve_ridges() {
        // scipy's test_simple: the 3 x 3 grid (Qhull: 4 finite vertices, 12 ridges)
        let mut pts = Vec::new();
        for x in 0..3 {
            for y in 0..3 {
                pts.push([f64::from(x), f64::from(y)]);
            }
        }
        let tri = Triangulation::new(&pts).unwrap();
        let d = Diagram::new(&tri);
        let mut v = d.vertices.clone();
        v.sort_by(|a, b| a.partial_cmp(b).unwrap());
        assert_eq!(v, vec![[0.5, 0.5], [0.5, 1.5], [1.5, 0.5], [1.5, 1.5]]);
        assert_eq!(d.ridge_points.len(), 12);
        let infinite = d.ridge_vertices.iter().filter(|r| r[0] == NONE).count();
        assert_eq!(infinite, 8);
        // the centre point's region is the closed square of the four vertices
        let centre = &d.region_vertices[d.region_ptr[4]..d.region_ptr[5]];
        assert_eq!(centre.len(), 4);
        assert!(!centre.contains(&NONE));
        // a corner's region is open, with one vertex
        let corner = &d.region_vertices[d.region_ptr[0]..d.region_ptr[1]];
        assert_eq!(corner.len(), 2);
        assert_eq!(corner[1], NONE);
    }

    #[test]
    fn periodic_cells_tile_the_period() {
        use rand::{rngs::SmallRng, Rng, SeedableRng};
        let mut rng = SmallRng::seed_from_u64(5);
        let pts: Vec<[f64; 2]> = (0..200).map(|_| [rng.random(), rng.random()]).collect();
        let (ptr, verts) = periodic_cell_polygons(&pts, Rect::new(0.0, 0.0, 1.0, 1.0)).unwrap();
        let mut total = 0.0;
        for a in 0..pts.len() {
            let poly = &verts[ptr[a]..ptr[a + 1]];
            let mut a2 = 0.0;
            for i in 0..poly.len() {
                let (p, q) = (poly[i], poly[(i + 1) % poly.len()]);
                a2 += p[0] * q[1] - p[1] * q[0];
            }
            total += 0.5 * a2;
        }
        assert!((total - 1.0).abs() < 1e-12);
    }

    #[test]
    fn box_cells_tile_the_box() {
        use rand::{rngs::SmallRng, Rng, SeedableRng};
        let mut rng = SmallRng::seed_from_u64(3);
        let pts: Vec<[f64; 2]> = (0..300).map(|_| [rng.random(), rng.random()]).collect();
        let tri = Triangulation::new(&pts).unwrap();
        let (ptr, verts) = cell_polygons(
            &pts,
            &tri.triangles,
            pts.len(),
            Rect::new(0.0, 0.0, 1.0, 1.0),
        )
        .unwrap();
        let mut total = 0.0;
        for a in 0..pts.len() {
            let poly = &verts[ptr[a]..ptr[a + 1]];
            let mut a2 = 0.0;
            for i in 0..poly.len() {
                let (p, q) = (poly[i], poly[(i + 1) % poly.len()]);
                a2 += p[0] * q[1] - p[1] * q[0];
            }
            assert!(a2 > 0.0, "counter-clockwise");
            total += 0.5 * a2;
        }
        assert!((total - 1.0).abs() < 1e-12);
    }
}
