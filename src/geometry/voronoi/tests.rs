//! Tests of the dual against exact answers: a brute-force Delaunay oracle, closure of
//! every cell, area sums, regular grids, and finite differences of the cell areas.

use super::*;
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

pub(crate) const SEED: u64 = 0x5eed_7020;

/// `n` uniform points in `rect` (seeded).
pub(crate) fn random_points(n: usize, seed: u64, rect: Rect) -> Vec<[f64; 2]> {
    let mut rng = SmallRng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            [
                rect.x0 + rect.width() * rng.random::<f64>(),
                rect.y0 + rect.height() * rng.random::<f64>(),
            ]
        })
        .collect()
}

/// Triangles with vertex `a` in `only` (all if `None`) whose open circumdisk holds no
/// point: the Delaunay triangles of a set in general position, O(n⁴), counter-clockwise.
pub(crate) fn brute_delaunay(points: &[[f64; 2]], only: Option<usize>) -> Vec<[usize; 3]> {
    let n = points.len();
    let mut tri = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            for k in j + 1..n {
                if let Some(m) = only {
                    if i >= m && j >= m && k >= m {
                        continue;
                    }
                }
                let (a, b, c) = (coord(points[i]), coord(points[j]), coord(points[k]));
                let o = orient2d(a, b, c);
                if o == 0.0 {
                    continue;
                }
                let t = if o > 0.0 { [i, j, k] } else { [i, k, j] };
                let (a, b, c) = (
                    coord(points[t[0]]),
                    coord(points[t[1]]),
                    coord(points[t[2]]),
                );
                let empty = (0..n)
                    .filter(|&d| d != i && d != j && d != k)
                    .all(|d| incircle(a, b, c, coord(points[d])) < 0.0);
                if empty {
                    tri.push(t);
                }
            }
        }
    }
    tri
}

/// Points of an `nx × ny` grid `(x0 + i h, y0 + j h)` (index `i + nx j`) and its
/// triangulation with every square cut along the same diagonal.
pub(crate) fn grid(
    nx: usize,
    ny: usize,
    h: f64,
    x0: f64,
    y0: f64,
) -> (Vec<[f64; 2]>, Vec<[usize; 3]>) {
    let mut pts = Vec::with_capacity(nx * ny);
    for j in 0..ny {
        for i in 0..nx {
            #[allow(clippy::cast_precision_loss)]
            pts.push([x0 + i as f64 * h, y0 + j as f64 * h]);
        }
    }
    (pts, grid_triangles(nx, ny, |i, j| Some(i + nx * j)))
}

/// Triangles of the lattice squares whose four corners exist (`id(i, j)`).
pub(crate) fn grid_triangles(
    nx: usize,
    ny: usize,
    id: impl Fn(usize, usize) -> Option<usize>,
) -> Vec<[usize; 3]> {
    let mut tri = Vec::new();
    for j in 0..ny - 1 {
        for i in 0..nx - 1 {
            if let (Some(a), Some(b), Some(c), Some(d)) =
                (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1))
            {
                tri.push([a, b, c]);
                tri.push([a, c, d]);
            }
        }
    }
    tri
}

/// Triangulation of a periodic extension of a lattice `(x0 + i h, y0 + j h)`.
pub(crate) fn lattice_extension_triangles(
    ext: &PeriodicExtension,
    h: f64,
    x0: f64,
    y0: f64,
) -> Vec<[usize; 3]> {
    #[allow(clippy::cast_possible_truncation)]
    let ij: Vec<[i64; 2]> = ext
        .points
        .iter()
        .map(|p| {
            [
                ((p[0] - x0) / h).round() as i64,
                ((p[1] - y0) / h).round() as i64,
            ]
        })
        .collect();
    let (imin, jmin) = (
        ij.iter().map(|v| v[0]).min().unwrap(),
        ij.iter().map(|v| v[1]).min().unwrap(),
    );
    #[allow(clippy::cast_sign_loss, clippy::cast_possible_truncation)]
    let (nx, ny) = (
        (ij.iter().map(|v| v[0]).max().unwrap() - imin + 1) as usize,
        (ij.iter().map(|v| v[1]).max().unwrap() - jmin + 1) as usize,
    );
    let mut id = vec![None; nx * ny];
    for (k, v) in ij.iter().enumerate() {
        #[allow(clippy::cast_sign_loss, clippy::cast_possible_truncation)]
        let (i, j) = ((v[0] - imin) as usize, (v[1] - jmin) as usize);
        id[i + nx * j] = Some(k);
    }
    grid_triangles(nx, ny, |i, j| id[i + nx * j])
}

/// Largest |entry| of a slice of 2-vectors.
fn max_abs2(v: &[[f64; 2]]) -> f64 {
    v.iter()
        .fold(0.0f64, |m, x| m.max(x[0].abs()).max(x[1].abs()))
}

/// Invariants every dual must satisfy: cells closed, faces on the bisectors, pyramid
/// formula for the area of closed cells, positive areas.
pub(crate) fn check_invariants(d: &Dual) {
    let scale = d.distances.iter().copied().fold(0.0f64, f64::max);
    for a in 0..d.n {
        assert!(d.areas[a] > 0.0, "cell {a} has area {}", d.areas[a]);
        let s = d.face_vector_sum(a);
        let w = d.wall_vectors[a];
        assert!(
            (s[0] + w[0]).abs() <= 1e-13 * scale && (s[1] + w[1]).abs() <= 1e-13 * scale,
            "cell {a} not closed: faces {s:?}, walls {w:?}"
        );
        if w == [0.0, 0.0] {
            // closed by its faces alone: V_a = Σ_b A_ab (r_ab/2) / 2
            let pyr: f64 = d.faces_of(a).map(|f| 0.25 * f.length * f.r).sum();
            assert!(
                (pyr - d.areas[a]).abs() <= 1e-13 * d.areas[a],
                "cell {a}: {pyr} vs {}",
                d.areas[a]
            );
        }
    }
    for e in 0..d.num_edges() {
        // c_ab is transversal: the face midpoint lies on the bisector
        let (u, c) = (d.unit_vectors[e], d.c[e]);
        assert!(
            (u[0] * c[0] + u[1] * c[1]).abs() <= 1e-13 * scale,
            "edge {e}: c·u ≠ 0"
        );
        assert!(d.face_lengths[e] >= 0.0);
    }
}

fn assert_rel(x: f64, exact: f64, tol: f64, what: &str) {
    assert!(
        (x - exact).abs() <= tol * exact.abs(),
        "{what}: {x} vs {exact} (rel {:e})",
        (x - exact).abs() / exact.abs()
    );
}

#[test]
fn box_random_cloud_areas_sum_and_cells_close() {
    let rect = Rect::new(0.0, 0.0, 1.0, 1.0);
    for (n, seed) in [(12, SEED), (25, SEED + 1), (40, SEED + 2)] {
        let pts = random_points(n, seed, rect);
        let tri = brute_delaunay(&pts, None);
        let d = Dual::from_box(&pts, &tri, rect).unwrap();
        assert_rel(d.areas.iter().sum(), 1.0, 1e-12, "Σ V_a");
        check_invariants(&d);
        // some cells are interior (no wall), some are clipped
        assert!(d.wall_vectors.contains(&[0.0, 0.0]));
        assert!(d.wall_vectors.iter().any(|w| *w != [0.0, 0.0]));
        // each edge of the triangulation appears exactly once
        let ntri_edges = {
            let mut e: Vec<[usize; 2]> = tri
                .iter()
                .flat_map(|t| {
                    [0, 1, 2].map(|i| {
                        let (p, q) = (t[i], t[(i + 1) % 3]);
                        [p.min(q), p.max(q)]
                    })
                })
                .collect();
            e.sort_unstable();
            e.dedup();
            e
        };
        assert_eq!(d.edges, ntri_edges);
    }
}

#[test]
fn box_not_at_origin_and_scaled() {
    // same cloud mapped to [1e6, 1e6 + 1e-3]²: areas scale by 1e-6, the sum is exact to 1e-12
    let unit = Rect::new(0.0, 0.0, 1.0, 1.0);
    let pts = random_points(30, SEED + 3, unit);
    let tri = brute_delaunay(&pts, None);
    let (o, s) = (1e6, 1e-3);
    let moved: Vec<[f64; 2]> = pts.iter().map(|p| [o + s * p[0], o + s * p[1]]).collect();
    let rect = Rect::new(o, o, o + s, o + s);
    let d = Dual::from_box(&moved, &tri, rect).unwrap();
    assert_rel(
        d.areas.iter().sum(),
        rect.area(),
        1e-12,
        "Σ V_a (offset 1e6)",
    );
    check_invariants(&d);
    // the same (rounded) points mapped back to the unit square by the actual (rounded) box
    // width w = (o + s) − o: areas scale by w²
    let w = rect.width();
    assert_eq!(w, rect.height());
    let back: Vec<[f64; 2]> = moved
        .iter()
        .map(|p| [(p[0] - o) / w, (p[1] - o) / w])
        .collect();
    let d0 = Dual::from_box(&back, &tri, unit).unwrap();
    for a in 0..30 {
        assert_rel(d.areas[a], d0.areas[a] * w * w, 1e-12, "scaled area");
    }
}

#[test]
fn regular_grid_cells_are_squares_and_diagonals_have_zero_faces() {
    // binary spacing: coordinates exact, every square exactly cocircular
    for (nx, h) in [(8usize, 0.125), (10, 0.1)] {
        let (pts, tri) = grid(nx, nx, h, 0.5 * h, 0.5 * h);
        let rect = Rect::new(0.0, 0.0, 1.0, 1.0);
        let d = Dual::from_box(&pts, &tri, rect).unwrap();
        check_invariants(&d);
        assert_rel(d.areas.iter().sum(), 1.0, 1e-12, "Σ V_a");
        for a in 0..d.n {
            assert_rel(d.areas[a], h * h, 1e-13, "grid cell area");
        }
        for e in 0..d.num_edges() {
            let [a, b] = d.edges[e];
            let diag = pts[a][0] != pts[b][0] && pts[a][1] != pts[b][1];
            if diag {
                if h == 0.125 {
                    assert_eq!(d.face_lengths[e], 0.0, "diagonal {a}-{b}");
                } else {
                    assert!(
                        d.face_lengths[e] <= 1e-13 * h,
                        "diagonal {a}-{b}: {}",
                        d.face_lengths[e]
                    );
                }
            } else {
                assert_rel(d.face_lengths[e], h, 1e-13, "axis face");
                assert!(max_abs2(&[d.c[e]]) <= 1e-13 * h);
            }
        }
    }
}

/// Dense `∂V_a/∂r_b` by central differences: column `b`, component `comp`.
fn fd_column(
    pts: &[[f64; 2]],
    b: usize,
    comp: usize,
    delta: f64,
    areas: impl Fn(&[[f64; 2]]) -> Vec<f64>,
) -> Vec<f64> {
    let mut p = pts.to_vec();
    p[b][comp] += delta;
    let vp = areas(&p);
    p[b][comp] -= 2.0 * delta;
    let vm = areas(&p);
    vp.iter()
        .zip(&vm)
        .map(|(x, y)| (x - y) / (2.0 * delta))
        .collect()
}

fn check_fd(n: usize, vg: &[Csr; 2], cols: &[usize], fd: impl Fn(usize, usize) -> Vec<f64>) {
    for comp in 0..2 {
        let dense = vg[comp].to_dense();
        for &b in cols {
            let col: Vec<f64> = (0..n).map(|a| dense[a * n + b]).collect();
            let num = fd(b, comp);
            let scale = col.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            assert!(scale > 0.0);
            for a in 0..n {
                assert!(
                    (col[a] - num[a]).abs() <= 1e-6 * scale,
                    "dV_{a}/dr_{b}[{comp}] = {} but finite differences give {}",
                    col[a],
                    num[a]
                );
            }
            // the total area is fixed: each column sums to zero
            assert!(col.iter().sum::<f64>().abs() <= 1e-13 * scale);
        }
    }
}

#[test]
fn box_volume_derivatives_match_finite_differences() {
    let rect = Rect::new(0.0, 0.0, 1.0, 1.0);
    let pts = random_points(30, SEED + 4, rect);
    let tri = brute_delaunay(&pts, None);
    let d = Dual::from_box(&pts, &tri, rect).unwrap();
    let vg = d.volume_gradient();
    let areas = |p: &[[f64; 2]]| Dual::from_box(p, &tri, rect).unwrap().areas;
    // every particle: interior ones and those whose cells touch the walls
    let cols: Vec<usize> = (0..30).collect();
    check_fd(30, &vg, &cols, |b, comp| {
        fd_column(&pts, b, comp, 1e-6, areas)
    });
}

#[test]
fn periodic_random_cloud() {
    let rect = Rect::new(0.0, 0.0, 1.0, 1.0);
    let pts = random_points(14, SEED + 5, rect);
    let ext = periodic_extension(&pts, rect, 0.6).unwrap();
    assert!(ext
        .points
        .iter()
        .all(|p| p[0] >= -0.6 && p[0] <= 1.6 && p[1] >= -0.6 && p[1] <= 1.6));
    let tri = brute_delaunay(&ext.points, Some(ext.n));
    let need = ext.margin_needed(&tri).unwrap();
    assert!(need < 0.6, "margin needed {need}");
    let d = Dual::from_periodic(&ext, &tri).unwrap();
    check_invariants(&d);
    assert_rel(d.areas.iter().sum(), 1.0, 1e-12, "Σ V_a periodic");
    assert!(d.wall_vectors.iter().all(|w| *w == [0.0, 0.0]));
    for e in 0..d.num_edges() {
        let m = d.face_midpoints[e];
        assert!((0.0..1.0).contains(&m[0]) && (0.0..1.0).contains(&m[1]));
    }
    // every original has its full fan: Σ of faces of all cells = 2 × Σ edges
    let total: usize = (0..d.n).map(|a| d.faces_of(a).count()).sum();
    assert_eq!(total, 2 * d.num_edges());

    // finite differences: move the original and all its images
    let vg = d.volume_gradient();
    let areas_of = |e: &PeriodicExtension| Dual::from_periodic(e, &tri).unwrap().areas;
    let cols: Vec<usize> = (0..14).collect();
    check_fd(14, &vg, &cols, |b, comp| {
        let delta = 1e-6;
        let mut e = ext.clone();
        let mv = |e: &mut PeriodicExtension, s: f64| {
            for j in 0..e.points.len() {
                if e.origin[j] == b {
                    e.points[j][comp] += s;
                }
            }
        };
        mv(&mut e, delta);
        let vp = areas_of(&e);
        mv(&mut e, -2.0 * delta);
        let vm = areas_of(&e);
        vp.iter()
            .zip(&vm)
            .map(|(x, y)| (x - y) / (2.0 * delta))
            .collect()
    });
}

#[test]
fn periodic_regular_grid_and_single_point() {
    let rect = Rect::new(0.0, 0.0, 1.0, 1.0);
    for nx in [1usize, 2, 4] {
        #[allow(clippy::cast_precision_loss)]
        let h = 1.0 / nx as f64;
        let (pts, _) = grid(nx, nx, h, 0.5 * h, 0.5 * h);
        let ext = periodic_extension(&pts, rect, 1.0).unwrap();
        let tri = lattice_extension_triangles(&ext, h, 0.5 * h, 0.5 * h);
        let d = Dual::from_periodic(&ext, &tri).unwrap();
        check_invariants(&d);
        assert_rel(d.areas.iter().sum(), 1.0, 1e-12, "Σ V_a");
        for a in 0..d.n {
            assert_rel(d.areas[a], h * h, 1e-13, "periodic grid cell");
            // four faces of length h, the rest (diagonals) exactly zero
            let faces: Vec<f64> = d
                .faces_of(a)
                .map(|f| f.length)
                .filter(|&l| l > 0.0)
                .collect();
            assert_eq!(faces.len(), 4, "cell {a}: {faces:?}");
            assert!(faces.iter().all(|&l| (l - h).abs() <= 1e-14));
        }
        if nx == 1 {
            // one point: only self-edges, through images
            assert!(d.edges.iter().all(|e| *e == [0, 0]));
        }
        // volume derivatives on a lattice: ∂V_a/∂r_a = 0 by symmetry, ∂V_a/∂r_b = (h/2) u_ab
        // for an axis neighbour (summed over images: zero for nx ≤ 2), rows sum to zero
        let vg = d.volume_gradient();
        for (k, m) in vg.iter().enumerate() {
            let dense = m.to_dense();
            for a in 0..d.n {
                let row = &dense[a * d.n..(a + 1) * d.n];
                assert!(row.iter().sum::<f64>().abs() <= 1e-14, "row sum");
                for b in 0..d.n {
                    let dx = [pts[b][0] - pts[a][0], pts[b][1] - pts[a][1]];
                    let axis_nb = nx > 2
                        && ((dx[k].abs() - h).abs() < 1e-12
                            || (dx[k].abs() - (1.0 - h)).abs() < 1e-12)
                        && dx[1 - k] == 0.0;
                    let exact = if axis_nb {
                        0.5 * h
                            * (if (dx[k] - h).abs() < 1e-12 || (dx[k] + 1.0 - h).abs() < 1e-12 {
                                1.0
                            } else {
                                -1.0
                            })
                    } else {
                        0.0
                    };
                    assert!(
                        (row[b] - exact).abs() <= 1e-14,
                        "dV_{a}/dr_{b}[{k}] = {} vs {exact}",
                        row[b]
                    );
                }
            }
        }
    }
}

#[test]
fn periodic_rejects_a_small_margin() {
    let rect = Rect::new(0.0, 0.0, 1.0, 1.0);
    let pts = random_points(14, SEED + 5, rect);
    let ext = periodic_extension(&pts, rect, 0.05).unwrap();
    let tri = brute_delaunay(&ext.points, None);
    let need = ext.margin_needed(&tri).unwrap();
    assert!(need > 0.05);
    let err = Dual::from_periodic(&ext, &tri).unwrap_err();
    assert!(
        matches!(err, Error::InvalidInput(ref m) if m.contains("margin")),
        "{err}"
    );
}

#[test]
fn periodic_with_grows_the_margin() {
    let rect = Rect::new(-1.0, 2.0, 1.0, 3.0);
    let pts = random_points(10, SEED + 6, rect);
    let mut calls = Vec::new();
    let d = Dual::periodic_with(&pts, rect, |p| {
        calls.push(p.len());
        Ok(brute_delaunay(p, Some(10)))
    })
    .unwrap();
    assert_rel(d.areas.iter().sum(), 2.0, 1e-12, "Σ V_a");
    check_invariants(&d);
    assert!(!calls.is_empty());
}

#[test]
fn bad_input_is_reported() {
    let rect = Rect::new(0.0, 0.0, 1.0, 1.0);
    let pts = vec![[0.1, 0.1], [0.9, 0.1], [0.5, 0.9], [0.5, 0.4]];
    let tri = brute_delaunay(&pts, None);
    assert!(Dual::from_box(&pts, &tri, rect).is_ok());
    let msg = |r: Result<Dual>| r.unwrap_err().to_string();
    assert!(
        msg(Dual::from_box(&pts, &tri, Rect::new(0.0, 0.0, 0.5, 1.0))).contains("outside the box")
    );
    assert!(msg(Dual::from_box(&pts, &tri, Rect::new(0.0, 0.0, -1.0, 1.0))).contains("x1 > x0"));
    assert!(msg(Dual::from_box(&pts, &[[0, 1, 7]], rect)).contains("out of range"));
    assert!(msg(Dual::from_box(&pts, &[[0, 2, 1]], rect)).contains("counter-clockwise"));
    assert!(
        msg(Dual::from_box(&pts, &[[0, 1, 2]], rect)).contains("point 3 belongs to no triangle")
    );
    assert!(msg(Dual::from_box(&pts, &[], rect)).contains("no triangles"));
    let nan = vec![[0.1, 0.1], [0.9, f64::NAN], [0.5, 0.9]];
    assert_eq!(
        Dual::from_box(&nan, &[[0, 1, 2]], rect).unwrap_err(),
        Error::NonFinite { index: 1 }
    );
    assert!(periodic_extension(&[[1.0, 0.5]], rect, 0.5)
        .unwrap_err()
        .to_string()
        .contains("period"));
    assert!(periodic_extension(&[[0.5, 0.5]], rect, 0.0).is_err());
    assert!(periodic_extension(&[[0.5, 0.5]], rect, 1e9)
        .unwrap_err()
        .to_string()
        .contains("at most 64 periods"));
}

/// Triangular lattice (`m × m`, interior points jittered by ±10 % of the spacing) and its
/// closed-form Delaunay triangulation, as in `benches/voronoi.rs`. The boundary points stay
/// on the lattice, and the zigzag of the left and right sides gets its thin triangles.
fn jittered_lattice(m: usize, seed: u64) -> (Vec<[f64; 2]>, Vec<[usize; 3]>, Rect) {
    let dy = 3f64.sqrt() / 2.0;
    let mut rng = SmallRng::seed_from_u64(seed);
    let mut pts = Vec::with_capacity(m * m);
    for j in 0..m {
        for i in 0..m {
            #[allow(clippy::cast_precision_loss)]
            let (x, y) = (i as f64 + 0.5 * (j % 2) as f64, j as f64 * dy);
            let s = if i == 0 || j == 0 || i == m - 1 || j == m - 1 {
                0.0
            } else {
                0.1
            };
            pts.push([
                x + s * (2.0 * rng.random::<f64>() - 1.0),
                y + s * (2.0 * rng.random::<f64>() - 1.0),
            ]);
        }
    }
    let id = |i: usize, j: usize| i + m * j;
    let mut tri = Vec::new();
    for j in 0..m - 1 {
        for i in 0..m - 1 {
            if j % 2 == 0 {
                tri.push([id(i, j), id(i + 1, j), id(i, j + 1)]);
                tri.push([id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
            } else {
                tri.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                tri.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
    }
    for j in 0..m.saturating_sub(2) {
        if j % 2 == 0 {
            tri.push([id(0, j), id(0, j + 1), id(0, j + 2)]);
        } else {
            tri.push([id(m - 1, j), id(m - 1, j + 2), id(m - 1, j + 1)]);
        }
    }
    #[allow(clippy::cast_precision_loss)]
    let rect = Rect::new(-1.0, -1.0, m as f64 + 1.0, m as f64 * dy + 1.0);
    (pts, tri, rect)
}

#[test]
fn jittered_lattice_is_delaunay_and_large_duals_close() {
    // the closed-form triangulation is the Delaunay one (brute force on a small lattice)
    for m in [7, 8] {
        let (pts, tri, _) = jittered_lattice(m, SEED + 7);
        let mut a: Vec<[usize; 3]> = tri
            .iter()
            .map(|t| {
                let mut s = *t;
                s.sort_unstable();
                s
            })
            .collect();
        let mut b: Vec<[usize; 3]> = brute_delaunay(&pts, None)
            .iter()
            .map(|t| {
                let mut s = *t;
                s.sort_unstable();
                s
            })
            .collect();
        a.sort_unstable();
        b.sort_unstable();
        assert_eq!(a, b);
    }
    // 40 000 particles: areas sum to the box, every cell closes
    let (pts, tri, rect) = jittered_lattice(200, SEED + 8);
    let d = Dual::from_box(&pts, &tri, rect).unwrap();
    assert_rel(d.areas.iter().sum(), rect.area(), 1e-12, "Σ V_a");
    check_invariants(&d);
}

/// `x` and `y` agree to `tol` relative to `scale`.
fn assert_close(x: f64, y: f64, scale: f64, tol: f64, what: &str) {
    assert!(
        (x - y).abs() <= tol * scale,
        "{what}: {x} vs {y} (scale {scale})"
    );
}

/// Every field of `d` equals the polygon-clipping reference to round-off (`h` = length scale).
fn assert_matches_clipping(d: &Dual, r: &Dual, h: f64) {
    assert_eq!(d.edges, r.edges);
    assert_eq!(d.cell_ptr, r.cell_ptr);
    assert_eq!(d.cell_faces, r.cell_faces);
    for a in 0..d.n {
        assert_close(d.areas[a], r.areas[a], h * h, 1e-12, "area");
        for k in 0..2 {
            assert_close(d.wall_vectors[a][k], r.wall_vectors[a][k], h, 1e-12, "wall");
        }
    }
    for e in 0..d.num_edges() {
        // cocircular diagonals and faces clipped away are exactly zero in both
        assert_eq!(
            d.face_lengths[e] == 0.0,
            r.face_lengths[e] == 0.0,
            "edge {e}"
        );
        assert_close(d.face_lengths[e], r.face_lengths[e], h, 1e-12, "A_ab");
        assert_eq!(d.distances[e], r.distances[e]);
        assert_eq!(d.unit_vectors[e], r.unit_vectors[e]);
        for k in 0..2 {
            assert_close(
                d.face_midpoints[e][k],
                r.face_midpoints[e][k],
                h,
                1e-12,
                "mid",
            );
            assert_close(d.c[e][k], r.c[e][k], h, 1e-12, "c_ab");
        }
    }
}

#[test]
fn per_edge_faces_match_polygon_clipping() {
    // random cloud (brute-force Delaunay), also far from the origin and in a loose box
    let unit = Rect::new(0.0, 0.0, 1.0, 1.0);
    let pts = random_points(60, SEED + 30, unit);
    let tri = brute_delaunay(&pts, None);
    for (o, s, pad) in [(0.0, 1.0, 0.0), (1e6, 1e-3, 0.0), (-3.0, 2.0, 0.25)] {
        let moved: Vec<[f64; 2]> = pts.iter().map(|p| [o + s * p[0], o + s * p[1]]).collect();
        let rect = Rect::new(o - pad * s, o - pad * s, o + s, o + (1.0 + pad) * s);
        let d = Dual::from_box(&moved, &tri, rect).unwrap();
        let r = Dual::from_box_by_clipping(&moved, &tri, rect).unwrap();
        assert_matches_clipping(&d, &r, s);
    }
    // exactly cocircular grid squares, on and inside the box
    let (pts, tri) = grid(9, 7, 0.125, 0.0, 0.0);
    for rect in [
        Rect::new(0.0, 0.0, 1.0, 0.75),
        Rect::new(-0.5, -0.25, 1.5, 1.0),
    ] {
        let d = Dual::from_box(&pts, &tri, rect).unwrap();
        let r = Dual::from_box_by_clipping(&pts, &tri, rect).unwrap();
        assert_matches_clipping(&d, &r, 1.0);
    }
    // jittered lattice with thin hull triangles
    let (pts, tri, rect) = jittered_lattice(30, SEED + 31);
    let d = Dual::from_box(&pts, &tri, rect).unwrap();
    let r = Dual::from_box_by_clipping(&pts, &tri, rect).unwrap();
    assert_matches_clipping(&d, &r, 30.0);
}

#[test]
fn from_triangulation_equals_from_box() {
    let unit = Rect::new(0.0, 0.0, 1.0, 1.0);
    for (n, seed) in [(5, SEED + 40), (2000, SEED + 41)] {
        let pts = random_points(n, seed, unit);
        let t = Triangulation::new(&pts).unwrap();
        let d = Dual::from_triangulation(&t, unit).unwrap();
        assert_eq!(d, Dual::from_box(&pts, &t.triangles, unit).unwrap());
        let r = Dual::from_box_by_clipping(&pts, &t.triangles, unit).unwrap();
        assert_matches_clipping(&d, &r, 1.0);
    }
    // grid with cocircular squares: partdiff's Delaunay picks the diagonals
    let (pts, _) = grid(12, 10, 0.25, 0.0, 0.0);
    let t = Triangulation::new(&pts).unwrap();
    let rect = Rect::new(0.0, 0.0, 2.75, 2.25);
    let d = Dual::from_triangulation(&t, rect).unwrap();
    assert_eq!(d, Dual::from_box(&pts, &t.triangles, rect).unwrap());
    assert!(d.face_lengths.contains(&0.0));
    // points outside the box and merged duplicates are rejected
    let small = Rect::new(0.0, 0.0, 1.0, 1.0);
    assert!(matches!(
        Dual::from_triangulation(&t, small),
        Err(Error::InvalidInput(_))
    ));
    let mut dup = random_points(20, SEED + 42, unit);
    dup.push(dup[3]);
    let t = Triangulation::with_duplicates(&dup, crate::geometry::delaunay::DuplicatePolicy::Merge)
        .unwrap();
    assert!(matches!(
        Dual::from_triangulation(&t, unit),
        Err(Error::InvalidInput(_))
    ));
}

/// Regression (fuzz find): a cluster of extent ~1e-13 in a unit period gave cells that do
/// not close (`Σ_b A_ab u_ab = 1e-3`). Two causes: the far vertices of the wedge-shaped
/// cells were intersections of nearly parallel bisector lines (now circumcentres of the
/// three points, exact enough); and the periodic images are rounded (`y − 1` is not
/// exact), which moves the images by 1e-16 and, with the bisectors of points 1e-13 apart,
/// the faces by 1e-3, differently as seen from either cell. The second is not fixable in
/// double precision (the error is about `ε · period / spacing`): the dual now checks
/// that both cells measure every face alike (to `1e-9` relative) and raises otherwise.
#[test]
fn periodic_tight_cluster_closes_or_is_refused() {
    let rect = Rect::new(0.0, 0.0, 1.0, 1.0);
    let base = random_points(59, SEED + 77, rect);
    let cluster = |s: f64| -> Vec<[f64; 2]> {
        base.iter()
            .map(|p| [0.6451 + s * p[0], 0.2996 + s * p[1]])
            .collect()
    };
    let closed_to = |d: &Dual, tol: f64| {
        for a in 0..d.n {
            let f = d.face_vector_sum(a);
            assert!(f[0].abs() <= tol && f[1].abs() <= tol, "cell {a}: {f:?}");
        }
        assert_rel(d.areas.iter().sum(), 1.0, 1e-12, "Σ V_a");
    };
    for s in [1e-2, 1e-4, 1e-6] {
        let d = Dual::periodic(&cluster(s), rect).unwrap();
        closed_to(&d, 1e-13 / s);
    }
    match Dual::periodic(&cluster(2.6e-13), rect) {
        Ok(d) => closed_to(&d, 1e-8),
        Err(Error::InvalidInput(m)) => assert!(m.contains("too close together"), "{m}"),
        Err(e) => panic!("{e}"),
    }
}

/// Regression (fuzz find): a cluster of extent 1e-50 in a unit box (box cells clipped as
/// polygons) gave a cell of negative area.
#[test]
fn box_tight_cluster_matches_clipping_reference() {
    let rect = Rect::new(0.0, 0.0, 1.0, 1.0);
    let base = random_points(60, SEED + 78, rect);
    for s in [1e-50, 1e-13] {
        let pts: Vec<[f64; 2]> = base.iter().map(|p| [s * p[0], s * p[1]]).collect();
        let tri = brute_delaunay(&pts, None);
        let d = Dual::from_box(&pts, &tri, rect).unwrap();
        assert!(d.areas.iter().all(|&a| a > 0.0));
        assert_rel(d.areas.iter().sum(), 1.0, 1e-12, "Σ V_a");
        let reference = Dual::from_box_by_clipping(&pts, &tri, rect).unwrap();
        for a in 0..d.n {
            // closure on the scale of the cell (faces of length ~1 here)
            let (f, w) = (d.face_vector_sum(a), d.wall_vectors[a]);
            assert!(
                (f[0] + w[0]).abs() <= 1e-13 && (f[1] + w[1]).abs() <= 1e-13,
                "cell {a}"
            );
            assert_rel(
                d.areas[a],
                reference.areas[a],
                1e-10,
                "cell area vs clipping",
            );
        }
        for e in 0..d.num_edges() {
            let (l, r) = (d.face_lengths[e], reference.face_lengths[e]);
            assert!(
                (l - r).abs() <= 1e-10 * r.max(1e-12),
                "edge {e}: {l} vs {r}"
            );
        }
    }
}
