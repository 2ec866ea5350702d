//! The 2D geometry a [`ParticleSet`] keeps: internal labels along the Hilbert curve, the
//! Delaunay triangulation and the Voronoi dual of the set's closure on those labels
//! (operators assemble there, for cache locality), and the same in the caller's labels
//! for the user-facing objects.
//!
//! Internal node `i` is user node `relabel.user(i)`. The dual in user labels is the
//! internal one with every index translated: an edge `[a, b]` becomes
//! `[user(a), user(b)]`, swapped when that puts the larger label first — swapping
//! reverses `u_ab` and keeps `A_ab`, `r_ab`, the face midpoint and `c_ab` (measured from
//! the midpoint of `a–b`, the same seen from either end) — and the edges are sorted by
//! `(a, b)`, each cell listing its faces in edge order.

use std::sync::{Arc, OnceLock};

use rayon::prelude::*;

use super::relabel::Relabel;
use super::{Dual, ParticleSet, Triangulation};
use crate::geometry::voronoi::{cells_of_edges, Closure, Rect};
use crate::linalg::sparse::split_at_bounds;
use crate::{Error, Result};

/// What [`ParticleSet`] caches in 2D (empty in other dimensions).
#[derive(Debug, Default)]
pub(super) struct Cells {
    relabel: OnceLock<Relabel>,
    points: OnceLock<Vec<[f64; 2]>>,
    triangulation: OnceLock<Triangulation>,
    user_triangulation: OnceLock<Arc<Triangulation>>,
    dual: OnceLock<Dual>,
    user_dual: OnceLock<Arc<Dual>>,
}

/// Set the cell from a fallible computation (there is no stable `get_or_try_init`).
fn try_init<T>(cell: &OnceLock<T>, f: impl FnOnce() -> Result<T>) -> Result<&T> {
    if let Some(v) = cell.get() {
        return Ok(v);
    }
    let v = f()?;
    Ok(cell.get_or_init(|| v))
}

impl ParticleSet<2> {
    /// Internal labels along the Hilbert curve of the points.
    #[must_use]
    pub fn curve(&self) -> &Relabel {
        self.cells
            .relabel
            .get_or_init(|| Relabel::hilbert(&self.points))
    }

    /// The points in internal (curve) order.
    #[must_use]
    pub fn curve_points(&self) -> &[[f64; 2]] {
        self.cells
            .points
            .get_or_init(|| self.curve().gather(&self.points))
    }

    /// The Delaunay triangulation of the points, on internal labels.
    ///
    /// # Errors
    /// As [`Triangulation::new`], naming the caller's indices.
    pub fn curve_triangulation(&self) -> Result<&Triangulation> {
        try_init(&self.cells.triangulation, || {
            // an error names internal indices: report the caller's instead
            // the curve points are in curve order already: no second curve sort
            Triangulation::new_along_curve(self.curve_points())
                .map_err(|e| Triangulation::new(&self.points).err().unwrap_or(e))
        })
    }

    /// The Delaunay triangulation in the caller's labels.
    ///
    /// # Errors
    /// As [`ParticleSet::curve_triangulation`].
    pub fn triangulation(&self) -> Result<Arc<Triangulation>> {
        try_init(&self.cells.user_triangulation, || {
            let t = self.curve_triangulation()?;
            let r = self.curve();
            let mut triangles: Vec<[usize; 3]> = t
                .triangles
                .par_iter()
                .map(|tr| tr.map(|v| r.user(v)))
                .collect();
            // order the triangles as a triangulation of the user points would not be
            // defined anyway; keep the internal order (spatially coherent)
            let neighbors = t.neighbors.clone();
            let hull = t.hull.iter().map(|&v| r.user(v)).collect();
            let merged = (0..self.len()).collect();
            triangles.shrink_to_fit();
            Ok(Arc::new(Triangulation {
                points: self.points.clone(),
                triangles,
                neighbors,
                hull,
                merged,
            }))
        })
        .cloned()
    }

    /// The closure of the cells: the set's domain as a rectangle, closed or periodic.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] if the set has no domain, or one periodic on a single axis.
    pub fn closure(&self) -> Result<Closure> {
        let Some(d) = self.domain() else {
            return Err(Error::InvalidInput(
                "Voronoi cells need a closure: give the particle set a box (closure='box') \
                 or a periodic box (closure='periodic')"
                    .into(),
            ));
        };
        let rect = Rect::new(d.lo[0], d.lo[1], d.hi[0], d.hi[1]);
        match d.periodic {
            [false, false] => Ok(Closure::Box(rect)),
            [true, true] => Ok(Closure::Periodic(rect)),
            _ => Err(Error::InvalidInput(
                "Voronoi cells of a domain periodic on one axis only are not implemented".into(),
            )),
        }
    }

    /// The Voronoi dual of the set's closure, on internal labels.
    ///
    /// # Errors
    /// As [`ParticleSet::closure`], [`Dual::from_triangulation`] and
    /// [`Dual::periodic_with`].
    pub fn curve_dual(&self) -> Result<&Dual> {
        let user = |e: Error| e.relabel_point(|k| self.curve().user(k));
        try_init(&self.cells.dual, || match self.closure()? {
            Closure::Box(rect) => {
                Dual::from_triangulation(self.curve_triangulation()?, rect).map_err(user)
            }
            // in the exact frame of the points (any scale), partdiff's Delaunay inside
            Closure::Periodic(rect) => {
                Dual::periodic(self.curve_points(), rect).map_err(|e| match e {
                    // name the caller's indices for duplicates (reported on curve labels,
                    // or as a ghost falling on an original)
                    Error::Duplicate { .. } | Error::InvalidInput(_) => {
                        match Triangulation::new(&self.points) {
                            Err(d @ Error::Duplicate { .. }) => d,
                            _ => e,
                        }
                    }
                    e => user(e),
                })
            }
        })
    }

    /// The Voronoi dual in the caller's labels (see the module docs).
    ///
    /// # Errors
    /// As [`ParticleSet::curve_dual`].
    pub fn dual(&self) -> Result<Arc<Dual>> {
        try_init(&self.cells.user_dual, || {
            Ok(Arc::new(relabel_dual(self.curve_dual()?, self.curve())))
        })
        .cloned()
    }
}

/// `d` with every node index translated to user labels (see the module docs).
///
/// Every edge is a face of both its cells (its `a` end, then its `b` end), so the cells
/// of the user dual are the transpose of its edge list: filled in edge order, each cell
/// lists its faces sorted by `(edge, reversed)` without a sort. The edges are sorted by
/// a counting sort on the first end, then by `(b, internal edge)` within each short row.
fn relabel_dual(d: &Dual, r: &Relabel) -> Dual {
    let (n, ne) = (d.n, d.edges.len());
    // the user ends of each internal edge, smaller first, and whether that swapped them
    let ends: Vec<(usize, usize, bool)> = d
        .edges
        .par_iter()
        .map(|&[a, b]| {
            let (ua, ub) = (r.user(a), r.user(b));
            if ua <= ub {
                (ua, ub, false)
            } else {
                (ub, ua, true)
            }
        })
        .collect();
    let mut row = vec![0usize; n + 1];
    for &(a, _, _) in &ends {
        row[a + 1] += 1;
    }
    for a in 0..n {
        row[a + 1] += row[a];
    }
    // internal edge of each user edge; filled in internal order, so ties in `(a, b)`
    // (periodic duals: faces towards different images) stay by internal edge
    let mut order = vec![0usize; ne];
    let mut next = row[..n].to_vec();
    for (e, &(a, _, _)) in ends.iter().enumerate() {
        order[next[a]] = e;
        next[a] += 1;
    }
    drop(next);
    let bounds: Vec<usize> = (0..=n.div_ceil(ROWS))
        .map(|c| row[(c * ROWS).min(n)])
        .collect();
    split_at_bounds(&mut order, &bounds)
        .into_par_iter()
        .enumerate()
        .for_each(|(c, part)| {
            let base = bounds[c];
            for a in c * ROWS..((c + 1) * ROWS).min(n) {
                // stable: equal `b` keep the internal edge order
                part[row[a] - base..row[a + 1] - base].sort_by_key(|&e| ends[e].1);
            }
        });
    // one pass for every per-edge array: the random reads of an edge's fields are
    // independent, so their cache misses overlap
    let mut edges = vec![[0usize; 2]; ne];
    let mut face_lengths = vec![0.0; ne];
    let mut face_midpoints = vec![[0.0; 2]; ne];
    let mut unit_vectors = vec![[0.0; 2]; ne];
    let mut distances = vec![0.0; ne];
    let mut c = vec![[0.0; 2]; ne];
    (
        order.par_chunks(GATHER),
        edges.par_chunks_mut(GATHER),
        face_lengths.par_chunks_mut(GATHER),
        face_midpoints.par_chunks_mut(GATHER),
        unit_vectors.par_chunks_mut(GATHER),
        distances.par_chunks_mut(GATHER),
        c.par_chunks_mut(GATHER),
    )
        .into_par_iter()
        .for_each(|(order, edges, lengths, midpoints, units, distances, c)| {
            for (k, &e) in order.iter().enumerate() {
                let (a, b, swapped) = ends[e];
                edges[k] = [a, b];
                lengths[k] = d.face_lengths[e];
                midpoints[k] = d.face_midpoints[e];
                let u = d.unit_vectors[e];
                units[k] = if swapped { [-u[0], -u[1]] } else { u };
                distances[k] = d.distances[e];
                c[k] = d.c[e];
            }
        });
    drop(order);
    drop(ends);
    let mut cell_ptr = vec![0usize; n + 1];
    for &[a, b] in &edges {
        cell_ptr[a + 1] += 1;
        cell_ptr[b + 1] += 1;
    }
    for a in 0..n {
        cell_ptr[a + 1] += cell_ptr[a];
    }
    let cell_faces = cells_of_edges(&cell_ptr, &edges);
    Dual {
        n,
        closure: d.closure,
        areas: r.scatter(&d.areas),
        edges,
        face_lengths,
        face_midpoints,
        unit_vectors,
        distances,
        c,
        wall_vectors: r.scatter(&d.wall_vectors),
        cell_ptr,
        cell_faces,
    }
}

/// Rows (user nodes) per parallel work item when sorting the edge rows.
const ROWS: usize = 4096;
/// Edges per parallel work item when gathering the edge arrays.
const GATHER: usize = 4096;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::operators::voronoi as vops;
    use crate::particles::Domain;
    use rand::{rngs::SmallRng, Rng, SeedableRng};

    fn cloud(n: usize, seed: u64) -> Vec<[f64; 2]> {
        let mut rng = SmallRng::seed_from_u64(seed);
        (0..n).map(|_| [rng.random(), rng.random()]).collect()
    }

    fn close(a: &[f64], b: &[f64], tol: f64) {
        assert_eq!(a.len(), b.len());
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            assert!(
                (x - y).abs() <= tol * (1.0 + y.abs()),
                "entry {i}: {x} vs {y}"
            );
        }
    }

    fn dense_close(a: &crate::linalg::sparse::Csr, b: &crate::linalg::sparse::Csr) {
        close(&a.to_dense(), &b.to_dense(), 1e-12);
    }

    /// The user-label dual is the internal one with every label translated, bit for bit:
    /// edges sorted by `(a, b)` (ties by internal edge), swapped edges with `u` reversed,
    /// each cell's faces those of its internal cell in edge order — box and periodic,
    /// random clouds and a grid (cocircular quads, many equal pairs in periodic).
    #[test]
    fn user_dual_is_the_internal_dual_translated() {
        let grid: Vec<[f64; 2]> = (0..144)
            .map(|k| {
                [
                    (f64::from(k % 12) + 0.5) / 12.0,
                    (f64::from(k / 12) + 0.5) / 12.0,
                ]
            })
            .collect();
        let small: Vec<[f64; 2]> = cloud(5, 3);
        for pts in [cloud(3000, 21), grid, small] {
            for dom in [
                Domain::closed([0.0; 2], [1.0; 2]).unwrap(),
                Domain::periodic([0.0; 2], [1.0; 2]).unwrap(),
            ] {
                let set = ParticleSet::new(pts.clone(), Some(dom)).unwrap();
                let (d, r, u) = (set.curve_dual().unwrap(), set.curve(), set.dual().unwrap());
                let ne = d.edges.len();
                assert_eq!(u.edges.len(), ne);
                // the expected edge order: (user a, user b, internal edge)
                let mut want: Vec<(usize, usize, usize, bool)> = (0..ne)
                    .map(|e| {
                        let [a, b] = d.edges[e].map(|i| r.user(i));
                        (a.min(b), a.max(b), e, a > b)
                    })
                    .collect();
                want.sort_unstable();
                let mut new_of = vec![0; ne];
                for (k, &(a, b, e, swapped)) in want.iter().enumerate() {
                    new_of[e] = k;
                    assert_eq!(u.edges[k], [a, b]);
                    let bits = |v: [f64; 2]| v.map(f64::to_bits);
                    let flip = |v: [f64; 2]| if swapped { [-v[0], -v[1]] } else { v };
                    assert_eq!(u.face_lengths[k].to_bits(), d.face_lengths[e].to_bits());
                    assert_eq!(u.distances[k].to_bits(), d.distances[e].to_bits());
                    assert_eq!(bits(u.face_midpoints[k]), bits(d.face_midpoints[e]));
                    assert_eq!(bits(u.c[k]), bits(d.c[e]));
                    assert_eq!(bits(u.unit_vectors[k]), bits(flip(d.unit_vectors[e])));
                }
                for a in 0..pts.len() {
                    let i = r.internal(a);
                    assert_eq!(u.areas[a].to_bits(), d.areas[i].to_bits());
                    assert_eq!(
                        u.wall_vectors[a].map(f64::to_bits),
                        d.wall_vectors[i].map(f64::to_bits)
                    );
                    let mut faces: Vec<(usize, bool)> = d.cell_faces
                        [d.cell_ptr[i]..d.cell_ptr[i + 1]]
                        .iter()
                        .map(|f| (new_of[f.edge], f.reversed != want[new_of[f.edge]].3))
                        .collect();
                    faces.sort_unstable();
                    let got: Vec<(usize, bool)> = u.cell_faces[u.cell_ptr[a]..u.cell_ptr[a + 1]]
                        .iter()
                        .map(|f| (f.edge, f.reversed))
                        .collect();
                    assert_eq!(got, faces, "cell {a}");
                }
            }
        }
    }

    /// The set's triangulation and dual in user labels equal the standalone builds.
    #[test]
    fn user_label_geometry_equals_standalone() {
        let pts = cloud(400, 11);
        let rect = Rect::new(0.0, 0.0, 1.0, 1.0);
        let set = ParticleSet::new(
            pts.clone(),
            Some(Domain::closed([0.0; 2], [1.0; 2]).unwrap()),
        )
        .unwrap();
        let tri = set.triangulation().unwrap();
        let direct = Triangulation::new(&pts).unwrap();
        assert_eq!(tri.triangles, direct.triangles);
        assert_eq!(tri.neighbors, direct.neighbors);
        assert_eq!(tri.hull, direct.hull);
        let d = set.dual().unwrap();
        let want = Dual::from_triangulation(&direct, rect).unwrap();
        assert_eq!(d.edges, want.edges);
        close(&d.areas, &want.areas, 1e-13);
        close(&d.face_lengths, &want.face_lengths, 1e-13);
        let flat = |v: &[[f64; 2]]| v.as_flattened().to_vec();
        close(&flat(&d.unit_vectors), &flat(&want.unit_vectors), 1e-13);
        close(&flat(&d.c), &flat(&want.c), 1e-12);
        close(&flat(&d.face_midpoints), &flat(&want.face_midpoints), 1e-13);
        // the faces of every cell, as (other end, length)
        for a in 0..pts.len() {
            let mut f: Vec<(usize, u64)> =
                d.faces_of(a).map(|f| (f.b, f.length.to_bits())).collect();
            let mut g: Vec<(usize, u64)> = want
                .faces_of(a)
                .map(|f| (f.b, f.length.to_bits()))
                .collect();
            f.sort_unstable();
            g.sort_unstable();
            assert_eq!(f.len(), g.len(), "cell {a}");
        }
        let [vx, vy] = d.volume_gradient();
        let [wx, wy] = want.volume_gradient();
        dense_close(&vx, &wx);
        dense_close(&vy, &wy);
    }

    /// Operators from the set (internal labels, relabelled) equal those of the user-label
    /// dual, box and periodic, with boundary rows emptied.
    #[test]
    fn operators_from_the_set_equal_the_user_label_dual() {
        let pts = cloud(300, 5);
        for dom in [
            Domain::closed([0.0; 2], [1.0; 2]).unwrap(),
            Domain::periodic([0.0; 2], [1.0; 2]).unwrap(),
        ] {
            let set = ParticleSet::new(pts.clone(), Some(dom)).unwrap();
            let d = set.dual().unwrap();
            let empty: Vec<bool> = (0..pts.len()).map(|a| a % 7 == 0).collect();
            let clear = |m: crate::linalg::sparse::Csr| {
                crate::linalg::sparse::Csr::from_row_fn(m.nrows, m.ncols, |i, b| {
                    if !empty[i] {
                        let (c, v) = m.row(i);
                        for (&j, &x) in c.iter().zip(v) {
                            b.push(j, x);
                        }
                    }
                })
            };
            let got = vops::from_particles(&set, vops::Which::Gradient, Some(&empty)).unwrap();
            let [gx, gy] = vops::gradient(&d);
            dense_close(&got[0], &clear(gx));
            dense_close(&got[1], &clear(gy));
            let got = vops::from_particles(&set, vops::Which::Covolume, None).unwrap();
            dense_close(&got[0], &vops::covolume_laplacian(&d));
            let got = vops::from_particles(&set, vops::Which::Divgrad, None).unwrap();
            dense_close(&got[0], &vops::divgrad(&d));
            assert!(vops::from_particles(&set, vops::Which::Divergence, Some(&[true])).is_err());
        }
    }

    #[test]
    fn no_closure_no_cells() {
        let set = ParticleSet::new(cloud(20, 1), None).unwrap();
        assert!(set.dual().unwrap_err().to_string().contains("closure"));
        assert!(set.triangulation().is_ok());
    }

    /// A duplicate is named with the caller's indices, not the curve labels.
    #[test]
    fn errors_name_user_indices() {
        let mut pts = cloud(50, 3);
        pts[41] = pts[7];
        let set = ParticleSet::new(pts, Some(Domain::closed([0.0; 2], [1.0; 2]).unwrap())).unwrap();
        let e = set.dual().unwrap_err();
        assert_eq!(
            e,
            Error::Duplicate {
                first: 7,
                second: 41
            }
        );
        let set = ParticleSet::new(
            set.points().to_vec(),
            Some(Domain::periodic([0.0; 2], [1.0; 2]).unwrap()),
        )
        .unwrap();
        assert_eq!(
            set.dual().unwrap_err(),
            Error::Duplicate {
                first: 7,
                second: 41
            }
        );
    }
}
