//! The closed cells against exact answers: central finite differences of the closed areas
//! (every `∂V_a/∂r_b`, both as stored in the cell's row and in the neighbour's), the area
//! of the union of the disks by an independent arc-interval computation, closed-form
//! lattice cells, the plain dual for cells the disks do not touch, and translation and
//! rotation invariance.

use crate::geometry::delaunay::Triangulation;
use crate::geometry::moving::{Boundary, VoronoiGeometry};
use crate::geometry::voronoi::{Dual, Rect};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use std::f64::consts::PI;

fn geometry(pts: &[[f64; 2]], h: &[f64], eta: f64, boundary: Boundary) -> VoronoiGeometry {
    let mut g = VoronoiGeometry::new(h.to_vec(), eta, boundary).unwrap();
    g.update(pts).unwrap();
    g
}

/// `n` points uniform in the disk of radius 1 about the origin and inside `clip`.
pub(crate) fn blob(n: usize, seed: u64, clip: Option<Rect>) -> Vec<[f64; 2]> {
    let mut rng = SmallRng::seed_from_u64(seed);
    let mut pts = Vec::with_capacity(n);
    while pts.len() < n {
        let p = [
            2.0 * rng.random::<f64>() - 1.0,
            2.0 * rng.random::<f64>() - 1.0,
        ];
        let inside = clip.is_none_or(|r| p[0] > r.x0 && p[0] < r.x1 && p[1] > r.y0 && p[1] < r.y1);
        if p[0] * p[0] + p[1] * p[1] < 1.0 && inside {
            pts.push(p);
        }
    }
    pts
}

/// An `nx × ny` lattice of spacing `s` from the origin, jittered by up to `jitter · s`.
fn lattice(nx: usize, ny: usize, s: f64, jitter: f64, seed: u64) -> Vec<[f64; 2]> {
    let mut rng = SmallRng::seed_from_u64(seed);
    let mut pts = Vec::with_capacity(nx * ny);
    for j in 0..ny {
        for i in 0..nx {
            #[allow(clippy::cast_precision_loss)]
            pts.push([
                s * (i as f64 + jitter * (rng.random::<f64>() - 0.5)),
                s * (j as f64 + jitter * (rng.random::<f64>() - 0.5)),
            ]);
        }
    }
    pts
}

/// Largest error of every stored derivative against central differences of the closed
/// areas with step `delta`, relative to the largest derivative: `∂V_a/∂r_b` and
/// `∂V_a/∂r_a` as stored in row `a`, and `∂V_b/∂r_a` as stored in row `a` for its
/// neighbour `b`. Entries not stored must have zero differences.
fn fd_error(pts: &[[f64; 2]], h: &[f64], eta: f64, boundary: Boundary, delta: f64) -> f64 {
    let n = pts.len();
    let g = geometry(pts, h, eta, boundary);
    let [gx, gy] = g.volume_gradient().unwrap();
    let dense = [gx.to_dense(), gy.to_dense()];
    let scale = dense.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(scale > 0.0);
    // fd[c][a * n + b] = dV_a / dr_b,c
    let mut fd = [vec![0.0; n * n], vec![0.0; n * n]];
    for b in 0..n {
        for c in 0..2 {
            let mut p = pts.to_vec();
            p[b][c] += delta;
            let vp = geometry(&p, h, eta, boundary).areas().to_vec();
            p[b][c] -= 2.0 * delta;
            let vm = geometry(&p, h, eta, boundary).areas().to_vec();
            for a in 0..n {
                fd[c][a * n + b] = (vp[a] - vm[a]) / (2.0 * delta);
            }
        }
    }
    let mut err = 0.0f64;
    for c in 0..2 {
        for k in 0..n * n {
            err = err.max((fd[c][k] - dense[c][k]).abs());
        }
    }
    // the neighbour's derivative, stored in row a
    let d = g.derivatives();
    for a in 0..n {
        for k in d.ptr[a]..d.ptr[a + 1] {
            let b = d.nbr[k] as usize;
            for c in 0..2 {
                err = err.max((fd[c][b * n + a] - d.dvb_dra[k][c]).abs());
            }
        }
    }
    let rel = err / scale;
    eprintln!(
        "fd check: {n} particles, eta {eta}, {boundary:?}, step {delta:e}: max relative error {rel:.2e}"
    );
    rel
}

#[test]
fn derivatives_match_finite_differences_on_a_random_blob() {
    let pts = blob(50, 1, None);
    let h = vec![(PI / 50.0).sqrt(); 50];
    for eta in [0.8, 1.0, 1.5] {
        let e = fd_error(&pts, &h, eta, Boundary::Free, 1e-7);
        assert!(e < 1e-7, "eta {eta}: relative error {e:e}");
    }
}

#[test]
fn derivatives_match_finite_differences_with_walls() {
    let walls = Rect::new(-0.7, -0.75, 0.65, 3.0);
    let pts = blob(50, 2, Some(walls));
    let h = vec![0.22; 50];
    for eta in [1.0, 1.6, f64::INFINITY] {
        let e = fd_error(&pts, &h, eta, Boundary::Walls(walls), 1e-7);
        assert!(e < 1e-7, "eta {eta}: relative error {e:e}");
    }
}

#[test]
fn derivatives_match_finite_differences_with_unequal_radii() {
    let pts = blob(45, 3, None);
    let mut rng = SmallRng::seed_from_u64(33);
    let h: Vec<f64> = (0..45).map(|_| 0.2 + 0.1 * rng.random::<f64>()).collect();
    let e = fd_error(&pts, &h, 1.0, Boundary::Free, 1e-7);
    assert!(e < 1e-7, "relative error {e:e}");
    let walls = Rect::new(-0.9, -0.6, 0.8, 0.7);
    let inside: Vec<[f64; 2]> = pts
        .iter()
        .copied()
        .filter(|p| p[0] > walls.x0 && p[0] < walls.x1 && p[1] > walls.y0 && p[1] < walls.y1)
        .collect();
    let e = fd_error(
        &inside,
        &h[..inside.len()],
        1.0,
        Boundary::Walls(walls),
        1e-7,
    );
    assert!(e < 1e-7, "walls: relative error {e:e}");
}

#[test]
fn derivatives_match_finite_differences_on_lattices() {
    let s = 0.1;
    // perturbed lattice, free all around and in a tank touching its walls
    let pts = lattice(7, 6, s, 0.2, 4);
    let h = vec![s; pts.len()];
    for eta in [0.75, 1.0, 1.3] {
        let e = fd_error(&pts, &h, eta, Boundary::Free, 1e-7 * s);
        assert!(e < 1e-7, "perturbed, eta {eta}: relative error {e:e}");
    }
    let tank = Rect::new(-0.5 * s, -0.5 * s, 6.5 * s, 10.0 * s);
    let e = fd_error(&pts, &h, 1.0, Boundary::Walls(tank), 1e-7 * s);
    assert!(e < 1e-7, "perturbed in a tank: relative error {e:e}");
    // the exact lattice column with a free top: every square is cocircular, the cells
    // are C¹ but their second derivatives jump at the tie, so the step is small
    let pts = lattice(6, 7, s, 0.0, 0);
    let tank = Rect::new(-0.5 * s, -0.5 * s, 5.5 * s, 10.0 * s);
    let e = fd_error(&pts, &h[..42], 1.0, Boundary::Walls(tank), 1e-8 * s);
    assert!(e < 1e-7, "lattice column: relative error {e:e}");
}

/// Area of `(∪_i D(c_i, r)) ∩ walls`, by Green's theorem on its boundary: the arcs of
/// each circle covered by no other disk and inside the walls, and the pieces of the
/// walls covered by some disk. Independent of any triangulation (O(n²)).
fn union_area(c: &[[f64; 2]], r: f64, walls: Option<Rect>) -> f64 {
    let tau = 2.0 * PI;
    // intervals in [0, 2π) removed from circle i
    let mut area = 0.0;
    for (i, ci) in c.iter().enumerate() {
        let mut cut: Vec<(f64, f64)> = Vec::new();
        let mut push = |mid: f64, half: f64| {
            let lo = (mid - half).rem_euclid(tau);
            let hi = lo + 2.0 * half;
            if hi > tau {
                cut.push((lo, tau));
                cut.push((0.0, hi - tau));
            } else {
                cut.push((lo, hi));
            }
        };
        for (j, cj) in c.iter().enumerate() {
            let (dx, dy) = (cj[0] - ci[0], cj[1] - ci[1]);
            let d = dx.hypot(dy);
            if j != i && d < 2.0 * r {
                push(dy.atan2(dx), (d / (2.0 * r)).acos());
            }
        }
        if let Some(w) = walls {
            // outside the half-plane n·x ≤ k where cos(θ − θ_n) > (k − n·c)/r
            for (theta_n, slack) in [
                (PI, ci[0] - w.x0),
                (0.0, w.x1 - ci[0]),
                (-0.5 * PI, ci[1] - w.y0),
                (0.5 * PI, w.y1 - ci[1]),
            ] {
                let q = slack / r;
                if q < 1.0 {
                    push(theta_n, q.max(-1.0).acos());
                }
            }
        }
        cut.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut t = 0.0;
        let mut arc = |t0: f64, t1: f64| {
            if t1 > t0 {
                area += 0.5
                    * (r * r * (t1 - t0) + r * ci[0] * (t1.sin() - t0.sin())
                        - r * ci[1] * (t1.cos() - t0.cos()));
            }
        };
        for &(lo, hi) in &cut {
            if lo > t {
                arc(t, lo);
            }
            t = t.max(hi);
        }
        arc(t, tau);
    }
    if let Some(w) = walls {
        // walls counter-clockwise: (start, end) of each side
        let sides = [
            ([w.x0, w.y0], [w.x1, w.y0]),
            ([w.x1, w.y0], [w.x1, w.y1]),
            ([w.x1, w.y1], [w.x0, w.y1]),
            ([w.x0, w.y1], [w.x0, w.y0]),
        ];
        for (p, q) in sides {
            let dir = [q[0] - p[0], q[1] - p[1]];
            let len = dir[0].hypot(dir[1]);
            let u = [dir[0] / len, dir[1] / len];
            let mut cover: Vec<(f64, f64)> = c
                .iter()
                .filter_map(|ci| {
                    let rel = [ci[0] - p[0], ci[1] - p[1]];
                    let along = rel[0] * u[0] + rel[1] * u[1];
                    let off = rel[0] * u[1] - rel[1] * u[0];
                    (off.abs() < r).then(|| {
                        let w = (r * r - off * off).sqrt();
                        ((along - w).max(0.0), (along + w).min(len))
                    })
                })
                .filter(|(a, b)| b > a)
                .collect();
            cover.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut seg = |s0: f64, s1: f64| {
                let (x, y) = (
                    [p[0] + s0 * u[0], p[1] + s0 * u[1]],
                    [p[0] + s1 * u[0], p[1] + s1 * u[1]],
                );
                area += 0.5 * (x[0] * y[1] - x[1] * y[0]);
            };
            let mut cur: Option<(f64, f64)> = None;
            for (a, b) in cover {
                match cur {
                    Some((s0, s1)) if a <= s1 => cur = Some((s0, s1.max(b))),
                    Some((s0, s1)) => {
                        seg(s0, s1);
                        cur = Some((a, b));
                    }
                    None => cur = Some((a, b)),
                }
            }
            if let Some((s0, s1)) = cur {
                seg(s0, s1);
            }
        }
    }
    area
}

#[test]
fn union_area_reference_on_known_shapes() {
    // one disk; two overlapping disks (lens formula); a disk cut by a wall (segment)
    let r = 0.3;
    assert!((union_area(&[[0.1, 0.2]], r, None) - PI * r * r).abs() < 1e-15);
    let d: f64 = 0.4;
    let lens = 2.0 * r * r * (d / (2.0 * r)).acos() - 0.5 * d * (4.0 * r * r - d * d).sqrt();
    let two = union_area(&[[0.0, 0.0], [d, 0.0]], r, None);
    assert!((two - (2.0 * PI * r * r - lens)).abs() < 1e-14, "{two}");
    let w = Rect::new(-1.0, -0.1, 1.0, 1.0);
    let cap = r * r * (0.1f64 / r).acos() - 0.1 * (r * r - 0.01).sqrt();
    let cut = union_area(&[[0.0, 0.0]], r, Some(w));
    assert!((cut - (PI * r * r - cap)).abs() < 1e-14, "{cut}");
}

#[test]
fn areas_tile_the_union_of_the_disks() {
    let pts = blob(300, 5, None);
    let s = (PI / 300.0).sqrt();
    for eta in [0.6, 1.0, 1.5] {
        let g = geometry(&pts, &vec![s; 300], eta, Boundary::Free);
        let total: f64 = g.areas().iter().sum();
        let exact = union_area(&pts, eta * s, None);
        assert!(
            (total - exact).abs() < 1e-12 * exact,
            "eta {eta}: {total} vs {exact}"
        );
    }
    let walls = Rect::new(-0.6, -0.7, 0.8, 0.5);
    let pts = blob(300, 6, Some(walls));
    for eta in [0.7, 1.2, 2.0] {
        let g = geometry(&pts, &vec![0.06; 300], eta, Boundary::Walls(walls));
        let total: f64 = g.areas().iter().sum();
        let exact = union_area(&pts, eta * 0.06, Some(walls));
        assert!(
            (total - exact).abs() < 1e-12 * exact,
            "walls, eta {eta}: {total} vs {exact}"
        );
    }
    // disks covering the tank: the cells tile it
    let pts = lattice(12, 10, 0.1, 0.3, 7);
    let tank = Rect::new(-0.06, -0.06, 1.16, 0.96);
    let g = geometry(&pts, &vec![0.1; 120], 1.0, Boundary::Walls(tank));
    let total: f64 = g.areas().iter().sum();
    assert!((total - tank.area()).abs() < 1e-13, "{total}");
    assert!(g.free_surface().iter().all(|&f| !f));
}

#[test]
fn lattice_column_cells_in_closed_form() {
    // walls half a spacing from the sides and the bottom, free top
    let s = 0.1;
    let (nx, ny) = (8, 6);
    let pts = lattice(nx, ny, s, 0.0, 0);
    #[allow(clippy::cast_precision_loss)]
    let tank = Rect::new(-0.5 * s, -0.5 * s, (nx as f64 - 0.5) * s, 20.0 * s);
    for eta in [0.71, 1.0, 1.5] {
        let g = geometry(&pts, &vec![s; nx * ny], eta, Boundary::Walls(tank));
        let r = eta * s;
        let top =
            s * s / 2.0 + 0.5 * s * (r * r - s * s / 4.0).sqrt() + r * r * (s / (2.0 * r)).asin();
        for (a, &v) in g.areas().iter().enumerate() {
            let expect = if a / nx == ny - 1 { top } else { s * s };
            assert!(
                (v - expect).abs() < 1e-14,
                "eta {eta}, cell {a}: {v} vs {expect}"
            );
            assert_eq!(g.free_surface()[a], a / nx == ny - 1);
        }
        // a top cell's arc pushes straight up: ∫ n dl = (0, chord) with the chord s
        let arc = g.arc_vectors()[(ny - 1) * nx + 3];
        assert!(
            arc[0].abs() < 1e-15 && (arc[1] - s).abs() < 1e-15,
            "{arc:?}"
        );
        // the moments: an interior square has M = 0, J = s⁴/6; a top cell is |x| ≤ s/2,
        // −s/2 ≤ y ≤ √(R² − x²), so M = (0, ∫ ½(R² − x² − s²/4) dx) and J a 1D integral of a
        // smooth function (Simpson's rule)
        let hs = 0.5 * s;
        // top cell: x ∈ [−s/2, s/2], y from −s/2 to √(R² − x²):
        // M_y = ∫ ½(R² − x² − s²/4) dx = ½(R² s − s³/12 − s³/4)
        let my = 0.5 * (r * r * s - s * s * s / 12.0 - s * s * s / 4.0);
        // J = ∫∫ (x² + y²) = ∫ [x² (y_t + s/2) + (y_t³ + s³/8)/3] dx, y_t = √(R² − x²):
        // by Simpson's rule on 2000 panels (smooth integrand; error ~ 1e-16 relative)
        let f = |x: f64| {
            let yt = (r * r - x * x).sqrt();
            x * x * (yt + hs) + (yt * yt * yt + hs * hs * hs) / 3.0
        };
        let m = 2000;
        #[allow(clippy::cast_precision_loss)]
        let j_top = {
            let step = s / m as f64;
            let mut acc = f(-hs) + f(hs);
            for k in 1..m {
                let x = -hs + k as f64 * step;
                acc += if k % 2 == 1 { 4.0 } else { 2.0 } * f(x);
            }
            acc * step / 3.0
        };
        for (a, &(mo, j)) in g.moments().iter().enumerate() {
            let top = a / nx == ny - 1;
            let (ex_m, ex_j) = if top {
                ([0.0, my], j_top)
            } else {
                ([0.0; 2], s.powi(4) / 6.0)
            };
            assert!(
                (mo[0] - ex_m[0]).abs() < 1e-17 && (mo[1] - ex_m[1]).abs() < 1e-17,
                "eta {eta}, cell {a}: {mo:?} vs {ex_m:?}"
            );
            assert!(
                (j - ex_j).abs() < 1e-12 * ex_j,
                "eta {eta}, cell {a}: {j} vs {ex_j}"
            );
        }
    }
}

#[test]
fn untouched_cells_equal_the_plain_dual() {
    let s = 0.1;
    let pts = lattice(14, 12, s, 0.3, 8);
    let tank = Rect::new(-0.2, -0.2, 1.5, 1.3);
    let tri = Triangulation::new(&pts).unwrap();
    let dual = Dual::from_triangulation(&tri, tank).unwrap();
    let [dx, dy] = dual.volume_gradient();
    // no disks: the box closure, every cell
    let g = geometry(
        &pts,
        &vec![s; pts.len()],
        f64::INFINITY,
        Boundary::Walls(tank),
    );
    let [gx, gy] = g.volume_gradient().unwrap();
    let close = |a: &[f64], b: &[f64], tol: f64| a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol);
    assert!(close(g.areas(), &dual.areas, 1e-15));
    assert!(close(&gx.to_dense(), &dx.to_dense(), 1e-14));
    assert!(close(&gy.to_dense(), &dy.to_dense(), 1e-14));
    assert!(g
        .wall_vectors()
        .iter()
        .zip(&dual.wall_vectors)
        .all(|(a, b)| (a[0] - b[0]).abs() < 1e-14 && (a[1] - b[1]).abs() < 1e-14));
    // disks of 1.2 spacings: the cells they do not touch are the dual's, row by row
    let g = geometry(&pts, &vec![s; pts.len()], 1.2, Boundary::Walls(tank));
    let [gx, gy] = g.volume_gradient().unwrap();
    let (gxd, gyd, dxd, dyd) = (gx.to_dense(), gy.to_dense(), dx.to_dense(), dy.to_dense());
    let n = pts.len();
    let mut interior = 0;
    for a in 0..n {
        if g.free_surface()[a] {
            continue;
        }
        interior += 1;
        assert!((g.areas()[a] - dual.areas[a]).abs() < 1e-15, "cell {a}");
        let row = a * n..(a + 1) * n;
        assert!(
            close(&gxd[row.clone()], &dxd[row.clone()], 1e-14),
            "row {a}"
        );
        assert!(close(&gyd[row.clone()], &dyd[row], 1e-14), "row {a}");
    }
    assert!(interior > n / 2, "{interior}");
}

#[test]
fn translation_and_rotation_invariance_conserve_momentum() {
    let pts = blob(200, 9, None);
    let s = (PI / 200.0).sqrt();
    let mut rng = SmallRng::seed_from_u64(99);
    let h: Vec<f64> = (0..200)
        .map(|_| s * (0.9 + 0.2 * rng.random::<f64>()))
        .collect();
    let g = geometry(&pts, &h, 1.1, Boundary::Free);
    // each cell's derivatives with respect to every particle sum to zero
    let [gx, gy] = g.volume_gradient().unwrap();
    let scale = gx
        .data
        .iter()
        .chain(&gy.data)
        .fold(0.0f64, |m, v| m.max(v.abs()));
    for m in [&gx, &gy] {
        for a in 0..200 {
            let (_, vals) = m.row(a);
            let sum: f64 = vals.iter().sum();
            assert!(sum.abs() < 1e-14 * scale, "row {a}: {sum:e}");
        }
    }
    // the pressure force (built from the neighbours' side) conserves linear and
    // angular momentum for any pressures
    let p: Vec<f64> = (0..200).map(|_| rng.random::<f64>() - 0.3).collect();
    let mut f = vec![[0.0; 2]; 200];
    g.pressure_force(&p, &mut f).unwrap();
    let (mut fx, mut fy, mut torque, mut fs) = (0.0, 0.0, 0.0, 0.0);
    for (a, fa) in f.iter().enumerate() {
        fx += fa[0];
        fy += fa[1];
        torque += pts[a][0] * fa[1] - pts[a][1] * fa[0];
        fs += fa[0].abs() + fa[1].abs();
    }
    assert!(
        fx.abs() < 1e-14 * fs && fy.abs() < 1e-14 * fs,
        "{fx:e} {fy:e}"
    );
    assert!(torque.abs() < 1e-14 * fs, "{torque:e}");
    // with walls they are not conserved (the wall reaction): a check that can fail
    let walls = Rect::new(-0.5, -0.5, 0.5, 0.5);
    let inside: Vec<[f64; 2]> = pts
        .iter()
        .copied()
        .filter(|q| q[0].abs() < 0.5 && q[1].abs() < 0.5)
        .collect();
    let g = geometry(&inside, &h[..inside.len()], 1.1, Boundary::Walls(walls));
    let mut f = vec![[0.0; 2]; inside.len()];
    g.pressure_force(&vec![1.0; inside.len()], &mut f).unwrap();
    let fx: f64 = f.iter().map(|v| v[0]).sum();
    let wx: f64 = g.wall_vectors().iter().map(|v| v[0]).sum();
    // uniform pressure: the net force is minus the wall reaction Σ ℓ n
    assert!((fx + wx).abs() < 1e-13 && wx.abs() > 0.1, "{fx} {wx}");
}

#[test]
fn isolated_and_tangent_particles() {
    // two particles 2R apart: tangent disks, no face, full disks
    let r = 0.25;
    let pts = [[0.0, 0.0], [2.0 * r, 0.0], [5.0, 5.0]];
    let g = geometry(&pts, &[r; 3], 1.0, Boundary::Free);
    for &v in g.areas() {
        assert!((v - PI * r * r).abs() < 1e-15, "{v}");
    }
    let [gx, gy] = g.volume_gradient().unwrap();
    assert!(gx.data.iter().chain(&gy.data).all(|&v| v == 0.0));
    // a Voronoi vertex exactly on the circles: an equilateral triangle of side √3 R has
    // its circumcentre at distance R from each vertex
    let pts = [
        [0.0, 0.0],
        [3f64.sqrt() * r, 0.0],
        [0.5 * 3f64.sqrt() * r, 1.5 * r],
    ];
    let e = fd_error(&pts, &[r; 3], 1.0, Boundary::Free, 1e-7 * r);
    assert!(e < 1e-7, "{e:e}");
    let g = geometry(&pts, &[r; 3], 1.0, Boundary::Free);
    let total: f64 = g.areas().iter().sum();
    let exact = union_area(&pts, r, None);
    assert!((total - exact).abs() < 1e-14, "{total} vs {exact}");
}

/// `G = Σ_b (J_b − R² V_b)` over the closed cells (equal radii `R`; `R = ∞`: `Σ_b J_b`).
fn inertia_functional(g: &VoronoiGeometry, r: f64) -> f64 {
    g.moments()
        .iter()
        .zip(g.areas())
        .map(|(&(_, j), &v)| if r.is_finite() { j - r * r * v } else { j })
        .sum()
}

/// Largest error of `−2 M_a` against central differences of `G` in `r_a`, relative to
/// the largest `|2 M_a|`, and that largest `|2 M_a|`.
fn moment_fd_error(pts: &[[f64; 2]], h: f64, eta: f64, boundary: Boundary, delta: f64) -> f64 {
    let n = pts.len();
    let hs = vec![h; n];
    let g = geometry(pts, &hs, eta, boundary);
    let scale = g
        .moments()
        .iter()
        .fold(0.0f64, |m, (mo, _)| m.max(2.0 * mo[0].hypot(mo[1])));
    assert!(scale > 0.0);
    let mut err = 0.0f64;
    for a in 0..n {
        for c in 0..2 {
            let mut p = pts.to_vec();
            p[a][c] += delta;
            let gp = inertia_functional(&geometry(&p, &hs, eta, boundary), eta * h);
            p[a][c] -= 2.0 * delta;
            let gm = inertia_functional(&geometry(&p, &hs, eta, boundary), eta * h);
            let fd = (gp - gm) / (2.0 * delta);
            err = err.max((fd + 2.0 * g.moments()[a].0[c]).abs());
        }
    }
    let rel = err / scale;
    eprintln!("moment fd check: {n} particles, eta {eta}, {boundary:?}: relative error {rel:.2e}");
    rel
}

/// The first moments are the gradient of the cells' moment of inertia: `∂G/∂r_a = −2 M_a`
/// by central differences, with disks, walls (polygon path), both, and the periodic
/// closure (no disks).
#[test]
fn first_moments_are_the_gradient_of_the_inertia_functional() {
    let pts = blob(40, 11, None);
    let h = (PI / 40.0).sqrt();
    for eta in [0.8, 1.0, 1.5] {
        let e = moment_fd_error(&pts, h, eta, Boundary::Free, 1e-6 * h);
        assert!(e < 1e-7, "free, eta {eta}: {e:e}");
    }
    let walls = Rect::new(-0.7, -0.75, 0.65, 3.0);
    let pts = blob(40, 12, Some(walls));
    for eta in [1.0, 1.6, f64::INFINITY] {
        let e = moment_fd_error(&pts, 0.22, eta, Boundary::Walls(walls), 1e-7);
        assert!(e < 1e-7, "walls, eta {eta}: {e:e}");
    }
    let period = Rect::new(0.0, 0.0, 1.0, 0.8);
    let mut rng = SmallRng::seed_from_u64(13);
    let pts: Vec<[f64; 2]> = (0..60)
        .map(|_| [rng.random::<f64>(), 0.8 * rng.random::<f64>()])
        .collect();
    let e = moment_fd_error(&pts, 0.1, f64::INFINITY, Boundary::Periodic(period), 1e-7);
    assert!(e < 1e-7, "periodic: {e:e}");
}
