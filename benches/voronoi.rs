//! Voronoi dual and Voronoi-particle operator assembly (criterion).
//!
//! Input: a triangular lattice jittered by ±10 % of the spacing, whose Delaunay
//! triangulation is known in closed form (every opposite-angle sum stays below 180°),
//! so the benchmark needs no triangulator. Sizes 1e4 … 1e6 particles; throughput is in
//! particles per second. Also uniform random points in the unit box: partdiff's Delaunay,
//! then the box dual straight from the triangulation (`dual_from_triangulation`) and from
//! the triangles alone (`dual_box_random`); and, on one thread at 10⁶ random points, the
//! Delaunay triangulation alone against the triangulation plus its box dual
//! (`dual_cost/delaunay`, `dual_cost/delaunay + box dual`: the dual's cost is their
//! difference), and the same two on the points along the Hilbert curve (`…, curve
//! order`), the labels a particle set builds its operators on.

use std::hint::black_box;

use _core::geometry::delaunay::Triangulation;
use _core::geometry::voronoi::{Dual, Rect};
use _core::operators::voronoi as voronoi_ops;
use _core::particles::{Domain, ParticleSet};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

/// Jittered triangular lattice with about `n` points, its triangles, and a box around it.
fn lattice(n: usize) -> (Vec<[f64; 2]>, Vec<[usize; 3]>, Rect) {
    #[allow(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        clippy::cast_precision_loss
    )]
    let m = ((n as f64).sqrt().ceil() as usize).max(2);
    let (h, dy) = (1.0, 3f64.sqrt() / 2.0);
    let mut rng = SmallRng::seed_from_u64(0x5eed);
    let mut pts = Vec::with_capacity(m * m);
    for j in 0..m {
        for i in 0..m {
            #[allow(clippy::cast_precision_loss)]
            let (x, y) = ((i as f64 + 0.5 * (j % 2) as f64) * h, j as f64 * dy);
            let s = if i == 0 || j == 0 || i == m - 1 || j == m - 1 {
                0.0
            } else {
                0.1
            };
            pts.push([
                x + s * h * (2.0 * rng.random::<f64>() - 1.0),
                y + s * h * (2.0 * rng.random::<f64>() - 1.0),
            ]);
        }
    }
    let id = |i: usize, j: usize| i + m * j;
    let mut tri = Vec::with_capacity(2 * m * m);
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
    let rect = Rect::new(-h, -h, (m as f64 + 1.0) * h, m as f64 * dy + h);
    (pts, tri, rect)
}

fn bench_dual(c: &mut Criterion) {
    let mut g = c.benchmark_group("voronoi");
    g.sample_size(10);
    for n in [10_000usize, 100_000, 1_000_000] {
        let (pts, tri, rect) = lattice(n);
        g.throughput(Throughput::Elements(pts.len() as u64));
        g.bench_with_input(BenchmarkId::new("dual_box", n), &n, |b, _| {
            b.iter(|| Dual::from_box(black_box(&pts), black_box(&tri), rect).unwrap());
        });
        let dual = Dual::from_box(&pts, &tri, rect).unwrap();
        g.bench_with_input(BenchmarkId::new("volume_gradient", n), &n, |b, _| {
            b.iter(|| black_box(&dual).volume_gradient());
        });
        g.bench_with_input(BenchmarkId::new("gradient", n), &n, |b, _| {
            b.iter(|| voronoi_ops::gradient(black_box(&dual)));
        });
        g.bench_with_input(BenchmarkId::new("covolume_laplacian", n), &n, |b, _| {
            b.iter(|| voronoi_ops::covolume_laplacian(black_box(&dual)));
        });
    }
    g.finish();
}

fn bench_random(c: &mut Criterion) {
    let mut g = c.benchmark_group("voronoi_random");
    g.sample_size(10);
    let unit = Rect::new(0.0, 0.0, 1.0, 1.0);
    for n in [10_000usize, 100_000, 1_000_000] {
        let mut rng = SmallRng::seed_from_u64(0x5eed + n as u64);
        let pts: Vec<[f64; 2]> = (0..n)
            .map(|_| [rng.random::<f64>(), rng.random::<f64>()])
            .collect();
        let tri = Triangulation::new(&pts).unwrap();
        g.throughput(Throughput::Elements(n as u64));
        g.bench_with_input(
            BenchmarkId::new("dual_from_triangulation", n),
            &n,
            |b, _| {
                b.iter(|| Dual::from_triangulation(black_box(&tri), unit).unwrap());
            },
        );
        g.bench_with_input(BenchmarkId::new("dual_box_random", n), &n, |b, _| {
            b.iter(|| Dual::from_box(black_box(&pts), black_box(&tri.triangles), unit).unwrap());
        });
    }
    g.finish();
}

/// Delaunay alone and Delaunay + box dual at 10⁶ uniform random points, one thread.
fn bench_dual_cost(c: &mut Criterion) {
    let mut g = c.benchmark_group("dual_cost");
    g.sample_size(10);
    let unit = Rect::new(0.0, 0.0, 1.0, 1.0);
    let n = 1_000_000usize;
    let mut rng = SmallRng::seed_from_u64(7);
    let pts: Vec<[f64; 2]> = (0..n)
        .map(|_| [rng.random::<f64>(), rng.random::<f64>()])
        .collect();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a one-thread pool");
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function(BenchmarkId::new("delaunay", n), |b| {
        one.install(|| b.iter(|| Triangulation::new(black_box(&pts)).unwrap()));
    });
    g.bench_function(BenchmarkId::new("delaunay + box dual", n), |b| {
        one.install(|| {
            b.iter(|| {
                let tri = Triangulation::new(black_box(&pts)).unwrap();
                Dual::from_triangulation(&tri, unit).unwrap()
            });
        });
    });
    // the same points along the Hilbert curve, the labels a particle set works on (its
    // operators triangulate and build the dual there, then relabel): the edge list is
    // written in spatial order
    let set = ParticleSet::new(
        pts.clone(),
        Some(Domain::closed([0.0; 2], [1.0; 2]).unwrap()),
    )
    .expect("a particle set");
    let curve = set.curve_points().to_vec();
    g.bench_function(BenchmarkId::new("delaunay, curve order", n), |b| {
        one.install(|| b.iter(|| Triangulation::new(black_box(&curve)).unwrap()));
    });
    g.bench_function(
        BenchmarkId::new("delaunay + box dual, curve order", n),
        |b| {
            one.install(|| {
                b.iter(|| {
                    let tri = Triangulation::new(black_box(&curve)).unwrap();
                    Dual::from_triangulation(&tri, unit).unwrap()
                });
            });
        },
    );
    g.finish();
}

criterion_group!(benches, bench_dual, bench_random, bench_dual_cost);
criterion_main!(benches);
