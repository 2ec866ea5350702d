//! The box-closed dual read straight off the Delaunay edges, without clipping polygons.
//!
//! Take the edge `a → b` (`a < b`), `d = r_b − r_a`, with the triangle `(a, b, l)` on its
//! left and `(b, a, r)` on its right. In coordinates relative to `r_a` the face lies on the
//! bisector `x(t) = d/2 + t J d`, `J d = (−d_y, d_x)`. The circumcentre of `(a, b, c)`,
//! `e = r_c − r_a`, is the point of the bisector with `x·e = |e|²/2`:
//!
//! ```text
//!   t(c) = e·(e − d) / (2 d × e)
//! ```
//!
//! so the unclipped face is `t ∈ [t(r), t(l)]` (a missing triangle, on the hull, makes that
//! end infinite). The box face is this segment clipped to the box (Liang–Barsky on `t`),
//! `[t₀, t₁]`, and
//!
//! ```text
//!   A_ab = (t₁ − t₀) |d|,   x̄_ab − r_a = d/2 + t̄ J d,   c_ab = t̄ J d,   t̄ = (t₀ + t₁)/2.
//! ```
//!
//! Exactly cocircular quads (exact `incircle` = 0) get `A_ab = 0`, as in [`super::clip`].
//! The exact test is evaluated only when `|t(l) − t(r)|` is within the error bounds of the
//! two parameters ([`super::clip::circ_t_err`]): two circumcentres farther apart than that
//! certainly differ, so the quad is not cocircular (the face is not a point). This skips
//! the exact predicate on all but the (nearly) cocircular quads of a random cloud.
//! A cell none of whose faces is clipped lies inside the box (it is convex and its vertices,
//! the circumcentres, are face ends), so its area is the pyramid sum
//! `V_a = Σ_b A_ab r_ab / 4 = Σ_b (t₁ − t₀) r_ab² / 4` and its wall vector is zero. Only the
//! few cells with a clipped face (along the box) are clipped as polygons ([`super::clip`])
//! for their area and wall vector.
//!
//! Everything is O(1) per edge with no per-cell allocation; the edge loop runs in parallel.

use rayon::prelude::*;
use robust::incircle;

use super::clip::{circ_t_err, Polygon, WALL};
use super::{coord, Closure, Dual, Rect, NONE};
use crate::linalg::sparse::split_at_bounds;

/// Edges per parallel work item.
const CHUNK: usize = 4096;

/// Face `[t₀, t₁]` is a proper part of the unclipped face.
const CLIPPED: u8 = 1;
/// Exactly cocircular quad: the face is a point.
const COCIRCULAR: u8 = 2;

/// One Delaunay edge `a → b` (`a < b`) as seen from `a`: `d = r_b − r_a`, the parameters
/// `t` of the right and left circumcentres (`∓∞` if missing), and whether the quad is
/// exactly cocircular. `d` is kept: reading `r_b` again in edge order misses the cache.
#[derive(Debug, Clone, Copy)]
pub(crate) struct EdgeRec {
    d: [f64; 2],
    t: [f64; 2],
    b: u32,
    cocircular: bool,
}

impl EdgeRec {
    /// The edge `a → b` with `l` on its left and `r` on its right (`NONE` if missing).
    #[inline]
    fn new(points: &[[f64; 2]], a: usize, b: usize, l: usize, r: usize) -> Self {
        let (pa, pb) = (points[a], points[b]);
        let d = [pb[0] - pa[0], pb[1] - pa[1]];
        let t_of = |v: usize| circ_t_err(pa, pb, points[v], d);
        let (t_hi, e_hi) = if l == NONE {
            (f64::INFINITY, 0.0)
        } else {
            t_of(l)
        };
        let (t_lo, e_lo) = if r == NONE {
            (f64::NEG_INFINITY, 0.0)
        } else {
            t_of(r)
        };
        // the exact test only where the two circumcentres may coincide: farther apart
        // than their error bounds (and the rounding of the difference), they do not
        // (a NaN gap or bound, which does not compare, keeps the exact test)
        let bound = e_hi + e_lo + 2.0 * f64::EPSILON * (t_hi.abs() + t_lo.abs());
        let may_touch =
            (t_hi - t_lo).abs().partial_cmp(&bound) != Some(std::cmp::Ordering::Greater);
        let cocircular = l != NONE
            && r != NONE
            && may_touch
            && incircle(coord(pa), coord(pb), coord(points[l]), coord(points[r])) == 0.0;
        EdgeRec {
            d,
            t: [t_lo, t_hi],
            b: u32::try_from(b).unwrap_or(u32::MAX),
            cocircular,
        }
    }
}

/// The Delaunay edges grouped by their lower end `a` (`recs[ptr[a]..ptr[a + 1]]`, sorted by
/// `b`), and the number of edges at every vertex.
pub(crate) struct EdgeList {
    ptr: Vec<usize>,
    recs: Vec<EdgeRec>,
    degree: Vec<u32>,
}

/// Sort each vertex's few records by `b`, in parallel.
fn sort_segments(ptr: &[usize], recs: &mut [EdgeRec]) {
    let n = ptr.len() - 1;
    let bounds: Vec<usize> = (0..=n.div_ceil(CHUNK))
        .map(|c| ptr[(c * CHUNK).min(n)])
        .collect();
    split_at_bounds(recs, &bounds)
        .into_par_iter()
        .enumerate()
        .for_each(|(c, e)| {
            let base = bounds[c];
            for a in c * CHUNK..((c + 1) * CHUNK).min(n) {
                let (s0, s1) = (ptr[a] - base, ptr[a + 1] - base);
                for y in s0 + 1..s1 {
                    let mut z = y;
                    while z > s0 && e[z - 1].b > e[z].b {
                        e.swap(z - 1, z);
                        z -= 1;
                    }
                }
            }
        });
}

impl EdgeList {
    /// From counter-clockwise triangles and their neighbours (`neighbors[t][j]` across the
    /// edge opposite vertex `j`, `NONE` on the hull), for vertices `0..n`. The geometry of
    /// each edge is computed in triangle order, which is spatially coherent for
    /// [`crate::geometry::delaunay::Triangulation`], so the point reads stay in cache.
    pub(crate) fn from_neighbors(
        points: &[[f64; 2]],
        triangles: &[[usize; 3]],
        neighbors: &[[usize; 3]],
    ) -> Self {
        let n = points.len();
        // each edge once, from the triangle with the smaller index (or the only one)
        let owned = |t: usize, j: usize| {
            let u = neighbors[t][j];
            u == NONE || u > t
        };
        let mut cnt = vec![0u32; n + 1];
        let mut degree = vec![0u32; n];
        for (t, v) in triangles.iter().enumerate() {
            for j in 0..3 {
                if owned(t, j) {
                    let (p, q) = (v[(j + 1) % 3], v[(j + 2) % 3]);
                    cnt[p.min(q) + 1] += 1;
                    degree[p] += 1;
                    degree[q] += 1;
                }
            }
        }
        let mut ptr = Vec::with_capacity(n + 1);
        ptr.push(0usize);
        for c in &cnt[1..] {
            ptr.push(ptr.last().unwrap() + *c as usize);
        }
        drop(cnt);
        let mut recs = vec![
            EdgeRec {
                d: [0.0; 2],
                t: [0.0; 2],
                b: 0,
                cocircular: false
            };
            ptr[n]
        ];
        let mut next: Vec<u32> = ptr[..n].iter().map(|&p| p as u32).collect();
        for (t, v) in triangles.iter().enumerate() {
            for j in 0..3 {
                if !owned(t, j) {
                    continue;
                }
                // p → q has v[j] on its left; the neighbour's third vertex is on its right
                let (p, q, c) = (v[(j + 1) % 3], v[(j + 2) % 3], v[j]);
                let u = neighbors[t][j];
                let w = if u == NONE {
                    NONE
                } else {
                    let tu = triangles[u];
                    tu[0] ^ tu[1] ^ tu[2] ^ p ^ q
                };
                let (a, b, l, r) = if p < q { (p, q, c, w) } else { (q, p, w, c) };
                recs[next[a] as usize] = EdgeRec::new(points, a, b, l, r);
                next[a] += 1;
            }
        }
        drop(next);
        sort_segments(&ptr, &mut recs);
        EdgeList { ptr, recs, degree }
    }

    /// From an adjacency (slots with `b > a` are already sorted).
    pub(crate) fn from_adjacency(points: &[[f64; 2]], adj: &super::Adjacency) -> Self {
        let n = adj.ptr.len() - 1;
        let degree: Vec<u32> = (0..n)
            .map(|a| (adj.ptr[a + 1] - adj.ptr[a]) as u32)
            .collect();
        let mut ptr = Vec::with_capacity(n + 1);
        ptr.push(0);
        let mut recs = Vec::with_capacity(adj.nbr.len() / 2);
        for a in 0..n {
            for k in adj.ptr[a]..adj.ptr[a + 1] {
                let b = adj.nbr[k];
                if b > a {
                    recs.push(EdgeRec::new(points, a, b, adj.left[k], adj.right[k]));
                }
            }
            ptr.push(recs.len());
        }
        EdgeList { ptr, recs, degree }
    }
}

/// Clip `x(t) = m + t j`, `t ∈ [lo, hi]`, to `[b0, b1]` on one axis.
#[inline]
fn clip_axis(m: f64, j: f64, b0: f64, b1: f64, lo: &mut f64, hi: &mut f64) {
    if j == 0.0 {
        if m < b0 || m > b1 {
            *lo = f64::INFINITY;
            *hi = f64::NEG_INFINITY;
        }
    } else {
        let (s0, s1) = ((b0 - m) / j, (b1 - m) / j);
        let (s0, s1) = if j > 0.0 { (s0, s1) } else { (s1, s0) };
        *lo = lo.max(s0);
        *hi = hi.min(s1);
    }
}

/// The box-closed dual of `points` (inside `rect`) from its Delaunay edge list.
pub(crate) fn box_dual(points: &[[f64; 2]], el: EdgeList, rect: Rect) -> Dual {
    let n = points.len();
    let EdgeList { ptr, recs, degree } = el;
    let ne = recs.len();
    let mut edges = vec![[0usize; 2]; ne];
    let mut face_lengths = vec![0.0; ne];
    let mut face_midpoints = vec![[0.0; 2]; ne];
    let mut unit_vectors = vec![[0.0; 2]; ne];
    let mut distances = vec![0.0; ne];
    let mut c = vec![[0.0; 2]; ne];
    let mut flags = vec![0u8; ne];
    let bounds: Vec<usize> = (0..=n.div_ceil(CHUNK))
        .map(|ch| ptr[(ch * CHUNK).min(n)])
        .collect();
    split_at_bounds(&mut edges, &bounds)
        .into_par_iter()
        .zip(split_at_bounds(&mut face_lengths, &bounds))
        .zip(split_at_bounds(&mut face_midpoints, &bounds))
        .zip(split_at_bounds(&mut unit_vectors, &bounds))
        .zip(split_at_bounds(&mut distances, &bounds))
        .zip(split_at_bounds(&mut c, &bounds))
        .zip(split_at_bounds(&mut flags, &bounds))
        .enumerate()
        .for_each(|(ch, ((((((ed, len), mid), uv), dist), cc), fl))| {
            let base = bounds[ch];
            for a in ch * CHUNK..((ch + 1) * CHUNK).min(n) {
                let pa = points[a];
                let (bx0, bx1) = (rect.x0 - pa[0], rect.x1 - pa[0]);
                let (by0, by1) = (rect.y0 - pa[1], rect.y1 - pa[1]);
                for k in ptr[a]..ptr[a + 1] {
                    let e = &recs[k];
                    let x = k - base;
                    let b = e.b as usize;
                    ed[x] = [a, b];
                    let d = e.d;
                    let r2 = d[0] * d[0] + d[1] * d[1];
                    let rr = r2.sqrt();
                    uv[x] = [d[0] / rr, d[1] / rr];
                    dist[x] = rr;
                    let half = [0.5 * d[0], 0.5 * d[1]];
                    let jd = [-d[1], d[0]];
                    let [t_lo, t_hi] = e.t;
                    let (mut lo, mut hi) = (t_lo, t_hi);
                    clip_axis(half[0], jd[0], bx0, bx1, &mut lo, &mut hi);
                    clip_axis(half[1], jd[1], by0, by1, &mut lo, &mut hi);
                    let mut f = 0;
                    if lo > t_lo || hi < t_hi || lo >= hi {
                        f |= CLIPPED;
                    }
                    if e.cocircular {
                        f |= COCIRCULAR;
                    }
                    fl[x] = f;
                    if e.cocircular || lo >= hi {
                        // a point, or clipped away: midpoint of a–b, c = 0
                        mid[x] = [pa[0] + half[0], pa[1] + half[1]];
                    } else {
                        let tm = 0.5 * (lo + hi);
                        let cv = [tm * jd[0], tm * jd[1]];
                        len[x] = (hi - lo) * rr;
                        mid[x] = [pa[0] + (half[0] + cv[0]), pa[1] + (half[1] + cv[1])];
                        cc[x] = cv;
                    }
                }
            }
        });
    drop(recs);

    // cells: faces in neighbour order (edges sorted by (a, b) reach cell v first as the
    // `b` of (a, v), a < v ascending, then as the `a` of (v, b) ascending)
    let mut cell_ptr = Vec::with_capacity(n + 1);
    cell_ptr.push(0);
    for g in &degree {
        cell_ptr.push(cell_ptr.last().unwrap() + *g as usize);
    }
    drop(degree);
    let cell_faces = super::cells_of_edges(&cell_ptr, &edges);
    let mut areas = vec![0.0; n];
    let mut boundary = vec![false; n];
    for (e, &[a, b]) in edges.iter().enumerate() {
        // pyramid of the face over its particle: A_ab (r_ab / 2) / 2
        let q = 0.25 * face_lengths[e] * distances[e];
        areas[a] += q;
        areas[b] += q;
        if flags[e] & CLIPPED != 0 {
            boundary[a] = true;
            boundary[b] = true;
        }
    }

    // cells along the box: clip the polygon for the area and the wall vector
    let clipped: Vec<usize> = (0..n).filter(|&a| boundary[a]).collect();
    let fixed: Vec<(f64, [f64; 2])> = clipped
        .par_iter()
        .map_init(Polygon::default, |poly, &a| {
            let pa = points[a];
            poly.reset_rect(
                rect.x0 - pa[0],
                rect.y0 - pa[1],
                rect.x1 - pa[0],
                rect.y1 - pa[1],
            );
            for (k, f) in cell_faces[cell_ptr[a]..cell_ptr[a + 1]].iter().enumerate() {
                if flags[f.edge] & COCIRCULAR != 0 {
                    continue;
                }
                let [p, q] = edges[f.edge];
                let pb = points[if f.reversed { p } else { q }];
                poly.clip_towards(pa, pb, k);
            }
            let mut wall = [0.0; 2];
            for i in 0..poly.v.len() {
                if poly.tag[i] == WALL {
                    let (p, q) = poly.edge(i);
                    wall[0] += q[1] - p[1];
                    wall[1] -= q[0] - p[0];
                }
            }
            (poly.area(), wall)
        })
        .collect();
    let mut wall_vectors = vec![[0.0; 2]; n];
    for (&a, &(area, wall)) in clipped.iter().zip(&fixed) {
        areas[a] = area;
        wall_vectors[a] = wall;
    }

    Dual {
        n,
        closure: Closure::Box(rect),
        areas,
        edges,
        face_lengths,
        face_midpoints,
        unit_vectors,
        distances,
        c,
        wall_vectors,
        cell_ptr,
        cell_faces,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::delaunay::Triangulation;
    use crate::geometry::voronoi::tests::random_points;

    /// The float filter in front of the exact in-circle test never decides differently
    /// from the exact test alone: on regular grids (every square cocircular), grids
    /// offset far from the origin and slightly sheared (nearly cocircular quads), points
    /// on circles, and random clouds.
    #[test]
    fn cocircular_flags_equal_the_exact_in_circle_test() {
        let mut sets: Vec<Vec<[f64; 2]>> = Vec::new();
        for (h, x0, shear) in [
            (0.1, 0.0, 0.0),
            (1e-3, 1e6, 0.0),
            (0.37, -3.0, 1e-15),
            (1.0, 0.0, 1e-9),
        ] {
            let mut g = Vec::new();
            for j in 0..12 {
                for i in 0..12 {
                    let (x, y) = (f64::from(i) * h, f64::from(j) * h);
                    g.push([x0 + x + shear * y, x0 + y]);
                }
            }
            sets.push(g);
        }
        // two concentric circles of 24 points each (exactly representable rotations by
        // quarter turns, so many exactly cocircular quadruples)
        let mut circ = Vec::new();
        for k in 0..24 {
            let a = f64::from(k) * std::f64::consts::PI / 12.0;
            circ.push([a.cos(), a.sin()]);
            circ.push([0.5 * a.cos(), 0.5 * a.sin()]);
        }
        sets.push(circ);
        sets.push(random_points(2000, 3, Rect::new(0.0, 0.0, 1.0, 1.0)));
        let mut exact_zero = 0;
        for pts in &sets {
            let tri = Triangulation::new(pts).unwrap();
            let el = EdgeList::from_neighbors(pts, &tri.triangles, &tri.neighbors);
            let adj = super::super::Adjacency::build(pts.len(), &tri.triangles).unwrap();
            let mut k = 0;
            for a in 0..pts.len() {
                for s in adj.ptr[a]..adj.ptr[a + 1] {
                    let b = adj.nbr[s];
                    if b <= a {
                        continue;
                    }
                    let (l, r) = (adj.left[s], adj.right[s]);
                    let exact = l != NONE
                        && r != NONE
                        && incircle(coord(pts[a]), coord(pts[b]), coord(pts[l]), coord(pts[r]))
                            == 0.0;
                    let rec = &el.recs[el.ptr[a]..el.ptr[a + 1]]
                        .iter()
                        .find(|e| e.b as usize == b)
                        .unwrap();
                    assert_eq!(rec.cocircular, exact, "edge {a}-{b}");
                    exact_zero += usize::from(exact);
                    k += 1;
                }
            }
            assert_eq!(k, el.recs.len());
        }
        assert!(
            exact_zero > 100,
            "the sets have cocircular quads ({exact_zero})"
        );
    }
}
