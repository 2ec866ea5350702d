//! Per-node max-ent throughput (nodes per second), 1D and 2D, split into the Newton
//! solve alone (`values`) and Newton + derivatives (`gradient`, `laplacian`,
//! `hessian`). Neighbour lists are built once, outside the timed region, by a simple
//! cell list (the kd-tree has its own benchmark).
//!
//! `cargo bench --bench maxent` (release profile, all cores).

use _core::operators::maxent::{
    h_1d_rule, laplacian, shape_functions, Derivs, MaxEntParams, Method,
};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

struct Problem<const D: usize> {
    points: Vec<[f64; D]>,
    h: Vec<f64>,
    indptr: Vec<usize>,
    indices: Vec<usize>,
}

/// Random points in the unit box; neighbours within `3 h` by a cell list of side `r_max`.
fn problem<const D: usize>(n: usize, seed: u64) -> Problem<D> {
    let mut rng = SmallRng::seed_from_u64(seed);
    let points: Vec<[f64; D]> = (0..n)
        .map(|_| std::array::from_fn(|_| rng.random()))
        .collect();
    // cell list with cells of side c ≈ (k / n)^(1/D) so that a 3×…×3 block holds the kNN
    let cells = ((n as f64 / 8.0).powf(1.0 / D as f64).floor() as usize).max(1);
    let cell_of = |p: &[f64; D]| -> [usize; D] {
        std::array::from_fn(|i| ((p[i] * cells as f64) as usize).min(cells - 1))
    };
    let flat = |c: &[usize; D]| c.iter().fold(0, |acc, &v| acc * cells + v);
    let mut buckets: Vec<Vec<usize>> = vec![Vec::new(); cells.pow(D as u32)];
    for (a, p) in points.iter().enumerate() {
        buckets[flat(&cell_of(p))].push(a);
    }
    let within = |b: usize, r: f64, out: &mut Vec<(f64, usize)>| {
        out.clear();
        let reach = (r * cells as f64).ceil() as isize;
        let c = cell_of(&points[b]);
        let span = (2 * reach + 1) as usize;
        for k in 0..span.pow(D as u32) {
            let mut idx = [0usize; D];
            let mut rem = k;
            let mut ok = true;
            for i in (0..D).rev() {
                let o = (rem % span) as isize - reach;
                rem /= span;
                let v = c[i] as isize + o;
                if v < 0 || v >= cells as isize {
                    ok = false;
                    break;
                }
                idx[i] = v as usize;
            }
            if !ok {
                continue;
            }
            for &a in &buckets[flat(&idx)] {
                let d2: f64 = (0..D).map(|i| (points[a][i] - points[b][i]).powi(2)).sum();
                if d2 <= r * r {
                    out.push((d2, a));
                }
            }
        }
    };
    let h: Vec<f64> = if D == 1 {
        h_1d_rule(&points.iter().map(|p| p[0]).collect::<Vec<_>>()).unwrap()
    } else {
        let mut buf = Vec::new();
        (0..n)
            .map(|b| {
                let mut r = 3.0 / cells as f64;
                loop {
                    within(b, r, &mut buf);
                    if buf.len() >= 7 {
                        buf.sort_by(|x, y| x.0.total_cmp(&y.0));
                        break buf[6].0.sqrt();
                    }
                    r *= 2.0;
                }
            })
            .collect()
    };
    let mut indptr = vec![0];
    let mut indices = Vec::new();
    let mut buf = Vec::new();
    for b in 0..n {
        within(b, 3.0 * h[b], &mut buf);
        indices.extend(buf.iter().map(|e| e.1));
        indptr.push(indices.len());
    }
    Problem {
        points,
        h,
        indptr,
        indices,
    }
}

fn bench_dim<const D: usize>(c: &mut Criterion, sizes: &[usize]) {
    for method in [Method::Sme, Method::Lme] {
        let mut group = c.benchmark_group(format!("maxent_{method:?}_{D}d").to_lowercase());
        group.sample_size(10);
        let params = MaxEntParams {
            method,
            ..MaxEntParams::default()
        };
        for &n in sizes {
            let pr = problem::<D>(n, 0x5eed + n as u64);
            group.throughput(Throughput::Elements(n as u64));
            let args = (&pr.points, &pr.indptr, &pr.indices, &pr.h);
            for (name, want) in [
                ("newton_only", Derivs::Values),
                ("gradient", Derivs::Gradient),
                ("hessian", Derivs::Hessian),
            ] {
                group.bench_with_input(BenchmarkId::new(name, n), &args, |bch, a| {
                    bch.iter(|| shape_functions(a.0, a.0, a.1, a.2, a.3, &params, want).unwrap());
                });
            }
            group.bench_with_input(BenchmarkId::new("laplacian", n), &args, |bch, a| {
                bch.iter(|| laplacian(a.0, a.0, a.1, a.2, a.3, &params).unwrap());
            });
        }
        group.finish();
    }
}

fn maxent(c: &mut Criterion) {
    bench_dim::<1>(c, &[10_000, 100_000]);
    bench_dim::<2>(c, &[10_000, 100_000]);
}

criterion_group!(benches, maxent);
criterion_main!(benches);
