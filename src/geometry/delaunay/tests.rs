//! Unit tests of the triangulation: sanity checks on degenerate families, a
//! brute-force empty-circle oracle, uniqueness under permutation of the input,
//! grid diagonals, errors, point location and adjacency.

use super::predicates::{incircle, orient2d};
use super::*;
use rand::rngs::SmallRng;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use std::collections::{BTreeSet, HashSet};

const SEED: u64 = 0x5eed;

fn random_cloud(n: usize, seed: u64) -> Vec<[f64; 2]> {
    let mut rng = SmallRng::seed_from_u64(seed);
    (0..n)
        .map(|_| [rng.random::<f64>(), rng.random::<f64>()])
        .collect()
}

/// `nx × ny` grid `origin + i·u + j·v`, index `i·ny + j`.
fn grid(nx: usize, ny: usize, origin: [f64; 2], u: [f64; 2], v: [f64; 2]) -> Vec<[f64; 2]> {
    let mut p = Vec::with_capacity(nx * ny);
    for i in 0..nx {
        for j in 0..ny {
            let (fi, fj) = (i as f64, j as f64);
            p.push([
                origin[0] + fi * u[0] + fj * v[0],
                origin[1] + fi * u[1] + fj * v[1],
            ]);
        }
    }
    p
}

fn check(points: &[[f64; 2]]) -> Triangulation {
    let t = Triangulation::new(points).unwrap();
    t.sanity_check().unwrap();
    t
}

/// Independent oracle, O(n · triangles): no point strictly inside any circumcircle
/// (plain exact in-circle, no perturbation), and hull = brute-force convex hull
/// vertex set (points with some supporting line... computed as: not strictly inside
/// and not strictly inside any hull edge's interior side).
fn brute_force_delaunay(t: &Triangulation) {
    // the exact predicates in the exact power-of-two frame (they must not over/underflow)
    let frame = crate::geometry::frame::Frame::of(&t.points, &[], 180, "points").unwrap();
    let p = &frame.points(&t.points);
    for (k, v) in t.triangles.iter().enumerate() {
        for (i, &q) in p.iter().enumerate() {
            if t.merged[i] != i || v.contains(&i) {
                continue;
            }
            assert!(
                incircle(p[v[0]], p[v[1]], p[v[2]], q) <= 0.0,
                "point {i} strictly inside the circumcircle of triangle {k}"
            );
        }
    }
    // every point is on the left of (or on) every hull edge
    let h = &t.hull;
    for e in 0..h.len() {
        let (a, b) = (p[h[e]], p[h[(e + 1) % h.len()]]);
        for q in p {
            assert!(orient2d(a, b, *q) >= 0.0, "point outside hull edge {e}");
        }
    }
}

/// Sorted triangle set, each triangle rotated to start at its smallest index.
fn canonical(t: &Triangulation) -> BTreeSet<[usize; 3]> {
    t.triangles
        .iter()
        .map(|v| {
            let m = (0..3).min_by_key(|&j| v[j]).unwrap();
            [v[m], v[(m + 1) % 3], v[(m + 2) % 3]]
        })
        .collect()
}

/// Which diagonal cuts each cell of a grid built by [`grid`]: `true` for
/// `(i, j)–(i+1, j+1)`. Panics if a cell has neither or both.
fn diagonals(t: &Triangulation, nx: usize, ny: usize) -> Vec<bool> {
    let edges: HashSet<[usize; 2]> = t.edges().into_iter().collect();
    let id = |i: usize, j: usize| i * ny + j;
    let e = |a: usize, b: usize| edges.contains(&[a.min(b), a.max(b)]);
    let mut out = Vec::new();
    for i in 0..nx - 1 {
        for j in 0..ny - 1 {
            let main = e(id(i, j), id(i + 1, j + 1));
            let anti = e(id(i + 1, j), id(i, j + 1));
            assert!(main != anti, "cell ({i}, {j}): main {main}, anti {anti}");
            out.push(main);
        }
    }
    out
}

#[test]
fn random_clouds_pass_sanity_and_brute_force() {
    for (k, n) in [3usize, 4, 5, 7, 10, 31, 100, 257].into_iter().enumerate() {
        for s in 0..4 {
            let pts = random_cloud(n, SEED + 100 * k as u64 + s);
            let t = check(&pts);
            brute_force_delaunay(&t);
        }
    }
    let t = check(&random_cloud(20_000, SEED));
    assert_eq!(t.merged, (0..20_000).collect::<Vec<_>>());
}

#[test]
fn result_does_not_depend_on_input_order() {
    // Cocircular input (grid) and random input: the perturbed Delaunay
    // triangulation is unique, so any permutation gives the same triangle set.
    let mut rng = SmallRng::seed_from_u64(SEED);
    for pts in [
        grid(13, 9, [0.0, 0.0], [1.0, 0.0], [0.0, 1.0]),
        random_cloud(500, 7),
    ] {
        let reference = canonical(&check(&pts));
        for _ in 0..5 {
            let mut perm: Vec<usize> = (0..pts.len()).collect();
            perm.shuffle(&mut rng);
            let shuffled: Vec<[f64; 2]> = perm.iter().map(|&i| pts[i]).collect();
            let t = check(&shuffled);
            let back: Vec<[usize; 3]> = t.triangles.iter().map(|v| v.map(|x| perm[x])).collect();
            let t2 = Triangulation {
                triangles: back,
                ..t.clone()
            };
            assert_eq!(canonical(&t2), reference);
        }
    }
}

#[test]
fn regular_grids_same_diagonal_everywhere() {
    // axis-aligned, translated, and exactly rotated (integer basis (4,3), (-3,4))
    let cases = [
        (2, 2, [0.0, 0.0], [1.0, 0.0], [0.0, 1.0]),
        (17, 23, [0.0, 0.0], [1.0, 0.0], [0.0, 1.0]),
        (30, 30, [-1.5e3, 7.25], [0.5, 0.0], [0.0, 0.5]),
        (20, 25, [3.0, -2.0], [0.0, 0.25], [0.25, 0.0]),
        (25, 20, [100.0, 100.0], [4.0, 3.0], [-3.0, 4.0]),
        (21, 19, [0.0, 0.0], [4.0, -3.0], [3.0, 4.0]),
    ];
    for (nx, ny, o, u, v) in cases {
        let pts = grid(nx, ny, o, u, v);
        let t = check(&pts);
        assert_eq!(t.num_triangles(), 2 * (nx - 1) * (ny - 1));
        assert_eq!(t.hull.len(), 2 * (nx + ny) - 4);
        let d = diagonals(&t, nx, ny);
        assert!(
            d.iter().all(|&x| x == d[0]),
            "mixed diagonals for {nx}x{ny} u={u:?}"
        );
        brute_force_delaunay(&t);
    }
    // axis-aligned unit squares use the anti-diagonal (1,0)-(0,1), as derived in
    // the predicates docs
    let t = check(&grid(5, 5, [0.0, 0.0], [1.0, 0.0], [0.0, 1.0]));
    assert!(diagonals(&t, 5, 5).iter().all(|&m| !m));
}

#[test]
fn perturbed_and_float_rotated_grids() {
    let mut rng = SmallRng::seed_from_u64(SEED);
    let mut pts = grid(60, 60, [0.0, 0.0], [1.0, 0.0], [0.0, 1.0]);
    for p in &mut pts {
        p[0] += 0.1 * (rng.random::<f64>() - 0.5);
        p[1] += 0.1 * (rng.random::<f64>() - 0.5);
    }
    check(&pts);
    for angle in [0.3f64, 1e-9, std::f64::consts::FRAC_PI_4, 2.0] {
        let (s, c) = angle.sin_cos();
        // rounded rotations bend the boundary rows slightly: only the
        // invariants (and the brute-force oracle) are exact here
        let t = check(&grid(30, 20, [0.1, 0.2], [c, s], [-s, c]));
        brute_force_delaunay(&t);
    }
}

#[test]
fn offset_grid_small_spacing() {
    // Qhull returns two triangles for this one.
    let (nx, ny) = (60, 50);
    let pts = grid(nx, ny, [1e6, 1e6], [1e-3, 0.0], [0.0, 1e-3]);
    let t = check(&pts);
    // every point is used, the hull holds every boundary point
    assert_eq!(t.hull.len(), 2 * (nx + ny) - 4);
}

#[test]
fn scaled_inputs() {
    let base = random_cloud(2000, SEED + 1);
    let g = grid(30, 30, [0.0, 0.0], [1.0, 0.0], [0.0, 1.0]);
    for scale in [1e-9, 1e-2, 1e2, 1e9] {
        let pts: Vec<[f64; 2]> = base.iter().map(|p| [p[0] * scale, p[1] * scale]).collect();
        let reference = canonical(&check(&base));
        assert_eq!(canonical(&check(&pts)), reference, "scale {scale}");
        // powers of ten are not exact scalings of a grid in binary, so only check
        let gs: Vec<[f64; 2]> = g.iter().map(|p| [p[0] * scale, p[1] * scale]).collect();
        check(&gs);
    }
    // exact (power-of-two) scaling of a grid preserves the diagonal choice
    let t = check(
        &g.iter()
            .map(|p| [p[0] * 2f64.powi(-30), p[1] * 2f64.powi(30)])
            .collect::<Vec<_>>(),
    );
    let d = diagonals(&t, 30, 30);
    assert!(d.iter().all(|&x| x == d[0]));
}

#[test]
fn collinear_plus_one_and_collinear_runs() {
    for n in [2usize, 3, 10, 200] {
        let mut pts: Vec<[f64; 2]> = (0..n).map(|i| [i as f64, 2.0 * i as f64]).collect();
        pts.push([0.0, 1.0]);
        let t = check(&pts);
        assert_eq!(t.num_triangles(), n - 1);
        assert_eq!(t.hull.len(), n + 1);
        // apex first along the line, too
        pts.rotate_right(1);
        check(&pts);
        // and off to the other side, far away
        pts[0] = [1e6, -1e6];
        check(&pts);
    }
    // points on hull edges and collinear runs inside
    let mut pts = vec![[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]];
    for i in 1..4 {
        let f = f64::from(i);
        pts.extend([[f, 0.0], [4.0, f], [f, 4.0], [0.0, f], [f, f]]);
    }
    let t = check(&pts);
    assert_eq!(t.hull.len(), 16);
    brute_force_delaunay(&t);
}

#[test]
fn clusters() {
    let mut rng = SmallRng::seed_from_u64(SEED + 3);
    let mut pts = Vec::new();
    for c in 0..20 {
        let centre = [rng.random::<f64>() * 1e3, rng.random::<f64>() * 1e3];
        let r = 10f64.powi(-(c % 10));
        for _ in 0..200 {
            pts.push([
                centre[0] + r * rng.random::<f64>(),
                centre[1] + r * rng.random::<f64>(),
            ]);
        }
    }
    check(&pts);
}

#[test]
fn duplicates_rejected_and_merged() {
    let mut pts = grid(10, 10, [0.0, 0.0], [1.0, 0.0], [0.0, 1.0]);
    pts.push(pts[42]); // 100
    pts.push(pts[7]); // 101
    pts.push(pts[42]); // 102
    pts.push([-0.0, 0.0]); // 103: equal to point 0 (0.0 == -0.0)
    assert_eq!(
        Triangulation::new(&pts).unwrap_err(),
        Error::Duplicate {
            first: 42,
            second: 100
        }
    );
    // the pair with the smallest second index is reported
    let mut p2 = pts.clone();
    p2.swap(100, 103);
    assert_eq!(
        Triangulation::new(&p2).unwrap_err(),
        Error::Duplicate {
            first: 0,
            second: 100
        }
    );
    let t = Triangulation::with_duplicates(&pts, DuplicatePolicy::Merge).unwrap();
    t.sanity_check().unwrap();
    assert_eq!(t.merged[100], 42);
    assert_eq!(t.merged[101], 7);
    assert_eq!(t.merged[102], 42);
    assert_eq!(t.merged[103], 0);
    assert!((0..100).all(|i| t.merged[i] == i));
    // same triangles as without the duplicates
    assert_eq!(canonical(&t), canonical(&check(&pts[..100])));
    let d = diagonals(&t, 10, 10);
    assert!(d.iter().all(|&x| x == d[0]));
}

#[test]
fn errors() {
    assert!(matches!(
        Triangulation::new(&[[0.0, 0.0], [1.0, 1.0]]),
        Err(Error::TooFewPoints { n: 2, need: 3, .. })
    ));
    assert!(matches!(
        Triangulation::new(&[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [-5.0, -5.0]]),
        Err(Error::Collinear { n: 4 })
    ));
    assert!(matches!(
        Triangulation::new(&[[0.0, 0.0], [1.0, f64::NAN], [2.0, 0.0]]),
        Err(Error::NonFinite { index: 1 })
    ));
    // coordinates that the exact predicates cannot resolve together (2^-180 relative)
    let e = Triangulation::new(&[[0.0, 5e-324], [0.2, 0.2], [0.4, 0.4], [0.8, 0.8]]).unwrap_err();
    assert!(
        matches!(e, Error::InvalidInput(ref m) if m.contains("points[0]")),
        "{e}"
    );
    // large magnitudes are rescaled exactly instead of overflowing
    for m in [1.8e75, 1e76, 1e300, f64::MAX / 4.0] {
        let t = check(&[[m, -m], [-m, -m], [m, m], [-m, m], [0.0, 0.0], [m, 0.0]]);
        brute_force_delaunay(&t);
    }
    // three points, two equal: with Merge only two distinct points remain
    let pts = [[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]];
    assert_eq!(
        Triangulation::new(&pts).unwrap_err(),
        Error::Duplicate {
            first: 0,
            second: 2
        }
    );
    assert!(matches!(
        Triangulation::with_duplicates(&pts, DuplicatePolicy::Merge),
        Err(Error::TooFewPoints { n: 2, .. })
    ));
    // collinear after merging
    let pts = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [1.0, 0.0]];
    assert!(matches!(
        Triangulation::with_duplicates(&pts, DuplicatePolicy::Merge),
        Err(Error::Collinear { n: 3 })
    ));
}

#[test]
fn find_simplex_matches_brute_force() {
    let pts = random_cloud(3000, SEED + 5);
    let t = check(&pts);
    let mut rng = SmallRng::seed_from_u64(SEED + 6);
    let contains = |k: usize, q: [f64; 2]| {
        let v = t.triangles[k];
        (0..3).all(|j| orient2d(pts[v[j]], pts[v[(j + 1) % 3]], q) >= 0.0)
    };
    let mut hint = 0;
    for i in 0..4000 {
        let q = [
            rng.random::<f64>() * 1.2 - 0.1,
            rng.random::<f64>() * 1.2 - 0.1,
        ];
        let brute = (0..t.num_triangles()).find(|&k| contains(k, q));
        let found = if i % 2 == 0 {
            t.find_simplex(q)
        } else {
            t.find_simplex_from(q, hint)
        };
        match (found, brute) {
            (Some(k), Some(_)) => {
                assert!(contains(k, q));
                hint = k;
            }
            (None, None) => {}
            _ => panic!("query {q:?}: walk {found:?}, brute force {brute:?}"),
        }
    }
    // the batch version agrees with single walks (a containing triangle, or none)
    let qs: Vec<[f64; 2]> = (0..5000)
        .map(|_| {
            [
                rng.random::<f64>() * 1.2 - 0.1,
                rng.random::<f64>() * 1.2 - 0.1,
            ]
        })
        .collect();
    let batch = t.find_simplices(&qs);
    for (q, &k) in qs.iter().zip(&batch) {
        match t.find_simplex(*q) {
            None => assert_eq!(k, NONE),
            Some(_) => assert!(k != NONE && contains(k, *q)),
        }
    }
    // vertices and edge midpoints of a grid lie on triangle boundaries
    let g = grid(8, 8, [0.0, 0.0], [1.0, 0.0], [0.0, 1.0]);
    let t = check(&g);
    for p in &g {
        assert!(t.find_simplex(*p).is_some());
    }
    assert!(t.find_simplex([3.5, 0.0]).is_some());
    assert!(t.find_simplex([3.5, -1e-300]).is_none());
    assert!(t.find_simplex([f64::NAN, 0.0]).is_none());
}

#[test]
fn edges_and_vertex_neighbours_match_triangles() {
    let pts = random_cloud(700, SEED + 8);
    let t = check(&pts);
    let mut brute = BTreeSet::new();
    for v in &t.triangles {
        for j in 0..3 {
            let (a, b) = (v[j], v[(j + 1) % 3]);
            brute.insert([a.min(b), a.max(b)]);
        }
    }
    let edges = t.edges();
    assert_eq!(edges, brute.iter().copied().collect::<Vec<_>>());
    // Euler for a triangulated disk: E = 3n - 3 - h
    assert_eq!(edges.len(), 3 * pts.len() - 3 - t.hull.len());
    let (indptr, indices) = t.vertex_neighbours();
    assert_eq!(indptr.len(), pts.len() + 1);
    for i in 0..pts.len() {
        let row = &indices[indptr[i]..indptr[i + 1]];
        let expect: Vec<usize> = brute
            .iter()
            .filter_map(|&[a, b]| {
                if a == i {
                    Some(b)
                } else if b == i {
                    Some(a)
                } else {
                    None
                }
            })
            .collect::<BTreeSet<_>>()
            .into_iter()
            .collect();
        assert_eq!(row, expect.as_slice(), "row {i}");
    }
}

#[test]
fn sanity_check_catches_corruption() {
    let pts = grid(6, 6, [0.0, 0.0], [1.0, 0.0], [0.0, 1.0]);
    let good = check(&pts);
    // flip one triangle's orientation
    let mut t = good.clone();
    t.triangles[3].swap(0, 1);
    assert!(t.sanity_check().is_err());
    // break adjacency
    let mut t = good.clone();
    let j = (0..3).find(|&j| t.neighbors[5][j] != NONE).unwrap();
    t.neighbors[5][j] = NONE;
    assert!(t.sanity_check().is_err());
    // flip one grid diagonal: still a valid triangulation of cocircular squares
    // (so only the perturbed empty-circle test can object)
    let mut t = good.clone();
    let (ta, j) = (0..t.num_triangles())
        .flat_map(|a| (0..3).map(move |j| (a, j)))
        .find(|&(a, j)| {
            let b = good.neighbors[a][j];
            if b == NONE {
                return false;
            }
            let v = good.triangles[a];
            let k = (0..3).find(|&k| good.neighbors[b][k] == a).unwrap();
            let r = good.triangles[b][k];
            incircle(pts[v[0]], pts[v[1]], pts[v[2]], pts[r]) == 0.0
        })
        .unwrap();
    flip(&mut t, ta, j);
    let msg = t.sanity_check().unwrap_err();
    assert!(msg.contains("not Delaunay"), "{msg}");
    // drop a triangle: Euler / boundary fails
    let mut t = good.clone();
    t.triangles.pop();
    t.neighbors.pop();
    assert!(t.sanity_check().is_err());
}

/// Flip the edge opposite `triangles[ta][j]` (the quad must be convex).
fn flip(t: &mut Triangulation, ta: usize, j: usize) {
    let tb = t.neighbors[ta][j];
    let k = (0..3).find(|&k| t.neighbors[tb][k] == ta).unwrap();
    let (va, vb) = (t.triangles[ta], t.triangles[tb]);
    let (p, q, s) = (va[j], va[(j + 1) % 3], va[(j + 2) % 3]);
    let r = vb[k];
    assert_eq!((vb[(k + 1) % 3], vb[(k + 2) % 3]), (s, q));
    let n_pq = t.neighbors[ta][(j + 2) % 3];
    let n_sp = t.neighbors[ta][(j + 1) % 3];
    let n_qr = t.neighbors[tb][(k + 1) % 3];
    let n_rs = t.neighbors[tb][(k + 2) % 3];
    t.triangles[ta] = [p, q, r];
    t.neighbors[ta] = [n_qr, tb, n_pq];
    t.triangles[tb] = [p, r, s];
    t.neighbors[tb] = [n_rs, n_sp, ta];
    let mut repoint = |outer: usize, from: usize, to: usize| {
        if outer != NONE {
            for x in &mut t.neighbors[outer] {
                if *x == from {
                    *x = to;
                }
            }
        }
    };
    repoint(n_qr, tb, ta);
    repoint(n_sp, ta, tb);
}

/// Fuzz-style stress: small integer lattices are full of duplicates, collinear
/// runs and cocircular quadruples. Every case either is all-collinear (checked
/// independently) or passes the sanity check, the brute-force oracle and gives
/// the same triangle set after a shuffle of the input.
#[test]
fn integer_lattice_fuzz() {
    let mut rng = SmallRng::seed_from_u64(SEED + 11);
    let mut triangulated = 0;
    for case in 0..400 {
        let side = 2 + case % 6;
        let n = 3 + rng.random_range(0..40);
        let pts: Vec<[f64; 2]> = (0..n)
            .map(|_| {
                [
                    f64::from(rng.random_range(0..side)) * 0.5 - 1.0,
                    f64::from(rng.random_range(0..side)) * 0.25,
                ]
            })
            .collect();
        let distinct: BTreeSet<[u64; 2]> = pts
            .iter()
            .map(|p| [p[0].to_bits(), p[1].to_bits()])
            .collect();
        let all_collinear = pts.iter().all(|&c| {
            pts.iter()
                .all(|&b| orient2d(pts[0], b, c) == 0.0 && orient2d(pts[0], c, b) == 0.0)
        });
        match Triangulation::with_duplicates(&pts, DuplicatePolicy::Merge) {
            Ok(t) => {
                t.sanity_check()
                    .unwrap_or_else(|e| panic!("case {case}: {e}\n{pts:?}"));
                brute_force_delaunay(&t);
                let mut perm: Vec<usize> = (0..n).collect();
                perm.shuffle(&mut rng);
                let shuffled: Vec<[f64; 2]> = perm.iter().map(|&i| pts[i]).collect();
                let t2 = Triangulation::with_duplicates(&shuffled, DuplicatePolicy::Merge).unwrap();
                t2.sanity_check().unwrap();
                // compare as sets of point coordinates (representatives differ)
                let key = |tr: &Triangulation| -> BTreeSet<[[u64; 2]; 3]> {
                    tr.triangles
                        .iter()
                        .map(|v| {
                            let mut c =
                                v.map(|x| [tr.points[x][0].to_bits(), tr.points[x][1].to_bits()]);
                            c.sort_unstable();
                            c
                        })
                        .collect()
                };
                assert_eq!(key(&t), key(&t2), "case {case}");
                triangulated += 1;
            }
            Err(Error::Collinear { n: m }) => {
                assert!(all_collinear, "case {case}");
                assert_eq!(m, distinct.len());
            }
            Err(Error::TooFewPoints { n: m, .. }) => {
                assert!(distinct.len() < 3 && m == distinct.len(), "case {case}");
            }
            Err(e) => panic!("case {case}: {e}"),
        }
    }
    assert!(triangulated > 300, "{triangulated}");
}

/// 500 integer points exactly on the circle x² + y² = 5⁴·13⁴·17⁴: every
/// in-circle test is an exact zero, so the symbolic perturbation decides the
/// whole triangulation. It must be valid, unique (independent of input order)
/// and translation invariant.
#[test]
fn exactly_cocircular_points() {
    let nn: i64 = 625 * 28_561 * 83_521;
    let r = (nn as f64).sqrt() as i64;
    let mut pts = Vec::new();
    for x in -r..=r {
        let y2 = nn - x * x;
        let y = (y2 as f64).sqrt().round() as i64;
        if y * y == y2 {
            pts.push([x as f64, y as f64]);
            if y != 0 {
                pts.push([x as f64, -y as f64]);
            }
        }
    }
    assert_eq!(pts.len(), 4 * 125);
    let t = check(&pts);
    assert_eq!(t.hull.len(), pts.len());
    assert_eq!(t.num_triangles(), pts.len() - 2);
    let reference = canonical(&t);
    let mut rng = SmallRng::seed_from_u64(SEED + 12);
    let mut perm: Vec<usize> = (0..pts.len()).collect();
    perm.shuffle(&mut rng);
    let shuffled: Vec<[f64; 2]> = perm.iter().map(|&i| pts[i]).collect();
    let t2 = check(&shuffled);
    let back = Triangulation {
        triangles: t2.triangles.iter().map(|v| v.map(|x| perm[x])).collect(),
        ..t2
    };
    assert_eq!(canonical(&back), reference);
    let moved: Vec<[f64; 2]> = pts.iter().map(|p| [p[0] + 1024.0, p[1] - 3.0e6]).collect();
    assert_eq!(canonical(&check(&moved)), reference);
}

/// A 100 × 100 grid with 60 % of its points removed at random and 300 duplicates
/// added: long collinear runs, cocircular quadruples and holes of every shape.
/// Valid, unique under shuffling, and the surviving full squares all use the
/// same diagonal.
#[test]
fn decimated_grid_with_duplicates() {
    let mut rng = SmallRng::seed_from_u64(SEED + 13);
    let n = 100;
    let keep: Vec<bool> = (0..n * n).map(|_| rng.random::<f64>() < 0.4).collect();
    let mut pts: Vec<[f64; 2]> = (0..n * n)
        .filter(|&k| keep[k])
        .map(|k| [(k / n) as f64 * 0.125, (k % n) as f64 * 0.125])
        .collect();
    let m = pts.len();
    for _ in 0..300 {
        let i = rng.random_range(0..m);
        pts.push(pts[i]);
    }
    let t = Triangulation::with_duplicates(&pts, DuplicatePolicy::Merge).unwrap();
    t.sanity_check().unwrap();
    let key = |tr: &Triangulation| -> BTreeSet<[[u64; 2]; 3]> {
        tr.triangles
            .iter()
            .map(|v| {
                let mut c = v.map(|x| [tr.points[x][0].to_bits(), tr.points[x][1].to_bits()]);
                c.sort_unstable();
                c
            })
            .collect()
    };
    let mut shuffled = pts.clone();
    shuffled.shuffle(&mut rng);
    let t2 = Triangulation::with_duplicates(&shuffled, DuplicatePolicy::Merge).unwrap();
    t2.sanity_check().unwrap();
    assert_eq!(key(&t), key(&t2));
    // every cell whose four corners survived is cut by the anti-diagonal
    let edges: HashSet<[[u64; 2]; 2]> = t
        .edges()
        .into_iter()
        .map(|[a, b]| {
            let mut e = [a, b].map(|x| [t.points[x][0].to_bits(), t.points[x][1].to_bits()]);
            e.sort_unstable();
            e
        })
        .collect();
    let at = |i: usize, j: usize| [(i as f64 * 0.125).to_bits(), (j as f64 * 0.125).to_bits()];
    let mut full = 0;
    for i in 0..n - 1 {
        for j in 0..n - 1 {
            let corners = [(i, j), (i + 1, j), (i, j + 1), (i + 1, j + 1)];
            if corners.iter().all(|&(a, b)| keep[a * n + b]) {
                let mut anti = [at(i + 1, j), at(i, j + 1)];
                anti.sort_unstable();
                assert!(edges.contains(&anti), "cell ({i}, {j})");
                full += 1;
            }
        }
    }
    assert!(full > 100, "{full}");
}

/// Regression (fuzz find): `Delaunay(rng(4).random((80, 2)) * 1e-80)` panicked with an
/// index out of bounds, since the in-circle determinant (degree 4, ~1e-320) underflowed;
/// below 1e-81 the result was not Delaunay although `sanity_check` passed. Now every scale
/// gives the triangulation of the unit-scale cloud (power-of-two scales: exactly the same
/// triangles), checked by the brute-force oracle in the exact frame.
#[test]
fn any_scale_triangulates_exactly() {
    let pts = random_cloud(300, SEED + 40);
    let unit = canonical(&check(&pts));
    for k in [-1070, -1000, -700, -400, -270, 250, 400, 700, 1000, 1020] {
        let s = crate::geometry::frame::ldexp(1.0, k);
        let scaled: Vec<[f64; 2]> = pts.iter().map(|p| [p[0] * s, p[1] * s]).collect();
        if scaled
            .iter()
            .flatten()
            .any(|&x| x != 0.0 && x.abs() < f64::MIN_POSITIVE)
        {
            // subnormal coordinates: rejected as unresolvable, never triangulated wrongly
            assert!(Triangulation::new(&scaled).is_err(), "2^{k}");
            continue;
        }
        let t = check(&scaled);
        assert_eq!(canonical(&t), unit, "scale 2^{k}");
    }
    for s in [1e-80, 1e-90, 1e-160, 1e-200, 1e-300, 1e80, 1e200, 1e300] {
        let scaled: Vec<[f64; 2]> = pts.iter().map(|p| [p[0] * s, p[1] * s]).collect();
        brute_force_delaunay(&check(&scaled));
    }
}

/// Regression (fuzz find): a subnormal coordinate next to unit-scale points gave a
/// collinear "triangle" without an error. It is now rejected naming the point, and
/// `sanity_check` refuses to certify a triangulation that its predicates cannot verify.
#[test]
fn unresolvable_coordinates_are_rejected_and_not_certified() {
    let pts = [
        [0.0, 5e-324],
        [0.2, 0.2],
        [0.4, 0.4],
        [0.6, 0.6],
        [0.8, 0.8],
    ];
    let e = Triangulation::new(&pts).unwrap_err();
    assert!(
        matches!(e, Error::InvalidInput(ref m) if m.contains("points[0]") && m.contains("5e-324")),
        "{e}"
    );
    // a hand-made (wrong) triangulation of those points is not certified
    let t = Triangulation {
        points: pts.to_vec(),
        triangles: vec![[0, 1, 2]],
        neighbors: vec![[NONE; 3]],
        hull: vec![0, 1, 2],
        merged: (0..5).collect(),
    };
    let msg = t.sanity_check().unwrap_err();
    assert!(msg.contains("cannot be verified"), "{msg}");
}

/// Points relabelled along their own curve are in curve order: the curve of the
/// relabelled points is the identity, and the triangulation that skips it
/// (`new_along_curve`) equals `Triangulation::new` of the same points, on random
/// clouds, grids, a dense cluster (cells refined recursively), a set with many points
/// per grid cell, tiny and huge scales (a rescaling frame: the curve is computed) and
/// a set with a duplicate (the same error).
#[test]
fn triangulation_along_the_curve_equals_a_fresh_one() {
    let mut rng = SmallRng::seed_from_u64(SEED + 77);
    let mut sets: Vec<Vec<[f64; 2]>> = vec![
        random_cloud(3000, SEED + 1),
        grid(40, 37, [0.0, 0.0], [1.0, 0.0], [0.0, 1.0]),
        grid(30, 30, [0.5, 0.25], [0.01, 0.003], [-0.002, 0.01]),
    ];
    // a cluster of 500 points inside one cell of the 2^16 grid of a unit cloud, with
    // sub-clusters: runs refined at several depths, and coordinate ties
    let mut c = random_cloud(500, SEED + 2);
    for (k, p) in c.iter_mut().enumerate() {
        let s = if k % 3 == 0 { 1e-9 } else { 1e-6 };
        *p = [0.3 + s * p[0], 0.6 + s * p[1]];
    }
    c.extend(random_cloud(500, SEED + 3));
    c.push([0.3, 0.7]);
    c.push([0.3, 0.71]);
    sets.push(c);
    for scale in [1e-200, 1e200] {
        sets.push(
            random_cloud(400, SEED + 4)
                .iter()
                .map(|p| [scale * p[0], scale * p[1]])
                .collect(),
        );
    }
    for pts in &mut sets {
        pts.shuffle(&mut rng);
        let order = hilbert::hilbert_order(pts);
        let curve: Vec<[f64; 2]> = order.iter().map(|&i| pts[i as usize]).collect();
        let again = hilbert::hilbert_order(&curve);
        assert!(again.iter().enumerate().all(|(i, &k)| k as usize == i));
        let want = Triangulation::new(&curve).unwrap();
        let got = Triangulation::new_along_curve(&curve).unwrap();
        assert_eq!(got.triangles, want.triangles);
        assert_eq!(got.neighbors, want.neighbors);
        assert_eq!(got.hull, want.hull);
        assert_eq!(got.merged, want.merged);
    }
    let mut dup = random_cloud(200, SEED + 5);
    dup[150] = dup[20];
    let order = hilbert::hilbert_order(&dup);
    let curve: Vec<[f64; 2]> = order.iter().map(|&i| dup[i as usize]).collect();
    assert_eq!(
        Triangulation::new_along_curve(&curve).unwrap_err(),
        Triangulation::new(&curve).unwrap_err()
    );
}
