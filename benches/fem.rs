//! FEM assembly throughput (docs/definitions.md §7): mesh set-up, stiffness, lumped Laplacian, gradient,
//! div∘grad, and the factorisation of the full-mass Laplacian, on perturbed grids of
//! 10⁴ to 10⁶ nodes (two triangles per grid cell). Run with `cargo bench --bench fem`.

use _core::operators::fem::{MassBoundaryRule, Mesh};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

/// `(m+1)²` nodes on the unit square, interior nodes displaced by up to ±5 % of the
/// spacing (the document's perturbed layout), and the boundary mask.
fn perturbed_grid(m: usize) -> (Vec<[f64; 2]>, Vec<[usize; 3]>, Vec<bool>) {
    let mut rng = SmallRng::seed_from_u64(0x5eed);
    let h = 1.0 / m as f64;
    let mut pts = Vec::with_capacity((m + 1) * (m + 1));
    let mut boundary = Vec::with_capacity((m + 1) * (m + 1));
    for j in 0..=m {
        for i in 0..=m {
            let on_b = i == 0 || j == 0 || i == m || j == m;
            let d = if on_b {
                [0.0, 0.0]
            } else {
                [rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5]
            };
            pts.push([(i as f64 + 0.1 * d[0]) * h, (j as f64 + 0.1 * d[1]) * h]);
            boundary.push(on_b);
        }
    }
    let id = |i: usize, j: usize| j * (m + 1) + i;
    let mut tris = Vec::with_capacity(2 * m * m);
    for j in 0..m {
        for i in 0..m {
            tris.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            tris.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    (pts, tris, boundary)
}

fn assembly(c: &mut Criterion) {
    let mut group = c.benchmark_group("fem2d");
    group.sample_size(10);
    for m in [100usize, 316, 1000] {
        let (pts, tris, boundary) = perturbed_grid(m);
        let n = pts.len();
        group.throughput(Throughput::Elements(n as u64));
        group.bench_with_input(BenchmarkId::new("mesh", n), &n, |b, _| {
            b.iter(|| Mesh::from_triangles(&pts, &tris).unwrap());
        });
        let mesh = Mesh::from_triangles(&pts, &tris).unwrap();
        group.bench_with_input(BenchmarkId::new("stiffness", n), &n, |b, _| {
            b.iter(|| mesh.stiffness());
        });
        group.bench_with_input(BenchmarkId::new("laplacian_lumped", n), &n, |b, _| {
            b.iter(|| mesh.laplacian_lumped(Some(&boundary)).unwrap());
        });
        group.bench_with_input(BenchmarkId::new("gradient", n), &n, |b, _| {
            b.iter(|| mesh.gradient(Some(&boundary)).unwrap());
        });
        group.bench_with_input(BenchmarkId::new("divgrad", n), &n, |b, _| {
            b.iter(|| mesh.divgrad(Some(&boundary)).unwrap());
        });
        if n <= 200_000 {
            group.bench_with_input(BenchmarkId::new("full_laplacian_factor", n), &n, |b, _| {
                b.iter(|| {
                    mesh.full_laplacian(Some(&boundary), MassBoundaryRule::Exclude)
                        .unwrap()
                });
            });
        }
    }
    group.finish();
}

criterion_group!(benches, assembly);
criterion_main!(benches);
