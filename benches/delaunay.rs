//! Delaunay triangulation throughput (criterion): uniform random points from 10^3
//! to 10^6 (and 4·10^6 with `DELAUNAY_BENCH_LARGE=1`), a regular grid, degenerate input
//! (points on a circle, a collinear run plus one apex), and batch point location. Single-thread numbers: run with `RAYON_NUM_THREADS=1`.

use _core::geometry::delaunay::Triangulation;
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use std::hint::black_box;

fn uniform(n: usize, seed: u64) -> Vec<[f64; 2]> {
    let mut rng = SmallRng::seed_from_u64(seed);
    (0..n)
        .map(|_| [rng.random::<f64>(), rng.random::<f64>()])
        .collect()
}

fn triangulate(c: &mut Criterion) {
    let mut sizes = vec![1_000, 10_000, 100_000, 1_000_000];
    if std::env::var_os("DELAUNAY_BENCH_LARGE").is_some() {
        sizes.push(4_000_000);
    }
    let mut g = c.benchmark_group("delaunay/uniform");
    for n in sizes {
        let pts = uniform(n, 42);
        g.throughput(Throughput::Elements(n as u64));
        if n >= 1_000_000 {
            g.sample_size(10);
        }
        g.bench_with_input(BenchmarkId::from_parameter(n), &pts, |b, pts| {
            b.iter(|| Triangulation::new(black_box(pts)).unwrap());
        });
    }
    g.finish();

    let mut g = c.benchmark_group("delaunay/grid");
    let side = 316;
    let pts: Vec<[f64; 2]> = (0..side * side)
        .map(|k| [(k / side) as f64, (k % side) as f64])
        .collect();
    g.throughput(Throughput::Elements(pts.len() as u64));
    g.bench_function(BenchmarkId::from_parameter(pts.len()), |b| {
        b.iter(|| Triangulation::new(black_box(&pts)).unwrap());
    });
    g.finish();
}

/// Degenerate input that a naive walk or insertion order would make quadratic: points
/// rounded onto a circle and a collinear run plus one apex (10^5 each).
fn degenerate(c: &mut Criterion) {
    let n = 100_000;
    let circle: Vec<[f64; 2]> = (0..n)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            [a.cos(), a.sin()]
        })
        .collect();
    let mut line: Vec<[f64; 2]> = (0..n).map(|i| [i as f64, 0.5 * i as f64]).collect();
    line.push([3.0, 1e5]);
    let mut g = c.benchmark_group("delaunay/degenerate");
    g.sample_size(10);
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function("circle", |b| {
        b.iter(|| Triangulation::new(black_box(&circle)).unwrap())
    });
    g.bench_function("collinear_plus_one", |b| {
        b.iter(|| Triangulation::new(black_box(&line)).unwrap());
    });
    g.finish();
}

fn locate(c: &mut Criterion) {
    let tri = Triangulation::new(&uniform(100_000, 1)).unwrap();
    let queries = uniform(100_000, 2);
    let mut g = c.benchmark_group("delaunay/find_simplices");
    g.throughput(Throughput::Elements(queries.len() as u64));
    g.bench_function(BenchmarkId::from_parameter(queries.len()), |b| {
        b.iter(|| tri.find_simplices(black_box(&queries)));
    });
    g.finish();
}

criterion_group!(benches, triangulate, degenerate, locate);
criterion_main!(benches);
