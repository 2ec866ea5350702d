//! The per-step geometry against fresh computations: after every step of a motion the
//! repaired state equals a geometry built from scratch; the periodic closure equals the
//! periodic dual; the FEM weights equal `operators::fem`; momentum is conserved step
//! after step; bad input is rejected.

use super::*;
use crate::geometry::delaunay::Triangulation;
use crate::geometry::voronoi::Dual;
use crate::operators::fem::Mesh;
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

fn random_points(n: usize, seed: u64, r: Rect) -> Vec<[f64; 2]> {
    let mut rng = SmallRng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            [
                r.x0 + r.width() * rng.random::<f64>(),
                r.y0 + r.height() * rng.random::<f64>(),
            ]
        })
        .collect()
}

/// Entry-by-entry equality of two geometries' cells, derivatives (as matrices) and FEM
/// data, to `tol` relative to the largest value of each.
fn assert_same(a: &VoronoiGeometry, b: &VoronoiGeometry, tol: f64, what: &str) {
    let rel = |x: &[f64], y: &[f64], name: &str| {
        let s = x
            .iter()
            .chain(y)
            .fold(0.0f64, |m, v| m.max(v.abs()))
            .max(1e-300);
        for (i, (p, q)) in x.iter().zip(y).enumerate() {
            assert!((p - q).abs() <= tol * s, "{what}: {name}[{i}] {p} vs {q}");
        }
    };
    rel(a.areas(), b.areas(), "areas");
    rel(a.lumped_mass(), b.lumped_mass(), "mass");
    let [ax, ay] = a.volume_gradient().unwrap();
    let [bx, by] = b.volume_gradient().unwrap();
    rel(&ax.to_dense(), &bx.to_dense(), "dV/dr x");
    rel(&ay.to_dense(), &by.to_dense(), "dV/dr y");
    let n = a.len();
    let dense = |g: &VoronoiGeometry, which: usize| {
        let mut m = vec![0.0; n * n];
        let (d, f) = (g.derivatives(), g.fem_weights());
        for r in 0..n {
            for k in d.ptr[r]..d.ptr[r + 1] {
                let c = d.nbr[k] as usize;
                m[r * n + c] += match which {
                    0 => d.dvb_dra[k][0],
                    1 => d.dvb_dra[k][1],
                    _ => f.weights[k],
                };
            }
        }
        m
    };
    for w in 0..3 {
        rel(
            &dense(a, w),
            &dense(b, w),
            ["dVb/dra x", "dVb/dra y", "fem"][w],
        );
    }
    assert_eq!(a.free_surface(), b.free_surface(), "{what}: surface flags");
}

fn fresh(h: &[f64], eta: f64, boundary: Boundary, x: &[[f64; 2]]) -> VoronoiGeometry {
    let mut g = VoronoiGeometry::new(h.to_vec(), eta, boundary).unwrap();
    g.update(x).unwrap();
    g
}

#[test]
fn repaired_steps_equal_fresh_geometry() {
    // a blob drifting and deforming: free surface, then inside a tank
    let n = 250;
    let sq = Rect::new(0.2, 0.2, 0.8, 0.8);
    let h = vec![(sq.area() / 250.0).sqrt(); n];
    for (boundary, eta) in [
        (Boundary::Free, 1.0),
        (Boundary::Walls(Rect::new(0.0, 0.0, 1.0, 1.0)), 1.3),
        (
            Boundary::Walls(Rect::new(0.0, 0.0, 1.0, 1.0)),
            f64::INFINITY,
        ),
    ] {
        let mut x = random_points(n, 1, sq);
        let mut g = VoronoiGeometry::new(h.clone(), eta, boundary).unwrap();
        let mut flips = 0;
        for step in 0..40 {
            let r = g.update(&x).unwrap();
            flips += r.triangulation.flips;
            if step % 8 == 0 {
                assert_same(&g, &fresh(&h, eta, boundary, &x), 1e-12, "step");
            }
            // a smooth non-rigid flow, up to 5 % of the spacing per step
            for p in &mut x {
                let (u, v) = ((6.0 * p[1]).sin(), (6.0 * p[0]).sin());
                p[0] += 0.05 * h[0] * u;
                p[1] += 0.05 * h[0] * v;
            }
        }
        assert!(flips > 0, "{boundary:?}: the motion should need flips");
    }
}

#[test]
fn pressure_forces_conserve_momentum_step_after_step() {
    let n = 200;
    let mut x = random_points(n, 2, Rect::new(0.0, 0.0, 1.0, 1.0));
    let h = vec![0.07; n];
    let mut g = VoronoiGeometry::new(h, 1.0, Boundary::Free).unwrap();
    let mut rng = SmallRng::seed_from_u64(3);
    let mut f = vec![[0.0; 2]; n];
    for _ in 0..20 {
        g.update(&x).unwrap();
        let p: Vec<f64> = (0..n).map(|_| rng.random::<f64>()).collect();
        g.pressure_force(&p, &mut f).unwrap();
        let (sx, sy, sa) = f.iter().fold((0.0, 0.0, 0.0), |(a, b, c), v| {
            (a + v[0], b + v[1], c + v[0].abs() + v[1].abs())
        });
        assert!(
            sx.abs() < 1e-14 * sa && sy.abs() < 1e-14 * sa,
            "{sx:e} {sy:e}"
        );
        for p in &mut x {
            p[0] += 0.002 * (rng.random::<f64>() - 0.5);
            p[1] += 0.002 * (rng.random::<f64>() - 0.5);
        }
    }
    // a rigid translation changes no closed cell (no walls)
    let v = vec![[0.3, -0.7]; n];
    let mut rate = vec![0.0; n];
    g.volume_rate(&v, &mut rate).unwrap();
    let vs: f64 = g.areas().iter().sum();
    assert!(rate.iter().all(|r| r.abs() < 1e-14 * vs), "translation");
}

#[test]
fn periodic_closure_equals_the_periodic_dual_while_particles_wrap() {
    let n = 300;
    let period = Rect::new(0.0, 0.0, 1.0, 0.8);
    let mut x = random_points(n, 4, period);
    let h = vec![0.05; n];
    let mut g = VoronoiGeometry::new(h, f64::INFINITY, Boundary::Periodic(period)).unwrap();
    let mut rebuilds = 0;
    let mut rng = SmallRng::seed_from_u64(5);
    let vel: Vec<[f64; 2]> = (0..n)
        .map(|_| [rng.random::<f64>() - 0.3, rng.random::<f64>() - 0.6])
        .collect();
    for step in 0..60 {
        let r = g.update(&x).unwrap();
        rebuilds += usize::from(r.periodic_rebuild);
        if step % 10 == 0 || step == 59 {
            let tri = |p: &[[f64; 2]]| Ok(Triangulation::new(p)?.triangles);
            let dual = Dual::periodic_with(&x, Rect::new(0.0, 0.0, 1.0, 0.8), tri).unwrap();
            let s = dual.areas.iter().fold(0.0f64, |m, v| m.max(*v));
            for (a, (&v, &w)) in g.areas().iter().zip(&dual.areas).enumerate() {
                assert!(
                    (v - w).abs() < 1e-12 * s,
                    "step {step}, cell {a}: {v} vs {w}"
                );
            }
            let [gx, gy] = g.volume_gradient().unwrap();
            let [dx, dy] = dual.volume_gradient();
            for (m1, m2) in [(gx, dx), (gy, dy)] {
                let (p, q) = (m1.to_dense(), m2.to_dense());
                let sc = q.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                assert!(
                    p.iter().zip(&q).all(|(u, v)| (u - v).abs() < 1e-12 * sc),
                    "step {step}: derivatives"
                );
            }
            let total: f64 = g.areas().iter().sum();
            assert!((total - period.area()).abs() < 1e-12);
        }
        // drift a tenth of a spacing per step, wrapping into the period
        for (p, v) in x.iter_mut().zip(&vel) {
            p[0] = (p[0] + 0.005 * v[0]).rem_euclid(1.0);
            p[1] = (p[1] + 0.005 * v[1]).rem_euclid(0.8);
            if p[1] >= 0.8 {
                p[1] = 0.0;
            }
            if p[0] >= 1.0 {
                p[0] = 0.0;
            }
        }
    }
    eprintln!("{rebuilds} image rebuilds in 60 steps");
    assert!((1..20).contains(&rebuilds), "{rebuilds} image rebuilds");
}

#[test]
fn fem_weights_equal_the_fem_module() {
    let n = 300;
    let tank = Rect::new(0.0, 0.0, 1.0, 1.0);
    let x = random_points(n, 6, tank);
    let tri = Triangulation::new(&x).unwrap();
    // every triangle (no disks): the lumped Laplacian of operators::fem
    let g = fresh(&vec![0.06; n], f64::INFINITY, Boundary::Walls(tank), &x);
    let mesh = Mesh::from_triangles(&x, &tri.triangles).unwrap();
    let lap = mesh.laplacian_lumped(None).unwrap();
    let m0 = mesh.lumped_mass();
    let mut rng = SmallRng::seed_from_u64(7);
    let f: Vec<[f64; 2]> = (0..n).map(|_| [rng.random(), rng.random()]).collect();
    let mut out = vec![[0.0; 2]; n];
    g.laplacian(&f, &mut out).unwrap();
    for c in 0..2 {
        let fc: Vec<f64> = f.iter().map(|v| v[c]).collect();
        let want = lap.matvec(&fc);
        let s = want.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for a in 0..n {
            assert!((out[a][c] - want[a]).abs() < 1e-12 * s, "row {a}");
        }
    }
    for a in 0..n {
        assert!((g.lumped_mass()[a] - m0[a]).abs() < 1e-15, "mass {a}");
    }
    // disks: only the triangles with circumradius ≤ R, counted independently
    let r = 0.06;
    let small: Vec<[usize; 3]> = tri
        .triangles
        .iter()
        .copied()
        .filter(|t| {
            let [a, b, c] = t.map(|v| x[v]);
            let l =
                |p: [f64; 2], q: [f64; 2]| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt();
            let area2 = ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])).abs();
            l(a, b) * l(b, c) * l(c, a) / (2.0 * area2) <= r
        })
        .collect();
    let g = fresh(&vec![r; n], 1.0, Boundary::Walls(tank), &x);
    let mesh = Mesh::from_triangles(&x, &small).unwrap();
    let m0 = mesh.lumped_mass();
    let stiff = mesh.stiffness();
    let fw = g.fem_weights();
    for a in 0..n {
        assert!((fw.mass[a] - m0[a]).abs() < 1e-15, "mass {a}");
        let (cols, vals) = stiff.row(a);
        for k in fw.ptr[a]..fw.ptr[a + 1] {
            let b = fw.nbr[k] as usize;
            let want = cols.iter().position(|&c| c == b).map_or(0.0, |i| vals[i]);
            assert!(
                (fw.weights[k] - want).abs() < 1e-12,
                "{a}-{b}: {} vs {want}",
                fw.weights[k]
            );
        }
    }
}

#[test]
fn lattice_laplacian_is_the_five_point_stencil() {
    // exact square lattice: every square is cut the same way, the diagonals get weight 0
    let s = 0.125;
    let m = 9usize;
    #[allow(clippy::cast_precision_loss)]
    let x: Vec<[f64; 2]> = (0..m * m)
        .map(|k| [s * (k % m) as f64, s * (k / m) as f64])
        .collect();
    let tank = Rect::new(-s, -s, 9.0 * s, 9.0 * s);
    let g = fresh(&vec![s; m * m], 1.0, Boundary::Walls(tank), &x);
    let f: Vec<[f64; 2]> = x
        .iter()
        .map(|p| [p[0] * p[0] + p[1] * p[1], 3.0 * p[0] - p[1]])
        .collect();
    let mut out = vec![[0.0; 2]; m * m];
    g.laplacian(&f, &mut out).unwrap();
    for k in 0..m * m {
        let (i, j) = (k % m, k / m);
        if i > 0 && j > 0 && i < m - 1 && j < m - 1 {
            assert!((out[k][0] - 4.0).abs() < 1e-12, "{k}: {:?}", out[k]);
            assert!(out[k][1].abs() < 1e-12, "{k}: {:?}", out[k]);
            assert!((g.lumped_mass()[k] - s * s).abs() < 1e-15);
        }
    }
}

#[test]
fn bad_input_is_rejected() {
    let tank = Rect::new(0.0, 0.0, 1.0, 1.0);
    assert!(VoronoiGeometry::new(vec![0.1; 2], 1.0, Boundary::Free).is_err());
    assert!(VoronoiGeometry::new(vec![0.1, -0.1, 0.1], 1.0, Boundary::Free).is_err());
    assert!(VoronoiGeometry::new(vec![0.1; 3], f64::NAN, Boundary::Free).is_err());
    assert!(VoronoiGeometry::new(vec![0.1; 3], f64::INFINITY, Boundary::Free).is_err());
    assert!(VoronoiGeometry::new(
        vec![0.1; 3],
        1.0,
        Boundary::Walls(Rect::new(1.0, 0.0, 0.0, 1.0))
    )
    .is_err());
    let mut g = VoronoiGeometry::new(vec![0.1; 4], 1.0, Boundary::Walls(tank)).unwrap();
    let mut f = vec![[0.0; 2]; 4];
    assert!(
        g.pressure_force(&[1.0; 4], &mut f).is_err(),
        "before update"
    );
    let x = [[0.1, 0.1], [0.9, 0.1], [0.5, 0.9], [0.5, 0.4]];
    assert!(g.update(&x[..3]).is_err());
    let e = g
        .update(&[[0.1, 0.1], [1.9, 0.1], [0.5, 0.9], [0.5, 0.4]])
        .unwrap_err();
    assert!(e.to_string().contains("point 1"), "{e}");
    assert!(g
        .update(&[[0.1, 0.1], [0.1, 0.1], [0.5, 0.9], [0.5, 0.4]])
        .is_err());
    g.update(&x).unwrap();
    assert!(g.pressure_force(&[1.0; 3], &mut f).is_err());
    g.pressure_force(&[1.0; 4], &mut f).unwrap();
    let mut g = VoronoiGeometry::new(vec![0.1; 4], 1.0, Boundary::Periodic(tank)).unwrap();
    assert!(g
        .update(&[[0.1, 0.1], [1.0, 0.1], [0.5, 0.9], [0.5, 0.4]])
        .is_err());
    // periodic without disks: every cell is closed by the images
    let mut g =
        VoronoiGeometry::new(vec![0.1; 4], f64::INFINITY, Boundary::Periodic(tank)).unwrap();
    g.update(&x).unwrap();
}
