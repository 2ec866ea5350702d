//! Max-ent throughput (particles per second).
//!
//! * `kernel`: the per-node solve from given neighbour lists (built once, outside the
//!   timed region, by brute force over a cell list), 1D and 2D, Newton alone
//!   (`values`) and Newton + derivatives (`gradient`, `hessian`, `laplacian`), with the
//!   document's fixed gap.
//! * `from_points`: end to end from the points — the particle set (kd-tree, `h`, the
//!   neighbour lists) and the solves with the retries of the default (adaptive)
//!   strategy — on random particles in the unit square plus the boundary ring of
//!   docs/definitions.md §4, the ring rows not evaluated: SME and LME Laplacians, and the
//!   SME-Galerkin Laplacian (Delaunay weights and the Rust assembly included).
//!
//! `cargo bench --bench maxent` (release profile, all cores; `RAYON_NUM_THREADS=1` for
//! one thread). Instruction counts (valid under load): build with
//! `cargo bench --bench maxent --no-run` and run the bench binary under
//! `valgrind --tool=callgrind` with `MAXENT_PROFILE=<case>:<n>` (case `sme`, `lme`,
//! `galerkin`, `kernel`), which runs that case once and exits.

use _core::operators::maxent::{
    galerkin_laplacian, h_1d_rule, laplacian, laplacian_from_particles, shape_functions, Derivs,
    GapMode, MaxEntParams, Method,
};
use _core::particles::ParticleSet;
use criterion::{BenchmarkId, Criterion, Throughput};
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

/// `n` random particles in the open unit square followed by the boundary ring of
/// docs/definitions.md §4 (`m = round(√n) + 1` points per side, corners included), and
/// the interior indices.
fn ring_cloud(n: usize, seed: u64) -> (Vec<[f64; 2]>, Vec<usize>) {
    let mut rng = SmallRng::seed_from_u64(seed);
    let mut p: Vec<[f64; 2]> = (0..n)
        .map(|_| [rng.random::<f64>(), rng.random::<f64>()])
        .collect();
    let m = (n as f64).sqrt().round() as usize + 1;
    for side in 0..4 {
        for k in 0..m {
            let t = k as f64 / m as f64;
            p.push(match side {
                0 => [t, 0.0],
                1 => [1.0, t],
                2 => [1.0 - t, 1.0],
                _ => [0.0, 1.0 - t],
            });
        }
    }
    (p, (0..n).collect())
}

fn fixed(method: Method) -> MaxEntParams {
    MaxEntParams {
        method,
        gap_mode: GapMode::Fixed,
        ..MaxEntParams::default()
    }
}

fn bench_kernel<const D: usize>(c: &mut Criterion, sizes: &[usize]) {
    for method in [Method::Sme, Method::Lme] {
        let mut group = c.benchmark_group(format!("maxent_kernel_{method:?}_{D}d").to_lowercase());
        group.sample_size(10);
        let params = fixed(method);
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

/// One end-to-end run of `case` on `n` interior particles; returns the number of rows.
fn run_case(case: &str, points: &[[f64; 2]], interior: &[usize]) -> usize {
    let set = ParticleSet::new(points.to_vec(), None).unwrap();
    match case {
        "sme" | "lme" => {
            let method = if case == "sme" {
                Method::Sme
            } else {
                Method::Lme
            };
            let p = MaxEntParams {
                method,
                ..MaxEntParams::default()
            };
            laplacian_from_particles(&set, Some(interior), &p)
                .unwrap()
                .matrix
                .nrows
        }
        "sme-fixed" => {
            laplacian_from_particles(&set, Some(interior), &fixed(Method::Sme))
                .unwrap()
                .matrix
                .nrows
        }
        "galerkin" => {
            galerkin_laplacian(&set, Some(interior), None, &MaxEntParams::default())
                .unwrap()
                .matrix
                .nrows
        }
        other => panic!("unknown case {other}"),
    }
}

fn bench_from_points(c: &mut Criterion) {
    let mut group = c.benchmark_group("maxent_from_points_2d");
    group.sample_size(10);
    for &n in &[10_000usize, 100_000, 256_000] {
        let (points, interior) = ring_cloud(n, 7);
        group.throughput(Throughput::Elements(n as u64));
        for case in ["sme", "sme-fixed", "lme", "galerkin"] {
            if case == "galerkin" && n > 100_000 {
                continue;
            }
            group.bench_with_input(BenchmarkId::new(case, n), &n, |bch, _| {
                bch.iter(|| run_case(case, &points, &interior));
            });
        }
    }
    group.finish();
}

/// `MAXENT_PROFILE=<case>:<n>`: one run for a profiler (callgrind), no timing.
fn profile(spec: &str) {
    let (case, n) = spec.split_once(':').unwrap_or((spec, "64000"));
    let n: usize = n.parse().expect("MAXENT_PROFILE=<case>:<n>");
    if case == "kernel" {
        let pr = problem::<2>(n, 0x5eed);
        let p = fixed(Method::Sme);
        let op = laplacian(&pr.points, &pr.points, &pr.indptr, &pr.indices, &pr.h, &p).unwrap();
        println!("kernel: {} rows", op.matrix.nrows);
        return;
    }
    let (points, interior) = ring_cloud(n, 7);
    println!("{case}: {} rows", run_case(case, &points, &interior));
}

fn main() {
    if let Ok(spec) = std::env::var("MAXENT_PROFILE") {
        profile(&spec);
        return;
    }
    let mut c = Criterion::default().configure_from_args();
    bench_kernel::<1>(&mut c, &[10_000, 100_000]);
    bench_kernel::<2>(&mut c, &[10_000, 100_000]);
    bench_from_points(&mut c);
    c.final_summary();
}
