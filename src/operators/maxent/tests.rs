//! Unit tests: consistency identities to round-off, finite differences of the solver's
//! own `s_a(x)`, the LME → FEM limit, failure statuses, the 1D h rule.

use super::*;
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

const SEED: u64 = 0x5eed_4d45;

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
    for &b in &inner {
        assert_eq!(
            sf.report.status[b],
            Status::Solved,
            "interior node {b} at {:?}",
            x[b]
        );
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
    assert!(worst[0] <= 1e-12, "moment residual {:e}", worst[0]);
    assert!(worst[1] <= 1e-9, "gradient identities {:e}", worst[1]);
    assert!(worst[2] <= 1e-9, "hessian identities {:e}", worst[2]);
    assert!(
        worst[3] <= 1e-9,
        "second-order derivative reproduction {:e}",
        worst[3]
    );
}

#[test]
fn sme_2d_consistency_at_interior_particles() {
    check_identities(&problem_2d(400, SEED), &MaxEntParams::default(), 0.15, true);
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
    let params = MaxEntParams::default();
    check_fd(&pr, &params, &nodes, [0.0, 0.0]);
    // between particles too
    check_fd(&pr, &params, &nodes, [0.21, -0.13]);
}

#[test]
fn sme_1d_derivatives_match_finite_differences() {
    let pr = problem_1d(50, SEED + 4);
    let nodes: Vec<usize> = deep(&pr.points, 0.2).into_iter().take(6).collect();
    check_fd(&pr, &MaxEntParams::default(), &nodes, [0.0]);
    check_fd(&pr, &MaxEntParams::default(), &nodes, [0.17]);
}

#[test]
fn lme_derivatives_match_finite_differences() {
    let params = MaxEntParams {
        method: Method::Lme,
        gamma: 1.7,
        ..MaxEntParams::default()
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
    check_fd(&pr, &MaxEntParams::default(), &[62], [0.1, -0.05, 0.07]);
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
    match sf.report.check() {
        Err(Error::Infeasible {
            nodes,
            count,
            reason,
        }) => {
            assert_eq!((nodes, count), (vec![0], 1));
            assert!(reason.contains("too few neighbours"));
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
        let params = MaxEntParams {
            g_star,
            ..MaxEntParams::default()
        };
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
    let fixed = MaxEntParams::default();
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
    let adaptive = MaxEntParams {
        gap_mode: GapMode::Adaptive,
        ..MaxEntParams::default()
    };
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
    assert_eq!(lap.report, sf.report);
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
    let params = MaxEntParams {
        gap_mode: GapMode::Adaptive,
        ..MaxEntParams::default()
    };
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
        let p = MaxEntParams {
            g_star,
            ..MaxEntParams::default()
        };
        let sf = eval_at(&pr, pr.points[b], nbr, pr.h[b], &p);
        assert_eq!(sf.report.status[0], Status::Infeasible, "g* = {g_star}");
    }
    let p = MaxEntParams {
        gap_mode: GapMode::Adaptive,
        ..MaxEntParams::default()
    };
    let sf = eval_at(&pr, pr.points[b], nbr, pr.h[b], &p);
    assert_eq!(sf.report.status[0], Status::Solved);
    // the rescued gap is strongly anisotropic: small normal to the boundary
    let g = &sf.report.gap;
    assert!(g[0] < 0.1 * g[3], "gap {g:?}");
}
