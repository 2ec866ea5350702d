//! Unit tests: consistency identities to round-off, finite differences of the solver's
//! own `s_a(x)`, the LME → FEM limit, failure statuses, the 1D h rule.

use super::*;
use crate::particles::ParticleSet;
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

const SEED: u64 = 0x5eed_4d45;

/// The defaults with the fixed gap: one solve per node (finite differences of a fixed
/// problem, and the failures the adaptive strategy would retry).
const FIXED: MaxEntParams = MaxEntParams {
    method: Method::Sme,
    g_star: 0.25,
    g_tensor: None,
    gamma: 0.8,
    cutoff: 3.0,
    tol: 1e-13,
    max_iter: 100,
    gap_mode: GapMode::Fixed,
    max_gap_halvings: 6,
    kappa_max: 50.0,
};

/// Brute-force neighbours within `r_b` of each query (the kd-tree is not ours).
fn brute_neighbours<const D: usize>(
    points: &[[f64; D]],
    at: &[[f64; D]],
    r: &[f64],
) -> (Vec<usize>, Vec<usize>) {
    let mut indptr = vec![0];
    let mut indices = Vec::new();
    for (q, &rb) in at.iter().zip(r) {
        for (a, p) in points.iter().enumerate() {
            let d2: f64 = (0..D).map(|i| (p[i] - q[i]).powi(2)).sum();
            if d2 <= rb * rb {
                indices.push(a);
            }
        }
        indptr.push(indices.len());
    }
    (indptr, indices)
}

/// Distance to the k-th nearest other point (brute force).
fn kth_other<const D: usize>(points: &[[f64; D]], k: usize) -> Vec<f64> {
    points
        .iter()
        .enumerate()
        .map(|(b, q)| {
            let mut d: Vec<f64> = points
                .iter()
                .enumerate()
                .filter(|&(a, _)| a != b)
                .map(|(_, p)| (0..D).map(|i| (p[i] - q[i]).powi(2)).sum::<f64>().sqrt())
                .collect();
            d.sort_by(f64::total_cmp);
            d[k - 1]
        })
        .collect()
}

/// Random points in the open unit square plus a boundary ring at spacing ≈ 1/√n.
fn cloud_2d(n: usize, seed: u64) -> Vec<[f64; 2]> {
    let mut rng = SmallRng::seed_from_u64(seed);
    let mut p: Vec<[f64; 2]> = (0..n)
        .map(|_| [rng.random::<f64>(), rng.random::<f64>()])
        .collect();
    let m = (n as f64).sqrt().round() as usize;
    for k in 0..m {
        let t = k as f64 / m as f64;
        p.extend_from_slice(&[[t, 0.0], [1.0, t], [1.0 - t, 1.0], [0.0, 1.0 - t]]);
    }
    p
}

fn cloud_1d(n: usize, seed: u64) -> Vec<[f64; 1]> {
    let mut rng = SmallRng::seed_from_u64(seed);
    let mut p: Vec<[f64; 1]> = (0..n).map(|_| [rng.random::<f64>()]).collect();
    p.push([0.0]);
    p.push([1.0]);
    p
}

struct Problem<const D: usize> {
    points: Vec<[f64; D]>,
    h: Vec<f64>,
    indptr: Vec<usize>,
    indices: Vec<usize>,
}

fn problem<const D: usize>(points: Vec<[f64; D]>, h: Vec<f64>, cutoff: f64) -> Problem<D> {
    let r: Vec<f64> = h.iter().map(|v| cutoff * v).collect();
    let (indptr, indices) = brute_neighbours(&points, &points, &r);
    Problem {
        points,
        h,
        indptr,
        indices,
    }
}

fn problem_2d(n: usize, seed: u64) -> Problem<2> {
    let points = cloud_2d(n, seed);
    let h = kth_other(&points, 6);
    problem(points, h, 3.0)
}

fn problem_1d(n: usize, seed: u64) -> Problem<1> {
    let points = cloud_1d(n, seed);
    let x: Vec<f64> = points.iter().map(|p| p[0]).collect();
    let h = h_1d_rule(&x).unwrap();
    problem(points, h, 3.0)
}

/// Σ_a M[b, a] · w(a) over row b.
fn row_sum(m: &Csr, b: usize, w: impl Fn(usize) -> f64) -> f64 {
    let (c, v) = m.row(b);
    c.iter().zip(v).map(|(&a, &x)| x * w(a)).sum()
}

/// Particles at distance ≥ `margin` from the boundary of the unit box.
fn deep<const D: usize>(points: &[[f64; D]], margin: f64) -> Vec<usize> {
    (0..points.len())
        .filter(|&b| points[b].iter().all(|&c| c >= margin && c <= 1.0 - margin))
        .collect()
}

/// Every identity of the module doc at the interior particles.
fn check_identities<const D: usize>(
    pr: &Problem<D>,
    params: &MaxEntParams,
    margin: f64,
    second_order: bool,
) {
    // adaptive gap: every interior node must be solved, each with the gap it reports
    let params = &MaxEntParams {
        gap_mode: GapMode::Adaptive,
        ..params.clone()
    };
    let sf = shape_functions(
        &pr.points,
        &pr.points,
        &pr.indptr,
        &pr.indices,
        &pr.h,
        params,
        Derivs::Hessian,
    )
    .unwrap();
    let grad = sf.gradient.as_ref().unwrap();
    let hess = sf.hessian.as_ref().unwrap();
    let inner = deep(&pr.points, margin);
    assert!(
        inner.len() > 20,
        "too few interior particles: {}",
        inner.len()
    );
    let x = &pr.points;
    let mut worst = [0.0f64; 4];
    let mut ill = 0;
    for &b in &inner {
        let st = sf.report.status[b];
        // with a finite kappa_max an interior node may stay above it (rarely): its row
        // of the smallest kappa is kept and must reproduce like every other
        assert!(st.is_solved(), "interior node {b} at {:?}: {st:?}", x[b]);
        if st == Status::IllConditioned {
            assert!(sf.report.kappa[b] > params.kappa_max);
            assert!(!sf.values.row(b).0.is_empty());
            ill += 1;
        } else if params.kappa_max.is_finite() && params.method == Method::Sme {
            assert!(sf.report.kappa[b] <= params.kappa_max, "node {b}");
        }
        let hb = pr.h[b];
        let g: [[f64; D]; D] =
            std::array::from_fn(|k| std::array::from_fn(|l| sf.report.gap[b * D * D + k * D + l]));
        // zeroth, first and second moments (scaled by h)
        let s0 = row_sum(&sf.values, b, |_| 1.0);
        worst[0] = worst[0].max((s0 - 1.0).abs());
        for i in 0..D {
            let m1 = row_sum(&sf.values, b, |a| (x[a][i] - x[b][i]) / hb);
            worst[0] = worst[0].max(m1.abs());
            if second_order {
                for j in 0..D {
                    let m2 = row_sum(&sf.values, b, |a| {
                        (x[a][i] - x[b][i]) * (x[a][j] - x[b][j]) / (hb * hb)
                    });
                    worst[0] = worst[0].max((m2 - g[i][j]).abs());
                }
            }
        }
        // Σ ∇s = 0, Σ ∇s x = I (scaled by h: ∇ has units 1/h)
        for i in 0..D {
            worst[1] = worst[1].max((row_sum(&grad[i], b, |_| 1.0) * hb).abs());
            for k in 0..D {
                let e = f64::from(u8::from(i == k));
                let v = row_sum(&grad[i], b, |a| x[a][k] - x[b][k]);
                worst[1] = worst[1].max((v - e).abs());
            }
        }
        // Σ ∇²s = 0, Σ ∇²s x = 0, (SME) Σ ∂_ij s x_k x_l = δ_ik δ_jl + δ_il δ_jk
        for i in 0..D {
            for j in 0..D {
                let m = &hess[i * D + j];
                worst[2] = worst[2].max((row_sum(m, b, |_| 1.0) * hb * hb).abs());
                for k in 0..D {
                    worst[2] = worst[2].max((row_sum(m, b, |a| x[a][k] - x[b][k]) * hb).abs());
                    if second_order {
                        for l in 0..D {
                            let e = f64::from(u8::from(i == k && j == l))
                                + f64::from(u8::from(i == l && j == k));
                            // relative to the exact value (2 or 1) or to 1 where it is 0
                            let v = row_sum(m, b, |a| (x[a][k] - x[b][k]) * (x[a][l] - x[b][l]));
                            worst[3] = worst[3].max((v - e).abs() / e.max(1.0));
                        }
                    }
                }
            }
        }
        if second_order {
            // the Laplacian operator on (x_k − x_bk)² (= 2), through `laplacian`
            let lap = laplacian(
                &pr.points,
                &pr.points[b..=b],
                &pr.indptr[b..=b + 1]
                    .iter()
                    .map(|v| v - pr.indptr[b])
                    .collect::<Vec<_>>(),
                &pr.indices[pr.indptr[b]..pr.indptr[b + 1]],
                &pr.h[b..=b],
                params,
            )
            .unwrap();
            for k in 0..D {
                let v = row_sum(&lap.matrix, 0, |a| (x[a][k] - x[b][k]).powi(2));
                worst[3] = worst[3].max((v - 2.0).abs() / 2.0);
            }
        }
    }
    assert!(
        ill * 50 <= inner.len(),
        "{ill} ill-conditioned interior nodes"
    );
    assert!(worst[0] <= 1e-12, "moment residual {:e}", worst[0]);
    assert!(worst[1] <= 1e-9, "gradient identities {:e}", worst[1]);
    assert!(worst[2] <= 1e-9, "hessian identities {:e}", worst[2]);
    assert!(
        worst[3] <= 1e-9,
        "second-order derivative reproduction {:e}",
        worst[3]
    );
}

/// The adaptive strategy that accepts every solution (no re-solves of ill-conditioned
/// nodes): the gap blends and widenings alone.
const ACCEPT_ALL: MaxEntParams = MaxEntParams {
    gap_mode: GapMode::Adaptive,
    kappa_max: f64::INFINITY,
    ..FIXED
};

#[test]
fn sme_2d_consistency_at_interior_particles() {
    // the defaults (re-solved nodes included) and the blends alone
    check_identities(&problem_2d(400, SEED), &MaxEntParams::default(), 0.15, true);
    check_identities(&problem_2d(400, SEED), &ACCEPT_ALL, 0.15, true);
}

#[test]
fn sme_1d_consistency_at_interior_particles() {
    check_identities(&problem_1d(80, SEED), &MaxEntParams::default(), 0.1, true);
}

#[test]
fn lme_first_order_consistency() {
    let params = MaxEntParams {
        method: Method::Lme,
        ..MaxEntParams::default()
    };
    check_identities(&problem_2d(300, SEED + 1), &params, 0.15, false);
    check_identities(&problem_1d(60, SEED + 1), &params, 0.1, false);
}

#[test]
fn sme_anisotropic_gap_tensor() {
    let params = MaxEntParams {
        g_tensor: Some([[0.3, 0.05, 0.0], [0.05, 0.2, 0.0], [0.0; 3]]),
        ..MaxEntParams::default()
    };
    check_identities(&problem_2d(300, SEED + 2), &params, 0.15, true);
}

/// Values, gradient and Hessian at the given points, neighbour set and h fixed.
fn eval_at<const D: usize>(
    pr: &Problem<D>,
    q: [f64; D],
    nbr: &[usize],
    h: f64,
    params: &MaxEntParams,
) -> ShapeFunctions<D> {
    shape_functions(
        &pr.points,
        &[q],
        &[0, nbr.len()],
        nbr,
        &[h],
        params,
        Derivs::Hessian,
    )
    .unwrap()
}

fn dense_row(m: &Csr, n: usize) -> Vec<f64> {
    let mut v = vec![0.0; n];
    let (c, x) = m.row(0);
    for (&a, &s) in c.iter().zip(x) {
        v[a] = s;
    }
    v
}

/// Central differences of the solver's own s_a(x) and ∇s_a(x), re-solved at x ± δ e_i.
fn check_fd<const D: usize>(
    pr: &Problem<D>,
    params: &MaxEntParams,
    nodes: &[usize],
    offset: [f64; D],
) {
    let n = pr.points.len();
    let mut worst = [0.0f64; 2];
    for &b in nodes {
        let nbr = &pr.indices[pr.indptr[b]..pr.indptr[b + 1]];
        let h = pr.h[b];
        let x0: [f64; D] = std::array::from_fn(|i| pr.points[b][i] + offset[i] * h);
        let sf = eval_at(pr, x0, nbr, h, params);
        assert_eq!(sf.report.status[0], Status::Solved);
        let grad = sf.gradient.as_ref().unwrap();
        let hess = sf.hessian.as_ref().unwrap();
        let delta = 1e-3 * h;
        let gscale = (0..D)
            .flat_map(|i| dense_row(&grad[i], n))
            .fold(0.0f64, |m, v| m.max(v.abs()));
        let hscale = hess
            .iter()
            .flat_map(|m| dense_row(m, n))
            .fold(0.0f64, |m, v| m.max(v.abs()));
        for j in 0..D {
            // fourth-order central differences: (8(f₁ − f₋₁) − (f₂ − f₋₂)) / 12δ
            let at_step = |k: f64| {
                let mut x = x0;
                x[j] += k * delta;
                let sf = eval_at(pr, x, nbr, h, params);
                assert_eq!(sf.report.status[0], Status::Solved);
                let g: Vec<Vec<f64>> = sf
                    .gradient
                    .as_ref()
                    .unwrap()
                    .iter()
                    .map(|m| dense_row(m, n))
                    .collect();
                (dense_row(&sf.values, n), g)
            };
            let (p1, m1, p2, m2) = (at_step(1.0), at_step(-1.0), at_step(2.0), at_step(-2.0));
            let fd = |f1: &[f64], f_1: &[f64], f2: &[f64], f_2: &[f64], a: usize| {
                (8.0 * (f1[a] - f_1[a]) - (f2[a] - f_2[a])) / (12.0 * delta)
            };
            let g = dense_row(&grad[j], n);
            for a in 0..n {
                let v = fd(&p1.0, &m1.0, &p2.0, &m2.0, a);
                worst[0] = worst[0].max((v - g[a]).abs() / gscale);
            }
            for i in 0..D {
                let hij = dense_row(&hess[i * D + j], n);
                for a in 0..n {
                    let v = fd(&p1.1[i], &m1.1[i], &p2.1[i], &m2.1[i], a);
                    worst[1] = worst[1].max((v - hij[a]).abs() / hscale);
                }
            }
        }
    }
    assert!(worst[0] <= 1e-6, "gradient vs FD: {:e}", worst[0]);
    assert!(worst[1] <= 1e-6, "hessian vs FD: {:e}", worst[1]);
}

#[test]
fn sme_2d_derivatives_match_finite_differences() {
    let pr = problem_2d(200, SEED + 3);
    let nodes: Vec<usize> = deep(&pr.points, 0.2).into_iter().take(6).collect();
    let params = FIXED;
    check_fd(&pr, &params, &nodes, [0.0, 0.0]);
    // between particles too
    check_fd(&pr, &params, &nodes, [0.21, -0.13]);
}

#[test]
fn sme_1d_derivatives_match_finite_differences() {
    let pr = problem_1d(50, SEED + 4);
    let nodes: Vec<usize> = deep(&pr.points, 0.2).into_iter().take(6).collect();
    check_fd(&pr, &FIXED, &nodes, [0.0]);
    check_fd(&pr, &FIXED, &nodes, [0.17]);
}

#[test]
fn lme_derivatives_match_finite_differences() {
    let params = MaxEntParams {
        method: Method::Lme,
        gamma: 1.7,
        ..FIXED
    };
    let pr = problem_2d(200, SEED + 5);
    let nodes: Vec<usize> = deep(&pr.points, 0.2).into_iter().take(6).collect();
    check_fd(&pr, &params, &nodes, [0.0, 0.0]);
    check_fd(&pr, &params, &nodes, [-0.3, 0.11]);
    let pr = problem_1d(50, SEED + 6);
    let nodes: Vec<usize> = deep(&pr.points, 0.2).into_iter().take(6).collect();
    check_fd(&pr, &params, &nodes, [0.23]);
}

#[test]
fn sme_3d_derivatives_match_finite_differences() {
    // a jittered 5×5×5 lattice, evaluation near the centre
    let mut rng = SmallRng::seed_from_u64(SEED + 7);
    let mut pts = Vec::new();
    for i in 0..5 {
        for j in 0..5 {
            for k in 0..5 {
                let c = [i, j, k].map(|v| f64::from(v) * 0.25);
                pts.push(c.map(|v| v + 0.05 * (rng.random::<f64>() - 0.5)));
            }
        }
    }
    let h = vec![0.3; pts.len()];
    let pr = problem(pts, h, 2.5);
    check_fd(&pr, &FIXED, &[62], [0.1, -0.05, 0.07]);
}

/// Barycentric coordinates of q in triangle (a, b, c).
fn barycentric(t: [[f64; 2]; 3], q: [f64; 2]) -> [f64; 3] {
    let det = (t[1][0] - t[0][0]) * (t[2][1] - t[0][1]) - (t[2][0] - t[0][0]) * (t[1][1] - t[0][1]);
    let l1 =
        ((q[0] - t[0][0]) * (t[2][1] - t[0][1]) - (t[2][0] - t[0][0]) * (q[1] - t[0][1])) / det;
    let l2 =
        ((t[1][0] - t[0][0]) * (q[1] - t[0][1]) - (q[0] - t[0][0]) * (t[1][1] - t[0][1])) / det;
    [1.0 - l1 - l2, l1, l2]
}

#[test]
fn lme_with_three_nodes_is_barycentric_for_any_gamma() {
    let pts = vec![[0.0, 0.0], [1.0, 0.2], [0.3, 0.9]];
    let q = [0.4, 0.35];
    let bary = barycentric([pts[0], pts[1], pts[2]], q);
    for gamma in [0.0, 0.8, 5.0] {
        let params = MaxEntParams {
            method: Method::Lme,
            gamma,
            ..MaxEntParams::default()
        };
        let sf = shape_functions(
            &pts,
            &[q],
            &[0, 3],
            &[0, 1, 2],
            &[1.0],
            &params,
            Derivs::Gradient,
        )
        .unwrap();
        let s = dense_row(&sf.values, 3);
        for a in 0..3 {
            assert!(
                (s[a] - bary[a]).abs() <= 1e-13,
                "gamma {gamma}: {s:?} vs {bary:?}"
            );
        }
    }
}

#[test]
fn lme_large_gamma_tends_to_delaunay_fem() {
    // Triangle T = (0,1,2) containing q; node 3 outside T's circumcircle, so T is a
    // Delaunay triangle of the four nodes and the γ → ∞ limit is linear FEM on T.
    // Asymptotics (module doc): ln s_3 = −γ r_3 + A_3 + O(s_3), with the power distance
    // r_3 = |x_3 − c|² − R² (scaled, h = 1) and A_3 the affine interpolant over T of
    // ln(bary) evaluated at x_3; the triangle weights differ from bary by O(s_3).
    let pts = vec![[0.0, 0.0], [1.0, 0.0], [0.2, 0.8], [1.3, 1.1]];
    let q = [0.35, 0.3];
    let t = [pts[0], pts[1], pts[2]];
    let bary = barycentric(t, q);
    // circumcentre of T
    let (ax, ay, bx, by, cx, cy) = (t[0][0], t[0][1], t[1][0], t[1][1], t[2][0], t[2][1]);
    let d = 2.0 * (ax * (by - cy) + bx * (cy - ay) + cx * (ay - by));
    let ux = ((ax * ax + ay * ay) * (by - cy)
        + (bx * bx + by * by) * (cy - ay)
        + (cx * cx + cy * cy) * (ay - by))
        / d;
    let uy = ((ax * ax + ay * ay) * (cx - bx)
        + (bx * bx + by * by) * (ax - cx)
        + (cx * cx + cy * cy) * (bx - ax))
        / d;
    let r2 = (ax - ux).powi(2) + (ay - uy).powi(2);
    let r3 = (pts[3][0] - ux).powi(2) + (pts[3][1] - uy).powi(2) - r2;
    assert!(r3 > 0.1);
    // A_3: barycentric coordinates of x_3 w.r.t. T weight ln(bary)
    let b3 = barycentric(t, pts[3]);
    let a3: f64 = (0..3).map(|k| b3[k] * bary[k].ln()).sum();
    let mut prev = f64::INFINITY;
    for gamma in [4.0, 8.0, 16.0] {
        let params = MaxEntParams {
            method: Method::Lme,
            gamma,
            ..MaxEntParams::default()
        };
        let sf = shape_functions(
            &pts,
            &[q],
            &[0, 4],
            &[0, 1, 2, 3],
            &[1.0],
            &params,
            Derivs::Values,
        )
        .unwrap();
        assert_eq!(sf.report.status[0], Status::Solved);
        let s = dense_row(&sf.values, 4);
        let err: f64 = (0..3).map(|k| (s[k] - bary[k]).abs()).fold(0.0, f64::max);
        // the triangle weights absorb s_3: |s_k − bary_k| ≤ |b3_k|·s_3 to first order
        let bound = 2.0 * b3.iter().map(|v| v.abs()).fold(0.0, f64::max) * s[3];
        assert!(err <= bound, "gamma {gamma}: err {err:e} > {bound:e}");
        let asym = (s[3].ln() + gamma * r3 - a3).abs();
        assert!(
            asym <= 50.0 * s[3],
            "gamma {gamma}: ln s3 + γ r3 − A3 = {asym:e} (s3 = {:e})",
            s[3]
        );
        assert!(err < prev);
        prev = err;
    }
    assert!(prev < 1e-6);
}

#[test]
fn too_few_neighbours_is_reported() {
    // SME 2D needs M + 1 = 6 neighbours
    let pts: Vec<[f64; 2]> = vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]];
    let sf = shape_functions(
        &pts,
        &[[0.0, 0.0]],
        &[0, 5],
        &[0, 1, 2, 3, 4],
        &[1.0],
        &MaxEntParams::default(),
        Derivs::Hessian,
    )
    .unwrap();
    assert_eq!(sf.report.status, vec![Status::TooFewNeighbours]);
    match sf.report.check(&MaxEntParams::default()) {
        Err(Error::Infeasible {
            nodes,
            status,
            message,
        }) => {
            assert_eq!((nodes, status), (vec![0], vec![1]));
            assert!(message.contains("too few neighbours"), "{message}");
        }
        other => panic!("expected Infeasible, got {other:?}"),
    }
    assert_eq!(sf.values.nnz(), 0);
    assert_eq!(sf.values.indptr, vec![0, 0]);
}

/// A 7×7 unit lattice, evaluated at its centre, neighbours within radius 3.
fn lattice_centre() -> (Vec<[f64; 2]>, Vec<usize>) {
    let pts: Vec<[f64; 2]> = (0..49)
        .map(|k| [f64::from(k % 7) - 3.0, f64::from(k / 7) - 3.0])
        .collect();
    let nbr: Vec<usize> = (0..49)
        .filter(|&k| pts[k][0].hypot(pts[k][1]) <= 3.0)
        .collect();
    (pts, nbr)
}

#[test]
fn gap_too_large_is_infeasible_within_bounded_work() {
    // the second moment of a distribution on points with |y| ≤ 3 cannot exceed 9:
    // ĝ = 10 I has no solution.
    let (pts, nbr) = lattice_centre();
    for g_star in [10.0, 100.0] {
        let params = MaxEntParams { g_star, ..FIXED };
        let sf = shape_functions(
            &pts,
            &[[0.0, 0.0]],
            &[0, nbr.len()],
            &nbr,
            &[1.0],
            &params,
            Derivs::Hessian,
        )
        .unwrap();
        assert_eq!(sf.report.status, vec![Status::Infeasible], "g* = {g_star}");
        assert!(sf.report.iterations[0] < 60);
        assert_eq!(sf.values.nnz(), 0);
        assert!(sf.gradient.unwrap().iter().all(|m| m.nnz() == 0));
    }
    // and the same gap is fine where it is achievable: ĝ = 1 on the same set
    let params = MaxEntParams {
        g_star: 1.0,
        ..MaxEntParams::default()
    };
    let sf = shape_functions(
        &pts,
        &[[0.0, 0.0]],
        &[0, nbr.len()],
        &nbr,
        &[1.0],
        &params,
        Derivs::Values,
    )
    .unwrap();
    assert_eq!(sf.report.status, vec![Status::Solved]);
}

#[test]
fn point_outside_the_neighbours_hull_is_infeasible() {
    // all neighbours on one side (x ≥ 1) of the evaluation point x = 0
    let pts: Vec<[f64; 2]> = (0..30)
        .map(|k| [1.0 + f64::from(k % 5) * 0.3, f64::from(k / 5) * 0.3 - 0.75])
        .collect();
    let nbr: Vec<usize> = (0..30).collect();
    for method in [Method::Sme, Method::Lme] {
        let params = MaxEntParams {
            method,
            ..MaxEntParams::default()
        };
        let sf = shape_functions(
            &pts,
            &[[0.0, 0.0]],
            &[0, 30],
            &nbr,
            &[1.0],
            &params,
            Derivs::Gradient,
        )
        .unwrap();
        assert_eq!(sf.report.status, vec![Status::Infeasible], "{method:?}");
        assert!(
            sf.report.iterations[0] < 60,
            "{method:?}: {} iterations",
            sf.report.iterations[0]
        );
    }
    // on the hull boundary (a corner node evaluated at itself): no interior minimiser either
    let (pts, _) = lattice_centre();
    let nbr: Vec<usize> = (0..49)
        .filter(|&k| (pts[k][0] + 3.0).hypot(pts[k][1] + 3.0) <= 3.0)
        .collect();
    let params = MaxEntParams {
        method: Method::Lme,
        ..MaxEntParams::default()
    };
    let sf = shape_functions(
        &pts,
        &[[-3.0, -3.0]],
        &[0, nbr.len()],
        &nbr,
        &[1.0],
        &params,
        Derivs::Values,
    )
    .unwrap();
    assert_eq!(sf.report.status, vec![Status::Infeasible]);
}

#[test]
fn adaptive_gap_rescues_nodes_near_the_boundary() {
    let pr = problem_2d(400, SEED + 8);
    let interior: Vec<usize> = (0..400).collect(); // the random particles, not the ring
    let fixed = FIXED;
    let sf = shape_functions(
        &pr.points,
        &pr.points,
        &pr.indptr,
        &pr.indices,
        &pr.h,
        &fixed,
        Derivs::Values,
    )
    .unwrap();
    let failed_fixed: Vec<usize> = interior
        .iter()
        .copied()
        .filter(|&b| sf.report.status[b] != Status::Solved)
        .collect();
    assert!(
        !failed_fixed.is_empty(),
        "expected some failures next to the ring with g* = 0.25"
    );
    for &b in &failed_fixed {
        assert_eq!(sf.values.row(b).0.len(), 0);
    }
    let adaptive = ACCEPT_ALL;
    let sa = shape_functions(
        &pr.points,
        &pr.points,
        &pr.indptr,
        &pr.indices,
        &pr.h,
        &adaptive,
        Derivs::Values,
    )
    .unwrap();
    for &b in &interior {
        assert_eq!(sa.report.status[b], Status::Solved, "node {b} not rescued");
    }
    let lme = MaxEntParams {
        method: Method::Lme,
        ..MaxEntParams::default()
    };
    for &b in &failed_fixed {
        let t = sa.report.gap_scale[b];
        assert!(t < 1.0);
        // the gap is the blend C⁰ + t (ĝ − C⁰) with C⁰ the LME second moment …
        let nbr = &pr.indices[pr.indptr[b]..pr.indptr[b + 1]];
        let hb = pr.h[b];
        let s0 = eval_at(&pr, pr.points[b], nbr, hb, &lme);
        let y = |a: usize, k: usize| (pr.points[a][k] - pr.points[b][k]) / hb;
        for k in 0..2 {
            for l in 0..2 {
                let c0 = row_sum(&s0.values, 0, |a| y(a, k) * y(a, l));
                let g = c0 + t * (0.25 * f64::from(u8::from(k == l)) - c0);
                assert!((sa.report.gap[b * 4 + k * 2 + l] - g).abs() <= 1e-12);
                // … and the second moment of s equals it
                let m = row_sum(&sa.values, b, |a| y(a, k) * y(a, l));
                assert!((m - g).abs() <= 1e-12, "node {b}: moment {m} vs gap {g}");
            }
        }
    }
    // nodes solved with the full gap keep it and give identical rows
    for &b in &interior {
        if sf.report.status[b] == Status::Solved {
            assert_eq!(sa.report.gap_scale[b], 1.0);
            assert_eq!(sa.values.row(b), sf.values.row(b));
        }
    }
    assert_eq!(sa.report.num_adapted(), failed_fixed.len());
}

#[test]
fn laplacian_equals_trace_of_hessian() {
    let pr = problem_2d(150, SEED + 9);
    let params = MaxEntParams {
        gap_mode: GapMode::Adaptive,
        ..MaxEntParams::default()
    };
    let sf = shape_functions(
        &pr.points,
        &pr.points,
        &pr.indptr,
        &pr.indices,
        &pr.h,
        &params,
        Derivs::Hessian,
    )
    .unwrap();
    let lap = laplacian(
        &pr.points,
        &pr.points,
        &pr.indptr,
        &pr.indices,
        &pr.h,
        &params,
    )
    .unwrap();
    let (a, b) = (&lap.report, &sf.report);
    assert_eq!(a.status, b.status);
    assert_eq!(a.gap_scale, b.gap_scale);
    assert_eq!(a.gap, b.gap);
    assert_eq!(a.iterations, b.iterations);
    for (x, y) in a.kappa.iter().zip(&b.kappa) {
        assert!(x == y || (x.is_nan() && y.is_nan()), "kappa {x} vs {y}");
    }
    let hs = sf.hessian.unwrap();
    let tr = hs[0].add(1.0, &hs[3], 1.0);
    assert_eq!(tr.indptr, lap.matrix.indptr);
    assert_eq!(tr.indices, lap.matrix.indices);
    for (a, b) in tr.data.iter().zip(&lap.matrix.data) {
        assert!((a - b).abs() <= 1e-12 * a.abs().max(1.0));
    }
}

#[test]
fn h_1d_rule_is_the_farther_immediate_neighbour() {
    let x = [0.5, 0.0, 0.125, 1.0, 0.25];
    // sorted: 0, 1/8, 1/4, 1/2, 1 (exact binary fractions)
    assert_eq!(h_1d_rule(&x).unwrap(), vec![0.5, 0.125, 0.125, 0.5, 0.25]);
    assert!(matches!(h_1d_rule(&[1.0]), Err(Error::TooFewPoints { .. })));
    assert!(matches!(
        h_1d_rule(&[1.0, f64::NAN]),
        Err(Error::NonFinite { index: 1 })
    ));
}

#[test]
fn malformed_input_is_an_error_not_a_panic() {
    let pts = vec![[0.0, 0.0], [1.0, 0.0]];
    let p = MaxEntParams::default();
    let ok_h = [1.0];
    assert!(matches!(
        shape_functions(&pts, &[[0.0, 0.0]], &[0], &[], &ok_h, &p, Derivs::Values),
        Err(Error::InvalidInput(_))
    ));
    assert!(matches!(
        shape_functions(
            &pts,
            &[[0.0, 0.0]],
            &[0, 1],
            &[5],
            &ok_h,
            &p,
            Derivs::Values
        ),
        Err(Error::InvalidInput(_))
    ));
    assert!(matches!(
        shape_functions(
            &pts,
            &[[0.0, 0.0]],
            &[0, 2],
            &[1, 1],
            &ok_h,
            &p,
            Derivs::Values
        ),
        Err(Error::InvalidInput(_))
    ));
    assert!(matches!(
        shape_functions(
            &pts,
            &[[0.0, 0.0]],
            &[0, 1],
            &[1],
            &[0.0],
            &p,
            Derivs::Values
        ),
        Err(Error::InvalidInput(_))
    ));
    assert!(matches!(
        shape_functions(
            &pts,
            &[[f64::NAN, 0.0]],
            &[0, 1],
            &[1],
            &ok_h,
            &p,
            Derivs::Values
        ),
        Err(Error::NonFinite { index: 0 })
    ));
    let bad = MaxEntParams {
        g_star: -0.1,
        ..MaxEntParams::default()
    };
    assert!(matches!(
        shape_functions(
            &pts,
            &[[0.0, 0.0]],
            &[0, 1],
            &[1],
            &ok_h,
            &bad,
            Derivs::Values
        ),
        Err(Error::InvalidInput(_))
    ));
    let bad = MaxEntParams {
        g_tensor: Some([[0.2, 0.1, 0.0], [0.0, 0.2, 0.0], [0.0; 3]]),
        ..MaxEntParams::default()
    };
    assert!(matches!(
        shape_functions(
            &pts,
            &[[0.0, 0.0]],
            &[0, 1],
            &[1],
            &ok_h,
            &bad,
            Derivs::Values
        ),
        Err(Error::InvalidInput(_))
    ));
}

#[test]
fn sme_laplacian_of_quadratics_in_absolute_coordinates() {
    // L x² = 2, L xy = 0, L y² = 2 at every interior particle, applied as a user would
    let pr = problem_2d(400, SEED + 10);
    let params = ACCEPT_ALL;
    let lap = laplacian(
        &pr.points,
        &pr.points,
        &pr.indptr,
        &pr.indices,
        &pr.h,
        &params,
    )
    .unwrap();
    let x = &pr.points;
    let f: [&dyn Fn(usize) -> f64; 3] = [&|a| x[a][0] * x[a][0], &|a| x[a][0] * x[a][1], &|a| {
        x[a][1] * x[a][1]
    }];
    let exact = [2.0, 0.0, 2.0];
    let lf: Vec<Vec<f64>> = f
        .iter()
        .map(|g| lap.matrix.matvec(&(0..x.len()).map(g).collect::<Vec<_>>()))
        .collect();
    for b in deep(x, 0.1) {
        assert_eq!(lap.report.status[b], Status::Solved);
        for k in 0..3 {
            assert!(
                (lf[k][b] - exact[k]).abs() <= 2e-9,
                "node {b}, k {k}: {}",
                lf[k][b]
            );
        }
    }
}

#[test]
fn shrinking_an_isotropic_gap_cannot_rescue_a_node_next_to_a_straight_boundary() {
    // The cone argument of the module doc: a node at distance δ ≪ h from the ring x = 1
    // stays infeasible for ĝ = εI however small ε is; the adaptive blend rescues it.
    let mut points = cloud_2d(400, SEED + 8);
    let b = points.len();
    // 0.01 h from the ring x = 1 (h ≈ 0.05), midway between the ring particles at
    // y = 0.50 and 0.55: every particle with ŷ_x > 0 has |ŷ_y| ≳ 0.5
    points.push([1.0 - 0.01 * 0.05, 0.525]);
    let h = kth_other(&points, 6);
    let pr = problem(points, h, 3.0);
    assert!(0.0005 / pr.h[b] < 0.02);
    let nbr = &pr.indices[pr.indptr[b]..pr.indptr[b + 1]];
    for g_star in [0.25, 0.25 / 64.0, 0.25 / 4096.0] {
        let p = MaxEntParams { g_star, ..FIXED };
        let sf = eval_at(&pr, pr.points[b], nbr, pr.h[b], &p);
        assert_eq!(sf.report.status[0], Status::Infeasible, "g* = {g_star}");
    }
    let sf = eval_at(&pr, pr.points[b], nbr, pr.h[b], &ACCEPT_ALL);
    assert_eq!(sf.report.status[0], Status::Solved);
    // the rescued gap is strongly anisotropic: small normal to the boundary
    let g = &sf.report.gap;
    assert!(g[0] < 0.1 * g[3], "gap {g:?}");
}

#[test]
fn fixed_test_parameters_are_the_defaults_with_a_fixed_gap() {
    assert_eq!(
        FIXED,
        MaxEntParams {
            gap_mode: GapMode::Fixed,
            ..MaxEntParams::default()
        }
    );
}

// ---------------------------------------------------------------- from a particle set

fn dense(m: &Csr) -> Vec<Vec<f64>> {
    (0..m.nrows).map(|r| dense_row_at(m, r)).collect()
}

fn dense_row_at(m: &Csr, r: usize) -> Vec<f64> {
    let mut v = vec![0.0; m.ncols];
    let (c, x) = m.row(r);
    for (&a, &s) in c.iter().zip(x) {
        v[a] = s;
    }
    v
}

#[test]
fn from_particles_with_the_fixed_gap_equals_brute_force_neighbour_lists() {
    // h and the neighbour lists from one kd-tree equal brute force exactly; the rows
    // equal the solve on brute-force lists to the Newton tolerance (each solve starts
    // from the previous node's multipliers, and the two routes visit the nodes in
    // different orders, so the last bits of a converged row may differ)
    let pr = problem_2d(300, SEED + 11);
    let set = ParticleSet::new(pr.points.clone(), None).unwrap();
    let sf = from_particles(&set, None, &FIXED, Derivs::Hessian).unwrap();
    let rf = shape_functions(
        &pr.points,
        &pr.points,
        &pr.indptr,
        &pr.indices,
        &pr.h,
        &FIXED,
        Derivs::Hessian,
    )
    .unwrap();
    assert_eq!(sf.h, pr.h);
    rows_close(&sf.values, &rf.values, "values");
    let pairs = |x: &[Csr], y: &[Csr], what: &str| {
        assert_eq!(x.len(), y.len());
        for (k, (a, b)) in x.iter().zip(y).enumerate() {
            rows_close(a, b, &format!("{what} {k}"));
        }
    };
    pairs(&sf.gradient.unwrap(), &rf.gradient.unwrap(), "gradient");
    pairs(&sf.hessian.unwrap(), &rf.hessian.unwrap(), "hessian");
    assert_eq!(sf.report.status, rf.report.status);
    assert_eq!(sf.report.nodes, (0..pr.points.len()).collect::<Vec<_>>());
    assert!(sf.report.cutoff.iter().all(|&c| c == 3.0));
    // a subset in any order, with a repetition: rows follow `at`
    let at = [17usize, 3, 250, 17, 0];
    let sub = laplacian_from_particles(&set, Some(&at), &FIXED).unwrap();
    let all = laplacian_from_particles(&set, None, &FIXED).unwrap();
    assert_eq!(sub.report.nodes, at.to_vec());
    for (r, &b) in at.iter().enumerate() {
        row_close(
            sub.matrix.row(r),
            all.matrix.row(b),
            &format!("at[{r}] = {b}"),
        );
        assert_eq!(sub.h[r], all.h[b]);
        assert_eq!(sub.report.status[r], all.report.status[b]);
    }
    // 1D: the h rule
    let pr1 = problem_1d(60, SEED + 12);
    let set1 = ParticleSet::new(pr1.points.clone(), None).unwrap();
    let l1 = laplacian_from_particles(&set1, None, &FIXED).unwrap();
    let r1 = laplacian(
        &pr1.points,
        &pr1.points,
        &pr1.indptr,
        &pr1.indices,
        &pr1.h,
        &FIXED,
    )
    .unwrap();
    assert_eq!(l1.h, pr1.h);
    rows_close(&l1.matrix, &r1.matrix, "1D Laplacian");
}

/// Rows equal in pattern and to 1e-11 of the row's largest entry (two routes to one
/// max-ent row: the same neighbourhood and Newton tolerance, the solves warm-started
/// from different previous nodes).
fn row_close(x: (&[usize], &[f64]), y: (&[usize], &[f64]), what: &str) {
    assert_eq!(x.0, y.0, "{what}: pattern");
    let scale = x.1.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for (u, v) in x.1.iter().zip(y.1) {
        assert!((u - v).abs() <= 1e-11 * scale, "{what}: {u} vs {v}");
    }
}

/// [`row_close`] for every row of two matrices of one shape.
fn rows_close(a: &Csr, b: &Csr, what: &str) {
    assert_eq!((a.nrows, a.ncols), (b.nrows, b.ncols), "{what}: shape");
    for r in 0..a.nrows {
        row_close(a.row(r), b.row(r), &format!("{what} row {r}"));
    }
}

#[test]
fn kappa_bounds_the_error_of_every_laplacian_row() {
    // κ_b = Σ |h² L_ba| |ŷ_a|³ and |Σ L_ba f_a − ∇²f(x_b)| ≤ M₃ h κ_b / 6 for f = sin(ω x),
    // whose third directional derivatives are bounded by M₃ = ω³
    let pr = problem_2d(400, SEED + 13);
    let set = ParticleSet::new(pr.points.clone(), None).unwrap();
    let lap = laplacian_from_particles(&set, None, &MaxEntParams::default()).unwrap();
    let x = &pr.points;
    let omega = 7.0;
    let f: Vec<f64> = x.iter().map(|p| (omega * p[0]).sin()).collect();
    let lf = lap.matrix.matvec(&f);
    let mut checked = 0;
    for b in 0..x.len() {
        if !lap.report.status[b].is_solved() {
            continue;
        }
        let hb = lap.h[b];
        let (cols, vals) = lap.matrix.row(b);
        let kappa: f64 = cols
            .iter()
            .zip(vals)
            .map(|(&a, &l)| {
                let r = ((x[a][0] - x[b][0]).powi(2) + (x[a][1] - x[b][1]).powi(2)).sqrt() / hb;
                (l * hb * hb).abs() * r.powi(3)
            })
            .sum();
        let k = lap.report.kappa[b];
        assert!((kappa - k).abs() <= 1e-12 * k, "node {b}: {kappa} vs {k}");
        // above the bound only the rows flagged ill-conditioned (their smallest κ)
        let above = k > MaxEntParams::default().kappa_max;
        assert_eq!(
            above,
            lap.report.status[b] == Status::IllConditioned,
            "node {b}"
        );
        let exact = -omega * omega * f[b];
        let bound = omega.powi(3) * hb * k / 6.0;
        assert!(
            (lf[b] - exact).abs() <= bound * (1.0 + 1e-9) + 1e-9,
            "node {b}: error {} > bound {bound}",
            (lf[b] - exact).abs()
        );
        checked += 1;
    }
    assert!(checked > 350, "{checked} nodes checked");
}

#[test]
fn ill_conditioned_nodes_are_re_solved_or_keep_their_best_row() {
    let pr = problem_2d(600, SEED + 14);
    let set = ParticleSet::new(pr.points.clone(), None).unwrap();
    let fixed = laplacian_from_particles(&set, None, &FIXED).unwrap();
    let def = MaxEntParams::default();
    let ad = laplacian_from_particles(&set, None, &def).unwrap();
    let (mut resolved, mut left_out, mut kept) = (0, 0, 0);
    for b in 0..pr.points.len() {
        let (sf, sa) = (fixed.report.status[b], ad.report.status[b]);
        let kf = fixed.report.kappa[b];
        match sa {
            Status::Solved | Status::Resolved => {
                assert!(ad.report.kappa[b] <= def.kappa_max, "node {b}");
            }
            Status::IllConditioned => {
                // the smallest kappa of the retries: no larger than the first solve's
                assert!(ad.report.kappa[b] > def.kappa_max);
                assert!(!ad.matrix.row(b).0.is_empty());
                if sf == Status::Solved {
                    assert!(ad.report.kappa[b] <= kf, "node {b}");
                }
                left_out += 1;
            }
            _ => assert!(!sf.is_solved(), "node {b}: {sf:?} then {sa:?}"),
        }
        if sf == Status::Solved && kf <= def.kappa_max {
            // well-conditioned at the first attempt: the same row
            assert_eq!(sa, Status::Solved);
            assert_eq!(ad.matrix.row(b), fixed.matrix.row(b));
            kept += 1;
        }
        if sa == Status::Resolved {
            assert!(sf == Status::Solved && kf > def.kappa_max, "node {b}");
            resolved += 1;
        }
    }
    assert!(
        resolved > 0 && kept > 500,
        "{resolved} re-solved, {kept} kept"
    );
    let _ = left_out;
}

/// Whether `b` is a vertex of, or lies on an edge of, the convex hull of `pts` (brute
/// force: all others in a closed half-plane through it).
fn on_hull_brute(pts: &[[f64; 2]], b: usize) -> bool {
    use crate::geometry::delaunay::predicates::orient2d;
    (0..pts.len()).filter(|&a| a != b).any(|a| {
        let all_left = (0..pts.len()).all(|c| orient2d(pts[b], pts[a], pts[c]) >= 0.0);
        let all_right = (0..pts.len()).all(|c| orient2d(pts[b], pts[a], pts[c]) <= 0.0);
        all_left || all_right
    })
}

#[test]
fn nodes_without_a_solution_are_exactly_the_hull_of_a_plain_cloud() {
    // no ring: every failure of the adaptive strategy (accepting any solution) is a
    // point on the convex hull of the cloud, explained as such, and conversely
    let mut rng = SmallRng::seed_from_u64(SEED + 15);
    let pts: Vec<[f64; 2]> = (0..300).map(|_| [rng.random(), rng.random()]).collect();
    let set = ParticleSet::new(pts.clone(), None).unwrap();
    for method in [Method::Sme, Method::Lme] {
        let p = MaxEntParams {
            method,
            ..ACCEPT_ALL
        };
        let lap = laplacian_from_particles(&set, None, &p).unwrap();
        for b in 0..pts.len() {
            let hull = on_hull_brute(&pts, b);
            let failed = !lap.report.status[b].is_solved();
            assert_eq!(failed, hull, "{method:?} node {b}");
            assert_eq!(lap.report.surround[b] == Surround::OnHull, hull);
        }
        let e = lap.report.check(&p).unwrap_err().to_string();
        assert!(e.contains("on the convex hull of the cloud"), "{e}");
    }
    // the defaults fail exactly on the hull too (ill-conditioned nodes keep a row), and
    // say so
    let lap = laplacian_from_particles(&set, None, &MaxEntParams::default()).unwrap();
    let e = lap.report.check(&MaxEntParams::default()).unwrap_err();
    let Error::Infeasible {
        nodes,
        status,
        message,
    } = &e
    else {
        panic!("{e:?}")
    };
    let hull: Vec<usize> = (0..pts.len()).filter(|&b| on_hull_brute(&pts, b)).collect();
    assert_eq!(nodes, &lap.report.failed());
    assert_eq!(nodes, &hull);
    assert!(status.iter().all(|&s| s == Status::Infeasible.code()));
    assert!(
        message.contains("on the convex hull of the cloud"),
        "{message}"
    );
    assert!(!message.contains("kappa_max"), "{message}");
}

#[test]
fn widened_neighbourhoods_rescue_a_node_on_the_edge_of_a_cluster() {
    // the corner of a dense cluster inside a coarse lattice is a vertex of the hull of
    // its cutoff·h neighbours (only cluster points) but not of the cloud
    let mut pts: Vec<[f64; 2]> = (0..441)
        .map(|k| [f64::from(k % 21), f64::from(k / 21)])
        .collect();
    let corner = pts.len();
    for i in 0..5 {
        for j in 0..5 {
            pts.push([10.4 + 0.05 * f64::from(i), 10.4 + 0.05 * f64::from(j)]);
        }
    }
    let set = ParticleSet::new(pts.clone(), None).unwrap();
    for method in [Method::Sme, Method::Lme] {
        let fixed = MaxEntParams { method, ..FIXED };
        let f = from_particles(&set, Some(&[corner]), &fixed, Derivs::Gradient).unwrap();
        assert_eq!(f.report.status[0], Status::Infeasible);
        assert_eq!(f.report.surround[0], Surround::NotInside);
        let msg = f.report.check(&fixed).unwrap_err().to_string();
        assert!(msg.contains("pass a larger cutoff"), "{msg}");
        let p = MaxEntParams {
            method,
            ..MaxEntParams::default()
        };
        let a = from_particles(&set, Some(&[corner]), &p, Derivs::Gradient).unwrap();
        assert!(a.report.status[0].is_solved(), "{method:?}");
        assert!(a.report.cutoff[0] > 3.0);
        let s1: f64 = row_sum(&a.values, 0, |c| pts[c][0]);
        assert!((s1 - pts[corner][0]).abs() <= 1e-11);
        let g: f64 = row_sum(&a.gradient.as_ref().unwrap()[0], 0, |c| pts[c][0]);
        assert!((g - 1.0).abs() <= 1e-9);
    }
}

#[test]
fn particle_set_errors() {
    let pts: Vec<[f64; 2]> = (0..10).map(|k| [f64::from(k), f64::from(k * k)]).collect();
    let set = ParticleSet::new(pts.clone(), None).unwrap();
    let p = MaxEntParams::default();
    let e = from_particles(&set, Some(&[3, 10]), &p, Derivs::Values).unwrap_err();
    assert!(e.to_string().contains("at[1] = 10 is out of range"), "{e}");
    let few = ParticleSet::new(pts[..5].to_vec(), None).unwrap();
    let e = from_particles(&few, None, &p, Derivs::Values).unwrap_err();
    assert!(matches!(e, Error::TooFewPoints { need: 7, .. }), "{e}");
    let mut dup = pts.clone();
    dup.extend(std::iter::repeat_n(pts[4], 7));
    let dup = ParticleSet::new(dup, None).unwrap();
    let e = from_particles(&dup, None, &p, Derivs::Values).unwrap_err();
    assert!(e.to_string().contains("particle 4 has h = 0"), "{e}");
    let dom = crate::particles::Domain::periodic([0.0, 0.0], [10.0, 100.0]).unwrap();
    let per = ParticleSet::new(pts.clone(), Some(dom)).unwrap();
    let e = from_particles(&per, None, &p, Derivs::Values).unwrap_err();
    assert!(e.to_string().contains("periodic"), "{e}");
    for bad in [
        MaxEntParams {
            cutoff: 0.0,
            ..p.clone()
        },
        MaxEntParams {
            kappa_max: f64::NAN,
            ..p.clone()
        },
        MaxEntParams {
            g_star: 0.0,
            ..p.clone()
        },
    ] {
        assert!(matches!(
            from_particles(&set, None, &bad, Derivs::Values),
            Err(Error::InvalidInput(_))
        ));
    }
}

#[test]
fn status_table_is_complete() {
    for (k, s) in Status::ALL.iter().enumerate() {
        assert_eq!(s.code() as usize, k);
        assert!(!s.name().is_empty() && !s.reason().is_empty());
    }
    let solved: Vec<_> = Status::ALL.iter().filter(|s| s.is_solved()).collect();
    assert_eq!(
        solved,
        [&Status::Solved, &Status::Resolved, &Status::IllConditioned]
    );
}

#[test]
fn galerkin_stiffness_is_exactly_symmetric_and_equals_the_dense_product() {
    let pr = problem_2d(250, SEED + 16);
    let n = pr.points.len();
    let set = ParticleSet::new(pr.points.clone(), None).unwrap();
    let p = MaxEntParams::default();
    let w: Vec<f64> = (0..n).map(|q| 1.0 + 0.001 * q as f64).collect();
    let at: Vec<usize> = (0..250).collect();
    let gl = galerkin_laplacian(&set, Some(&at), Some(&w), &p).unwrap();
    let k = dense(&gl.stiffness);
    for a in 0..n {
        for b in 0..n {
            assert_eq!(k[a][b], k[b][a], "({a}, {b})");
        }
    }
    // the dense product −Σ_q w_q ∇s_a(x_q)·∇s_b(x_q) over solved q, and m = Vᵀ w
    let sf = from_particles(&set, None, &p, Derivs::Gradient).unwrap();
    let g = sf.gradient.as_ref().unwrap();
    let (gx, gy, v) = (dense(&g[0]), dense(&g[1]), dense(&sf.values));
    let scale = k.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
    for a in 0..n {
        let mut m = 0.0;
        for q in 0..n {
            if sf.report.status[q].is_solved() {
                m += w[q] * v[q][a];
            }
        }
        assert!(
            (m - gl.mass[a]).abs() <= 1e-13 * m.abs().max(1.0),
            "mass {a}"
        );
        for b in 0..n {
            let mut s = 0.0;
            for q in 0..n {
                if sf.report.status[q].is_solved() {
                    s -= w[q] * (gx[q][a] * gx[q][b] + gy[q][a] * gy[q][b]);
                }
            }
            assert!((s - k[a][b]).abs() <= 1e-13 * scale, "K[{a}, {b}]");
        }
    }
    // K annihilates constants; L = diag(1/m) K at the rows
    for a in 0..n {
        let s: f64 = k[a].iter().sum();
        assert!(s.abs() <= 1e-11 * scale, "row {a}: {s}");
    }
    for (r, &a) in gl.rows.iter().enumerate() {
        let (c1, v1) = gl.matrix.row(r);
        let (c2, v2) = gl.stiffness.row(a);
        assert_eq!(c1, c2);
        for (x, y) in v1.iter().zip(v2) {
            assert!((x - y / gl.mass[a]).abs() <= 1e-15 * x.abs().max(1e-300));
        }
    }
    assert!(gl.failed.is_empty());
    assert!(galerkin_laplacian(&set, None, Some(&w[..3]), &p).is_err());
}

#[test]
fn laplacian_from_offsets_is_the_laplacian_of_the_same_neighbourhoods() {
    // the same rows as `laplacian` on the lists, from the offsets x_a − x_b (adaptive
    // gap and re-solves included); a node on the ring has an empty row, NotInside
    let pr = problem_2d(300, SEED + 11);
    let params = MaxEntParams::default();
    let lists = laplacian(
        &pr.points,
        &pr.points,
        &pr.indptr,
        &pr.indices,
        &pr.h,
        &params,
    )
    .unwrap();
    let offsets: Vec<[f64; 2]> = (0..pr.points.len())
        .flat_map(|b| {
            let xb = pr.points[b];
            let pts = &pr.points;
            pr.indices[pr.indptr[b]..pr.indptr[b + 1]]
                .iter()
                .map(move |&a| [pts[a][0] - xb[0], pts[a][1] - xb[1]])
        })
        .collect();
    let off = laplacian_from_offsets(&offsets, &pr.indptr, &pr.h, &params).unwrap();
    let mut ring = 0;
    for b in 0..pr.points.len() {
        let (ca, va) = lists.matrix.row(b);
        let (cb, vb) = off.matrix.row(b);
        assert_eq!(ca.len(), cb.len(), "row {b}");
        assert_eq!(lists.report.status[b], off.report.status[b], "row {b}");
        let scale = va.iter().map(|v| v.abs()).sum::<f64>();
        for (k, (&a, &w)) in cb.iter().zip(vb).enumerate() {
            // brute_neighbours lists each row in increasing particle order
            assert_eq!(pr.indices[a], ca[k], "row {b}");
            assert!(
                (w - va[k]).abs() <= 1e-9 * scale,
                "row {b}: {w} vs {}",
                va[k]
            );
        }
        if cb.is_empty() {
            assert_eq!(off.report.surround[b], Surround::NotInside, "row {b}");
            ring += 1;
        }
    }
    assert!(ring > 0);
    // malformed input
    for (ptr, h) in [
        (vec![0, 3], vec![1.0]),
        (vec![1, offsets.len()], vec![1.0]),
        (vec![0, offsets.len()], vec![0.0]),
    ] {
        assert!(matches!(
            laplacian_from_offsets(&offsets, &ptr, &h, &params),
            Err(Error::InvalidInput(_))
        ));
    }
}
