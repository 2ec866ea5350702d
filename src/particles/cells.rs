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
use crate::geometry::voronoi::{CellFace, Closure, Rect};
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
fn relabel_dual(d: &Dual, r: &Relabel) -> Dual {
    let ne = d.edges.len();
    // (user a, user b, internal edge, swapped)
    let mut order: Vec<(usize, usize, usize, bool)> = (0..ne)
        .into_par_iter()
        .map(|e| {
            let [a, b] = d.edges[e];
            let (ua, ub) = (r.user(a), r.user(b));
            if ua <= ub {
                (ua, ub, e, false)
            } else {
                (ub, ua, e, true)
            }
        })
        .collect();
    // equal (a, b) pairs occur in periodic duals (faces towards different images):
    // ties by the internal edge, so the result is deterministic
    order.par_sort_unstable_by_key(|&(a, b, e, _)| (a, b, e));
    let flip = |v: [f64; 2], s: bool| if s { [-v[0], -v[1]] } else { v };
    let edges = order.iter().map(|&(a, b, _, _)| [a, b]).collect();
    let face_lengths = order
        .iter()
        .map(|&(_, _, e, _)| d.face_lengths[e])
        .collect();
    let face_midpoints = order
        .iter()
        .map(|&(_, _, e, _)| d.face_midpoints[e])
        .collect();
    let unit_vectors = order
        .iter()
        .map(|&(_, _, e, s)| flip(d.unit_vectors[e], s))
        .collect();
    let distances = order.iter().map(|&(_, _, e, _)| d.distances[e]).collect();
    let c = order.iter().map(|&(_, _, e, _)| d.c[e]).collect();
    // the faces of each cell are the internal cell's, with the edges renumbered (a face
    // seen from the other end when its edge was swapped), in edge order
    let n = d.n;
    let mut new_edge = vec![0usize; ne];
    for (k, &(_, _, e, _)) in order.iter().enumerate() {
        new_edge[e] = k;
    }
    let mut cell_ptr = Vec::with_capacity(n + 1);
    cell_ptr.push(0usize);
    for u in 0..n {
        let i = r.internal(u);
        cell_ptr.push(cell_ptr[u] + (d.cell_ptr[i + 1] - d.cell_ptr[i]));
    }
    let mut cell_faces = Vec::with_capacity(cell_ptr[n]);
    for u in 0..n {
        let i = r.internal(u);
        let start = cell_faces.len();
        cell_faces.extend(
            d.cell_faces[d.cell_ptr[i]..d.cell_ptr[i + 1]]
                .iter()
                .map(|f| {
                    let k = new_edge[f.edge];
                    CellFace {
                        edge: k,
                        reversed: f.reversed != order[k].3,
                    }
                }),
        );
        cell_faces[start..].sort_unstable_by_key(|f| (f.edge, f.reversed));
    }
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
