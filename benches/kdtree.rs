//! kd-tree benchmarks: build, all-points kNN (k = 7, the scipy comparison of docs/definitions.md §7),
//! radius lists with ~50 neighbours per point, and `local_h`, for 10³ … 10⁶ uniform points.
//! `cargo bench --bench kdtree`; single-thread numbers with `RAYON_NUM_THREADS=1`.

use _core::geometry::kdtree::{local_h, KdTree};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use std::hint::black_box;

fn uniform(n: usize) -> Vec<[f64; 2]> {
    let mut rng = SmallRng::seed_from_u64(7);
    (0..n).map(|_| [rng.random(), rng.random()]).collect()
}

const SIZES: [usize; 4] = [1_000, 10_000, 100_000, 1_000_000];

fn bench_build(c: &mut Criterion) {
    let mut g = c.benchmark_group("kdtree_build_2d");
    g.sample_size(10);
    for n in SIZES {
        let pts = uniform(n);
        g.throughput(Throughput::Elements(n as u64));
        g.bench_with_input(BenchmarkId::from_parameter(n), &pts, |b, pts| {
            b.iter(|| KdTree::build(black_box(pts), 16).unwrap());
        });
    }
    g.finish();
}

fn bench_build_knn7(c: &mut Criterion) {
    let mut g = c.benchmark_group("kdtree_build_plus_knn7_2d");
    g.sample_size(10);
    for n in SIZES {
        let pts = uniform(n);
        g.throughput(Throughput::Elements(n as u64));
        g.bench_with_input(BenchmarkId::from_parameter(n), &pts, |b, pts| {
            b.iter(|| {
                let t = KdTree::build(black_box(pts), 16).unwrap();
                t.knn_batch(pts, 7)
            });
        });
    }
    g.finish();
}

fn bench_radius50(c: &mut Criterion) {
    let mut g = c.benchmark_group("kdtree_within_50_2d");
    g.sample_size(10);
    for n in SIZES {
        let pts = uniform(n);
        let tree = KdTree::build(&pts, 16).unwrap();
        // pi r^2 n = 50 neighbours on average
        #[allow(clippy::cast_precision_loss)]
        let r = (50.0 / (std::f64::consts::PI * n as f64)).sqrt();
        let radii = vec![r; n];
        g.throughput(Throughput::Elements(n as u64));
        g.bench_with_input(BenchmarkId::from_parameter(n), &pts, |b, pts| {
            b.iter(|| tree.within_batch::<u32>(black_box(pts), &radii));
        });
    }
    g.finish();
}

fn bench_local_h(c: &mut Criterion) {
    let mut g = c.benchmark_group("local_h_k6_2d");
    g.sample_size(10);
    for n in SIZES {
        let pts = uniform(n);
        g.throughput(Throughput::Elements(n as u64));
        g.bench_with_input(BenchmarkId::from_parameter(n), &pts, |b, pts| {
            b.iter(|| local_h(black_box(pts), 6).unwrap());
        });
    }
    g.finish();
}

criterion_group!(
    benches,
    bench_build,
    bench_build_knn7,
    bench_radius50,
    bench_local_h
);
criterion_main!(benches);
