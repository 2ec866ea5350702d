//! Periodic FEM meshes: the triangulation of points filling a periodic rectangle, as
//! triangles of node indices with integer image offsets.
//!
//! The nodes and their ghost images within a margin `m` of the period rectangle
//! ([`periodic_extension`]) are triangulated with the FEM tie-break
//! ([`super::delaunay_triangles`]: a regular lattice is cut along one diagonal
//! everywhere, ghosts included, since the shear is affine). A triangle of the extended set
//! whose centroid lies in the half-open period rectangle represents its periodic class;
//! its vertices become `(node, offset)` with `offset` the integer image shift, made
//! relative to the smallest node index, which is rotated first, so every image of a
//! triangle has one key and duplicates are dropped. The result must tile the torus:
//! every directed edge `(a, b, Δoffset)` occurs once and its reverse once, every triangle
//! has positive area, and the areas sum to the rectangle's. If not (a margin too thin for
//! the triangles at the rectangle's edge), the margin doubles, up to half a period.

use rayon::prelude::*;

use super::delaunay_triangles;
use crate::error::{Error, Result};
use crate::geometry::voronoi::{periodic_extension, Rect};

/// Triangles of node indices and, per vertex, the integer image offsets: vertex `k` of
/// triangle `t` sits at `points[triangles[t][k]] + offsets[t][k] · (width, height)`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PeriodicTriangles {
    /// Counter-clockwise triangles of node indices.
    pub triangles: Vec<[usize; 3]>,
    /// Image offsets of the vertices, the first vertex at offset zero.
    pub offsets: Vec<[[i32; 2]; 3]>,
}

/// The periodic triangulation of `points` (in `[x0, x1) × [y0, y1)`), see the module docs.
///
/// # Errors
/// As [`periodic_extension`] and [`delaunay_triangles`]; [`Error::InvalidInput`] if no
/// margin up to half a period gives a triangulation of the torus.
pub fn periodic_triangles(points: &[[f64; 2]], rect: Rect) -> Result<PeriodicTriangles> {
    let n = points.len();
    if n < 3 {
        return Err(Error::TooFewPoints {
            what: "a periodic 2D FEM mesh",
            n,
            need: 3,
        });
    }
    let (lx, ly) = (rect.width(), rect.height());
    let half = 0.5 * lx.min(ly);
    #[allow(clippy::cast_precision_loss)]
    let mut margin = (3.0 * (rect.area() / n as f64).sqrt()).min(half);
    loop {
        let ext = periodic_extension(points, rect, margin)?;
        let tris = delaunay_triangles(&ext.points)?;
        let shift = |j: usize| -> [i32; 2] {
            let (p, q) = (ext.points[j], ext.points[ext.origin[j]]);
            #[allow(clippy::cast_possible_truncation)]
            [
                ((p[0] - q[0]) / lx).round() as i32,
                ((p[1] - q[1]) / ly).round() as i32,
            ]
        };
        let mut keyed: Vec<([usize; 3], [[i32; 2]; 3])> = tris
            .par_iter()
            .filter_map(|t| {
                let cx = (ext.points[t[0]][0] + ext.points[t[1]][0] + ext.points[t[2]][0]) / 3.0;
                let cy = (ext.points[t[0]][1] + ext.points[t[1]][1] + ext.points[t[2]][1]) / 3.0;
                if !(cx >= rect.x0 && cx < rect.x1 && cy >= rect.y0 && cy < rect.y1) {
                    return None;
                }
                let nodes = t.map(|j| ext.origin[j]);
                let offs = t.map(shift);
                // smallest node first (a rotation keeps the orientation), offsets relative
                let first = (0..3).min_by_key(|&k| (nodes[k], k)).unwrap_or(0);
                let rot = |k: usize| (first + k) % 3;
                let o0 = offs[first];
                Some((
                    [nodes[rot(0)], nodes[rot(1)], nodes[rot(2)]],
                    [0, 1, 2].map(|k| [offs[rot(k)][0] - o0[0], offs[rot(k)][1] - o0[1]]),
                ))
            })
            .collect();
        keyed.par_sort_unstable();
        keyed.dedup();
        if tiles_torus(points, rect, &keyed) {
            let (triangles, offsets) = keyed.into_iter().unzip();
            return Ok(PeriodicTriangles { triangles, offsets });
        }
        if margin >= half {
            return Err(Error::InvalidInput(
                "could not build a consistent periodic triangulation of these points (no \
                 ghost margin up to half a period tiles the torus)"
                    .into(),
            ));
        }
        margin = (2.0 * margin).min(half);
    }
}

/// Every directed edge once and its reverse once; positive areas summing to the cell's.
fn tiles_torus(points: &[[f64; 2]], rect: Rect, tris: &[([usize; 3], [[i32; 2]; 3])]) -> bool {
    let (lx, ly) = (rect.width(), rect.height());
    let pos = |v: usize, o: [i32; 2]| {
        [
            points[v][0] + f64::from(o[0]) * lx,
            points[v][1] + f64::from(o[1]) * ly,
        ]
    };
    let mut total = 0.0;
    let mut edges = Vec::with_capacity(3 * tris.len());
    for (t, o) in tris {
        let p = [pos(t[0], o[0]), pos(t[1], o[1]), pos(t[2], o[2])];
        let area = 0.5
            * ((p[1][0] - p[0][0]) * (p[2][1] - p[0][1])
                - (p[1][1] - p[0][1]) * (p[2][0] - p[0][0]));
        if area.is_nan() || area <= 0.0 {
            return false;
        }
        total += area;
        for (i, j) in [(0, 1), (1, 2), (2, 0)] {
            edges.push((t[i], t[j], [o[j][0] - o[i][0], o[j][1] - o[i][1]]));
        }
    }
    if (total - rect.area()).abs() > 1e-9 * rect.area() {
        return false;
    }
    let mut fwd = edges.clone();
    fwd.par_sort_unstable();
    if fwd.windows(2).any(|w| w[0] == w[1]) {
        return false;
    }
    let mut rev: Vec<_> = edges
        .into_iter()
        .map(|(a, b, d)| (b, a, [-d[0], -d[1]]))
        .collect();
    rev.par_sort_unstable();
    fwd == rev
}
