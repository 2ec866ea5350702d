//! Exact-answer tests of the FEM matrices and operators. Meshes are built here: structured
//! grids cut along one diagonal, perturbed grids with the Delaunay diagonal in every quad,
//! hand-made meshes, and random (unsorted) 1D node sets.

use nalgebra::{DMatrix, DVector};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

use super::*;

const SEED: u64 = 0x5eed_fe11;

/// Nodes of an `(m+1) × (m+1)` grid on the unit square, node `(i, j)` at index `j (m+1) + i`,
/// displaced uniformly by up to `±amp · h / 2` (interior nodes only), and the triangles:
/// every quad split along the diagonal that makes it locally Delaunay (for `amp = 0` the
/// `(i, j)–(i+1, j+1)` diagonal).
fn grid(m: usize, amp: f64, seed: u64) -> (Vec<[f64; 2]>, Vec<[usize; 3]>, Vec<bool>) {
    let mut rng = SmallRng::seed_from_u64(seed);
    let h = 1.0 / m as f64;
    let mut pts = Vec::new();
    let mut boundary = Vec::new();
    for j in 0..=m {
        for i in 0..=m {
            let on_b = i == 0 || j == 0 || i == m || j == m;
            let (mut x, mut y) = (i as f64 * h, j as f64 * h);
            if !on_b && amp > 0.0 {
                x += amp * h * (rng.random::<f64>() - 0.5);
                y += amp * h * (rng.random::<f64>() - 0.5);
            }
            pts.push([x, y]);
            boundary.push(on_b);
        }
    }
    let id = |i: usize, j: usize| j * (m + 1) + i;
    let mut tris = Vec::new();
    for j in 0..m {
        for i in 0..m {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            // Diagonal a–c unless d lies strictly inside the circumcircle of (a, b, c).
            let co = |k: usize| robust::Coord {
                x: pts[k][0],
                y: pts[k][1],
            };
            if robust::incircle(co(a), co(b), co(c), co(d)) > 0.0 {
                tris.push([a, b, d]);
                tris.push([b, c, d]);
            } else {
                tris.push([a, b, c]);
                tris.push([a, c, d]);
            }
        }
    }
    (pts, tris, boundary)
}

/// `n` random nodes in (0, 1), unsorted, plus 0 and 1 at the end; boundary = the ends.
fn random_nodes_1d(n: usize, seed: u64) -> (Vec<f64>, Vec<bool>) {
    let mut rng = SmallRng::seed_from_u64(seed);
    let mut x: Vec<f64> = (0..n).map(|_| rng.random::<f64>()).collect();
    x.push(1.0);
    x.insert(n / 2, 0.0);
    let boundary = x.iter().map(|&v| v == 0.0 || v == 1.0).collect();
    (x, boundary)
}

fn dense(a: &Csr) -> DMatrix<f64> {
    DMatrix::from_row_slice(a.nrows, a.ncols, &a.to_dense())
}

fn max_abs(v: impl IntoIterator<Item = f64>) -> f64 {
    v.into_iter().fold(0.0, |m, x| m.max(x.abs()))
}

// ---------------------------------------------------------------- matrices, 1D

#[test]
fn matrices_1d_match_the_document_formulas() {
    // Nodes in scrambled order: positions 0, 0.2, 0.5, 1.
    let x = [0.5, 0.0, 1.0, 0.2];
    let mesh = Mesh::from_nodes_1d(&x).unwrap();
    let k = dense(&mesh.stiffness());
    let m = dense(&mesh.mass());
    // node order by position: 1 (0.0), 3 (0.2), 0 (0.5), 2 (1.0); h = 0.2, 0.3, 0.5.
    let (h1, h2, h3) = (0.2, 0.3, 0.5);
    let close = |a: f64, b: f64| (a - b).abs() < 1e-13 * (1.0 + b.abs());
    assert!(close(k[(1, 1)], -1.0 / h1));
    assert!(close(k[(1, 3)], 1.0 / h1));
    assert!(close(k[(3, 3)], -1.0 / h1 - 1.0 / h2));
    assert!(close(k[(3, 0)], 1.0 / h2));
    assert!(close(k[(0, 2)], 1.0 / h3));
    assert_eq!(k[(1, 0)], 0.0);
    assert!(close(m[(3, 3)], (h1 + h2) / 3.0));
    assert!(close(m[(3, 1)], h1 / 6.0));
    assert!(close(m[(3, 0)], h2 / 6.0));
    assert!(close(m[(2, 2)], h3 / 3.0));
    let m0 = mesh.lumped_mass();
    assert!(close(m0[3], (h1 + h2) / 2.0));
    for a in 0..4 {
        assert!(close(m0[a], m.row(a).sum()));
    }
}

#[test]
fn lumped_laplacian_1d_is_exact_on_quadratics_for_any_node_set() {
    let (x, boundary) = random_nodes_1d(60, SEED);
    let mesh = Mesh::from_nodes_1d(&x).unwrap();
    let lap = mesh.laplacian_lumped(Some(&boundary)).unwrap();
    let (c0, c1, c2) = (0.7, -1.3, 2.5);
    let f: Vec<f64> = x.iter().map(|x| c0 + c1 * x + c2 * x * x).collect();
    let g = lap.matvec(&f);
    for a in 0..x.len() {
        let want = if boundary[a] { 0.0 } else { 2.0 * c2 };
        // Λ has entries 1/h with h down to ~1e-4 here: round-off is eps·|f|/h².
        assert!((g[a] - want).abs() < 1e-6, "node {a}: {} vs {want}", g[a]);
    }
    // The document's closed form 2/(h₋+h₊)[f₊/h₊ + f₋/h₋ − (1/h₋ + 1/h₊) f_a], at one node.
    let mut order: Vec<usize> = (0..x.len()).collect();
    order.sort_by(|&a, &b| x[a].total_cmp(&x[b]));
    let (l, a, r) = (order[10], order[11], order[12]);
    let (hm, hp) = (x[a] - x[l], x[r] - x[a]);
    let fs: Vec<f64> = x.iter().map(|x| (3.0 * x).sin()).collect();
    let want = 2.0 / (hm + hp) * (fs[r] / hp + fs[l] / hm - (1.0 / hm + 1.0 / hp) * fs[a]);
    let got = lap.matvec(&fs)[a];
    assert!((got - want).abs() < 1e-9 * want.abs().max(1.0));
}

#[test]
fn lumped_laplacian_1d_is_not_exact_on_cubics_off_a_uniform_grid() {
    // The lumped rows are only second-order exact: a cubic shows an O(h₊ − h₋) error.
    let (x, boundary) = random_nodes_1d(30, SEED + 1);
    let mesh = Mesh::from_nodes_1d(&x).unwrap();
    let g = mesh
        .laplacian_lumped(Some(&boundary))
        .unwrap()
        .matvec(&x.iter().map(|x| x * x * x).collect::<Vec<_>>());
    let err = max_abs(
        (0..x.len())
            .filter(|&a| !boundary[a])
            .map(|a| g[a] - 6.0 * x[a]),
    );
    assert!(err > 1e-3, "lumped error on x³ is {err}");
}

#[test]
fn full_laplacian_1d_exactness_depends_on_the_boundary_rule() {
    let (x, boundary) = random_nodes_1d(40, SEED + 2);
    let mesh = Mesh::from_nodes_1d(&x).unwrap();
    let interior = |a: &usize| !boundary[*a];
    // Exclude rule with the exact boundary Laplacian: exact on cubics (g = 6x + 2).
    let lap = mesh
        .full_laplacian(Some(&boundary), MassBoundaryRule::Exclude)
        .unwrap();
    let f: Vec<f64> = x.iter().map(|x| x * x * x + x * x - 0.5).collect();
    let g_exact: Vec<f64> = x.iter().map(|x| 6.0 * x + 2.0).collect();
    let g = lap.apply_with_boundary(&f, &g_exact).unwrap();
    let err = max_abs((0..x.len()).filter(interior).map(|a| g[a] - g_exact[a]));
    assert!(err < 1e-8, "full (exact g_B) error on a cubic: {err}");
    for a in (0..x.len()).filter(|a| boundary[*a]) {
        assert_eq!(g[a], 0.0);
    }
    // ... but with g_B = 0 it is not exact even on x² (the boundary rows feel g_B).
    let q: Vec<f64> = x.iter().map(|x| x * x).collect();
    let g0 = lap.apply(&q).unwrap();
    assert!(max_abs((0..x.len()).filter(interior).map(|a| g0[a] - 2.0)) > 1e-2);
    // Lump rule: exact on quadratics with no boundary data, not on cubics.
    let lump = mesh
        .full_laplacian(Some(&boundary), MassBoundaryRule::Lump)
        .unwrap();
    let gq = lump.apply(&q).unwrap();
    assert!(max_abs((0..x.len()).filter(interior).map(|a| gq[a] - 2.0)) < 1e-8);
    let gc = lump.apply(&f).unwrap();
    assert!(max_abs((0..x.len()).filter(interior).map(|a| gc[a] - g_exact[a])) > 1e-3);
    assert!(lump.apply_with_boundary(&f, &g_exact).is_err());
}

#[test]
fn full_laplacian_matches_a_dense_solve() {
    let (pts, tris, boundary) = grid(6, 0.3, SEED + 3);
    let mesh = Mesh::from_triangles(&pts, &tris).unwrap();
    let f: Vec<f64> = pts
        .iter()
        .map(|p| (2.0 * p[0]).sin() * (1.0 + p[1] * p[1]))
        .collect();
    let gb: Vec<f64> = pts.iter().map(|p| p[0] - p[1]).collect();
    let inner: Vec<usize> = (0..pts.len()).filter(|&a| !boundary[a]).collect();
    let m = dense(&mesh.mass());
    let lf = mesh.stiffness().matvec(&f);
    for rule in [MassBoundaryRule::Exclude, MassBoundaryRule::Lump] {
        let op = mesh.full_laplacian(Some(&boundary), rule).unwrap();
        let exclude = rule == MassBoundaryRule::Exclude;
        let g = if exclude {
            op.apply_with_boundary(&f, &gb).unwrap()
        } else {
            op.apply(&f).unwrap()
        };
        let ni = inner.len();
        let mut a = DMatrix::zeros(ni, ni);
        let mut rhs = DVector::zeros(ni);
        for (r, &i) in inner.iter().enumerate() {
            rhs[r] = lf[i];
            for (c, &j) in inner.iter().enumerate() {
                a[(r, c)] = m[(i, j)];
            }
            for j in (0..pts.len()).filter(|&j| boundary[j]) {
                if exclude {
                    rhs[r] -= m[(i, j)] * gb[j];
                } else {
                    a[(r, r)] += m[(i, j)];
                }
            }
        }
        let want = a.lu().solve(&rhs).unwrap();
        for (r, &i) in inner.iter().enumerate() {
            assert!(
                (g[i] - want[r]).abs() < 1e-10 * (1.0 + want[r].abs()),
                "{rule:?} node {i}"
            );
        }
    }
    // No mask: m g = Λ f over all nodes.
    let g = mesh
        .full_laplacian(None, MassBoundaryRule::Exclude)
        .unwrap()
        .apply(&f)
        .unwrap();
    let mg = mesh.mass().matvec(&g);
    assert!(mg
        .iter()
        .zip(&lf)
        .all(|(a, b)| (a - b).abs() < 1e-10 * (1.0 + b.abs())));
}

#[test]
fn extrapolate_rule_is_exact_whenever_the_laplacian_is_linear() {
    // Build f with Λ_I f = (m g)_I exactly for a linear g (a full-mass Poisson solve with
    // arbitrary boundary values): the extrapolated rule must return g_I to round-off,
    // in 1D (then for any node set it is exact on cubics) and on a perturbed 2D mesh.
    let (x, b1) = random_nodes_1d(40, SEED + 20);
    let mesh1 = Mesh::from_nodes_1d(&x).unwrap();
    let f: Vec<f64> = x.iter().map(|x| x * x * x - x * x + 0.25).collect();
    let g1 = mesh1
        .full_laplacian(Some(&b1), MassBoundaryRule::Extrapolate)
        .unwrap()
        .apply(&f)
        .unwrap();
    let err = max_abs(
        (0..x.len())
            .filter(|&a| !b1[a])
            .map(|a| g1[a] - (6.0 * x[a] - 2.0)),
    );
    assert!(err < 1e-8, "1D cubic: {err}");
    assert_eq!(MassBoundaryRule::default(), MassBoundaryRule::Extrapolate);

    let (pts, tris, boundary) = grid(9, 0.7, SEED + 21);
    let mesh = Mesh::from_triangles(&pts, &tris).unwrap();
    let g: Vec<f64> = pts.iter().map(|p| 1.5 - 2.0 * p[0] + 0.75 * p[1]).collect();
    let fb: Vec<f64> = pts.iter().map(|p| (3.0 * p[0]).sin() + p[1]).collect();
    let f = mesh.poisson(&g, &boundary, &fb, MassKind::Full).unwrap();
    let op = mesh
        .full_laplacian(Some(&boundary), MassBoundaryRule::Extrapolate)
        .unwrap();
    let got = op.apply(&f).unwrap();
    let inner = (0..pts.len()).filter(|&a| !boundary[a]);
    assert!(max_abs(inner.clone().map(|a| got[a] - g[a])) < 1e-9);
    // The other closures are not exact here (Lump: only for constant g; Exclude: g_B = 0).
    for rule in [MassBoundaryRule::Lump, MassBoundaryRule::Exclude] {
        let o = mesh
            .full_laplacian(Some(&boundary), rule)
            .unwrap()
            .apply(&f)
            .unwrap();
        assert!(
            max_abs(inner.clone().map(|a| o[a] - g[a])) > 1e-3,
            "{rule:?}"
        );
    }
    // Exclude with the exact g_B is exact too.
    let o = mesh
        .full_laplacian(Some(&boundary), MassBoundaryRule::Exclude)
        .unwrap()
        .apply_with_boundary(&f, &g)
        .unwrap();
    assert!(max_abs(inner.map(|a| o[a] - g[a])) < 1e-9);
}

// ---------------------------------------------------------------- matrices, 2D

#[test]
fn cotangent_stiffness_equals_the_gradient_form_and_is_a_laplacian_matrix() {
    let (pts, tris, _) = grid(7, 0.6, SEED + 4);
    let mesh = Mesh::from_triangles(&pts, &tris).unwrap();
    let k = mesh.stiffness();
    // Independent assembly: −Σ_T A ∇s_a·∇s_b with ∇s from the inverse Jacobian.
    let mut trip = Vec::new();
    for t in &tris {
        let p = [pts[t[0]], pts[t[1]], pts[t[2]]];
        let jac = nalgebra::Matrix2::new(
            p[1][0] - p[0][0],
            p[2][0] - p[0][0],
            p[1][1] - p[0][1],
            p[2][1] - p[0][1],
        );
        let area = 0.5 * jac.determinant();
        let jinv_t = jac.try_inverse().unwrap().transpose();
        let gref = [
            nalgebra::Vector2::new(-1.0, -1.0),
            nalgebra::Vector2::new(1.0, 0.0),
            nalgebra::Vector2::new(0.0, 1.0),
        ];
        for a in 0..3 {
            for b in 0..3 {
                trip.push((
                    t[a],
                    t[b],
                    -area * (jinv_t * gref[a]).dot(&(jinv_t * gref[b])),
                ));
            }
        }
    }
    let k2 = Csr::from_triplets(pts.len(), pts.len(), &trip);
    let (d1, d2) = (dense(&k), dense(&k2));
    assert!((&d1 - &d2).amax() < 1e-12 * d2.amax());
    // Symmetric, zero row sums, off-diagonals ≥ 0 (Delaunay), negative semi-definite with
    // a one-dimensional kernel (the constants) on a connected mesh.
    assert!((&d1 - d1.transpose()).amax() == 0.0);
    for a in 0..pts.len() {
        assert!(d1.row(a).sum().abs() < 1e-12 * d1.amax());
        for b in 0..pts.len() {
            if a != b {
                assert!(d1[(a, b)] >= -1e-14, "Λ[{a},{b}] = {}", d1[(a, b)]);
            }
        }
    }
    let eig = nalgebra::SymmetricEigen::new(d1.clone()).eigenvalues;
    let scale = d1.amax();
    assert!(eig.max() < 1e-12 * scale);
    assert_eq!(eig.iter().filter(|&&e| e.abs() < 1e-10 * scale).count(), 1);
}

#[test]
fn a_node_with_more_neighbours_than_the_stack_row_holds_gets_the_exact_cotangent_weights() {
    // centre of a regular 40-gon fan: its row has 41 distinct columns, more than the
    // stack buffer (ROW_BUF = 32), so the spill path merges it. Each spoke has the angle
    // (π − 2π/n)/2 opposite it in both triangles: Λ_ck = tan(π/n), Λ_cc = −n tan(π/n).
    let n = 40;
    assert!(n + 1 > ROW_BUF);
    let mut pts = vec![[0.0, 0.0]];
    pts.extend((0..n).map(|k| {
        let t = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
        [t.cos(), t.sin()]
    }));
    let tris: Vec<[usize; 3]> = (0..n).map(|k| [0, 1 + k, 1 + (k + 1) % n]).collect();
    let w = (std::f64::consts::PI / n as f64).tan();
    // given triangles (rows built in user labels) and the Delaunay fan (curve labels,
    // relabelled from the pieces): the same exact row
    for mesh in [
        Mesh::from_triangles(&pts, &tris).unwrap(),
        Mesh::delaunay(&pts).unwrap(),
    ] {
        assert_eq!(mesh.num_elements(), n);
        let k = mesh.stiffness();
        let (cols, vals) = k.row(0);
        assert_eq!(cols, (0..=n).collect::<Vec<_>>().as_slice());
        assert!((vals[0] + n as f64 * w).abs() < 1e-13, "{}", vals[0]);
        for &v in &vals[1..] {
            assert!((v - w).abs() < 1e-14, "{v} vs {w}");
        }
    }
}

#[test]
fn negative_cotangent_weight_appears_on_a_non_delaunay_edge() {
    // Two triangles sharing edge 0–1, both opposite angles obtuse (sum > π): Λ_01 < 0,
    // which is exactly what the Delaunay property rules out.
    let pts = [[0.0, 0.0], [1.0, 0.0], [0.5, 0.1], [0.5, -0.1]];
    let tris = [[0, 1, 2], [1, 0, 3]];
    let mesh = Mesh::from_triangles(&pts, &tris).unwrap();
    let k = dense(&mesh.stiffness());
    // cot of the angle at (0.5, ±0.1) opposite the unit edge: (u·v)/|u×v| = −0.24/0.1.
    assert!((k[(0, 1)] - (-2.4)).abs() < 1e-12, "{}", k[(0, 1)]);
}

#[test]
fn mass_matrices_integrate_exactly() {
    let (pts, tris, _) = grid(9, 0.5, SEED + 5);
    let mesh = Mesh::from_triangles(&pts, &tris).unwrap();
    let m = mesh.mass();
    let m0 = mesh.lumped_mass();
    // Lumped mass sums to the area; rows of m sum to m₀.
    assert!((m0.iter().sum::<f64>() - 1.0).abs() < 1e-14);
    let ones = vec![1.0; pts.len()];
    assert!(m
        .matvec(&ones)
        .iter()
        .zip(&m0)
        .all(|(a, b)| (a - b).abs() < 1e-16));
    // fᵀ m f = ∫ f_h²; for linear f, f_h = f: ∫ x² = 1/3, ∫ x y = 1/4, ∫ (1 + 2x − y)² = 4/3 + ...
    let x: Vec<f64> = pts.iter().map(|p| p[0]).collect();
    let y: Vec<f64> = pts.iter().map(|p| p[1]).collect();
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(a, b)| a * b).sum::<f64>();
    assert!((dot(&x, &m.matvec(&x)) - 1.0 / 3.0).abs() < 1e-14);
    assert!((dot(&x, &m.matvec(&y)) - 0.25).abs() < 1e-14);
    // Per triangle: diagonal A/6, off-diagonal A/12 on a single triangle.
    let one = Mesh::from_triangles(&[[0.0, 0.0], [2.0, 0.0], [0.0, 3.0]], &[[0, 1, 2]]).unwrap();
    let d = dense(&one.mass());
    assert!((d[(0, 0)] - 0.5).abs() < 1e-15 && (d[(1, 2)] - 0.25).abs() < 1e-15);
    // 1D: fᵀ m f with f = x on random nodes spanning [0, 1] is ∫ x² = 1/3.
    let (x1, _) = random_nodes_1d(25, SEED + 6);
    let mesh1 = Mesh::from_nodes_1d(&x1).unwrap();
    assert!((dot(&x1, &mesh1.mass().matvec(&x1)) - 1.0 / 3.0).abs() < 1e-14);
    assert!((mesh1.lumped_mass().iter().sum::<f64>() - 1.0).abs() < 1e-14);
}

// ---------------------------------------------------------------- Laplacians, 2D

#[test]
fn laplacians_2d_vanish_on_linear_functions_at_interior_nodes() {
    let (pts, tris, boundary) = grid(10, 0.8, SEED + 7);
    let mesh = Mesh::from_triangles(&pts, &tris).unwrap();
    let f: Vec<f64> = pts.iter().map(|p| 0.3 - 1.7 * p[0] + 2.2 * p[1]).collect();
    let lumped = mesh.laplacian_lumped(Some(&boundary)).unwrap().matvec(&f);
    let full = mesh
        .full_laplacian(Some(&boundary), MassBoundaryRule::Exclude)
        .unwrap()
        .apply(&f)
        .unwrap();
    let lump = mesh
        .full_laplacian(Some(&boundary), MassBoundaryRule::Lump)
        .unwrap()
        .apply(&f)
        .unwrap();
    let divgrad = mesh.divgrad(Some(&boundary)).unwrap().matvec(&f);
    for g in [&lumped, &full, &lump, &divgrad] {
        assert!(
            max_abs(g.iter().copied()) < 1e-10,
            "{}",
            max_abs(g.iter().copied())
        );
    }
    // ... while a quadratic is not reproduced on the perturbed mesh (the 2D failure of §5.3.2).
    let q: Vec<f64> = pts.iter().map(|p| p[0] * p[0]).collect();
    let gq = mesh.laplacian_lumped(Some(&boundary)).unwrap().matvec(&q);
    assert!(
        max_abs(
            (0..pts.len())
                .filter(|&a| !boundary[a])
                .map(|a| gq[a] - 2.0)
        ) > 0.05
    );
}

#[test]
fn lumped_laplacian_on_the_regular_grid_is_the_five_point_stencil() {
    // On right triangles the diagonal edges have cot 90° = 0 and the grid edges weight 1,
    // m₀ = h²: the five-point stencil, exact on every quadratic.
    let m = 8;
    let (pts, tris, boundary) = grid(m, 0.0, 0);
    let mesh = Mesh::from_triangles(&pts, &tris).unwrap();
    let lap = mesh.laplacian_lumped(Some(&boundary)).unwrap();
    let h2 = 1.0 / (m * m) as f64;
    let id = |i: usize, j: usize| j * (m + 1) + i;
    let (c, nb) = (id(3, 4), [id(2, 4), id(4, 4), id(3, 3), id(3, 5)]);
    let (cols, vals) = lap.row(c);
    for (&j, &v) in cols.iter().zip(vals) {
        let want = if j == c {
            -4.0 / h2
        } else if nb.contains(&j) {
            1.0 / h2
        } else {
            0.0
        };
        assert!((v - want).abs() < 1e-9, "col {j}: {v} vs {want}");
    }
    for (q, want) in [(0usize, 2.0), (1, 0.0), (2, 2.0)] {
        let f: Vec<f64> = pts
            .iter()
            .map(|p| [p[0] * p[0], p[0] * p[1], p[1] * p[1]][q])
            .collect();
        let g = lap.matvec(&f);
        for a in (0..pts.len()).filter(|&a| !boundary[a]) {
            assert!((g[a] - want).abs() < 1e-10);
        }
    }
}

// ---------------------------------------------------------------- gradient, divergence

#[test]
fn gradient_is_exact_on_linear_fields_at_every_node() {
    let (pts, tris, _) = grid(9, 0.8, SEED + 8);
    let mesh = Mesh::from_triangles(&pts, &tris).unwrap();
    let grad = mesh.gradient(None).unwrap();
    let f: Vec<f64> = pts.iter().map(|p| 0.5 + 3.0 * p[0] - 1.25 * p[1]).collect();
    let (gx, gy) = (grad[0].matvec(&f), grad[1].matvec(&f));
    assert!(gx.iter().all(|g| (g - 3.0).abs() < 1e-12));
    assert!(gy.iter().all(|g| (g + 1.25).abs() < 1e-12));
    let (x, _) = random_nodes_1d(30, SEED + 9);
    let g1 = Mesh::from_nodes_1d(&x).unwrap().gradient(None).unwrap();
    let gv = g1[0].matvec(&x.iter().map(|x| 2.0 - 0.75 * x).collect::<Vec<_>>());
    assert!(gv.iter().all(|g| (g + 0.75).abs() < 1e-10));
}

#[test]
fn divergence_is_the_adjoint_and_the_direct_form_on_interior_rows() {
    let (pts, tris, boundary) = grid(8, 0.7, SEED + 10);
    let mesh = Mesh::from_triangles(&pts, &tris).unwrap();
    let n = pts.len();
    let m0 = mesh.lumped_mass();
    let grad = mesh.gradient(None).unwrap();
    let div = mesh.divergence(None).unwrap();
    let gmats = mesh.gradient_matrices();
    let p: Vec<f64> = pts.iter().map(|q| (3.0 * q[0]).cos() + q[1]).collect();
    let vx: Vec<f64> = pts.iter().map(|q| q[0] * q[1]).collect();
    let vy: Vec<f64> = pts.iter().map(|q| (q[0] - q[1]).sin()).collect();
    // Σ m_a p_a (∇·v)_a = −Σ m_a v_a·(∇p)_a.
    let dv: Vec<f64> = div[0]
        .matvec(&vx)
        .iter()
        .zip(div[1].matvec(&vy))
        .map(|(a, b)| a + b)
        .collect();
    let (gpx, gpy) = (grad[0].matvec(&p), grad[1].matvec(&p));
    let lhs: f64 = (0..n).map(|a| m0[a] * p[a] * dv[a]).sum();
    let rhs: f64 = -(0..n)
        .map(|a| m0[a] * (vx[a] * gpx[a] + vy[a] * gpy[a]))
        .sum::<f64>();
    assert!((lhs - rhs).abs() < 1e-12 * lhs.abs().max(1.0));
    // On interior rows −m₀⁻¹ Gᵀ = m₀⁻¹ G (G + Gᵀ = ∫ ∇(s_a s_b) vanishes when s_a = 0 on ∂Ω).
    for i in 0..2 {
        let (d, gm) = (dense(&div[i]), dense(&gmats[i]));
        for a in (0..n).filter(|&a| !boundary[a]) {
            for b in 0..n {
                assert!(
                    (d[(a, b)] - gm[(a, b)] / m0[a]).abs() < 1e-10,
                    "{i} {a} {b}"
                );
            }
        }
    }
    // Divergence of a linear field (div = a + d) is exact at interior nodes.
    let ux: Vec<f64> = pts.iter().map(|q| 2.0 * q[0] - q[1]).collect();
    let uy: Vec<f64> = pts.iter().map(|q| 0.5 * q[0] + 3.0 * q[1]).collect();
    let du: Vec<f64> = div[0]
        .matvec(&ux)
        .iter()
        .zip(div[1].matvec(&uy))
        .map(|(a, b)| a + b)
        .collect();
    for a in (0..n).filter(|&a| !boundary[a]) {
        assert!((du[a] - 5.0).abs() < 1e-10);
    }
}

#[test]
fn divgrad_equals_the_product_of_the_matrices() {
    let (pts, tris, boundary) = grid(6, 0.6, SEED + 11);
    let mesh = Mesh::from_triangles(&pts, &tris).unwrap();
    let grad = mesh.gradient(None).unwrap();
    let div = mesh.divergence(Some(&boundary)).unwrap();
    let want = dense(&div[0]) * dense(&grad[0]) + dense(&div[1]) * dense(&grad[1]);
    let got = dense(&mesh.divgrad(Some(&boundary)).unwrap());
    assert!((&got - &want).amax() < 1e-12 * want.amax());
    for a in (0..pts.len()).filter(|&a| boundary[a]) {
        assert!(got.row(a).iter().all(|&v| v == 0.0));
    }
    // m₀ · divgrad (no mask) is symmetric negative semi-definite.
    let full = dense(&mesh.divgrad(None).unwrap());
    let m0 = DMatrix::from_diagonal(&DVector::from_vec(mesh.lumped_mass()));
    let s = &m0 * full;
    assert!((&s - s.transpose()).amax() < 1e-12 * s.amax());
    assert!(nalgebra::SymmetricEigen::new(s.clone()).eigenvalues.max() < 1e-12 * s.amax());
}

// ---------------------------------------------------------------- Poisson

#[test]
fn poisson_1d_lumped_exact_on_quadratics_full_exact_on_cubics() {
    let (x, boundary) = random_nodes_1d(50, SEED + 12);
    let mesh = Mesh::from_nodes_1d(&x).unwrap();
    let q: Vec<f64> = x.iter().map(|x| 1.0 - x + 3.0 * x * x).collect();
    let gq = vec![6.0; x.len()];
    let c: Vec<f64> = x.iter().map(|x| x * x * x - 2.0 * x).collect();
    let gc: Vec<f64> = x.iter().map(|x| 6.0 * x).collect();
    let err = |f: &[f64], want: &[f64]| max_abs(f.iter().zip(want).map(|(a, b)| a - b));
    for kind in [MassKind::Lumped, MassKind::Full] {
        let f = mesh.poisson(&gq, &boundary, &q, kind).unwrap();
        assert!(err(&f, &q) < 1e-12, "{kind:?} quadratic: {}", err(&f, &q));
    }
    let f = mesh.poisson(&gc, &boundary, &c, MassKind::Full).unwrap();
    assert!(err(&f, &c) < 1e-12, "full cubic: {}", err(&f, &c));
    let f = mesh.poisson(&gc, &boundary, &c, MassKind::Lumped).unwrap();
    assert!(err(&f, &c) > 1e-5, "lumped cubic: {}", err(&f, &c));
}

#[test]
fn poisson_2d_reproduces_linear_and_converges_on_a_smooth_solution() {
    let (pts, tris, boundary) = grid(7, 0.6, SEED + 13);
    let mesh = Mesh::from_triangles(&pts, &tris).unwrap();
    let lin: Vec<f64> = pts.iter().map(|p| 1.0 + p[0] - 2.0 * p[1]).collect();
    let zero = vec![0.0; pts.len()];
    for kind in [MassKind::Lumped, MassKind::Full] {
        let f = mesh.poisson(&zero, &boundary, &lin, kind).unwrap();
        assert!(max_abs(f.iter().zip(&lin).map(|(a, b)| a - b)) < 1e-12);
    }
    // f = sin(πx) sin(πy), ∇²f = −2π² f: the nodal error is O(h²) on perturbed grids.
    let pi = std::f64::consts::PI;
    let mut errs = Vec::new();
    for m in [8, 16, 32] {
        let (pts, tris, boundary) = grid(m, 0.2, SEED + m as u64);
        let mesh = Mesh::from_triangles(&pts, &tris).unwrap();
        let fe: Vec<f64> = pts
            .iter()
            .map(|p| (pi * p[0]).sin() * (pi * p[1]).sin())
            .collect();
        let g: Vec<f64> = fe.iter().map(|f| -2.0 * pi * pi * f).collect();
        let f = mesh
            .poisson(&g, &boundary, &vec![0.0; pts.len()], MassKind::Full)
            .unwrap();
        errs.push(max_abs(f.iter().zip(&fe).map(|(a, b)| a - b)));
    }
    assert!(
        errs[0] / errs[1] > 3.0 && errs[1] / errs[2] > 3.0,
        "{errs:?}"
    );
}

// ---------------------------------------------------------------- bad input

#[test]
fn bad_input_is_reported() {
    assert!(matches!(
        Mesh::from_nodes_1d(&[0.0]),
        Err(Error::TooFewPoints { .. })
    ));
    assert_eq!(
        Mesh::from_nodes_1d(&[0.0, 0.5, 1.0, 0.5]).unwrap_err(),
        Error::Duplicate {
            first: 1,
            second: 3
        }
    );
    assert!(matches!(
        Mesh::from_nodes_1d(&[0.0, f64::NAN]),
        Err(Error::NonFinite { index: 1 })
    ));
    let pts = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [5.0, 5.0]];
    assert!(Mesh::from_triangles(&pts, &[[0, 2, 1]]).is_err()); // clockwise
    assert!(Mesh::from_triangles(&pts, &[[0, 1, 7]]).is_err()); // out of range
    assert!(Mesh::from_triangles(&pts, &[[0, 1, 1]]).is_err()); // repeated vertex
    assert!(Mesh::from_triangles(&[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]], &[[0, 1, 2]]).is_err());
    let mesh = Mesh::from_triangles(&pts, &[[0, 1, 3], [0, 3, 2]]).unwrap();
    // Node 4 is in no triangle: an error unless it is a boundary node.
    assert!(mesh.laplacian_lumped(None).is_err());
    let b = [false, false, false, false, true];
    assert!(mesh.laplacian_lumped(Some(&b)).is_ok());
    assert!(mesh.laplacian_lumped(Some(&b[..3])).is_err());
    assert!(mesh
        .full_laplacian(None, MassBoundaryRule::Exclude)
        .is_err());
    // Poisson: needs a Dirichlet node, and every node connected to one.
    let f0 = [0.0; 5];
    assert!(mesh
        .poisson(&f0, &[false; 5], &f0, MassKind::Lumped)
        .is_err());
    assert!(matches!(
        mesh.poisson(
            &f0,
            &[true, false, false, false, false],
            &f0,
            MassKind::Lumped
        ),
        Err(Error::InvalidInput(_))
    ));
    assert!(mesh
        .poisson(&[f64::NAN; 5], &b, &f0, MassKind::Lumped)
        .is_err());
}

// ---------------------------------------------------------------- periodic meshes

/// A perturbed `m × m` periodic grid on the unit torus (nodes at `(i, j)/m` plus a
/// per-node displacement), as (points, triangles, offsets), and the same triangles
/// unfolded on the `(m+1) × (m+1)` grid of images with the owner of every image node.
#[allow(clippy::type_complexity)]
fn periodic_grid(
    m: usize,
    amp: f64,
    seed: u64,
) -> (
    Vec<[f64; 2]>,
    Vec<[usize; 3]>,
    Vec<[[i32; 2]; 3]>,
    Vec<[f64; 2]>,
    Vec<[usize; 3]>,
    Vec<usize>,
) {
    let mut rng = SmallRng::seed_from_u64(seed);
    let h = 1.0 / m as f64;
    let disp: Vec<[f64; 2]> = (0..m * m)
        .map(|_| {
            [
                amp * h * (rng.random::<f64>() - 0.5),
                amp * h * (rng.random::<f64>() - 0.5),
            ]
        })
        .collect();
    let pts: Vec<[f64; 2]> = (0..m * m)
        .map(|a| {
            [
                (a % m) as f64 * h + disp[a][0],
                (a / m) as f64 * h + disp[a][1],
            ]
        })
        .collect();
    let own = |i: usize, j: usize| (j % m) * m + (i % m);
    let ext_id = |i: usize, j: usize| j * (m + 1) + i;
    let mut ext = Vec::new();
    let mut owner = Vec::new();
    for j in 0..=m {
        for i in 0..=m {
            let o = own(i, j);
            ext.push([i as f64 * h + disp[o][0], j as f64 * h + disp[o][1]]);
            owner.push(o);
        }
    }
    let (mut tris, mut offs, mut ext_tris) = (Vec::new(), Vec::new(), Vec::new());
    for j in 0..m {
        for i in 0..m {
            for cell in [[(0, 0), (1, 0), (1, 1)], [(0, 0), (1, 1), (0, 1)]] {
                let mut t = [0usize; 3];
                let mut o = [[0i32; 2]; 3];
                let mut e = [0usize; 3];
                for (k, &(di, dj)) in cell.iter().enumerate() {
                    let (ii, jj) = (i + di, j + dj);
                    t[k] = own(ii, jj);
                    o[k] = [i32::from(ii == m), i32::from(jj == m)];
                    e[k] = ext_id(ii, jj);
                }
                tris.push(t);
                offs.push(o);
                ext_tris.push(e);
            }
        }
    }
    (pts, tris, offs, ext, ext_tris, owner)
}

/// Sum the rows and columns of image nodes into their owners.
fn fold(a: &Csr, owner: &[usize], n: usize) -> DMatrix<f64> {
    let mut out = DMatrix::zeros(n, n);
    for i in 0..a.nrows {
        let (c, v) = a.row(i);
        for (&j, &x) in c.iter().zip(v) {
            out[(owner[i], owner[j])] += x;
        }
    }
    out
}

#[test]
fn periodic_2d_matrices_are_the_folded_matrices_of_the_unfolded_mesh() {
    let m = 7;
    let (pts, tris, offs, ext, ext_tris, owner) = periodic_grid(m, 0.6, SEED + 30);
    let per = Mesh::from_periodic_triangles(&pts, &tris, &offs, [1.0, 1.0]).unwrap();
    let unf = Mesh::from_triangles(&ext, &ext_tris).unwrap();
    let n = pts.len();
    let close = |a: &DMatrix<f64>, b: &DMatrix<f64>| (a - b).amax() <= 1e-12 * b.amax();
    assert!(close(
        &dense(&per.stiffness()),
        &fold(&unf.stiffness(), &owner, n)
    ));
    assert!(close(&dense(&per.mass()), &fold(&unf.mass(), &owner, n)));
    for (g, u) in per.gradient_matrices().iter().zip(unf.gradient_matrices()) {
        assert!(close(&dense(g), &fold(&u, &owner, n)));
    }
    let m0 = per.lumped_mass();
    assert!((m0.iter().sum::<f64>() - 1.0).abs() < 1e-14);
    // No boundary on the torus: Λ has zero row sums and the divergence is the direct
    // form on every row (G + Gᵀ = ∫ ∇(s_a s_b) = 0 everywhere).
    let k = dense(&per.stiffness());
    assert!((0..n).all(|a| k.row(a).sum().abs() < 1e-12 * k.amax()));
    for (d, g) in per
        .divergence(None)
        .unwrap()
        .iter()
        .zip(per.gradient_matrices())
    {
        let (d, g) = (dense(d), dense(&g));
        for a in 0..n {
            for b in 0..n {
                assert!((d[(a, b)] - g[(a, b)] / m0[a]).abs() < 1e-10);
            }
        }
    }
}

#[test]
fn periodic_regular_grid_reproduces_the_discrete_eigenvalue() {
    // cos 2πx on the unperturbed m × m torus: the five-point stencil gives
    // (2 cos 2πh − 2)/h² · f exactly (lumped), and the gradient of sin 2πx is the
    // centred difference sin(2πh)/h · cos 2πx.
    let m = 12;
    let (pts, tris, offs, ..) = periodic_grid(m, 0.0, 0);
    let mesh = Mesh::from_periodic_triangles(&pts, &tris, &offs, [1.0, 1.0]).unwrap();
    let h = 1.0 / m as f64;
    let tau = std::f64::consts::TAU;
    let f: Vec<f64> = pts.iter().map(|p| (tau * p[0]).cos()).collect();
    let lam = (2.0 * (tau * h).cos() - 2.0) / (h * h);
    let g = mesh.laplacian_lumped(None).unwrap().matvec(&f);
    assert!(g.iter().zip(&f).all(|(g, f)| (g - lam * f).abs() < 1e-9));
    let s: Vec<f64> = pts.iter().map(|p| (tau * p[0]).sin()).collect();
    let gx = mesh.gradient(None).unwrap()[0].matvec(&s);
    let mu = (tau * h).sin() / h;
    assert!(gx.iter().zip(&f).all(|(g, c)| (g - mu * c).abs() < 1e-10));
}

#[test]
fn periodic_1d_mesh_closes_the_loop() {
    let (x0, _) = random_nodes_1d(20, SEED + 31);
    let x: Vec<f64> = x0.into_iter().filter(|&v| v < 1.0).collect(); // [0, 1)
    let mesh = Mesh::from_nodes_1d_periodic(&x, 1.0).unwrap();
    assert_eq!(mesh.num_elements(), x.len());
    assert!((mesh.lumped_mass().iter().sum::<f64>() - 1.0).abs() < 1e-14);
    // Folding oracle: the open mesh on x ∪ {x_min + 1}, with the image folded onto x_min.
    let imin = (0..x.len()).min_by(|&a, &b| x[a].total_cmp(&x[b])).unwrap();
    let mut ext = x.clone();
    ext.push(x[imin] + 1.0);
    let mut owner: Vec<usize> = (0..x.len()).collect();
    owner.push(imin);
    let unf = Mesh::from_nodes_1d(&ext).unwrap();
    let n = x.len();
    for (a, b) in [
        (mesh.stiffness(), unf.stiffness()),
        (mesh.mass(), unf.mass()),
    ] {
        let (a, b) = (dense(&a), fold(&b, &owner, n));
        assert!((&a - &b).amax() < 1e-12 * b.amax());
    }
    // With one Dirichlet node the loop is the interval [x_min, x_min + 1] with both ends
    // fixed: f = (x − x_min)(x − x_min − 1), ∇²f = 2 is reproduced nodally by both masses.
    let b: Vec<bool> = (0..n).map(|a| a == imin).collect();
    let fe: Vec<f64> = x
        .iter()
        .map(|&v| (v - x[imin]) * (v - x[imin] - 1.0))
        .collect();
    for kind in [MassKind::Lumped, MassKind::Full] {
        let f = mesh.poisson(&vec![2.0; n], &b, &fe, kind).unwrap();
        assert!(
            max_abs(f.iter().zip(&fe).map(|(a, b)| a - b)) < 1e-12,
            "{kind:?}"
        );
    }
    // Bad input.
    assert!(Mesh::from_nodes_1d_periodic(&[0.0, 0.5, 1.0], 1.0).is_err());
    assert!(Mesh::from_nodes_1d_periodic(&[0.0, 0.5], 0.0).is_err());
    let (pts, tris, offs, ..) = periodic_grid(4, 0.0, 0);
    assert!(Mesh::from_periodic_triangles(&pts, &tris, &offs[1..], [1.0, 1.0]).is_err());
    assert!(Mesh::from_periodic_triangles(&pts, &tris, &offs, [-1.0, 1.0]).is_err());
    let zero = vec![[[0i32; 2]; 3]; tris.len()];
    assert!(Mesh::from_periodic_triangles(&pts, &tris, &zero, [1.0, 1.0]).is_err());
    // folded
}

/// Seeded random points in the unit square, in random order.
fn random_points_2d(n: usize, seed: u64) -> Vec<[f64; 2]> {
    let mut rng = SmallRng::seed_from_u64(seed);
    (0..n).map(|_| [rng.random(), rng.random()]).collect()
}

/// Entries of two matrices with the same sparsity pattern agree to `tol · max |a|`.
fn assert_same_csr(a: &Csr, b: &Csr, tol: f64) {
    assert_eq!((a.nrows, a.ncols), (b.nrows, b.ncols));
    assert_eq!(a.indptr, b.indptr);
    assert_eq!(a.indices, b.indices);
    let scale = max_abs(a.data.iter().copied());
    let err = max_abs(a.data.iter().zip(&b.data).map(|(x, y)| x - y));
    assert!(
        err <= tol * scale,
        "entries differ by {err} (scale {scale})"
    );
}

#[test]
fn relabelled_delaunay_mesh_equals_the_mesh_in_user_labels() {
    // Mesh::delaunay works on Hilbert labels internally; every public output must be
    // the one of the same triangles in the caller's labels (up to summation order).
    let pts = random_points_2d(3000, SEED);
    let tris = delaunay_triangles(&pts).unwrap();
    let plain = Mesh::from_triangles(&pts, &tris).unwrap();
    let relab = Mesh::delaunay(&pts).unwrap();
    assert!(relab.relabel.is_some());
    assert_eq!(relab.num_elements(), plain.num_elements());
    let hull = crate::geometry::delaunay::Triangulation::new(&pts)
        .unwrap()
        .hull;
    let mut boundary = vec![false; pts.len()];
    for &h in &hull {
        boundary[h] = true;
    }
    let b = Some(boundary.as_slice());
    assert_same_csr(&plain.stiffness(), &relab.stiffness(), 1e-14);
    assert_same_csr(&plain.mass(), &relab.mass(), 1e-14);
    assert_same_csr(
        &plain.laplacian_lumped(b).unwrap(),
        &relab.laplacian_lumped(b).unwrap(),
        1e-14,
    );
    assert_same_csr(
        &plain.divgrad(b).unwrap(),
        &relab.divgrad(b).unwrap(),
        1e-13,
    );
    for (g, h) in plain
        .gradient(b)
        .unwrap()
        .iter()
        .zip(&relab.gradient(b).unwrap())
    {
        assert_same_csr(g, h, 1e-14);
    }
    for (g, h) in plain
        .divergence(b)
        .unwrap()
        .iter()
        .zip(&relab.divergence(b).unwrap())
    {
        assert_same_csr(g, h, 1e-14);
    }
    for (g, h) in plain
        .gradient_matrices()
        .iter()
        .zip(&relab.gradient_matrices())
    {
        assert_same_csr(g, h, 1e-14);
    }
    let (m0, m1) = (plain.lumped_mass(), relab.lumped_mass());
    assert!(max_abs(m0.iter().zip(&m1).map(|(x, y)| x - y)) <= 1e-15);
    for a in [0, 17, 2999] {
        assert_eq!(plain.node(a), relab.node(a));
    }
    // elements in the same order, with user labels
    for e in [0, 100, relab.num_elements() - 1] {
        assert_eq!(plain.element(e), relab.element(e));
    }
    // the full Laplacian and the Poisson solve see the user-labelled matrices
    let f: Vec<f64> = pts.iter().map(|p| p[0] * p[0] + p[1]).collect();
    let lp = plain
        .full_laplacian(b, MassBoundaryRule::Extrapolate)
        .unwrap()
        .apply(&f)
        .unwrap();
    let lr = relab
        .full_laplacian(b, MassBoundaryRule::Extrapolate)
        .unwrap()
        .apply(&f)
        .unwrap();
    assert!(max_abs(lp.iter().zip(&lr).map(|(x, y)| x - y)) <= 1e-9 * max_abs(lp.clone()));
    // a wrong mask length is still reported
    assert!(relab.laplacian_lumped(Some(&[true; 5])).is_err());
}

#[test]
fn delaunay_triangles_are_counter_clockwise_and_cut_a_grid_one_way() {
    // a 20 × 20 grid from k/(L+1), shuffled: the shear cuts every cell along the same
    // diagonal, and every triangle is positively oriented in the unsheared coordinates
    let m = 20;
    let mut pts: Vec<[f64; 2]> = (0..m * m)
        .map(|k| {
            [
                (k % m + 1) as f64 / (m + 1) as f64,
                (k / m + 1) as f64 / (m + 1) as f64,
            ]
        })
        .collect();
    let mut rng = SmallRng::seed_from_u64(SEED);
    for i in (1..pts.len()).rev() {
        pts.swap(i, rng.random_range(0..=i));
    }
    let tris = delaunay_triangles(&pts).unwrap();
    assert_eq!(tris.len(), 2 * (m - 1) * (m - 1));
    let c = |v: usize| robust::Coord {
        x: pts[v][0],
        y: pts[v][1],
    };
    let mut diag = std::collections::HashSet::new();
    for t in &tris {
        assert!(robust::orient2d(c(t[0]), c(t[1]), c(t[2])) > 0.0);
        // the hypotenuse of each right triangle: the edge whose ends differ in x and y
        for k in 0..3 {
            let (p, q) = (pts[t[k]], pts[t[(k + 1) % 3]]);
            let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
            if dx.abs() > 1e-9 && dy.abs() > 1e-9 {
                diag.insert((dx * dy).signum() as i32);
            }
        }
    }
    assert_eq!(diag.len(), 1, "cells cut along both diagonals");
}

#[test]
fn iterative_mass_solves_equal_the_direct_factorisation() {
    // every boundary rule, 2D (random Delaunay mesh) and 1D (random nodes): the Krylov
    // solves of large meshes give the factorised answer to ~round-off
    let pts = random_points_2d(4000, SEED + 1);
    let mesh2 = Mesh::delaunay(&pts).unwrap();
    let hull = crate::geometry::delaunay::Triangulation::new(&pts)
        .unwrap()
        .hull;
    let mut b2 = vec![false; pts.len()];
    for &h in &hull {
        b2[h] = true;
    }
    let f2: Vec<f64> = pts
        .iter()
        .map(|p| (3.0 * p[0]).sin() * (2.0 * p[1]).cos())
        .collect();
    let (x1, b1) = random_nodes_1d(3000, SEED + 2);
    let mesh1 = Mesh::from_nodes_1d(&x1).unwrap();
    let f1: Vec<f64> = x1.iter().map(|x| (5.0 * x).sin()).collect();
    for (mesh, b, f) in [(&mesh2, &b2, &f2), (&mesh1, &b1, &f1)] {
        for (rule, mask) in [
            (MassBoundaryRule::Extrapolate, Some(b.as_slice())),
            (MassBoundaryRule::Lump, Some(b.as_slice())),
            (MassBoundaryRule::Exclude, Some(b.as_slice())),
            (MassBoundaryRule::Extrapolate, None),
        ] {
            let direct = mesh
                .full_laplacian_with(mask, rule, MassSolver::Direct)
                .unwrap()
                .apply(f)
                .unwrap();
            let iter = mesh
                .full_laplacian_with(mask, rule, MassSolver::Iterative)
                .unwrap()
                .apply(f)
                .unwrap();
            let scale = max_abs(direct.iter().copied());
            let err = max_abs(direct.iter().zip(&iter).map(|(x, y)| x - y));
            assert!(err <= 1e-10 * scale, "{rule:?}: {err} (scale {scale})");
        }
    }
}

#[test]
fn transpose_of_the_full_laplacian_is_its_adjoint() {
    // <L f, y> = <f, Lᵀ y> for every rule and both solvers (the extrapolated system is not
    // symmetric, so the transposed solve is exercised), and Lᵀ on unit vectors is the
    // transpose of L on unit vectors
    let pts = random_points_2d(300, SEED + 3);
    let mesh = Mesh::delaunay(&pts).unwrap();
    let hull = crate::geometry::delaunay::Triangulation::new(&pts)
        .unwrap()
        .hull;
    let mut b = vec![false; pts.len()];
    for &h in &hull {
        b[h] = true;
    }
    let f: Vec<f64> = pts
        .iter()
        .map(|p| (3.0 * p[0]).sin() + p[1] * p[1])
        .collect();
    let y: Vec<f64> = pts.iter().map(|p| (2.0 * p[1]).cos() - p[0]).collect();
    let dot = |u: &[f64], v: &[f64]| u.iter().zip(v).map(|(a, b)| a * b).sum::<f64>();
    for solver in [MassSolver::Direct, MassSolver::Iterative] {
        for (rule, mask) in [
            (MassBoundaryRule::Extrapolate, Some(b.as_slice())),
            (MassBoundaryRule::Lump, Some(b.as_slice())),
            (MassBoundaryRule::Exclude, Some(b.as_slice())),
            (MassBoundaryRule::Extrapolate, None),
        ] {
            let lap = mesh.full_laplacian_with(mask, rule, solver).unwrap();
            let (lf, lty) = (lap.apply(&f).unwrap(), lap.apply_transpose(&y).unwrap());
            let (p, q) = (dot(&lf, &y), dot(&f, &lty));
            assert!(
                (p - q).abs() <= 1e-10 * p.abs().max(1.0),
                "{rule:?} {solver:?}: {p} vs {q}"
            );
        }
    }
    let lap = mesh
        .full_laplacian_with(Some(&b), MassBoundaryRule::Extrapolate, MassSolver::Direct)
        .unwrap();
    let n = pts.len();
    let unit = |j: usize| {
        (0..n)
            .map(|i| f64::from(u8::from(i == j)))
            .collect::<Vec<f64>>()
    };
    let cols: Vec<Vec<f64>> = (0..n).map(|j| lap.apply(&unit(j)).unwrap()).collect();
    for i in (0..n).step_by(37) {
        // Lᵀ e_i is row i of L, whose entry j is (L e_j)_i
        let row = lap.apply_transpose(&unit(i)).unwrap();
        for j in 0..n {
            assert!((row[j] - cols[j][i]).abs() <= 1e-9 * (1.0 + cols[j][i].abs()));
        }
    }
}
